//! The JSON messages of the DATCOS contract (wheel state, event, snapshot,
//! health, external pose, teleop command, the `config` queryable's reply), their JSON
//! Schemas, and one decoder that names the field at fault.
//!
//! Every message carries `"v": 1`. Readers accept fields they do not know,
//! since the contract may be extended; they refuse any other `v`. The keys
//! they travel on are in [`keys`].

pub mod keys;

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::events::{Action, EventKind, Level, Phase};
use crate::observer::WheelState;
use crate::thresholds::Thresholds;
use keys::MessageKind;

pub use crate::schema_version::SchemaVersion;

/// Decimated state of one wheel (key `.../wheel/<wheel>/state`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WheelStateMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Team name.
    pub team: String,
    /// Robot name.
    pub robot: String,
    /// Wheel name (`left`, `right`, or as the robot's config names it).
    pub wheel: String,
    /// Per-wheel message counter.
    pub seq: u64,
    /// Sample time, microseconds since the Unix epoch.
    pub t_unix_us: i64,
    /// Filtered motor current in A.
    pub current_a: f32,
    /// Filtered wheel surface speed in m/s.
    pub speed_mps: f32,
    /// Speed reference in m/s as commanded by motion control.
    pub ref_mps: f32,
    /// Observer state.
    pub state: WheelState,
    /// Friction index (the paper's DATCOSTCS), 0 full adherence to 1 no traction.
    pub tcs_index: f32,
    /// Slip ratio where a ground-speed source exists.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip_ratio: Option<f32>,
    /// Estimated contact friction coefficient.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu_est: Option<f32>,
    /// Estimated optimal slip ratio.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimal_slip: Option<f32>,
    /// Estimated contact force in N.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_force_n: Option<f32>,
    /// Active acceleration limit in m/s^2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_limit_mps2: Option<f32>,
    /// Identified friction gradient dmu/dlambda (its sign: below or past the
    /// curve's peak), where a ground-speed source exists.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu_gradient: Option<f32>,
}

/// A friction event (key `.../event`), sent reliably, `seq` without gaps per robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EventMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Team name.
    pub team: String,
    /// Robot name.
    pub robot: String,
    /// Wheel name, or `both`.
    pub wheel: String,
    /// Per-robot event counter, without gaps.
    pub seq: u64,
    /// Event time, microseconds since the Unix epoch.
    pub t_unix_us: i64,
    /// What happened.
    pub kind: EventKind,
    /// Whether it starts or ends.
    pub phase: Phase,
    /// Handled at the wheel (`local`) or the robot (`global`).
    pub level: Level,
    /// What the control did about it.
    pub action: Action,
    /// 0 (negligible) to 1 (worst).
    pub severity: f32,
    /// At `end`: how long the event lasted, in ms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_ms: Option<f32>,
    /// When the agent that counts `seq` started, microseconds since the Unix
    /// epoch: `seq` starts again at 1 with each start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub boot_unix_us: Option<i64>,
}

/// The raw 1 kHz signals around an event (key `.../snapshot`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SnapshotMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Team name.
    pub team: String,
    /// Robot name.
    pub robot: String,
    /// Wheel name.
    pub wheel: String,
    /// `seq` of the event this window surrounds.
    pub event_seq: u64,
    /// Time of the first sample, microseconds since the Unix epoch.
    pub t0_unix_us: i64,
    /// Sample period in microseconds.
    pub dt_us: u32,
    /// Motor current per sample, A.
    pub current_a: Vec<f32>,
    /// Wheel speed per sample, m/s.
    pub speed_mps: Vec<f32>,
    /// Speed reference per sample, m/s.
    pub ref_mps: Vec<f32>,
    /// Observer state per sample.
    pub state: Vec<WheelState>,
}

