//! The server's Zenoh side: the session (an embedded router by default, or
//! a client of an existing `zenohd`), subscriptions to every key of the
//! contract whose callbacks only `try_send` into bounded queues (Zenoh's
//! threads never wait on us), presence from the liveliness tokens, and the
//! tasks that decode, aggregate and record each message: [`INGEST_TASKS`]
//! of them, each robot's messages all taken by one, in order. A `seq` gap is
//! filled from the agent's kept events, and so are the last events of a
//! burst that no later event reveals missing: the robot's health gives its
//! last `seq`. A robot coming online gets the thresholds waiting for it.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use datcos_core::telemetry::keys::{MessageKind, RobotKeys, TeamKeys, robot_of};
use datcos_core::telemetry::{
    ConfigReply, ConfigResult, EventMsg, HealthMsg, PoseMsg, SnapshotMsg, WheelStateMsg, decode,
};
use datcos_core::thresholds::Thresholds;
use datcos_net::session::{self, Mode, SessionOptions};
use serde::de::DeserializeOwned;
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::SampleKind;

use crate::declared_keys::{DeclaredKeys, MAX_DECLARED_KEYS};
use crate::health::{EventNews, RobotAccumulator};
use crate::recorder::RecordCommand;
use crate::state::{AppState, lock};
use crate::thresholds_book::RobotResult;
use datcos_net::clock::unix_now_ns;

/// Messages waiting for each ingest task; more are dropped and counted.
pub const INGEST_QUEUE: usize = 1 << 16;
/// Ingest tasks. One took 200k msg/s on two cores only with the cores to
/// itself: beside the routing and the robots' own sessions it fell behind
/// (BENCHMARKS.md).
pub const INGEST_TASKS: usize = 2;
/// Robots the first ingest task takes alone: at a few robots' rates one
/// task wakes less often than two (BENCHMARKS.md); the robots after them
/// are dealt over all the tasks in the order they are first heard.
pub const FIRST_TASK_ROBOTS: usize = 8;
/// Robots whose task is kept; a sender of made-up names past it is dealt
/// by a hash of the name, which needs no memory.
const ASSIGNED_ROBOTS: usize = 4096;
/// Messages the ingest task takes off its queue at once.
const INGEST_BATCH: usize = 256;
/// How long a robot has to answer a thresholds push.
pub const PUSH_TIMEOUT: Duration = Duration::from_secs(3);
/// Link lease the server announces, ms: a silent robot is gone within it.
pub const LEASE_MS: u64 = 1000;
/// Tries of a push to a robot that just came online.
const PUSH_ATTEMPTS: usize = 5;
/// Between those tries.
const PUSH_RETRY: Duration = Duration::from_millis(500);

/// How the server joins Zenoh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohOptions {
    /// Endpoints the embedded router listens on.
    pub listen: Vec<String>,
    /// Endpoints of an existing router to join instead (as a client).
    pub connect: Vec<String>,
    /// A Zenoh configuration file (JSON5) to start from: TLS, access
    /// control. The fields above override its mode and endpoints.
    pub base_config: Option<std::path::PathBuf>,
}

/// One message off the network.
#[derive(Debug)]
pub enum Incoming {
    /// A sample on `key` of kind `kind`.
    Sample {
        /// Its key expression.
        key: String,
        /// Which subscription.
        kind: MessageKind,
        /// The payload.
        payload: Vec<u8>,
    },
    /// A robot's liveliness token came or went.
    Presence {
        /// The robot.
        robot: String,
        /// Whether it is there now.
        online: bool,
    },
    /// Events recovered from an agent's buffer: all it kept after
    /// `since_seq`.
    Recovered {
        /// The robot asked.
        robot: String,
        /// What it was asked for.
        since_seq: u64,
        /// Its answer.
        events: Vec<EventMsg>,
    },
}

/// The ingest tasks' queues: a robot's messages, whatever their kind, go
/// to one task's, so each robot's are taken in the order they came. A
/// robot's task is decided when it is first heard and kept.
#[derive(Debug, Clone)]
pub struct IngestQueues {
    queues: Arc<[mpsc::Sender<Incoming>]>,
    task_of: Arc<std::sync::RwLock<std::collections::HashMap<String, usize>>>,
}

