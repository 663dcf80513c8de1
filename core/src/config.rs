//! Physical description of one driven wheel and its node: motor, gear, wheel,
//! sensors and filter design. Set once at start; everything tuned live is in
//! [`crate::thresholds`].

#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use serde::{Deserialize, Serialize};

use crate::signal::LowpassSpec;

/// Standard gravity, m/s^2.
pub const GRAVITY_MPS2: f32 = 9.81;
/// Speed scale of the rolling resistance's sign, m/s: the resistance turns
/// smoothly through standstill instead of flipping on the encoder's noise.
pub const ROLLING_SIGN_MPS: f32 = 0.02;
/// Wheel radius of the ISePorto-class robot, m.
pub const DEFAULT_WHEEL_RADIUS_M: f32 = 0.05;
/// Motor turns per wheel turn.
pub const DEFAULT_GEAR_RATIO: f32 = 15.0;
/// Gearbox efficiency.
pub const DEFAULT_GEAR_EFFICIENCY: f32 = 0.9;
/// Maxon RE40 torque constant, N m/A (also its back-EMF constant in V s/rad).
pub const DEFAULT_TORQUE_CONSTANT_NM_PER_A: f32 = 0.0302;
/// Maxon RE40 terminal resistance, ohm.
pub const DEFAULT_WINDING_RESISTANCE_OHM: f32 = 0.317;
/// Supply voltage, V.
pub const DEFAULT_SUPPLY_VOLTAGE_V: f32 = 24.0;
/// Maxon RE40 rotor inertia, kg m^2 (134 g cm^2).
pub const DEFAULT_ROTOR_INERTIA_KG_M2: f32 = 134.0e-7;
/// Inertia of a 0.5 kg wheel of radius 0.05 m as a disc, kg m^2.
pub const DEFAULT_WHEEL_INERTIA_KG_M2: f32 = 6.25e-4;
/// Normal force on one driven wheel: 30 kg robot, 70 % on the two driven wheels, N.
pub const DEFAULT_NORMAL_FORCE_N: f32 = 30.0 * GRAVITY_MPS2 * 0.7 / 2.0;
/// Share of the robot's mass each driven wheel accelerates: 30 kg on two wheels, kg.
pub const DEFAULT_DRIVEN_MASS_KG: f32 = 15.0;
/// Encoder ticks per wheel turn (paper sec. 4).
pub const DEFAULT_ENCODER_TICKS_PER_REV: u32 = 5000;
/// Node sample rate, Hz (paper sec. 4).
pub const DEFAULT_SAMPLE_RATE_HZ: f32 = 1000.0;
/// Bandwidth of the contact-force disturbance observer, rad/s.
pub const DEFAULT_DOB_CUTOFF_RAD_S: f32 = 150.0;
/// Below this wheel speed, m/s, the slip ratio is regularised.
pub const DEFAULT_SLIP_MIN_SPEED_MPS: f32 = 0.1;

/// One driven wheel, its motor and its node's sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelConfig {
    /// Wheel radius, m.
    pub wheel_radius_m: f32,
    /// Motor turns per wheel turn.
    pub gear_ratio: f32,
    /// Gearbox efficiency, 0 to 1.
    pub gear_efficiency: f32,
    /// Motor torque constant, N m/A.
    pub torque_constant_nm_per_a: f32,
    /// Motor terminal resistance, ohm.
    pub winding_resistance_ohm: f32,
    /// Supply voltage, V.
    pub supply_voltage_v: f32,
    /// Rotor inertia, kg m^2.
    pub rotor_inertia_kg_m2: f32,
    /// Wheel inertia about its axle, kg m^2.
    pub wheel_inertia_kg_m2: f32,
    /// Static normal force on the wheel, N.
    pub normal_force_n: f32,
    /// Share of the robot's mass this wheel accelerates, kg.
    pub driven_mass_kg: f32,
    /// Encoder ticks per wheel turn.
    pub encoder_ticks_per_rev: u32,
    /// Sample rate of current and encoder, Hz.
    pub sample_rate_hz: f32,
    /// Low-pass FIR design for current and speed.
    pub filter: LowpassSpec,
    /// Contact-force observer bandwidth, rad/s.
    pub dob_cutoff_rad_s: f32,
    /// Wheel speed below which the slip ratio is regularised, m/s.
    pub slip_min_speed_mps: f32,
    /// Whether the current sensor reads only the magnitude (the DATCOS
    /// paper's nodes): the sign is then taken from the drive voltage
    /// against the back-EMF, which sets the current's direction.
    pub current_sensor_abs: bool,
}

