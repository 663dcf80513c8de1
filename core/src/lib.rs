//! datcos-core: the DATCOS axis-control algorithms and wire formats.
pub mod baseline;
pub mod config;
pub mod events;
pub mod observer;
pub mod optimal_slip;
pub mod pipeline;
pub mod signal;
pub mod telemetry;
pub mod thresholds;
pub mod traction;
