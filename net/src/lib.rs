//! What both DATCOS binaries need at their edge, written once: the Zenoh
//! session configuration for every mode, the check of a team or robot
//! name, the wall clock of every `t_unix_us`, the save that replaces a
//! file in one rename, and the process set-up of both `main`s: logging,
//! signals and the layered settings.
//!
//! | module | job |
//! |---|---|
//! | [`session`] | a Zenoh configuration: peer, client or router; explicit endpoints; scouting; lease; compression; reconnect; a base file for TLS |
//! | [`names`] | a name that is one key chunk and reads well in a file name |
//! | [`clock`] | the wall clock in µs and ns since the Unix epoch |
//! | [`files`] | write to a side file, sync, rename over the old one |
//! | [`process`] | logs to standard error, SIGINT and SIGTERM to one cancellation token |
//! | [`settings`] | flags over environment over a TOML file, the checks both binaries share, errors by file key |

pub mod clock;
pub mod files;
pub mod names;
pub mod process;
pub mod session;
pub mod settings;
