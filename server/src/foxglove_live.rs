//! The Foxglove live endpoint (`--foxglove HOST:PORT`): the Foxglove
//! WebSocket protocol (subprotocol `foxglove.sdk.v1`) on a port of its own,
//! beside the dashboard, through the `foxglove` crate on the server's tokio
//! runtime.
//!
//! - One channel per contract key, created when its first message arrives:
//!   the recording's topic (the key), schema (the same JSON Schema) and
//!   encoding `json`, each message logged at its own timestamp. Robots stay
//!   for the server's run, as in the team view, and so do their channels.
//! - Wheel state goes to each client at most [`DEFAULT_STATE_HZ`] per
//!   wheel, paced per client; every other kind goes whole. A client that
//!   falls behind loses its oldest messages in the crate's bounded queue:
//!   nothing waits for it.
//! - The thresholds as parameters, one per field: `team.<section>.<field>`
//!   and `robots.<robot>.<section>.<field>`, with read-only `.version`
//!   (and a robot's `.status`, its last answer, and `.is_override`).
//!   Writes go through the same validation, book, audit and push as
//!   `PUT /api/v1/thresholds`; they are refused unless the server runs with
//!   `--foxglove-writes`, since the protocol has no authentication.
//! - The server's alerts as Foxglove status messages, removed when cleared.

use std::collections::{BTreeMap, HashMap};
use std::net::SocketAddr;
use std::sync::{Arc, Mutex, Weak};

use datcos_core::telemetry::keys::MessageKind;
use datcos_core::thresholds::{FIELDS, Thresholds};
use foxglove::websocket::{
    AnyClient, ChannelView, Client, GetParametersResponder, Parameter, ParameterHandler,
    ParameterValue, ServerListener, SetParametersResponder, Status,
};
use foxglove::{ChannelId, Context, PartialMetadata, RawChannel, Schema, SinkId};
use foxglove::{WebSocketServer, WebSocketServerHandle};

use crate::alerts::Alert;
use crate::api::{Scope, change_thresholds};
use crate::live::DEFAULT_STATE_HZ;
use crate::state::{AppState, lock};
use crate::thresholds_book::RobotResult;

/// Messages a Foxglove client may fall behind by before it loses the oldest.
pub const CLIENT_BACKLOG: usize = 4096;
/// Where the demo serves Foxglove unless told otherwise.
pub const DEMO_ADDRESS: &str = "127.0.0.1:8765";

/// Prefix of the team set's parameters.
const TEAM: &str = "team";
/// Prefix of each robot's parameters: `robots.<robot>.`.
const ROBOTS: &str = "robots";

/// The endpoint, its channels and the pacing of wheel state.
pub struct FoxgloveLive {
    context: Arc<Context>,
    handle: Mutex<Option<WebSocketServerHandle>>,
    address: SocketAddr,
    channels: Mutex<HashMap<String, Arc<RawChannel>>>,
    schemas: BTreeMap<&'static str, Vec<u8>>,
    pacing: Arc<StatePacing>,
}

impl std::fmt::Debug for FoxgloveLive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FoxgloveLive")
            .field("address", &self.address)
            .finish_non_exhaustive()
    }
}

/// The endpoint could not start.
#[derive(Debug, thiserror::Error)]
#[error("foxglove {address}: {reason}")]
pub struct StartError {
    /// Where it was to listen.
    pub address: SocketAddr,
    /// Why it could not.
    pub reason: String,
}

