//! The robot's millisecond: the 1 kHz thread and what it runs each tick
//! (the main computer's share: motion, references, thresholds transfers,
//! its end of the CAN link), handed to the network side as one `Copy`
//! value.
//!
//! - [`rt_loop`]: the 1 kHz loop thread, its bounded hand-off and its timing.
//! - [`tick`]: one millisecond of the robot, handed from the loop to the network side.
//! - [`main_computer`]: the main computer's loop share: motion, references, thresholds transfers.
//! - [`main_side`]: the main computer's end of the CAN link.
//! - [`controller_computer`]: the main computer when VESCs or `ODrive`s drive the wheels: the pipelines run there.
//! - [`motion`]: robot-level kinematics, odometry and reactions to global events.

pub mod controller_computer;
pub mod main_computer;
pub mod main_side;
pub mod motion;
pub mod rt_loop;
pub mod tick;
