//! The server as one run: its Zenoh session and subscriptions, the ingest
//! task, the recorder thread and the HTTP API, until the shutdown token;
//! then the API stops, the recorder finishes its file and the session closes.

use std::fmt::Write as _;
use std::io::Write as _;
use std::net::SocketAddr;
use std::path::Path;
use std::sync::{Arc, Mutex};

use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use tracing::info;

use crate::health::RobotAccumulator;
use crate::ingest::{self, INGEST_TASKS, IngestQueues};
use crate::recorder::{Recorder, RecorderConfig, RecorderStatus};
use crate::settings::Settings;
use crate::state::{AppState, Counters};
use crate::thresholds_book::ThresholdsBook;

/// Commands (mostly batches of up to 256 messages) waiting for the
/// recorder; more are dropped and counted: tens of seconds of a league's
/// traffic while the disk is slow. The channel allocates and initialises
/// every slot at its start (at 1 << 18 slots, 22 MiB of the server's memory).
const RECORD_QUEUE: usize = 1 << 14;

/// The server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Zenoh refused.
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A file or socket refused.
    #[error("{0}")]
    Io(String),
}

/// What a started server tells its caller.
#[derive(Clone)]
pub struct Started {
    /// The HTTP address it listens on (port 0 resolved).
    pub http: SocketAddr,
    /// The write token.
    pub token: String,
    /// Whether the token was made just now (and should be shown once).
    pub token_is_new: bool,
    /// The shared state, for tests and the demo.
    pub state: Arc<AppState>,
    /// Where the Foxglove live endpoint listens, if it runs.
    pub foxglove: Option<SocketAddr>,
    /// The ingest tasks' queues, where the subscriptions put what arrives:
    /// benchmarks feed them directly to measure the server without Zenoh.
    pub ingest: IngestQueues,
}

/// The write token from `path`, or a fresh one written there (0600).
pub fn load_or_make_token(path: &Path) -> Result<(String, bool), ServeError> {
    match std::fs::read_to_string(path) {
        Ok(text) if !text.trim().is_empty() => return Ok((text.trim().to_owned(), false)),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(ServeError::Io(format!("{}: {e}", path.display()))),
    }
    let bytes: [u8; 32] = rand::random();
    let token = bytes.iter().fold(String::with_capacity(64), |mut hex, b| {
        let _ = write!(hex, "{b:02x}");
        hex
    });
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| ServeError::Io(format!("{}: {e}", dir.display())))?;
    }
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    std::os::unix::fs::OpenOptionsExt::mode(&mut options, 0o600);
    let mut file = options
        .open(path)
        .map_err(|e| ServeError::Io(format!("{}: {e}", path.display())))?;
    writeln!(file, "{token}").map_err(|e| ServeError::Io(format!("{}: {e}", path.display())))?;
    Ok((token, true))
}

/// Starts everything; returns once the API listens. The server runs until
/// `shutdown`; `finished` is cancelled when it has wound down.
pub async fn start(
    settings: &Settings,
    shutdown: CancellationToken,
    finished: CancellationToken,
) -> Result<Started, ServeError> {
    let (token, token_is_new) = load_or_make_token(&settings.token_file)?;
    let book =
        ThresholdsBook::open(&settings.state_dir).map_err(|e| ServeError::Io(e.to_string()))?;
    let session = ingest::open_session(&settings.zenoh)
        .await
        .map_err(|e| ServeError::Zenoh(e.to_string()))?;
    crate::recover::recover_cut(&crate::recover::unfinished(&settings.record_dir, None));
    // Read before the new file exists, which would be the newest.
    let recorded = crate::recorded_seqs::latest_runs(&settings.record_dir, &settings.team);
    let (recorder, recorder_thread) = start_recorder(settings)?;
    let state = Arc::new(app_state(
        settings,
        book,
        recorder,
        token.clone(),
        session.clone(),
    ));
    if !recorded.is_empty() {
        info!(
            robots = recorded.len(),
            "event seqs already recorded are known: robots are asked only for what followed"
        );
    }
    crate::state::lock(&state.robots).extend(
        recorded
            .iter()
            .map(|(name, run)| (name.clone(), RobotAccumulator::seeded(name, run))),
    );
    if let Ok(json) = serde_json::to_vec(&crate::state::lock(&state.book).team()) {
        state.record(crate::recorder::RecordCommand::Thresholds(json));
    }
    let foxglove = start_foxglove(&state, settings).await?;
    let (queues, receivers) = IngestQueues::new(INGEST_TASKS);
    let presence = ingest::subscribe(&session, &settings.team, &queues, &state)
        .await
        .map_err(|e| ServeError::Zenoh(e.to_string()))?;
    let ingest_stop = CancellationToken::new();
    let ingest_task = spawn_ingest(&state, settings, receivers, &queues, &ingest_stop);
    let listener = tokio::net::TcpListener::bind(settings.http)
        .await
        .map_err(|e| ServeError::Io(format!("http {}: {e}", settings.http)))?;
    let http = listener
        .local_addr()
        .map_err(|e| ServeError::Io(e.to_string()))?;
    let app = crate::api::app(Arc::clone(&state));
    let running = Running {
        presence,
        state: Arc::clone(&state),
        ingest_stop,
        ingest_task,
        recorder_thread,
        finished,
    };
    tokio::spawn(serve_until(listener, app, shutdown, running));
    info!(%http, "serving");
    Ok(Started {
        http,
        token,
        token_is_new,
        state,
        foxglove,
        ingest: queues,
    })
}