/// Robot summary (key `.../health`, 1 Hz).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct HealthMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Team name.
    pub team: String,
    /// Robot name.
    pub robot: String,
    /// Time of the summary, microseconds since the Unix epoch.
    pub t_unix_us: i64,
    /// Measured control loop rate in Hz.
    pub loop_hz: f32,
    /// 99th percentile of the loop period's deviation, microseconds.
    pub loop_jitter_p99_us: f32,
    /// Event starts per kind since the agent started.
    pub events_by_kind: BTreeMap<EventKind, u64>,
    /// Payload bytes published since the agent started.
    pub bytes_sent: u64,
    /// Samples the loop could not hand to the network side.
    pub dropped_samples: u64,
    /// Version of the thresholds in force.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thresholds_version: Option<u32>,
    /// When the agent started, microseconds since the Unix epoch.
    #[serde(default)]
    pub boot_unix_us: i64,
    /// Median of the loop period's deviation, microseconds.
    #[serde(default)]
    pub loop_jitter_p50_us: f32,
    /// Largest deviation of the loop period, microseconds.
    #[serde(default)]
    pub loop_jitter_max_us: f32,
    /// Last event `seq` issued (0 before the first).
    #[serde(default)]
    pub last_event_seq: u64,
    /// Events below `reporting.min_event_severity`: counted, not sent.
    #[serde(default)]
    pub events_suppressed: u64,
    /// Events the agent keeps for the coach to recover.
    #[serde(default)]
    pub events_buffered: u64,
    /// Snapshots sent.
    #[serde(default)]
    pub snapshots_sent: u64,
    /// Snapshots over `reporting.snapshots_per_min`: counted, not sent.
    #[serde(default)]
    pub snapshots_dropped: u64,
    /// CAN frames received from the nodes.
    #[serde(default)]
    pub can_frames: u64,
    /// Node frames missing from their sequence counters.
    #[serde(default)]
    pub can_lost_frames: u64,
    /// Frames that did not decode or came from an unknown node.
    #[serde(default)]
    pub can_bad_frames: u64,
    /// Share of the CAN bus in use over the last period, 0 to 1, where known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub can_bus_load: Option<f32>,
    /// Whether odometry is degraded now (a wheel off the ground).
    #[serde(default)]
    pub odometry_degraded: bool,
    /// Distance driven while odometry was degraded, m.
    #[serde(default)]
    pub odometry_degraded_m: f32,
    /// What the robot does about its events: `none`, `backing_off`, `yielding`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reaction: Option<String>,
    /// Whether a teleop command drives the robot.
    #[serde(default)]
    pub teleop: bool,
    /// How the robot's traction control runs: `off`, `datcos`, `optimal_slip`, `both`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub traction_mode: Option<String>,
    /// Whether the optimal-slip loop holds the robot traction-limited now
    /// (low select limited a wheel within the last 100 ms).
    #[serde(default)]
    pub traction_limited: bool,
    /// What drives the wheels: `datcos` (DATCOS nodes), `vesc` or `odrive`
    /// (the pipelines then run on the main computer).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheel_controller: Option<String>,
    /// Wheels whose node or controller has been silent past its timeout:
    /// they are no longer commanded and the robot stands.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub silent_wheels: Vec<String>,
}

/// The robot's pose from an external tracker (key `.../pose`): a field
/// camera, or the simulator's tracker standing in for one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Team name.
    pub team: String,
    /// Robot name.
    pub robot: String,
    /// Time of the fix, microseconds since the Unix epoch.
    pub t_unix_us: i64,
    /// Field x, m.
    pub x_m: f64,
    /// Field y, m.
    pub y_m: f64,
    /// Heading, rad, counter-clockwise from the field's x axis.
    pub heading_rad: f64,
    /// What produced the fix (`sim_tracker`, a camera's name).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<String>,
}

/// Most a teleop command may hold without a new one, ms.
pub const MAX_TELEOP_HOLD_MS: u32 = 5000;

/// A motion command to the robot (key `.../cmd`, teleop). The robot follows
/// it for `hold_ms`, then goes back to its own command source.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CommandMsg {
    /// Message format version.
    pub v: SchemaVersion,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s, positive turning left.
    #[serde(default)]
    pub yaw_rate_rad_s: f64,
    /// How long the command holds, ms (at most 5000).
    #[serde(default = "default_hold_ms")]
    pub hold_ms: u32,
}

fn default_hold_ms() -> u32 {
    500
}

impl CommandMsg {
    /// Checks the command's values, naming the field at fault.
    pub fn validate(&self) -> Result<(), DecodeError> {
        let bad = |field: &str, reason: &str| DecodeError {
            field: field.to_owned(),
            reason: reason.to_owned(),
        };
        if !self.speed_mps.is_finite() || self.speed_mps.abs() > 10.0 {
            return Err(bad("speed_mps", "must be finite and within ±10 m/s"));
        }
        if !self.yaw_rate_rad_s.is_finite() || self.yaw_rate_rad_s.abs() > 50.0 {
            return Err(bad("yaw_rate_rad_s", "must be finite and within ±50 rad/s"));
        }
        if self.hold_ms > MAX_TELEOP_HOLD_MS {
            return Err(bad("hold_ms", "must be at most 5000 ms"));
        }
        Ok(())
    }
}

