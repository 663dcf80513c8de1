//! The figures of one match: the server's own health figures per robot and
//! wheel (the same accumulator, fed the recorded messages in time order),
//! event starts by kind in bins whose width follows the recording's length,
//! the worst moments (apart in time) with their snapshots, and the
//! thresholds in force and changed.

use std::collections::BTreeMap;

use datcos_core::events::{EventKind, Phase};
use datcos_core::telemetry::{EventMsg, HealthMsg, WheelStateMsg};
use serde::Serialize;

use super::read::Recording;
use crate::health::{RobotAccumulator, RobotHealth};

/// How many worst moments a match report shows.
pub const WORST_MOMENTS: usize = 6;
/// Worst moments are this far apart at least, µs: one moment of a match
/// is shown once, not once for every robot it touched.
pub const WORST_APART_US: i64 = 5_000_000;
/// Bin widths of the events chart, s: the narrowest that gives no more
/// than [`MAX_EVENT_BINS`] bins over the recording.
pub const EVENT_BIN_WIDTHS_S: [u32; 8] = [5, 10, 15, 30, 60, 120, 300, 600];
/// Bins of the events chart at most (more only past 5 hours).
pub const MAX_EVENT_BINS: i64 = 30;

/// One of the worst moments: a high-severity event start.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct WorstMoment {
    /// The robot.
    pub robot: String,
    /// The wheel (`both` for robot-level events).
    pub wheel: String,
    /// The kind.
    pub kind: EventKind,
    /// Its `seq`.
    pub seq: u64,
    /// When, µs since the Unix epoch.
    pub t_unix_us: i64,
    /// Its severity.
    pub severity: f32,
    /// Whether its snapshot was recorded.
    pub has_snapshot: bool,
}

/// A thresholds set in force or set during the match.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct ThresholdsChange {
    /// When, µs since the Unix epoch.
    pub t_unix_us: i64,
    /// `team`, a robot's name, or `attached` (the set in force as a file began).
    pub scope: String,
    /// Its version.
    pub version: u32,
}

/// The figures of one match.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct MatchFigures {
    /// Label, or the first file's name.
    pub name: String,
    /// The files read, in order.
    pub files: Vec<String>,
    /// Team, from the metadata.
    pub team: String,
    /// First and last message times, µs since the Unix epoch.
    pub span_unix_us: (i64, i64),
    /// Messages read by kind.
    pub messages: BTreeMap<&'static str, usize>,
    /// The server's health figures per robot, best score first.
    pub robots: Vec<RobotHealth>,
    /// Width of the bins of `events_per_bin`, s: the narrowest of
    /// [`EVENT_BIN_WIDTHS_S`] that gives fewer than [`MAX_EVENT_BINS`] bins
    /// over the recording.
    pub event_bin_s: u32,
    /// Event starts per bin since the first message, by kind.
    pub events_per_bin: BTreeMap<EventKind, Vec<u64>>,
    /// The worst moments, most severe first.
    pub worst: Vec<WorstMoment>,
    /// Thresholds in force and every change, in time order.
    pub thresholds: Vec<ThresholdsChange>,
    /// What was left out or cut short.
    pub problems: Vec<String>,
}

fn starts(events: &[EventMsg]) -> impl Iterator<Item = &EventMsg> {
    events.iter().filter(|e| e.phase == Phase::Start)
}