/// The Foxglove endpoint where the settings ask for one; its address.
async fn start_foxglove(
    state: &Arc<AppState>,
    settings: &Settings,
) -> Result<Option<SocketAddr>, ServeError> {
    use crate::foxglove_live::FoxgloveLive;
    use crate::settings::FoxgloveSetting;
    let (address, required) = match settings.foxglove {
        FoxgloveSetting::Unset | FoxgloveSetting::Off => return Ok(None),
        FoxgloveSetting::At(address) => (address, true),
        FoxgloveSetting::Preferred(address) => (address, false),
    };
    match FoxgloveLive::start(state, address, settings.foxglove_writes).await {
        Ok(live) => {
            let address = live.address();
            info!(%address, writes = settings.foxglove_writes, "foxglove endpoint");
            let _ = state.foxglove.set(live);
            Ok(Some(address))
        }
        Err(e) if !required => {
            tracing::warn!("{e}: running without the Foxglove endpoint");
            Ok(None)
        }
        Err(e) => Err(ServeError::Io(e.to_string())),
    }
}

/// The recorder's side of the state: its queue and its status.
struct RecorderLink {
    queue: std::sync::mpsc::SyncSender<crate::recorder::RecordCommand>,
    status: Arc<Mutex<RecorderStatus>>,
}

/// The recorder on its own thread.
fn start_recorder(
    settings: &Settings,
) -> Result<(RecorderLink, std::thread::JoinHandle<()>), ServeError> {
    let (queue, commands) = std::sync::mpsc::sync_channel(RECORD_QUEUE);
    let status = Arc::new(Mutex::new(RecorderStatus::default()));
    let recorder = Recorder::new(
        RecorderConfig {
            dir: settings.record_dir.clone(),
            team: settings.team.clone(),
            max_bytes: settings.rotation.max_bytes,
            max_age: settings.rotation.max_age,
        },
        Arc::clone(&status),
    );
    let thread = std::thread::Builder::new()
        .name("datcos-recorder".into())
        .spawn(move || recorder.run(&commands))
        .map_err(|e| ServeError::Io(e.to_string()))?;
    Ok((RecorderLink { queue, status }, thread))
}

fn app_state(
    settings: &Settings,
    book: ThresholdsBook,
    recorder: RecorderLink,
    token: String,
    session: zenoh::Session,
) -> AppState {
    AppState {
        team: settings.team.clone(),
        robots: Mutex::default(),
        book: Mutex::new(book),
        recorder: recorder.queue,
        recorder_status: recorder.status,
        record_dir: settings.record_dir.clone(),
        recording_summaries: crate::recorder::SummaryCache::default(),
        audit_log: settings.state_dir.join("audit.jsonl"),
        token,
        session,
        counters: Counters::new(),
        live: Arc::default(),
        alerts: Mutex::new(crate::alerts::Alerts::new(settings.limits)),
        foxglove: std::sync::OnceLock::new(),
        review_slot: Arc::new(tokio::sync::Semaphore::new(1)),
        match_started_us: std::sync::atomic::AtomicI64::new(0),
    }
}

/// The boot thresholds queryable, the server's watch and the ingest tasks,
/// one on each of `queues`, all until `stop`; the handle ends when the
/// ingest tasks have.
fn spawn_ingest(
    state: &Arc<AppState>,
    settings: &Settings,
    queues: Vec<mpsc::Receiver<ingest::Incoming>>,
    requeue: &IngestQueues,
    stop: &CancellationToken,
) -> tokio::task::JoinHandle<()> {
    tokio::spawn(ingest::serve_boot_thresholds(
        Arc::clone(state),
        stop.clone(),
    ));
    tokio::spawn(watch_server(
        Arc::clone(state),
        !settings.zenoh.connect.is_empty(),
        stop.clone(),
    ));
    let tasks: Vec<_> = queues
        .into_iter()
        .map(|queue| {
            tokio::spawn(ingest::run(
                Arc::clone(state),
                queue,
                requeue.clone(),
                stop.clone(),
            ))
        })
        .collect();
    tokio::spawn(async move {
        for task in tasks {
            let _ = task.await;
        }
    })
}