impl IngestQueues {
    /// Queues for `tasks` ingest tasks (at least one), with the ends each
    /// task takes its messages from.
    pub fn new(tasks: usize) -> (Self, Vec<mpsc::Receiver<Incoming>>) {
        let (senders, receivers): (Vec<_>, Vec<_>) = (0..tasks.max(1))
            .map(|_| mpsc::channel(INGEST_QUEUE))
            .unzip();
        let queues = Self {
            queues: senders.into(),
            task_of: Arc::default(),
        };
        (queues, receivers)
    }

    /// The queue of the task that takes `robot`'s messages: the first
    /// task's for the first [`FIRST_TASK_ROBOTS`] robots heard, then each
    /// task's in turn.
    fn for_robot(&self, robot: &str) -> &mpsc::Sender<Incoming> {
        let known = self
            .task_of
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(robot)
            .copied();
        let task = known.unwrap_or_else(|| self.assign(robot));
        &self.queues[task]
    }

    /// The task of a robot heard for the first time.
    #[cold]
    fn assign(&self, robot: &str) -> usize {
        let mut task_of = self
            .task_of
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let heard = task_of.len();
        if heard >= ASSIGNED_ROBOTS {
            let mut hasher = std::hash::DefaultHasher::new();
            std::hash::Hash::hash(robot, &mut hasher);
            return (std::hash::Hasher::finish(&hasher) % self.queues.len() as u64) as usize;
        }
        let turn = if heard < FIRST_TASK_ROBOTS {
            0
        } else {
            heard % self.queues.len()
        };
        // Another thread may have dealt it since the read.
        *task_of.entry(robot.to_owned()).or_insert(turn)
    }

    /// The queue `message` goes to (a sample on a key naming no robot, the
    /// first task's, which drops it).
    fn for_message(&self, message: &Incoming) -> &mpsc::Sender<Incoming> {
        match message {
            Incoming::Sample { key, .. } => {
                robot_of(key).map_or(&self.queues[0], |r| self.for_robot(r))
            }
            Incoming::Presence { robot, .. } | Incoming::Recovered { robot, .. } => {
                self.for_robot(robot)
            }
        }
    }

    /// How many tasks take the queues.
    pub fn tasks(&self) -> usize {
        self.queues.len()
    }

    /// Queues `message` without waiting: false when its queue is full (or
    /// its task gone).
    pub fn try_send(&self, message: Incoming) -> bool {
        self.for_message(&message).try_send(message).is_ok()
    }

    /// Queues `message`, waiting for room: false when its task is gone.
    pub async fn send(&self, message: Incoming) -> bool {
        let queue = self.for_message(&message).clone();
        queue.send(message).await.is_ok()
    }
}

/// Opens the server's session: the team's router, or a client of the
/// router it is told to join.
pub async fn open_session(options: &ZenohOptions) -> Result<Session, zenoh::Error> {
    let router = options.connect.is_empty();
    let session = SessionOptions {
        listen: if router {
            options.listen.clone()
        } else {
            Vec::new()
        },
        connect: options.connect.clone(),
        multicast_scouting: false,
        lease_ms: Some(LEASE_MS),
        compression: true,
        base_config: options.base_config.clone(),
    };
    let mode = if router { Mode::Router } else { Mode::Client };
    zenoh::open(session::config(mode, &session)?).await
}

