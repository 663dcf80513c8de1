//! Where the ground is under each wheel, from the chassis model: the
//! chassis' speed and yaw rate carried on by the contact forces, and drawn
//! towards the speeds of the wheels that roll with it over a few tens of
//! ms, so that a wheel that starts to run away does not take the model
//! with it before it is found out. While a wheel is suspect of slipping
//! only the other draws the model; while both are, the forces carry it
//! alone. The contact forces are measured even on a slipping wheel, so the
//! model stays right through a traction loss as long as nothing new pushes
//! the robot: the external force and moment are held at what they were.

use crate::config::{GRAVITY_MPS2, ROLLING_SIGN_MPS, RobotConfig};
use crate::events::DetectorInput;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;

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

    /// Puts the chassis where the wheels say it is, with no external force
    /// held: after the model has run on its own too long.
    pub fn snap(&mut self, wheels: [&DetectorInput; 2]) {
        let [left, right] = wheels;
        self.speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
        self.yaw_rate_rad_s = (right.speed_mps - left.speed_mps) / self.config.track_width_m;
        self.held_force_n = 0.0;
        self.held_moment_nm = 0.0;
    }

    /// Advances one sample. `trusted` says which wheels roll with the
    /// chassis; `external` is the filtered external force and moment,
    /// taken while both do and held otherwise; `track_ms` is the time
    /// constant with which trusted wheels draw the model.
    pub fn step(
        &mut self,
        wheels: [&DetectorInput; 2],
        trusted: [bool; 2],
        external: (f32, f32),
        track_ms: f32,
        mass_scale: f32,
    ) -> GroundEstimate {
        let c = &self.config;
        let mass_kg = mass_scale * c.mass_kg;
        let yaw_inertia_kg_m2 = mass_scale * c.yaw_inertia_kg_m2;
        let half_track = c.track_width_m / 2.0;
        let [left, right] = wheels;
        let dt_s = left.dt_s;
        if trusted == [true, true] {
            self.held_force_n = external.0;
            self.held_moment_nm = external.1;
        }
        let rolling_n = c.rolling_resistance
            * mass_kg
            * GRAVITY_MPS2
            * (self.speed_mps / ROLLING_SIGN_MPS).tanh();
        let accel = (left.contact_force_n + right.contact_force_n - rolling_n + self.held_force_n)
            / mass_kg;
        let yaw_accel = (half_track * (right.contact_force_n - left.contact_force_n)
            + self.held_moment_nm)
            / yaw_inertia_kg_m2;
        self.speed_mps += accel * dt_s;
        self.yaw_rate_rad_s += yaw_accel * dt_s;
        let pull = (dt_s * 1000.0 / (track_ms + dt_s * 1000.0)).clamp(0.0, 1.0);
        match trusted {
            [true, true] => {
                let speed = 0.5 * (left.speed_mps + right.speed_mps);
                let yaw_rate = (right.speed_mps - left.speed_mps) / c.track_width_m;
                self.speed_mps += pull * (speed - self.speed_mps);
                self.yaw_rate_rad_s += pull * (yaw_rate - self.yaw_rate_rad_s);
            }
            [true, false] => {
                let at_left = self.speed_mps - half_track * self.yaw_rate_rad_s;
                self.speed_mps += pull * (left.speed_mps - at_left);
            }
            [false, true] => {
                let at_right = self.speed_mps + half_track * self.yaw_rate_rad_s;
                self.speed_mps += pull * (right.speed_mps - at_right);
            }
            [false, false] => {}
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
