//! Scoring one run: detected intervals matched against the true ones, per
//! event kind, for the node pipeline and for the baseline.
//!
//! A detection matches a true event of its kind on a compatible wheel (a
//! robot-level event matches either wheel) when it starts no earlier than
//! [`EARLY_MS`] before the event and no later than [`LATE_MS`] after its end.
//! Traction losses during another event (a reversal, a push, a collision, a
//! lifted wheel, blocking) belong to that event: they are neither required
//! nor counted as false alarms. Every other unmatched detection is a false
//! alarm (a detection may also start up to [`LATE_FROM_START_MS`] after the
//! event's start); it counts per minute where it falls in normal driving, away from
//! every true event by [`NORMAL_MARGIN_MS`].

use std::collections::BTreeMap;

use datcos_core::events::EventKind;

use crate::truth::Interval;

/// A detection may lead its event by this much, ms (filters and debouncing
/// of the truth make the edges soft).
pub const EARLY_MS: u64 = 50;
/// A detection may start this long after its event's end, ms.
pub const LATE_MS: u64 = 150;
/// ... or this long after its start, whichever is later: detectors that
/// decide at the end of a window (collisions) answer after short events end.
pub const LATE_FROM_START_MS: u64 = 300;
/// Normal driving is this far from every true event, ms.
pub const NORMAL_MARGIN_MS: u64 = 200;
/// Margin around other events within which a traction loss belongs to them, ms.
pub const ENTAILED_MARGIN_MS: u64 = 100;

/// Counts of one kind in one run, or summed over runs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KindCounts {
    /// True events that must be found.
    pub required: u32,
    /// Required true events found.
    pub found: u32,
    /// Detections that matched a true event.
    pub true_detections: u32,
    /// Detections that matched none.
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

    /// Share of detections that were right (1 when nothing was detected).
    pub fn precision(&self) -> f64 {
        let all = self.true_detections + self.false_detections;
        if all == 0 {
            1.0
        } else {
            f64::from(self.true_detections) / f64::from(all)
        }
    }

    /// Share of required events found (1 when none were required).
    pub fn recall(&self) -> f64 {
        if self.required == 0 {
            1.0
        } else {
            f64::from(self.found) / f64::from(self.required)
        }
    }

    /// Harmonic mean of precision and recall.
    pub fn f1(&self) -> f64 {
        let (p, r) = (self.precision(), self.recall());
        if p + r == 0.0 {
            0.0
        } else {
            2.0 * p * r / (p + r)
        }
    }
}

/// The score of one detector (pipeline or baseline) on one run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DetectorScore {
    /// Per kind.
    pub kinds: BTreeMap<EventKind, KindCounts>,
    /// Detection latencies from true onset per kind, ms (negative: early).
    pub latencies_ms: BTreeMap<EventKind, Vec<f64>>,
    /// False alarms in normal driving.
    pub normal_false_alarms: u32,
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

/// Whether `detection` counts as finding `truth` (kind not compared).
pub fn matches(truth: &Interval, detection: &Interval) -> bool {
    wheels_compatible(truth, detection)
        && detection.start_ms + EARLY_MS >= truth.start_ms
        && detection.start_ms <= (truth.end_ms + LATE_MS).max(truth.start_ms + LATE_FROM_START_MS)
}

fn overlaps(a: &Interval, b: &Interval, margin_ms: u64) -> bool {
    a.start_ms < b.end_ms + margin_ms && b.start_ms < a.end_ms + margin_ms
}

/// Whether a traction loss during `interval` is explained by another true event.
pub fn entailed(interval: &Interval, truth: &[Interval]) -> bool {
    interval.kind.is_traction_loss()
        && truth
            .iter()
            .any(|t| !t.kind.is_traction_loss() && overlaps(t, interval, ENTAILED_MARGIN_MS))
}

fn in_normal_driving(detection: &Interval, truth: &[Interval]) -> bool {
    !truth
        .iter()
        .any(|t| overlaps(t, detection, NORMAL_MARGIN_MS))
}

