//! `datcos-agent load`: many virtual robots' traffic, for sizing a coach's
//! machine. One simulated robot plays the scenario once through the real
//! node, bus and reporter code; its messages become a timed script that
//! each virtual robot replays in real time from its own offset, with its
//! own name, a gapless `seq`, the current clock, its own Zenoh session,
//! liveliness token and 1 Hz health.

use std::time::{Duration, Instant};

use datcos_core::telemetry::{HealthMsg, SchemaVersion};
use datcos_core::thresholds::Thresholds;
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
    /// A flag is out of range.
    #[error("{0}")]
    Flag(String),
    /// The scenario would not play.
    #[error("scenario: {0}")]
    Scenario(String),
    /// Zenoh refused.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
}

impl From<SimRobotError> for LoadError {
    fn from(e: SimRobotError) -> Self {
        Self::Scenario(e.to_string())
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
    let scenario = datcos_sim::scenario::load(scenario)
        .map_err(|e| LoadError::Scenario(format!("{:#}", anyhow::Error::from(e))))?;
    let mut thresholds = Thresholds::default();
    thresholds.reporting.state_rate_hz = rate_hz;
    thresholds
        .validate()
        .map_err(|e| LoadError::Flag(format!("--rate: {e}")))?;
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

async fn play(
    publisher: RobotPublisher,
    script: std::sync::Arc<Vec<Timed>>,
    span_ms: u64,
    offset_ms: u64,
    seconds: f64,
    stop: CancellationToken,
) -> (Sent, u64) {
    let keys = publisher.keys().clone();
    let start = Instant::now();
    let boot = unix_now_us();
    let mut sent = Sent::default();
    let (mut seq, mut state_seq) = (0_u64, [0_u64; 2]);
    // The script's event seq to this robot's, for the snapshots.
    let mut seq_of = std::collections::HashMap::new();
    // Position in the script, in virtual ms since its start.
    let mut index = script.partition_point(|m| m.t_ms < offset_ms);
    let mut lap_ms = 0_u64;
    let mut every = tokio::time::interval(Duration::from_millis(20));
    let mut next_health = Duration::ZERO;
    while start.elapsed().as_secs_f64() < seconds && !stop.is_cancelled() {
        every.tick().await;
        let now_ms = offset_ms + start.elapsed().as_millis() as u64;
        while index < script.len() && script[index].t_ms + lap_ms <= now_ms {
            let t_unix_us = unix_now_us();
            let result = match script[index].message.clone() {
                Outgoing::State(mut m) => {
                    let w = usize::from(m.wheel != WHEELS[0]);
                    state_seq[w] += 1;
                    (m.robot, m.team, m.seq, m.t_unix_us) = (
                        keys.robot().into(),
                        keys.team().into(),
                        state_seq[w],
                        t_unix_us,
                    );
                    sent.states += 1;
                    publisher.state(&m).await
                }
                Outgoing::Event(mut m) => {
                    seq += 1;
                    seq_of.insert(m.seq, seq);
                    (m.robot, m.team, m.seq, m.t_unix_us) =
                        (keys.robot().into(), keys.team().into(), seq, t_unix_us);
                    m.boot_unix_us = Some(boot);
                    sent.events += 1;
                    publisher.event(&m).await
                }
                Outgoing::Pose(mut m) => {
                    (m.robot, m.team, m.t_unix_us) =
                        (keys.robot().into(), keys.team().into(), t_unix_us);
                    publisher.pose(&m).await
                }
                Outgoing::Snapshot(mut m) => {
                    let event_seq = seq_of.get(&m.event_seq).copied().unwrap_or(seq);
                    let span_us = i64::from(m.dt_us) * m.current_a.len() as i64;
                    (m.robot, m.team, m.event_seq, m.t0_unix_us) = (
                        keys.robot().into(),
                        keys.team().into(),
                        event_seq,
                        t_unix_us - span_us,
                    );
                    sent.snapshots += 1;
                    publisher.snapshot(&m).await
                }
            };
            if let Err(e) = result {
                tracing::debug!("load message not sent: {e}");
            }
            index += 1;
            if index == script.len() {
                index = 0;
                lap_ms += span_ms;
            }
        }
        if start.elapsed() >= next_health {
            next_health += Duration::from_secs(1);
            sent.health += 1;
            let health = HealthMsg {
                v: SchemaVersion,
                team: keys.team().into(),
                robot: keys.robot().into(),
                t_unix_us: unix_now_us(),
                loop_hz: 1000.0,
                bytes_sent: publisher.bytes_sent(),
                boot_unix_us: boot,
                last_event_seq: seq,
                ..HealthMsg::default()
            };
            let _ = publisher.health(&health).await;
        }
    }
    let bytes = publisher.bytes_sent();
    let _ = publisher.undeclare().await;
    (sent, bytes)
}

/// Runs the load until `seconds` pass or `stop`.
pub async fn run(args: &LoadArgs, stop: CancellationToken) -> Result<LoadReport, LoadError> {
    if args.robots == 0 || args.robots > 1000 {
        return Err(LoadError::Flag("--robots: 1 to 1000".into()));
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(LoadError::Flag("--seconds: a positive number".into()));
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
            Err(LoadError::Flag(_))
        ));
    }
}
