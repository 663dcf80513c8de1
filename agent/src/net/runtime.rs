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
//! - a watcher says when no router is in reach (the session keeps trying).
//!
//! Shutdown (the token) stops the loop, reports what it still held, flushes
//! the events, undeclares the liveliness token and closes the session.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use datcos_core::telemetry::{
    CommandMsg, ConfigReply, ConfigResult, EventMsg, SchemaVersion, SnapshotMsg, decode,
};
use datcos_core::thresholds::{FIELDS, Thresholds};
use tokio::sync::{mpsc, oneshot};
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, warn};
use zenoh::Session;
use zenoh::bytes::Encoding;

use crate::net::event_log::{EventLog, parse_since_seq};
use crate::net::report::{Outgoing, Reporter};
use crate::net::thresholds_store::ThresholdsStore;
use crate::net::zenoh_io::{RobotPublisher, ZenohError};
use crate::realtime::rt_loop::{self, LoopHandle, LoopPace, LoopTiming, Step};
use crate::realtime::tick::{ApplyFailure, ApplyOutcome, LoopCommand, Tick, WHEELS, unix_now_us};
use datcos_core::telemetry::keys::RobotKeys;
use datcos_net::session::{self, Mode, SessionOptions};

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
    });
    let loop_handle = rt_loop::spawn(work, config.pace, tick_tx, command_rx)?;

    let services = CancellationToken::new();
    let tracker = TaskTracker::new();
    let (event_tx, event_rx) = mpsc::unbounded_channel();
    let (snapshot_tx, snapshot_rx) = mpsc::channel(SNAPSHOT_QUEUE);
    let matching = shared
        .publisher
        .event_publisher()
        .matching_listener()
        .await
        .map_err(|e| ZenohError::from_display(&e))?;
    let events = tracker.spawn(event_task(
        Arc::clone(&shared),
        event_rx,
        matching,
        config.session.lease_ms.unwrap_or(10_000),
    ));
    tracker.spawn(snapshot_task(Arc::clone(&shared), snapshot_rx));
    spawn_services(&tracker, &session, &shared, &config, &services);
    let reporter = Reporter::new(
        keys.team(),
        keys.robot(),
        boot_unix_us,
        &thresholds.reporting,
    )
    .with_poses(config.tracker_pose);
    let pump = tokio::spawn(pump(
        Arc::clone(&shared),
        tick_rx,
        reporter,
        Pump {
            events: event_tx,
            snapshots: snapshot_tx,
            state_batch_ms: config.state_batch.as_millis() as u64,
            timing: loop_handle.timing_reader(),
        },
    ));

    let finished = wait_for_end(&loop_handle, &shutdown).await;
    info!(
        "{}: stopping",
        if finished { "source ended" } else { "shutdown" }
    );
    let timing = tokio::task::spawn_blocking(move || loop_handle.stop())
        .await
        .unwrap_or_default();
    // The loop's sender is gone: the pump reports what is left and ends,
    // which closes the event channel, which lets the event task drain.
    let ticks = pump.await.unwrap_or(0);
    if tokio::time::timeout(FLUSH_TIMEOUT, events).await.is_err() {
        warn!(
            "pending events not flushed within {FLUSH_TIMEOUT:?}; the coach can recover them from the log while it sees the robot"
        );
    }
    services.cancel();
    tracker.close();
    tracker.wait().await;
    let summary = RunSummary {
        timing,
        ticks,
        events_sent: shared.events_sent.load(Ordering::Relaxed),
        bytes_sent: shared.publisher.bytes_sent(),
    };
    if let Ok(shared) = Arc::try_unwrap(shared) {
        shared.publisher.undeclare().await?;
    } else {
        warn!("a task still holds the publishers; the token goes with the session");
    }
    session
        .close()
        .await
        .map_err(|e| ZenohError::from_display(&e))?;
    Ok(summary)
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

