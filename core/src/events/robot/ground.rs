//! Where the ground is under each wheel, from the chassis model. While a
//! wheel rolls with the chassis its speed is the ground's; while one is
//! suspect of slipping, the other anchors the chassis and the yaw rate is
//! carried on by the forces; while both are, the chassis speed is too. The
//! contact forces are measured even on a slipping wheel, so the model stays
//! right through a traction loss as long as nothing new pushes the robot:
//! the external force and moment are held at what they were before.

use crate::config::{GRAVITY_MPS2, RobotConfig};
use crate::events::DetectorInput;

/// Speed scale of the rolling-resistance sign, m/s.
const ROLLING_SIGN_MPS: f32 = 0.02;

/// The ground speed under each wheel, and the chassis acceleration at it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundEstimate {
    /// Ground speed under each wheel, m/s.
    pub ground_mps: [f32; 2],
    /// Acceleration of the ground point under each wheel that the forces
    /// give, m/s^2.
    pub accel_mps2: [f32; 2],
}

/// The chassis model's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundModel {
    config: RobotConfig,
    speed_mps: f32,
    yaw_rate_rad_s: f32,
    held_force_n: f32,
    held_moment_nm: f32,
}

impl GroundModel {
    /// A model of the robot `config` describes, at rest.
    pub fn new(config: RobotConfig) -> Self {
        Self {
            config,
            speed_mps: 0.0,
            yaw_rate_rad_s: 0.0,
            held_force_n: 0.0,
            held_moment_nm: 0.0,
        }
    }

    /// Advances one sample. `trusted` says which wheels roll with the
    /// chassis; `external` is the filtered external force and moment,
    /// taken while both do and held otherwise.
    pub fn step(
        &mut self,
        wheels: [&DetectorInput; 2],
        trusted: [bool; 2],
        external: (f32, f32),
    ) -> GroundEstimate {
        let c = &self.config;
        let half_track = c.track_width_m / 2.0;
        let [left, right] = wheels;
        let dt_s = left.dt_s;
        if trusted == [true, true] {
            self.held_force_n = external.0;
            self.held_moment_nm = external.1;
        }
        let rolling_n = c.rolling_resistance
            * c.mass_kg
            * GRAVITY_MPS2
            * (self.speed_mps / ROLLING_SIGN_MPS).tanh();
        let accel = (left.contact_force_n + right.contact_force_n - rolling_n + self.held_force_n)
            / c.mass_kg;
        let yaw_accel = (half_track * (right.contact_force_n - left.contact_force_n)
            + self.held_moment_nm)
            / c.yaw_inertia_kg_m2;
        match trusted {
            [true, true] => {
                self.speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
                self.yaw_rate_rad_s = (right.speed_mps - left.speed_mps) / c.track_width_m;
            }
            [true, false] => {
                self.yaw_rate_rad_s += yaw_accel * dt_s;
                self.speed_mps = left.speed_mps + half_track * self.yaw_rate_rad_s;
            }
            [false, true] => {
                self.yaw_rate_rad_s += yaw_accel * dt_s;
                self.speed_mps = right.speed_mps - half_track * self.yaw_rate_rad_s;
            }
            [false, false] => {
                self.speed_mps += accel * dt_s;
                self.yaw_rate_rad_s += yaw_accel * dt_s;
            }
        }
        if !(self.speed_mps.is_finite() && self.yaw_rate_rad_s.is_finite()) {
            self.speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
            self.yaw_rate_rad_s = 0.0;
        }
        let turn = half_track * self.yaw_rate_rad_s;
        let turn_accel = half_track * yaw_accel;
        GroundEstimate {
            ground_mps: [self.speed_mps - turn, self.speed_mps + turn],
            accel_mps2: [accel - turn_accel, accel + turn_accel],
        }
    }
}