impl Default for WheelConfig {
    fn default() -> Self {
        Self {
            wheel_radius_m: DEFAULT_WHEEL_RADIUS_M,
            gear_ratio: DEFAULT_GEAR_RATIO,
            gear_efficiency: DEFAULT_GEAR_EFFICIENCY,
            torque_constant_nm_per_a: DEFAULT_TORQUE_CONSTANT_NM_PER_A,
            winding_resistance_ohm: DEFAULT_WINDING_RESISTANCE_OHM,
            supply_voltage_v: DEFAULT_SUPPLY_VOLTAGE_V,
            rotor_inertia_kg_m2: DEFAULT_ROTOR_INERTIA_KG_M2,
            wheel_inertia_kg_m2: DEFAULT_WHEEL_INERTIA_KG_M2,
            normal_force_n: DEFAULT_NORMAL_FORCE_N,
            driven_mass_kg: DEFAULT_DRIVEN_MASS_KG,
            encoder_ticks_per_rev: DEFAULT_ENCODER_TICKS_PER_REV,
            sample_rate_hz: DEFAULT_SAMPLE_RATE_HZ,
            filter: LowpassSpec::default(),
            dob_cutoff_rad_s: DEFAULT_DOB_CUTOFF_RAD_S,
            slip_min_speed_mps: DEFAULT_SLIP_MIN_SPEED_MPS,
            current_sensor_abs: false,
        }
    }
}

/// A wheel configuration that cannot describe a real wheel.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("wheel.{field}: {reason}")]
pub struct WheelConfigError {
    /// Field at fault.
    pub field: &'static str,
    /// What is wrong.
    pub reason: &'static str,
}

impl WheelConfig {
    /// Checks that every quantity is finite and physically meaningful.
    pub fn validate(&self) -> Result<(), WheelConfigError> {
        let positive = [
            ("wheel_radius_m", self.wheel_radius_m),
            ("gear_ratio", self.gear_ratio),
            ("gear_efficiency", self.gear_efficiency),
            ("torque_constant_nm_per_a", self.torque_constant_nm_per_a),
            ("winding_resistance_ohm", self.winding_resistance_ohm),
            ("supply_voltage_v", self.supply_voltage_v),
            ("rotor_inertia_kg_m2", self.rotor_inertia_kg_m2),
            ("normal_force_n", self.normal_force_n),
            ("driven_mass_kg", self.driven_mass_kg),
            ("sample_rate_hz", self.sample_rate_hz),
            ("dob_cutoff_rad_s", self.dob_cutoff_rad_s),
            ("slip_min_speed_mps", self.slip_min_speed_mps),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(WheelConfigError {
                    field,
                    reason: "must be a finite number above zero",
                });
            }
        }
        if !(self.wheel_inertia_kg_m2.is_finite() && self.wheel_inertia_kg_m2 >= 0.0) {
            return Err(WheelConfigError {
                field: "wheel_inertia_kg_m2",
                reason: "must be finite and not negative",
            });
        }
        if self.gear_efficiency > 1.0 {
            return Err(WheelConfigError {
                field: "gear_efficiency",
                reason: "must not exceed 1",
            });
        }
        if self.encoder_ticks_per_rev == 0 {
            return Err(WheelConfigError {
                field: "encoder_ticks_per_rev",
                reason: "must be above zero",
            });
        }
        Ok(())
    }

    /// Force at the tyre per motor amp, N/A.
    pub fn force_per_amp_n(&self) -> f32 {
        self.torque_constant_nm_per_a * self.gear_ratio * self.gear_efficiency / self.wheel_radius_m
    }

    /// Rotor and wheel inertia as a mass at the tyre, kg: what a wheel
    /// without ground contact still has to accelerate.
    pub fn rotating_mass_kg(&self) -> f32 {
        let gear = self.gear_ratio;
        (self.rotor_inertia_kg_m2 * gear * gear + self.wheel_inertia_kg_m2)
            / (self.wheel_radius_m * self.wheel_radius_m)
    }

    /// Back-EMF per wheel surface speed, V per m/s.
    pub fn back_emf_v_per_mps(&self) -> f32 {
        self.torque_constant_nm_per_a * self.gear_ratio / self.wheel_radius_m
    }

    /// Wheel travel per encoder tick, m.
    pub fn meters_per_tick(&self) -> f32 {
        core::f32::consts::TAU * self.wheel_radius_m / self.encoder_ticks_per_rev as f32
    }

    /// Sample period, s.
    pub fn sample_period_s(&self) -> f32 {
        1.0 / self.sample_rate_hz
    }

    /// This wheel sampled at `rate_hz`: the filter's band edges scale with
    /// the rate, so its taps (and its delay in samples) stay the same. A
    /// rate that is not a positive number leaves the wheel as it is.
    #[must_use]
    pub fn at_sample_rate(&self, rate_hz: f32) -> Self {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return *self;
        }
        let scale = f64::from(rate_hz) / self.filter.sample_rate_hz;
        let mut wheel = *self;
        wheel.sample_rate_hz = rate_hz;
        wheel.filter.sample_rate_hz = f64::from(rate_hz);
        wheel.filter.passband_edge_hz *= scale;
        wheel.filter.stopband_edge_hz *= scale;
        wheel
    }
}

