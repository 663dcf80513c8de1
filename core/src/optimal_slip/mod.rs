//! Optimal-slip traction control after Abeykoon and Ohnishi: slip ratio, driving-force
//! observer, gradient identification, progressive optimal slip, low select and COG shift.
//!
//! Per wheel: [`slip_ratio`] (eq. 1) and [`DisturbanceObserver`] give slip and driving force;
//! with the normal force from [`normal_forces`] (eq. 15-16), [`mu_estimate`] gives the
//! friction coefficient (eq. 17); [`FixedTraceRls`] identifies `A = dmu/dlambda` (eq. 18);
//! [`OptimalSlipEstimator`] turns slip and `A` into the optimal slip (eq. 19, Table 1).
//! [`protective_current_a`] turns the optimal slip into the wheel's protective torque.
//! Across the wheels, [`low_select`] limits the commands without bending the path
//! (Fig. 3-4) and [`CogController`] moves the arm toward the slipping wheel (Fig. 6);
//! [`OptimalSlipLoop`] runs the three on the main computer.

mod cog;
mod disturbance_observer;
mod low_select;
mod progressive;
mod protective;
mod rls;
mod slip_ratio;
mod traction_loop;

pub use cog::*;
pub use disturbance_observer::*;
pub use low_select::*;
pub use progressive::*;
pub use protective::*;
pub use rls::*;
pub use slip_ratio::*;
pub use traction_loop::*;
