//! The HTTP API of DESIGN.md section 2, built apart from serving it
//! ([`app`]). Errors are one [`ApiError`]: JSON `{"error", "field"}` with a
//! 4xx for the client's mistakes, a 500 that names nothing internal. Writes
//! need the bearer token, compared in constant time; bodies are limited in
//! size; recording names cannot leave their directory.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use datcos_core::events::EventKind;
use datcos_core::telemetry::keys::{AUDIT_SCHEMA, TeamKeys};
use datcos_core::thresholds::Thresholds;
use datcos_net::clock::unix_now_ns;
use serde::{Deserialize, Serialize};
use subtle::ConstantTimeEq as _;
use tokio::sync::oneshot;

use crate::health::{RobotHealth, team_health};
use crate::ingest::push_to;
use crate::recorder::{self, RecordCommand};
use crate::state::{AppState, lock};
use crate::thresholds_book::RobotResult;

/// Largest request body, bytes: a thresholds set is about 3 KB.
pub const BODY_LIMIT: usize = 64 * 1024;

/// Every error the API answers.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    error: String,
    field: Option<String>,
}

impl ApiError {
    fn new(status: StatusCode, error: impl Into<String>) -> Self {
        Self {
            status,
            error: error.into(),
            field: None,
        }
    }

    fn field(mut self, field: impl Into<String>) -> Self {
        self.field = Some(field.into());
        self
    }

    fn bad_request(error: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, error)
    }

    fn not_found(what: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, what)
    }

    fn internal(e: &dyn std::fmt::Display) -> Self {
        tracing::error!("internal error: {e}");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal error; see the server's log",
        )
    }
}

#[derive(Serialize, schemars::JsonSchema)]
pub(crate) struct ErrorBody<'a> {
    error: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    field: Option<&'a str>,
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.field {
            Some(field) => write!(f, "{field}: {}", self.error),
            None => f.write_str(&self.error),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: &self.error,
            field: self.field.as_deref(),
        };
        (self.status, Json(body)).into_response()
    }
}

/// The API's router over `state`.
pub fn app(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(crate::dashboard::index))
        .route("/assets/{*file}", get(crate::dashboard::asset))
        .route("/healthz", get(|| async { "ok" }))
        .route("/metrics", get(crate::metrics::metrics))
        .route("/api/v1/team", get(team))
        .route("/api/v1/robots/{robot}", get(robot))
        .route("/api/v1/robots/{robot}/events", get(events))
        .route("/api/v1/robots/{robot}/snapshots/{seq}", get(snapshots))
        .route(
            "/api/v1/thresholds",
            get(team_thresholds).put(put_team_thresholds),
        )
        .route("/api/v1/thresholds/fields", get(threshold_fields))
        .route(
            "/api/v1/robots/{robot}/thresholds",
            get(robot_thresholds).put(put_robot_thresholds),
        )
        .route("/api/v1/recordings", get(recordings).post(new_recording))
        .route("/api/v1/recordings/{name}", get(download))
        .route("/api/v1/recordings/{name}/review", post(review_recording))
        .route("/api/v1/live", get(live))
        .route(
            "/api/v1/openapi.json",
            get(|| async { Json(crate::openapi::document()) }),
        )
        .layer(DefaultBodyLimit::max(BODY_LIMIT))
        .with_state(state)
}

fn authorize(state: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .unwrap_or_default();
    if bool::from(given.as_bytes().ct_eq(state.token.as_bytes())) {
        Ok(())
    } else {
        Err(ApiError::new(
            StatusCode::UNAUTHORIZED,
            "a valid bearer token is needed to write",
        )
        .field("authorization"))
    }
}

fn known_robot(state: &AppState, robot: &str) -> Result<(), ApiError> {
    if lock(&state.robots).contains_key(robot) {
        Ok(())
    } else {
        Err(ApiError::not_found(format!("no robot '{robot}' has been heard of")).field("robot"))
    }
}

/// The team view: its health and the alerts that hold.
#[derive(Serialize, schemars::JsonSchema)]
pub(crate) struct TeamView {
    #[serde(flatten)]
    health: crate::health::TeamHealth,
    alerts: Vec<crate::alerts::Alert>,
}

async fn team(State(state): State<Arc<AppState>>) -> Json<TeamView> {
    Json(TeamView {
        health: team_health(
            &state.team,
            &lock(&state.robots),
            state.match_started_unix_us(),
        ),
        alerts: lock(&state.alerts).active(),
    })
}

#[derive(Serialize, schemars::JsonSchema)]
pub(crate) struct RobotView {
    #[serde(flatten)]
    health: RobotHealth,
    last_events: Vec<datcos_core::telemetry::EventMsg>,
    alerts: Vec<crate::alerts::Alert>,
}

