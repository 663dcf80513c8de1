//! The agent at run time: the 1 kHz loop on its thread and the network side
//! around it. At boot the thresholds come from the server's queryable, or
//! from the last set applied on this robot, or the defaults. Then:
//!
//! - the pump drains the loop's ticks every few milliseconds into the
//!   [`Reporter`], sends wheel state in bursts (so the link's compression
//!   sees many alike messages at once), health at its rate, snapshots, and
//!   hands events to
//! - the event task, which alone puts events on the network, in `seq`
//!   order, keeps them in the [`EventLog`], and sends again what the coach
//!   may have missed when it comes back into reach;
//! - the `config` queryable validates a set, has the loop carry it to the
//!   nodes and answers `applied` or `rejected`; `event/history` answers
//!   from the log; `cmd` takes teleop commands;
//! - a watcher says when no router is in reach (the session keeps trying);
//!   the event task declares the publishers again when the coach's token is
//!   seen and nobody has matched the events for 5 s (`events::REMATCH_AFTER`).
//!
//! Shutdown (the token) stops the loop, reports what it still held, flushes
//! the events, undeclares the liveliness token and closes the session.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use datcos_core::thresholds::Thresholds;
use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{info, warn};
use zenoh::Session;

use crate::net::event_log::EventLog;
use crate::net::report::Reporter;
use crate::net::thresholds_store::ThresholdsStore;
use crate::net::zenoh_io::{RobotPublisher, ZenohError};
use crate::realtime::rt_loop::{self, LoopHandle, LoopPace, LoopTiming, Step};
use crate::realtime::tick::{ApplyOutcome, LoopCommand, Tick, WHEELS};
use datcos_core::telemetry::keys::{RobotKeys, TeamKeys};
use datcos_net::clock::unix_now_us;
use datcos_net::session::{self, Mode, SessionOptions};

mod boot;
mod events;
mod pump;
mod services;

pub use boot::boot_thresholds;
use events::{event_task, snapshot_task};
use pump::{Pump, pump};
use services::{cmd_task, config_task, history_task, watch_connectivity};

/// Ticks the loop may get ahead of the pump: a second at 1 kHz.
const TICK_CHANNEL: usize = 1000;
/// How often the pump drains the loop: an event waits at most this long
/// before it goes out.
const PUMP_PERIOD: Duration = Duration::from_millis(1);
/// Snapshots waiting for the network; more are dropped.
const SNAPSHOT_QUEUE: usize = 8;
/// Longest wait for the nodes' answer to a thresholds set.
const APPLY_TIMEOUT: Duration = Duration::from_secs(3);
/// Longest wait at shutdown for pending events to go out.
const FLUSH_TIMEOUT: Duration = Duration::from_secs(3);
/// How long with no router in reach before saying so.
const UNREACHABLE_AFTER: Duration = Duration::from_secs(2);

/// Everything the runtime needs, validated.
#[derive(Debug, Clone)]
pub struct RuntimeConfig {
    /// The robot's keys (team and name).
    pub keys: RobotKeys,
    /// How the session joins the network.
    pub session: SessionOptions,
    /// Wheel state goes out in bursts this far apart.
    pub state_batch: Duration,
    /// Events kept for the coach.
    pub event_buffer: usize,
    /// How long to wait for the server's thresholds at boot.
    pub boot_timeout: Duration,
    /// Where the last applied thresholds are kept.
    pub state_dir: PathBuf,
    /// The loop's pace.
    pub pace: LoopPace,
    /// Whether to publish the source's tracker fixes on `.../pose` (the
    /// simulator's tracker standing in for a field camera).
    pub tracker_pose: bool,
}

/// What a run did, for the caller to report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSummary {
    /// The loop's timing over the whole run.
    pub timing: LoopTiming,
    /// Ticks reported.
    pub ticks: u64,
    /// Events put on the network (first sends).
    pub events_sent: u64,
    /// Payload bytes put on the network.
    pub bytes_sent: u64,
    /// Times the publishers were declared again because nobody matched
    /// the events while the coach's token was seen.
    pub publishers_declared_again: u64,
}