/// The server's health figures, fed the three streams merged in time order
/// as the server saw them; best score first.
fn server_health(
    states: &[&WheelStateMsg],
    events: &[EventMsg],
    health: &[&HealthMsg],
) -> Vec<RobotHealth> {
    let mut robots: BTreeMap<String, RobotAccumulator> = BTreeMap::new();
    let (mut si, mut ei, mut hi) = (0, 0, 0);
    loop {
        let next = [
            states.get(si).map(|s| s.t_unix_us),
            events.get(ei).map(|e| e.t_unix_us),
            health.get(hi).map(|h| h.t_unix_us),
        ];
        let Some((which, _)) = next
            .iter()
            .enumerate()
            .filter_map(|(i, t)| t.map(|t| (i, t)))
            .min_by_key(|(_, t)| *t)
        else {
            break;
        };
        match which {
            0 => {
                let s = states[si];
                si += 1;
                let r = robots
                    .entry(s.robot.clone())
                    .or_insert_with(|| RobotAccumulator::new(&s.robot));
                r.on_state(s.clone());
            }
            1 => {
                let e = &events[ei];
                ei += 1;
                let r = robots
                    .entry(e.robot.clone())
                    .or_insert_with(|| RobotAccumulator::new(&e.robot));
                r.on_event(e);
            }
            _ => {
                let h = health[hi];
                hi += 1;
                let r = robots
                    .entry(h.robot.clone())
                    .or_insert_with(|| RobotAccumulator::new(&h.robot));
                r.on_health(h);
            }
        }
    }
    let mut robots: Vec<RobotHealth> = robots.values().map(RobotAccumulator::health).collect();
    robots.sort_by(|a, b| {
        b.health_score
            .total_cmp(&a.health_score)
            .then(a.robot.cmp(&b.robot))
    });
    robots
}

/// The sets attached to the files and the changes of the audit channel, in time order.
fn thresholds_changes(parts: &[Recording]) -> Vec<ThresholdsChange> {
    let mut thresholds: Vec<ThresholdsChange> = Vec::new();
    for part in parts {
        for (log_ns, set) in &part.thresholds {
            let t_unix_us = (*log_ns / 1000) as i64;
            if thresholds.last().is_none_or(|c| c.version != set.version) {
                thresholds.push(ThresholdsChange {
                    t_unix_us,
                    scope: "attached".into(),
                    version: set.version,
                });
            }
        }
        for a in &part.audit {
            thresholds.push(ThresholdsChange {
                t_unix_us: a.t_unix_us as i64,
                scope: a.scope.clone(),
                version: a.thresholds.version,
            });
        }
    }
    thresholds.sort_by_key(|c| c.t_unix_us);
    thresholds.dedup();

    thresholds
}

/// The figures of `parts`, the files of one match.
pub fn match_figures(parts: &[Recording]) -> MatchFigures {
    let mut states: Vec<_> = parts.iter().flat_map(|r| r.states.iter()).collect();
    states.sort_by_key(|s| s.t_unix_us);
    let mut events: Vec<EventMsg> = parts
        .iter()
        .flat_map(|r| r.events.iter().cloned())
        .collect();
    events.sort_by_key(|e| e.t_unix_us);
    let mut health: Vec<_> = parts.iter().flat_map(|r| r.health.iter()).collect();
    health.sort_by_key(|h| h.t_unix_us);

    let robots = server_health(&states, &events, &health);

    let (first, last) = parts
        .iter()
        .filter_map(Recording::span_unix_us)
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
        .unwrap_or((0, 0));
    let event_bin_s = event_bin_width_s(last - first);
    MatchFigures {
        name: parts.first().map(Recording::name).unwrap_or_default(),
        files: parts.iter().map(|r| r.path.display().to_string()).collect(),
        team: parts
            .first()
            .and_then(|r| r.metadata.get("team").cloned())
            .unwrap_or_default(),
        span_unix_us: (first, last),
        messages: message_counts(parts),
        robots,
        event_bin_s,
        events_per_bin: events_per_bin(&events, (first, last), event_bin_s),
        worst: worst_moments(parts, &events),
        thresholds: thresholds_changes(parts),
        problems: parts
            .iter()
            .flat_map(|r| r.problems.iter().cloned())
            .collect(),
    }
}

/// The events chart's bin width for a recording `span_us` long, s.
pub fn event_bin_width_s(span_us: i64) -> u32 {
    EVENT_BIN_WIDTHS_S
        .into_iter()
        .find(|&w| span_us / (i64::from(w) * 1_000_000) < MAX_EVENT_BINS)
        .unwrap_or(EVENT_BIN_WIDTHS_S[EVENT_BIN_WIDTHS_S.len() - 1])
}

