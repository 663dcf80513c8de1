//! datcos-sim: the physics of an MSL differential robot, its sensors, the
//! world around it, scenario files and ground truth. Pure and seeded: the
//! same scenario and seed give the same run, bit for bit.
//!
//! Layout:
//! - [`params`]: the robot's parameters, each with its unit.
//! - [`friction`]: Burckhardt mu(lambda) curves and the surface presets.
//! - [`world`]: pushes, walls, still robots, side hits, lifts, patches, bumps.
//! - [`plant`]: chassis, motors, gearboxes and wheels, integrated at 20 kHz.
//! - [`sensors`]: 12-bit ADC with ripple and noise, encoder, tracker.
//! - [`scenario`]: TOML scenarios and the built-in ones.
//! - [`playlist`]: scenarios played one after another, as a demo robot plays its role.
//! - [`simulation`]: a scenario sampled at 1 kHz with its ground truth.
//! - [`truth`]: true event intervals from the physics.
//! - [`generator`]: randomized scenarios with a train and a test split.
//! - [`closed_loop`]: the real node pipeline driving the plant.
//! - [`can_bus`]: a simulated 1 Mbit/s CAN bus with arbitration and worst-case frame times.
//! - [`controllers`]: VESC and `ODrive` firmware: status frames, current loop, timeout.
//! - [`controller_rig`]: those controllers on a bus with the main computer's pipelines.
//! - [`eval`]: detection quality against the truth, and traction control on/off.
//!
//! ```
//! use datcos_sim::closed_loop::run_scenario;
//! use datcos_sim::scenario::builtin;
//!
//! let scenario = builtin("acceleration").unwrap();
//! let run = run_scenario(&scenario, &scenario.thresholds().unwrap(), 1).unwrap();
//! assert_eq!(run.trace.len() as f64, scenario.duration_s * 1000.0);
//! assert!(run.truth.iter().any(|i| i.kind.name() == "slip"));
//! ```

// Tests state their expectations with unwrap_err and plain raw strings.
#![cfg_attr(
    test,
    allow(
        clippy::unwrap_used,
        clippy::field_reassign_with_default,
        clippy::needless_raw_string_hashes
    )
)]

pub mod can_bus;
pub mod closed_loop;
pub mod controller_rig;
pub mod controllers;
pub mod eval;
pub mod friction;
pub mod generator;
pub mod params;
pub mod plant;
pub mod playlist;
pub mod scenario;
pub mod sensors;
pub mod simulation;
pub mod truth;
pub mod world;
