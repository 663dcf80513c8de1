//! `datcos-agent load`: many virtual robots' traffic, for sizing a coach's
//! machine. One simulated robot plays the scenario once through the real
//! node, bus and reporter code; its messages become a timed script that
//! each virtual robot replays in real time from its own offset, with its
//! own name, a gapless `seq`, the current clock, its own Zenoh session,
//! liveliness token and 1 Hz health.
//!
//! The sessions open [`OPENING_AT_ONCE`] at a time, with a progress bar on
//! a terminal; each robot plays from the moment its session is up. A robot
//! stops sending at its end (or at Ctrl-C) and has [`FLUSH_S`] more to get
//! out what was due and close: what it could not is counted as `unsent`,
//! so the load always ends within that time and its report says what was
//! lost. Rates are over the time the robots actually played.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use datcos_core::pipeline::PipelineError;
use datcos_core::telemetry::{HealthMsg, SchemaVersion};
use datcos_core::thresholds::{ThresholdError, Thresholds};
use datcos_sim::scenario::ScenarioError;
use serde::Serialize;
use tokio_util::sync::CancellationToken;

use crate::net::report::{Outgoing, Reporter};
use crate::net::zenoh_io::{RobotPublisher, ZenohError};
use crate::realtime::tick::WHEELS;
use crate::settings::DEFAULT_CONNECT;
use crate::sources::sim_robot::{SimRobot, SimRobotError};
use datcos_core::telemetry::keys::RobotKeys;
use datcos_net::clock::unix_now_us;
use datcos_net::session::{self, Mode, SessionOptions};

