//! The paper's section 6 as a tool: where a recording holds an external
//! tracker's fixes (`pose`), the body speed they give is compared with wheel
//! odometry; where the two differ by more than a margin for a while the
//! wheels slipped (or were held), and those intervals are set beside the
//! onboard events.

use std::collections::BTreeMap;

use datcos_core::events::{EventKind, Phase};
use serde::Serialize;

use super::read::Recording;

/// Wheel speed above tracker speed by this much counts as slip, m/s.
pub const SLIP_MARGIN_MPS: f64 = 0.25;
/// For at least this long, µs.
pub const MIN_SLIP_US: i64 = 100_000;
/// An onboard event this close to a tracker interval agrees with it, µs.
pub const MATCH_TOLERANCE_US: i64 = 300_000;

/// Agreement for one robot.
#[derive(Debug, Clone, Default, PartialEq, Serialize, schemars::JsonSchema)]
pub struct PoseAgreement {
    /// Tracker fixes used.
    pub fixes: usize,
    /// Intervals where the wheels ran faster than the body.
    pub tracker_slips: usize,
    /// Of those, how many an onboard event of any slip kind matched.
    pub tracker_slips_with_event: usize,
    /// Onboard event starts by kind, and how many fell in a tracker interval.
    pub onboard: BTreeMap<EventKind, (u64, u64)>,
}

fn slip_kind(kind: EventKind) -> bool {
    matches!(
        kind,
        EventKind::Slip
            | EventKind::BrakingSlip
            | EventKind::LineCrossing
            | EventKind::Blocking
            | EventKind::Pushed
    )
}

/// Per robot with tracker fixes.
pub fn pose_agreement(parts: &[Recording]) -> BTreeMap<String, PoseAgreement> {
    let mut out = BTreeMap::new();
    let mut poses: Vec<_> = parts.iter().flat_map(|r| r.poses.iter()).collect();
    poses.sort_by_key(|p| p.t_unix_us);
    let robots: std::collections::BTreeSet<&str> = poses.iter().map(|p| p.robot.as_str()).collect();
    for robot in robots {
        let fixes: Vec<_> = poses.iter().filter(|p| p.robot == robot).collect();
        let mut states: Vec<_> = parts
            .iter()
            .flat_map(|r| r.states.iter())
            .filter(|s| s.robot == robot)
            .collect();
        states.sort_by_key(|s| s.t_unix_us);
        // Odometry speed: the mean of the two wheels' latest speeds.
        let odometry_at = |t: i64| {
            let mut latest: BTreeMap<&str, f64> = BTreeMap::new();
            let end = states.partition_point(|s| s.t_unix_us <= t);
            for s in states[..end].iter().rev().take(8) {
                latest
                    .entry(s.wheel.as_str())
                    .or_insert(f64::from(s.speed_mps));
            }
            (!latest.is_empty()).then(|| latest.values().sum::<f64>() / latest.len() as f64)
        };
        let mut intervals: Vec<(i64, i64)> = Vec::new();
        let mut open: Option<i64> = None;
        for pair in fixes.windows(2) {
            let dt_s = (pair[1].t_unix_us - pair[0].t_unix_us) as f64 / 1e6;
            if dt_s <= 0.0 || dt_s > 0.5 {
                open = None;
                continue;
            }
            let (dx, dy) = (pair[1].x_m - pair[0].x_m, pair[1].y_m - pair[0].y_m);
            let heading = pair[1].heading_rad;
            // Signed along the heading, as odometry is.
            let body_mps = (dx * heading.cos() + dy * heading.sin()) / dt_s;
            let Some(wheels_mps) = odometry_at(pair[1].t_unix_us) else {
                continue;
            };
            let slipping = (wheels_mps.abs() - body_mps.abs()) > SLIP_MARGIN_MPS;
            match (slipping, open) {
                (true, None) => open = Some(pair[0].t_unix_us),
                (false, Some(start)) => {
                    if pair[0].t_unix_us - start >= MIN_SLIP_US {
                        intervals.push((start, pair[0].t_unix_us));
                    }
                    open = None;
                }
                _ => {}
            }
        }
        let events: Vec<_> = parts
            .iter()
            .flat_map(|r| r.events.iter())
            .filter(|e| e.robot == robot && e.phase == Phase::Start)
            .collect();
        let near =
            |t: i64, (a, b): (i64, i64)| t >= a - MATCH_TOLERANCE_US && t <= b + MATCH_TOLERANCE_US;
        let mut agreement = PoseAgreement {
            fixes: fixes.len(),
            tracker_slips: intervals.len(),
            tracker_slips_with_event: intervals
                .iter()
                .filter(|i| {
                    events
                        .iter()
                        .any(|e| slip_kind(e.kind) && near(e.t_unix_us, **i))
                })
                .count(),
            onboard: BTreeMap::new(),
        };
        for e in events {
            let entry = agreement.onboard.entry(e.kind).or_default();
            entry.0 += 1;
            entry.1 += u64::from(intervals.iter().any(|i| near(e.t_unix_us, *i)));
        }
        out.insert(robot.to_owned(), agreement);
    }
    out
}