impl FoxgloveLive {
    /// Listens at `address` (port 0: any free port) for `state`'s server;
    /// `writes` lets clients set parameters.
    ///
    /// # Errors
    /// The port cannot be bound.
    pub async fn start(
        state: &Arc<AppState>,
        address: SocketAddr,
        writes: bool,
    ) -> Result<Self, StartError> {
        let context = Context::new();
        let pacing = Arc::new(StatePacing::default());
        let parameters = Arc::new(ThresholdParameters {
            state: Arc::downgrade(state),
            writes,
        });
        let handle = WebSocketServer::new()
            .context(&context)
            .name(format!("datcos-server {}", state.team))
            .bind(address.ip().to_string(), address.port())
            .listener(Arc::clone(&pacing) as Arc<dyn ServerListener>)
            .parameter_handler(parameters)
            .message_backlog_size(CLIENT_BACKLOG)
            .start()
            .await
            .map_err(|e| StartError {
                address,
                reason: e.to_string(),
            })?;
        let address = SocketAddr::new(address.ip(), handle.port());
        let schemas = datcos_core::telemetry::schemas()
            .into_iter()
            .map(|(name, schema)| (name, serde_json::to_vec(&schema).unwrap_or_default()))
            .collect();
        Ok(Self {
            context,
            handle: Mutex::new(Some(handle)),
            address,
            channels: Mutex::default(),
            schemas,
            pacing,
        })
    }

    /// Where it listens (the port bound).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// One robot message received on `key`, stamped `t_us` (µs since the
    /// epoch): logged on the key's channel, made on its first message.
    pub fn log(&self, kind: MessageKind, key: &str, payload: &[u8], t_us: i64) {
        let Some(channel) = self.channel(kind, key) else {
            return;
        };
        if !channel.has_sinks() {
            return;
        }
        let meta = PartialMetadata::with_log_time(u64::try_from(t_us).unwrap_or(0) * 1000);
        if kind == MessageKind::State {
            self.pacing.log_paced(&channel, payload, meta, t_us);
        } else {
            channel.log_with_meta(payload, meta);
        }
    }

    fn channel(&self, kind: MessageKind, key: &str) -> Option<Arc<RawChannel>> {
        let mut channels = lock(&self.channels);
        if let Some(channel) = channels.get(key) {
            return Some(Arc::clone(channel));
        }
        let schema = self.schemas.get(kind.schema())?;
        let channel = self
            .context
            .channel_builder(key)
            .message_encoding("json")
            .schema(Schema::new(kind.schema(), "jsonschema", schema.clone()))
            .build_raw()
            .inspect_err(|e| tracing::warn!(key, "foxglove channel: {e}"))
            .ok()?;
        channels.insert(key.to_owned(), Arc::clone(&channel));
        Some(channel)
    }

    /// An alert raised or cleared: a status message while it holds.
    pub fn alert(&self, alert: &Alert) {
        let handle = lock(&self.handle);
        let Some(handle) = handle.as_ref() else {
            return;
        };
        let id = format!("alert/{}/{}", alert.robot, alert.kind);
        if alert.active {
            let mut text = format!(
                "{}: {} {} (limit {})",
                alert.robot, alert.kind, alert.value, alert.limit
            );
            if let Some(reason) = &alert.reason {
                text = format!("{text}: {reason}");
            }
            handle.publish_status(Status::warning(text).with_id(id));
        } else {
            handle.remove_status(vec![id]);
        }
    }

    /// Sends `parameters` to the clients subscribed to them.
    fn publish(&self, parameters: Vec<Parameter>) {
        if let Some(handle) = lock(&self.handle).as_ref() {
            handle.publish_parameter_values(parameters);
        }
    }

    /// A status message to every client.
    fn publish_status(&self, status: Status) {
        if let Some(handle) = lock(&self.handle).as_ref() {
            handle.publish_status(status);
        }
    }

    /// Closes every client's connection and frees the port.
    pub async fn stop(&self) {
        let handle = lock(&self.handle).take();
        if let Some(handle) = handle {
            handle.stop().wait().await;
        }
    }
}

/// When each client is next due a wheel state from each wheel, µs since
/// the epoch in the robot's own time: [`DEFAULT_STATE_HZ`] per wheel on
/// average whatever the robot's rate. States arrive in bursts, so the time
/// they arrive at would pace unevenly; and their stamps jitter, so a state a
/// quarter period early still counts as on time (a strict period would skip
/// to the one after, 17 Hz from a 50 Hz robot).
#[derive(Debug, Default)]
struct StatePacing {
    next_due: Mutex<HashMap<ChannelId, HashMap<SinkId, Option<i64>>>>,
}

