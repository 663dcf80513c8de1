//! The robot's physical parameters, every one with its unit, defaulting to the
//! ISePorto-class figures of DESIGN.md section 3 and to the node description
//! of `datcos-core`, so the simulated plant and the node agree unless a
//! scenario says otherwise.

use datcos_core::config::{
    DEFAULT_GEAR_EFFICIENCY, DEFAULT_GEAR_RATIO, DEFAULT_ROTOR_INERTIA_KG_M2,
    DEFAULT_SUPPLY_VOLTAGE_V, DEFAULT_TORQUE_CONSTANT_NM_PER_A, DEFAULT_WHEEL_INERTIA_KG_M2,
    DEFAULT_WHEEL_RADIUS_M, DEFAULT_WINDING_RESISTANCE_OHM, GRAVITY_MPS2, RobotConfig, WheelConfig,
};
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s^2.
pub const GRAVITY: f64 = GRAVITY_MPS2 as f64;

/// The whole robot: chassis, drive train and sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParams {
    /// Chassis and load distribution.
    pub chassis: ChassisParams,
    /// Each driven wheel's motor.
    pub motor: MotorParams,
    /// Each driven wheel's gearbox and wheel.
    pub drive: DriveParams,
    /// The node's sensors and the external tracker.
    pub sensors: SensorParams,
    /// Physics integration rate, Hz (at least 10 kHz).
    pub integration_hz: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            chassis: ChassisParams::default(),
            motor: MotorParams::default(),
            drive: DriveParams::default(),
            sensors: SensorParams::default(),
            integration_hz: 20_000.0,
        }
    }
}

/// A planar differential chassis on two driven wheels and castors. The driven
/// axle is the origin of the robot frame (x forward, y left); the castors sit
/// ahead of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChassisParams {
    /// Total mass, kg (MSL robots weigh 20-40 kg).
    pub mass_kg: f64,
    /// Yaw inertia about the centre of gravity, kg m^2.
    pub yaw_inertia_kg_m2: f64,
    /// Distance between the driven wheels' contact points, m.
    pub track_width_m: f64,
    /// Distance from the driven axle forward to the castors, m.
    pub castor_offset_m: f64,
    /// Centre of gravity ahead of the driven axle, m.
    pub cg_forward_m: f64,
    /// Centre of gravity to the left of the centre line, m.
    pub cg_left_m: f64,
    /// Height of the centre of gravity, m (sets longitudinal weight transfer).
    pub cg_height_m: f64,
    /// Mass that can be moved sideways on an arm, kg; part of `mass_kg`
    /// (0: no arm, as an MSL robot).
    pub movable_mass_kg: f64,
    /// Distance of that mass from the arm's pivot on the centre line, m.
    pub arm_length_m: f64,
    /// Arm angle limit either side of centre, rad.
    pub arm_max_angle_rad: f64,
    /// Fastest the arm's actuator turns, rad/s.
    pub arm_rate_rad_s: f64,
    /// Rolling resistance of tyres and castors, share of the weight.
    pub rolling_resistance: f64,
    /// Distance from the driven axle to the bumper, m.
    pub bumper_forward_m: f64,
    /// Height at which side hits act, m (sets their roll load transfer).
    pub side_hit_height_m: f64,
}

impl Default for ChassisParams {
    fn default() -> Self {
        Self {
            mass_kg: 30.0,
            yaw_inertia_kg_m2: 0.9,
            track_width_m: 0.4,
            castor_offset_m: 0.25,
            // 70 % of the weight on the driven wheels, as the core's default normal force.
            cg_forward_m: 0.075,
            cg_left_m: 0.0,
            cg_height_m: 0.1,
            movable_mass_kg: 0.0,
            arm_length_m: f64::from(datcos_core::config::DEFAULT_ARM_LENGTH_M),
            arm_max_angle_rad: f64::from(datcos_core::config::DEFAULT_ARM_MAX_ANGLE_RAD),
            arm_rate_rad_s: f64::from(datcos_core::config::DEFAULT_ARM_MAX_RATE_RAD_S),
            rolling_resistance: 0.02,
            bumper_forward_m: 0.25,
            side_hit_height_m: 0.12,
        }
    }
}

