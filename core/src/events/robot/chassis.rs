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
//!
//! The nodes know their motors and wheels and the main computer its mass
//! only so well: the balance learns the robot's effective mass from its own
//! calm accelerations (both wheels rolling, nothing else going on), so a
//! heavier robot or a weaker motor than described does not read as a
//! lasting push or a slip.

use crate::config::{GRAVITY_MPS2, ROLLING_SIGN_MPS, RobotConfig};
use crate::events::DetectorInput;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::thresholds::{DetectorDetail, RobotThresholds};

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
    /// The robot's effective mass over the described one.
    pub mass_scale: f32,
}

/// The balance of forces on the chassis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChassisObserver {
    config: RobotConfig,
    mass_scale: f32,
    /// The estimate's variance; the configured starting value until the
    /// first sample teaches.
    covariance: Option<f32>,
    /// Acceleration and net force, low-passed alike for the mass estimate:
    /// the encoder's steps make the raw acceleration too noisy to regress on.
    smoothed: (f32, f32),
    /// The moving arm's angle, rad (0 without one).
    arm_angle_rad: f32,
}

impl ChassisObserver {
    /// An observer for the robot `config` describes.
    pub fn new(config: RobotConfig) -> Self {
        Self {
            config,
            mass_scale: 1.0,
            covariance: None,
            smoothed: (0.0, 0.0),
            arm_angle_rad: 0.0,
        }
    }

    /// Where the robot's moving arm is now, rad (positive toward the right
    /// wheel): it shifts load between the wheels (eq. 15-16).
    pub fn set_arm_angle_rad(&mut self, arm_angle_rad: f32) {
        self.arm_angle_rad = arm_angle_rad;
    }

    /// The effective mass over the described one, as learnt so far.
    pub fn mass_scale(&self) -> f32 {
        self.mass_scale
    }

    /// Learns the effective mass from one calm sample: the contact forces
    /// less the rolling resistance against the acceleration both wheels
    /// show (a scalar recursive least squares forgetting over `memory_s`).
    /// `calm` says nothing else moves the chassis now: only then does the
    /// sample teach.
    pub fn learn(
        &mut self,
        wheels: [&DetectorInput; 2],
        calm: bool,
        rt: &RobotThresholds,
        d: &DetectorDetail,
    ) {
        let c = &self.config;
        let [left, right] = wheels;
        let speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
        let rolling_n = c.rolling_resistance
            * self.mass_scale
            * c.mass_kg
            * GRAVITY_MPS2
            * (speed_mps / ROLLING_SIGN_MPS).tanh();
        let accel = 0.5 * (left.accel_mps2 + right.accel_mps2);
        let net_n = left.contact_force_n + right.contact_force_n - rolling_n;
        if !(accel.is_finite() && net_n.is_finite()) {
            return;
        }
        let dt_ms = left.dt_s * 1000.0;
        let alpha = (dt_ms / (rt.mass_filter_ms + dt_ms)).clamp(0.0, 1.0);
        self.smoothed.0 += alpha * (accel - self.smoothed.0);
        self.smoothed.1 += alpha * (net_n - self.smoothed.1);
        let teaching = rt.mass_min_accel_mps2..=rt.mass_max_accel_mps2;
        if !calm || !teaching.contains(&self.smoothed.0.abs()) {
            return;
        }
        let x = c.mass_kg * self.smoothed.0;
        let y = self.smoothed.1;
        let forget = (-left.dt_s / rt.mass_memory_s.max(f32::EPSILON)).exp();
        let covariance = self.covariance.unwrap_or(d.mass_covariance);
        let gain = covariance * x / (forget + x * covariance * x);
        self.mass_scale += gain * (y - self.mass_scale * x);
        self.mass_scale = self.mass_scale.clamp(d.mass_scale_min, d.mass_scale_max);
        self.covariance = Some(
            ((covariance - gain * x * covariance) / forget)
                .clamp(d.mass_covariance * 0.01, d.mass_covariance),
        );
    }

