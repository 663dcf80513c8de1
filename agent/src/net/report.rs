//! What the robot tells the coach, from the loop's ticks: wheel state
//! decimated to `reporting.state_rate_hz`, every event with the robot's
//! `seq` (those below `min_event_severity` counted, not sent), and a
//! snapshot of the raw signals from `snapshot_pre_ms` before to
//! `snapshot_post_ms` after each event start, at most `snapshots_per_min`
//! in any 60 s.
//! It runs on the loop's own clock, so a replay at any pace reports the same.

use std::collections::{BTreeMap, HashSet, VecDeque};

use datcos_core::can::bus_load::MotorController;
use datcos_core::events::{EventKind, Phase};
use datcos_core::observer::WheelState;
use datcos_core::telemetry::{
    EventMsg, HealthMsg, PoseMsg, SchemaVersion, SnapshotMsg, WheelStateMsg,
};
use datcos_core::thresholds::ReportingRates;

use crate::realtime::rt_loop::LoopTiming;
use crate::realtime::tick::{EventSite, Tick, WHEELS, WheelRow};

/// The window `snapshots_per_min` counts over, µs.
const SNAPSHOT_WINDOW_US: i64 = 60_000_000;

/// Snapshots allowed in any minute: `snapshots_per_min`, rounded down.
fn snapshots_per_minute(rates: &ReportingRates) -> usize {
    rates.snapshots_per_min.max(0.0) as usize
}

/// Longest snapshot window either side of an event the thresholds allow, ms.
const MAX_WINDOW_MS: u64 = 2000;

/// `x` to `1 / per_unit`: values go out at the sensors' resolution, not
/// `f32`'s nine digits, which keeps the JSON short on the wireless. Dividing by
/// the integer scale gives the f32 nearest the decimal, which prints short.
fn quantised(x: f32, per_unit: f32) -> f32 {
    (x * per_unit).round() / per_unit
}

/// Current to 10 mA.
fn amps(x: f32) -> f32 {
    quantised(x, 100.0)
}

/// Speeds, ratios and indices to a thousandth.
fn milli(x: f32) -> f32 {
    quantised(x, 1000.0)
}

/// A message for the network.
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// One wheel's decimated state.
    State(WheelStateMsg),
    /// An event.
    Event(EventMsg),
    /// A window of raw signals around an event.
    Snapshot(SnapshotMsg),
    /// The external tracker's fix, when the reporter passes them on.
    Pose(PoseMsg),
}

#[derive(Debug, Clone)]
struct PendingSnapshot {
    wheel: usize,
    event_seq: u64,
    until_unix_us: i64,
    rows: Vec<(i64, WheelRow)>,
}

/// Counters the reporter keeps for health.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReportCounters {
    /// Event starts by kind, reported or not.
    pub events_by_kind: BTreeMap<EventKind, u64>,
    /// Events below the severity floor.
    pub events_suppressed: u64,
    /// Snapshots sent.
    pub snapshots_sent: u64,
    /// Snapshots over the per-minute budget.
    pub snapshots_dropped: u64,
    /// Last event `seq` issued.
    pub last_event_seq: u64,
}

/// Turns ticks into the robot's messages.
#[derive(Debug, Clone)]
pub struct Reporter {
    team: String,
    robot: String,
    boot_unix_us: i64,
    rates: ReportingRates,
    state_phase_us: [f64; 2],
    state_seq: [u64; 2],
    history: [VecDeque<(i64, WheelRow)>; 2],
    pending: Vec<PendingSnapshot>,
    // Start times of the snapshots of the last minute, µs, oldest first.
    snapshot_starts: VecDeque<i64>,
    suppressed_open: HashSet<(usize, EventKind)>,
    counters: ReportCounters,
    poses: bool,
}

impl Reporter {
    /// The reporter of `robot` in `team`, started at `boot_unix_us`.
    pub fn new(team: &str, robot: &str, boot_unix_us: i64, rates: &ReportingRates) -> Self {
        // Enough rows for the longest window at 1 kHz, allocated once.
        let rows = MAX_WINDOW_MS as usize + 1;
        Self {
            team: team.to_owned(),
            robot: robot.to_owned(),
            boot_unix_us,
            rates: *rates,
            // The first row of each wheel goes out at once.
            state_phase_us: [f64::INFINITY; 2],
            state_seq: [0; 2],
            history: [VecDeque::with_capacity(rows), VecDeque::with_capacity(rows)],
            pending: Vec::new(),
            snapshot_starts: VecDeque::with_capacity(snapshots_per_minute(rates)),
            suppressed_open: HashSet::new(),
            counters: ReportCounters::default(),
            poses: false,
        }
    }

