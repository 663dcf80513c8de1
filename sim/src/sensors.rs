//! The node's sensors as on the real hardware: motor current through a
//! 12-bit ADC with white noise and the PWM ripple its sampling instant
//! catches, a 5000-tick quadrature encoder, an optional free measuring wheel
//! for ground speed, and an optional external tracker at 15 fps with about
//! 20 mm of noise. All noise comes from one seeded generator.

use datcos_core::pipeline::WheelSample;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::params::{GroundSpeedSource, RobotParams};
use crate::plant::Plant;
use crate::world::Side;

/// One sample of one node's sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeReading {
    /// Current from the ADC, A (its magnitude on a magnitude-only sensor).
    pub current_a: f32,
    /// The same reading with its sign: what a motor controller's own
    /// phase-current sensing gives, whatever the node's sensor, A.
    pub signed_current_a: f32,
    /// Encoder counter; it wraps like the hardware's.
    pub encoder_ticks: i32,
    /// Ground speed from a free measuring wheel, where fitted, m/s.
    pub ground_speed_mps: Option<f32>,
}

impl NodeReading {
    /// The pipeline's sample of this reading with the reference the node
    /// holds now.
    pub fn sample(&self, ref_mps: f32) -> WheelSample {
        WheelSample {
            current_a: self.current_a,
            encoder_ticks: self.encoder_ticks,
            ref_mps,
            ground_speed_mps: self.ground_speed_mps,
        }
    }
}

/// One frame of the external tracker, in the field frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseReading {
    /// Field x, m.
    pub x_m: f64,
    /// Field y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
}

/// Standard normal samples from the seeded generator.
#[derive(Debug, Clone)]
pub struct Noise {
    rng: Xoshiro256PlusPlus,
    normal: Normal<f64>,
}

impl Noise {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            // Mean 0 and deviation 1 are valid parameters.
            normal: Normal::new(0.0, 1.0).unwrap_or_else(|_| unreachable!()),
        }
    }

    /// A normal sample of deviation `sigma`.
    pub fn gaussian(&mut self, sigma: f64) -> f64 {
        sigma * self.normal.sample(&mut self.rng)
    }

    /// A uniform sample in `[-1, 1)`.
    pub fn symmetric(&mut self) -> f64 {
        self.rng.random_range(-1.0..1.0)
    }
}

/// The sensors of both nodes and the tracker.
#[derive(Debug, Clone)]
pub struct Sensors {
    params: RobotParams,
    noise: Noise,
    samples: u64,
    next_pose_s: f64,
}

impl Sensors {
    /// Sensors whose noise is drawn from `seed`.
    pub fn new(params: &RobotParams, seed: u64) -> Self {
        Self {
            params: *params,
            noise: Noise::new(seed),
            samples: 0,
            next_pose_s: 0.0,
        }
    }

    /// Reads one wheel's node now.
    pub fn read_node(&mut self, plant: &Plant, side: Side) -> NodeReading {
        let s = self.params.sensors;
        let m = self.params.motor;
        let wheel = plant.wheel(side);
        // Peak-to-peak ripple of a PWM bridge at duty d: V d (1 - d) / (L f).
        let duty = (wheel.voltage_v.abs() / m.supply_voltage_v).clamp(0.0, 1.0);
        let ripple_pp = m.supply_voltage_v * duty * (1.0 - duty) / (m.inductance_h * m.pwm_hz);
        let ripple =
            0.5 * ripple_pp * (s.adc_phase_spread * self.noise.symmetric()).clamp(-1.0, 1.0);
        let analog = wheel.current_a + ripple + self.noise.gaussian(s.adc_noise_a);
        let lsb = 2.0 * s.adc_range_a / f64::from(1_u32 << s.adc_bits);
        let code = |analog: f64| (analog.clamp(-s.adc_range_a, s.adc_range_a - lsb) / lsb).round();
        let signed = code(analog);
        let code = if s.current_abs {
            code(analog.abs())
        } else {
            signed
        };
        let ticks_per_rad = f64::from(s.encoder_ticks_per_rev) / std::f64::consts::TAU;
        let count = (wheel.angle_rad * ticks_per_rad).floor();
        // The hardware counter is 32 bits and wraps.
        let encoder_ticks = (count.rem_euclid(4_294_967_296.0) as u64 as u32) as i32;
        let ground_speed_mps = match s.ground_speed {
            GroundSpeedSource::None => None,
            GroundSpeedSource::FreeWheel => Some(
                (plant.contact(side).ground_mps + self.noise.gaussian(s.ground_speed_noise_mps))
                    as f32,
            ),
        };
        NodeReading {
            current_a: (code * lsb) as f32,
            signed_current_a: (signed * lsb) as f32,
            encoder_ticks,
            ground_speed_mps,
        }
    }

