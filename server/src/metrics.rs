//! `GET /metrics`: the server's counters and gauges in the Prometheus text
//! format (messages, bytes and decode errors by robot and key, recording
//! and its stalls, drops by stage, recovered events, live clients, robots
//! online, active alerts by kind). `deploy/grafana/` charts them.

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use datcos_core::telemetry::keys::MessageKind;

use crate::recorder::RecorderStatus;
use crate::state::{AppState, KeyCounters, Traffic, lock};

/// The handler.
pub async fn metrics(State(state): State<Arc<AppState>>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        render(&state),
    )
}

/// Renders every counter and gauge in the Prometheus text format.
pub fn render(state: &AppState) -> String {
    let mut out = String::new();
    write_traffic(&mut out, state);
    // One reading for the counters and the gauge of the recording.
    let status = lock(&state.recorder_status).clone();
    write_pipeline(&mut out, state, &status);
    write_gauges(&mut out, state, &status);
    out
}

/// What arrived: messages and bytes by robot and key, decode errors by key.
fn write_traffic(out: &mut String, state: &AppState) {
    let traffic = traffic_by_robot(state);
    counter(
        out,
        "datcos_messages_received_total",
        "Messages received by robot and key.",
        &by_robot_and_key(&traffic, |v| v.0),
    );
    counter(
        out,
        "datcos_bytes_received_total",
        "Payload bytes received by robot and key.",
        &by_robot_and_key(&traffic, |v| v.1),
    );
    counter(
        out,
        "datcos_decode_errors_total",
        "Messages that did not decode, by key.",
        &by_key(state, |k| k.decode_errors.load(Ordering::Relaxed)),
    );
}

/// What became of it: recorded, dropped by stage, recovered, lost live.
fn write_pipeline(out: &mut String, state: &AppState, status: &RecorderStatus) {
    let c = &state.counters;
    counter(
        out,
        "datcos_recorded_messages_total",
        "Messages written to MCAP.",
        &[(String::new(), status.messages)],
    );
    counter(
        out,
        "datcos_record_errors_total",
        "Failed MCAP writes.",
        &[(String::new(), status.errors)],
    );
    counter(
        out,
        "datcos_dropped_total",
        "Messages dropped by stage.",
        &[
            (
                "{stage=\"ingest\"}".to_owned(),
                c.ingest_dropped.load(Ordering::Relaxed),
            ),
            (
                "{stage=\"record\"}".to_owned(),
                c.record_dropped.load(Ordering::Relaxed),
            ),
        ],
    );
    counter(
        out,
        "datcos_recording_lost_total",
        "Messages dropped from the full backlog of a stalled recording.",
        &[(String::new(), status.lost)],
    );
    counter(
        out,
        "datcos_events_recovered_total",
        "Event seqs recovered from agents' buffers.",
        &[(String::new(), c.events_recovered.load(Ordering::Relaxed))],
    );
    counter(
        out,
        "datcos_live_dropped_total",
        "Live-stream messages slow clients lost.",
        &[(String::new(), state.live.dropped())],
    );
}

/// The recording's size and stall, live clients, robots online and the
/// alerts that hold.
fn write_gauges(out: &mut String, state: &AppState, status: &RecorderStatus) {
    let gauges = [
        (
            "datcos_recording_bytes",
            "Size of the current recording.",
            status.current_bytes,
        ),
        (
            "datcos_recording_stalled",
            "1 while recording is stalled (a write failed), else 0.",
            u64::from(status.stalled.is_some()),
        ),
        (
            "datcos_recording_waiting_messages",
            "Messages held in memory until a file takes them.",
            status.waiting,
        ),
        (
            "datcos_live_clients",
            "Live-stream clients connected.",
            state.live.clients(),
        ),
        (
            "datcos_robots_online",
            "Robots whose liveliness token is present.",
            state.online_robots().len() as u64,
        ),
        (
            "datcos_zenoh_declared_keys",
            "Keys declared to Zenoh, routed by id rather than by name.",
            state.counters.keys_declared.load(Ordering::Relaxed),
        ),
    ];
    for (name, help, value) in gauges {
        let _ = writeln!(
            out,
            "# HELP {name} {help}\n# TYPE {name} gauge\n{name} {value}"
        );
    }
    write_alerts(out, state);
}

/// Alerts that hold now, by kind; every kind is listed, 0 where none holds,
/// so a chart of each has a line from the start.
fn write_alerts(out: &mut String, state: &AppState) {
    let active = lock(&state.alerts).active();
    let name = "datcos_alerts_active";
    let _ = writeln!(
        out,
        "# HELP {name} Alerts that hold now, by kind.\n# TYPE {name} gauge"
    );
    for kind in crate::alerts::KINDS {
        let count = active.iter().filter(|a| a.kind == kind).count();
        let _ = writeln!(out, "{name}{{kind=\"{kind}\"}} {count}");
    }
}

/// One counter: its help, its type and a line per labelled sample.
fn counter(out: &mut String, name: &str, help: &str, samples: &[(String, u64)]) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} counter");
    for (labels, value) in samples {
        let _ = writeln!(out, "{name}{labels} {value}");
    }
}

/// Traffic by robot and message kind, taken in one hold of the lock.
fn traffic_by_robot(state: &AppState) -> Vec<((String, MessageKind), Traffic)> {
    lock(&state.counters.by_robot)
        .iter()
        .flat_map(|(robot, kinds)| kinds.iter().map(|(k, v)| ((robot.clone(), *k), *v)))
        .collect()
}

fn by_robot_and_key(
    traffic: &[((String, MessageKind), Traffic)],
    pick: fn(&Traffic) -> u64,
) -> Vec<(String, u64)> {
    traffic
        .iter()
        .map(|((robot, key), v)| (format!("{{robot=\"{robot}\",key=\"{key}\"}}"), pick(v)))
        .collect()
}

fn by_key(state: &AppState, pick: fn(&KeyCounters) -> u64) -> Vec<(String, u64)> {
    state
        .counters
        .keys
        .iter()
        .map(|(k, v)| (format!("{{key=\"{k}\"}}"), pick(v)))
        .collect()
}
