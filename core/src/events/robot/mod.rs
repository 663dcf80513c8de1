//! The robot level: the main computer sees both wheels at once and the
//! robot's build, and decides every reported event from them (paper sec. 3
//! and 4.11: the robot level knows the wheel configuration). Each node's
//! own detectors ([`super::EventBank`]) stay for its local traction
//! control; what the robot reports comes from here.
//!
//! Layout:
//! - [`chassis`]: the balance of both contact forces against the
//!   chassis, leaving the external force and yaw moment, and the loads.
//! - [`ground`]: the ground speed under each wheel from the chassis model.
//! - [`traction`]: per wheel `slip` and `braking_slip` against that ground;
//!   a loss on changed ground under both wheels at once is a `line_crossing`
//!   (not during or just after a reversal, whose force passes through zero).
//! - [`wheel`]: per wheel `wheel_lifted` and `reversal`.
//! - [`load`]: for the robot `pushed`, `blocking`, `collision_landmark` and
//!   `collision_robot`.
//! - [`lateral`]: for the robot `lateral_collision`, and pushes from the side.
//!
//! `uneven_ground` is the node's detector run here per wheel, judged only
//! while nothing else moves the wheel's force. [`RobotEventBank`] allocates
//! nothing per sample.

pub mod chassis;
pub mod ground;
pub mod lateral;
pub mod load;
pub mod traction;
pub mod wheel;

use super::contact::UnevenGroundDetector;
use super::{
    Action, Bounded, DetectorInput, EventBatch, EventKind, Holdoff, Level, Phase, WheelEvent,
    unit_severity,
};
use crate::config::RobotConfig;
use crate::thresholds::{DetectorDetail, RobotThresholds, Thresholds};
use chassis::{ChassisEstimate, ChassisObserver};
use ground::{GroundEstimate, GroundModel};
use lateral::{LateralDetector, LateralSignals};
use load::{LoadDetectors, LoadSignals};
use traction::{GripShown, TractionLossDetector, TractionPhase, TractionStep, WheelSignals};
use wheel::{LiftDetector, LiftSignals, ReversalDetector};

/// Where an event happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Site {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
    /// The whole robot.
    Both,
}

impl Site {
    /// The site of wheel `index` (0 left, 1 right).
    pub fn wheel(index: usize) -> Self {
        if index == 0 { Self::Left } else { Self::Right }
    }
}

/// What a robot-level detector is tuned by: the robot section and the
/// detectors' finer detail.
pub type RobotTuning<'a> = (&'a RobotThresholds, &'a DetectorDetail);

/// Most events the robot level reports in one sample; more are counted.
pub const MAX_ROBOT_EVENTS: usize = 16;

/// The events of one sample with their sites, in detection order.
pub type RobotEvents = Bounded<(Site, WheelEvent), MAX_ROBOT_EVENTS>;

/// A loss on changed ground waiting for the other wheel to tell a line
/// from a patch under one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PendingLoss {
    kind: EventKind,
    waited_ms: f32,
    severity: f32,
}

/// What one wheel reports of its traction.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct TractionReport {
    reported: Option<(EventKind, f32)>,
    pending: Option<PendingLoss>,
    /// A line crossing began here this recently, ms.
    line_age_ms: Option<f32>,
    peak_severity: f32,
    /// The loss was over this long ago; it is reported over once the
    /// merge window has passed without another.
    ending_ms: Option<f32>,
}

/// First-order low-pass filter.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct LowPass {
    value: f32,
}

impl LowPass {
    fn step(&mut self, input: f32, tau_ms: f32, dt_ms: f32) -> f32 {
        if input.is_finite() {
            self.value += (input - self.value) * (dt_ms / (tau_ms + dt_ms)).clamp(0.0, 1.0);
        }
        self.value
    }
}

/// What the chassis balance showed this sample, for the robot's own kinds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Balance {
    /// External force along the axis, filtered, N.
    force_n: f32,
    /// External yaw moment, filtered, N m.
    moment_nm: f32,
    /// Which wheels rolled with the chassis before this sample.
    trusted: [bool; 2],
}

