//! datcos-core: the DATCOS axis-control algorithms and wire formats, pure and
//! allocation-free per sample.
//!
//! Everything an axis node computes per 1 kHz sample lives here, with no I/O,
//! no clock and no threads, so the same code runs on the robot, in the
//! simulator and in post-game review.
//!
//! # Layout
//!
//! | module | job |
//! |---|---|
//! | [`signal`] | order-4 equiripple FIR designed by Parks-McClellan; derivative estimates |
//! | [`observer`] | the four-state slip observer (paper Algorithm 1), Table 1 gating, the friction index |
//! | [`events`] | one detector per event kind, start/end, level, action, severity |
//! | [`traction`] | local traction control and the adaptive acceleration limit |
//! | [`optimal_slip`] | slip ratio, contact-force observer, fixed-trace RLS, progressive optimal slip, low select, centre-of-gravity PD |
//! | [`pipeline`] | the per-wheel chain of all of the above: `step(sample, dt)` |
//! | [`baseline`] | the VESC-style speed-difference check datcos is measured against |
//! | [`can`] | CAN frames between node and main computer, threshold transfer, bus load |
//! | [`telemetry`] | the contract's JSON messages and their JSON Schemas |
//! | [`thresholds`] | the one validated, versioned thresholds object |
//! | [`config`] | the physical description of a wheel and its node |
//!
//! # Example
//!
//! ```
//! use datcos_core::config::WheelConfig;
//! use datcos_core::pipeline::{WheelPipeline, WheelSample};
//! use datcos_core::thresholds::Thresholds;
//!
//! let wheel = WheelConfig::default();
//! let mut pipeline = WheelPipeline::new(&wheel, &Thresholds::default())?;
//! let mut ticks = 0;
//! for _ in 0..1000 {
//!     // 1 m/s is 15.9 encoder ticks per millisecond.
//!     ticks += 16;
//!     let out = pipeline.step(
//!         &WheelSample { current_a: 1.5, encoder_ticks: ticks, ref_mps: 1.0, ground_speed_mps: None },
//!         0.001,
//!     );
//!     assert!(out.tcs_index() < 0.5);
//! }
//! # Ok::<(), datcos_core::pipeline::PipelineError>(())
//! ```

#![cfg_attr(not(feature = "std"), no_std)]

pub mod baseline;
pub mod can;
pub mod config;
pub mod events;
pub mod math;
pub mod observer;
pub mod optimal_slip;
pub mod pipeline;
pub mod schema_version;
pub mod signal;
#[cfg(feature = "std")]
pub mod telemetry;
pub mod thresholds;
pub mod traction;
