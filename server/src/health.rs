//! Team traction health from the robots' messages, over the whole match and
//! over a sliding window: per wheel the share of time slipping, friction-
//! index statistics, blocked time, lifted count and peak current; per robot
//! events per minute by kind, odometry degradation and a 0-100 score; and a
//! team ranking.
//!
//! The score, over the sliding window (60 s by default):
//!
//! ```text
//! score = 100 - 40 * slip_share - 25 * min(1, losses_per_min / 20)
//!             - 15 * blocked_share - 10 * min(1, lifted_per_min / 2)
//!             - 10 * min(1, degraded_m / 5)
//! ```
//!
//! `slip_share` is the share of wheel-state samples in `slipping` over the
//! robot's wheels; `losses_per_min` counts starts of traction losses (slip,
//! braking slip, line crossing); `blocked_share` the share of time a wheel
//! was blocked; `lifted_per_min` wheel-lifted starts; `degraded_m` the
//! distance driven with degraded odometry over the match. A robot driving
//! cleanly scores 100; one slipping all the time scores 60 at best.

use std::collections::{BTreeMap, VecDeque};

use datcos_core::events::{EventKind, Phase};
use datcos_core::observer::WheelState;
use datcos_core::telemetry::{EventMsg, HealthMsg, SnapshotMsg, WheelStateMsg};
use serde::Serialize;

use crate::match_series::MatchSeries;
use crate::recorded_seqs::RecordedRun;

/// The sliding window, µs.
pub const WINDOW_US: i64 = 60_000_000;
/// Events kept per robot for the API.
pub const KEPT_EVENTS: usize = 5000;
/// Snapshots kept per robot for the API (the newest; a few MiB for a team).
pub const KEPT_SNAPSHOTS: usize = 100;
/// Bins of `slip_share_last_minute`, one a second.
pub const SLIP_BINS: usize = 60;

/// One wheel's figures.
#[derive(Debug, Clone, Default, Serialize, PartialEq, schemars::JsonSchema)]
pub struct WheelHealth {
    /// Share of samples in `slipping`, over the match.
    pub slip_share: f64,
    /// The same over the window.
    pub slip_share_window: f64,
    /// Mean friction index over the match.
    pub tcs_index_mean: f64,
    /// Largest friction index seen.
    pub tcs_index_max: f32,
    /// Time blocked over the match, s.
    pub blocked_s: f64,
    /// Wheel-lifted events over the match.
    pub lifted_count: u64,
    /// Largest current magnitude seen, A.
    pub peak_current_a: f32,
    /// The last state received.
    pub last_state: Option<WheelStateMsg>,
}

#[derive(Debug, Clone, Default)]
struct WheelAccumulator {
    samples: u64,
    slipping: u64,
    tcs_sum: f64,
    tcs_max: f32,
    peak_current_a: f32,
    blocked_since_us: Option<i64>,
    blocked_us: i64,
    lifted: u64,
    window: VecDeque<(i64, bool)>,
    last: Option<WheelStateMsg>,
}

/// A gap in a robot's event `seq`s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct SeqGap {
    /// First missing `seq`.
    pub from: u64,
    /// Last missing `seq`.
    pub to: u64,
}

/// One robot's figures, as the API shows them.
#[derive(Debug, Clone, Default, Serialize, PartialEq, schemars::JsonSchema)]
pub struct RobotHealth {
    /// Its name.
    pub robot: String,
    /// Whether its liveliness token is present.
    pub online: bool,
    /// 0-100, see the module documentation.
    pub health_score: f64,
    /// Event starts per minute over the window, by kind.
    pub events_per_min: BTreeMap<EventKind, f64>,
    /// Event starts over the match, by kind.
    pub events_by_kind: BTreeMap<EventKind, u64>,
    /// Distance driven with degraded odometry, m.
    pub odometry_degraded_m: f64,
    /// Per wheel.
    pub wheels: BTreeMap<String, WheelHealth>,
    /// The last health message.
    pub last_health: Option<HealthMsg>,
    /// Events received (first copies).
    pub events_received: u64,
    /// Repeats of events already received (after a reconnection).
    pub events_repeated: u64,
    /// `seq`s never received yet.
    pub missing_seqs: u64,
    /// The score over the match: `[t_unix_us, score]`, oldest first, a
    /// point every 5 s (coarser past 20 minutes, at most 240 points).
    pub health_history: Vec<(i64, f64)>,
    /// Share of the wheels' samples in `slipping` in each second of the
    /// last minute, oldest first; null for a second without samples.
    pub slip_share_last_minute: Vec<Option<f64>>,
}