/// The external force along the axis and the yaw moment, filtered alike.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct ExternalFilter {
    force_n: LowPass,
    moment_nm: LowPass,
}

impl ExternalFilter {
    /// Takes one sample of both; the filtered force and moment.
    fn step(&mut self, force_n: f32, moment_nm: f32, tau_ms: f32, dt_ms: f32) -> (f32, f32) {
        (
            self.force_n.step(force_n, tau_ms, dt_ms),
            self.moment_nm.step(moment_nm, tau_ms, dt_ms),
        )
    }

    /// The filtered force and moment.
    fn value(self) -> (f32, f32) {
        (self.force_n.value, self.moment_nm.value)
    }
}

/// Every robot-level detector.
#[derive(Debug, Clone)]
pub struct RobotEventBank {
    config: RobotConfig,
    chassis: ChassisObserver,
    estimate: ChassisEstimate,
    external: ExternalFilter,
    model_external: ExternalFilter,
    /// Both wheels rolled with the chassis at the last sample.
    both_trusted: bool,
    ground: GroundModel,
    traction: [TractionLossDetector; 2],
    reports: [TractionReport; 2],
    grip: GripShown,
    lifts: [LiftDetector; 2],
    reversals: [ReversalDetector; 2],
    /// Each wheel's reversal, held on for `reversal_spin_holdoff_ms`.
    reversal_holdoffs: [Holdoff; 2],
    uneven: [UnevenGroundDetector; 2],
    load: LoadDetectors,
    lateral: LateralDetector,
    slip_ratio: [f32; 2],
    rough: [bool; 2],
    model_alone_ms: f32,
}

fn event(kind: EventKind, phase: Phase, severity: f32, duration_ms: f32) -> WheelEvent {
    let (level, action) = match kind {
        EventKind::WheelLifted => (Level::Global, Action::StopMotor),
        EventKind::Reversal => (Level::Local, Action::RampReference),
        EventKind::UnevenGround => (Level::Local, Action::None),
        _ => (Level::Local, Action::ReduceReference),
    };
    WheelEvent {
        kind,
        phase,
        level,
        action,
        severity: unit_severity(severity),
        duration_ms: if phase == Phase::End {
            duration_ms
        } else {
            0.0
        },
    }
}

impl RobotEventBank {
    /// Fresh detectors for the robot `config` describes.
    pub fn new(config: RobotConfig) -> Self {
        Self {
            config,
            chassis: ChassisObserver::new(config),
            estimate: ChassisEstimate::default(),
            external: ExternalFilter::default(),
            model_external: ExternalFilter::default(),
            both_trusted: true,
            ground: GroundModel::new(config),
            traction: [
                TractionLossDetector::default(),
                TractionLossDetector::default(),
            ],
            reports: [TractionReport::default(); 2],
            grip: GripShown::default(),
            lifts: [LiftDetector::default(); 2],
            reversals: [ReversalDetector::default(); 2],
            reversal_holdoffs: [Holdoff::default(); 2],
            // Each wheel's disturbance force is its node's, worked out with
            // half the robot's mass.
            uneven: core::array::from_fn(|_| UnevenGroundDetector::new(config.mass_kg / 2.0)),
            load: LoadDetectors::new(config),
            lateral: LateralDetector::default(),
            slip_ratio: [0.0; 2],
            rough: [false; 2],
            model_alone_ms: 0.0,
        }
    }

    /// The robot this bank watches.
    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// What the chassis balance showed at the last step.
    pub fn chassis(&self) -> &ChassisEstimate {
        &self.estimate
    }

    /// Where the robot's moving arm is now, rad (positive toward the right
    /// wheel), for the loads of the next step.
    pub fn set_arm_angle_rad(&mut self, arm_angle_rad: f32) {
        self.chassis.set_arm_angle_rad(arm_angle_rad);
    }

