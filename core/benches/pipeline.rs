//! Per-wheel-sample cost of the whole DATCOS pipeline beside the naive
//! VESC-style speed-difference check, on the same recorded-like signal.
//!
//! Run: `cargo bench -p datcos-core --bench pipeline`

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use datcos_core::baseline::VescTractionControl;
use datcos_core::config::WheelConfig;
use datcos_core::pipeline::WheelPipeline;
use datcos_core::thresholds::Thresholds;

#[path = "common/trace.rs"]
mod trace;
use trace::{SAMPLES, run_baseline, run_pipeline, samples};

fn per_sample(c: &mut Criterion) {
    let samples = samples();
    let mut group = c.benchmark_group("per_wheel_sample");
    group.throughput(Throughput::Elements(SAMPLES as u64));

    let mut pipeline =
        WheelPipeline::new(&WheelConfig::default(), &Thresholds::default()).expect("builds");
    group.bench_function("datcos_pipeline", |b| {
        b.iter(|| run_pipeline(&mut pipeline, &samples));
    });

    let mut without_ground = samples.clone();
    for sample in &mut without_ground {
        sample.ground_speed_mps = None;
    }
    let mut observer_only =
        WheelPipeline::new(&WheelConfig::default(), &Thresholds::default()).expect("builds");
    group.bench_function("datcos_pipeline_no_ground_speed", |b| {
        b.iter(|| run_pipeline(&mut observer_only, &without_ground));
    });

    let mut check = VescTractionControl::default();
    group.bench_function("vesc_traction_control_baseline", |b| {
        b.iter(|| run_baseline(&mut check, &samples));
    });
    group.finish();
}

criterion_group!(benches, per_sample);
criterion_main!(benches);