/// Per-robot accumulation.
#[derive(Debug, Clone, Default)]
pub struct RobotAccumulator {
    name: String,
    online: bool,
    wheels: BTreeMap<String, WheelAccumulator>,
    events_by_kind: BTreeMap<EventKind, u64>,
    window: VecDeque<(i64, EventKind)>,
    events: VecDeque<EventMsg>,
    snapshots: VecDeque<SnapshotMsg>,
    last_health: Option<HealthMsg>,
    boot_unix_us: Option<i64>,
    // The seqs seen above `contiguous_seq` only, so a long run's book stays
    // the size of its gaps.
    seen_seqs: std::collections::BTreeSet<u64>,
    highest_seq: u64,
    // Every seq up to here is seen, or gone from the agent's buffer.
    contiguous_seq: u64,
    // How many of the seqs up to `contiguous_seq` were seen.
    seen_through: u64,
    // The last `last_event_seq` the robot's health gave, this run.
    claimed_seq: u64,
    // When the robot was last asked for missing events, its clock.
    asked_us: Option<i64>,
    events_received: u64,
    events_repeated: u64,
    first_us: Option<i64>,
    now_us: i64,
    score_history: MatchSeries,
}

/// Robot time between two asks for the same missing events: an answer has
/// had its time (the server's query timeout) before the next.
pub const ASK_AGAIN_US: i64 = 3_000_000;

/// What a new event was, for the caller to act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventNews {
    /// A first copy, in order.
    New,
    /// A first copy after a gap: these `seq`s are missing.
    AfterGap(SeqGap),
    /// A copy already seen.
    Repeat,
}

