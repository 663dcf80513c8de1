//! The `OpenAPI` 3.1 document of the HTTP API (`/api/v1/openapi.json`),
//! generated from the code: every body's JSON Schema comes from the Rust
//! type the handler reads or writes (schemars), and the operations from the
//! table below, which the tests hold against the router.

use datcos_core::events::EventKind;
use datcos_core::telemetry::{EventMsg, SnapshotMsg};
use datcos_core::thresholds::Thresholds;
use schemars::generate::{SchemaGenerator, SchemaSettings};
use schemars::{JsonSchema, Schema};
use serde_json::{Value, json};

use crate::api::{
    ErrorBody, NewRecording, PutAnswer, RobotThresholds, RobotThresholdsView, RobotView, TeamView,
    ThresholdFields,
};
use crate::recorder::RecordingInfo;

/// One operation.
struct Operation {
    method: &'static str,
    path: &'static str,
    summary: &'static str,
    /// Needs the bearer token.
    write: bool,
    body: Option<Schema>,
    /// The 2xx answer: status, media type, schema.
    answer: (u16, &'static str, Option<Schema>),
    parameters: Value,
}

fn json_answer(schema: Schema) -> (u16, &'static str, Option<Schema>) {
    (200, "application/json", Some(schema))
}

fn robot_parameter() -> Value {
    json!([{ "name": "robot", "in": "path", "required": true, "schema": { "type": "string" } }])
}

// One table, read as a table.
#[allow(clippy::too_many_lines)]
fn operations(g: &mut SchemaGenerator) -> Vec<Operation> {
    vec![
        Operation {
            method: "get",
            path: "/",
            summary: "The dashboard",
            write: false,
            body: None,
            answer: (200, "text/html", None),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/healthz",
            summary: "Liveness",
            write: false,
            body: None,
            answer: (200, "text/plain", None),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/metrics",
            summary: "Prometheus text (datcos_* names)",
            write: false,
            body: None,
            answer: (200, "text/plain", None),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/openapi.json",
            summary: "This document",
            write: false,
            body: None,
            answer: (200, "application/json", None),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/team",
            summary: "Team traction health, robots online and offline, alerts",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<TeamView>()),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/robots/{robot}",
            summary: "One robot: wheels, health, last events, alerts",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<RobotView>()),
            parameters: robot_parameter(),
        },
        Operation {
            method: "get",
            path: "/api/v1/robots/{robot}/events",
            summary: "A robot's kept events",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<Vec<EventMsg>>()),
            parameters: {
                let kind = g.subschema_for::<EventKind>().to_value();
                json!([
                    { "name": "robot", "in": "path", "required": true, "schema": { "type": "string" } },
                    { "name": "since_seq", "in": "query", "schema": { "type": "integer", "minimum": 0 } },
                    { "name": "kind", "in": "query", "schema": kind },
                    { "name": "limit", "in": "query", "schema": { "type": "integer", "minimum": 1, "maximum": 5000 } }
                ])
            },
        },
        Operation {
            method: "get",
            path: "/api/v1/robots/{robot}/snapshots/{seq}",
            summary: "The kept snapshots of a robot's event, a wheel each",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<Vec<SnapshotMsg>>()),
            parameters: json!([
                { "name": "robot", "in": "path", "required": true, "schema": { "type": "string" } },
                { "name": "seq", "in": "path", "required": true, "schema": { "type": "integer", "minimum": 0 } }
            ]),
        },
        Operation {
            method: "get",
            path: "/api/v1/thresholds",
            summary: "Team defaults",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<Thresholds>()),
            parameters: json!([]),
        },
        Operation {
            method: "put",
            path: "/api/v1/thresholds",
            summary: "Set team defaults; pushed to every robot without its own set",
            write: true,
            body: Some(g.subschema_for::<Thresholds>()),
            answer: json_answer(g.subschema_for::<PutAnswer>()),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/thresholds/fields",
            summary: "Every field's range and meaning, and the order between fields",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<ThresholdFields>()),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/robots/{robot}/thresholds",
            summary: "Effective thresholds and the robot's answer",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<RobotThresholdsView>()),
            parameters: robot_parameter(),
        },
        Operation {
            method: "put",
            path: "/api/v1/robots/{robot}/thresholds",
            summary: "Set a robot's own thresholds; pushed to it",
            write: true,
            body: Some(g.subschema_for::<RobotThresholds>()),
            answer: json_answer(g.subschema_for::<PutAnswer>()),
            parameters: robot_parameter(),
        },
        Operation {
            method: "get",
            path: "/api/v1/recordings",
            summary: "MCAP files with size, span and message count",
            write: false,
            body: None,
            answer: json_answer(g.subschema_for::<Vec<RecordingInfo>>()),
            parameters: json!([]),
        },
        Operation {
            method: "post",
            path: "/api/v1/recordings",
            summary: "Close the current file and start a new one",
            write: true,
            body: Some(g.subschema_for::<NewRecording>()),
            answer: (201, "application/json", None),
            parameters: json!([]),
        },
        Operation {
            method: "get",
            path: "/api/v1/recordings/{name}",
            summary: "Download a recording",
            write: false,
            body: None,
            answer: (200, "application/octet-stream", None),
            parameters: json!([{ "name": "name", "in": "path", "required": true, "schema": { "type": "string", "pattern": "^[A-Za-z0-9_.-]+\\.mcap$" } }]),
        },
        Operation {
            method: "post",
            path: "/api/v1/recordings/{name}/review",
            summary: "The review of a recording; a thresholds set in the body adds the what-if comparison",
            write: false,
            body: Some(g.subschema_for::<Thresholds>()),
            answer: json_answer(g.subschema_for::<crate::review::ReviewSummary>()),
            parameters: json!([{ "name": "name", "in": "path", "required": true, "schema": { "type": "string", "pattern": "^[A-Za-z0-9_.-]+\\.mcap$" } }]),
        },
        Operation {
            method: "get",
            path: "/api/v1/live",
            summary: "WebSocket: one JSON object per frame ({type, robot, data})",
            write: false,
            body: None,
            answer: (101, "application/json", None),
            parameters: json!([
                { "name": "types", "in": "query", "schema": { "type": "string" }, "description": "comma list of state, event, snapshot, health, pose, presence, alert" },
                { "name": "robots", "in": "query", "schema": { "type": "string" } },
                { "name": "state_hz", "in": "query", "schema": { "type": "number", "exclusiveMinimum": 0, "maximum": 1000 } }
            ]),
        },
    ]
}

