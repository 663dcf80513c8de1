//! datcos-agent's integration tests, one binary: the command line as a user
//! runs it, and the runtime against real Zenoh sessions on loopback.

#![allow(clippy::unwrap_used)]

mod cli;
mod zenoh_robot;