impl RobotAccumulator {
    /// A robot first heard of now.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_owned(),
            // All at once: a deque grown by doubling would hold 8,192 slots
            // for 5,000 events, and its ring, turning through all of them,
            // would touch more memory for most of an hour after it is full.
            events: VecDeque::with_capacity(KEPT_EVENTS),
            ..Self::default()
        }
    }

    /// A robot a restarted server knows from its recordings: the `seq`s of
    /// its run `run` count as received, and so do those before the lowest
    /// (in older recordings).
    pub fn seeded(name: &str, run: &RecordedRun) -> Self {
        let mut robot = Self::new(name);
        robot.boot_unix_us = Some(run.boot_unix_us);
        let first = run.seqs.first().copied().unwrap_or(1);
        robot.contiguous_seq = first - 1;
        robot.seen_through = first - 1;
        robot.seen_seqs.clone_from(&run.seqs);
        robot.highest_seq = run.seqs.last().copied().unwrap_or(0);
        robot.advance_contiguous();
        robot
    }

    /// A new match (a coach's "New match"): the match's figures (slip
    /// shares, friction index, blocked time, lifts, peak current, events by
    /// kind, the score's history) start again; the `seq` book, the kept
    /// events and snapshots, the last states and the last minute's window
    /// go on.
    pub fn start_match(&mut self) {
        let now = self.now_us;
        for w in self.wheels.values_mut() {
            *w = WheelAccumulator {
                blocked_since_us: w.blocked_since_us.map(|_| now),
                window: std::mem::take(&mut w.window),
                last: w.last.take(),
                ..WheelAccumulator::default()
            };
        }
        self.events_by_kind.clear();
        self.first_us = None;
        self.score_history = MatchSeries::default();
    }

    /// Marks the robot on- or offline.
    pub fn set_online(&mut self, online: bool) {
        self.online = online;
    }

    /// Whether its token is present.
    pub fn online(&self) -> bool {
        self.online
    }

    /// Takes one wheel state.
    pub fn on_state(&mut self, state: WheelStateMsg) {
        self.now_us = self.now_us.max(state.t_unix_us);
        self.first_us.get_or_insert(state.t_unix_us);
        if !self.wheels.contains_key(&state.wheel) {
            self.wheels
                .insert(state.wheel.clone(), WheelAccumulator::default());
        }
        let Some(w) = self.wheels.get_mut(&state.wheel) else {
            return;
        };
        w.samples += 1;
        let slipping = state.state == WheelState::Slipping;
        w.slipping += u64::from(slipping);
        w.tcs_sum += f64::from(state.tcs_index);
        w.tcs_max = w.tcs_max.max(state.tcs_index);
        w.peak_current_a = w.peak_current_a.max(state.current_a.abs());
        w.window.push_back((state.t_unix_us, slipping));
        while w
            .window
            .front()
            .is_some_and(|(t, _)| *t < state.t_unix_us - WINDOW_US)
        {
            w.window.pop_front();
        }
        w.last = Some(state);
        if self.score_history.due(self.now_us) {
            let score = self.score(&self.health_per_min(), &self.wheel_healths());
            self.score_history.push(self.now_us, score);
        }
    }

    /// Takes one event; says whether it is new, after a gap, or a repeat.
    pub fn on_event(&mut self, event: &EventMsg) -> EventNews {
        if let Some(boot) = event.boot_unix_us
            && self.boot_unix_us != Some(boot)
        {
            self.start_run(boot);
        }
        if event.seq <= self.contiguous_seq || !self.seen_seqs.insert(event.seq) {
            self.events_repeated += 1;
            return EventNews::Repeat;
        }
        self.advance_contiguous();
        let news = if event.seq > self.highest_seq + 1 {
            EventNews::AfterGap(SeqGap {
                from: self.highest_seq + 1,
                to: event.seq - 1,
            })
        } else {
            EventNews::New
        };
        self.highest_seq = self.highest_seq.max(event.seq);
        self.events_received += 1;
        self.now_us = self.now_us.max(event.t_unix_us);
        self.track_event(event);
        if self.events.len() == KEPT_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(event.clone());
        news
    }

    fn track_event(&mut self, event: &EventMsg) {
        let wheels: Vec<String> = if event.wheel == "both" {
            self.wheels.keys().cloned().collect()
        } else {
            vec![event.wheel.clone()]
        };
        for wheel in wheels {
            let w = self.wheels.entry(wheel).or_default();
            match (event.kind, event.phase) {
                (EventKind::Blocking, Phase::Start) => {
                    w.blocked_since_us.get_or_insert(event.t_unix_us);
                }
                (EventKind::Blocking, Phase::End) => {
                    if let Some(since) = w.blocked_since_us.take() {
                        w.blocked_us += (event.t_unix_us - since).max(0);
                    }
                }
                (EventKind::WheelLifted, Phase::Start) => w.lifted += 1,
                _ => {}
            }
        }
        if event.phase == Phase::Start {
            *self.events_by_kind.entry(event.kind).or_default() += 1;
            self.window.push_back((event.t_unix_us, event.kind));
        }
        while self
            .window
            .front()
            .is_some_and(|(t, _)| *t < self.now_us - WINDOW_US)
        {
            self.window.pop_front();
        }
    }

    fn advance_contiguous(&mut self) {
        while self.seen_seqs.remove(&(self.contiguous_seq + 1)) {
            self.contiguous_seq += 1;
            self.seen_through += 1;
        }
    }

    /// Keeps a snapshot of one of this run's events.
    pub fn on_snapshot(&mut self, snapshot: SnapshotMsg) {
        if self.snapshots.len() == KEPT_SNAPSHOTS {
            self.snapshots.pop_front();
        }
        self.snapshots.push_back(snapshot);
    }

    /// The kept snapshots of the event `seq` of the robot's present run, a
    /// wheel each.
    pub fn snapshots(&self, seq: u64) -> Vec<SnapshotMsg> {
        self.snapshots
            .iter()
            .filter(|s| s.event_seq == seq)
            .cloned()
            .collect()
    }

    // A new agent run counts seq from 1 again: an earlier run's snapshots
    // would answer for the new run's events.
    fn start_run(&mut self, boot_unix_us: i64) {
        self.boot_unix_us = Some(boot_unix_us);
        self.snapshots.clear();
        self.seen_seqs.clear();
        self.seen_through = 0;
        self.highest_seq = 0;
        self.contiguous_seq = 0;
        self.claimed_seq = 0;
        self.asked_us = None;
    }

    /// Takes a health message. Gives `Some(since_seq)` when events the
    /// robot had issued by its previous health are still missing, the
    /// last of a burst included, which no later event would reveal: the
    /// robot is to be asked for its kept events after `since_seq`.
    pub fn on_health(&mut self, health: &HealthMsg) -> Option<u64> {
        self.now_us = self.now_us.max(health.t_unix_us);
        self.last_health = Some(health.clone());
        if health.boot_unix_us != 0 && self.boot_unix_us != Some(health.boot_unix_us) {
            self.start_run(health.boot_unix_us);
        }
        // Issued a health ago: put on the network by now, if ever.
        let due = self.claimed_seq;
        self.claimed_seq = self.claimed_seq.max(health.last_event_seq);
        let asked_lately = self
            .asked_us
            .is_some_and(|t| (0..ASK_AGAIN_US).contains(&(health.t_unix_us - t)));
        if due <= self.contiguous_seq || asked_lately {
            return None;
        }
        self.asked_us = Some(health.t_unix_us);
        Some(self.contiguous_seq)
    }

    /// Takes what an ask for the events after `since_seq` brought back
    /// (already given to [`Self::on_event`]): the agent keeps its newest
    /// events, so those between `since_seq` and the first it still had are
    /// gone for good and not asked for again.
    pub fn on_recovered(&mut self, since_seq: u64, events: &[EventMsg]) {
        let first = events
            .iter()
            .filter(|e| e.boot_unix_us.is_none() || e.boot_unix_us == self.boot_unix_us)
            .map(|e| e.seq)
            .min();
        if let Some(first) = first
            && first > since_seq + 1
        {
            // The seqs jumped over that were seen count as seen.
            let above = self.seen_seqs.split_off(&first);
            self.seen_through += self.seen_seqs.len() as u64;
            self.seen_seqs = above;
            self.contiguous_seq = self.contiguous_seq.max(first - 1);
            self.advance_contiguous();
        }
    }

    /// The highest `seq` seen of the current agent run.
    pub fn highest_seq(&self) -> u64 {
        self.highest_seq
    }

    /// Kept events after `since_seq`, of `kind` if given, at most `limit`.
    pub fn events(&self, since_seq: u64, kind: Option<EventKind>, limit: usize) -> Vec<EventMsg> {
        self.events
            .iter()
            .filter(|e| e.seq > since_seq && kind.is_none_or(|k| e.kind == k))
            .take(limit)
            .cloned()
            .collect()
    }

    /// The figures now.
    pub fn health(&self) -> RobotHealth {
        let per_min = self.health_per_min();
        let wheels = self.wheel_healths();
        let score = self.score(&per_min, &wheels);
        RobotHealth {
            robot: self.name.clone(),
            online: self.online,
            health_score: score,
            odometry_degraded_m: self.degraded_m(),
            events_per_min: per_min,
            events_by_kind: self.events_by_kind.clone(),
            wheels,
            last_health: self.last_health.clone(),
            events_received: self.events_received,
            events_repeated: self.events_repeated,
            missing_seqs: self
                .highest_seq
                .max(self.claimed_seq)
                .saturating_sub(self.seen_through + self.seen_seqs.len() as u64),
            health_history: self.score_history.points().to_vec(),
            slip_share_last_minute: self.slip_bins(),
        }
    }

    fn health_per_min(&self) -> BTreeMap<EventKind, f64> {
        // Counts over the whole window, so the first seconds of a match do
        // not extrapolate a burst into a rate.
        let minutes = WINDOW_US as f64 / 60e6;
        let mut per_min: BTreeMap<EventKind, f64> = BTreeMap::new();
        for (_, kind) in &self.window {
            *per_min.entry(*kind).or_default() += 1.0 / minutes;
        }
        per_min
    }

    fn wheel_healths(&self) -> BTreeMap<String, WheelHealth> {
        self.wheels
            .iter()
            .map(|(name, w)| (name.clone(), self.wheel_health(w)))
            .collect()
    }

    fn degraded_m(&self) -> f64 {
        self.last_health
            .as_ref()
            .map_or(0.0, |h| f64::from(h.odometry_degraded_m))
    }

    // The module's formula, to one decimal.
    fn score(
        &self,
        per_min: &BTreeMap<EventKind, f64>,
        wheels: &BTreeMap<String, WheelHealth>,
    ) -> f64 {
        let n = wheels.len().max(1) as f64;
        let slip_share = wheels.values().map(|w| w.slip_share_window).sum::<f64>() / n;
        let match_s = self.match_span_s().max(1.0);
        let blocked_share =
            (wheels.values().map(|w| w.blocked_s).sum::<f64>() / n / match_s).min(1.0);
        let losses: f64 = [
            EventKind::Slip,
            EventKind::BrakingSlip,
            EventKind::LineCrossing,
        ]
        .iter()
        .filter_map(|k| per_min.get(k))
        .sum();
        let lifted = per_min.get(&EventKind::WheelLifted).copied().unwrap_or(0.0);
        let score = 100.0
            - 40.0 * slip_share
            - 25.0 * (losses / 20.0).min(1.0)
            - 15.0 * blocked_share
            - 10.0 * (lifted / 2.0).min(1.0)
            - 10.0 * (self.degraded_m() / 5.0).min(1.0);
        (score.clamp(0.0, 100.0) * 10.0).round() / 10.0
    }

    // Second `i` of the last minute is [now - (60 - i) s, now - (59 - i) s).
    fn slip_bins(&self) -> Vec<Option<f64>> {
        let mut samples = [0_u32; SLIP_BINS];
        let mut slipping = [0_u32; SLIP_BINS];
        for w in self.wheels.values() {
            for &(t, slip) in w.window.iter().rev() {
                let Ok(back) = usize::try_from((self.now_us - t) / 1_000_000) else {
                    continue;
                };
                if back >= SLIP_BINS {
                    break;
                }
                let bin = SLIP_BINS - 1 - back;
                samples[bin] += 1;
                slipping[bin] += u32::from(slip);
            }
        }
        samples
            .iter()
            .zip(slipping)
            .map(|(&n, s)| (n > 0).then(|| f64::from(s) / f64::from(n)))
            .collect()
    }

    fn match_span_s(&self) -> f64 {
        self.first_us
            .map_or(0.0, |first| (self.now_us - first) as f64 / 1e6)
    }

    fn wheel_health(&self, w: &WheelAccumulator) -> WheelHealth {
        let blocked_now = w
            .blocked_since_us
            .map_or(0, |since| (self.now_us - since).max(0));
        let window_slipping = w.window.iter().filter(|(_, s)| *s).count();
        WheelHealth {
            slip_share: ratio(w.slipping, w.samples),
            slip_share_window: ratio(window_slipping as u64, w.window.len() as u64),
            tcs_index_mean: if w.samples == 0 {
                0.0
            } else {
                w.tcs_sum / w.samples as f64
            },
            tcs_index_max: w.tcs_max,
            blocked_s: (w.blocked_us + blocked_now) as f64 / 1e6,
            lifted_count: w.lifted,
            peak_current_a: w.peak_current_a,
            last_state: w.last.clone(),
        }
    }
}