/// Declares the subscriptions and the presence watch, which live as long as
/// the session, and then the server's own liveliness token (the agents'
/// sign that the coach is there), which lives as long as the caller keeps it.
pub async fn subscribe(
    session: &Session,
    team: &str,
    queues: &IngestQueues,
    state: &Arc<AppState>,
) -> Result<LivelinessToken, zenoh::Error> {
    let team_keys = TeamKeys::new(team);
    for kind in MessageKind::ALL {
        let key = team_keys.every_robot(kind);
        let (queues, state) = (queues.clone(), Arc::clone(state));
        session
            .declare_subscriber(key)
            .callback(move |sample| {
                let message = Incoming::Sample {
                    key: sample.key_expr().to_string(),
                    kind,
                    payload: sample.payload().to_bytes().into_owned(),
                };
                enqueue(&queues, &state, message);
            })
            .background()
            .await?;
    }
    let (queues, state) = (queues.clone(), Arc::clone(state));
    session
        .liveliness()
        .declare_subscriber(team_keys.every_alive())
        .history(true)
        .callback(move |sample| {
            let Some(robot) = robot_of(sample.key_expr().as_str()) else {
                return;
            };
            let message = Incoming::Presence {
                robot: robot.to_owned(),
                online: sample.kind() == SampleKind::Put,
            };
            enqueue(&queues, &state, message);
        })
        .background()
        .await?;
    session
        .liveliness()
        .declare_token(team_keys.server_alive())
        .await
}

/// Queues `message` from a Zenoh callback without waiting; counts it if
/// there is no room.
fn enqueue(queues: &IngestQueues, state: &AppState, message: Incoming) {
    if !queues.try_send(message) {
        state
            .counters
            .ingest_dropped
            .fetch_add(1, Ordering::Relaxed);
    }
}

fn decoded<T: DeserializeOwned>(
    state: &AppState,
    kind: MessageKind,
    key: &str,
    payload: &[u8],
) -> Option<T> {
    match decode::<T>(payload) {
        Ok(message) => Some(message),
        Err(e) => {
            state.counters.decode_error(kind);
            warn!(key, field = %e.field, "message ignored: {}", e.reason);
            None
        }
    }
}

/// One ingest task: decodes, aggregates and records what comes on `queue`
/// until it closes or `stop`; what it asks robots for comes back through
/// `requeue`.
pub async fn run(
    state: Arc<AppState>,
    mut queue: mpsc::Receiver<Incoming>,
    requeue: IngestQueues,
    stop: CancellationToken,
) {
    let mut batch = Vec::with_capacity(INGEST_BATCH);
    let mut declared = DeclaredKeys::with_limit(MAX_DECLARED_KEYS / requeue.tasks());
    loop {
        let taken = tokio::select! {
            () = stop.cancelled() => return,
            taken = queue.recv_many(&mut batch, INGEST_BATCH) => taken,
        };
        if taken == 0 {
            return;
        }
        let mut records = Vec::with_capacity(taken);
        for message in batch.drain(..) {
            take(&state, &requeue, message, &mut records, &mut declared);
        }
        if !records.is_empty() {
            state.record(RecordCommand::Batch(records));
        }
    }
}

/// Handles one message; what is to be recorded goes to `records`.
fn take(
    state: &Arc<AppState>,
    requeue: &IngestQueues,
    message: Incoming,
    records: &mut Vec<RecordCommand>,
    declared: &mut DeclaredKeys,
) {
    match message {
        Incoming::Sample { key, kind, payload } => {
            if let Some(record) = on_sample(state, requeue, &key, kind, payload) {
                records.push(record);
                declared.on_sample(&state.session, &key, &state.counters.keys_declared);
            }
        }
        Incoming::Presence { robot, online } => {
            info!(robot, online, "presence");
            let data = serde_json::json!({ "robot": robot, "online": online }).to_string();
            state.live.publish("presence", &robot, "", &data);
            let first = {
                let mut robots = lock(&state.robots);
                let entry = robots
                    .entry(robot.clone())
                    .or_insert_with(|| RobotAccumulator::new(&robot));
                let was = entry.online();
                entry.set_online(online);
                online && !was
            };
            if first && lock(&state.book).pending().contains(&robot) {
                tokio::spawn(push_when_ready(Arc::clone(state), robot));
            }
        }
        Incoming::Recovered {
            robot,
            since_seq,
            mut events,
        } => {
            // A robot answers for itself only.
            events.retain(|event| event.robot == robot);
            // Taken in one hold of the lock: a reader sees all of the
            // recovered events or none of them.
            let news: Vec<EventNews> = {
                let mut robots = lock(&state.robots);
                let asked = robots
                    .entry(robot.clone())
                    .or_insert_with(|| RobotAccumulator::new(&robot));
                let news = events.iter().map(|event| asked.on_event(event)).collect();
                asked.on_recovered(since_seq, &events);
                news
            };
            for (event, news) in events.iter().zip(news) {
                if news != EventNews::Repeat {
                    state
                        .counters
                        .events_recovered
                        .fetch_add(1, Ordering::Relaxed);
                    records.extend(event_record(event));
                    if let Ok(text) = serde_json::to_string(event) {
                        let key = RobotKeys::new(&event.team, &event.robot).event();
                        state
                            .live
                            .publish(MessageKind::Event.name(), &event.robot, &key, &text);
                    }
                }
            }
        }
    }
}

