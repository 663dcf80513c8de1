//! `GET /metrics`: the server's counters and gauges in the Prometheus text
//! format (messages, bytes and decode errors by robot and key, recording,
//! drops by stage, recovered events, live clients, robots online).

use std::fmt::Write as _;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use axum::extract::State;
use axum::http::header;
use axum::response::IntoResponse;
use datcos_core::telemetry::keys::MessageKind;

use crate::state::{AppState, lock};

/// The handler.
pub async fn metrics(State(state): State<Arc<AppState>>) -> impl IntoResponse {
    (
        [(header::CONTENT_TYPE, "text/plain; version=0.0.4")],
        render(&state),
    )
}

/// Renders every counter and gauge in the Prometheus text format.
pub fn render(state: &AppState) -> String {
    let c = &state.counters;
    let mut out = String::new();
    let mut line = |name: &str, help: &str, samples: &[(String, u64)]| {
        let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} counter");
        for (labels, value) in samples {
            let _ = writeln!(out, "{name}{labels} {value}");
        }
    };
    let per_key = |f: fn(&crate::state::KeyCounters) -> u64| {
        c.keys
            .iter()
            .map(|(k, v)| (format!("{{key=\"{k}\"}}"), f(v)))
            .collect::<Vec<_>>()
    };
    let by_robot: Vec<((String, MessageKind), crate::state::Traffic)> = lock(&c.by_robot)
        .iter()
        .flat_map(|(robot, kinds)| kinds.iter().map(|(k, v)| ((robot.clone(), *k), *v)))
        .collect();
    let labelled = |pick: fn(&crate::state::Traffic) -> u64| {
        by_robot
            .iter()
            .map(|((robot, key), v)| (format!("{{robot=\"{robot}\",key=\"{key}\"}}"), pick(v)))
            .collect::<Vec<_>>()
    };
    line(
        "datcos_messages_received_total",
        "Messages received by robot and key.",
        &labelled(|v| v.0),
    );
    line(
        "datcos_bytes_received_total",
        "Payload bytes received by robot and key.",
        &labelled(|v| v.1),
    );
    line(
        "datcos_decode_errors_total",
        "Messages that did not decode, by key.",
        &per_key(|k| k.decode_errors.load(Ordering::Relaxed)),
    );
    let status = lock(&state.recorder_status).clone();
    line(
        "datcos_recorded_messages_total",
        "Messages written to MCAP.",
        &[(String::new(), status.messages)],
    );
    line(
        "datcos_record_errors_total",
        "Failed MCAP writes.",
        &[(String::new(), status.errors)],
    );
    line(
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
    line(
        "datcos_events_recovered_total",
        "Event seqs recovered from agents' buffers.",
        &[(String::new(), c.events_recovered.load(Ordering::Relaxed))],
    );
    line(
        "datcos_live_dropped_total",
        "Live-stream messages slow clients lost.",
        &[(String::new(), state.live.dropped())],
    );
    let _ = writeln!(
        out,
        "# HELP datcos_recording_bytes Size of the current recording.\n# TYPE datcos_recording_bytes gauge\ndatcos_recording_bytes {}",
        status.current_bytes
    );
    let _ = writeln!(
        out,
        "# HELP datcos_live_clients Live-stream clients connected.\n# TYPE datcos_live_clients gauge\ndatcos_live_clients {}",
        state.live.clients()
    );
    let online = state.online_robots().len();
    let _ = writeln!(
        out,
        "# HELP datcos_robots_online Robots whose liveliness token is present.\n# TYPE datcos_robots_online gauge\ndatcos_robots_online {online}"
    );
    out
}
