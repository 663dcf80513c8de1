//! datcos-sim end to end: determinism per seed, every built-in scenario
//! producing the events it stands for, the evaluation's figures, and the
//! pipeline's golden traces (`golden`).

mod golden;

use datcos_core::events::EventKind;
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::eval::traction::{Experiment, run_experiment};
use datcos_sim::scenario::{Scenario, builtin};
use datcos_sim::world::Side;

fn run(scenario: &Scenario, seed: u64) -> datcos_sim::closed_loop::Run {
    let thresholds = scenario.thresholds().expect("valid thresholds");
    run_scenario(scenario, &thresholds, seed).expect("runs")
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let scenario = builtin("braking").expect("exists");
    let a = run(&scenario, 7);
    let b = run(&scenario, 7);
    let c = run(&scenario, 8);
    assert_eq!(
        a.trace.wheels[0].raw_current_a,
        b.trace.wheels[0].raw_current_a
    );
    assert_eq!(a.trace.wheels[1].speed_mps, b.trace.wheels[1].speed_mps);
    assert_eq!(a.truth, b.truth);
    assert_eq!(a.detected, b.detected);
    assert_ne!(
        a.trace.wheels[0].raw_current_a,
        c.trace.wheels[0].raw_current_a
    );
}

#[test]
fn every_builtin_scenario_produces_its_true_events() {
    let expected: &[(&str, &[EventKind])] = &[
        ("acceleration", &[EventKind::Slip]),
        ("blocking", &[EventKind::Blocking]),
        ("pushed", &[EventKind::Pushed]),
        ("reversal", &[EventKind::Reversal]),
        ("braking", &[EventKind::BrakingSlip]),
        ("lateral_collision", &[EventKind::LateralCollision]),
        ("collision_landmark", &[EventKind::CollisionLandmark]),
        ("collision_robot", &[EventKind::CollisionRobot]),
        ("wheel_lifted", &[EventKind::WheelLifted]),
        ("line_crossing", &[EventKind::LineCrossing]),
        ("uneven_ground", &[EventKind::UnevenGround]),
        ("wheel_characteristics", &[EventKind::BrakingSlip]),
        ("vinyl_tape", &[EventKind::Slip]),
        (
            "match",
            &[
                EventKind::Reversal,
                EventKind::Pushed,
                EventKind::LateralCollision,
                EventKind::WheelLifted,
                EventKind::CollisionLandmark,
                EventKind::UnevenGround,
            ],
        ),
    ];
    for (name, kinds) in expected {
        let scenario = builtin(name).expect("exists");
        let truth = run(&scenario, 1).truth;
        for kind in *kinds {
            assert!(
                truth.iter().any(|t| t.kind == *kind),
                "{name} has no true {}: {truth:?}",
                kind.name()
            );
        }
    }
}

#[test]
fn a_lifted_wheel_loses_its_load_and_the_other_keeps_it() {
    let scenario = builtin("wheel_lifted").expect("exists");
    let run = run(&scenario, 1);
    let at = |ms: usize| {
        (
            run.trace.wheels[0].normal_n[ms],
            run.trace.wheels[1].normal_n[ms],
        )
    };
    let (left, right) = at(1800);
    assert!(left < 1.0, "left wheel still carries {left} N");
    assert!(right > 50.0, "right wheel carries only {right} N");
    let lifted = run
        .truth
        .iter()
        .find(|t| t.kind == EventKind::WheelLifted)
        .expect("a true lift");
    assert!(
        lifted.start_ms >= 1450 && lifted.end_ms <= 2300,
        "{lifted:?}"
    );
}

#[test]
fn traction_control_lowers_the_slip_on_the_way_to_two_metres_per_second() {
    let scenario = builtin("acceleration").expect("exists");
    let on = run_experiment(Experiment::Acceleration, &scenario, true, 1).expect("runs");
    let off = run_experiment(Experiment::Acceleration, &scenario, false, 1).expect("runs");
    let (on, off) = (
        on.accel_mean_slip.expect("reaches 2 m/s"),
        off.accel_mean_slip.expect("reaches 2 m/s"),
    );
    assert!(on < off, "mean slip with control {on}, without {off}");
}

