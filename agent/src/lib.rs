//! datcos-agent: the on-robot runtime, as a library the binary and the tests
//! share.
//!
//! Layout, in the order the data flows:
//! - [`sources`]: where samples come from: the simulator, `SocketCAN`, a candump log.
//! - [`realtime`]: the 1 kHz thread and the main computer's share of each tick.
//! - [`net`]: the network side: runtime, messages, kept events, Zenoh, thresholds on disk.
//! - [`settings`]: defaults < TOML < environment < flags, validated once.
//! - [`load`]: `datcos-agent load`, many virtual robots' traffic for sizing a coach.
//!
//! ```
//! use datcos_agent::sources::candump::parse_line;
//!
//! let record = parse_line("(1767225600.005135) vcan0 041#0000FDFF04000000").unwrap().unwrap();
//! assert_eq!(record.frame.id(), 0x041);
//! ```

pub mod load;
pub mod net;
pub mod realtime;
pub mod settings;
pub mod sources;
