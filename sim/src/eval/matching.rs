//! Scoring one run: detected intervals matched against the true ones, per
//! event kind, for the node pipeline and for the baseline.
//!
//! The rules, strict on purpose:
//!
//! - **One to one.** Each true event is matched to at most one detection and
//!   each detection to at most one true event (a maximum matching, earliest
//!   detections first). A detection that fragments one event into several
//!   counts once as true and the rest as false; two wheels reporting one
//!   robot-level event count once.
//! - **In time.** A detection matches a true event of its kind on a
//!   compatible wheel (a robot-level event on either wheel) when it starts no
//!   earlier than [`EARLY_MS`] before the event and no later than the kind's
//!   deadline after the event's start ([`deadline_ms`]). A later detection is
//!   a miss and a false detection, not a hit with a long latency.
//!
//!   | kinds | deadline |
//!   |---|---|
//!   | `slip`, `braking_slip`, `line_crossing` | 50 ms |
//!   | `lateral_collision`, `reversal`, `wheel_lifted` | 150 ms |
//!   | `collision_landmark`, `collision_robot`, `blocking`, `pushed` | 300 ms |
//!   | `uneven_ground` | 600 ms |
//!
//! - **Traction losses another event entails** are neither required nor
//!   counted false, only where the physics makes the loss part of that
//!   event ([`entailed`]), from [`ENTAILED_LEAD_MS`] before it to
//!   [`ENTAILED_TAIL_MS`] after it:
//!   - on a lifted wheel (the same wheel): a wheel without load has no grip
//!     to lose, and lands spinning;
//!   - in a reversal of the same wheel: the reversal lasts, by its
//!     definition, until the wheel grips again;
//!   - in a collision with a landmark or a robot, a side hit, blocking or a
//!     push: the external force overcomes the wheels' grip, and the loss is
//!     that force's doing.
//!
//!   Uneven ground and field lines entail nothing: a slip there is a slip.
//! - **Not exercised.** A kind with no true event and no detection in a run
//!   or a sweep has no F1; it is reported as not exercised and averaged into
//!   nothing.
//!
//! Every unmatched detection that is not entailed is false; it counts per
//! minute where it falls in normal driving, away from every true event by
//! [`NORMAL_MARGIN_MS`].

use std::collections::BTreeMap;

use datcos_core::events::EventKind;

use crate::truth::Interval;

/// A detection may lead its event by this much, ms (filters and debouncing
/// of the truth make the edges soft).
pub const EARLY_MS: u64 = 50;
/// Normal driving is this far from every true event, ms.
pub const NORMAL_MARGIN_MS: u64 = 200;
/// A traction loss starting this long before an event that entails it is
/// still its, ms.
pub const ENTAILED_LEAD_MS: u64 = 50;
/// ... and this long after it ends (a wheel landing, or the grip returning
/// after a hit), ms.
pub const ENTAILED_TAIL_MS: u64 = 150;

/// How long after an event's true start a detection may start, ms.
pub fn deadline_ms(kind: EventKind) -> u64 {
    match kind {
        EventKind::Slip | EventKind::BrakingSlip | EventKind::LineCrossing => 50,
        EventKind::LateralCollision | EventKind::Reversal | EventKind::WheelLifted => 150,
        EventKind::CollisionLandmark
        | EventKind::CollisionRobot
        | EventKind::Blocking
        | EventKind::Pushed => 300,
        EventKind::UnevenGround => 600,
    }
}

/// Counts of one kind in one run, or summed over runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct KindCounts {
    /// True events that must be found.
    pub required: u32,
    /// Required true events found (each by its own detection).
    pub found: u32,
    /// Detections that matched a true event.
    pub true_detections: u32,
    /// Detections that matched none and are not entailed.
    pub false_detections: u32,
}

impl KindCounts {
    /// Adds another run's counts.
    pub fn add(&mut self, other: &Self) {
        self.required += other.required;
        self.found += other.found;
        self.true_detections += other.true_detections;
        self.false_detections += other.false_detections;
    }

    /// Whether the kind happened or was called at all.
    pub fn exercised(&self) -> bool {
        self.required + self.true_detections + self.false_detections > 0
    }