    /// Each wheel's estimated slip ratio at the last step.
    pub fn slip_ratio(&self) -> [f32; 2] {
        self.slip_ratio
    }

    /// Each wheel's traction phase after the last step.
    pub fn traction_phases(&self) -> [TractionPhase; 2] {
        [self.traction[0].phase(), self.traction[1].phase()]
    }

    /// Runs every robot-level detector on one sample of the left and right
    /// wheel.
    pub fn step(&mut self, wheels: [&DetectorInput; 2], t: &Thresholds) -> RobotEvents {
        let rt = &t.robot;
        let mut out = RobotEvents::default();
        let dt_ms = wheels[0].dt_s * 1000.0;
        let balance = self.balance(wheels, rt, dt_ms);
        let ground = self.ground.step(
            wheels,
            balance.trusted,
            self.model_external.value(),
            rt.ground_track_ms,
            self.estimate.mass_scale,
        );
        let rolling = self.traction_kinds(wheels, &ground, t, &mut out);
        let slipping = !(rolling[0] && rolling[1]);
        let calm = self.calm(slipping, balance.force_n, rt);
        self.chassis.learn(wheels, calm, rt, &t.detectors);
        let touched = self.load.meeting_obstacle();
        let hit = self.lateral.is_active();
        self.robot_kinds(wheels, &balance, slipping, t, &mut out);
        // The obstacle's force leaves with it: held on in the model, it
        // drives the chassis away from the wheels once the robot backs off.
        if touched && !self.load.meeting_obstacle() {
            self.model_external = ExternalFilter::default();
        }
        // A side hit turns the chassis faster than the model, drawn by the
        // wheels it slides, can follow: once it is over, the wheels say
        // where the chassis is.
        if hit && !self.lateral.is_active() {
            self.put_model_on_wheels(wheels);
        }
        self.wheel_kinds(wheels, t, &mut out);
        out
    }

    /// Steps the chassis balance and filters what it leaves to the outside;
    /// the model's share only while both wheels roll with the chassis.
    fn balance(
        &mut self,
        wheels: [&DetectorInput; 2],
        rt: &RobotThresholds,
        dt_ms: f32,
    ) -> Balance {
        self.estimate = self.chassis.step(wheels);
        let e = self.estimate;
        let (force_n, moment_nm) = self.external.step(
            e.external_force_n,
            e.external_moment_nm,
            rt.external_filter_ms,
            dt_ms,
        );
        let trusted = [self.traction[0].trusted(), self.traction[1].trusted()];
        let both = trusted == [true, true];
        // Both wheels roll again after a loss: the force the model held
        // through it stood for the moment the loss began, and the push or
        // hit behind it is mostly over by now; held on, it drifts the model
        // into a second, false loss. A lasting force is learnt again.
        // A lifted wheel carries none of the load the balance gives it: what
        // the balance leaves to the outside then is the lift, not a force.
        let lifted = self.lifted();
        if (both && !self.both_trusted) || lifted {
            self.model_external = ExternalFilter::default();
        }
        self.both_trusted = both;
        if both && !lifted {
            self.model_external.step(
                e.external_force_n,
                e.external_moment_nm,
                rt.model_external_ms,
                dt_ms,
            );
        }
        Balance {
            force_n,
            moment_nm,
            trusted,
        }
    }

