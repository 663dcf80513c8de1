//! What the network asks of the robot: the `config` queryable (validate,
//! carry to the nodes, answer `applied` or `rejected`), `event/history`
//! from the log, `cmd` teleop, and the watch that says when no router is
//! in reach.

use std::sync::Arc;
use std::time::{Duration, Instant};

use datcos_core::telemetry::{
    CommandMsg, ConfigReply, ConfigResult, EventMsg, SchemaVersion, decode,
};
use datcos_core::thresholds::{FIELDS, Thresholds};
use tokio::sync::oneshot;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use zenoh::Session;
use zenoh::bytes::Encoding;

use crate::net::event_log::parse_since_seq;
use crate::realtime::tick::{ApplyFailure, ApplyOutcome, LoopCommand, WHEELS};

use super::{APPLY_TIMEOUT, PendingApply, Shared, UNREACHABLE_AFTER};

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
pub(super) async fn config_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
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
            info!(field = %e.field(), "thresholds rejected: {}", e.reason());
            return rejected(running, e.reason().to_string(), Some(e.field().to_owned()));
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
pub(super) async fn history_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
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
pub(super) async fn cmd_task(session: Session, shared: Arc<Shared>, stop: CancellationToken) {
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
pub(super) async fn watch_connectivity(
    session: Session,
    connect: Vec<String>,
    stop: CancellationToken,
) {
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