/// The thresholds to boot with: the server's, else the last applied, else
/// the defaults.
pub async fn boot_thresholds(
    session: &Session,
    keys: &RobotKeys,
    store: &ThresholdsStore,
    timeout: Duration,
) -> (Thresholds, BootSource) {
    match fetch_from_server(session, keys, timeout).await {
        Ok(Some(set)) => {
            if let Err(e) = store.save(&set) {
                warn!("keeping the server's thresholds on disk: {e}");
            }
            return (set, BootSource::Server);
        }
        Ok(None) => info!("no thresholds from the server within {timeout:?}"),
        Err(e) => warn!("the server's thresholds are refused: {e}"),
    }
    match store.load() {
        Ok(Some(set)) => (set, BootSource::Disk),
        Ok(None) => (Thresholds::default(), BootSource::Defaults),
        Err(e) => {
            warn!("the saved thresholds are refused, using the defaults: {e}");
            (Thresholds::default(), BootSource::Defaults)
        }
    }
}

/// Between two asks for the boot thresholds.
const BOOT_ASK_AGAIN: Duration = Duration::from_millis(100);

async fn fetch_from_server(
    session: &Session,
    keys: &RobotKeys,
    timeout: Duration,
) -> Result<Option<Thresholds>, String> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if let Some(set) = ask_server(session, keys, left).await? {
            return Ok(Some(set));
        }
        // A query that no queryable is known for ends at once: just after
        // the session opens, its router may not have told it of the
        // server's yet.
        if Instant::now() + BOOT_ASK_AGAIN >= deadline {
            return Ok(None);
        }
        tokio::time::sleep(BOOT_ASK_AGAIN).await;
    }
}

async fn ask_server(
    session: &Session,
    keys: &RobotKeys,
    timeout: Duration,
) -> Result<Option<Thresholds>, String> {
    let replies = session
        .get(keys.server_thresholds())
        .timeout(timeout)
        .await
        .map_err(|e| e.to_string())?;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => {
                let text = sample
                    .payload()
                    .try_to_string()
                    .map_err(|e| e.to_string())?;
                return Thresholds::from_json(&text)
                    .map(Some)
                    .map_err(|e| e.to_string());
            }
            Err(e) => debug!(
                "server thresholds query answered with an error: {}",
                e.payload().try_to_string().unwrap_or_default()
            ),
        }
    }
    Ok(None)
}

struct Pump {
    events: mpsc::UnboundedSender<EventMsg>,
    snapshots: mpsc::Sender<SnapshotMsg>,
    state_batch_ms: u64,
    timing: rt_loop::TimingReader,
}

/// Drains ticks into the reporter until the loop's sender goes; returns the
/// ticks seen.
async fn pump(
    shared: Arc<Shared>,
    ticks: Receiver<Tick>,
    mut reporter: Reporter,
    out: Pump,
) -> u64 {
    let mut every = tokio::time::interval(PUMP_PERIOD);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut messages = Vec::new();
    // Wheel state and tracker fixes, sent together in bursts.
    let mut batch: Vec<Outgoing> = Vec::new();
    let mut next_flush_ms = 0;
    // The first health waits for the loop's first timing window.
    let mut next_health_ms = 1000;
    let mut last_health: Option<(u64, u64)> = None;
    let mut seen = 0_u64;
    let mut snapshots_refused = 0_u64;
    loop {
        every.tick().await;
        let mut ended = false;
        loop {
            let tick = match ticks.try_recv() {
                Ok(tick) => tick,
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    ended = true;
                    break;
                }
            };
            seen += 1;
            if let Some(outcome) = tick.applied {
                settle_apply(&shared, &mut reporter, outcome);
            }
            messages.clear();
            reporter.on_tick(&tick, &mut messages);
            for message in messages.drain(..) {
                match message {
                    state @ (Outgoing::State(_) | Outgoing::Pose(_)) => batch.push(state),
                    Outgoing::Event(event) => {
                        // The event task outlives the pump.
                        let _ = out.events.send(event);
                    }
                    Outgoing::Snapshot(snapshot) => {
                        if out.snapshots.try_send(snapshot).is_err() {
                            snapshots_refused += 1;
                        }
                    }
                }
            }
            if tick.t_ms >= next_flush_ms {
                next_flush_ms = tick.t_ms + out.state_batch_ms.max(1);
                publish_batch(&shared, &mut batch).await;
            }
            if tick.t_ms >= next_health_ms {
                let rate = f64::from(reporter.rates().health_rate_hz).max(0.01);
                next_health_ms = tick.t_ms + (1000.0 / rate) as u64;
                let bus_load = last_health.map(|(t_ms, bits)| {
                    let span_s = (tick.t_ms.saturating_sub(t_ms)).max(1) as f64 / 1000.0;
                    (tick.bus_bits.saturating_sub(bits) as f64 / span_s / 1e6) as f32
                });
                last_health = Some((tick.t_ms, tick.bus_bits));
                let timing = out.timing.latest();
                let buffered = shared.log.lock().map_or(0, |l| l.len() as u64);
                let mut health = reporter.health(
                    &tick,
                    &timing,
                    shared.publisher.bytes_sent(),
                    buffered,
                    bus_load.filter(|_| tick.bus_bits > 0),
                );
                health.dropped_samples = out.timing.dropped_total();
                health.snapshots_dropped += snapshots_refused;
                if let Err(e) = shared.publisher.health(&health).await {
                    debug!("health not sent: {e}");
                }
            }
        }
        if ended {
            publish_batch(&shared, &mut batch).await;
            return seen;
        }
    }
}