/// What the server winds down once its API has stopped.
struct Running {
    /// The server's liveliness token, undeclared as it stops.
    presence: zenoh::liveliness::LivelinessToken,
    state: Arc<AppState>,
    ingest_stop: CancellationToken,
    ingest_task: tokio::task::JoinHandle<()>,
    recorder_thread: std::thread::JoinHandle<()>,
    finished: CancellationToken,
}

/// Serves the API until `shutdown`, then winds the rest down in order:
/// ingest, the recorder's file, the session.
async fn serve_until(
    listener: tokio::net::TcpListener,
    app: axum::Router,
    shutdown: CancellationToken,
    running: Running,
) {
    let served = axum::serve(listener, app)
        .with_graceful_shutdown(async move { shutdown.cancelled().await })
        .await;
    if let Err(e) = served {
        tracing::error!("http: {e}");
    }
    let Running {
        presence,
        state,
        ingest_stop,
        ingest_task,
        recorder_thread,
        finished,
    } = running;
    ingest_stop.cancel();
    let _ = ingest_task.await;
    let _ = presence.undeclare().await;
    if let Some(live) = state.foxglove.get() {
        live.stop().await;
    }
    let session = state.session.clone();
    // Behind whatever is queued: the recorder finishes its file.
    let recorder = state.recorder.clone();
    let _ = tokio::task::spawn_blocking(move || {
        let _ = recorder.send(crate::recorder::RecordCommand::Finish);
        recorder_thread.join()
    })
    .await;
    let _ = session.close().await;
    info!("server stopped");
    finished.cancel();
}

/// Once a second: the recording's state, and whether the server (joined to
/// a router, not embedding one) still has its router; each raises and
/// clears its alert.
async fn watch_server(state: Arc<AppState>, joins_router: bool, stop: CancellationToken) {
    let mut every = tokio::time::interval(std::time::Duration::from_secs(1));
    let mut router_gone_at: Option<std::time::Instant> = None;
    while stop.run_until_cancelled(every.tick()).await.is_some() {
        let status = crate::state::lock(&state.recorder_status).clone();
        let now_us = (datcos_net::clock::unix_now_ns() / 1000) as i64;
        let change = crate::state::lock(&state.alerts).recording(&status, now_us);
        announce(&state, change);
        if joins_router {
            let has_router = state.session.info().routers_zid().await.next().is_some();
            router_gone_at = if has_router {
                None
            } else {
                router_gone_at.or_else(|| Some(std::time::Instant::now()))
            };
            let without_s = router_gone_at.map(|t| t.elapsed().as_secs_f64());
            let change = crate::state::lock(&state.alerts).router(without_s, now_us);
            announce(&state, change);
        }
    }
}

/// Logs a change of the server's own alerts and tells the live stream.
fn announce(state: &AppState, change: Option<crate::alerts::Alert>) {
    let Some(alert) = change else { return };
    let reason = alert.reason.as_deref().unwrap_or_default();
    if alert.active {
        tracing::error!("{reason}");
    } else {
        info!("{reason}");
    }
    if let Ok(data) = serde_json::to_string(&alert) {
        state
            .live
            .publish("alert", crate::alerts::SERVER, "", &data);
    }
    if let Some(live) = state.foxglove.get() {
        live.alert(&alert);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt as _;

    #[test]
    fn a_new_token_is_256_random_bits_that_only_the_owner_may_read() {
        let tmp = datcos_testkit::temp_dir("token");
        let dir = tmp.path();
        let (token, new) = load_or_make_token(&dir.join("a/token")).unwrap();
        assert!(new);
        assert_eq!(token.len(), 64);
        assert!(token.chars().all(|c| c.is_ascii_hexdigit()));
        let mode = std::fs::metadata(dir.join("a/token"))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
        // Read back, not made again; another file gets another token.
        assert_eq!(
            load_or_make_token(&dir.join("a/token")).unwrap(),
            (token.clone(), false)
        );
        assert_ne!(load_or_make_token(&dir.join("b/token")).unwrap().0, token);
        // Rotation: a new token written into the file is the one used.
        std::fs::write(dir.join("a/token"), "rotated-token\n").unwrap();
        assert_eq!(
            load_or_make_token(&dir.join("a/token")).unwrap().0,
            "rotated-token"
        );
    }
}
