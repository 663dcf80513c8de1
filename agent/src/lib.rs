//! datcos-agent: the on-robot runtime, as a library the binary and the tests
//! share.
//!
//! Layout:
//! - [`candump`]: can-utils `candump -l` logs, read and written.
//! - [`can_robot`]: a real robot's nodes on a `SocketCAN` interface.
//! - [`can_link`]: the node side of the CAN link and a simulated 1 Mbit/s bus.
//! - [`event_log`]: the bounded store-and-forward buffer of events, by `seq`.
//! - [`eval_cmd`]: `datcos-agent eval`, the simulator's sweep.
//! - [`load`]: `datcos-agent load`, many virtual robots' traffic for sizing a coach.
//! - [`main_computer`]: the main computer's loop share: motion, references, thresholds transfers.
//! - [`main_side`]: the main computer's end of the CAN link.
//! - [`motion`]: robot-level kinematics, odometry and reactions to global events.
//! - [`plot`]: paper-style SVG plots of a simulated run.
//! - [`replay`]: candump logs replayed at their pace or as fast as possible.
//! - [`replay_robot`]: a robot replayed from a candump log through the main computer's code.
//! - [`report`]: ticks into the robot's messages: decimated state, events with `seq`, snapshots.
//! - [`rt_loop`]: the 1 kHz loop thread, its bounded hand-off and its timing.
//! - [`runtime`]: the loop and the network side around it: boot, pump, events, queryables, shutdown.
//! - [`settings`]: defaults < TOML < environment < flags, validated once.
//! - [`sim_robot`]: a simulated robot through the same node, bus and main-side code.
//! - [`socketcan_io`]: real nodes on a Linux CAN interface.
//! - [`thresholds_store`]: the last applied thresholds on disk, replaced atomically.
//! - [`tick`]: one millisecond of the robot, handed from the loop to the network side.
//! - [`zenoh_io`]: session configuration, the contract's keys, the robot's publishers.
//!
//! ```
//! use datcos_agent::candump::parse_line;
//!
//! let record = parse_line("(1767225600.005135) vcan0 041#0000FDFF04000000").unwrap().unwrap();
//! assert_eq!(record.frame.id(), 0x041);
//! ```

pub mod can_link;
pub mod can_robot;
pub mod candump;
pub mod eval_cmd;
pub mod event_log;
pub mod load;
pub mod main_computer;
pub mod main_side;
pub mod motion;
pub mod plot;
pub mod replay;
pub mod replay_robot;
pub mod report;
pub mod rt_loop;
pub mod runtime;
pub mod settings;
pub mod sim_robot;
pub mod socketcan_io;
pub mod thresholds_store;
pub mod tick;
pub mod zenoh_io;