async fn publish_batch(shared: &Shared, batch: &mut Vec<Outgoing>) {
    for message in batch.drain(..) {
        let sent = match &message {
            Outgoing::State(state) => shared.publisher.state(state).await,
            Outgoing::Pose(pose) => shared.publisher.pose(pose).await,
            Outgoing::Event(_) | Outgoing::Snapshot(_) => Ok(()),
        };
        if let Err(e) = sent {
            debug!("wheel state or pose not sent: {e}");
        }
    }
}

/// A thresholds transfer ended: answer whoever waits for this set, and let
/// the reporter follow it if applied. The outcome of a set whose asker gave
/// up waiting finds no one.
fn settle_apply(shared: &Shared, reporter: &mut Reporter, outcome: ApplyOutcome) {
    let version = match outcome {
        ApplyOutcome::Applied { version } | ApplyOutcome::Rejected { version, .. } => version,
    };
    let pending = shared
        .pending
        .lock()
        .ok()
        .and_then(|mut slot| slot.take_if(|p| p.set.version == version));
    let Some(pending) = pending else { return };
    if matches!(outcome, ApplyOutcome::Applied { .. }) {
        reporter.set_rates(&pending.set.reporting);
        if let Ok(mut active) = shared.active.lock() {
            *active = pending.set;
        }
    }
    let _ = pending.reply.send(outcome);
}

/// Puts events in order; keeps them; sends again those the coach may have
/// missed when it comes back.
async fn event_task(
    shared: Arc<Shared>,
    mut events: mpsc::UnboundedReceiver<EventMsg>,
    matching: zenoh::matching::MatchingListener<
        zenoh::handlers::FifoChannelHandler<zenoh::matching::MatchingStatus>,
    >,
    lease_ms: u64,
) {
    // Until someone listens, everything put is as good as lost.
    let mut lost_at = Some(Instant::now());
    // Events put in the last lease before the loss was noticed may have
    // died with the link: send those again too.
    let margin = Duration::from_millis(lease_ms.saturating_mul(2));
    let mut listening = true;
    loop {
        tokio::select! {
            biased;
            status = matching.recv_async(), if listening => {
                let Ok(status) = status else {
                    // The listener is gone with the session: events still go out.
                    listening = false;
                    continue;
                };
                if status.matching() {
                    if let Some(since) = lost_at.take() {
                        resend(&shared, since.checked_sub(margin).unwrap_or(since)).await;
                    }
                } else if lost_at.is_none() {
                    info!("nobody listens to the events: keeping them for the coach");
                    lost_at = Some(Instant::now());
                }
            }
            event = events.recv() => {
                let Some(event) = event else { return };
                if let Err(e) = shared.publisher.event(&event).await {
                    warn!(seq = event.seq, "event kept, not sent: {e}");
                }
                shared.events_sent.fetch_add(1, Ordering::Relaxed);
                if let Ok(mut log) = shared.log.lock() {
                    log.push(event, Instant::now());
                }
            }
        }
    }
}