fn event_record(event: &EventMsg) -> Option<RecordCommand> {
    let payload = serde_json::to_vec(event).ok()?;
    Some(RecordCommand::Message {
        key: RobotKeys::new(&event.team, &event.robot).event(),
        schema: MessageKind::Event.schema(),
        payload,
        log_time_ns: unix_now_ns(),
        publish_time_ns: (event.t_unix_us.max(0) as u64) * 1000,
    })
}

/// Decodes, aggregates and passes on one sample; returns its record unless
/// it is a repeat or does not decode.
fn on_sample(
    state: &Arc<AppState>,
    requeue: &IngestQueues,
    key: &str,
    kind: MessageKind,
    payload: Vec<u8>,
) -> Option<RecordCommand> {
    let robot = robot_of(key)?;
    state.counters.received(robot, kind, payload.len());
    let publish_us = match kind {
        MessageKind::State => decoded::<WheelStateMsg>(state, kind, key, &payload).map(|m| {
            let t_us = m.t_unix_us;
            with_robot(state, robot, |r| r.on_state(m));
            t_us
        }),
        MessageKind::Event => decoded::<EventMsg>(state, kind, key, &payload)
            .and_then(|m| on_event(state, requeue, robot, &m)),
        MessageKind::Snapshot => decoded::<SnapshotMsg>(state, kind, key, &payload).map(|m| {
            let t_us = m.t0_unix_us;
            with_robot(state, robot, |r| r.on_snapshot(m));
            t_us
        }),
        MessageKind::Health => decoded::<HealthMsg>(state, kind, key, &payload).map(|m| {
            on_health(state, requeue, robot, &m);
            m.t_unix_us
        }),
        MessageKind::Pose => decoded::<PoseMsg>(state, kind, key, &payload).map(|m| m.t_unix_us),
    };
    // A repeat is recorded once; what does not decode is not recorded, nor
    // what is stamped before the epoch.
    let t_us = publish_us.filter(|t| *t >= 0)?;
    if let Some(live) = state.foxglove.get() {
        live.log(kind, key, &payload, t_us);
    }
    if state.live.has_clients()
        && let Ok(text) = std::str::from_utf8(&payload)
    {
        state.live.publish(kind.name(), robot, key, text);
    }
    Some(RecordCommand::Message {
        key: key.to_owned(),
        schema: kind.schema(),
        payload,
        log_time_ns: unix_now_ns(),
        publish_time_ns: t_us as u64 * 1000,
    })
}

/// Books an event and asks for what a `seq` gap before it lost; its time,
/// or none for a repeat.
fn on_event(
    state: &Arc<AppState>,
    requeue: &IngestQueues,
    robot: &str,
    event: &EventMsg,
) -> Option<i64> {
    match with_robot(state, robot, |r| r.on_event(event)) {
        EventNews::Repeat => return None,
        EventNews::AfterGap(gap) => {
            tokio::spawn(recover(
                Arc::clone(state),
                requeue.clone(),
                robot.to_owned(),
                gap.from - 1,
            ));
        }
        EventNews::New => {}
    }
    Some(event.t_unix_us)
}

