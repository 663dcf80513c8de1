//! datcos-agent: the on-robot runtime, as a library the binary and the tests
//! share.
//!
//! Layout:
//! - [`candump`]: can-utils `candump -l` logs, read and written.
//! - [`can_link`]: the node side of the CAN link and a simulated 1 Mbit/s bus.
//! - [`eval_cmd`]: `datcos-agent eval`, the simulator's sweep.
//! - [`main_computer`]: the main computer's loop share: motion, references, thresholds transfers.
//! - [`main_side`]: the main computer's end of the CAN link.
//! - [`motion`]: robot-level kinematics, odometry and reactions to global events.
//! - [`plot`]: paper-style SVG plots of a simulated run.
//! - [`replay`]: candump logs replayed at their pace or as fast as possible.
//! - [`report`]: ticks into the robot's messages: decimated state, events with `seq`, snapshots.
//! - [`rt_loop`]: the 1 kHz loop thread, its bounded hand-off and its timing.
//! - [`sim_robot`]: a simulated robot through the same node, bus and main-side code.
//! - [`socketcan_io`]: real nodes on a Linux CAN interface.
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
pub mod candump;
pub mod eval_cmd;
pub mod main_computer;
pub mod main_side;
pub mod motion;
pub mod plot;
pub mod replay;
pub mod report;
pub mod rt_loop;
pub mod sim_robot;
pub mod socketcan_io;
pub mod tick;
pub mod zenoh_io;