    /// The robot observed.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// One sample of both wheels, left and right.
    pub fn step(&self, wheels: [&DetectorInput; 2]) -> ChassisEstimate {
        let c = &self.config;
        let scale = self.mass_scale;
        let mass_kg = scale * c.mass_kg;
        let [left, right] = wheels;
        let half_track = c.track_width_m / 2.0;
        let speed_mps = 0.5 * (left.speed_mps + right.speed_mps);
        let rolling_n =
            c.rolling_resistance * mass_kg * GRAVITY_MPS2 * (speed_mps / ROLLING_SIGN_MPS).tanh();
        let force_sum_n = left.contact_force_n + right.contact_force_n;
        let wheel_accel_mps2 = 0.5 * (left.accel_mps2 + right.accel_mps2);
        let yaw_accel = (right.accel_mps2 - left.accel_mps2) / c.track_width_m;
        let force_accel_mps2 = (force_sum_n - rolling_n) / mass_kg;
        let external_force_n = mass_kg * wheel_accel_mps2 - force_sum_n + rolling_n;
        let external_moment_nm = scale * c.yaw_inertia_kg_m2 * yaw_accel
            - half_track * (right.contact_force_n - left.contact_force_n);
        // Loads in the units the forces are measured in: a force scale
        // error cancels out of the friction coefficient.
        let load_n =
            scale * (c.static_wheel_load_n() + c.load_transfer_n_per_mps2() * force_accel_mps2);
        let shift_n = c.arm_load_shift_n(self.arm_angle_rad, 2.0 * load_n);
        let finite = |x: f32| if x.is_finite() { x } else { 0.0 };
        ChassisEstimate {
            external_force_n: finite(external_force_n),
            external_moment_nm: finite(external_moment_nm),
            force_accel_mps2: finite(force_accel_mps2),
            wheel_accel_mps2: finite(wheel_accel_mps2),
            normal_n: [
                finite(load_n - shift_n).max(0.0),
                finite(load_n + shift_n).max(0.0),
            ],
            speed_mps: finite(speed_mps),
            yaw_rate_rad_s: finite((right.speed_mps - left.speed_mps) / c.track_width_m),
            mass_scale: scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::sample;
    use crate::thresholds::Thresholds;

    /// The mass share learnt over 1.8 s of calm samples with both wheels
    /// accelerating at `accel_mps2` and the contact forces of a robot
    /// `mass_share` times as heavy as described.
    fn learnt(accel_mps2: f32, mass_share: f32) -> f32 {
        let t = Thresholds::default();
        let config = RobotConfig::default();
        let mut observer = ChassisObserver::new(config);
        for ms in 0..2_000_u16 {
            let speed = 0.5 + accel_mps2 * f32::from(ms) / 1000.0;
            let rolling_n = config.rolling_resistance
                * config.mass_kg
                * GRAVITY_MPS2
                * (speed / ROLLING_SIGN_MPS).tanh();
            let force_n = 0.5 * mass_share * (config.mass_kg * accel_mps2 + rolling_n);
            let mut wheel = sample(speed, speed, force_n);
            wheel.accel_mps2 = accel_mps2;
            // The first 200 ms only settle the filters.
            let calm = ms >= 200;
            observer.learn([&wheel, &wheel], calm, &t.robot, &t.detectors);
        }
        observer.mass_scale()
    }

    #[test]
    fn the_mass_is_learnt_from_moderate_accelerations_only() {
        // 1.8 m/s^2 is between the 1.0 and 2.5 m/s^2 that teach: a robot
        // 15 % heavier than described is learnt as such.
        assert!((learnt(1.8, 1.15) - 1.15).abs() < 0.03);
        // 4 m/s^2 is past 2.5: wheels asked for that much may creep, and
        // forces that read 25 % light teach nothing.
        assert_eq!(learnt(4.0, 0.75), 1.0);
        // Under 1 m/s^2 neither.
        assert_eq!(learnt(0.5, 1.15), 1.0);
    }
}
