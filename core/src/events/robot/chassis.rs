//! The chassis as the main computer sees it through both wheels: a rigid
//! body that the two contact forces drive, with what is left over blamed
//! on the world. Per sample it balances the wheels' contact forces against
//! the accelerations their speeds show (filtered alike, so the two line up
//! in time), which leaves
//!
//! - the external force along the robot's axis, `m a - (F_L + F_R) + R`
//!   (positive pushes the robot forward, negative holds it back), and the
//!   external yaw moment, `I psi'' - b (F_R - F_L)`;
//! - each wheel's normal load: its static share plus the longitudinal
//!   weight transfer that the forces' acceleration implies.
//!
//! Both hold while the wheels roll with the chassis; a wheel that slips
//! shows up in them too, which the detectors read in the light of each
//! wheel's own evidence.

use crate::config::{GRAVITY_MPS2, RobotConfig};
use crate::events::DetectorInput;

/// Speed scale of the rolling-resistance sign, m/s.
const ROLLING_SIGN_MPS: f32 = 0.02;

/// What the chassis balance shows this sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChassisEstimate {
    /// External force along the robot's axis, forward positive, N.
    pub external_force_n: f32,
    /// External yaw moment, turning left positive, N m.
    pub external_moment_nm: f32,
    /// Acceleration the two contact forces give the chassis, m/s^2.
    pub force_accel_mps2: f32,
    /// Acceleration the two wheels' speeds show, m/s^2.
    pub wheel_accel_mps2: f32,
    /// Each wheel's estimated normal load, N.
    pub normal_n: [f32; 2],
    /// Forward speed from both wheels, m/s.
    pub speed_mps: f32,
    /// Yaw rate from both wheels, rad/s.
    pub yaw_rate_rad_s: f32,
}

/// The balance of forces on the chassis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisObserver {
    config: RobotConfig,
}

impl ChassisObserver {
    /// An observer for the robot `config` describes.
    pub fn new(config: RobotConfig) -> Self {
        Self { config }
    }

    /// The robot observed.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// One sample of both wheels, left and right.
    pub fn step(&self, wheels: [&DetectorInput; 2]) -> ChassisEstimate {
        let c = &self.config;
        let [left, right] = wheels;
        let half_track = c.track_width_m / 2.0;
        let speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
        let rolling_n = c.rolling_resistance
            * c.mass_kg
            * GRAVITY_MPS2
            * (speed_mps / ROLLING_SIGN_MPS).tanh();
        let force_sum_n = left.contact_force_n + right.contact_force_n;
        let wheel_accel_mps2 = 0.5 * (left.accel_mps2 + right.accel_mps2);
        let yaw_accel = (right.accel_mps2 - left.accel_mps2) / c.track_width_m;
        let force_accel_mps2 = (force_sum_n - rolling_n) / c.mass_kg;
        let external_force_n = c.mass_kg * wheel_accel_mps2 - force_sum_n + rolling_n;
        let external_moment_nm = c.yaw_inertia_kg_m2 * yaw_accel
            - half_track * (right.contact_force_n - left.contact_force_n);
        let load_n = c.static_wheel_load_n() + c.load_transfer_n_per_mps2() * force_accel_mps2;
        let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
        ChassisEstimate {
            external_force_n: finite(external_force_n),
            external_moment_nm: finite(external_moment_nm),
            force_accel_mps2: finite(force_accel_mps2),
            wheel_accel_mps2: finite(wheel_accel_mps2),
            normal_n: [finite(load_n).max(0.0); 2],
            speed_mps: finite(speed_mps),
            yaw_rate_rad_s: finite((right.speed_mps - left.speed_mps) / c.track_width_m),
        }
    }
}
