//! Per-sample signal conditioning for the wheel nodes: the equiripple low-pass FIR and the least-squares slope (dI/dt, dV/dt) estimators.
//!
//! Everything here is designed once (or at compile time) and then stepped at
//! the node's 1 kHz rate without allocating.

mod derivative;
mod fir;
#[cfg(feature = "std")]
mod fir_design;
mod memo;

pub use derivative::{DERIVATIVE_WINDOW, DefaultSlopeEstimator, RESYNC_SAMPLES, SlopeEstimator};
pub use fir::{
    DEFAULT_PASSBAND_EDGE_HZ, DEFAULT_PASSBAND_WEIGHT, DEFAULT_SAMPLE_RATE_HZ,
    DEFAULT_STOPBAND_EDGE_HZ, DEFAULT_STOPBAND_WEIGHT, FIR_ORDER, FIR_TAPS, FilterDesignError,
    FirFilter, LowpassSpec,
};
#[cfg(feature = "std")]
pub use fir_design::{FirDesign, design_lowpass};
pub use memo::Memo;