impl StatePacing {
    const PERIOD_US: i64 = (1e6 / DEFAULT_STATE_HZ) as i64;
    const SLACK_US: i64 = Self::PERIOD_US / 4;

    fn log_paced(&self, channel: &RawChannel, payload: &[u8], meta: PartialMetadata, t_us: i64) {
        let mut next_due = lock(&self.next_due);
        let Some(sinks) = next_due.get_mut(&channel.id()) else {
            return;
        };
        for (sink, next) in sinks.iter_mut() {
            if Self::due(next, t_us) {
                channel.log_with_meta_to_sink(payload, meta, Some(*sink));
            }
        }
    }

    /// Whether a state stamped `t_us` is due, given when the next one is;
    /// moves the schedule on when it is.
    fn due(next: &mut Option<i64>, t_us: i64) -> bool {
        // A robot whose clock stepped back is due at once.
        let due = next.is_none_or(|n| t_us >= n - Self::SLACK_US || t_us + 2 * Self::PERIOD_US < n);
        if due {
            *next = Some(match *next {
                Some(n) if (t_us - n).abs() < Self::PERIOD_US => n + Self::PERIOD_US,
                // The first, or after a gap: the schedule starts here.
                _ => t_us + Self::PERIOD_US,
            });
        }
        due
    }
}

impl ServerListener for StatePacing {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic().ends_with("/state")
            && let Some(sink) = client.sink_id()
        {
            lock(&self.next_due)
                .entry(channel.id())
                .or_default()
                .insert(sink, None);
        }
    }

    fn on_unsubscribe(&self, client: Client, channel: ChannelView) {
        if let (Some(sink), Some(sinks)) = (
            client.sink_id(),
            lock(&self.next_due).get_mut(&channel.id()),
        ) {
            sinks.remove(&sink);
        }
    }
}

/// The thresholds book as Foxglove parameters.
struct ThresholdParameters {
    state: Weak<AppState>,
    writes: bool,
}

impl ParameterHandler for ThresholdParameters {
    fn get(
        &self,
        _client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        let Some(state) = self.state.upgrade() else {
            responder.respond(Vec::new());
            return;
        };
        let all = all_parameters(&state);
        responder.respond(if names.is_empty() {
            all
        } else {
            all.into_iter()
                .filter(|p| names.contains(&p.name))
                .collect()
        });
    }

    fn set(
        &self,
        client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let Some(state) = self.state.upgrade() else {
            responder.respond(Vec::new());
            return;
        };
        let names: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        if !self.writes {
            client.send_error(
                "parameter writes are off: this server was started without --foxglove-writes",
            );
            responder.respond(current(&state, &names));
            return;
        }
        // The push waits for the robots' answers: off the client's task.
        tokio::spawn(async move {
            let changes = match group_by_scope(&state, &parameters) {
                Ok(changes) => changes,
                Err(refusal) => {
                    client.send_error(refusal);
                    responder.respond(current(&state, &names));
                    return;
                }
            };
            for (scope, set) in changes {
                match change_thresholds(&state, &scope, &set).await {
                    Ok(answer) => {
                        let status = answer_text(&scope, answer.version, &answer.robots);
                        if let Some(live) = state.foxglove.get() {
                            live.publish_status(Status::info(status).with_id("thresholds"));
                        }
                    }
                    Err(e) => client.send_error(format!("thresholds: {e}")),
                }
            }
            if let Some(live) = state.foxglove.get() {
                live.publish(all_parameters(&state));
            }
            responder.respond(current(&state, &names));
        });
    }
}

/// The parameters named `names` as they stand now.
fn current(state: &AppState, names: &[String]) -> Vec<Parameter> {
    all_parameters(state)
        .into_iter()
        .filter(|p| names.contains(&p.name))
        .collect()
}

