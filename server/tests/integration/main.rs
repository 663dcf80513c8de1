//! datcos-server's integration tests, one binary: the server with real
//! simulated agents over Zenoh on loopback, its REST API over real HTTP on
//! port 0, and its recordings read back with the `mcap` crate.

#![allow(clippy::unwrap_used)]

mod grafana;
mod process;
mod review;
mod server_loop;
