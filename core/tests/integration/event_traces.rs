//! One synthetic trace per event kind, shaped like the paper's figures
//! (sec. 4.1-4.10), through the whole pipeline: each must start its kind
//! inside the true interval and end it afterwards, and calm driving must
//! raise nothing.

use datcos_core::events::{EventKind, Level, Phase};
use datcos_core::pipeline::WheelOutput;
use datcos_core::thresholds::Thresholds;

use crate::traces::{Trace, cruise};

/// Linear interpolation from `a` to `b` over `span_s`.
fn ramp(a: f32, b: f32, t: f32, span_s: f32) -> f32 {
    a + (b - a) * (t / span_s).clamp(0.0, 1.0)
}

/// (time in ms, level) of every start and end of `kind`.
fn phases(outputs: &[WheelOutput], kind: EventKind, phase: Phase) -> Vec<(usize, Level)> {
    outputs
        .iter()
        .enumerate()
        .flat_map(|(ms, out)| {
            out.events
                .iter()
                .filter(move |e| e.kind == kind && e.phase == phase)
                .map(move |e| (ms, e.level))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Asserts that `kind` starts within `[from_ms, until_ms]` and ends after it started.
fn assert_detected(
    trace: &Trace,
    kind: EventKind,
    from_ms: usize,
    until_ms: usize,
) -> Vec<WheelOutput> {
    let outputs = trace.run(&Thresholds::default());
    let starts = phases(&outputs, kind, Phase::Start);
    let ends = phases(&outputs, kind, Phase::End);
    let first = starts
        .first()
        .unwrap_or_else(|| panic!("{kind:?} never started"));
    assert!(
        (from_ms..=until_ms).contains(&first.0),
        "{kind:?} started at {} ms, expected within {from_ms}..={until_ms}",
        first.0
    );
    assert!(
        ends.iter().any(|(ms, _)| *ms > first.0),
        "{kind:?} never ended after {} ms",
        first.0
    );
    outputs
}

fn acceleration_slip() -> Trace {
    // Step to 1.5 m/s; grip first, then 0.25 s of loss and recovery cycles.
    // Past the peak the grip falls a little (the current eases, the wheel
    // runs ahead at 9 m/s^2 more than the robot): a slip on the same ground.
    let mut trace =
        Trace::default()
            .hold(200, 0.0, 0.0, 0.0)
            .segment(150, |_| 11.0, |t| 3.0 * t, |_| 1.5);
    let v0 = trace.last_speed();
    for _ in 0..5 {
        let v = trace.last_speed();
        trace = trace
            .segment(
                25,
                |t| ramp(11.0, 10.2, t, 0.025),
                move |t| v + 9.0 * t,
                |_| 1.5,
            )
            .segment(
                25,
                |t| ramp(10.2, 11.0, t, 0.025),
                move |t| v + 0.225 - 6.0 * t,
                |_| 1.5,
            );
    }
    let v = trace.last_speed();
    assert!(v > v0);
    trace.segment(300, |_| 10.0, move |t| (v + 3.0 * t).min(1.5), |_| 1.5)
}

fn braking_slip() -> Trace {
    cruise(300, 1.2)
        .segment(
            50,
            |t| ramp(1.5, -10.0, t, 0.01),
            |t| (1.2 - 24.0 * t).max(0.0),
            |_| 0.0,
        )
        .segment(200, |t| ramp(-10.0, 0.0, t, 0.1), |_| 0.0, |_| 0.0)
}

fn blocking() -> Trace {
    cruise(300, 1.0)
        .segment(
            100,
            |t| ramp(1.5, 16.0, t, 0.1),
            |t| ramp(1.0, 0.1, t, 0.1),
            |_| 1.0,
        )
        .hold(900, 16.0, 0.1, 1.0)
        .segment(
            100,
            |t| ramp(16.0, 1.5, t, 0.1),
            |t| ramp(0.1, 1.0, t, 0.1),
            |_| 1.0,
        )
        .hold(200, 1.5, 1.0, 1.0)
}

fn pushed() -> Trace {
    // Under speed control the wheel holds its reference and brakes against
    // the push: -6 A is a 49 N push.
    cruise(300, 0.5)
        .segment(50, |t| ramp(1.5, -6.0, t, 0.05), |_| 0.5, |_| 0.5)
        .hold(350, -6.0, 0.5, 0.5)
        .segment(50, |t| ramp(-6.0, 1.5, t, 0.05), |_| 0.5, |_| 0.5)
        .hold(250, 1.5, 0.5, 0.5)
}

fn wheel_lifted() -> Trace {
    // Off the ground only the rotating mass (1.456 kg at the tyre) resists:
    // 1 A (8.15 N) accelerates it at 5.6 m/s^2.
    let a = 8.154 / 1.456;
    cruise(300, 1.0)
        .segment(80, |_| 1.0, move |t| 1.0 + a * t, |_| 1.0)
        .segment(80, |_| -1.0, move |t| 1.0 + a * 0.08 - a * t, |_| 1.0)
        .hold(300, 0.0, 1.0, 1.0)
        // Touch-down: the ground loads the wheel again.
        .segment(100, |_| 8.0, |_| 1.0, |_| 1.0)
        .hold(200, 1.5, 1.0, 1.0)
}

fn landmark_collision() -> Trace {
    cruise(300, 1.0)
        .segment(
            40,
            |t| ramp(1.5, 15.0, t, 0.04),
            |t| ramp(1.0, 0.0, t, 0.04),
            |_| 1.0,
        )
        .hold(600, 15.0, 0.0, 1.0)
        .segment(100, |t| ramp(15.0, 0.0, t, 0.05), |_| 0.0, |_| 0.0)
}

fn robot_collision() -> Trace {
    cruise(300, 1.0)
        .segment(
            40,
            |t| ramp(1.5, 12.0, t, 0.04),
            |t| ramp(1.0, 0.3, t, 0.04),
            |_| 1.0,
        )
        .segment(
            500,
            |t| ramp(12.0, 6.0, t, 0.5),
            |t| ramp(0.3, 0.95, t, 0.5),
            |_| 1.0,
        )
        .segment(
            100,
            |t| ramp(6.0, 1.5, t, 0.1),
            |t| ramp(0.95, 1.0, t, 0.1),
            |_| 1.0,
        )
        .hold(300, 1.5, 1.0, 1.0)
}

/// One wheel's view of a side hit; the robot level judges it with both
/// wheels (`events::robot`), so this trace only feeds the allocation test.
fn lateral_collision() -> Trace {
    cruise(400, 1.0)
        .segment(
            30,
            |t| 1.5 + 12.0 * (std::f32::consts::PI * t / 0.03).sin(),
            |t| 1.0 - 0.02 * (std::f32::consts::PI * t / 0.03).sin(),
            |_| 1.0,
        )
        .hold(400, 1.5, 1.0, 1.0)
}

fn reversal() -> Trace {
    cruise(300, 1.2)
        .segment(
            600,
            |t| if t < 0.5 { -15.0 } else { -2.0 },
            |t| ramp(1.2, -1.2, t, 0.6),
            |_| -1.2,
        )
        .hold(400, -1.5, -1.2, -1.2)
}

fn line_crossing() -> Trace {
    // A slow ramp the wheel follows at 33 N; over a line the grip collapses
    // for 40 ms, far below what this wheel has been carrying.
    let mut trace = cruise(300, 0.5).segment(300, |_| 4.0, |t| 0.5 + t, |t| 0.5 + t);
    let v = trace.last_speed();
    trace = trace
        .segment(
            20,
            |t| ramp(4.0, 0.5, t, 0.02),
            move |t| v + t + 7.5 * t,
            move |t| v + t,
        )
        .segment(
            20,
            |t| ramp(0.5, 4.0, t, 0.02),
            move |t| v + 0.02 + 0.15 + t - 7.5 * t,
            move |t| v + 0.02 + t,
        );
    let v = trace.last_speed();
    let r = trace.last_ref();
    trace.segment(400, |_| 4.0, move |t| v + t, move |t| r + t)
}

fn uneven_ground() -> Trace {
    let omega = std::f32::consts::TAU * 15.0;
    cruise(400, 1.0)
        .segment(
            600,
            move |t| 1.5 + 4.0 * (omega * t).sin(),
            move |t| 1.0 - 0.004 * (omega * t).cos(),
            |_| 1.0,
        )
        .hold(600, 1.5, 1.0, 1.0)
}

/// All traces one after another, for the allocation test.
pub fn every_kind_trace() -> Trace {
    let traces = [
        acceleration_slip(),
        braking_slip(),
        blocking(),
        pushed(),
        wheel_lifted(),
        landmark_collision(),
        robot_collision(),
        lateral_collision(),
        reversal(),
        line_crossing(),
        uneven_ground(),
    ];
    let mut all = Trace::default();
    for trace in traces {
        all.current_a.extend(trace.current_a);
        all.speed_mps.extend(trace.speed_mps);
        all.ref_mps.extend(trace.ref_mps);
    }
    all
}

#[test]
fn acceleration_slip_is_a_local_slip_caught_within_30_ms() {
    // A mild slip past the peak; the simulator's slips are caught in 11 ms median.
    let outputs = assert_detected(&acceleration_slip(), EventKind::Slip, 350, 380);
    assert!(
        phases(&outputs, EventKind::Slip, Phase::Start)
            .iter()
            .all(|(_, level)| *level == Level::Local)
    );
    // Traction control reacted: the reference it follows dropped below the command.
    let reacted = outputs[350..500]
        .iter()
        .any(|o| o.command.ref_eff_mps < o.ref_mps() - 0.1);
    assert!(reacted, "traction control reduced the reference");
}

#[test]
fn braking_slip_is_caught_when_the_wheel_locks() {
    assert_detected(&braking_slip(), EventKind::BrakingSlip, 300, 340);
}

#[test]
fn blocking_starts_local_and_becomes_global() {
    let outputs = assert_detected(&blocking(), EventKind::Blocking, 360, 480);
    let starts = phases(&outputs, EventKind::Blocking, Phase::Start);
    assert_eq!(starts.len(), 2, "{starts:?}");
    assert_eq!(starts[0].1, Level::Local);
    assert_eq!(starts[1].1, Level::Global);
    assert!(starts[1].0 - starts[0].0 >= 400);
    // The blocked wheel's current is capped while it lasts.
    let capped = outputs[starts[0].0 + 1].command.current_limit_a;
    assert_eq!(
        capped,
        Thresholds::default().traction.blocking_current_limit_a
    );
}

#[test]
fn being_pushed_is_a_global_event() {
    let outputs = assert_detected(&pushed(), EventKind::Pushed, 350, 500);
    assert!(
        phases(&outputs, EventKind::Pushed, Phase::Start)
            .iter()
            .all(|(_, level)| *level == Level::Global)
    );
}

#[test]
fn a_lifted_wheel_stops_its_motor_until_contact_returns() {
    let outputs = assert_detected(&wheel_lifted(), EventKind::WheelLifted, 300, 340);
    let start = phases(&outputs, EventKind::WheelLifted, Phase::Start)[0].0;
    assert!(outputs[start + 5].command.motor_stopped);
    let end = phases(&outputs, EventKind::WheelLifted, Phase::End)[0].0;
    assert!(
        end >= 760,
        "contact returns with the load at 760 ms, ended at {end}"
    );
}

#[test]
fn landmark_collision_is_told_apart_from_a_robot() {
    let outputs = assert_detected(
        &landmark_collision(),
        EventKind::CollisionLandmark,
        300,
        520,
    );
    assert!(phases(&outputs, EventKind::CollisionRobot, Phase::Start).is_empty());
    let outputs_robot = assert_detected(&robot_collision(), EventKind::CollisionRobot, 300, 520);
    assert!(phases(&outputs_robot, EventKind::CollisionLandmark, Phase::Start).is_empty());
    assert!(
        phases(&outputs, EventKind::CollisionLandmark, Phase::Start)
            .iter()
            .all(|(_, l)| *l == Level::Global)
    );
}

#[test]
fn reversal_lasts_until_traction_returns() {
    let outputs = assert_detected(&reversal(), EventKind::Reversal, 300, 305);
    let end = phases(&outputs, EventKind::Reversal, Phase::End)[0].0;
    let end_event = outputs[end]
        .events
        .iter()
        .find(|e| e.kind == EventKind::Reversal)
        .copied()
        .expect("end");
    assert!(
        end_event.duration_ms >= 550.0 && end_event.duration_ms <= 700.0,
        "{}",
        end_event.duration_ms
    );
}

#[test]
fn a_short_slip_on_a_slow_ramp_is_a_line_crossing() {
    let outputs = assert_detected(&line_crossing(), EventKind::LineCrossing, 600, 640);
    assert!(
        phases(&outputs, EventKind::Slip, Phase::Start).is_empty(),
        "not an acceleration slip"
    );
}

#[test]
fn new_thresholds_take_effect_at_once_their_time_constants_too() {
    // A recent peak that fades over seconds: the grip over the line is
    // still judged against the force carried before it, so no crossing.
    let mut slow_fade = Thresholds::default();
    slow_fade.detectors.recent_peak_s = 10.0;
    let crossings =
        |outputs: &[WheelOutput]| phases(outputs, EventKind::LineCrossing, Phase::Start).len();
    let trace = line_crossing();
    assert_eq!(crossings(&trace.run(&Thresholds::default())), 1);
    assert_eq!(crossings(&trace.run(&slow_fade)), 0);
    assert_eq!(
        crossings(&trace.run_switched(&Thresholds::default(), &slow_fade)),
        0
    );
}

#[test]
fn uneven_ground_is_a_fluctuating_contact_force() {
    assert_detected(&uneven_ground(), EventKind::UnevenGround, 420, 700);
}

#[test]
fn calm_driving_raises_no_event() {
    let trace = Trace::default()
        .hold(200, 0.0, 0.0, 0.0)
        .segment(800, |_| 3.0, |t| 1.25 * t, |t| 1.25 * t)
        .hold(3000, 1.5, 1.0, 1.0)
        .segment(800, |_| -1.0, |t| 1.0 - 1.25 * t, |t| 1.0 - 1.25 * t)
        .hold(500, 0.0, 0.0, 0.0);
    let outputs = trace.run(&Thresholds::default());
    let events: Vec<_> = outputs
        .iter()
        .enumerate()
        .flat_map(|(ms, o)| {
            o.events
                .iter()
                .map(move |e| (ms, e.kind, e.phase))
                .collect::<Vec<_>>()
        })
        .collect();
    assert!(events.is_empty(), "{events:?}");
}