    /// Share of detections that were right; none without a detection.
    pub fn precision(&self) -> Option<f64> {
        let all = self.true_detections + self.false_detections;
        (all > 0).then(|| f64::from(self.true_detections) / f64::from(all))
    }

    /// Share of required events found; none without a required event.
    pub fn recall(&self) -> Option<f64> {
        (self.required > 0).then(|| f64::from(self.found) / f64::from(self.required))
    }

    /// Harmonic mean of precision and recall, `2 TP / (2 TP + FP + FN)`;
    /// none when the kind was not exercised.
    pub fn f1(&self) -> Option<f64> {
        if !self.exercised() {
            return None;
        }
        let tp = f64::from(self.found);
        let missed = f64::from(self.required - self.found);
        Some(2.0 * tp / (2.0 * tp + f64::from(self.false_detections) + missed))
    }
}

/// The score of one detector (pipeline or baseline) on one run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectorScore {
    /// Per kind.
    pub kinds: BTreeMap<EventKind, KindCounts>,
    /// Detection latencies from true onset per kind, ms (negative: early).
    pub latencies_ms: BTreeMap<EventKind, Vec<f64>>,
    /// False detections in normal driving.
    pub normal_false_alarms: u32,
    /// The false detections themselves, for tuning aids.
    pub false_alarms: Vec<Interval>,
    /// The true events missed.
    pub misses: Vec<Interval>,
}

/// Both detectors' scores on one run, with the time base.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RunScore {
    /// The node pipeline.
    pub pipeline: DetectorScore,
    /// The VESC-style baseline (its detections are traction losses).
    pub baseline: DetectorScore,
    /// Minutes of normal driving.
    pub normal_minutes: f64,
}

fn wheels_compatible(truth: &Interval, detection: &Interval) -> bool {
    truth.wheel.is_none() || detection.wheel.is_none() || truth.wheel == detection.wheel
}

/// Whether `detection` starts in time on a compatible wheel to find `truth`
/// (kind not compared).
pub fn in_time(truth: &Interval, detection: &Interval) -> bool {
    wheels_compatible(truth, detection)
        && detection.start_ms + EARLY_MS >= truth.start_ms
        && detection.start_ms <= truth.start_ms + deadline_ms(truth.kind)
}

/// Whether a true event of this kind makes the wheels' traction losses its own.
fn entails(kind: EventKind) -> bool {
    matches!(
        kind,
        EventKind::WheelLifted
            | EventKind::Reversal
            | EventKind::CollisionLandmark
            | EventKind::CollisionRobot
            | EventKind::LateralCollision
            | EventKind::Blocking
            | EventKind::Pushed
    )
}

/// Whether a traction loss (true or detected) is part of another true event.
pub fn entailed(interval: &Interval, truth: &[Interval]) -> bool {
    interval.kind.is_traction_loss()
        && truth.iter().any(|cause| {
            let same_wheel = match (cause.kind, cause.wheel, interval.wheel) {
                (EventKind::WheelLifted | EventKind::Reversal, Some(a), Some(b)) => a == b,
                _ => true,
            };
            entails(cause.kind)
                && same_wheel
                && interval.start_ms + ENTAILED_LEAD_MS >= cause.start_ms
                && interval.start_ms <= cause.end_ms + ENTAILED_TAIL_MS
        })
}

fn in_normal_driving(detection: &Interval, truth: &[Interval]) -> bool {
    !truth.iter().any(|t| {
        t.start_ms < detection.end_ms + NORMAL_MARGIN_MS
            && detection.start_ms < t.end_ms + NORMAL_MARGIN_MS
    })
}