/// A brushed DC motor (Maxon RE40 class) driven by a PWM H-bridge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorParams {
    /// Terminal resistance, ohm.
    pub resistance_ohm: f64,
    /// Terminal inductance, H.
    pub inductance_h: f64,
    /// Torque constant, N m/A (equal to the back-EMF constant in V s/rad).
    pub torque_constant_nm_per_a: f64,
    /// Rotor inertia, kg m^2.
    pub rotor_inertia_kg_m2: f64,
    /// Supply voltage, the PWM's limit, V.
    pub supply_voltage_v: f64,
    /// PWM frequency, Hz (sets the current ripple).
    pub pwm_hz: f64,
    /// Viscous friction at the motor shaft, N m s/rad.
    pub viscous_friction_nm_s: f64,
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            resistance_ohm: f64::from(DEFAULT_WINDING_RESISTANCE_OHM),
            inductance_h: 0.082e-3,
            torque_constant_nm_per_a: f64::from(DEFAULT_TORQUE_CONSTANT_NM_PER_A),
            rotor_inertia_kg_m2: f64::from(DEFAULT_ROTOR_INERTIA_KG_M2),
            supply_voltage_v: f64::from(DEFAULT_SUPPLY_VOLTAGE_V),
            pwm_hz: 20_000.0,
            viscous_friction_nm_s: 2.0e-6,
        }
    }
}

/// Gearbox and wheel of one driven axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveParams {
    /// Wheel radius, m.
    pub wheel_radius_m: f64,
    /// Motor turns per wheel turn.
    pub gear_ratio: f64,
    /// Gearbox efficiency, 0 to 1.
    pub gear_efficiency: f64,
    /// Wheel inertia about its axle, kg m^2.
    pub wheel_inertia_kg_m2: f64,
}

impl Default for DriveParams {
    fn default() -> Self {
        Self {
            wheel_radius_m: f64::from(DEFAULT_WHEEL_RADIUS_M),
            gear_ratio: f64::from(DEFAULT_GEAR_RATIO),
            gear_efficiency: f64::from(DEFAULT_GEAR_EFFICIENCY),
            wheel_inertia_kg_m2: f64::from(DEFAULT_WHEEL_INERTIA_KG_M2),
        }
    }
}

/// Where the node's ground-speed reading comes from, if anywhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroundSpeedSource {
    /// None, as on the robots of the DATCOS paper: no slip ratio.
    #[default]
    None,
    /// A free-rolling measuring wheel beside each driven wheel (the optimal-slip paper).
    FreeWheel,
}

/// The node's ADC and encoder, and the external tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Sample rate of current and encoder, Hz.
    pub sample_hz: f64,
    /// ADC resolution, bits.
    pub adc_bits: u32,
    /// ADC full scale, +- A.
    pub adc_range_a: f64,
    /// White noise on the current reading, standard deviation in A.
    pub adc_noise_a: f64,
    /// Whether the current sensor reads only the magnitude (as on the
    /// DATCOS paper's nodes): the node then takes the sign from its drive.
    pub current_abs: bool,
    /// Spread of the ADC sampling instant around the PWM centre, share of a
    /// PWM period: how much of the ripple shows in a sample.
    pub adc_phase_spread: f64,
    /// Encoder ticks per wheel turn.
    pub encoder_ticks_per_rev: u32,
    /// Ground speed reading for the slip ratio.
    pub ground_speed: GroundSpeedSource,
    /// Noise of the free-wheel ground speed, standard deviation in m/s.
    pub ground_speed_noise_mps: f64,
    /// Whether an external tracker reports the pose.
    pub pose_enabled: bool,
    /// External tracker frame rate, Hz.
    pub pose_hz: f64,
    /// External tracker position noise, standard deviation in m.
    pub pose_noise_m: f64,
    /// External tracker heading noise, standard deviation in rad.
    pub pose_heading_noise_rad: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        Self {
            sample_hz: 1000.0,
            adc_bits: 12,
            adc_range_a: 40.0,
            adc_noise_a: 0.05,
            current_abs: false,
            adc_phase_spread: 0.1,
            encoder_ticks_per_rev: datcos_core::config::DEFAULT_ENCODER_TICKS_PER_REV,
            ground_speed: GroundSpeedSource::None,
            ground_speed_noise_mps: 0.01,
            pose_enabled: false,
            pose_hz: 15.0,
            pose_noise_m: 0.02,
            pose_heading_noise_rad: 0.02,
        }
    }
}