/// The runtime could not start or went wrong as a whole.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// Zenoh refused.
    #[error(transparent)]
    Zenoh(#[from] ZenohError),
    /// The robot could not be built.
    #[error("building the robot: {0}")]
    Build(String),
    /// The loop thread could not start.
    #[error("starting the loop: {0}")]
    Loop(#[from] std::io::Error),
}

/// Where the thresholds the robot booted with came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BootSource {
    /// The server's queryable.
    Server,
    /// The set last applied on this robot.
    Disk,
    /// The built-in defaults.
    Defaults,
}

struct PendingApply {
    set: Thresholds,
    reply: oneshot::Sender<ApplyOutcome>,
}

/// What the tasks share.
struct Shared {
    publisher: RobotPublisher,
    log: Mutex<EventLog>,
    active: Mutex<Thresholds>,
    commands: Sender<LoopCommand>,
    pending: Mutex<Option<PendingApply>>,
    store: ThresholdsStore,
    events_sent: AtomicU64,
    /// Times the publishers were declared again (nobody matched while the
    /// coach was there).
    declared_again: AtomicU64,
}

impl Shared {
    fn active(&self) -> Thresholds {
        *self
            .active
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    fn send_command(&self, command: &LoopCommand) -> bool {
        self.commands.send(*command).is_ok()
    }
}

/// Runs the agent until `shutdown` (or until a finite source ends). `build`
/// makes the robot's loop work from the boot thresholds.
pub async fn run<W, E>(
    config: RuntimeConfig,
    build: impl FnOnce(&Thresholds) -> Result<W, E>,
    shutdown: CancellationToken,
) -> Result<RunSummary, RuntimeError>
where
    W: Step<Output = Tick, Command = LoopCommand> + Send + 'static,
    E: std::fmt::Display,
{
    // Boxed: the run keeps thresholds sets and the robot's work across its
    // awaits, too large a future to move around on the stack.
    Box::pin(serve(config, build, shutdown)).await
}

async fn serve<W, E>(
    config: RuntimeConfig,
    build: impl FnOnce(&Thresholds) -> Result<W, E>,
    shutdown: CancellationToken,
) -> Result<RunSummary, RuntimeError>
where
    W: Step<Output = Tick, Command = LoopCommand> + Send + 'static,
    E: std::fmt::Display,
{
    let session =
        zenoh::open(session::config(Mode::Peer, &config.session).map_err(ZenohError::from)?)
            .await
            .map_err(|e| ZenohError::from_display(&e))?;
    let keys = config.keys.clone();
    let store = ThresholdsStore::new(&config.state_dir, keys.team(), keys.robot());
    let (thresholds, source) = boot_thresholds(&session, &keys, &store, config.boot_timeout).await;
    info!(
        version = thresholds.version,
        from = ?source,
        "robot {}/{} starts",
        keys.team(),
        keys.robot()
    );
    let boot_unix_us = unix_now_us();
    let work = build(&thresholds).map_err(|e| RuntimeError::Build(e.to_string()))?;
    let (tick_tx, tick_rx) = std::sync::mpsc::sync_channel(TICK_CHANNEL);
    let (command_tx, command_rx) = std::sync::mpsc::channel();
    let publisher = RobotPublisher::declare(&session, keys.clone(), &WHEELS).await?;
    let shared = Arc::new(Shared {
        publisher,
        log: Mutex::new(EventLog::new(config.event_buffer)),
        active: Mutex::new(thresholds),
        commands: command_tx,
        pending: Mutex::new(None),
        store,
        events_sent: AtomicU64::new(0),
        declared_again: AtomicU64::new(0),
    });
    let loop_handle = rt_loop::spawn(work, config.pace, tick_tx, command_rx)?;
    let reporter = Reporter::new(
        keys.team(),
        keys.robot(),
        boot_unix_us,
        &thresholds.reporting,
    )
    .with_poses(config.tracker_pose);
    let tasks = Tasks::start(&session, &shared, &config, tick_rx, reporter, &loop_handle).await?;

    let finished = wait_for_end(&loop_handle, &shutdown).await;
    info!(
        "{}: stopping",
        if finished { "source ended" } else { "shutdown" }
    );
    let (timing, ticks) = tasks.stop(loop_handle).await;
    let summary = RunSummary {
        timing,
        ticks,
        events_sent: shared.events_sent.load(Ordering::Relaxed),
        bytes_sent: shared.publisher.bytes_sent(),
        publishers_declared_again: shared.declared_again.load(Ordering::Relaxed),
    };
    close(session, shared).await?;
    Ok(summary)
}

/// The network side's tasks while the loop runs.
struct Tasks {
    tracker: TaskTracker,
    services: CancellationToken,
    events: JoinHandle<()>,
    pump: JoinHandle<u64>,
}

impl Tasks {
    /// The event and snapshot tasks, the services, and the pump draining
    /// `ticks` into `reporter`.
    async fn start(
        session: &Session,
        shared: &Arc<Shared>,
        config: &RuntimeConfig,
        ticks: Receiver<Tick>,
        reporter: Reporter,
        loop_handle: &LoopHandle,
    ) -> Result<Self, RuntimeError> {
        let services = CancellationToken::new();
        let tracker = TaskTracker::new();
        let (event_tx, event_rx) = mpsc::unbounded_channel();
        let (snapshot_tx, snapshot_rx) = mpsc::channel(SNAPSHOT_QUEUE);
        let matching = shared.publisher.event_matching().await?;
        let coach = session
            .liveliness()
            .declare_subscriber(TeamKeys::new(config.keys.team()).server_alive())
            .history(true)
            .await
            .map_err(|e| ZenohError::from_display(&e))?;
        let events = tracker.spawn(event_task(
            Arc::clone(shared),
            event_rx,
            matching,
            coach,
            config.session.lease_ms.unwrap_or(10_000),
        ));
        tracker.spawn(snapshot_task(Arc::clone(shared), snapshot_rx));
        spawn_services(&tracker, session, shared, config, &services);
        let pump = tokio::spawn(pump(
            Arc::clone(shared),
            ticks,
            reporter,
            Pump {
                events: event_tx,
                snapshots: snapshot_tx,
                state_batch_ms: config.state_batch.as_millis() as u64,
                timing: loop_handle.timing_reader(),
            },
        ));
        Ok(Self {
            tracker,
            services,
            events,
            pump,
        })
    }

