//! Stray samples, generated (proptest): the pipeline admits each sample
//! within physical bounds, and its stages take what it admitted as finite
//! (they debug-assert it, and these tests run with debug assertions). Any
//! mix of NaN, infinite, huge and tiny currents, references, ground speeds,
//! periods and normal forces, and wrapping encoder counts, leaves every
//! output finite, and the wheel's speed is followed again once the samples
//! are sane.

#![allow(clippy::unwrap_used)]

use datcos_core::config::WheelConfig;
use datcos_core::pipeline::{WheelOutput, WheelPipeline, WheelSample};
use datcos_core::thresholds::Thresholds;
use proptest::prelude::*;

/// A value a glitching sensor or a broken source could send.
fn stray(plausible: core::ops::Range<f32>) -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => plausible,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(-f32::MAX),
        1 => Just(f32::MIN_POSITIVE),
        1 => any::<f32>(),
    ]
}

fn period() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => Just(1e-3_f32),
        1 => 0.0002_f32..0.01,
        2 => stray(-1.0..1.0),
    ]
}

/// One sample, its period, and the normal force the main computer sets
/// before it (if it does).
fn step() -> impl Strategy<Value = (WheelSample, f32, Option<f32>)> {
    (
        stray(-30.0..30.0),
        any::<i32>(),
        stray(-3.0..3.0),
        prop::option::of(stray(-3.0..3.0)),
        period(),
        prop::option::of(stray(0.0..300.0)),
    )
        .prop_map(
            |(current_a, encoder_ticks, ref_mps, ground, dt_s, normal)| {
                (
                    WheelSample {
                        current_a,
                        encoder_ticks,
                        ref_mps,
                        ground_speed_mps: ground,
                    },
                    dt_s,
                    normal,
                )
            },
        )
}

/// Every number of `output`, named.
fn numbers(output: &WheelOutput) -> Vec<(&'static str, f32)> {
    let c = &output.command;
    let mut numbers = vec![
        ("raw_speed_mps", output.raw_speed_mps),
        ("di_a_per_s", output.di_a_per_s),
        ("mu_gradient", output.mu_gradient.unwrap_or(0.0)),
        ("optimal_slip", output.optimal_slip.unwrap_or(0.0)),
        ("ref_eff_mps", c.ref_eff_mps),
        ("current_cmd_a", c.current_cmd_a),
        ("voltage_cmd_v", c.voltage_cmd_v),
        ("p_term_a", c.p_term_a),
        ("i_term_a", c.i_term_a),
        ("current_limit_a", c.current_limit_a),
        ("accel_limit_mps2", c.accel_limit_mps2),
        ("slip_rate_per_min", c.slip_rate_per_min),
    ];
    if let Some(p) = output.protective {
        numbers.extend([
            ("protective.wheel_speed_mps", p.wheel_speed_mps),
            ("protective.ground_speed_mps", p.ground_speed_mps),
            ("protective.optimal_slip", p.optimal_slip),
            ("protective.contact_force_n", p.contact_force_n),
        ]);
    }
    for event in output.events.iter() {
        numbers.extend([
            ("event.severity", event.severity),
            ("event.duration_ms", event.duration_ms),
        ]);
    }
    numbers
}

fn check_finite(output: &WheelOutput) -> Result<(), TestCaseError> {
    prop_assert!(
        output.detector_input.is_finite(),
        "{:?}",
        output.detector_input
    );
    for (name, value) in numbers(output) {
        prop_assert!(value.is_finite(), "{name} = {value}");
    }
    Ok(())
}

proptest! {
    #[test]
    fn stray_samples_leave_every_output_finite_and_the_wheel_followed_after(
        steps in prop::collection::vec(step(), 1..200),
        magnitude_only in any::<bool>(),
    ) {
        let wheel = WheelConfig {
            current_sensor_abs: magnitude_only,
            ..WheelConfig::default()
        };
        let mut pipeline = WheelPipeline::new(&wheel, &Thresholds::default()).unwrap();
        let mut ticks = 0_i32;
        for (sample, dt_s, normal) in &steps {
            if let Some(normal) = normal {
                pipeline.set_normal_force_n(*normal);
            }
            ticks = sample.encoder_ticks;
            check_finite(&pipeline.step(sample, *dt_s))?;
        }
        // Then sane samples: 1 m/s at 1 kHz, from wherever the count was.
        let ticks_per_ms = 1e-3 / wheel.meters_per_tick();
        pipeline.set_normal_force_n(wheel.normal_force_n);
        let mut last = WheelOutput::default();
        for k in 1..=400 {
            let sample = WheelSample {
                current_a: 1.0,
                encoder_ticks: ticks.wrapping_add((k as f32 * ticks_per_ms).round() as i32),
                ref_mps: 1.0,
                ground_speed_mps: Some(1.0),
            };
            last = pipeline.step(&sample, 1e-3);
            check_finite(&last)?;
        }
        prop_assert!((last.speed_mps() - 1.0).abs() < 0.05, "{}", last.speed_mps());
        prop_assert!(last.slip_ratio().unwrap().abs() < 0.05, "{:?}", last.slip_ratio());
    }
}
