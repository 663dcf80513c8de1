//! The benchmarks' input: one second of one wheel at 1 kHz (a step,
//! slip-like surges, noise), shared by the criterion benchmark and the
//! instruction counts (`examples/per_sample.rs`).

use std::hint::black_box;

use datcos_core::baseline::VescTractionControl;
use datcos_core::config::WheelConfig;
use datcos_core::pipeline::{WheelOutput, WheelPipeline, WheelSample};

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

/// The whole pipeline over `samples`, each sample's output written where a
/// node's CAN encoder would read it.
pub fn run_pipeline(pipeline: &mut WheelPipeline, samples: &[WheelSample]) {
    let mut output = WheelOutput::default();
    for sample in samples {
        pipeline.step_into(black_box(sample), 1e-3, &mut output);
        black_box(&mut output);
    }
}

/// The baseline over `samples`; it too must turn ticks into speed.
pub fn run_baseline(check: &mut VescTractionControl, samples: &[WheelSample]) {
    let meters_per_tick = WheelConfig::default().meters_per_tick();
    let mut last_ticks = samples[0].encoder_ticks;
    for sample in samples {
        let speed = (sample.encoder_ticks - last_ticks) as f32 * meters_per_tick / 1e-3;
        last_ticks = sample.encoder_ticks;
        black_box(check.step(
            black_box(speed),
            black_box(sample.ground_speed_mps.unwrap_or(0.0)),
            black_box(sample.ref_mps),
        ));
    }
}
