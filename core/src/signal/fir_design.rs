//! The filter's design at configuration time: the equiripple low-pass by
//! Parks-McClellan (`pm-remez`) and its measured performance. Only with the
//! `std` feature: a node takes the taps it runs ([`FirFilter::new`]).

use pm_remez::{BandSetting, ParametersBuilder, constant, pm_parameters, pm_remez};

use super::fir::{FIR_TAPS, FilterDesignError, FirFilter, LowpassSpec};

/// Grid points per band used to measure the ripple of a finished design.
const GRID_POINTS_PER_BAND: usize = 4096;
/// Remez stops once the error at the extremals is this flat (relative). Five
/// taps converge in a handful of iterations, so ask for far more than the
/// pm-remez default of 1e-3.
const FLATNESS_TARGET: f64 = 1e-12;
/// A design whose extremal errors are less flat than this is not equiripple
/// and is reported as failed.
const FLATNESS_ACCEPTED: f64 = 1e-6;

fn design_failed(err: &pm_remez::error::Error) -> FilterDesignError {
    FilterDesignError::DesignFailed(err.to_string())
}

/// A finished equiripple low-pass design and its measured performance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FirDesign {
    /// Taps as the node runs them (`h[0]` multiplies the newest sample).
    pub taps: [f32; FIR_TAPS],
    /// Taps exactly as the Remez exchange produced them, before rounding to
    /// `f32`; the equiripple property is exact only for these.
    pub design_taps: [f64; FIR_TAPS],
    /// The spec the design was made from.
    pub spec: LowpassSpec,
    /// Max `| |H(f)| - 1 |` over the passband, measured on [`Self::taps`].
    pub passband_ripple: f64,
    /// Max `|H(f)|` over the stopband, measured on [`Self::taps`].
    pub stopband_gain: f64,
    /// `-20 log10(stopband_gain)`.
    pub stopband_attenuation_db: f64,
    /// The minimax weighted error reached by the exchange (Remez delta):
    /// `passband_ripple ≈ weighted_error / passband_weight` and
    /// `stopband_gain ≈ weighted_error / stopband_weight`.
    pub weighted_error: f64,
    /// Frequencies where the weighted error reaches `±weighted_error` with
    /// alternating sign, ascending.
    pub extremal_freqs_hz: Vec<f64>,
    /// Remez exchange iterations used.
    pub iterations: usize,
}

impl FirDesign {
    /// Magnitude of the frequency response of [`Self::taps`] at `freq_hz`.
    pub fn frequency_response(&self, freq_hz: f64) -> f64 {
        magnitude_response(&self.taps, freq_hz, self.spec.sample_rate_hz)
    }

    /// Group delay in samples; constant because the taps are symmetric.
    pub fn group_delay_samples(&self) -> f64 {
        (FIR_TAPS - 1) as f64 / 2.0
    }
}

fn magnitude_response(taps: &[f32; FIR_TAPS], freq_hz: f64, sample_rate_hz: f64) -> f64 {
    let omega = core::f64::consts::TAU * freq_hz / sample_rate_hz;
    let (re, im) = taps
        .iter()
        .enumerate()
        .fold((0.0, 0.0), |(re, im), (k, &h)| {
            let phase = omega * k as f64;
            (
                re + f64::from(h) * phase.cos(),
                im - f64::from(h) * phase.sin(),
            )
        });
    re.hypot(im)
}

/// Largest `metric(|H(f)|)` on a dense grid over `[lo_hz, hi_hz]`, plus the
/// extremal frequencies inside the band (where the true maxima sit).
fn band_max(
    taps: &[f32; FIR_TAPS],
    sample_rate_hz: f64,
    (lo_hz, hi_hz): (f64, f64),
    extremal_freqs_hz: &[f64],
    metric: impl Fn(f64) -> f64,
) -> f64 {
    let step_hz = (hi_hz - lo_hz) / GRID_POINTS_PER_BAND as f64;
    let grid = (0..=GRID_POINTS_PER_BAND).map(|i| lo_hz + step_hz * i as f64);
    let extremals = extremal_freqs_hz
        .iter()
        .copied()
        .filter(|f| (lo_hz..=hi_hz).contains(f));
    grid.chain(extremals)
        .map(|f| metric(magnitude_response(taps, f, sample_rate_hz)))
        .fold(0.0, f64::max)
}