/// Books a robot's health: asks for the events it says are missing, and
/// judges the limits on it.
fn on_health(state: &Arc<AppState>, requeue: &IngestQueues, robot: &str, message: &HealthMsg) {
    let (health, missing_after) = with_robot(state, robot, |r| {
        let missing_after = r.on_health(message);
        (r.health(), missing_after)
    });
    if let Some(since_seq) = missing_after {
        info!(
            robot,
            since_seq, "events missing: asking the robot for those it kept"
        );
        tokio::spawn(recover(
            Arc::clone(state),
            requeue.clone(),
            robot.to_owned(),
            since_seq,
        ));
    }
    // Once a second per robot: the limits are judged on its health.
    for alert in lock(&state.alerts).check(&health, message.t_unix_us) {
        tracing::warn!(
            robot,
            kind = alert.kind,
            active = alert.active,
            value = alert.value,
            "alert"
        );
        if let Ok(data) = serde_json::to_string(&alert) {
            state.live.publish("alert", robot, "", &data);
        }
        if let Some(live) = state.foxglove.get() {
            live.alert(&alert);
        }
    }
}

fn with_robot<T>(state: &AppState, robot: &str, f: impl FnOnce(&mut RobotAccumulator) -> T) -> T {
    let mut robots = lock(&state.robots);
    // Looked up before inserting: a known robot costs no allocation.
    if let Some(known) = robots.get_mut(robot) {
        return f(known);
    }
    f(robots
        .entry(robot.to_owned())
        .or_insert_with(|| RobotAccumulator::new(robot)))
}

/// Asks `robot`'s agent for the events after `since_seq` it still keeps.
async fn recover(state: Arc<AppState>, requeue: IngestQueues, robot: String, since_seq: u64) {
    let key = RobotKeys::new(&state.team, &robot).event_history_since(since_seq);
    let Ok(replies) = state.session.get(&key).timeout(PUSH_TIMEOUT).await else {
        return;
    };
    while let Ok(reply) = replies.recv_async().await {
        let Ok(sample) = reply.result() else { continue };
        match decode::<Vec<EventMsg>>(&sample.payload().to_bytes()) {
            Ok(events) => {
                let recovered = Incoming::Recovered {
                    robot: robot.clone(),
                    since_seq,
                    events,
                };
                let _ = requeue.send(recovered).await;
            }
            Err(e) => warn!(robot, "event history refused: {e}"),
        }
    }
}

/// Pushes to a robot that just came online: its queryable may follow its
/// liveliness token by a moment, so a pending answer is tried again a few
/// times while it stays online.
async fn push_when_ready(state: Arc<AppState>, robot: String) {
    for attempt in 0..PUSH_ATTEMPTS {
        if attempt > 0 {
            tokio::time::sleep(PUSH_RETRY).await;
        }
        let result = push_to(Arc::clone(&state), robot.clone()).await;
        if !matches!(result, RobotResult::Pending { .. }) || !state.is_online(&robot) {
            return;
        }
    }
}

/// Answers a booting agent's `datcos/@v1/<team>/server/thresholds/<robot>`
/// with the set it should run.
pub async fn serve_boot_thresholds(state: Arc<AppState>, stop: CancellationToken) {
    let key = TeamKeys::new(&state.team).every_server_thresholds();
    let queryable = match state.session.declare_queryable(&key).await {
        Ok(q) => q,
        Err(e) => {
            warn!("no boot thresholds queryable: {e}");
            return;
        }
    };
    loop {
        let query = tokio::select! {
            () = stop.cancelled() => return,
            query = queryable.recv_async() => match query { Ok(q) => q, Err(_) => return },
        };
        let Some(robot) = query
            .key_expr()
            .as_str()
            .rsplit('/')
            .next()
            .map(str::to_owned)
        else {
            continue;
        };
        let set = lock(&state.book).effective(&robot);
        let Ok(body) = serde_json::to_vec(&set) else {
            continue;
        };
        if let Err(e) = query.reply(query.key_expr().clone(), body).await {
            warn!(robot, "boot thresholds not sent: {e}");
        }
    }
}