#[test]
fn a_reversal_spin_through_the_ground_speed_turns_the_lag_into_an_overrun() {
    // Stepped from 1.2 to -1.2 m/s, the wheels first lag the chassis still
    // moving forward (braking), then spin backwards faster than it moves
    // (slip): the detected kind follows the truth's.
    let scenario = builtin("reversal").expect("exists");
    let mut flipped = 0;
    for seed in 1..=3 {
        let run = run(&scenario, seed);
        for wheel in [Side::Left, Side::Right] {
            let of = |intervals: &[datcos_sim::truth::Interval], kind| {
                intervals
                    .iter()
                    .filter(|i| i.kind == kind && i.wheel == Some(wheel))
                    .map(|i| (i.start_ms, i.end_ms))
                    .collect::<Vec<_>>()
            };
            let true_slips = of(&run.truth, EventKind::Slip);
            let found = of(&run.detected, EventKind::Slip);
            assert!(
                found
                    .iter()
                    .all(|&(start, end)| { true_slips.iter().any(|&(s, e)| start < e && s < end) }),
                "seed {seed}: a slip the wheel did not have: {found:?} vs {true_slips:?}"
            );
            let braking = of(&run.detected, EventKind::BrakingSlip);
            // The overrun takes over from the lag where the lag ends.
            flipped += usize::from(
                found
                    .iter()
                    .any(|&(start, _)| braking.iter().any(|&(_, end)| end == start)),
            );
        }
    }
    assert!(flipped >= 4, "{flipped} of 6 wheels told the overrun");
}

#[test]
fn a_wheel_spinning_up_after_a_reversal_slips_on_the_field_it_crosses_no_line() {
    // Generated reversals on plain field (training split): the loss as the
    // wheel takes up the new direction came at a friction far under the
    // grip shown before, which once made it a line crossing.
    for index in [183, 385, 450] {
        let scenario = generated(index);
        assert!(scenario.name.ends_with("reversal"), "{}", scenario.name);
        let run = run(&scenario, scenario.seed);
        assert!(
            !run.truth.iter().any(|t| t.kind == EventKind::LineCrossing),
            "{}: no line on its field",
            scenario.name
        );
        let lines: Vec<_> = run
            .detected
            .iter()
            .filter(|d| d.kind == EventKind::LineCrossing)
            .collect();
        assert!(lines.is_empty(), "{}: {lines:?}", scenario.name);
        let slips = |intervals: &[datcos_sim::truth::Interval]| {
            intervals
                .iter()
                .filter(|i| i.kind == EventKind::Slip)
                .count()
        };
        assert!(
            slips(&run.truth) > 0 && slips(&run.detected) > 0,
            "{}",
            scenario.name
        );
    }
}

/// Generated scenario `index` of the training split (base seed 1).
fn generated(index: u64) -> Scenario {
    generated_in(1, index)
}

/// Training scenarios `indices` of base seed 1, as `(base seed, index)`.
fn base_one(indices: &[u64]) -> Vec<(u64, u64)> {
    indices.iter().map(|&index| (1, index)).collect()
}

/// Generated scenario `index` of the training split with base seed `base`.
fn generated_in(base: u64, index: u64) -> Scenario {
    datcos_sim::generator::generate(datcos_sim::generator::Split::Train, base, index)
}

/// The pipeline's score on generated scenarios of the training split, each
/// `(base seed, index)`, with each scenario's name.
fn score_generated(
    scenarios: &[(u64, u64)],
) -> Vec<(String, datcos_sim::eval::matching::DetectorScore)> {
    scenarios
        .iter()
        .map(|&(base, index)| {
            let scenario = generated_in(base, index);
            let run = run(&scenario, scenario.seed);
            let score = datcos_sim::eval::matching::score_run(
                &run.truth,
                &run.detected,
                &run.baseline,
                run.trace.len() as u64,
            );
            (scenario.name, score.pipeline)
        })
        .collect()
}

