//! The CAN protocols of the motor controllers robot teams already own, so
//! that the per-wheel pipelines can run on the main computer from the
//! controllers' own status frames: VESC ([`vesc`], 29-bit ids, big-endian)
//! and `ODrive` `CANSimple` ([`odrive`], 11-bit ids, little-endian).
//!
//! Each decoder takes the raw identifier and data bytes (a VESC id does not
//! fit the DATCOS [`CanFrame`](super::CanFrame)) and refuses, with the
//! reason, a frame of another length than its layout or of a command it does
//! not know; the caller counts refusals and goes on. Nothing allocates and
//! nothing panics. [`WheelDrive`] turns the controllers' motor speeds into
//! the wheel's surface speed; [`ControllerLink`] is the main computer's
//! side of a robot's two controllers and [`SampleClock`] the sample period
//! their status frames' arrival gives; [`ControllerWheels`] runs the
//! wheels' pipelines on the main computer from those frames.

pub mod link;
pub mod odrive;
pub mod sample_clock;
pub mod vesc;
pub mod wheels;

pub use link::{ControllerFrame, ControllerLink, ControllerSetup};
pub use sample_clock::{SampleClock, SampleStep};
pub use wheels::{ControllerCounters, ControllerWheels, Heard};

/// A controller frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ControllerFrameError {
    /// The identifier does not fit the protocol's id width.
    #[error("CAN id {id:#x} does not fit the protocol's {bits}-bit ids")]
    IdOutOfRange {
        /// The identifier given.
        id: u32,
        /// The protocol's id width.
        bits: u8,
    },
    /// The command or packet is not one this decoder reads.
    #[error("CAN id {id:#x}: command {command} is not read here")]
    UnknownCommand {
        /// The frame's identifier.
        id: u32,
        /// Its command or packet number.
        command: u8,
    },
    /// The frame's id width is not the protocol's.
    #[error("CAN id {id:#x}: a {} id, the protocol's are not", if *extended { "29-bit" } else { "11-bit" })]
    WrongIdWidth {
        /// The frame's identifier.
        id: u32,
        /// Whether it was a 29-bit one.
        extended: bool,
    },
    /// A controller id that serves no wheel of this robot.
    #[error("CAN id {id:#x}: controller {sender} serves no wheel here")]
    UnknownController {
        /// The frame's identifier.
        id: u32,
        /// The sender's (or addressee's) controller id.
        sender: u8,
    },
    /// The data length differs from the command's layout.
    #[error("CAN id {id:#x}: command {command} carries {expected} bytes, got {got}")]
    WrongLength {
        /// The frame's identifier.
        id: u32,
        /// Its command or packet number.
        command: u8,
        /// Bytes the layout has.
        expected: u8,
        /// Bytes the frame had.
        got: usize,
    },
}

/// How a motor drives its wheel: what turns motor speeds into the wheel's
/// surface speed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelDrive {
    /// Motor pole pairs (a VESC reports electrical RPM: motor RPM times this).
    pub pole_pairs: f32,
    /// Motor turns per wheel turn.
    pub gear_ratio: f32,
    /// Wheel radius, m.
    pub wheel_radius_m: f32,
}

impl WheelDrive {
    /// Wheel surface speed of a motor at `motor_turns_per_s`, m/s.
    pub fn wheel_mps(&self, motor_turns_per_s: f32) -> f32 {
        motor_turns_per_s / self.gear_ratio * core::f32::consts::TAU * self.wheel_radius_m
    }

    /// Motor speed for a wheel surface speed, turns/s.
    pub fn motor_turns_per_s(&self, wheel_mps: f32) -> f32 {
        wheel_mps / (core::f32::consts::TAU * self.wheel_radius_m) * self.gear_ratio
    }

    /// Wheel surface speed of a VESC's electrical RPM, m/s.
    pub fn wheel_mps_of_erpm(&self, erpm: f32) -> f32 {
        self.wheel_mps(erpm / self.pole_pairs / 60.0)
    }

    /// Electrical RPM of a wheel surface speed.
    pub fn erpm_of_wheel_mps(&self, wheel_mps: f32) -> f32 {
        self.motor_turns_per_s(wheel_mps) * 60.0 * self.pole_pairs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motor_speeds_turn_into_the_wheels_surface_speed() {
        // 7 pole pairs, 10:1, 0.05 m wheel: 42 000 ERPM is 6000 motor RPM,
        // 100 motor turns/s, 10 wheel turns/s, 10 * 2 pi * 0.05 = 3.1416 m/s.
        let drive = WheelDrive {
            pole_pairs: 7.0,
            gear_ratio: 10.0,
            wheel_radius_m: 0.05,
        };
        assert!((drive.wheel_mps_of_erpm(42_000.0) - core::f32::consts::PI).abs() < 1e-4);
        assert!((drive.erpm_of_wheel_mps(core::f32::consts::PI) - 42_000.0).abs() < 0.1);
        assert!((drive.wheel_mps(-100.0) + core::f32::consts::PI).abs() < 1e-4);
    }
}