/// Whether a thresholds set was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ConfigResult {
    /// The set runs on every wheel.
    Applied,
    /// The set was refused; the previous one still runs.
    Rejected,
}

/// The agent's reply to a `config` query that carried a thresholds set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ConfigReply {
    /// Message format version.
    pub v: SchemaVersion,
    /// Applied or rejected.
    pub result: ConfigResult,
    /// Version of the set now running.
    pub version: u32,
    /// Why the set was refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The field at fault, where one is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<String>,
}

/// A JSON message could not be read; `field` is the JSON path at fault.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct DecodeError {
    /// JSON path of the offending value (`.` for the whole document).
    pub field: String,
    /// What serde found wrong.
    pub reason: String,
}

/// Decodes one JSON message, naming the field at fault on failure.
pub fn decode<T: DeserializeOwned>(json: &[u8]) -> Result<T, DecodeError> {
    // The plain decoder first: tracking the path costs on every message, and
    // only a refused one needs it, so it is decoded again to find the field.
    if let Ok(value) = serde_json::from_slice(json) {
        return Ok(value);
    }
    let mut deserializer = serde_json::Deserializer::from_slice(json);
    let value = serde_path_to_error::deserialize(&mut deserializer).map_err(|err| {
        let path = err.path().to_string();
        let reason = err.into_inner().to_string();
        let field = match named_field(&reason) {
            Some(name) if path == "." => name.to_owned(),
            Some(name) if path != name && !path.ends_with(&format!(".{name}")) => {
                format!("{path}.{name}")
            }
            // A path made of an empty key reads as nothing: the top.
            _ if path.is_empty() => ".".to_owned(),
            _ => path,
        };
        DecodeError { field, reason }
    })?;
    deserializer.end().map_err(|err| DecodeError {
        field: ".".to_owned(),
        reason: err.to_string(),
    })?;
    Ok(value)
}

/// serde names an unknown or missing field only in its message; pull it out
/// so the error points at the field rather than at its parent.
fn named_field(reason: &str) -> Option<&str> {
    reason
        .strip_prefix("unknown field `")
        .or_else(|| reason.strip_prefix("missing field `"))?
        .split('`')
        .next()
}