/// A maximum one-to-one matching of `truths` to `detections` where
/// `fits(t, d)` allows a pair (Kuhn's augmenting paths; truths and
/// detections taken in time order, so ties go to the earliest detection).
/// Returns, per truth, the index of its detection.
fn assign(
    truths: &[Interval],
    detections: &[Interval],
    fits: impl Fn(&Interval, &Interval) -> bool,
) -> Vec<Option<usize>> {
    fn augment(
        t: usize,
        edges: &[Vec<usize>],
        seen: &mut [bool],
        owner: &mut [Option<usize>],
    ) -> bool {
        for &d in &edges[t] {
            if seen[d] {
                continue;
            }
            seen[d] = true;
            if owner[d].is_none_or(|other| augment(other, edges, seen, owner)) {
                owner[d] = Some(t);
                return true;
            }
        }
        false
    }
    let edges: Vec<Vec<usize>> = truths
        .iter()
        .map(|t| {
            (0..detections.len())
                .filter(|&d| fits(t, &detections[d]))
                .collect()
        })
        .collect();
    let mut owner: Vec<Option<usize>> = vec![None; detections.len()];
    for t in 0..truths.len() {
        let mut seen = vec![false; detections.len()];
        augment(t, &edges, &mut seen, &mut owner);
    }
    let mut by_truth = vec![None; truths.len()];
    for (d, t) in owner.iter().enumerate() {
        if let Some(t) = t {
            by_truth[*t] = Some(d);
        }
    }
    by_truth
}

fn by_start(mut intervals: Vec<Interval>) -> Vec<Interval> {
    intervals.sort_by_key(|i| (i.start_ms, i.kind.code()));
    intervals
}

/// Scores detections against the truth for one group of kinds that a
/// detection may stand for (one kind for the pipeline; every traction loss
/// for the baseline's slip call), adding into `out`.
fn score_group(
    truth: &[Interval],
    detected: &[Interval],
    group: &[EventKind],
    stands_for: &impl Fn(EventKind) -> Vec<EventKind>,
    out: &mut DetectorScore,
) {
    let truths = by_start(
        truth
            .iter()
            .filter(|t| group.contains(&t.kind) && !entailed(t, truth))
            .copied()
            .collect(),
    );
    let detections = by_start(
        detected
            .iter()
            .filter(|d| stands_for(d.kind).iter().any(|k| group.contains(k)))
            .copied()
            .collect(),
    );
    let assigned = assign(&truths, &detections, |t, d| {
        stands_for(d.kind).contains(&t.kind) && in_time(t, d)
    });
    let mut matched = vec![false; detections.len()];
    for &kind in group {
        let counts = out.kinds.entry(kind).or_default();
        let latencies = out.latencies_ms.entry(kind).or_default();
        for (t, d) in truths.iter().zip(&assigned) {
            if t.kind != kind {
                continue;
            }
            counts.required += 1;
            match d {
                Some(d) => {
                    counts.found += 1;
                    counts.true_detections += 1;
                    matched[*d] = true;
                    latencies.push(detections[*d].start_ms as f64 - t.start_ms as f64);
                }
                None => out.misses.push(*t),
            }
        }
    }
    for (d, was_matched) in detections.iter().zip(matched) {
        if was_matched || entailed(d, truth) {
            continue;
        }
        for &kind in group {
            if stands_for(d.kind).contains(&kind) {
                out.kinds.entry(kind).or_default().false_detections += 1;
            }
        }
        out.false_alarms.push(*d);
        if in_normal_driving(d, truth) {
            out.normal_false_alarms += 1;
        }
    }
}

/// Minutes of a run of `duration_ms` that are away from every true event.
pub fn normal_minutes(truth: &[Interval], duration_ms: u64) -> f64 {
    let mut spans: Vec<(u64, u64)> = truth
        .iter()
        .map(|t| {
            (
                t.start_ms.saturating_sub(NORMAL_MARGIN_MS),
                (t.end_ms + NORMAL_MARGIN_MS).min(duration_ms),
            )
        })
        .collect();
    spans.sort_unstable();
    let mut busy = 0;
    let mut cursor = 0;
    for (start, end) in spans {
        let start = start.max(cursor);
        if end > start {
            busy += end - start;
            cursor = end;
        }
    }
    duration_ms.saturating_sub(busy) as f64 / 60_000.0
}

