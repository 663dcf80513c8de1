//! datcos-lab: the simulator's lab commands, kept out of the robot
//! runtime; `datcos-agent eval` and `datcos-agent plot` run them.
//!
//! - [`eval`]: the sweep on every core (built-ins over seeds and surfaces,
//!   or generated scenarios of a split), as tables or one JSON object.
//! - [`plot`]: paper-style SVG plots of a simulated run.

pub mod eval;
pub mod plot;