/// Asserts that none of the generated training scenarios `indices` raises
/// a false detection of a kind `kinds` accepts.
fn assert_no_false_detections(indices: &[u64], kinds: impl Fn(EventKind) -> bool) {
    assert_no_false_detections_in(&base_one(indices), kinds);
}

/// [`assert_no_false_detections`] on `(base seed, index)` scenarios.
fn assert_no_false_detections_in(scenarios: &[(u64, u64)], kinds: impl Fn(EventKind) -> bool) {
    for (name, score) in score_generated(scenarios) {
        let false_ones: Vec<_> = score
            .false_alarms
            .iter()
            .filter(|d| kinds(d.kind))
            .collect();
        assert!(false_ones.is_empty(), "{name}: {false_ones:?}");
    }
}

/// Asserts that each true event of `kind` in the generated training
/// scenarios `indices` is found.
fn assert_none_missed(indices: &[u64], kind: EventKind) {
    for (name, score) in score_generated(&base_one(indices)) {
        let missed: Vec<_> = score.misses.iter().filter(|m| m.kind == kind).collect();
        assert!(missed.is_empty(), "{name}: {missed:?}");
    }
}

#[test]
fn a_wheel_sliding_on_after_a_hard_brake_broke_it_loose_is_a_braking_slip() {
    // Generated (training split): hard brakes whose wheels break loose at
    // the onset and slide on at a steady lag, far more than the chassis
    // model's error could make. Once taken for the model's error, as a
    // steady slip with nothing diverging is, and found late or not at all.
    assert_none_missed(&[293, 370], EventKind::BrakingSlip);
}

#[test]
fn a_reversal_spin_overtaking_a_slow_chassis_is_a_slip() {
    // Generated (training split): stepped reversals whose wheels spin the
    // new way past the chassis while it still creeps the old way under the
    // slip speed. The loss was once kept a braking slip until it ended, as
    // if the overrun needed both moving at that speed to be one.
    assert_none_missed(&[148, 533], EventKind::Slip);
}

#[test]
fn a_bounce_off_a_landmark_leaves_one_block() {
    // Generated (training split): walls met at speed, the robot bouncing
    // off and pressing on again while commanded into them. The press after
    // the bounce was once ended and started anew, one block reported twice.
    assert_no_false_detections(&[311, 515], |kind| kind == EventKind::Blocking);
}

#[test]
fn a_line_met_in_a_hard_brake_is_a_line_crossing() {
    // Generated (training split): brakes that begin on the field, the
    // wheels suspect of slipping before they reach the line. The grip they
    // carried while suspect once did not count as grip shown, so the loss
    // on the line was not told from a braking slip.
    assert_none_missed(&[212, 577], EventKind::LineCrossing);
}

#[test]
fn a_loss_over_leaves_no_held_force_to_raise_a_second_one() {
    // Generated (training split): a push that ends while the wheels slip,
    // and a side hit that makes a wheel slide. Once both wheels grip again,
    // the chassis model once kept the force of the loss's start and drifted
    // into another loss that the physics does not have.
    assert_no_false_detections(&[56, 134], EventKind::is_traction_loss);
}

#[test]
fn a_wheel_carrying_less_than_a_sliding_one_has_not_lost_traction() {
    // Generated (training split): walls and pushes after which a wheel,
    // taken as lost, carried a friction of a few hundredths for most of the
    // loss, its true slip under 0.02, while the chassis model put its
    // ground far from it. A sliding wheel carries the friction of sliding
    // (0.1 or more on any field): these were the model's drift.
    assert_no_false_detections(&[205, 228, 257, 311], EventKind::is_traction_loss);
}

#[test]
fn an_obstacle_left_behind_leaves_no_force_in_the_chassis_model() {
    // Generated (training split): walls the robot pressed against, then
    // backed off. The chassis model once kept the wall's force after the
    // contact ended, drove the chassis away from both wheels and took the
    // gap for a loss (on changed ground, since they carried little).
    assert_no_false_detections(&[82, 161, 241, 304], EventKind::is_traction_loss);
}