    /// Stops the loop, then the tasks in the order that lets each report
    /// what it still holds; returns the loop's timing and the ticks seen.
    async fn stop(self, loop_handle: LoopHandle) -> (LoopTiming, u64) {
        let timing = tokio::task::spawn_blocking(move || loop_handle.stop())
            .await
            .unwrap_or_default();
        // The loop's sender is gone: the pump reports what is left and ends,
        // which closes the event channel, which lets the event task drain.
        let ticks = self.pump.await.unwrap_or(0);
        if tokio::time::timeout(FLUSH_TIMEOUT, self.events)
            .await
            .is_err()
        {
            warn!(
                "pending events not flushed within {FLUSH_TIMEOUT:?}; the coach can recover them from the log while it sees the robot"
            );
        }
        self.services.cancel();
        self.tracker.close();
        self.tracker.wait().await;
        (timing, ticks)
    }
}

/// Undeclares the publishers (and the liveliness token) and closes the session.
async fn close(session: Session, shared: Arc<Shared>) -> Result<(), RuntimeError> {
    if let Ok(shared) = Arc::try_unwrap(shared) {
        shared.publisher.undeclare().await?;
    } else {
        warn!("a task still holds the publishers; the token goes with the session");
    }
    session
        .close()
        .await
        .map_err(|e| ZenohError::from_display(&e))?;
    Ok(())
}

/// The queryables, the teleop subscription and the connectivity watch.
fn spawn_services(
    tracker: &TaskTracker,
    session: &Session,
    shared: &Arc<Shared>,
    config: &RuntimeConfig,
    stop: &CancellationToken,
) {
    tracker.spawn(config_task(
        session.clone(),
        Arc::clone(shared),
        stop.clone(),
    ));
    tracker.spawn(history_task(
        session.clone(),
        Arc::clone(shared),
        stop.clone(),
    ));
    tracker.spawn(cmd_task(session.clone(), Arc::clone(shared), stop.clone()));
    tracker.spawn(watch_connectivity(
        session.clone(),
        config.session.connect.clone(),
        stop.clone(),
    ));
}

async fn wait_for_end(loop_handle: &LoopHandle, shutdown: &CancellationToken) -> bool {
    let mut check = tokio::time::interval(Duration::from_millis(50));
    loop {
        tokio::select! {
            () = shutdown.cancelled() => return false,
            _ = check.tick() => if loop_handle.is_finished() { return true },
        }
    }
}