/// Every parameter: the team set's and each known robot's.
fn all_parameters(state: &AppState) -> Vec<Parameter> {
    let robots: Vec<String> = lock(&state.robots).keys().cloned().collect();
    let book = lock(&state.book);
    let mut out = set_parameters(TEAM, &book.team());
    for robot in robots {
        let prefix = format!("{ROBOTS}.{robot}");
        out.extend(set_parameters(&prefix, &book.effective(&robot)));
        out.push(Parameter::bool(
            format!("{prefix}.is_override"),
            book.has_override(&robot),
        ));
        out.push(Parameter::string(
            format!("{prefix}.status"),
            book.result(&robot)
                .map_or_else(|| "none".to_owned(), result_text),
        ));
    }
    out
}

/// `set`'s fields under `prefix`, and its version.
fn set_parameters(prefix: &str, set: &Thresholds) -> Vec<Parameter> {
    let json = serde_json::to_value(set).unwrap_or_default();
    let mut out: Vec<Parameter> = FIELDS
        .iter()
        .filter_map(|field| {
            let value = field_value(&json, field.path)?;
            Some(Parameter::float64(
                format!("{prefix}.{}", field.path),
                value,
            ))
        })
        .collect();
    out.push(Parameter::integer(
        format!("{prefix}.version"),
        i64::from(set.version),
    ));
    out
}

/// The number at a dotted `path` of a set's JSON, as its `f32` reads (0.1,
/// not 0.10000000149011612).
fn field_value(json: &serde_json::Value, path: &str) -> Option<f64> {
    let value = path
        .split('.')
        .try_fold(json, |value, part| value.get(part))?
        .as_f64()? as f32;
    value.to_string().parse().ok()
}

/// Splits a write into one new set per scope, each the scope's set now with
/// the written fields changed and checked as a `PUT` body is. The first
/// name or value that is wrong refuses the whole write.
fn group_by_scope(
    state: &AppState,
    parameters: &[Parameter],
) -> Result<Vec<(Scope, Thresholds)>, String> {
    let mut bases: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    let mut scopes: BTreeMap<String, Scope> = BTreeMap::new();
    for parameter in parameters {
        let (scope_name, scope, path) = parse_name(state, &parameter.name)?;
        let value = match parameter.value {
            Some(ParameterValue::Float64(v)) => v,
            Some(ParameterValue::Integer(v)) => v as f64,
            _ => return Err(format!("{}: a number is needed", parameter.name)),
        };
        let base = bases.entry(scope_name.clone()).or_insert_with(|| {
            let book = lock(&state.book);
            let set = match &scope {
                Scope::Team => book.team(),
                Scope::Robot(robot) => book.effective(robot),
            };
            serde_json::to_value(set).unwrap_or_default()
        });
        set_field(base, path, value)
            .ok_or_else(|| format!("{}: not a thresholds field", parameter.name))?;
        scopes.insert(scope_name, scope);
    }
    bases
        .into_iter()
        .map(|(name, json)| {
            let set = Thresholds::from_json(&json.to_string())
                .map_err(|e| format!("{name}.{}: {}", e.field(), e.reason()))?;
            Ok((scopes.remove(&name).unwrap_or(Scope::Team), set))
        })
        .collect()
}

/// A parameter's scope (its prefix, and whose set) and field path; only
/// the thresholds' own fields may be written.
fn parse_name<'a>(state: &AppState, name: &'a str) -> Result<(String, Scope, &'a str), String> {
    let (scope_name, scope, path) = if let Some(path) = name.strip_prefix("team.") {
        (TEAM.to_owned(), Scope::Team, path)
    } else if let Some(rest) = name.strip_prefix("robots.") {
        let (robot, path) = rest
            .split_once('.')
            .ok_or_else(|| format!("{name}: not a thresholds parameter"))?;
        if !lock(&state.robots).contains_key(robot) {
            return Err(format!("{name}: no robot '{robot}' has been heard of"));
        }
        (
            format!("{ROBOTS}.{robot}"),
            Scope::Robot(robot.to_owned()),
            path,
        )
    } else {
        return Err(format!("{name}: not a thresholds parameter"));
    };
    if !FIELDS.iter().any(|f| f.path == path) {
        return Err(format!("{name}: read-only or not a thresholds field"));
    }
    Ok((scope_name, scope, path))
}