    /// Traction, wheel by wheel, then paired into lines; returns which
    /// wheels roll with the chassis after it.
    fn traction_kinds(
        &mut self,
        wheels: [&DetectorInput; 2],
        ground: &GroundEstimate,
        t: &Thresholds,
        out: &mut RobotEvents,
    ) -> [bool; 2] {
        let rt = &t.robot;
        let dt_s = wheels[0].dt_s;
        let dt_ms = dt_s * 1000.0;
        let mut mu = [0.0; 2];
        let mut model_lost = false;
        for i in 0..2 {
            let after_reversal = self.reversal_holdoffs[i].step(
                self.reversals[i].is_active(),
                t.detectors.reversal_spin_holdoff_ms,
                dt_ms,
            );
            let signals = self.wheel_signals(i, wheels[i], ground, dt_s);
            let step = self.traction[i].step(&signals, (rt, &t.detectors));
            mu[i] = step.mu;
            model_lost |= step.timed_out;
            self.slip_ratio[i] = step.slip_ratio;
            let mut step = step;
            if self.model_alone_ms >= rt.slip_model_alone_ms && self.traction[i].reset() {
                step.ended = true;
            }
            self.report_traction(i, step, after_reversal, dt_ms, rt, out);
        }
        self.pair_lines(dt_ms, rt.line_pair_ms, out);
        // With neither wheel rolling the model runs on the forces alone.
        self.model_alone_ms = if self.traction.iter().all(|d| !d.trusted()) {
            self.model_alone_ms + dt_ms
        } else {
            0.0
        };
        // A loss longer than any, or a lost wheel carrying less than any
        // sliding one does, is the model's drift (the yaw a single trusted
        // wheel cannot correct): the wheels say where it is.
        if model_lost || self.model_alone_ms >= rt.slip_model_alone_ms {
            self.put_model_on_wheels(wheels);
        }
        let rolling = [
            self.traction[0].phase() == TractionPhase::Rolling,
            self.traction[1].phase() == TractionPhase::Rolling,
        ];
        self.grip.step(mu, dt_s, rt.line_grip_memory_s);
        rolling
    }

    /// What wheel `i`'s traction detector reads against its ground, on the
    /// left wheel's clock `dt_s`.
    fn wheel_signals(
        &self,
        i: usize,
        w: &DetectorInput,
        ground: &GroundEstimate,
        dt_s: f32,
    ) -> WheelSignals {
        WheelSignals {
            dt_s,
            speed_mps: w.speed_mps,
            accel_mps2: w.accel_mps2,
            contact_force_n: w.contact_force_n,
            normal_n: self.estimate.normal_n[i],
            ground_mps: ground.ground_mps[i],
            ground_accel_mps2: ground.accel_mps2[i],
            rough: self.rough[i],
            lifted: self.lifted(),
        }
    }

    /// Puts the chassis model on the wheels' speeds, with no outside force
    /// held: what it drifted to no longer stands for the chassis.
    fn put_model_on_wheels(&mut self, wheels: [&DetectorInput; 2]) {
        self.ground.snap(wheels);
        self.model_external = ExternalFilter::default();
    }

    /// Whether a lift holds either wheel.
    fn lifted(&self) -> bool {
        self.lifts.iter().any(LiftDetector::is_active)
    }

    /// Calm: both wheels roll and nothing pushes, holds or lifts the robot;
    /// then the balance may learn its mass.
    fn calm(&self, slipping: bool, force_n: f32, rt: &RobotThresholds) -> bool {
        !slipping
            && !self.load.in_contact()
            && !self.lateral.is_active()
            && !self.lifted()
            && !self.rough.iter().any(|r| *r)
            && force_n.abs()
                < rt.release_share * rt.pushed_share * 2.0 * self.config.static_wheel_load_n()
    }

    /// The robot's own kinds: side hits, pushes, blocking and collisions.
    fn robot_kinds(
        &mut self,
        wheels: [&DetectorInput; 2],
        balance: &Balance,
        slipping: bool,
        t: &Thresholds,
        out: &mut RobotEvents,
    ) {
        let rt = &t.robot;
        let dt_s = wheels[0].dt_s;
        let e = self.estimate;
        let lateral = LateralSignals {
            dt_s,
            external_force_n: e.external_force_n,
            external_moment_nm: e.external_moment_nm,
            trusted: [
                balance.trusted[0] && !self.lifts[0].is_active(),
                balance.trusted[1] && !self.lifts[1].is_active(),
            ],
            contact: self.load.meeting_obstacle(),
        };
        if let Some(hit) = self.lateral.step(&lateral, &self.config, rt) {
            out.push((Site::Both, hit));
        }
        let ref_mps = 0.5 * (wheels[0].ref_mps + wheels[1].ref_mps);
        for load_event in self
            .load
            .step(
                &LoadSignals {
                    dt_s,
                    external_force_n: balance.force_n,
                    external_moment_nm: balance.moment_nm,
                    speed_mps: e.speed_mps,
                    ref_mps,
                    slipping,
                    side_push: self.lateral.side_push(rt),
                    landing: self
                        .lifts
                        .iter()
                        .any(|lift| lift.landed_ms() < rt.lifted_landing_ms),
                    wheels: [*wheels[0], *wheels[1]],
                },
                (&t.events, rt),
            )
            .into_iter()
            .flatten()
        {
            out.push((Site::Both, load_event));
        }
    }

