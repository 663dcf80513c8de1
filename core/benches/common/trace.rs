//! The benchmarks' input: one second of one wheel at 1 kHz (a step,
//! slip-like surges, noise), shared by the criterion benchmark and the
//! instruction counts (`examples/per_sample.rs`).

use datcos_core::config::WheelConfig;
use datcos_core::pipeline::WheelSample;

/// Samples per benchmark iteration: one second of one wheel at 1 kHz.
pub const SAMPLES: usize = 1000;

/// One second of driving with a step, a slip-like surge and noise, as node samples.
pub fn samples() -> Vec<WheelSample> {
    let meters_per_tick = f64::from(WheelConfig::default().meters_per_tick());
    let mut position_m = 0.0_f64;
    let mut state = 0x2545_F491_4F6C_DD1D_u64;
    (0..SAMPLES)
        .map(|k| {
            let t = k as f32 * 1e-3;
            let speed = if t < 0.2 {
                0.0
            } else {
                (3.0 * (t - 0.2)).min(1.5) + 0.2 * (40.0 * t).sin().max(0.0)
            };
            position_m += f64::from(speed) * 1e-3;
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = (state >> 40) as f32 / (1u64 << 24) as f32 - 0.5;
            WheelSample {
                current_a: if t < 0.2 {
                    0.0
                } else {
                    10.0 - 4.0 * (40.0 * t).sin().max(0.0)
                } + 0.1 * noise,
                encoder_ticks: (position_m / meters_per_tick).floor() as i32,
                ref_mps: if t < 0.2 { 0.0 } else { 1.5 },
                ground_speed_mps: Some(speed * 0.9),
            }
        })
        .collect()
}