/// Designs the node's equiripple low-pass FIR with the Parks-McClellan /
/// Remez exchange at [`FIR_TAPS`] taps (even symmetry, linear phase).
pub fn design_lowpass(spec: &LowpassSpec) -> Result<FirDesign, FilterDesignError> {
    spec.validate()?;
    let fs = spec.sample_rate_hz;
    // pm-remez works in cycles per sample: 0.5 is Nyquist.
    let bands = [
        BandSetting::with_weight(
            0.0,
            spec.passband_edge_hz / fs,
            constant(1.0),
            constant(spec.passband_weight),
        )
        .map_err(|e| design_failed(&e))?,
        BandSetting::with_weight(
            spec.stopband_edge_hz / fs,
            0.5,
            constant(0.0),
            constant(spec.stopband_weight),
        )
        .map_err(|e| design_failed(&e))?,
    ];
    let mut parameters = pm_parameters(FIR_TAPS, &bands).map_err(|e| design_failed(&e))?;
    parameters.set_flatness_threshold(FLATNESS_TARGET);
    let design = pm_remez::<f64, _>(&parameters).map_err(|e| design_failed(&e))?;

    if design.flatness.is_nan() || design.flatness > FLATNESS_ACCEPTED {
        return Err(FilterDesignError::DesignFailed(format!(
            "Remez exchange did not converge: flatness {} after {} iterations",
            design.flatness, design.num_iterations
        )));
    }
    let design_taps: [f64; FIR_TAPS] =
        design.impulse_response.as_slice().try_into().map_err(|_| {
            FilterDesignError::DesignFailed(format!(
                "expected {FIR_TAPS} taps, got {}",
                design.impulse_response.len()
            ))
        })?;
    if design_taps.iter().any(|h| !h.is_finite()) {
        return Err(FilterDesignError::DesignFailed(
            "non-finite taps".to_string(),
        ));
    }

    let taps = design_taps.map(|h| h as f32);
    let extremal_freqs_hz: Vec<f64> = design.extremal_freqs.iter().map(|f| f * fs).collect();
    let passband = (0.0, spec.passband_edge_hz);
    let stopband = (spec.stopband_edge_hz, 0.5 * fs);
    let passband_ripple = band_max(&taps, fs, passband, &extremal_freqs_hz, |m| (m - 1.0).abs());
    let stopband_gain = band_max(&taps, fs, stopband, &extremal_freqs_hz, |m| m);

    Ok(FirDesign {
        taps,
        design_taps,
        spec: *spec,
        passband_ripple,
        stopband_gain,
        stopband_attenuation_db: -20.0 * stopband_gain.log10(),
        weighted_error: design.weighted_error,
        extremal_freqs_hz,
        iterations: design.num_iterations,
    })
}

impl FirDesign {
    /// The taps scaled to a DC gain of exactly 1. An equiripple low-pass puts
    /// an extremum at DC (gain `1 + passband_ripple`); the node reports
    /// current and speed, so a constant must pass unscaled. The ripple keeps
    /// its size, now between `1 - 2 ripple / (1 + ripple)` and 1.
    pub fn unit_dc_taps(&self) -> [f32; FIR_TAPS] {
        let dc_gain: f32 = self.taps.iter().sum();
        self.taps.map(|tap| tap / dc_gain)
    }
}

impl From<&FirDesign> for FirFilter {
    /// The runtime filter with unit DC gain (see [`FirDesign::unit_dc_taps`]).
    fn from(design: &FirDesign) -> Self {
        Self::new(design.unit_dc_taps())
    }
}