async fn robot(
    State(state): State<Arc<AppState>>,
    Path(robot): Path<String>,
) -> Result<Json<RobotView>, ApiError> {
    let robots = lock(&state.robots);
    let r = robots.get(&robot).ok_or_else(|| {
        ApiError::not_found(format!("no robot '{robot}' has been heard of")).field("robot")
    })?;
    let highest = r.highest_seq();
    let alerts = lock(&state.alerts)
        .active()
        .into_iter()
        .filter(|a| a.robot == robot)
        .collect();
    Ok(Json(RobotView {
        health: r.health(),
        last_events: r.events(highest.saturating_sub(20), None, 20),
        alerts,
    }))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EventQuery {
    since_seq: Option<u64>,
    kind: Option<String>,
    limit: Option<usize>,
}

async fn events(
    State(state): State<Arc<AppState>>,
    Path(robot): Path<String>,
    query: Result<Query<EventQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<Vec<datcos_core::telemetry::EventMsg>>, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::bad_request(e.body_text()).field("query"))?;
    let kind = match q.kind.as_deref() {
        None => None,
        Some(name) => Some(
            serde_json::from_value::<EventKind>(serde_json::Value::String(name.to_owned()))
                .map_err(|_| {
                    ApiError::bad_request(format!("unknown event kind '{name}'")).field("kind")
                })?,
        ),
    };
    let limit = q.limit.unwrap_or(100);
    if limit == 0 || limit > 5000 {
        return Err(ApiError::bad_request("limit must be 1 to 5000").field("limit"));
    }
    known_robot(&state, &robot)?;
    let robots = lock(&state.robots);
    let events = robots
        .get(&robot)
        .map(|r| r.events(q.since_seq.unwrap_or(0), kind, limit))
        .unwrap_or_default();
    Ok(Json(events))
}

async fn snapshots(
    State(state): State<Arc<AppState>>,
    Path((robot, seq)): Path<(String, String)>,
) -> Result<Json<Vec<datcos_core::telemetry::SnapshotMsg>>, ApiError> {
    let seq: u64 = seq.parse().map_err(|_| {
        ApiError::bad_request(format!("seq '{seq}' is not a whole number")).field("seq")
    })?;
    known_robot(&state, &robot)?;
    let kept = lock(&state.robots)
        .get(&robot)
        .map(|r| r.snapshots(seq))
        .unwrap_or_default();
    if kept.is_empty() {
        return Err(ApiError::not_found(format!(
            "no snapshot of event {seq} of '{robot}' is kept (the server keeps the newest {} a robot)",
            crate::health::KEPT_SNAPSHOTS
        ))
        .field("seq"));
    }
    Ok(Json(kept))
}

fn parse_thresholds(body: &Bytes) -> Result<Thresholds, ApiError> {
    let text =
        std::str::from_utf8(body).map_err(|_| ApiError::bad_request("the body is not UTF-8"))?;
    Thresholds::from_json(text)
        .map_err(|e| ApiError::bad_request(e.reason().to_string()).field(e.field().to_owned()))
}

/// What a thresholds editor checks before sending: each field's range and
/// meaning, and the order between fields (the agent's own validation).
#[derive(Serialize, schemars::JsonSchema)]
pub(crate) struct ThresholdFields {
    fields: Vec<datcos_core::thresholds::FieldSpec>,
    rules: Vec<datcos_core::thresholds::OrderRule>,
}

async fn threshold_fields() -> Json<ThresholdFields> {
    Json(ThresholdFields {
        fields: datcos_core::thresholds::FIELDS.to_vec(),
        rules: datcos_core::thresholds::ORDER_RULES.to_vec(),
    })
}

async fn team_thresholds(State(state): State<Arc<AppState>>) -> Json<Thresholds> {
    Json(lock(&state.book).team())
}

/// A PUT's answer: the new version and each robot's result.
#[derive(Debug, Serialize, schemars::JsonSchema)]
pub(crate) struct PutAnswer {
    pub(crate) version: u32,
    pub(crate) robots: BTreeMap<String, RobotResult>,
}

/// Whose thresholds a change sets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Scope {
    /// The team's set: every robot without an override of its own.
    Team,
    /// One robot's override.
    Robot(String),
}

