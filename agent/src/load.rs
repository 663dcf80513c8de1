//! `datcos-agent load`: many virtual robots' traffic, for sizing a coach's
//! machine. One simulated robot plays the scenario once through the real
//! node, bus and reporter code; its messages become a timed script that
//! each virtual robot replays in real time from its own offset, with its
//! own name, a gapless `seq`, the current clock, its own Zenoh session,
//! liveliness token and 1 Hz health.

use std::collections::HashMap;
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

/// One timed message of the script.
#[derive(Debug, Clone)]
struct Timed {
    t_ms: u64,
    message: Outgoing,
}

/// What the load sent.
#[derive(Debug, Clone, Default, Serialize)]
pub struct LoadReport {
    /// Virtual robots.
    pub robots: usize,
    /// Seconds it ran.
    pub seconds: f64,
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
    /// Messages per second, all robots.
    pub messages_per_s: f64,
    /// Payload bits per second per robot.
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

    /// What it sent, and its payload bytes; its publishers are undeclared.
    async fn finish(self) -> (Sent, u64) {
        let bytes = self.publisher.bytes_sent();
        let _ = self.publisher.undeclare().await;
        (self.sent, bytes)
    }
}

/// Plays `script` as one virtual robot from `offset_ms` into it, in a loop
/// of `span_ms`, for `seconds` or until `stop`.
async fn play(
    publisher: RobotPublisher,
    script: std::sync::Arc<Vec<Timed>>,
    span_ms: u64,
    offset_ms: u64,
    seconds: f64,
    stop: CancellationToken,
) -> (Sent, u64) {
    let start = Instant::now();
    let mut player = Player::new(publisher);
    // Position in the script, in virtual ms since its start.
    let mut index = script.partition_point(|m| m.t_ms < offset_ms);
    let mut lap_ms = 0_u64;
    let mut every = tokio::time::interval(Duration::from_millis(20));
    let mut next_health = Duration::ZERO;
    while start.elapsed().as_secs_f64() < seconds && !stop.is_cancelled() {
        every.tick().await;
        let now_ms = offset_ms + start.elapsed().as_millis() as u64;
        while index < script.len() && script[index].t_ms + lap_ms <= now_ms {
            player.send(script[index].message.clone()).await;
            index += 1;
            if index == script.len() {
                index = 0;
                lap_ms += span_ms;
            }
        }
        if start.elapsed() >= next_health {
            next_health += Duration::from_secs(1);
            player.send_health().await;
        }
    }
    player.finish().await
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
    let script = std::sync::Arc::new(script(&args.scenario, args.rate, span_ms)?);
    let options = SessionOptions {
        connect: args.connect.clone(),
        lease_ms: Some(crate::settings::DEFAULT_LEASE_MS),
        compression: true,
        ..SessionOptions::default()
    };
    let mut sessions = Vec::new();
    let mut tasks = Vec::new();
    for i in 0..args.robots {
        let session = zenoh::open(session::config(Mode::Peer, &options).map_err(ZenohError::from)?)
            .await
            .map_err(|e| ZenohError::from_display(&e))?;
        let keys = RobotKeys::new(&args.team, &format!("{}{}", args.prefix, i + 1));
        let publisher = RobotPublisher::declare(&session, keys, &WHEELS).await?;
        let offset_ms = span_ms * i as u64 / args.robots as u64;
        tasks.push(tokio::spawn(play(
            publisher,
            std::sync::Arc::clone(&script),
            span_ms,
            offset_ms,
            args.seconds,
            stop.clone(),
        )));
        sessions.push(session);
    }
    let start = Instant::now();
    let mut report = LoadReport {
        robots: args.robots,
        ..LoadReport::default()
    };
    for task in tasks {
        if let Ok((sent, bytes)) = task.await {
            report.states += sent.states;
            report.events += sent.events;
            report.snapshots += sent.snapshots;
            report.health += sent.health;
            report.bytes += bytes;
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    let messages = report.states + report.events + report.snapshots + report.health;
    report.messages_per_s = messages as f64 / report.seconds.max(1e-9);
    report.kbit_per_s_per_robot =
        report.bytes as f64 * 8.0 / 1000.0 / report.seconds.max(1e-9) / args.robots as f64;
    for session in sessions {
        let _ = session.close().await;
    }
    Ok(report)
}

/// The report as a short table.
pub fn render(report: &LoadReport) -> String {
    format!(
        "robots {}  seconds {:.1}\nstates {}  events {}  snapshots {}  health {}\nmessages/s {:.0}  payload kbit/s per robot {:.1}",
        report.robots,
        report.seconds,
        report.states,
        report.events,
        report.snapshots,
        report.health,
        report.messages_per_s,
        report.kbit_per_s_per_robot
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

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