/// Sends `robot` its effective thresholds through its `config` queryable and
/// books the answer.
pub async fn push_to(state: Arc<AppState>, robot: String) -> RobotResult {
    let set = lock(&state.book).effective(&robot);
    let result = ask(&state, &robot, &set).await;
    if let Err(e) = lock(&state.book).set_result(&robot, result.clone()) {
        warn!("{e}");
    }
    if let Ok(json) = serde_json::to_vec(&set) {
        state.record(RecordCommand::Thresholds(json));
    }
    info!(robot, ?result, "thresholds pushed");
    result
}

async fn ask(state: &AppState, robot: &str, set: &Thresholds) -> RobotResult {
    let pending = RobotResult::Pending {
        version: set.version,
    };
    if !state.is_online(robot) {
        return pending;
    }
    let key = RobotKeys::new(&state.team, robot).config();
    let Ok(body) = serde_json::to_vec(set) else {
        return pending;
    };
    let Ok(replies) = state
        .session
        .get(&key)
        .payload(body)
        .timeout(PUSH_TIMEOUT)
        .await
    else {
        return pending;
    };
    let Ok(reply) = replies.recv_async().await else {
        return pending;
    };
    let Ok(sample) = reply.result() else {
        return pending;
    };
    match decode::<ConfigReply>(&sample.payload().to_bytes()) {
        Ok(ConfigReply {
            result: ConfigResult::Applied,
            version,
            ..
        }) => RobotResult::Applied { version },
        Ok(reply) => RobotResult::Rejected {
            version: set.version,
            reason: reply.reason.unwrap_or_default(),
            field: reply.field,
        },
        Err(e) => RobotResult::Rejected {
            version: set.version,
            reason: format!("unreadable answer: {e}"),
            field: None,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(robot: &str, kind: MessageKind, n: u8) -> Incoming {
        Incoming::Sample {
            key: RobotKeys::new("t", robot).message(kind, "left"),
            kind,
            payload: vec![n],
        }
    }

    /// The robot a queued message is of, and its payload's first byte.
    fn robot_and_mark(message: &Incoming) -> (String, u8) {
        match message {
            Incoming::Sample { key, payload, .. } => {
                (robot_of(key).unwrap_or_default().to_owned(), payload[0])
            }
            Incoming::Presence { robot, .. } => (robot.clone(), u8::MAX),
            Incoming::Recovered {
                since_seq, robot, ..
            } => (robot.clone(), *since_seq as u8),
        }
    }

    #[test]
    fn a_robots_messages_all_go_to_one_task_in_order_and_robots_past_the_first_eight_spread() {
        let (queues, mut receivers) = IngestQueues::new(2);
        let robots: Vec<String> = (0..20).map(|i| format!("r{i}")).collect();
        for robot in &robots {
            for (n, kind) in MessageKind::ALL.into_iter().enumerate() {
                assert!(queues.try_send(sample(robot, kind, n as u8)));
            }
            assert!(queues.try_send(Incoming::Presence {
                robot: robot.clone(),
                online: true,
            }));
            assert!(queues.try_send(Incoming::Recovered {
                robot: robot.clone(),
                since_seq: 100,
                events: Vec::new(),
            }));
        }
        let mut task_of = std::collections::HashMap::new();
        let mut marks: std::collections::HashMap<String, Vec<u8>> =
            std::collections::HashMap::new();
        for (task, receiver) in receivers.iter_mut().enumerate() {
            while let Ok(message) = receiver.try_recv() {
                let (robot, mark) = robot_and_mark(&message);
                assert_eq!(
                    *task_of.entry(robot.clone()).or_insert(task),
                    task,
                    "{robot}"
                );
                marks.entry(robot).or_default().push(mark);
            }
        }
        let kinds = MessageKind::ALL.len() as u8;
        let in_order: Vec<u8> = (0..kinds).chain([u8::MAX, 100]).collect();
        for robot in &robots {
            assert_eq!(marks[robot], in_order, "{robot}");
        }
        // The first eight alone on the first task, the other twelve dealt
        // over both in turn.
        for (i, robot) in robots.iter().enumerate() {
            let expected = if i < FIRST_TASK_ROBOTS { 0 } else { i % 2 };
            assert_eq!(task_of[robot], expected, "{robot}");
        }
    }
}