/// Books a validated `set` for `scope`, writes it to the audit log and the
/// recording, and pushes it to the robots it is for: the one path of the
/// REST `PUT`s and the Foxglove parameters. Returns the version and each
/// robot's answer (`applied`, `rejected` or `pending`).
pub(crate) async fn change_thresholds(
    state: &Arc<AppState>,
    scope: &Scope,
    set: &Thresholds,
) -> Result<PutAnswer, ApiError> {
    let (set, robots) = match scope {
        Scope::Team => {
            let set = lock(&state.book)
                .set_team(*set)
                .map_err(|e| ApiError::internal(&e))?;
            audit(state, "team", &set).await?;
            let book = lock(&state.book);
            let robots = lock(&state.robots)
                .keys()
                .filter(|r| !book.has_override(r))
                .cloned()
                .collect();
            (set, robots)
        }
        Scope::Robot(robot) => {
            let set = lock(&state.book)
                .set_robot(robot, *set)
                .map_err(|e| ApiError::internal(&e))?;
            audit(state, robot, &set).await?;
            (set, vec![robot.clone()])
        }
    };
    let results = push_all(state, robots).await;
    Ok(PutAnswer {
        version: set.version,
        robots: results,
    })
}

async fn put_team_thresholds(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<PutAnswer>, ApiError> {
    authorize(&state, &headers)?;
    let set = parse_thresholds(&body)?;
    Ok(Json(change_thresholds(&state, &Scope::Team, &set).await?))
}

async fn push_all(state: &Arc<AppState>, robots: Vec<String>) -> BTreeMap<String, RobotResult> {
    let pushes: Vec<_> = robots
        .into_iter()
        .map(|robot| {
            let state = Arc::clone(state);
            tokio::spawn(async move { (robot.clone(), push_to(state, robot).await) })
        })
        .collect();
    let mut results = BTreeMap::new();
    for push in pushes {
        if let Ok((robot, result)) = push.await {
            results.insert(robot, result);
        }
    }
    results
}

/// One line of the audit log, typed so the numbers print as they were set.
#[derive(Serialize)]
struct AuditEntry<'a> {
    v: u8,
    t_unix_us: u64,
    scope: &'a str,
    thresholds: &'a Thresholds,
}

/// Writes a thresholds change to the audit log and into the recording. A
/// change that cannot be logged is refused: it must not go unrecorded.
async fn audit(state: &AppState, scope: &str, set: &Thresholds) -> Result<(), ApiError> {
    tracing::info!(scope, version = set.version, "thresholds changed");
    let entry = serde_json::to_string(&AuditEntry {
        v: 1,
        t_unix_us: unix_now_ns() / 1000,
        scope,
        thresholds: set,
    })
    .map_err(|e| ApiError::internal(&e))?;
    let line = format!("{entry}\n");
    let mut file = tokio::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&state.audit_log)
        .await
        .map_err(|e| ApiError::internal(&e))?;
    tokio::io::AsyncWriteExt::write_all(&mut file, line.as_bytes())
        .await
        .map_err(|e| ApiError::internal(&e))?;
    state.record(RecordCommand::Message {
        key: TeamKeys::new(&state.team).server_audit(),
        schema: AUDIT_SCHEMA,
        payload: entry.into_bytes(),
        log_time_ns: unix_now_ns(),
        publish_time_ns: unix_now_ns(),
    });
    Ok(())
}

/// What a robot's `PUT` takes: the `GET`'s object, whose read-only
/// `is_override` and `status` are ignored.
#[derive(Debug, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct RobotThresholds {
    #[schemars(with = "Thresholds")]
    thresholds: serde_json::Value,
    #[serde(default, rename = "is_override")]
    _is_override: Option<serde_json::Value>,
    #[serde(default, rename = "status")]
    _status: Option<serde_json::Value>,
}

/// What `GET` shows: the set typed, so its numbers print as they were set.
#[derive(Debug, Serialize, schemars::JsonSchema)]
pub(crate) struct RobotThresholdsView {
    thresholds: Thresholds,
    is_override: bool,
    status: Option<RobotResult>,
}

async fn robot_thresholds(
    State(state): State<Arc<AppState>>,
    Path(robot): Path<String>,
) -> Result<Json<RobotThresholdsView>, ApiError> {
    known_robot(&state, &robot)?;
    let book = lock(&state.book);
    Ok(Json(RobotThresholdsView {
        thresholds: book.effective(&robot),
        is_override: book.has_override(&robot),
        status: book.result(&robot).cloned(),
    }))
}

async fn put_robot_thresholds(
    State(state): State<Arc<AppState>>,
    Path(robot): Path<String>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<Json<PutAnswer>, ApiError> {
    authorize(&state, &headers)?;
    known_robot(&state, &robot)?;
    let wrapper: RobotThresholds = datcos_core::telemetry::decode(&body)
        .map_err(|e| ApiError::bad_request(e.reason).field(e.field))?;
    let set = Thresholds::from_json(&wrapper.thresholds.to_string()).map_err(|e| {
        ApiError::bad_request(e.reason().to_string()).field(format!("thresholds.{}", e.field()))
    })?;
    Ok(Json(
        change_thresholds(&state, &Scope::Robot(robot), &set).await?,
    ))
}

async fn recordings(State(state): State<Arc<AppState>>) -> Json<Vec<recorder::RecordingInfo>> {
    let current = lock(&state.recorder_status).current.clone();
    Json(recorder::list(
        &state.record_dir,
        current.as_deref(),
        &state.recording_summaries,
    ))
}

#[derive(Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub(crate) struct NewRecording {
    label: Option<String>,
}

