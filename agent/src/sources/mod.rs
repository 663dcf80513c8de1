//! Where the robot's samples come from: the simulator, real nodes on
//! `SocketCAN`, or a candump log, each through the same node code
//! (`datcos_core::can::node_link`), bus (`datcos_sim::can_bus`) and
//! main-side code.
//!
//! - [`sim_robot`]: a simulated robot through the same node, bus and main-side code.
//! - [`sim_controller_robot`]: a simulated robot on VESCs or `ODrive`s, the pipelines on the main computer.
//! - [`can_robot`]: a real robot's nodes on a `SocketCAN` interface.
//! - [`controller_can_robot`]: a real robot's VESCs or `ODrive`s on a `SocketCAN` interface.
//! - [`socketcan_io`]: real nodes on a Linux CAN interface.
//! - [`candump`]: can-utils `candump -l` logs, read and written.
//! - [`replay`]: candump logs replayed at their pace or as fast as possible.
//! - [`replay_robot`]: a robot replayed from a candump log through the main computer's code.

pub mod can_robot;
pub mod candump;
pub mod controller_can_robot;
pub mod replay;
pub mod replay_robot;
pub mod sim_controller_robot;
pub mod sim_robot;
pub mod socketcan_io;