/// Scores detections against the truth. `as_kind` maps a detection to the
/// kinds it may stand for (the baseline's slip call stands for every
/// traction loss).
fn score(
    truth: &[Interval],
    detected: &[Interval],
    kinds: &[EventKind],
    stands_for: impl Fn(EventKind) -> Vec<EventKind>,
) -> DetectorScore {
    let mut out = DetectorScore::default();
    for &kind in kinds {
        let mut counts = KindCounts::default();
        let mut latencies = Vec::new();
        for t in truth
            .iter()
            .filter(|t| t.kind == kind && !entailed(t, truth))
        {
            counts.required += 1;
            let first = detected
                .iter()
                .filter(|d| stands_for(d.kind).contains(&kind) && matches(t, d))
                .map(|d| d.start_ms)
                .min();
            if let Some(start) = first {
                counts.found += 1;
                latencies.push(start as f64 - t.start_ms as f64);
            }
        }
        for d in detected
            .iter()
            .filter(|d| stands_for(d.kind).contains(&kind))
        {
            let right = truth.iter().any(|t| t.kind == kind && matches(t, d));
            // A detection that is right for a sibling kind it stands for is
            // not wrong for this one either.
            let other_right = truth
                .iter()
                .any(|t| t.kind != kind && stands_for(d.kind).contains(&t.kind) && matches(t, d));
            if right {
                counts.true_detections += 1;
            } else if !(other_right || entailed(d, truth)) {
                counts.false_detections += 1;
            }
        }
        out.kinds.insert(kind, counts);
        out.latencies_ms.insert(kind, latencies);
    }
    out.normal_false_alarms = detected
        .iter()
        .filter(|d| {
            let kinds = stands_for(d.kind);
            !truth
                .iter()
                .any(|t| kinds.contains(&t.kind) && matches(t, d))
                && !entailed(d, truth)
                && in_normal_driving(d, truth)
        })
        .count() as u32;
    out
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
    RunScore {
        pipeline: score(truth, detected, &EventKind::ALL, |k| vec![k]),
        baseline: score(truth, baseline, &traction_losses, |_| {
            traction_losses.clone()
        }),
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

    #[test]
    fn perfect_detection_scores_one_and_late_detection_misses() {
        let truth = [interval(EventKind::Slip, Some(Side::Left), 1000, 1100)];
        let good = [interval(EventKind::Slip, Some(Side::Left), 1010, 1090)];
        let score = score_run(&truth, &good, &[], 10_000);
        let slip = score.pipeline.kinds[&EventKind::Slip];
        assert_eq!(
            (slip.found, slip.true_detections, slip.false_detections),
            (1, 1, 0)
        );
        assert_eq!(slip.f1(), 1.0);
        assert_eq!(score.pipeline.latencies_ms[&EventKind::Slip], vec![10.0]);

        let late = [interval(EventKind::Slip, Some(Side::Left), 1400, 1500)];
        let slip = score_run(&truth, &late, &[], 10_000).pipeline.kinds[&EventKind::Slip];
        assert_eq!((slip.found, slip.false_detections), (0, 1));
        assert_eq!(slip.f1(), 0.0);
    }

    #[test]
    fn wrong_wheel_and_wrong_kind_do_not_match() {
        let truth = [interval(EventKind::Slip, Some(Side::Left), 1000, 1100)];
        let other_wheel = [interval(EventKind::Slip, Some(Side::Right), 1010, 1090)];
        assert_eq!(
            score_run(&truth, &other_wheel, &[], 5000).pipeline.kinds[&EventKind::Slip].found,
            0
        );
        let other_kind = [interval(
            EventKind::LineCrossing,
            Some(Side::Left),
            1010,
            1090,
        )];
        let score = score_run(&truth, &other_kind, &[], 5000);
        assert_eq!(
            score.pipeline.kinds[&EventKind::LineCrossing].false_detections,
            1
        );
        assert_eq!(score.pipeline.kinds[&EventKind::Slip].recall(), 0.0);
    }

    #[test]
    fn robot_level_truth_matches_either_wheel() {
        let truth = [interval(EventKind::Pushed, None, 1000, 2000)];
        let both = [
            interval(EventKind::Pushed, Some(Side::Left), 1100, 1900),
            interval(EventKind::Pushed, Some(Side::Right), 1120, 1900),
        ];
        let pushed = score_run(&truth, &both, &[], 5000).pipeline.kinds[&EventKind::Pushed];
        assert_eq!(
            (pushed.required, pushed.found, pushed.true_detections),
            (1, 1, 2)
        );
        assert_eq!(pushed.precision(), 1.0);
    }

    #[test]
    fn slips_during_other_events_are_neither_required_nor_false() {
        let truth = [
            interval(EventKind::Reversal, Some(Side::Left), 1000, 1800),
            interval(EventKind::BrakingSlip, Some(Side::Left), 1050, 1300),
        ];
        let score = score_run(
            &truth,
            &[interval(EventKind::Slip, Some(Side::Left), 1400, 1500)],
            &[],
            5000,
        );
        let braking = score.pipeline.kinds[&EventKind::BrakingSlip];
        assert_eq!(braking.required, 0);
        assert_eq!(score.pipeline.kinds[&EventKind::Slip].false_detections, 0);
        assert_eq!(score.pipeline.normal_false_alarms, 0);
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
        let truth = [interval(EventKind::Slip, Some(Side::Left), 1000, 1100)];
        let minutes = normal_minutes(&truth, 60_000);
        assert!((minutes - (60_000.0 - 500.0) / 60_000.0).abs() < 1e-12);
    }
}
