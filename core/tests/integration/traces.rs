//! Synthetic node signals shaped like the DATCOS paper's figures: current and
//! wheel speed per millisecond, turned into ADC-quantised current with noise
//! and a 5000-tick encoder count, as a real node would sample them.

use datcos_core::config::WheelConfig;
use datcos_core::pipeline::{WheelOutput, WheelPipeline, WheelSample};
use datcos_core::thresholds::Thresholds;

/// Sample period of the node, s.
pub const DT_S: f32 = 0.001;
/// ADC step of a 12-bit converter over +-50 A, A.
const ADC_STEP_A: f32 = 100.0 / 4096.0;
/// Standard deviation of current noise, A.
const CURRENT_NOISE_A: f32 = 0.05;

/// A trace: per-millisecond current (A), wheel speed (m/s) and reference (m/s).
#[derive(Debug, Default, Clone)]
pub struct Trace {
    pub current_a: Vec<f32>,
    pub speed_mps: Vec<f32>,
    pub ref_mps: Vec<f32>,
}

impl Trace {
    /// Appends `ms` samples whose current, speed and reference are given as
    /// functions of the time since the segment began (s).
    pub fn segment(
        mut self,
        ms: usize,
        current: impl Fn(f32) -> f32,
        speed: impl Fn(f32) -> f32,
        reference: impl Fn(f32) -> f32,
    ) -> Self {
        for k in 0..ms {
            let t = k as f32 * DT_S;
            self.current_a.push(current(t));
            self.speed_mps.push(speed(t));
            self.ref_mps.push(reference(t));
        }
        self
    }

    /// Holds current, speed and reference for `ms`.
    pub fn hold(self, ms: usize, current_a: f32, speed_mps: f32, ref_mps: f32) -> Self {
        self.segment(ms, |_| current_a, |_| speed_mps, |_| ref_mps)
    }

    /// Last speed of the trace.
    pub fn last_speed(&self) -> f32 {
        self.speed_mps.last().copied().unwrap_or(0.0)
    }

    /// Last reference of the trace.
    pub fn last_ref(&self) -> f32 {
        self.ref_mps.last().copied().unwrap_or(0.0)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.current_a.len()
    }

    /// The node samples of this trace: noisy 12-bit current, encoder count.
    pub fn samples(&self) -> Vec<WheelSample> {
        let meters_per_tick = f64::from(WheelConfig::default().meters_per_tick());
        let mut noise = XorShift(0x9E37_79B9_7F4A_7C15);
        let mut position_m = 0.0_f64;
        (0..self.len())
            .map(|k| {
                position_m += f64::from(self.speed_mps[k]) * f64::from(DT_S);
                let noisy = self.current_a[k] + CURRENT_NOISE_A * noise.gaussian();
                WheelSample {
                    current_a: (noisy / ADC_STEP_A).round() * ADC_STEP_A,
                    encoder_ticks: (position_m / meters_per_tick).floor() as i32,
                    ref_mps: self.ref_mps[k],
                    ground_speed_mps: None,
                }
            })
            .collect()
    }

    /// A calm start from rest to this trace's first sample: a gentle ramp
    /// and a hold, so the filters have settled when the trace begins.
    fn with_calm_start(&self) -> (Self, usize) {
        let (current, speed, reference) = (self.current_a[0], self.speed_mps[0], self.ref_mps[0]);
        let ramp_ms = (speed.abs() / 1.25 * 1000.0) as usize;
        let mut start = Self::default()
            .segment(
                ramp_ms,
                |_| 3.0 * speed.signum(),
                |t| 1.25 * speed.signum() * t,
                |t| 1.25 * speed.signum() * t,
            )
            .hold(500, current, speed, reference);
        let prefix = start.len();
        start.current_a.extend(&self.current_a);
        start.speed_mps.extend(&self.speed_mps);
        start.ref_mps.extend(&self.ref_mps);
        (start, prefix)
    }

    /// Runs the trace through a fresh default pipeline in open loop (as the
    /// paper's tests drove the motors), after a calm start from rest,
    /// returning the outputs of the trace's own samples.
    pub fn run(&self, thresholds: &Thresholds) -> Vec<WheelOutput> {
        self.run_switched(thresholds, thresholds)
    }

    /// [`Self::run`] with the calm start under `before` and the trace's own
    /// samples under `after`, set as a coach's update is, between samples.
    pub fn run_switched(&self, before: &Thresholds, after: &Thresholds) -> Vec<WheelOutput> {
        let mut pipeline =
            WheelPipeline::new(&WheelConfig::default(), before).expect("pipeline builds");
        let (whole, prefix) = self.with_calm_start();
        let outputs: Vec<WheelOutput> = whole
            .samples()
            .iter()
            .enumerate()
            .map(|(k, sample)| {
                if k == prefix {
                    pipeline.set_thresholds(after).expect("valid thresholds");
                }
                pipeline.step(sample, DT_S)
            })
            .collect();
        let calm_start = &outputs[..prefix];
        assert!(
            calm_start.iter().all(|o| o.events.is_empty()),
            "the calm start raised events"
        );
        outputs[prefix..].to_vec()
    }
}

/// Small deterministic noise source.
pub struct XorShift(pub u64);

impl XorShift {
    fn next_unit(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Roughly standard normal (sum of uniforms).
    pub fn gaussian(&mut self) -> f32 {
        (0..12).map(|_| self.next_unit()).sum::<f32>() - 6.0
    }
}

/// Cruise: constant reference followed with the small current rolling needs.
pub fn cruise(ms: usize, speed_mps: f32) -> Trace {
    Trace::default().hold(ms, 1.5 * speed_mps.signum(), speed_mps, speed_mps)
}
