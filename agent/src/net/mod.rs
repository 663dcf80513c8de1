//! The robot's network side: the runtime around the loop, the messages
//! made of its ticks, the events kept for the coach, the Zenoh publishers
//! and the thresholds kept on disk.
//!
//! - [`runtime`]: the loop and the network side around it: boot, pump, events, queryables, shutdown.
//! - [`report`]: ticks into the robot's messages: decimated state, events with `seq`, snapshots.
//! - [`event_log`]: the bounded store-and-forward buffer of events, by `seq`.
//! - [`zenoh_io`]: the robot's publishers on the contract's keys.
//! - [`thresholds_store`]: the last applied thresholds on disk, replaced atomically.

pub mod event_log;
pub mod report;
pub mod runtime;
pub mod thresholds_store;
pub mod zenoh_io;