/// Scores a run: the pipeline on every kind, the baseline on the traction losses.
pub fn score_run(
    truth: &[Interval],
    detected: &[Interval],
    baseline: &[Interval],
    duration_ms: u64,
) -> RunScore {
    let traction_losses: Vec<EventKind> = EventKind::ALL
        .into_iter()
        .filter(|k| k.is_traction_loss())
        .collect();
    let mut pipeline = DetectorScore::default();
    for kind in EventKind::ALL {
        score_group(truth, detected, &[kind], &|k| vec![k], &mut pipeline);
    }
    let mut base = DetectorScore::default();
    score_group(
        truth,
        baseline,
        &traction_losses,
        &|_| traction_losses.clone(),
        &mut base,
    );
    RunScore {
        pipeline,
        baseline: base,
        normal_minutes: normal_minutes(truth, duration_ms),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Side;

    fn interval(kind: EventKind, wheel: Option<Side>, start_ms: u64, end_ms: u64) -> Interval {
        Interval {
            kind,
            wheel,
            start_ms,
            end_ms,
        }
    }

    fn counts(score: &RunScore, kind: EventKind) -> (u32, u32, u32, u32) {
        let c = score.pipeline.kinds[&kind];
        (c.required, c.found, c.true_detections, c.false_detections)
    }

    const LEFT: Option<Side> = Some(Side::Left);

    #[test]
    fn perfect_detection_scores_one() {
        let truth = [interval(EventKind::Slip, LEFT, 1000, 1100)];
        let good = [interval(EventKind::Slip, LEFT, 1010, 1090)];
        let score = score_run(&truth, &good, &[], 10_000);
        assert_eq!(counts(&score, EventKind::Slip), (1, 1, 1, 0));
        assert_eq!(score.pipeline.kinds[&EventKind::Slip].f1(), Some(1.0));
        assert_eq!(score.pipeline.latencies_ms[&EventKind::Slip], vec![10.0]);
    }

    #[test]
    fn a_detection_after_its_kinds_deadline_is_a_miss_and_a_false_detection() {
        // Inside the event but 60 ms after its start: past the slip deadline.
        let truth = [interval(EventKind::Slip, LEFT, 1000, 1300)];
        let late = [interval(EventKind::Slip, LEFT, 1060, 1250)];
        let score = score_run(&truth, &late, &[], 10_000);
        assert_eq!(counts(&score, EventKind::Slip), (1, 0, 0, 1));
        assert_eq!(score.pipeline.kinds[&EventKind::Slip].f1(), Some(0.0));
        // The same lateness is in time for a push.
        let truth = [interval(EventKind::Pushed, None, 1000, 1300)];
        let late = [interval(EventKind::Pushed, None, 1060, 1250)];
        let score = score_run(&truth, &late, &[], 10_000);
        assert_eq!(counts(&score, EventKind::Pushed), (1, 1, 1, 0));
    }

    #[test]
    fn a_fragmented_detection_counts_once_and_the_rest_as_false() {
        let truth = [interval(EventKind::Slip, LEFT, 1000, 1100)];
        let fragments = [
            interval(EventKind::Slip, LEFT, 1005, 1030),
            interval(EventKind::Slip, LEFT, 1035, 1060),
        ];
        let score = score_run(&truth, &fragments, &[], 10_000);
        assert_eq!(counts(&score, EventKind::Slip), (1, 1, 1, 1));
        // Two wheels reporting one push: one right, one false.
        let truth = [interval(EventKind::Pushed, None, 1000, 2000)];
        let both = [
            interval(EventKind::Pushed, LEFT, 1100, 1900),
            interval(EventKind::Pushed, Some(Side::Right), 1120, 1900),
        ];
        let score = score_run(&truth, &both, &[], 5000);
        assert_eq!(counts(&score, EventKind::Pushed), (1, 1, 1, 1));
    }

    #[test]
    fn the_matching_is_maximal_not_greedy() {
        // A robot-level call fits both wheels' slips, a left call only the
        // left one: taking the earliest call for the left slip would leave
        // the right one unmatched.
        let truth = [
            interval(EventKind::Slip, LEFT, 1000, 1100),
            interval(EventKind::Slip, Some(Side::Right), 1010, 1100),
        ];
        let detected = [
            interval(EventKind::Slip, None, 1020, 1080),
            interval(EventKind::Slip, LEFT, 1030, 1080),
        ];
        let score = score_run(&truth, &detected, &[], 5000);
        assert_eq!(counts(&score, EventKind::Slip), (2, 2, 2, 0));
    }

    #[test]
    fn wrong_wheel_and_wrong_kind_do_not_match() {
        let truth = [interval(EventKind::Slip, LEFT, 1000, 1100)];
        let other_wheel = [interval(EventKind::Slip, Some(Side::Right), 1010, 1090)];
        assert_eq!(
            counts(&score_run(&truth, &other_wheel, &[], 5000), EventKind::Slip),
            (1, 0, 0, 1)
        );
        let other_kind = [interval(EventKind::LineCrossing, LEFT, 1010, 1090)];
        let score = score_run(&truth, &other_kind, &[], 5000);
        assert_eq!(counts(&score, EventKind::LineCrossing), (0, 0, 0, 1));
        assert_eq!(
            score.pipeline.kinds[&EventKind::LineCrossing].f1(),
            Some(0.0)
        );
        assert_eq!(score.pipeline.kinds[&EventKind::Slip].recall(), Some(0.0));
    }

    #[test]
    fn a_kind_neither_true_nor_called_is_not_exercised() {
        let score = score_run(&[], &[], &[], 5000);
        let c = score.pipeline.kinds[&EventKind::UnevenGround];
        assert!(!c.exercised());
        assert_eq!((c.f1(), c.precision(), c.recall()), (None, None, None));
    }

    #[test]
    fn losses_the_physics_entails_are_neither_required_nor_false() {
        for cause in [
            interval(EventKind::Reversal, LEFT, 1000, 1800),
            interval(EventKind::WheelLifted, LEFT, 1000, 1800),
            interval(EventKind::CollisionLandmark, None, 1000, 1800),
            interval(EventKind::Pushed, None, 1000, 1800),
        ] {
            let truth = [cause, interval(EventKind::BrakingSlip, LEFT, 1050, 1300)];
            let score = score_run(
                &truth,
                &[interval(EventKind::Slip, LEFT, 1400, 1500)],
                &[],
                5000,
            );
            assert_eq!(counts(&score, EventKind::BrakingSlip).0, 0, "{cause:?}");
            assert_eq!(counts(&score, EventKind::Slip).3, 0, "{cause:?}");
            assert_eq!(score.pipeline.normal_false_alarms, 0);
        }
        // A reversal of the other wheel entails nothing on this one.
        let truth = [
            interval(EventKind::Reversal, Some(Side::Right), 1000, 1800),
            interval(EventKind::BrakingSlip, LEFT, 1050, 1300),
        ];
        assert_eq!(
            counts(&score_run(&truth, &[], &[], 5000), EventKind::BrakingSlip).0,
            1
        );
    }

    #[test]
    fn uneven_ground_and_lines_entail_no_slip() {
        for cause in [
            interval(EventKind::UnevenGround, LEFT, 1000, 1800),
            interval(EventKind::LineCrossing, LEFT, 1000, 1100),
        ] {
            let truth = [cause, interval(EventKind::Slip, LEFT, 1150, 1300)];
            let score = score_run(&truth, &[], &[], 5000);
            assert_eq!(counts(&score, EventKind::Slip).0, 1, "{cause:?}");
        }
    }

    #[test]
    fn baseline_slip_calls_stand_for_every_traction_loss() {
        let truth = [interval(
            EventKind::BrakingSlip,
            Some(Side::Right),
            1000,
            1100,
        )];
        let calls = [
            interval(EventKind::Slip, Some(Side::Right), 1020, 1080),
            interval(EventKind::Slip, Some(Side::Right), 4000, 4050),
        ];
        let score = score_run(&truth, &[], &calls, 60_000);
        let braking = score.baseline.kinds[&EventKind::BrakingSlip];
        assert_eq!(
            (
                braking.found,
                braking.true_detections,
                braking.false_detections
            ),
            (1, 1, 1)
        );
        // The right call is not a false alarm for slip either.
        assert_eq!(score.baseline.kinds[&EventKind::Slip].false_detections, 1);
        assert_eq!(score.baseline.normal_false_alarms, 1);
    }

    #[test]
    fn normal_time_excludes_events_and_their_margins() {
        let truth = [interval(EventKind::Slip, LEFT, 1000, 1100)];
        let minutes = normal_minutes(&truth, 60_000);
        assert!((minutes - (60_000.0 - 500.0) / 60_000.0).abs() < 1e-12);
    }
}
