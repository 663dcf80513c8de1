//! datcos-core: the DATCOS axis-control algorithms and wire formats.
pub mod events;
pub mod observer;
pub mod signal;
pub mod telemetry;
pub mod thresholds;