/// The flags of `datcos-agent load`.
#[derive(Debug, Clone, clap::Args)]
pub struct LoadArgs {
    /// Virtual robots, each with its own Zenoh session.
    #[arg(long, default_value_t = 5)]
    pub robots: usize,
    /// Wheel state rate per wheel, Hz.
    #[arg(long, default_value_t = 50.0)]
    pub rate: f32,
    /// How long to run, s.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Zenoh endpoint of the router; repeat for several.
    #[arg(long = "connect", default_value = DEFAULT_CONNECT)]
    pub connect: Vec<String>,
    /// Team of the virtual robots.
    #[arg(long, default_value = "datcos")]
    pub team: String,
    /// The virtual robots are named PREFIX1, PREFIX2, ...
    #[arg(long, default_value = "load")]
    pub prefix: String,
    /// Scenario whose traffic is replayed.
    #[arg(long, default_value = "match")]
    pub scenario: String,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The load could not run.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// `--robots` out of range.
    #[error("--robots: 1 to 1000")]
    Robots,
    /// `--seconds` not a positive number.
    #[error("--seconds: a positive number")]
    Seconds,
    /// `--rate` makes invalid thresholds.
    #[error("--rate")]
    Rate(#[source] ThresholdError),
    /// The scenario would not load or play.
    #[error("scenario")]
    Scenario(#[source] ScenarioError),
    /// The scenario's node pipeline could not be built.
    #[error("scenario: node pipeline")]
    Pipeline(#[source] PipelineError),
    /// Zenoh refused.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
}

impl From<SimRobotError> for LoadError {
    fn from(e: SimRobotError) -> Self {
        match e {
            SimRobotError::Scenario(source) => Self::Scenario(source),
            SimRobotError::Pipeline(source) => Self::Pipeline(source),
        }
    }
}

/// Sessions opened at the same time.
pub const OPENING_AT_ONCE: usize = 16;
/// Seconds a robot has after its end to send what was due and close.
pub const FLUSH_S: f64 = 3.0;

/// One timed message of the script.
#[derive(Debug, Clone)]
struct Timed {
    t_ms: u64,
    message: Outgoing,
}

/// What the load sent.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoadReport {
    /// Virtual robots that played (their session opened).
    pub robots: usize,
    /// Seconds from the first robot's start to the last one's end.
    pub seconds: f64,
    /// Seconds played, summed over the robots.
    pub robot_seconds: f64,
    /// Whether it was stopped before `--seconds` (Ctrl-C).
    pub stopped_early: bool,
    /// Messages due that could not be sent within the flush time.
    pub unsent: u64,
    /// Wheel-state messages sent.
    pub states: u64,
    /// Events sent.
    pub events: u64,
    /// Snapshots sent.
    pub snapshots: u64,
    /// Health messages sent.
    pub health: u64,
    /// Payload bytes sent.
    pub bytes: u64,
    /// Messages per second, all robots (0 when nothing played).
    pub messages_per_s: f64,
    /// Payload kbit per second per robot, over the time it played.
    pub kbit_per_s_per_robot: f64,
}

/// The script: one pass of the scenario's messages at `rate_hz`.
fn script(scenario: &str, rate_hz: f32, span_ms: u64) -> Result<Vec<Timed>, LoadError> {
    let scenario = datcos_sim::scenario::load(scenario).map_err(LoadError::Scenario)?;
    let mut thresholds = Thresholds::default();
    thresholds.reporting.state_rate_hz = rate_hz;
    thresholds.validate().map_err(LoadError::Rate)?;
    let mut robot = SimRobot::new(&scenario, &thresholds, 1, 0)?;
    let mut reporter = Reporter::new("template", "template", 0, &thresholds.reporting);
    let mut out = Vec::new();
    let mut timed = Vec::new();
    for _ in 0..span_ms {
        let tick = robot.tick();
        out.clear();
        reporter.on_tick(&tick, &mut out);
        timed.extend(out.drain(..).map(|message| Timed {
            t_ms: tick.t_ms,
            message,
        }));
    }
    Ok(timed)
}

/// Counters of one virtual robot.
#[derive(Debug, Clone, Copy, Default)]
struct Sent {
    states: u64,
    events: u64,
    snapshots: u64,
    health: u64,
    unsent: u64,
    bytes: u64,
    started: Option<Instant>,
    ended: Option<Instant>,
}

/// One virtual robot: the script's messages under its own name, with a
/// gapless `seq` and the current clock.
struct Player {
    publisher: RobotPublisher,
    keys: RobotKeys,
    boot_unix_us: i64,
    sent: Sent,
    seq: u64,
    state_seq: [u64; 2],
    /// The script's event seq to this robot's, for the snapshots.
    seq_of: HashMap<u64, u64>,
}

impl Player {
    fn new(publisher: RobotPublisher) -> Self {
        Self {
            keys: publisher.keys().clone(),
            publisher,
            boot_unix_us: unix_now_us(),
            sent: Sent::default(),
            seq: 0,
            state_seq: [0; 2],
            seq_of: HashMap::new(),
        }
    }

    /// Sends one of the script's messages as this robot's, now.
    async fn send(&mut self, message: Outgoing) {
        let t_unix_us = unix_now_us();
        let (robot, team) = (self.keys.robot(), self.keys.team());
        let result = match message {
            Outgoing::State(mut m) => {
                let w = usize::from(m.wheel != WHEELS[0]);
                self.state_seq[w] += 1;
                (m.robot, m.team, m.seq, m.t_unix_us) =
                    (robot.into(), team.into(), self.state_seq[w], t_unix_us);
                self.sent.states += 1;
                self.publisher.state(&m).await
            }
            Outgoing::Event(mut m) => {
                self.seq += 1;
                self.seq_of.insert(m.seq, self.seq);
                (m.robot, m.team, m.seq, m.t_unix_us) =
                    (robot.into(), team.into(), self.seq, t_unix_us);
                m.boot_unix_us = Some(self.boot_unix_us);
                self.sent.events += 1;
                self.publisher.event(&m).await
            }
            Outgoing::Pose(mut m) => {
                (m.robot, m.team, m.t_unix_us) = (robot.into(), team.into(), t_unix_us);
                self.publisher.pose(&m).await
            }
            Outgoing::Snapshot(mut m) => {
                let event_seq = self.seq_of.get(&m.event_seq).copied().unwrap_or(self.seq);
                let span_us = i64::from(m.dt_us) * m.current_a.len() as i64;
                (m.robot, m.team, m.event_seq, m.t0_unix_us) =
                    (robot.into(), team.into(), event_seq, t_unix_us - span_us);
                self.sent.snapshots += 1;
                self.publisher.snapshot(&m).await
            }
        };
        if let Err(e) = result {
            tracing::debug!("load message not sent: {e}");
        }
    }

    async fn send_health(&mut self) {
        self.sent.health += 1;
        let health = HealthMsg {
            v: SchemaVersion,
            team: self.keys.team().into(),
            robot: self.keys.robot().into(),
            t_unix_us: unix_now_us(),
            loop_hz: 1000.0,
            bytes_sent: self.publisher.bytes_sent(),
            boot_unix_us: self.boot_unix_us,
            last_event_seq: self.seq,
            ..HealthMsg::default()
        };
        let _ = self.publisher.health(&health).await;
    }

    /// What it sent; its publishers are undeclared.
    async fn finish(mut self) -> Sent {
        self.sent.bytes = self.publisher.bytes_sent();
        let _ = self.publisher.undeclare().await;
        self.sent
    }
}

/// How a virtual robot plays: its share of the script and its time.
#[derive(Debug, Clone)]
struct Part {
    script: Arc<Vec<Timed>>,
    span_ms: u64,
    offset_ms: u64,
    seconds: f64,
}

/// Plays `part` as one virtual robot, from now for its seconds or until
/// `stop`, then flushes for at most [`FLUSH_S`].
async fn play(publisher: RobotPublisher, part: Part, stop: CancellationToken) -> Sent {
    let start = Instant::now();
    let end = start + Duration::from_secs_f64(part.seconds);
    let flushed_by = tokio::time::Instant::from_std(end + Duration::from_secs_f64(FLUSH_S));
    let script = &part.script;
    let mut player = Player::new(publisher);
    player.sent.started = Some(start);
    // Position in the script, in virtual ms since its start.
    let mut index = script.partition_point(|m| m.t_ms < part.offset_ms);
    let mut lap_ms = 0_u64;
    let mut every = tokio::time::interval(Duration::from_millis(20));
    let mut next_health = Duration::ZERO;
    let stopped = stop.clone();
    let sending = async {
        while Instant::now() < end && !stopped.is_cancelled() {
            tokio::select! {
                _ = every.tick() => {}
                () = stopped.cancelled() => break,
            }
            let now_ms = part.offset_ms + start.elapsed().as_millis() as u64;
            while index < script.len() && script[index].t_ms + lap_ms <= now_ms {
                player.send(script[index].message.clone()).await;
                index += 1;
                if index == script.len() {
                    index = 0;
                    lap_ms += part.span_ms;
                }
            }
            if start.elapsed() >= next_health {
                next_health += Duration::from_secs(1);
                player.send_health().await;
            }
        }
    };
    // A send that blocks (a congested router) cannot hold the load past
    // its flush time: what was still due is counted.
    let on_time = tokio::time::timeout_at(flushed_by, sending).await.is_ok();
    let played_until = Instant::now().min(end);
    if !on_time {
        let now_ms = part.offset_ms + (played_until - start).as_millis() as u64;
        player.sent.unsent = script[index..]
            .iter()
            .take_while(|m| m.t_ms + lap_ms <= now_ms)
            .count() as u64
            + 1;
    }
    let keys = player.keys.clone();
    let Ok(mut sent) = tokio::time::timeout_at(flushed_by, player.finish()).await else {
        tracing::warn!(robot = keys.robot(), "did not close within the flush time");
        return Sent {
            unsent: 1,
            started: Some(start),
            ended: Some(played_until),
            ..Sent::default()
        };
    };
    sent.started = Some(start);
    sent.ended = Some(played_until);
    sent
}

/// Opens a robot's session and declares its publishers.
async fn open_robot(
    options: &SessionOptions,
    keys: RobotKeys,
) -> Result<(zenoh::Session, RobotPublisher), LoadError> {
    let session = zenoh::open(session::config(Mode::Peer, options).map_err(ZenohError::from)?)
        .await
        .map_err(|e| ZenohError::from_display(&e))?;
    let publisher = RobotPublisher::declare(&session, keys, &WHEELS).await?;
    Ok((session, publisher))
}

/// Runs the load until `seconds` pass or `stop`.
pub async fn run(args: &LoadArgs, stop: CancellationToken) -> Result<LoadReport, LoadError> {
    if args.robots == 0 || args.robots > 1000 {
        return Err(LoadError::Robots);
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(LoadError::Seconds);
    }
    // Up to one match of script, played in a loop when the run is longer.
    let span_ms = ((args.seconds * 1000.0) as u64).clamp(10_000, 120_000);
    let script = Arc::new(script(&args.scenario, args.rate, span_ms)?);
    let options = SessionOptions {
        connect: args.connect.clone(),
        lease_ms: Some(crate::settings::DEFAULT_LEASE_MS),
        compression: true,
        ..SessionOptions::default()
    };
    let bar = connecting_bar(args.robots);
    let opening = Arc::new(tokio::sync::Semaphore::new(OPENING_AT_ONCE));
    let mut robots = tokio::task::JoinSet::new();
    for i in 0..args.robots {
        let keys = RobotKeys::new(&args.team, &format!("{}{}", args.prefix, i + 1));
        let part = Part {
            script: Arc::clone(&script),
            span_ms,
            offset_ms: span_ms * i as u64 / args.robots as u64,
            seconds: args.seconds,
        };
        let (options, opening, stop, bar) = (
            options.clone(),
            Arc::clone(&opening),
            stop.clone(),
            bar.clone(),
        );
        robots.spawn(async move {
            let opened = {
                let Ok(_permit) = opening.acquire().await else {
                    return Ok(None);
                };
                tokio::select! {
                    opened = open_robot(&options, keys) => opened?,
                    () = stop.cancelled() => return Ok(None),
                }
            };
            bar.inc(1);
            let (session, publisher) = opened;
            let sent = play(publisher, part, stop).await;
            let closing = Duration::from_secs_f64(FLUSH_S);
            if tokio::time::timeout(closing, session.close())
                .await
                .is_err()
            {
                tracing::warn!("a session did not close within {FLUSH_S} s");
            }
            Ok::<_, LoadError>(Some(sent))
        });
    }
    let mut played = Vec::new();
    let mut failed = None;
    while let Some(joined) = robots.join_next().await {
        match joined {
            Ok(Ok(Some(sent))) => played.push(sent),
            Ok(Ok(None)) => {}
            Ok(Err(e)) => {
                // One robot that cannot connect stops the others.
                stop.cancel();
                failed.get_or_insert(e);
            }
            Err(e) => tracing::warn!("a virtual robot failed: {e}"),
        }
    }
    bar.finish_and_clear();
    if let Some(e) = failed {
        return Err(e);
    }
    Ok(report(&played, args.seconds))
}

fn connecting_bar(robots: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(robots as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("connecting robots [{bar:30}] {pos}/{len}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// The report over what the robots did; `seconds` is the run asked for.
fn report(played: &[Sent], seconds: f64) -> LoadReport {
    let mut report = LoadReport {
        robots: played.len(),
        ..LoadReport::default()
    };
    for sent in played {
        report.states += sent.states;
        report.events += sent.events;
        report.snapshots += sent.snapshots;
        report.health += sent.health;
        report.bytes += sent.bytes;
        report.unsent += sent.unsent;
        if let (Some(start), Some(end)) = (sent.started, sent.ended) {
            report.robot_seconds += (end - start).as_secs_f64();
        }
    }
    let first = played.iter().filter_map(|s| s.started).min();
    let last = played.iter().filter_map(|s| s.ended).max();
    if let (Some(first), Some(last)) = (first, last) {
        report.seconds = (last - first).as_secs_f64();
    }
    // Each robot plays its own `seconds`; one that stopped sooner was stopped.
    report.stopped_early =
        played.is_empty() || report.robot_seconds < played.len() as f64 * seconds * 0.999;
    let messages = report.states + report.events + report.snapshots + report.health;
    if report.seconds > 0.0 {
        report.messages_per_s = messages as f64 / report.seconds;
    }
    if report.robot_seconds > 0.0 {
        report.kbit_per_s_per_robot = report.bytes as f64 * 8.0 / 1000.0 / report.robot_seconds;
    }
    report
}

/// The report as a short table.
pub fn render(report: &LoadReport) -> String {
    format!(
        "robots {}  seconds {:.1}{}\nstates {}  events {}  snapshots {}  health {}  unsent {}\nmessages/s {:.0}  payload kbit/s per robot {:.1}",
        report.robots,
        report.seconds,
        if report.stopped_early {
            "  (stopped early)"
        } else {
            ""
        },
        report.states,
        report.events,
        report.snapshots,
        report.health,
        report.unsent,
        report.messages_per_s,
        report.kbit_per_s_per_robot
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_load_stopped_at_once_reports_no_impossible_rate() {
        let now = Instant::now();
        let sent = Sent {
            states: 2,
            bytes: 400,
            started: Some(now),
            ended: Some(now),
            ..Sent::default()
        };
        let report = report(&[sent, sent], 10.0);
        assert_eq!((report.robots, report.states), (2, 4));
        assert!(report.stopped_early);
        assert_eq!(report.seconds, 0.0);
        assert_eq!(report.messages_per_s, 0.0);
        assert_eq!(report.kbit_per_s_per_robot, 0.0);
        let none = super::report(&[], 10.0);
        assert!(none.stopped_early && none.robots == 0 && none.messages_per_s == 0.0);
        assert!(
            render(&report).contains("(stopped early)"),
            "{}",
            render(&report)
        );
    }

    #[test]
    fn rates_are_over_the_time_each_robot_played() {
        let start = Instant::now();
        let played = |s: u64| Sent {
            states: 100 * s,
            bytes: 1000 * s,
            started: Some(start),
            ended: Some(start + Duration::from_secs(s)),
            ..Sent::default()
        };
        let report = report(&[played(2), played(2)], 2.0);
        assert!(!report.stopped_early);
        assert!((report.seconds - 2.0).abs() < 1e-9);
        assert!((report.messages_per_s - 200.0).abs() < 1e-6, "{report:?}");
        // 2000 bytes a robot in 2 s: 8 kbit/s.
        assert!(
            (report.kbit_per_s_per_robot - 8.0).abs() < 1e-9,
            "{report:?}"
        );
    }

    #[test]
    fn the_script_holds_the_scenarios_traffic_at_the_rate_asked() {
        let timed = script("braking", 20.0, 2000).unwrap();
        let states = timed
            .iter()
            .filter(|m| matches!(m.message, Outgoing::State(_)))
            .count();
        // 2 s at 20 Hz, two wheels.
        assert_eq!(states, 80);
        assert!(
            timed
                .iter()
                .any(|m| matches!(m.message, Outgoing::Event(_)))
        );
        assert!(timed.windows(2).all(|w| w[0].t_ms <= w[1].t_ms));
        assert!(matches!(
            script("braking", 0.0, 10),
            Err(LoadError::Rate(_))
        ));
    }
}