    /// Reads both nodes for one sample and, when a tracker frame is due, the pose.
    pub fn sample(&mut self, plant: &Plant) -> ([NodeReading; 2], Option<PoseReading>) {
        let nodes = [
            self.read_node(plant, Side::Left),
            self.read_node(plant, Side::Right),
        ];
        self.samples += 1;
        let s = self.params.sensors;
        let mut pose = None;
        if s.pose_enabled && plant.time_s() + 1e-9 >= self.next_pose_s {
            self.next_pose_s += 1.0 / s.pose_hz;
            let ch = plant.chassis();
            pose = Some(PoseReading {
                x_m: ch.x_m + self.noise.gaussian(s.pose_noise_m),
                y_m: ch.y_m + self.noise.gaussian(s.pose_noise_m),
                heading_rad: ch.heading_rad + self.noise.gaussian(s.pose_heading_noise_rad),
            });
        }
        (nodes, pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::friction::Surface;
    use crate::world::World;

    #[test]
    fn adc_quantises_to_twelve_bits_and_saturates() {
        let mut params = RobotParams::default();
        params.sensors.adc_noise_a = 0.0;
        params.sensors.adc_phase_spread = 0.0;
        let world = World::default();
        let plant = Plant::new(&params, Surface::default(), &world);
        let mut sensors = Sensors::new(&params, 1);
        let reading = sensors.read_node(&plant, Side::Left);
        assert_eq!(reading.current_a, 0.0);
        let lsb = 80.0 / 4096.0;
        let noisy = {
            let mut p = params;
            p.sensors.adc_noise_a = 1.0;
            let mut s = Sensors::new(&p, 2);
            (0..100)
                .map(|_| s.read_node(&plant, Side::Left).current_a)
                .collect::<Vec<_>>()
        };
        for value in &noisy {
            let steps = f64::from(*value) / lsb;
            assert!(
                (steps - steps.round()).abs() < 1e-3,
                "{value} is not on the ADC grid"
            );
        }
        let spread = noisy.iter().map(|v| v.abs()).fold(0.0_f32, f32::max);
        assert!(spread > 1.0 && spread < 5.0);
    }

    #[test]
    fn encoder_counts_5000_ticks_a_turn() {
        let params = RobotParams::default();
        let world = World::default();
        let mut plant = Plant::new(&params, Surface::default(), &world);
        let mut sensors = Sensors::new(&params, 1);
        let start = sensors.read_node(&plant, Side::Right).encoder_ticks;
        let dt = 1.0 / params.integration_hz;
        while plant.wheel(Side::Right).angle_rad < std::f64::consts::TAU {
            plant.step(&world, [6.0, 6.0], dt);
        }
        let end = sensors.read_node(&plant, Side::Right).encoder_ticks;
        let ticks = end.wrapping_sub(start);
        assert!((5000..5010).contains(&ticks), "{ticks} ticks");
    }

    #[test]
    fn tracker_reports_15_frames_a_second_with_20_mm_noise() {
        let mut params = RobotParams::default();
        params.sensors.pose_enabled = true;
        let world = World::default();
        let mut plant = Plant::new(&params, Surface::default(), &world);
        let mut sensors = Sensors::new(&params, 3);
        let dt = 1.0 / params.integration_hz;
        let mut xs = Vec::new();
        for _ in 0..10_000 {
            for _ in 0..params.substeps() {
                plant.step(&world, [0.0, 0.0], dt);
            }
            if let (_, Some(pose)) = sensors.sample(&plant) {
                xs.push(pose.x_m);
            }
        }
        // 10 s at 15 fps.
        assert!((149..=151).contains(&xs.len()), "{} frames", xs.len());
        let sd = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((0.015..0.025).contains(&sd), "noise {sd} m");
        let mut off = params;
        off.sensors.pose_enabled = false;
        assert!(Sensors::new(&off, 3).sample(&plant).1.is_none());
    }

    #[test]
    fn same_seed_same_noise() {
        let params = RobotParams::default();
        let world = World::default();
        let plant = Plant::new(&params, Surface::default(), &world);
        let mut a = Sensors::new(&params, 7);
        let mut b = Sensors::new(&params, 7);
        let mut c = Sensors::new(&params, 8);
        let ra: Vec<f32> = (0..50)
            .map(|_| a.read_node(&plant, Side::Left).current_a)
            .collect();
        let rb: Vec<f32> = (0..50)
            .map(|_| b.read_node(&plant, Side::Left).current_a)
            .collect();
        let rc: Vec<f32> = (0..50)
            .map(|_| c.read_node(&plant, Side::Left).current_a)
            .collect();
        assert_eq!(ra, rb);
        assert_ne!(ra, rc);
    }
}