#[test]
fn a_lifted_wheel_teaches_the_chassis_model_no_force() {
    // Generated (training split): lifts while cruising. The balance gives a
    // lifted wheel its load, so it showed the lift as an outside force
    // and moment; learnt by the chassis model, they turned it away from the
    // wheel once it landed and raised a braking slip at the next brake.
    assert_no_false_detections(&[206, 218, 389], EventKind::is_traction_loss);
}

#[test]
fn a_side_hit_over_leaves_the_chassis_model_on_the_wheels() {
    // Generated (training split): side hits that spin the robot. The
    // chassis model, drawn by a wheel the hit slid, kept a turn the chassis
    // no longer had after the hit and took the gap for a loss on the other
    // wheel for up to half a second.
    assert_no_false_detections(&[8, 315, 420, 496], EventKind::is_traction_loss);
}

#[test]
fn a_contact_over_before_it_was_judged_is_no_collision() {
    // Generated (training split): lifted wheels landing and a side hit,
    // whose jolt the load detector took for an impact and released before
    // the window judged it. The window once reported a collision with a
    // robot anyway, over in the sample it began.
    assert_no_false_detections(&[348, 374, 472], |kind| {
        matches!(
            kind,
            EventKind::CollisionRobot | EventKind::CollisionLandmark
        )
    });
}

#[test]
fn a_wheel_lifted_or_landing_meets_no_obstacle() {
    // Generated (training split, base seeds 1-3): lifts and side hits that
    // lift a wheel. The balance shows the lift and the landing's slide as
    // a jolt, once taken for an impact on an obstacle: a blocking and a
    // collision with a robot that was not there.
    assert_no_false_detections_in(&[(1, 221), (2, 235), (2, 355), (3, 525)], |kind| {
        matches!(
            kind,
            EventKind::Blocking | EventKind::CollisionRobot | EventKind::CollisionLandmark
        )
    });
}

#[test]
fn the_end_of_a_hard_acceleration_is_no_push() {
    // Generated (training split): hard starts and reversals whose wheels
    // creep 10-20 % ahead of the chassis. When the command stops rising,
    // the chassis catches up with its wheels while their force falls, and
    // the balance, reading the chassis from the wheels, shows a force
    // against the motion for some 150 ms: once taken for a push from the
    // front.
    assert_no_false_detections(&[46, 57, 238, 255, 330], |kind| kind == EventKind::Pushed);
}

#[test]
fn a_robot_backing_off_a_wall_it_hit_is_neither_pushed_nor_reversing() {
    // Into a wall at 1 m/s, pressing on it, then told to back off: the wall
    // presses back until the robot leaves it (no push from the front), the
    // wheels spinning on it turn round with a chassis that never moved the
    // other way (no reversal), and driving away blocks nothing.
    let scenario = Scenario::from_toml(
        r#"
name = "back_off_a_wall"
duration_s = 3.5

[world.wall]
x_m = 1.2

[[script]]
at_s = 0.2
body = { speed_mps = 1.0 }
ramp_s = 0.3

[[script]]
at_s = 2.0
body = { speed_mps = -0.8 }
ramp_s = 0.3
"#,
    )
    .expect("a valid scenario");
    for seed in 1..=3 {
        let run = run(&scenario, seed);
        let kinds = |intervals: &[datcos_sim::truth::Interval], kind| {
            intervals.iter().filter(|i| i.kind == kind).count()
        };
        assert_eq!(kinds(&run.truth, EventKind::CollisionLandmark), 1);
        let backing_off_ms = 2000;
        assert!(
            !run.detected
                .iter()
                .any(|i| i.kind == EventKind::Blocking && i.start_ms >= backing_off_ms),
            "seed {seed}: blocking while backing off in {:?}",
            run.detected
        );
        for kind in [EventKind::Pushed, EventKind::Reversal] {
            assert_eq!(kinds(&run.truth, kind), 0, "seed {seed}: true {kind:?}");
            assert_eq!(
                kinds(&run.detected, kind),
                0,
                "seed {seed}: {kind:?} in {:?}",
                run.detected
            );
        }
    }
}

