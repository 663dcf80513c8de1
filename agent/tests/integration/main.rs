//! datcos-agent's integration tests, one binary: the command line as a user
//! runs it, the runtime against real Zenoh sessions on loopback, and the
//! 1 kHz path's allocations.

#![allow(clippy::unwrap_used)]

mod allocations;
mod candump_fixture;
mod cli;
mod zenoh_robot;