fn ratio(part: u64, whole: u64) -> f64 {
    if whole == 0 {
        0.0
    } else {
        part as f64 / whole as f64
    }
}

/// The team: robots ranked by score, wheels ranked by their window slip.
#[derive(Debug, Clone, Serialize, PartialEq, schemars::JsonSchema)]
pub struct TeamHealth {
    /// Team name.
    pub team: String,
    /// Robots, best score first.
    pub robots: Vec<RobotHealth>,
    /// Robots online.
    pub online: usize,
    /// Robots known but offline.
    pub offline: usize,
    /// `robot/wheel`, the worst slip share over the window first.
    pub wheels_by_slip: Vec<(String, f64)>,
    /// When the coach last started a new match (`POST
    /// /api/v1/recordings`), µs since the Unix epoch; null before the
    /// first, when the match is the server's run.
    pub match_started_unix_us: Option<i64>,
}

/// Ranks `robots` into the team view.
pub fn team_health(
    team: &str,
    robots: &BTreeMap<String, RobotAccumulator>,
    match_started_unix_us: Option<i64>,
) -> TeamHealth {
    let mut ranked: Vec<RobotHealth> = robots.values().map(RobotAccumulator::health).collect();
    ranked.sort_by(|a, b| b.health_score.total_cmp(&a.health_score));
    let mut wheels: Vec<(String, f64)> = ranked
        .iter()
        .flat_map(|r| {
            r.wheels
                .iter()
                .map(move |(w, h)| (format!("{}/{w}", r.robot), h.slip_share_window))
        })
        .collect();
    wheels.sort_by(|a, b| b.1.total_cmp(&a.1));
    let online = ranked.iter().filter(|r| r.online).count();
    TeamHealth {
        team: team.to_owned(),
        offline: ranked.len() - online,
        online,
        robots: ranked,
        wheels_by_slip: wheels,
        match_started_unix_us,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::events::{Action, Level};
    use datcos_core::telemetry::SchemaVersion;

    fn state(wheel: &str, t_us: i64, state: WheelState) -> WheelStateMsg {
        WheelStateMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r1".into(),
            wheel: wheel.into(),
            seq: 0,
            t_unix_us: t_us,
            current_a: 3.0,
            speed_mps: 1.0,
            ref_mps: 1.0,
            state,
            tcs_index: 0.5,
            slip_ratio: None,
            mu_est: None,
            optimal_slip: None,
            contact_force_n: None,
            accel_limit_mps2: None,
            mu_gradient: None,
        }
    }

    fn event(seq: u64, t_us: i64, kind: EventKind, phase: Phase) -> EventMsg {
        EventMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r1".into(),
            wheel: "left".into(),
            seq,
            t_unix_us: t_us,
            kind,
            phase,
            level: Level::Local,
            action: Action::ReduceReference,
            severity: 0.5,
            duration_ms: None,
            boot_unix_us: Some(1),
        }
    }

    #[test]
    fn the_score_is_kept_over_the_match_and_slip_binned_over_the_last_minute() {
        let mut robot = RobotAccumulator::new("r1");
        // Two minutes at 50 Hz: clean, then slipping all through the last 20 s.
        for i in 0..6000 {
            let t = i * 20_000;
            let s = if t >= 100_000_000 {
                WheelState::Slipping
            } else {
                WheelState::Adherence
            };
            robot.on_state(state("left", t, s));
        }
        let health = robot.health();
        let times: Vec<i64> = health.health_history.iter().map(|p| p.0).collect();
        assert_eq!(times.len(), 24, "{times:?}");
        assert_eq!(times[0], 0);
        assert_eq!(health.health_history[0].1, 100.0);
        assert!(
            health.health_history.last().unwrap().1 < 95.0,
            "{:?}",
            health.health_history
        );
        let bins = &health.slip_share_last_minute;
        assert_eq!(bins.len(), SLIP_BINS);
        assert_eq!(bins[0], Some(0.0));
        assert_eq!(bins[38], Some(0.0));
        assert!(bins[41..].iter().all(|b| *b == Some(1.0)), "{bins:?}");
        // A robot heard of a moment ago has no seconds before that.
        let mut fresh = RobotAccumulator::new("r2");
        fresh.on_state(state("left", 5_000_000, WheelState::Adherence));
        let bins = fresh.health().slip_share_last_minute;
        assert_eq!(bins[SLIP_BINS - 1], Some(0.0));
        assert!(bins[..SLIP_BINS - 1].iter().all(Option::is_none));
    }

    #[test]
    fn a_new_match_starts_the_match_figures_again_and_keeps_the_seq_book() {
        let mut robot = RobotAccumulator::new("r1");
        for i in 0..1500 {
            robot.on_state(state("left", i * 20_000, WheelState::Slipping));
        }
        assert_eq!(
            robot.on_event(&event(1, 29_000_000, EventKind::Slip, Phase::Start)),
            EventNews::New
        );
        let before = robot.health();
        assert!(before.wheels["left"].slip_share > 0.99);
        assert_eq!(before.events_by_kind[&EventKind::Slip], 1);
        assert!(before.health_history.len() >= 6);

        robot.start_match();
        for i in 1500..2000 {
            robot.on_state(state("left", i * 20_000, WheelState::Adherence));
        }
        let after = robot.health();
        assert_eq!(after.wheels["left"].slip_share, 0.0);
        assert!(after.events_by_kind.is_empty());
        assert!(
            after.health_history.iter().all(|p| p.0 >= 30_000_000),
            "{:?}",
            after.health_history
        );
        // The same run's events: a repeat is still a repeat, the next is new.
        assert_eq!(
            robot.on_event(&event(1, 29_000_000, EventKind::Slip, Phase::Start)),
            EventNews::Repeat
        );
        assert_eq!(
            robot.on_event(&event(2, 39_000_000, EventKind::Slip, Phase::End)),
            EventNews::New
        );
        assert_eq!(after.events_received, 1);
    }

    #[test]
    fn snapshots_are_kept_by_event_seq_for_the_present_run_only() {
        let snapshot = |seq: u64, wheel: &str| SnapshotMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r1".into(),
            wheel: wheel.into(),
            event_seq: seq,
            t0_unix_us: 0,
            dt_us: 1000,
            current_a: vec![1.0],
            speed_mps: vec![0.5],
            ref_mps: vec![0.5],
            state: vec![WheelState::Adherence],
        };
        let mut robot = RobotAccumulator::new("r1");
        robot.on_event(&event(1, 0, EventKind::Slip, Phase::Start));
        robot.on_snapshot(snapshot(1, "left"));
        robot.on_snapshot(snapshot(1, "right"));
        for seq in 2..=KEPT_SNAPSHOTS as u64 {
            robot.on_snapshot(snapshot(seq, "left"));
        }
        let wheels: Vec<String> = robot.snapshots(1).into_iter().map(|s| s.wheel).collect();
        assert_eq!(wheels, ["right"], "the oldest went first");
        assert_eq!(robot.snapshots(7).len(), 1);
        assert!(robot.snapshots(KEPT_SNAPSHOTS as u64 + 1).is_empty());
        let mut reboot = event(1, 10, EventKind::Slip, Phase::Start);
        reboot.boot_unix_us = Some(2);
        robot.on_event(&reboot);
        assert!(robot.snapshots(7).is_empty());
    }

    #[test]
    fn a_robot_seeded_from_the_recordings_is_asked_only_for_what_followed() {
        let run = RecordedRun {
            boot_unix_us: 1,
            seqs: (40..=60).filter(|s| *s != 50).collect(),
        };
        let mut robot = RobotAccumulator::seeded("r1", &run);
        // What the agent sends again is a repeat, not recorded anew.
        assert_eq!(
            robot.on_event(&event(45, 0, EventKind::Slip, Phase::Start)),
            EventNews::Repeat
        );
        assert_eq!(
            robot.on_event(&event(63, 0, EventKind::Slip, Phase::Start)),
            EventNews::AfterGap(SeqGap { from: 61, to: 62 })
        );
        // The gap inside the recorded run is still missing; nothing before 40 is.
        assert_eq!(robot.health().missing_seqs, 3);
        assert_eq!(
            robot.events(0, None, 10).len(),
            1,
            "only the new event is kept"
        );
        // Another run of the agent counts from 1 again.
        let mut reboot = event(1, 10, EventKind::Slip, Phase::Start);
        reboot.boot_unix_us = Some(2);
        assert_eq!(robot.on_event(&reboot), EventNews::New);
    }

    #[test]
    fn a_long_run_keeps_only_its_gaps_in_the_seq_book() {
        let mut robot = RobotAccumulator::new("r1");
        for seq in (1..=100_000).filter(|s| *s != 500) {
            robot.on_event(&event(seq, 0, EventKind::Slip, Phase::End));
        }
        // Everything after the one gap waits above it; filled, the book empties.
        assert_eq!(robot.seen_seqs.len(), 100_000 - 500);
        assert_eq!(robot.health().missing_seqs, 1);
        robot.on_event(&event(500, 0, EventKind::Slip, Phase::End));
        assert!(robot.seen_seqs.is_empty());
        assert_eq!(robot.contiguous_seq, 100_000);
        assert_eq!(robot.health().missing_seqs, 0);
        assert_eq!(
            robot.on_event(&event(7, 0, EventKind::Slip, Phase::End)),
            EventNews::Repeat
        );
        // The kept events never outgrow the room made for them at the start.
        assert_eq!(robot.events.len(), KEPT_EVENTS);
        assert!(robot.events.capacity() < KEPT_EVENTS + KEPT_EVENTS / 8);
    }

    #[test]
    fn a_clean_robot_scores_100_and_a_slipping_one_less() {
        let mut clean = RobotAccumulator::new("clean");
        let mut slippy = RobotAccumulator::new("slippy");
        for i in 0..3000 {
            let t = i * 20_000;
            for wheel in ["left", "right"] {
                clean.on_state(state(wheel, t, WheelState::Adherence));
                let s = if i % 2 == 0 {
                    WheelState::Slipping
                } else {
                    WheelState::Adherence
                };
                slippy.on_state(state(wheel, t, s));
            }
        }
        assert_eq!(clean.health().health_score, 100.0);
        let h = slippy.health();
        assert!((h.wheels["left"].slip_share - 0.5).abs() < 1e-9);
        // 40 * 0.5 off for the slip share.
        assert!((h.health_score - 80.0).abs() < 0.05, "{}", h.health_score);
        let mut robots = BTreeMap::new();
        robots.insert("slippy".to_owned(), slippy);
        robots.insert("clean".to_owned(), clean);
        let team = team_health("t", &robots, None);
        assert_eq!(team.robots[0].robot, "clean");
        assert_eq!(team.wheels_by_slip[0].0.split('/').next(), Some("slippy"));
    }

    #[test]
    fn events_count_per_minute_blocked_time_and_seq_gaps() {
        let mut r = RobotAccumulator::new("r1");
        r.on_state(state("left", 0, WheelState::Steady));
        assert_eq!(
            r.on_event(&event(1, 1_000_000, EventKind::Blocking, Phase::Start)),
            EventNews::New
        );
        assert_eq!(
            r.on_event(&event(2, 3_000_000, EventKind::Blocking, Phase::End)),
            EventNews::New
        );
        assert_eq!(
            r.on_event(&event(5, 4_000_000, EventKind::Slip, Phase::Start)),
            EventNews::AfterGap(SeqGap { from: 3, to: 4 })
        );
        assert_eq!(
            r.on_event(&event(5, 4_000_000, EventKind::Slip, Phase::Start)),
            EventNews::Repeat
        );
        let h = r.health();
        assert_eq!(h.missing_seqs, 2);
        assert_eq!(h.events_repeated, 1);
        assert!((h.wheels["left"].blocked_s - 2.0).abs() < 1e-9);
        assert_eq!(h.events_by_kind[&EventKind::Slip], 1);
        // The missing ones arrive: no gap left.
        r.on_event(&event(3, 3_500_000, EventKind::Reversal, Phase::Start));
        r.on_event(&event(4, 3_600_000, EventKind::Reversal, Phase::End));
        assert_eq!(r.health().missing_seqs, 0);
        assert_eq!(
            r.events(2, None, 10)
                .iter()
                .map(|e| e.seq)
                .collect::<Vec<_>>(),
            [5, 3, 4]
        );
        assert_eq!(r.events(0, Some(EventKind::Slip), 10).len(), 1);
    }

    fn health_at(t_s: i64, last_event_seq: u64) -> HealthMsg {
        HealthMsg {
            robot: "r1".into(),
            t_unix_us: t_s * 1_000_000,
            boot_unix_us: 1,
            last_event_seq,
            ..HealthMsg::default()
        }
    }

    #[test]
    fn the_last_events_of_a_burst_lost_are_asked_for_a_health_later() {
        let mut r = RobotAccumulator::new("r1");
        let slip = |seq| event(seq, 0, EventKind::Slip, Phase::Start);
        r.on_event(&slip(1));
        r.on_event(&slip(2));
        // Events 3 and 4 issued; may still be on their way.
        assert_eq!(r.on_health(&health_at(1, 4)), None);
        assert_eq!(r.health().missing_seqs, 2);
        r.on_event(&slip(3));
        // A health later 4 is still missing: ask for those after 3.
        assert_eq!(r.on_health(&health_at(2, 4)), Some(3));
        // Not again while that ask may still be answered.
        assert_eq!(r.on_health(&health_at(3, 4)), None);
        assert_eq!(r.on_health(&health_at(5, 4)), Some(3));
        r.on_event(&slip(4));
        assert_eq!(r.on_health(&health_at(9, 4)), None);
        assert_eq!(r.health().missing_seqs, 0);
    }

    #[test]
    fn events_gone_from_the_agents_buffer_are_not_asked_for_again() {
        let mut r = RobotAccumulator::new("r1");
        let slip = |seq| event(seq, 0, EventKind::Slip, Phase::Start);
        r.on_event(&slip(1));
        r.on_health(&health_at(1, 9));
        assert_eq!(r.on_health(&health_at(2, 9)), Some(1));
        // The agent kept 6 to 9 only: 2 to 5 are gone.
        let kept: Vec<EventMsg> = (6..=9).map(slip).collect();
        for e in &kept {
            r.on_event(e);
        }
        r.on_recovered(1, &kept);
        assert_eq!(r.on_health(&health_at(9, 9)), None);
        // Still missing, and said so.
        assert_eq!(r.health().missing_seqs, 4);
        // A health of a new run starts afresh.
        let mut next = health_at(10, 2);
        next.boot_unix_us = 2;
        assert_eq!(r.on_health(&next), None);
        assert_eq!(r.health().missing_seqs, 2);
        next.t_unix_us += 1_000_000;
        assert_eq!(r.on_health(&next), Some(0));
    }

    #[test]
    fn a_new_agent_run_starts_seq_afresh() {
        let mut r = RobotAccumulator::new("r1");
        r.on_event(&event(1, 0, EventKind::Slip, Phase::Start));
        r.on_event(&event(2, 1, EventKind::Slip, Phase::End));
        let mut again = event(1, 2, EventKind::Slip, Phase::Start);
        again.boot_unix_us = Some(99);
        assert_eq!(r.on_event(&again), EventNews::New);
        assert_eq!(r.highest_seq(), 1);
    }
}