/// Robot mass, kg (an ISePorto-class MSL robot).
pub const DEFAULT_ROBOT_MASS_KG: f32 = 30.0;
/// Yaw inertia about the centre of gravity, kg m^2.
pub const DEFAULT_YAW_INERTIA_KG_M2: f32 = 0.9;
/// Distance between the driven wheels' contact points, m.
pub const DEFAULT_TRACK_WIDTH_M: f32 = 0.4;
/// Rolling resistance of tyres and castors, share of the weight.
pub const DEFAULT_ROLLING_RESISTANCE: f32 = 0.02;
/// Distance from the driven axle forward to the castors, m.
pub const DEFAULT_CASTOR_OFFSET_M: f32 = 0.25;
/// Centre of gravity ahead of the driven axle, m.
pub const DEFAULT_CG_FORWARD_M: f32 = 0.075;
/// Height of the centre of gravity, m.
pub const DEFAULT_CG_HEIGHT_M: f32 = 0.1;

/// Distance of a moving arm's centre of mass from its pivot, m.
pub const DEFAULT_ARM_LENGTH_M: f32 = 0.3;
/// A moving arm's angle limit either side of centre, rad.
pub const DEFAULT_ARM_MAX_ANGLE_RAD: f32 = 1.0;
/// A moving arm's rate limit, rad/s.
pub const DEFAULT_ARM_MAX_RATE_RAD_S: f32 = 2.0;

/// The robot as its main computer knows it: what the robot-level
/// detectors need to balance both wheels' forces against the chassis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// Total mass, kg.
    pub mass_kg: f32,
    /// Yaw inertia about the centre of gravity, kg m^2.
    pub yaw_inertia_kg_m2: f32,
    /// Distance between the driven wheels' contact points, m.
    pub track_width_m: f32,
    /// Rolling resistance of tyres and castors, share of the weight.
    pub rolling_resistance: f32,
    /// Distance from the driven axle forward to the castors, m.
    pub castor_offset_m: f32,
    /// Centre of gravity ahead of the driven axle, m.
    pub cg_forward_m: f32,
    /// Height of the centre of gravity, m (sets the weight transfer).
    pub cg_height_m: f32,
    /// Mass of a moving arm (or ballast) that shifts the centre of gravity
    /// sideways, kg, part of `mass_kg`; 0: the robot has none, as an MSL robot.
    pub arm_mass_kg: f32,
    /// Distance of the arm's centre of mass from its pivot on the centre line, m.
    pub arm_length_m: f32,
    /// Arm angle limit either side of centre, rad.
    pub arm_max_angle_rad: f32,
    /// Arm rate limit, rad/s.
    pub arm_max_rate_rad_s: f32,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            mass_kg: DEFAULT_ROBOT_MASS_KG,
            yaw_inertia_kg_m2: DEFAULT_YAW_INERTIA_KG_M2,
            track_width_m: DEFAULT_TRACK_WIDTH_M,
            rolling_resistance: DEFAULT_ROLLING_RESISTANCE,
            castor_offset_m: DEFAULT_CASTOR_OFFSET_M,
            cg_forward_m: DEFAULT_CG_FORWARD_M,
            cg_height_m: DEFAULT_CG_HEIGHT_M,
            arm_mass_kg: 0.0,
            arm_length_m: DEFAULT_ARM_LENGTH_M,
            arm_max_angle_rad: DEFAULT_ARM_MAX_ANGLE_RAD,
            arm_max_rate_rad_s: DEFAULT_ARM_MAX_RATE_RAD_S,
        }
    }
}