    /// Each wheel's own kinds: lifts, reversals and uneven ground.
    fn wheel_kinds(&mut self, wheels: [&DetectorInput; 2], t: &Thresholds, out: &mut RobotEvents) {
        let rt = &t.robot;
        for (i, w) in wheels.into_iter().enumerate() {
            let lift = LiftSignals {
                own: w,
                other: wheels[1 - i],
                other_gripping: self.traction[1 - i].phase() == TractionPhase::Rolling,
                other_landed_ms: self.lifts[1 - i].landed_ms(),
            };
            if let Some(start) = self.lifts[i].step(&lift, &self.config, rt) {
                let phase = if start { Phase::Start } else { Phase::End };
                out.push((
                    Site::wheel(i),
                    event(EventKind::WheelLifted, phase, 1.0, 0.0),
                ));
            }
            let gripping = self.traction[i].phase() == TractionPhase::Rolling;
            if let Some(start) = self.reversals[i].step(w, (gripping, self.load.held()), rt) {
                let phase = if start { Phase::Start } else { Phase::End };
                let duration = self.reversals[i].duration_ms();
                out.push((
                    Site::wheel(i),
                    event(EventKind::Reversal, phase, duration / 1000.0, duration),
                ));
            }
            let disturbed = !gripping
                || self.lifts[i].is_active()
                || self.load.in_contact()
                || self.lateral.is_active();
            let mut batch = EventBatch::default();
            self.uneven[i].step(w, disturbed, (&t.events, &t.detectors), &mut batch);
            for e in batch.iter() {
                self.rough[i] = e.phase == Phase::Start;
                out.push((Site::wheel(i), *e));
            }
        }
    }

    /// Turns one wheel's traction step into reported losses: a new loss
    /// soon after the last one ended goes on as the same, a loss on changed
    /// ground waits for the other wheel, a loss is over once the merge
    /// window has passed. `after_reversal`: the wheel reverses, or did
    /// lately.
    fn report_traction(
        &mut self,
        i: usize,
        step: TractionStep,
        after_reversal: bool,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut RobotEvents,
    ) {
        let report = &mut self.reports[i];
        report.line_age_ms = report.line_age_ms.map(|age| age + dt_ms);
        if let Some(sign) = step.started {
            let kind = if sign > 0.0 {
                EventKind::Slip
            } else {
                EventKind::BrakingSlip
            };
            let severity = step.slip_ratio.abs();
            match report.reported {
                // Lost again soon after regaining grip: the same loss goes on.
                Some((reported, _))
                    if report.ending_ms.is_some()
                        && reported != EventKind::LineCrossing
                        && reported == kind =>
                {
                    report.ending_ms = None;
                }
                _ => {
                    if let Some((reported, duration)) = report.reported.take() {
                        out.push((
                            Site::wheel(i),
                            event(reported, Phase::End, report.peak_severity, duration),
                        ));
                    }
                    report.ending_ms = None;
                    report.peak_severity = severity;
                    // A reversing wheel's force turns through nothing, and
                    // after it the body still catches up with the wheel: the
                    // friction it lost at tells nothing of the ground.
                    if !after_reversal && self.grip.changed_ground(step.mu, rt) {
                        report.pending = Some(PendingLoss {
                            kind,
                            waited_ms: 0.0,
                            severity,
                        });
                    } else {
                        report.reported = Some((kind, 0.0));
                        out.push((Site::wheel(i), event(kind, Phase::Start, severity, 0.0)));
                    }
                }
            }
        }
        if let Some((_, duration)) = &mut report.reported {
            *duration += dt_ms;
            report.peak_severity = report.peak_severity.max(step.slip_ratio.abs());
        }
        Self::follow_slip_sign(report, &step, rt, Site::wheel(i), out);
        if step.ended {
            if let Some(pending) = report.pending.take() {
                // Too short to wait for the other wheel: a plain loss.
                report.reported = Some((pending.kind, 0.0));
                out.push((
                    Site::wheel(i),
                    event(pending.kind, Phase::Start, pending.severity, 0.0),
                ));
            }
            if report.reported.is_some() {
                report.ending_ms = Some(0.0);
            }
        }
        if let Some(ending) = &mut report.ending_ms {
            *ending += dt_ms;
            if *ending >= rt.slip_merge_ms {
                report.ending_ms = None;
                if let Some((kind, duration)) = report.reported.take() {
                    out.push((
                        Site::wheel(i),
                        event(kind, Phase::End, report.peak_severity, duration),
                    ));
                }
            }
        }
    }