/// Event starts by kind in bins of `bin_s` from the start of `span_unix_us`.
fn events_per_bin(
    events: &[EventMsg],
    (first, last): (i64, i64),
    bin_s: u32,
) -> BTreeMap<EventKind, Vec<u64>> {
    let bin_us = i64::from(bin_s) * 1_000_000;
    let bins = ((last - first).max(0) / bin_us) as usize + 1;
    let mut events_per_bin: BTreeMap<EventKind, Vec<u64>> = BTreeMap::new();
    for e in starts(events) {
        let counts = events_per_bin
            .entry(e.kind)
            .or_insert_with(|| vec![0; bins]);
        let bin = (((e.t_unix_us - first).max(0) / bin_us) as usize).min(bins - 1);
        counts[bin] += 1;
    }
    events_per_bin
}

/// The most severe event starts, those with a snapshot first.
fn worst_moments(parts: &[Recording], events: &[EventMsg]) -> Vec<WorstMoment> {
    let snapshots: std::collections::BTreeSet<(String, u64)> = parts
        .iter()
        .flat_map(|r| r.snapshots.iter().map(|s| (s.robot.clone(), s.event_seq)))
        .collect();
    let mut worst: Vec<WorstMoment> = starts(events)
        .map(|e| WorstMoment {
            robot: e.robot.clone(),
            wheel: e.wheel.clone(),
            kind: e.kind,
            seq: e.seq,
            t_unix_us: e.t_unix_us,
            severity: e.severity,
            has_snapshot: snapshots.contains(&(e.robot.clone(), e.seq)),
        })
        .collect();
    // Moments with a snapshot first: they can be shown.
    worst.sort_by(|a, b| {
        b.has_snapshot
            .cmp(&a.has_snapshot)
            .then(b.severity.total_cmp(&a.severity))
            .then(a.t_unix_us.cmp(&b.t_unix_us))
    });
    apart_in_time(worst)
}

/// The first [`WORST_MOMENTS`] of `ranked` that lie [`WORST_APART_US`] from
/// every one taken before them.
fn apart_in_time(ranked: Vec<WorstMoment>) -> Vec<WorstMoment> {
    let mut apart: Vec<WorstMoment> = Vec::with_capacity(WORST_MOMENTS);
    for moment in ranked {
        if apart.len() == WORST_MOMENTS {
            break;
        }
        if apart
            .iter()
            .all(|m| (m.t_unix_us - moment.t_unix_us).abs() >= WORST_APART_US)
        {
            apart.push(moment);
        }
    }
    apart
}

/// Messages read by kind, all files.
fn message_counts(parts: &[Recording]) -> BTreeMap<&'static str, usize> {
    let count = |f: fn(&Recording) -> usize| parts.iter().map(f).sum::<usize>();
    BTreeMap::from([
        ("state", count(|r| r.states.len())),
        ("event", count(|r| r.events.len())),
        ("snapshot", count(|r| r.snapshots.len())),
        ("health", count(|r| r.health.len())),
        ("pose", count(|r| r.poses.len())),
        ("audit", count(|r| r.audit.len())),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bin_width_follows_the_recordings_length() {
        let width = |s: i64| event_bin_width_s(s * 1_000_000);
        assert_eq!(width(25), 5);
        assert_eq!(width(149), 5);
        assert_eq!(width(150), 10);
        assert_eq!(width(600), 30);
        assert_eq!(width(3600), 300);
        assert_eq!(width(24 * 3600), 600);
    }

    #[test]
    fn one_moment_of_several_robots_is_shown_once() {
        let moment = |robot: &str, t_s: i64, severity: f32| WorstMoment {
            robot: robot.to_owned(),
            wheel: "left".to_owned(),
            kind: EventKind::Slip,
            seq: 1,
            t_unix_us: t_s * 1_000_000,
            severity,
            has_snapshot: true,
        };
        let ranked = vec![
            moment("r1", 10, 0.9),
            moment("r2", 11, 0.9),
            moment("r3", 12, 0.8),
            moment("r2", 40, 0.7),
        ];
        let shown: Vec<(String, i64)> = apart_in_time(ranked)
            .into_iter()
            .map(|m| (m.robot, m.t_unix_us / 1_000_000))
            .collect();
        assert_eq!(shown, [("r1".to_owned(), 10), ("r2".to_owned(), 40)]);
    }
}
