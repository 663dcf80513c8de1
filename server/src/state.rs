//! What the server's tasks and handlers share: the team's robots, the
//! thresholds book, the recorder's mailbox and status, the write token, the
//! Zenoh session, and the counters `/metrics` shows.

use datcos_core::telemetry::keys::MessageKind;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use zenoh::Session;

use crate::health::RobotAccumulator;
use crate::recorder::{RecordCommand, RecorderStatus};
use crate::thresholds_book::ThresholdsBook;

/// What arrived on one kind of key.
#[derive(Debug, Default)]
pub struct KeyCounters {
    /// Messages received.
    pub messages: AtomicU64,
    /// Payload bytes received.
    pub bytes: AtomicU64,
    /// Messages that did not decode (counted, ignored).
    pub decode_errors: AtomicU64,
}

/// The server's counters.
#[derive(Debug, Default)]
pub struct Counters {
    /// By message kind.
    pub keys: BTreeMap<MessageKind, KeyCounters>,
    /// Messages the ingest queue had no room for (Zenoh's threads never wait).
    pub ingest_dropped: AtomicU64,
    /// Messages the recorder's queue had no room for.
    pub record_dropped: AtomicU64,
    /// Event `seq`s recovered from an agent's buffer.
    pub events_recovered: AtomicU64,
    /// Keys declared to Zenoh (`crate::declared_keys`).
    pub keys_declared: AtomicU64,
    /// Messages and bytes received, by robot then key kind.
    pub by_robot: Mutex<BTreeMap<String, BTreeMap<MessageKind, Traffic>>>,
}

/// Messages and bytes.
pub type Traffic = (u64, u64);

impl Counters {
    /// Counters for every key kind.
    pub fn new() -> Self {
        Self {
            keys: MessageKind::ALL
                .into_iter()
                .map(|k| (k, KeyCounters::default()))
                .collect(),
            ..Self::default()
        }
    }

    /// Counts one message of `kind` from `robot`.
    pub fn received(&self, robot: &str, kind: MessageKind, bytes: usize) {
        if let Some(c) = self.keys.get(&kind) {
            c.messages.fetch_add(1, Ordering::Relaxed);
            c.bytes.fetch_add(bytes as u64, Ordering::Relaxed);
        }
        let mut by_robot = lock(&self.by_robot);
        // Looked up before inserting: a known robot costs no allocation.
        let kinds = if let Some(kinds) = by_robot.get_mut(robot) {
            kinds
        } else {
            by_robot.entry(robot.to_owned()).or_default()
        };
        let entry = kinds.entry(kind).or_default();
        entry.0 += 1;
        entry.1 += bytes as u64;
    }

    /// Counts one message of `kind` that did not decode.
    pub fn decode_error(&self, kind: MessageKind) {
        if let Some(c) = self.keys.get(&kind) {
            c.decode_errors.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// Everything shared.
pub struct AppState {
    /// Team name.
    pub team: String,
    /// Robots heard of, by name.
    pub robots: Mutex<BTreeMap<String, RobotAccumulator>>,
    /// Thresholds set by the coach.
    pub book: Mutex<ThresholdsBook>,
    /// The recorder's mailbox.
    pub recorder: std::sync::mpsc::SyncSender<RecordCommand>,
    /// The recorder's status.
    pub recorder_status: Arc<Mutex<RecorderStatus>>,
    /// Where the recordings are.
    pub record_dir: PathBuf,
    /// The finished recordings' summaries, read once each.
    pub recording_summaries: crate::recorder::SummaryCache,
    /// The audit log of thresholds changes (JSON lines).
    pub audit_log: PathBuf,
    /// The bearer token writes need.
    pub token: String,
    /// The server's Zenoh session.
    pub session: Session,
    /// Counters for `/metrics`.
    pub counters: Counters,
    /// The live stream's fan-out.
    pub live: Arc<crate::live::LiveHub>,
    /// Robots over the coach's limits.
    pub alerts: Mutex<crate::alerts::Alerts>,
    /// The Foxglove live endpoint, where the server runs one.
    pub foxglove: std::sync::OnceLock<crate::foxglove_live::FoxgloveLive>,
    /// One review at a time: it is open to every reader and costs seconds
    /// of CPU per match, so a second is turned away (429) instead of
    /// piling up. The review holds it until it ends, even if its client
    /// has gone.
    pub review_slot: Arc<tokio::sync::Semaphore>,
    /// When the coach last started a new match, µs since the Unix epoch (0: not yet).
    pub match_started_us: AtomicI64,
}

/// Locks `mutex`, carrying on with its data if a panicking holder poisoned it:
/// one handler's fault never takes the server down.
pub fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

impl AppState {
    /// Names of the robots online now.
    pub fn online_robots(&self) -> Vec<String> {
        lock(&self.robots)
            .iter()
            .filter(|(_, r)| r.online())
            .map(|(name, _)| name.clone())
            .collect()
    }

    /// Whether `robot` is online.
    pub fn is_online(&self, robot: &str) -> bool {
        lock(&self.robots)
            .get(robot)
            .is_some_and(RobotAccumulator::online)
    }

    /// A new match from now: each robot's match figures start again.
    pub fn start_match(&self) {
        self.match_started_us
            .store(datcos_net::clock::unix_now_us(), Ordering::Relaxed);
        for robot in lock(&self.robots).values_mut() {
            robot.start_match();
        }
    }

    /// When the coach last started a new match, if ever.
    pub fn match_started_unix_us(&self) -> Option<i64> {
        Some(self.match_started_us.load(Ordering::Relaxed)).filter(|t| *t > 0)
    }

    /// Hands a message to the recorder without waiting; counts it if dropped.
    pub fn record(&self, command: RecordCommand) {
        if let Err(refused) = self.recorder.try_send(command) {
            let (std::sync::mpsc::TrySendError::Full(command)
            | std::sync::mpsc::TrySendError::Disconnected(command)) = refused;
            let lost = match command {
                RecordCommand::Batch(commands) => commands.len() as u64,
                _ => 1,
            };
            self.counters
                .record_dropped
                .fetch_add(lost, Ordering::Relaxed);
        }
    }
}