/// The `(method, path)` of every documented operation.
pub fn operation_list() -> Vec<(&'static str, &'static str)> {
    let mut g = generator();
    operations(&mut g)
        .iter()
        .map(|o| (o.method, o.path))
        .collect()
}

fn generator() -> SchemaGenerator {
    let mut settings = SchemaSettings::draft2020_12();
    settings.definitions_path = "/components/schemas".into();
    settings.meta_schema = None;
    settings.into_generator()
}

fn error_schema(g: &mut SchemaGenerator) -> Value {
    <ErrorBody<'_> as JsonSchema>::json_schema(g).to_value()
}

/// The document.
pub fn document() -> Value {
    let mut g = generator();
    let error = error_schema(&mut g);
    let mut paths = serde_json::Map::new();
    for op in operations(&mut g) {
        let (status, media, schema) = op.answer;
        let content = schema.map_or(
            json!({ media: {} }),
            |s| json!({ media: { "schema": s.to_value() } }),
        );
        let mut responses = json!({
            status.to_string(): { "description": "done", "content": content },
            "4XX": { "description": "the request is wrong: the field at fault is named", "content": { "application/json": { "schema": error } } },
        });
        if op.write {
            responses["401"] = json!({ "description": "no valid bearer token", "content": { "application/json": { "schema": error } } });
        }
        let mut operation =
            json!({ "summary": op.summary, "parameters": op.parameters, "responses": responses });
        if let Some(body) = op.body {
            operation["requestBody"] = json!({ "required": true, "content": { "application/json": { "schema": body.to_value() } } });
        }
        if op.write {
            operation["security"] = json!([{ "bearer": [] }]);
        }
        let entry = paths.entry(op.path).or_insert_with(|| json!({}));
        entry[op.method] = operation;
    }
    json!({
        "openapi": "3.1.0",
        "info": {
            "title": "datcos-server",
            "version": env!("CARGO_PKG_VERSION"),
            "description": "Team traction health, thresholds and recordings of a DATCOS robot team."
        },
        "paths": paths,
        "components": {
            "schemas": g.take_definitions(true),
            "securitySchemes": { "bearer": { "type": "http", "scheme": "bearer" } }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_document_resolves_every_reference_it_makes() {
        let doc = document();
        assert_eq!(doc["openapi"], "3.1.0");
        let text = doc.to_string();
        let schemas = doc["components"]["schemas"]
            .as_object()
            .cloned()
            .unwrap_or_default();
        for (i, _) in text.match_indices("#/components/schemas/") {
            let rest = &text[i + "#/components/schemas/".len()..];
            let name: String = rest.chars().take_while(|c| *c != '"').collect();
            assert!(schemas.contains_key(&name), "dangling reference to {name}");
        }
        assert!(schemas.contains_key("Thresholds"));
        assert_eq!(
            doc["paths"]["/api/v1/thresholds"]["put"]["security"][0]["bearer"],
            json!([])
        );
    }
}