    /// Passes the tracker's fixes on as `pose` messages (the simulator's
    /// tracker standing in for a field camera).
    #[must_use]
    pub fn with_poses(mut self, poses: bool) -> Self {
        self.poses = poses;
        self
    }

    /// New reporting rates, from the next tick on.
    pub fn set_rates(&mut self, rates: &ReportingRates) {
        self.rates = *rates;
        let more = snapshots_per_minute(rates).saturating_sub(self.snapshot_starts.len());
        self.snapshot_starts.reserve(more);
    }

    /// The reporting rates in force.
    pub fn rates(&self) -> &ReportingRates {
        &self.rates
    }

    /// The counters so far.
    pub fn counters(&self) -> &ReportCounters {
        &self.counters
    }

    /// The messages one tick gives, into `out`.
    pub fn on_tick(&mut self, tick: &Tick, out: &mut Vec<Outgoing>) {
        let period_us = 1e6 / f64::from(self.rates.state_rate_hz);
        for (wheel, row) in tick.rows.iter().enumerate() {
            let Some(row) = row else { continue };
            self.keep(wheel, tick.t_unix_us, *row);
            let phase = &mut self.state_phase_us[wheel];
            *phase += f64::from(tick.row_period_us);
            // Half a microsecond of slack absorbs rounding of the period.
            if *phase + 0.5 >= period_us {
                *phase = if phase.is_finite() {
                    (*phase - period_us).clamp(0.0, period_us)
                } else {
                    0.0
                };
                self.state_seq[wheel] += 1;
                out.push(Outgoing::State(self.state_msg(wheel, tick.t_unix_us, row)));
            }
        }
        for (site, event) in tick.events() {
            self.on_event(tick, site, event, out);
        }
        if let Some(pose) = tick.pose.filter(|_| self.poses) {
            out.push(Outgoing::Pose(PoseMsg {
                v: SchemaVersion,
                team: self.team.clone(),
                robot: self.robot.clone(),
                t_unix_us: tick.t_unix_us,
                // A millimetre and a milliradian: the camera's own error is 20 mm.
                x_m: f64::from(milli(pose.x_m as f32)),
                y_m: f64::from(milli(pose.y_m as f32)),
                heading_rad: f64::from(milli(pose.heading_rad as f32)),
                source: Some("sim_tracker".to_owned()),
            }));
        }
        self.finish_snapshots(tick.t_unix_us, tick.row_period_us, out);
    }

    fn keep(&mut self, wheel: usize, t_unix_us: i64, row: WheelRow) {
        let history = &mut self.history[wheel];
        let horizon = t_unix_us - MAX_WINDOW_MS as i64 * 1000;
        while history.front().is_some_and(|(t, _)| *t < horizon) {
            history.pop_front();
        }
        history.push_back((t_unix_us, row));
        for pending in &mut self.pending {
            if pending.wheel == wheel && t_unix_us <= pending.until_unix_us {
                pending.rows.push((t_unix_us, row));
            }
        }
    }

    fn on_event(
        &mut self,
        tick: &Tick,
        site: EventSite,
        event: &datcos_core::events::WheelEvent,
        out: &mut Vec<Outgoing>,
    ) {
        let site_index = match site {
            EventSite::Wheel(i) => i,
            EventSite::Both => 2,
        };
        let key = (site_index, event.kind);
        if event.phase == Phase::Start {
            *self.counters.events_by_kind.entry(event.kind).or_default() += 1;
        }
        // An end follows its start: sent if the start was.
        let below = match event.phase {
            Phase::Start => {
                let below = event.severity < self.rates.min_event_severity;
                if below {
                    self.suppressed_open.insert(key);
                }
                below
            }
            Phase::End => self.suppressed_open.remove(&key),
        };
        if below {
            self.counters.events_suppressed += 1;
            return;
        }
        self.counters.last_event_seq += 1;
        let seq = self.counters.last_event_seq;
        out.push(Outgoing::Event(EventMsg {
            v: SchemaVersion,
            team: self.team.clone(),
            robot: self.robot.clone(),
            wheel: site.name().to_owned(),
            seq,
            t_unix_us: tick.t_unix_us,
            kind: event.kind,
            phase: event.phase,
            level: event.level,
            action: event.action,
            severity: milli(event.severity),
            duration_ms: (event.phase == Phase::End).then_some(event.duration_ms),
            boot_unix_us: Some(self.boot_unix_us),
        }));
        if event.phase == Phase::Start {
            self.start_snapshot(site, seq, tick.t_unix_us);
        }
    }

