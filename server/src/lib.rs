//! datcos-server: the coach side, as a library the binary and the tests
//! share.
//!
//! Layout:
//! - [`alerts`]: robots crossing the coach's limits, raised and cleared once.
//! - [`settings`]: defaults < TOML < environment < flags.
//! - [`recover`]: a readable file from one a crash cut short.
//! - [`serve`]: one run: session, ingest, recorder, HTTP, shutdown.
//! - [`ingest`]: Zenoh router or client, subscriptions, presence, decoding, seq recovery, thresholds push.
//! - [`health`]: team traction health and its score.
//! - [`live`]: the WebSocket live stream with per-client filters and downsampling.
//! - [`foxglove_live`]: the Foxglove WebSocket endpoint: channels, thresholds as parameters, alerts as statuses.
//! - [`recorder`]: MCAP recording with schemas, flushes, rotation.
//! - [`thresholds_book`]: team and per-robot thresholds, persisted, with each robot's answer.
//! - [`state`]: what the tasks share, and the counters.
//! - [`api`]: the REST API.
//! - [`metrics`]: `/metrics`, the counters in the Prometheus text format.
//! - [`openapi`]: the `OpenAPI` 3.1 document, generated from the handlers' types.
//! - [`demo`]: simulated robots beside the server.
//!
//! ```
//! use datcos_server::recorder::is_recording_name;
//!
//! assert!(is_recording_name("datcos-t-20261213T120000Z.mcap"));
//! assert!(!is_recording_name("../secret.mcap"));
//! ```

pub mod alerts;
pub mod api;
pub mod dashboard;
pub mod declared_keys;
#[cfg(feature = "demo")]
pub mod demo;
pub mod foxglove_live;
pub mod health;
pub mod ingest;
pub mod live;
pub mod match_series;
pub mod metrics;
pub mod openapi;
pub mod recorded_seqs;
pub mod recorder;
pub mod recover;
pub mod review;
pub mod serve;
pub mod settings;
pub mod state;
pub mod thresholds_book;