/// The parameters do not describe a physical robot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("robot.{field}: {reason}")]
pub struct ParamsError {
    /// Dotted path of the parameter at fault.
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

fn positive(field: &'static str, value: f64) -> Result<(), ParamsError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ParamsError {
            field,
            reason: format!("must be a positive number, got {value}"),
        })
    }
}

fn non_negative(field: &'static str, value: f64) -> Result<(), ParamsError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ParamsError {
            field,
            reason: format!("must be zero or more, got {value}"),
        })
    }
}

impl RobotParams {
    /// Checks every parameter once, before a simulation starts.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let c = &self.chassis;
        positive("chassis.mass_kg", c.mass_kg)?;
        positive("chassis.yaw_inertia_kg_m2", c.yaw_inertia_kg_m2)?;
        positive("chassis.track_width_m", c.track_width_m)?;
        positive("chassis.castor_offset_m", c.castor_offset_m)?;
        positive("chassis.bumper_forward_m", c.bumper_forward_m)?;
        non_negative("chassis.cg_height_m", c.cg_height_m)?;
        non_negative("chassis.rolling_resistance", c.rolling_resistance)?;
        non_negative("chassis.side_hit_height_m", c.side_hit_height_m)?;
        non_negative("chassis.movable_mass_kg", c.movable_mass_kg)?;
        non_negative("chassis.arm_length_m", c.arm_length_m)?;
        non_negative("chassis.arm_max_angle_rad", c.arm_max_angle_rad)?;
        non_negative("chassis.arm_rate_rad_s", c.arm_rate_rad_s)?;
        if !(0.0..c.castor_offset_m).contains(&c.cg_forward_m) {
            return Err(ParamsError {
                field: "chassis.cg_forward_m",
                reason: "must lie between the driven axle and the castors".into(),
            });
        }
        if c.cg_left_m.abs() >= c.track_width_m / 2.0 {
            return Err(ParamsError {
                field: "chassis.cg_left_m",
                reason: "must lie between the driven wheels".into(),
            });
        }
        if c.movable_mass_kg >= c.mass_kg {
            return Err(ParamsError {
                field: "chassis.movable_mass_kg",
                reason: "must be less than the whole mass".into(),
            });
        }
        let m = &self.motor;
        positive("motor.resistance_ohm", m.resistance_ohm)?;
        positive("motor.inductance_h", m.inductance_h)?;
        positive("motor.torque_constant_nm_per_a", m.torque_constant_nm_per_a)?;
        positive("motor.rotor_inertia_kg_m2", m.rotor_inertia_kg_m2)?;
        positive("motor.supply_voltage_v", m.supply_voltage_v)?;
        positive("motor.pwm_hz", m.pwm_hz)?;
        non_negative("motor.viscous_friction_nm_s", m.viscous_friction_nm_s)?;
        let d = &self.drive;
        positive("drive.wheel_radius_m", d.wheel_radius_m)?;
        positive("drive.gear_ratio", d.gear_ratio)?;
        positive("drive.wheel_inertia_kg_m2", d.wheel_inertia_kg_m2)?;
        if !(d.gear_efficiency > 0.0 && d.gear_efficiency <= 1.0) {
            return Err(ParamsError {
                field: "drive.gear_efficiency",
                reason: "must be in (0, 1]".into(),
            });
        }
        let s = &self.sensors;
        positive("sensors.sample_hz", s.sample_hz)?;
        positive("sensors.adc_range_a", s.adc_range_a)?;
        non_negative("sensors.adc_noise_a", s.adc_noise_a)?;
        non_negative("sensors.adc_phase_spread", s.adc_phase_spread)?;
        non_negative("sensors.ground_speed_noise_mps", s.ground_speed_noise_mps)?;
        positive("sensors.pose_hz", s.pose_hz)?;
        non_negative("sensors.pose_noise_m", s.pose_noise_m)?;
        non_negative("sensors.pose_heading_noise_rad", s.pose_heading_noise_rad)?;
        if !(1..=24).contains(&s.adc_bits) {
            return Err(ParamsError {
                field: "sensors.adc_bits",
                reason: "must be 1 to 24".into(),
            });
        }
        if s.encoder_ticks_per_rev == 0 {
            return Err(ParamsError {
                field: "sensors.encoder_ticks_per_rev",
                reason: "must be at least 1".into(),
            });
        }
        if self.integration_hz < 10_000.0 || !self.integration_hz.is_finite() {
            return Err(ParamsError {
                field: "integration_hz",
                reason: "must be at least 10000".into(),
            });
        }
        if self.substeps() as f64 * s.sample_hz != self.integration_hz {
            return Err(ParamsError {
                field: "integration_hz",
                reason: "must be a whole multiple of sensors.sample_hz".into(),
            });
        }
        Ok(())
    }

    /// Physics steps per sensor sample.
    pub fn substeps(&self) -> u32 {
        (self.integration_hz / self.sensors.sample_hz)
            .round()
            .max(1.0) as u32
    }

    /// Static normal force on one driven wheel with the centre of gravity
    /// where it is, N.
    pub fn static_wheel_load_n(&self) -> f64 {
        let c = &self.chassis;
        c.mass_kg * GRAVITY * (c.castor_offset_m - c.cg_forward_m) / c.castor_offset_m / 2.0
    }

    /// Inertia of wheel, gearbox and rotor seen at the wheel axle, kg m^2.
    pub fn axle_inertia_kg_m2(&self) -> f64 {
        self.drive.wheel_inertia_kg_m2
            + self.motor.rotor_inertia_kg_m2 * self.drive.gear_ratio * self.drive.gear_ratio
    }

    /// The robot as its main computer knows it, as `datcos-core` takes it.
    pub fn robot_config(&self) -> RobotConfig {
        let c = &self.chassis;
        RobotConfig {
            mass_kg: c.mass_kg as f32,
            yaw_inertia_kg_m2: c.yaw_inertia_kg_m2 as f32,
            track_width_m: c.track_width_m as f32,
            rolling_resistance: c.rolling_resistance as f32,
            castor_offset_m: c.castor_offset_m as f32,
            cg_forward_m: c.cg_forward_m as f32,
            cg_height_m: c.cg_height_m as f32,
            arm_mass_kg: c.movable_mass_kg as f32,
            arm_length_m: c.arm_length_m as f32,
            arm_max_angle_rad: c.arm_max_angle_rad as f32,
            arm_max_rate_rad_s: c.arm_rate_rad_s as f32,
        }
    }

    /// The node description matching this robot, as `datcos-core` takes it.
    pub fn wheel_config(&self) -> WheelConfig {
        WheelConfig {
            wheel_radius_m: self.drive.wheel_radius_m as f32,
            gear_ratio: self.drive.gear_ratio as f32,
            gear_efficiency: self.drive.gear_efficiency as f32,
            torque_constant_nm_per_a: self.motor.torque_constant_nm_per_a as f32,
            winding_resistance_ohm: self.motor.resistance_ohm as f32,
            supply_voltage_v: self.motor.supply_voltage_v as f32,
            rotor_inertia_kg_m2: self.motor.rotor_inertia_kg_m2 as f32,
            wheel_inertia_kg_m2: self.drive.wheel_inertia_kg_m2 as f32,
            normal_force_n: self.static_wheel_load_n() as f32,
            driven_mass_kg: (self.chassis.mass_kg / 2.0) as f32,
            encoder_ticks_per_rev: self.sensors.encoder_ticks_per_rev,
            sample_rate_hz: self.sensors.sample_hz as f32,
            current_sensor_abs: self.sensors.current_abs,
            ..WheelConfig::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_match_the_core_node() {
        let params = RobotParams::default();
        params.validate().expect("defaults are physical");
        let node = params.wheel_config();
        let core = WheelConfig::default();
        assert!((node.normal_force_n - core.normal_force_n).abs() < 0.5);
        assert_eq!(node.gear_ratio, core.gear_ratio);
        assert_eq!(params.substeps(), 20);
    }

    #[test]
    fn unphysical_values_name_their_field() {
        let mut params = RobotParams::default();
        params.chassis.mass_kg = -1.0;
        assert_eq!(params.validate().unwrap_err().field, "chassis.mass_kg");
        let mut params = RobotParams::default();
        params.integration_hz = 5000.0;
        assert_eq!(params.validate().unwrap_err().field, "integration_hz");
        let mut params = RobotParams::default();
        params.chassis.cg_forward_m = 0.3;
        assert!(
            params
                .validate()
                .unwrap_err()
                .to_string()
                .contains("castors")
        );
    }
}