async fn resend(shared: &Shared, since: Instant) {
    let again: Vec<EventMsg> = shared
        .log
        .lock()
        .map(|log| log.put_since(since).cloned().collect())
        .unwrap_or_default();
    if again.is_empty() {
        info!("the coach is back: no kept event to send again");
        return;
    }
    info!(
        "the coach is back: sending {} kept events again from seq {}",
        again.len(),
        again[0].seq
    );
    for event in &again {
        if let Err(e) = shared.publisher.event(event).await {
            warn!(seq = event.seq, "kept event not sent again: {e}");
        }
    }
}

async fn snapshot_task(shared: Arc<Shared>, mut snapshots: mpsc::Receiver<SnapshotMsg>) {
    while let Some(snapshot) = snapshots.recv().await {
        if let Err(e) = shared.publisher.snapshot(&snapshot).await {
            debug!("snapshot not sent: {e}");
        }
    }
}

/// The next item a Zenoh handler gives, or `None` once `stop` fires or the
/// handler closes.
async fn next_or_stop<T, E>(
    stop: &CancellationToken,
    next: impl Future<Output = Result<T, E>>,
) -> Option<T> {
    tokio::select! {
        () = stop.cancelled() => None,
        item = next => item.ok(),
    }
}

fn json_reply(reply: &ConfigReply) -> Vec<u8> {
    serde_json::to_vec(reply).unwrap_or_default()
}

fn rejected(version: u32, reason: String, field: Option<String>) -> ConfigReply {
    ConfigReply {
        v: SchemaVersion,
        result: ConfigResult::Rejected,
        version,
        reason: Some(reason),
        field,
    }
}

/// Answers `config`: a query without a body gets the active set; one with
/// a set gets it validated, carried to the nodes and answered.
async fn config_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
    let queryable = match session
        .declare_queryable(shared.publisher.keys().config())
        .await
    {
        Ok(q) => q,
        Err(e) => {
            warn!("no config queryable: {e}");
            return;
        }
    };
    loop {
        let Some(query) = next_or_stop(&stop, queryable.recv_async()).await else {
            return;
        };
        let body = query.payload().map(|p| p.to_bytes().into_owned());
        let payload = match body {
            None => serde_json::to_vec(&shared.active()).unwrap_or_default(),
            Some(body) => json_reply(&apply(&shared, &body).await),
        };
        if let Err(e) = query
            .reply(shared.publisher.keys().config(), payload)
            .encoding(Encoding::APPLICATION_JSON)
            .await
        {
            warn!("config reply not sent: {e}");
        }
    }
}

async fn apply(shared: &Shared, body: &[u8]) -> ConfigReply {
    let running = shared.active().version;
    let Ok(text) = std::str::from_utf8(body) else {
        return rejected(running, "the body is not UTF-8 JSON".into(), None);
    };
    let set = match Thresholds::from_json(text) {
        Ok(set) => set,
        Err(e) => {
            info!(field = %e.field, "thresholds rejected: {}", e.reason);
            return rejected(running, e.reason, Some(e.field));
        }
    };
    let (reply, outcome) = oneshot::channel();
    if let Ok(mut slot) = shared.pending.lock() {
        *slot = Some(PendingApply { set, reply });
    }
    if !shared.send_command(&LoopCommand::ApplyThresholds(set)) {
        return rejected(running, "the control loop has stopped".into(), None);
    }
    let Ok(Ok(outcome)) = tokio::time::timeout(APPLY_TIMEOUT, outcome).await else {
        return rejected(
            running,
            "the control loop did not answer in time".into(),
            None,
        );
    };
    match outcome {
        ApplyOutcome::Applied { version } => {
            info!(version, "thresholds applied");
            if let Err(e) = shared.store.save(&set) {
                warn!("applied thresholds not saved: {e}");
            }
            ConfigReply {
                v: SchemaVersion,
                result: ConfigResult::Applied,
                version,
                reason: None,
                field: None,
            }
        }
        ApplyOutcome::Rejected { wheel, failure, .. } => {
            let wheel = wheel.and_then(|w| WHEELS.get(w)).unwrap_or(&"robot");
            let (reason, field) = match failure {
                ApplyFailure::Refused(reason, index) => (
                    format!("the {wheel} node refused it: {}", reason.describe()),
                    FIELDS.get(usize::from(index)).map(|f| f.path.to_owned()),
                ),
                ApplyFailure::NoAnswer => (format!("the {wheel} node did not answer"), None),
                ApplyFailure::Busy => ("another thresholds transfer is under way".into(), None),
            };
            info!("thresholds rejected: {reason}");
            rejected(shared.active().version, reason, field)
        }
    }
}