async fn new_recording(
    State(state): State<Arc<AppState>>,
    headers: HeaderMap,
    body: Bytes,
) -> Result<(StatusCode, Json<serde_json::Value>), ApiError> {
    authorize(&state, &headers)?;
    let request: NewRecording = if body.is_empty() {
        NewRecording { label: None }
    } else {
        datcos_core::telemetry::decode(&body)
            .map_err(|e| ApiError::bad_request(e.reason).field(e.field))?
    };
    if let Some(label) = &request.label
        && !recorder::is_label(label)
    {
        return Err(
            ApiError::bad_request("a label is 1-64 letters, digits, '-' or '_'").field("label"),
        );
    }
    let (reply, answer) = oneshot::channel();
    state
        .recorder
        .try_send(RecordCommand::Rotate {
            label: request.label,
            reply,
        })
        .map_err(|_| {
            ApiError::new(
                StatusCode::SERVICE_UNAVAILABLE,
                "the recorder is busy; try again",
            )
        })?;
    let name = answer
        .await
        .map_err(|e| ApiError::internal(&e))?
        .map_err(|e| ApiError::internal(&e))?;
    state.start_match();
    Ok((
        StatusCode::CREATED,
        Json(serde_json::json!({ "name": name })),
    ))
}

/// `POST /api/v1/recordings/{name}/review`: the review of one recording
/// (the file being written too, up to its last flush), with a what-if
/// comparison when the body holds a proposed thresholds set.
async fn review_recording(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
    body: Bytes,
) -> Result<Json<crate::review::ReviewSummary>, ApiError> {
    if !recorder::is_recording_name(&name) {
        return Err(ApiError::bad_request("not a recording's file name").field("name"));
    }
    let proposed = if body.is_empty() {
        None
    } else {
        Some(parse_thresholds(&body)?)
    };
    let path = state.record_dir.join(&name);
    if !path.is_file() {
        return Err(ApiError::not_found(format!("no recording '{name}'")).field("name"));
    }
    let slot = Arc::clone(&state.review_slot)
        .try_acquire_owned()
        .map_err(|_| {
            ApiError::new(
                StatusCode::TOO_MANY_REQUESTS,
                "a review is already running: try again when it is done",
            )
        })?;
    let summary = tokio::task::spawn_blocking(move || {
        let _slot = slot;
        let recording = crate::review::read::read(&path, &mut || {})?;
        let matches = crate::review::group(vec![recording]);
        Ok::<_, crate::review::read::ReadError>(crate::review::analyse(&matches, proposed.as_ref()))
    })
    .await
    .map_err(|e| ApiError::internal(&e))?
    .map_err(|e| ApiError::bad_request(e.to_string()).field("name"))?;
    Ok(Json(summary))
}

async fn download(
    State(state): State<Arc<AppState>>,
    Path(name): Path<String>,
) -> Result<Response, ApiError> {
    if !recorder::is_recording_name(&name) {
        return Err(ApiError::bad_request("not a recording's file name").field("name"));
    }
    let path = state.record_dir.join(&name);
    let bytes = tokio::fs::read(&path)
        .await
        .map_err(|_| ApiError::not_found(format!("no recording '{name}'")).field("name"))?;
    Ok((
        [
            (header::CONTENT_TYPE, "application/octet-stream".to_owned()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        bytes,
    )
        .into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LiveQuery {
    types: Option<String>,
    robots: Option<String>,
    state_hz: Option<f64>,
}

async fn live(
    State(state): State<Arc<AppState>>,
    query: Result<Query<LiveQuery>, axum::extract::rejection::QueryRejection>,
    upgrade: Result<
        axum::extract::WebSocketUpgrade,
        axum::extract::ws::rejection::WebSocketUpgradeRejection,
    >,
) -> Result<Response, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::bad_request(e.body_text()).field("query"))?;
    // A plain GET is answered in JSON, like every other mistake.
    let upgrade = upgrade.map_err(|e| {
        ApiError::bad_request(format!("not a WebSocket request: {}", e.body_text()))
    })?;
    let filter =
        crate::live::Filter::from_query(q.types.as_deref(), q.robots.as_deref(), q.state_hz)
            .map_err(|(error, field)| ApiError::bad_request(error).field(field))?;
    let hub = Arc::clone(&state.live);
    Ok(upgrade
        .read_buffer_size(crate::live::READ_BUFFER_BYTES)
        .on_upgrade(move |socket| crate::live::serve_client(socket, hub, filter)))
}