    fn start_snapshot(&mut self, site: EventSite, event_seq: u64, t_unix_us: i64) {
        // At most the budget in any minute, the first included: a bucket
        // that starts full lets twice the budget through in a busy minute,
        // which is what took the link past its 64 kbit/s.
        while self
            .snapshot_starts
            .front()
            .is_some_and(|&t| t <= t_unix_us - SNAPSHOT_WINDOW_US)
        {
            self.snapshot_starts.pop_front();
        }
        if self.snapshot_starts.len() >= snapshots_per_minute(&self.rates) {
            self.counters.snapshots_dropped += 1;
            return;
        }
        self.snapshot_starts.push_back(t_unix_us);
        let pre_us = (f64::from(self.rates.snapshot_pre_ms) * 1000.0) as i64;
        let post_us = (f64::from(self.rates.snapshot_post_ms) * 1000.0) as i64;
        let wheels = match site {
            EventSite::Wheel(i) => i..i + 1,
            EventSite::Both => 0..WHEELS.len(),
        };
        for wheel in wheels {
            let rows = self.history[wheel]
                .iter()
                .filter(|(t, _)| *t >= t_unix_us - pre_us)
                .copied()
                .collect();
            self.pending.push(PendingSnapshot {
                wheel,
                event_seq,
                until_unix_us: t_unix_us + post_us,
                rows,
            });
        }
    }