/// Sets the number at a dotted `path`; `None` where there is no such field.
fn set_field(json: &mut serde_json::Value, path: &str, value: f64) -> Option<()> {
    let slot = path
        .split('.')
        .try_fold(json, |value, part| value.get_mut(part))?;
    *slot = serde_json::Value::from(value);
    Some(())
}

/// A robot's last answer, in words.
fn result_text(result: &RobotResult) -> String {
    match result {
        RobotResult::Applied { version } => format!("applied v{version}"),
        RobotResult::Pending { version } => format!("pending v{version}"),
        RobotResult::Rejected {
            version, reason, ..
        } => format!("rejected v{version}: {reason}"),
    }
}

/// A write's answer, in words: the version and what each robot did.
fn answer_text(scope: &Scope, version: u32, robots: &BTreeMap<String, RobotResult>) -> String {
    let whose = match scope {
        Scope::Team => "team".to_owned(),
        Scope::Robot(robot) => robot.clone(),
    };
    let answers: Vec<String> = robots
        .iter()
        .map(|(robot, result)| format!("{robot} {}", result_text(result)))
        .collect();
    if answers.is_empty() {
        format!("thresholds v{version} ({whose}): no robot to push to")
    } else {
        format!("thresholds v{version} ({whose}): {}", answers.join(", "))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_field_reads_and_writes_by_its_dotted_path() {
        let set = Thresholds::default();
        let mut json = serde_json::to_value(set).unwrap();
        let path = FIELDS[0].path;
        assert_eq!(field_value(&json, path), Some(f64::from(FIELDS[0].default)));
        set_field(&mut json, path, 1.25).unwrap();
        assert_eq!(field_value(&json, path), Some(1.25));
        assert!(set_field(&mut json, "observer.no_such_field", 1.0).is_none());
        let every = set_parameters(TEAM, &set);
        assert_eq!(every.len(), FIELDS.len() + 1, "each field and the version");
    }

    /// States sent out of `seconds` of a robot's at `hz`, stamps jittered
    /// by up to `jitter_us`.
    fn paced(hz: f64, seconds: f64, jitter_us: i64) -> usize {
        let mut next = None;
        let n = (hz * seconds) as i64;
        (0..n)
            .filter(|k| {
                let jitter = match k % 4 {
                    0 => jitter_us,
                    2 => -jitter_us,
                    _ => 0,
                };
                let t = 1_700_000_000_000_000 + (*k as f64 * 1e6 / hz) as i64 + jitter;
                StatePacing::due(&mut next, t)
            })
            .count()
    }

    #[test]
    fn wheel_state_is_paced_to_its_rate_in_the_robots_time() {
        let want = (DEFAULT_STATE_HZ * 10.0) as usize;
        // 50 Hz with stamps a few hundred microseconds off: every other one,
        // not every third.
        assert!(paced(50.0, 10.0, 400).abs_diff(want) <= 1);
        assert!(paced(1000.0, 10.0, 0).abs_diff(want) <= 1);
        // Slower than the pace: every state.
        assert_eq!(paced(10.0, 10.0, 0), 100);
        // After a gap, and after the clock stepped back, the next is due.
        let mut next = None;
        assert!(StatePacing::due(&mut next, 10_000_000));
        assert!(!StatePacing::due(&mut next, 10_010_000));
        assert!(StatePacing::due(&mut next, 50_000_000));
        assert!(StatePacing::due(&mut next, 1_000_000));
    }

    #[test]
    fn answers_name_each_robot() {
        let robots = BTreeMap::from([
            ("r1".to_owned(), RobotResult::Applied { version: 4 }),
            ("r2".to_owned(), RobotResult::Pending { version: 4 }),
        ]);
        assert_eq!(
            answer_text(&Scope::Team, 4, &robots),
            "thresholds v4 (team): r1 applied v4, r2 pending v4"
        );
    }
}