/// Answers `event/history?since_seq=N` from the log: one JSON array of the
/// kept events after `N`, oldest first.
async fn history_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
    let key = shared.publisher.keys().event_history();
    let queryable = match session.declare_queryable(&key).await {
        Ok(q) => q,
        Err(e) => {
            warn!("no event history queryable: {e}");
            return;
        }
    };
    loop {
        let Some(query) = next_or_stop(&stop, queryable.recv_async()).await else {
            return;
        };
        let since = match parse_since_seq(query.parameters().as_str()) {
            Ok(since) => since,
            Err(reason) => {
                let _ = query.reply_err(reason).await;
                continue;
            }
        };
        // One reply holding the array: replies on one key would be
        // consolidated into the last by a default query.
        let kept: Vec<EventMsg> = shared
            .log
            .lock()
            .map(|log| log.since_seq(since).cloned().collect())
            .unwrap_or_default();
        let payload = serde_json::to_vec(&kept).unwrap_or_default();
        if let Err(e) = query
            .reply(&key, payload)
            .encoding(Encoding::APPLICATION_JSON)
            .await
        {
            warn!("event history reply not sent: {e}");
        }
    }
}

/// Takes teleop commands from `cmd`; a bad one is logged with its field.
async fn cmd_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
    let subscriber = match session
        .declare_subscriber(shared.publisher.keys().cmd())
        .await
    {
        Ok(s) => s,
        Err(e) => {
            warn!("no cmd subscription: {e}");
            return;
        }
    };
    loop {
        let Some(sample) = next_or_stop(&stop, subscriber.recv_async()).await else {
            return;
        };
        let command = decode::<CommandMsg>(&sample.payload().to_bytes())
            .and_then(|c| c.validate().map(|()| c));
        match command {
            Ok(c) => {
                shared.send_command(&LoopCommand::Teleop {
                    speed_mps: c.speed_mps,
                    yaw_rate_rad_s: c.yaw_rate_rad_s,
                    hold_ms: c.hold_ms,
                });
            }
            Err(e) => warn!(field = %e.field, "teleop command refused: {}", e.reason),
        }
    }
}

/// Says when no router or peer has been in reach for a while, and when one
/// is again; the session keeps retrying on its own.
async fn watch_connectivity(session: Session, connect: Vec<String>, stop: CancellationToken) {
    if connect.is_empty() {
        return;
    }
    let mut every = tokio::time::interval(Duration::from_millis(500));
    let mut alone_since = Some(Instant::now());
    let mut said = false;
    loop {
        tokio::select! {
            () = stop.cancelled() => return,
            _ = every.tick() => {}
        }
        let routers = session.info().routers_zid().await.count();
        let peers = session.info().peers_zid().await.count();
        if routers + peers > 0 {
            if said {
                info!("router reached at {}", connect.join(", "));
            }
            alone_since = None;
            said = false;
        } else {
            let since = *alone_since.get_or_insert_with(Instant::now);
            if !said && since.elapsed() >= UNREACHABLE_AFTER {
                warn!(
                    "no router reachable at {}; retrying, and keeping events meanwhile",
                    connect.join(", ")
                );
                said = true;
            }
        }
    }
}