impl RobotConfig {
    /// Checks that every quantity is finite and physically meaningful.
    pub fn validate(&self) -> Result<(), WheelConfigError> {
        let positive = [
            ("robot.mass_kg", self.mass_kg),
            ("robot.yaw_inertia_kg_m2", self.yaw_inertia_kg_m2),
            ("robot.track_width_m", self.track_width_m),
            ("robot.castor_offset_m", self.castor_offset_m),
        ];
        for (field, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(WheelConfigError {
                    field,
                    reason: "must be a finite number above zero",
                });
            }
        }
        let non_negative = [
            ("robot.rolling_resistance", self.rolling_resistance),
            ("robot.cg_height_m", self.cg_height_m),
            ("robot.arm_mass_kg", self.arm_mass_kg),
            ("robot.arm_length_m", self.arm_length_m),
            ("robot.arm_max_angle_rad", self.arm_max_angle_rad),
            ("robot.arm_max_rate_rad_s", self.arm_max_rate_rad_s),
        ];
        for (field, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(WheelConfigError {
                    field,
                    reason: "must be finite and not negative",
                });
            }
        }
        if !(self.cg_forward_m.is_finite()
            && (0.0..self.castor_offset_m).contains(&self.cg_forward_m))
        {
            return Err(WheelConfigError {
                field: "robot.cg_forward_m",
                reason: "must lie between the driven axle and the castors",
            });
        }
        Ok(())
    }

    /// Static normal load on one driven wheel, N.
    pub fn static_wheel_load_n(&self) -> f32 {
        self.mass_kg * GRAVITY_MPS2 * (self.castor_offset_m - self.cg_forward_m)
            / self.castor_offset_m
            / 2.0
    }

    /// Load one driven wheel gains per m/s^2 of forward acceleration, N s^2/m.
    pub fn load_transfer_n_per_mps2(&self) -> f32 {
        self.mass_kg * self.cg_height_m / self.castor_offset_m / 2.0
    }

    /// Whether the robot has a moving arm to shift its centre of gravity.
    pub fn has_arm(&self) -> bool {
        self.arm_mass_kg > 0.0
    }

    /// Load the right wheel gains (and the left loses) with the arm at
    /// `arm_angle_rad` (positive toward the right wheel), out of
    /// `axle_load_n` on both driven wheels, N: eq. 16 for the arm's
    /// moment `M x sin(theta)`, taken on the driven axle's share of the weight.
    pub fn arm_load_shift_n(&self, arm_angle_rad: f32, axle_load_n: f32) -> f32 {
        if !self.has_arm() || !arm_angle_rad.is_finite() {
            return 0.0;
        }
        let cg_right_m = self.arm_mass_kg * self.arm_length_m * arm_angle_rad.sin() / self.mass_kg;
        axle_load_n * cg_right_m / self.track_width_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_quantities_match_the_design_figures() {
        let wheel = WheelConfig::default();
        assert!((wheel.force_per_amp_n() - 8.154).abs() < 1e-3);
        assert!((wheel.rotating_mass_kg() - 1.456).abs() < 1e-3);
        assert!((wheel.back_emf_v_per_mps() - 9.06).abs() < 1e-3);
        // No-load speed at 24 V: 7580 rpm / 15 * 2 pi r = 2.65 m/s.
        assert!((wheel.supply_voltage_v / wheel.back_emf_v_per_mps() - 2.65).abs() < 0.01);
        // One tick per ms is 0.063 m/s.
        assert!((wheel.meters_per_tick() * 1000.0 - 0.0628).abs() < 1e-3);
        // Stall force is several times the traction limit (~100 N).
        let stall_force =
            wheel.supply_voltage_v / wheel.winding_resistance_ohm * wheel.force_per_amp_n();
        assert!(stall_force > 470.0 && stall_force < 700.0, "{stall_force}");
        wheel.validate().expect("defaults are valid");
    }

    #[test]
    fn invalid_wheels_name_the_field() {
        let mut wheel = WheelConfig {
            wheel_radius_m: 0.0,
            ..WheelConfig::default()
        };
        assert_eq!(wheel.validate().expect_err("zero").field, "wheel_radius_m");
        wheel = WheelConfig {
            gear_efficiency: 1.2,
            ..WheelConfig::default()
        };
        assert_eq!(
            wheel.validate().expect_err("over 1").field,
            "gear_efficiency"
        );
        wheel = WheelConfig {
            normal_force_n: f32::NAN,
            ..WheelConfig::default()
        };
        assert_eq!(wheel.validate().expect_err("nan").field, "normal_force_n");
    }
}