#[test]
fn the_identified_friction_gradient_has_the_curves_sign_through_a_manoeuvre() {
    // Generated (training split, with a free measuring wheel): a brake, a
    // reversal, a lift and two low-grip patches. Under the speed loop the
    // slip and the friction once moved against each other from sample to
    // sample, and the gradient fitted to them had the true sign in about
    // half of these scenarios' gated samples (0.49).
    let mut samples = datcos_sim::eval::optimal_slip::OptimalSlipSamples::default();
    for index in [13, 14, 15, 31, 33] {
        let scenario = generated(index);
        samples.merge(&run(&scenario, scenario.seed).optimal_slip);
    }
    let figures = samples.figures();
    let gated: u64 = figures.iter().map(|f| f.gated_samples).sum();
    let agreed: f64 = figures
        .iter()
        .map(|f| f.sign_agreement.unwrap_or(0.0) * f.gated_samples as f64)
        .sum();
    assert!(gated > 5_000, "{figures:?}");
    let share = agreed / gated as f64;
    assert!(share > 0.8, "{share}: {figures:?}");
}

#[test]
fn the_optimal_slip_loop_keeps_the_tape_run_on_its_path() {
    use datcos_core::traction::TractionMode;
    use datcos_sim::eval::modes::run_modes;
    let scenario = builtin("tape_straight").expect("exists");
    let thresholds = scenario.thresholds().expect("valid thresholds");
    let figures = run_modes(&scenario, &thresholds, 1).expect("runs");
    let of = |mode: TractionMode| {
        figures
            .iter()
            .find(|(m, _)| *m == mode)
            .map(|(_, f)| *f)
            .expect("every mode ran")
    };
    let (off, optimal) = (of(TractionMode::Off), of(TractionMode::OptimalSlip));
    // The left wheel spins on the tape and the robot turns off its line;
    // low select holds it near its optimal slip with both wheels scaled.
    assert!(
        optimal.path_deviation_m < 0.5 * off.path_deviation_m,
        "{optimal:?} against {off:?}"
    );
    assert!(optimal.peak_slip[0] < off.peak_slip[0], "{optimal:?}");
    assert!(optimal.limited_share > 0.0);
    // Without the loop nothing is limited.
    assert_eq!(off.limited_share, 0.0);
    assert_eq!(of(TractionMode::Datcos).limited_share, 0.0);
}

#[test]
fn the_arm_leans_toward_the_wheel_on_the_slippery_patch() {
    use datcos_core::traction::TractionMode;
    let mut scenario = builtin("patch_turning").expect("exists");
    scenario.robot.chassis.movable_mass_kg = 4.0;
    let mut thresholds = scenario.thresholds().expect("valid thresholds");
    TractionMode::OptimalSlip.apply(&mut thresholds.traction);
    let run = run_scenario(&scenario, &thresholds, 1).expect("runs");
    // The outer right wheel is on line marking from 2.5 s to 3.5 s: the arm
    // turns toward it (positive) and back to centre once both grip alike.
    let at = |t_s: f64| run.trace.arm_angle_rad[(t_s * 1000.0) as usize];
    let on_patch = (2600..3500).map(|ms| run.trace.arm_angle_rad[ms]);
    let most = on_patch.fold(f32::MIN, f32::max);
    assert!(most > 0.05, "arm at most {most} rad on the patch");
    assert!(at(2.0).abs() < most, "{} before the patch", at(2.0));
    // Off, it never moves.
    TractionMode::Datcos.apply(&mut thresholds.traction);
    let still = run_scenario(&scenario, &thresholds, 1).expect("runs");
    assert!(still.trace.arm_angle_rad.iter().all(|a| *a == 0.0));
}