    fn finish_snapshots(&mut self, t_unix_us: i64, row_period_us: u32, out: &mut Vec<Outgoing>) {
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].until_unix_us <= t_unix_us {
                let pending = self.pending.swap_remove(i);
                self.counters.snapshots_sent += 1;
                out.push(Outgoing::Snapshot(
                    self.snapshot_msg(&pending, row_period_us),
                ));
            } else {
                i += 1;
            }
        }
    }

    fn snapshot_msg(&self, pending: &PendingSnapshot, dt_us: u32) -> SnapshotMsg {
        let rows = &pending.rows;
        SnapshotMsg {
            v: SchemaVersion,
            team: self.team.clone(),
            robot: self.robot.clone(),
            wheel: WHEELS[pending.wheel].to_owned(),
            event_seq: pending.event_seq,
            t0_unix_us: rows.first().map_or(pending.until_unix_us, |(t, _)| *t),
            dt_us,
            current_a: rows.iter().map(|(_, r)| amps(r.current_a)).collect(),
            speed_mps: rows.iter().map(|(_, r)| milli(r.speed_mps)).collect(),
            ref_mps: rows.iter().map(|(_, r)| milli(r.ref_mps)).collect(),
            state: rows
                .iter()
                .map(|(_, r)| r.state)
                .collect::<Vec<WheelState>>(),
        }
    }

    fn state_msg(&self, wheel: usize, t_unix_us: i64, row: &WheelRow) -> WheelStateMsg {
        WheelStateMsg {
            v: SchemaVersion,
            team: self.team.clone(),
            robot: self.robot.clone(),
            wheel: WHEELS[wheel].to_owned(),
            seq: self.state_seq[wheel],
            t_unix_us,
            current_a: amps(row.current_a),
            speed_mps: milli(row.speed_mps),
            ref_mps: milli(row.ref_mps),
            state: row.state,
            tcs_index: milli(row.tcs_index),
            slip_ratio: row.slip_ratio.map(milli),
            mu_est: row.mu_est.map(milli),
            optimal_slip: row.optimal_slip.map(milli),
            contact_force_n: row.contact_force_n.map(|f| quantised(f, 10.0)),
            accel_limit_mps2: None,
            mu_gradient: row.mu_gradient.map(milli),
        }
    }

    /// The robot's health at `tick`, with the loop's timing and the bytes
    /// the network side has sent.
    pub fn health(
        &self,
        tick: &Tick,
        timing: &LoopTiming,
        bytes_sent: u64,
        events_buffered: u64,
        bus_load: Option<f32>,
    ) -> HealthMsg {
        let c = &self.counters;
        HealthMsg {
            v: SchemaVersion,
            team: self.team.clone(),
            robot: self.robot.clone(),
            t_unix_us: tick.t_unix_us,
            loop_hz: timing.loop_hz as f32,
            loop_jitter_p99_us: timing.jitter_p99_us as f32,
            events_by_kind: c.events_by_kind.clone(),
            bytes_sent,
            dropped_samples: timing.dropped,
            thresholds_version: Some(tick.thresholds_version),
            boot_unix_us: self.boot_unix_us,
            loop_jitter_p50_us: timing.jitter_p50_us as f32,
            loop_jitter_max_us: timing.jitter_max_us as f32,
            last_event_seq: c.last_event_seq,
            events_suppressed: c.events_suppressed,
            events_buffered,
            snapshots_sent: c.snapshots_sent,
            snapshots_dropped: c.snapshots_dropped,
            can_frames: tick.link.frames,
            can_lost_frames: tick.link.lost_state_frames + tick.link.lost_event_frames,
            can_bad_frames: tick.link.bad_frames,
            can_bus_load: bus_load,
            odometry_degraded: tick.odometry_degraded,
            odometry_degraded_m: tick.odometry.degraded_m as f32,
            reaction: Some(tick.reaction.name().to_owned()),
            teleop: tick.teleop,
            traction_mode: Some(tick.traction_mode.name().to_owned()),
            traction_limited: tick.traction_limited,
            wheel_controller: Some(
                tick.wheel_controller
                    .map_or("datcos", MotorController::name)
                    .to_owned(),
            ),
            silent_wheels: WHEELS
                .iter()
                .zip(tick.silent_wheels)
                .filter(|(_, silent)| *silent)
                .map(|(wheel, _)| (*wheel).to_owned())
                .collect(),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::events::{Action, Level, WheelEvent};
    use datcos_core::thresholds::Thresholds;
    use std::collections::HashMap;

    fn row(speed_mps: f32) -> WheelRow {
        WheelRow {
            current_a: 2.0,
            speed_mps,
            ref_mps: 1.0,
            state: WheelState::Steady,
            tcs_index: 0.0,
            slip_ratio: None,
            mu_est: None,
            optimal_slip: None,
            contact_force_n: None,
            mu_gradient: None,
        }
    }

    fn event(phase: Phase, severity: f32) -> WheelEvent {
        WheelEvent {
            kind: EventKind::Slip,
            phase,
            level: Level::Local,
            action: Action::ReduceReference,
            severity,
            duration_ms: 0.0,
        }
    }

    fn tick(t_ms: u64) -> Tick {
        let mut tick = Tick::new(t_ms, 1_000_000 + t_ms as i64 * 1000);
        tick.rows = [Some(row(t_ms as f32)), Some(row(0.0))];
        tick
    }

    /// Runs `ms` ticks; `events` puts events on the ticks it names.
    fn run(reporter: &mut Reporter, ms: u64, events: impl Fn(u64, &mut Tick)) -> Vec<Outgoing> {
        let mut out = Vec::new();
        for t in 0..ms {
            let mut tick = tick(t);
            events(t, &mut tick);
            reporter.on_tick(&tick, &mut out);
        }
        out
    }

    fn rates() -> ReportingRates {
        Thresholds::default().reporting
    }

    #[test]
    fn state_is_decimated_to_its_rate_per_wheel() {
        let mut reporter = Reporter::new("t", "r1", 0, &rates());
        let out = run(&mut reporter, 1000, |_, _| {});
        let states: Vec<&WheelStateMsg> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::State(s) => Some(s),
                _ => None,
            })
            .collect();
        let left: Vec<u64> = states
            .iter()
            .filter(|s| s.wheel == "left")
            .map(|s| s.seq)
            .collect();
        // 50 Hz over one second, numbered without gaps.
        assert_eq!(left, (1..=50).collect::<Vec<_>>());
        assert_eq!(states.len(), 100);
        // 20 ms apart.
        let t: Vec<i64> = states
            .iter()
            .filter(|s| s.wheel == "left")
            .map(|s| s.t_unix_us)
            .collect();
        assert!(t.windows(2).all(|w| w[1] - w[0] == 20_000), "{t:?}");
    }

    #[test]
    fn events_get_gapless_seqs_and_a_snapshot_around_them() {
        let mut reporter = Reporter::new("t", "r1", 7, &rates());
        let out = run(&mut reporter, 1200, |t, tick| {
            if t == 400 {
                tick.push_event(EventSite::Wheel(0), event(Phase::Start, 0.5));
            }
            if t == 450 {
                tick.push_event(EventSite::Wheel(0), event(Phase::End, 0.6));
            }
            if t == 600 {
                tick.push_event(EventSite::Both, event(Phase::Start, 0.5));
            }
        });
        let events: Vec<&EventMsg> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Event(e) => Some(e),
                _ => None,
            })
            .collect();
        assert_eq!(events.iter().map(|e| e.seq).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(events[2].wheel, "both");
        assert_eq!(events[0].boot_unix_us, Some(7));
        let snapshots: Vec<&SnapshotMsg> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Snapshot(s) => Some(s),
                _ => None,
            })
            .collect();
        // One for the wheel's start, one per wheel for the robot's.
        assert_eq!(snapshots.len(), 3);
        let first = snapshots[0];
        assert_eq!((first.event_seq, first.wheel.as_str()), (1, "left"));
        assert_eq!(first.dt_us, 1000);
        assert_eq!(first.current_a.len(), 501, "250 ms either side at 1 kHz");
        assert_eq!(first.t0_unix_us, 1_000_000 + 150_000);
        // The left wheel's speed is its tick number: the window is 150..=650.
        assert_eq!(first.speed_mps.first(), Some(&150.0));
        assert_eq!(first.speed_mps.last(), Some(&650.0));
        assert_eq!(reporter.counters().events_by_kind[&EventKind::Slip], 2);
    }

    #[test]
    fn weak_events_are_counted_not_sent_and_snapshots_keep_to_their_budget() {
        let mut rates = rates();
        rates.min_event_severity = 0.3;
        rates.snapshots_per_min = 2.0;
        let mut reporter = Reporter::new("t", "r1", 0, &rates);
        let out = run(&mut reporter, 3000, |t, tick| {
            if t % 100 == 0 {
                let severity = if t % 200 == 0 { 0.1 } else { 0.9 };
                tick.push_event(EventSite::Wheel(1), event(Phase::Start, severity));
            }
            if t % 100 == 50 {
                tick.push_event(EventSite::Wheel(1), event(Phase::End, 0.9));
            }
        });
        let seqs: Vec<u64> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Event(e) => Some(e.seq),
                _ => None,
            })
            .collect();
        // 30 starts and 30 ends; the weak half of each is held back.
        assert_eq!(seqs, (1..=30).collect::<Vec<_>>());
        let c = reporter.counters();
        assert_eq!(c.events_suppressed, 30);
        assert_eq!(c.events_by_kind[&EventKind::Slip], 30);
        // A budget of 2 per minute: the first two go out, the rest are
        // dropped (3 s earn no third).
        assert_eq!(c.snapshots_sent, 2);
        assert_eq!(c.snapshots_dropped, 13);
    }

    #[test]
    fn no_minute_carries_more_snapshots_than_the_budget_the_first_neither() {
        let mut rates = rates();
        rates.snapshots_per_min = 6.0;
        let mut reporter = Reporter::new("t", "r1", 0, &rates);
        // An event start every 2 s for three minutes: 30 a minute asked for.
        let out = run(&mut reporter, 180_000, |t, tick| {
            if t % 2000 == 0 {
                tick.push_event(EventSite::Wheel(0), event(Phase::Start, 0.9));
            }
            if t % 2000 == 1000 {
                tick.push_event(EventSite::Wheel(0), event(Phase::End, 0.9));
            }
        });
        // Each snapshot at its event's time.
        let event_at: HashMap<u64, i64> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Event(e) => Some((e.seq, e.t_unix_us)),
                _ => None,
            })
            .collect();
        let starts: Vec<i64> = out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Snapshot(s) => Some(event_at[&s.event_seq]),
                _ => None,
            })
            .collect();
        // Every 60 s window from the start holds six at most.
        for (i, &t) in starts.iter().enumerate() {
            let in_window = starts[i..]
                .iter()
                .take_while(|&&u| u < t + 60_000_000)
                .count();
            assert!(
                in_window <= 6,
                "{in_window} snapshots in the minute from {t}"
            );
        }
        // And the budget is used: six in each of the three minutes.
        assert_eq!(starts.len(), 18, "{starts:?}");
    }
}