/// JSON Schemas of every message, by the schema name recorded channels use.
pub fn schemas() -> Vec<(&'static str, serde_json::Value)> {
    fn schema<T: JsonSchema>() -> serde_json::Value {
        schemars::schema_for!(T).to_value()
    }
    vec![
        (MessageKind::State.schema(), schema::<WheelStateMsg>()),
        (MessageKind::Event.schema(), schema::<EventMsg>()),
        (MessageKind::Snapshot.schema(), schema::<SnapshotMsg>()),
        (MessageKind::Health.schema(), schema::<HealthMsg>()),
        ("datcos.Thresholds", schema::<Thresholds>()),
        (MessageKind::Pose.schema(), schema::<PoseMsg>()),
        ("datcos.Command", schema::<CommandMsg>()),
        ("datcos.ConfigReply", schema::<ConfigReply>()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_key_is_blamed_on_its_object() {
        let err = decode::<CommandMsg>(br#"{"": 1}"#).expect_err("an empty key is unknown");
        assert_eq!(err.field, ".");
        assert!(err.reason.contains("unknown field"), "{err:?}");
    }

    fn event() -> EventMsg {
        EventMsg {
            v: SchemaVersion,
            team: "iseporto".into(),
            robot: "r1".into(),
            wheel: "left".into(),
            seq: 7,
            t_unix_us: 1_700_000_000_000_000,
            kind: EventKind::BrakingSlip,
            phase: Phase::Start,
            level: Level::Local,
            action: Action::ReduceReference,
            severity: 0.5,
            duration_ms: None,
            boot_unix_us: None,
        }
    }

    #[test]
    fn event_json_has_the_contract_fields() {
        let json = serde_json::to_value(event()).expect("serialises");
        assert_eq!(json["v"], 1);
        assert_eq!(json["kind"], "braking_slip");
        assert_eq!(json["phase"], "start");
        assert_eq!(json["level"], "local");
        assert_eq!(json["action"], "reduce_reference");
        assert_eq!(json["seq"], 7);
        assert!(json.get("duration_ms").is_none());
        let back: EventMsg = decode(json.to_string().as_bytes()).expect("decodes");
        assert_eq!(back, event());
    }

    #[test]
    fn readers_accept_extensions_but_not_other_versions() {
        let mut json = serde_json::to_value(event()).expect("serialises");
        json["extra"] = "from a newer agent".into();
        assert!(decode::<EventMsg>(json.to_string().as_bytes()).is_ok());
        json["v"] = 2.into();
        let err = decode::<EventMsg>(json.to_string().as_bytes()).expect_err("v2");
        assert_eq!(err.field, "v");
        assert!(
            err.reason.contains("unsupported message version 2"),
            "{err}"
        );
    }

    #[test]
    fn decode_errors_name_the_field() {
        let mut json = serde_json::to_value(event()).expect("serialises");
        json["kind"] = "skidding".into();
        let err = decode::<EventMsg>(json.to_string().as_bytes()).expect_err("kind");
        assert_eq!(err.field, "kind");
        json.as_object_mut().expect("object").remove("kind");
        let err = decode::<EventMsg>(json.to_string().as_bytes()).expect_err("missing");
        assert_eq!(err.field, "kind");
        let err = decode::<EventMsg>(b"{\"v\":1,").expect_err("truncated");
        assert!(err.reason.contains("EOF"), "{err}");
        assert!(decode::<EventMsg>(b"").is_err());
    }

    #[test]
    fn health_counts_events_by_kind_name() {
        let health = HealthMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r".into(),
            t_unix_us: 1,
            loop_hz: 1000.0,
            loop_jitter_p99_us: 12.0,
            events_by_kind: BTreeMap::from([(EventKind::WheelLifted, 2), (EventKind::Slip, 5)]),
            bytes_sent: 1000,
            dropped_samples: 0,
            thresholds_version: Some(3),
            ..HealthMsg::default()
        };
        let json = serde_json::to_value(&health).expect("serialises");
        assert_eq!(json["events_by_kind"]["wheel_lifted"], 2);
        assert_eq!(json["events_by_kind"]["slip"], 5);
        let back: HealthMsg = decode(json.to_string().as_bytes()).expect("decodes");
        assert_eq!(back, health);
    }

    #[test]
    fn teleop_commands_are_checked_field_by_field() {
        let ok: CommandMsg = decode(br#"{"v":1,"speed_mps":1.5}"#).expect("decodes");
        assert_eq!(ok.hold_ms, 500);
        assert!(ok.validate().is_ok());
        let err = decode::<CommandMsg>(br#"{"v":1,"speed_mps":1,"turbo":true}"#).expect_err("x");
        assert_eq!(err.field, "turbo");
        let fast: CommandMsg = decode(br#"{"v":1,"speed_mps":1e9}"#).expect("decodes");
        assert_eq!(fast.validate().expect_err("too fast").field, "speed_mps");
        let long: CommandMsg = decode(br#"{"v":1,"speed_mps":1,"hold_ms":60000}"#).expect("d");
        assert_eq!(long.validate().expect_err("too long").field, "hold_ms");
    }

    #[test]
    fn wheel_state_omits_unknown_estimates() {
        let state = WheelStateMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r".into(),
            wheel: "right".into(),
            seq: 1,
            t_unix_us: 2,
            current_a: 3.5,
            speed_mps: 1.25,
            ref_mps: 1.5,
            state: WheelState::Slipping,
            tcs_index: 0.75,
            slip_ratio: None,
            mu_est: Some(0.5),
            optimal_slip: None,
            contact_force_n: None,
            accel_limit_mps2: None,
            mu_gradient: None,
        };
        let json = serde_json::to_value(&state).expect("serialises");
        assert_eq!(json["state"], "slipping");
        assert!(json.get("slip_ratio").is_none());
        assert_eq!(json["mu_est"], 0.5);
    }

    #[test]
    fn schemas_describe_the_contract_fields() {
        let schemas = schemas();
        assert_eq!(schemas.len(), 8);
        let (_, event) = schemas
            .iter()
            .find(|(name, _)| *name == "datcos.Event")
            .expect("event");
        let required: Vec<&str> = event["required"]
            .as_array()
            .expect("required")
            .iter()
            .filter_map(|v| v.as_str())
            .collect();
        for field in [
            "v",
            "team",
            "robot",
            "wheel",
            "seq",
            "t_unix_us",
            "kind",
            "phase",
            "level",
            "action",
            "severity",
        ] {
            assert!(required.contains(&field), "{field} is required");
        }
        let (_, state) = schemas
            .iter()
            .find(|(name, _)| *name == "datcos.WheelState")
            .expect("state");
        let text = state.to_string();
        for name in ["adherence", "slipping", "accelerating", "braking", "steady"] {
            assert!(text.contains(name), "state enum lists {name}");
        }
        assert_eq!(state["properties"]["v"]["const"], 1);
    }
}