    /// A wheel sliding on through its ground's speed (a reversal's spin
    /// overtaking the chassis still moving the old way) changes kind with
    /// its slip's sign: the lag it was becomes an overrun, or back. Only a
    /// wheel turning against its ground does so: elsewhere a changed sign
    /// is the ground estimate's drift after the loss.
    fn follow_slip_sign(
        report: &mut TractionReport,
        step: &TractionStep,
        rt: &RobotThresholds,
        site: Site,
        out: &mut RobotEvents,
    ) {
        let Some((reported, duration)) = report.reported else {
            return;
        };
        let now = if step.slip_ratio >= rt.slip_ratio_hard {
            EventKind::Slip
        } else if step.slip_ratio <= -rt.slip_ratio_hard {
            EventKind::BrakingSlip
        } else {
            return;
        };
        let sliding = step.phase == TractionPhase::Lost
            && step.counter_rotating
            && report.ending_ms.is_none();
        if !sliding || reported == now || reported == EventKind::LineCrossing {
            return;
        }
        out.push((
            site,
            event(reported, Phase::End, report.peak_severity, duration),
        ));
        let severity = step.slip_ratio.abs();
        report.peak_severity = severity;
        report.reported = Some((now, 0.0));
        out.push((site, event(now, Phase::Start, severity, 0.0)));
    }

    /// Resolves losses on changed ground: both wheels within the pairing
    /// window make a field line; one alone, once the window has passed, a
    /// plain loss (tape or a patch under one wheel).
    fn pair_lines(&mut self, dt_ms: f32, pair_ms: f32, out: &mut RobotEvents) {
        for i in 0..2 {
            let other = 1 - i;
            let Some(mut pending) = self.reports[i].pending else {
                continue;
            };
            let other_report = self.reports[other];
            let other_on_line = other_report.pending.is_some()
                || other_report.line_age_ms.is_some_and(|age| age <= pair_ms);
            if other_on_line {
                for side in [i, other] {
                    let report = &mut self.reports[side];
                    if let Some(p) = report.pending.take() {
                        report.reported = Some((EventKind::LineCrossing, 0.0));
                        report.line_age_ms = Some(0.0);
                        out.push((
                            Site::wheel(side),
                            event(EventKind::LineCrossing, Phase::Start, p.severity, 0.0),
                        ));
                    }
                }
                continue;
            }
            pending.waited_ms += dt_ms;
            if pending.waited_ms >= pair_ms {
                let report = &mut self.reports[i];
                report.pending = None;
                report.reported = Some((pending.kind, pending.waited_ms));
                out.push((
                    Site::wheel(i),
                    event(pending.kind, Phase::Start, pending.severity, 0.0),
                ));
            } else {
                self.reports[i].pending = Some(pending);
            }
        }
    }
}
