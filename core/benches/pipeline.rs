//! Per-wheel-sample cost of the whole DATCOS pipeline beside the naive
//! VESC-style speed-difference check, on the same recorded-like signal.
//!
//! Run: `cargo bench -p datcos-core --bench pipeline`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use datcos_core::baseline::SpeedDifferenceCheck;
use datcos_core::config::WheelConfig;
use datcos_core::pipeline::WheelPipeline;
use datcos_core::thresholds::Thresholds;

#[path = "common/trace.rs"]
mod trace;
use trace::{SAMPLES, samples};

fn per_sample(c: &mut Criterion) {
    let samples = samples();
    let mut group = c.benchmark_group("per_wheel_sample");
    group.throughput(Throughput::Elements(SAMPLES as u64));

    let mut pipeline =
        WheelPipeline::new(&WheelConfig::default(), &Thresholds::default()).expect("builds");
    group.bench_function("datcos_pipeline", |b| {
        b.iter(|| {
            for sample in &samples {
                black_box(pipeline.step(black_box(sample), 1e-3));
            }
        });
    });

    let mut without_ground = samples.clone();
    for sample in &mut without_ground {
        sample.ground_speed_mps = None;
    }
    let mut observer_only =
        WheelPipeline::new(&WheelConfig::default(), &Thresholds::default()).expect("builds");
    group.bench_function("datcos_pipeline_no_ground_speed", |b| {
        b.iter(|| {
            for sample in &without_ground {
                black_box(observer_only.step(black_box(sample), 1e-3));
            }
        });
    });

    let meters_per_tick = WheelConfig::default().meters_per_tick();
    let mut check = SpeedDifferenceCheck::default();
    group.bench_function("vesc_speed_difference_baseline", |b| {
        b.iter(|| {
            let mut last_ticks = samples[0].encoder_ticks;
            for sample in &samples {
                // The baseline too must turn ticks into speed.
                let speed = (sample.encoder_ticks - last_ticks) as f32 * meters_per_tick / 1e-3;
                last_ticks = sample.encoder_ticks;
                black_box(check.step(
                    black_box(speed),
                    black_box(sample.ground_speed_mps.unwrap_or(0.0)),
                    1e-3,
                ));
            }
        });
    });
    group.finish();
}

criterion_group!(benches, per_sample);
criterion_main!(benches);
