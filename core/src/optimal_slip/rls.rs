//! Fixed-trace recursive least squares identifying the local gradient `A = dmu/dlambda` (eq. 18).
//!
//! Model: `mu = A * lambda + B`, regressor `[lambda, 1]`, the tangent of the mu-lambda curve
//! at the present operating point. A fixed trace keeps the gain from dying out (plain RLS
//! stops adapting) and from winding up along the poorly excited direction (exponential
//! forgetting does): after every update the covariance is rescaled to the same trace, so
//! the memory shortens by itself when the data are informative.
//!
//! The absolute model was kept over the incremental `d_mu = A * d_lambda` (both compared
//! unsmoothed). On the tests' 1 kHz sweeps the per-sample slip step (about 1e-4) is
//! smaller than the slip noise, so the incremental regressor is mostly noise and its
//! estimate is biased and jumpy: at its best trace, RMS error 1.41 / 0.60 (dry / wet)
//! and up to 0.87 / 0.71 past the peak, against 0.58 / 0.44 and 0.14 / 0.14 here.
//! Differencing block means rescues it to about the absolute model's accuracy, at the
//! price of a block length and its delay.
//!
//! A constant slip carries no information on `A`, yet noise on it would, with the
//! inflated covariance of a fixed trace, walk the gradient towards zero (-0.43 to -0.10 in
//! 20 s in the tests). So updates wait until the slip has moved at least `min_excitation`
//! away from its recent mean.
//!
//! On a robot the slip is held by a speed loop, and its fast wiggles are the loop's doing: a
//! wheel a little fast gets less current, so from one sample to the next slip and friction
//! move against each other whatever the tyre, and the fit finds the loop's slope, negative,
//! instead of the curve's. Both are therefore smoothed alike over `smoothing_samples`
//! before the gate and the fit: the loop's wiggles average out, the curve's slower moves
//! stay, each in phase with the other. In the simulator's closed loop this took the share of
//! gated samples whose gradient had the true sign from 0.28-0.45 to 0.64-0.76 on carpet
//! (`sim/examples/score.rs`, training scenarios with a free wheel).

use crate::math::Clamp as _;

/// Default covariance trace.
pub const DEFAULT_TRACE: f32 = 1000.0;
/// Default initial gradient `A`: mildly positive, i.e. assume the stable (tractive) side.
pub const DEFAULT_INITIAL_GRADIENT: f32 = 1.0;
/// Default initial intercept `B`.
pub const DEFAULT_INITIAL_INTERCEPT: f32 = 0.0;
/// Default minimum distance of the (smoothed) slip from its recent mean before an update,
/// in slip: past what the speed loop's wiggles leave after smoothing.
pub const DEFAULT_MIN_EXCITATION: f32 = 0.005;
/// Default length of the recent-mean window, in samples (0.1 s at 1 kHz).
pub const DEFAULT_EXCITATION_WINDOW_SAMPLES: f32 = 100.0;
/// Default smoothing of slip and friction before use, in samples (30 ms at 1 kHz).
pub const DEFAULT_SMOOTHING_SAMPLES: f32 = 30.0;

/// Below this fraction of the set trace the covariance is considered lost and restarted.
const MIN_TRACE_FRACTION: f32 = 1e-6;

/// Parameters of a [`FixedTraceRls`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RlsParams {
    /// Trace the covariance is held at; larger adapts faster and is noisier.
    /// Not positive or not finite: no adaptation at all.
    pub trace: f32,
    /// Gradient `A` before any data, per unit slip.
    pub initial_gradient: f32,
    /// Intercept `B` before any data.
    pub initial_intercept: f32,
    /// Minimum `|slip - recent mean slip|` for a sample to be used, in slip.
    pub min_excitation: f32,
    /// Window of the recent mean slip, in samples.
    pub excitation_window_samples: f32,
    /// Slip and friction are smoothed alike over this many samples (first order) before
    /// the gate and the fit; 1 or less: not at all.
    pub smoothing_samples: f32,
}

impl Default for RlsParams {
    fn default() -> Self {
        Self {
            trace: DEFAULT_TRACE,
            initial_gradient: DEFAULT_INITIAL_GRADIENT,
            initial_intercept: DEFAULT_INITIAL_INTERCEPT,
            min_excitation: DEFAULT_MIN_EXCITATION,
            excitation_window_samples: DEFAULT_EXCITATION_WINDOW_SAMPLES,
            smoothing_samples: DEFAULT_SMOOTHING_SAMPLES,
        }
    }
}

/// One identification sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct RlsOutput {
    /// Estimated gradient `A = dmu/dlambda`, per unit slip.
    pub gradient: f32,
    /// Estimated intercept `B` of the local tangent.
    pub intercept: f32,
    /// A-priori error `mu - (A lambda + B)` of this sample, smoothed (0 for a rejected
    /// sample).
    pub prediction_error: f32,
    /// `|slip - recent mean slip|` of this sample, smoothed, in slip.
    pub excitation: f32,
    /// Whether this sample updated the estimate.
    pub updated: bool,
}

/// Symmetric 2x2 covariance, held inline.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Covariance {
    p00: f32,
    p01: f32,
    p11: f32,
}

impl Covariance {
    fn initial(trace: f32) -> Self {
        let half = if trace.is_finite() && trace > 0.0 {
            0.5 * trace
        } else {
            0.0
        };
        Self {
            p00: half,
            p01: 0.0,
            p11: half,
        }
    }

    fn trace(&self) -> f32 {
        self.p00 + self.p11
    }
}

/// Fixed-trace RLS on `mu = A * lambda + B`; see the module doc for the design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedTraceRls {
    params: RlsParams,
    gradient: f32,
    intercept: f32,
    covariance: Covariance,
    mean_slip: f32,
    smoothed_slip: f32,
    smoothed_mu: f32,
    /// Share of the distance to each new sample the smoothing moves, fixed
    /// with the parameters.
    smoothing_gain: f32,
    started: bool,
    /// Whether the trace lets it adapt at all: fixed with the parameters,
    /// so tested once, not once a sample.
    adapting: bool,
}

impl FixedTraceRls {
    /// An estimator at its initial gradient and intercept.
    pub fn new(params: RlsParams) -> Self {
        Self {
            params,
            gradient: params.initial_gradient,
            intercept: params.initial_intercept,
            covariance: Covariance::initial(params.trace),
            mean_slip: 0.0,
            smoothed_slip: 0.0,
            smoothed_mu: 0.0,
            // A NaN is not past 1: no smoothing.
            smoothing_gain: 1.0 / params.smoothing_samples.at_least(1.0),
            started: false,
            adapting: params.trace.is_finite() && params.trace > 0.0,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &RlsParams {
        &self.params
    }

    /// Present gradient estimate `A`, per unit slip.
    pub fn gradient(&self) -> f32 {
        self.gradient
    }

    /// Present covariance trace (equal to `params.trace` once running).
    pub fn covariance_trace(&self) -> f32 {
        self.covariance.trace()
    }

    /// Back to the initial estimate and covariance.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Use one sample of slip ratio and friction coefficient.
    ///
    /// Non-finite inputs are ignored; so are samples too close to the recent mean slip.
    pub fn step(&mut self, slip_ratio: f32, mu: f32) -> RlsOutput {
        if slip_ratio.is_finite() && mu.is_finite() {
            self.step_finite(slip_ratio, mu)
        } else {
            self.held()
        }
    }

    /// The estimate as it stands, not updated this sample.
    fn held(&self) -> RlsOutput {
        RlsOutput {
            gradient: self.gradient,
            intercept: self.intercept,
            ..RlsOutput::default()
        }
    }

    /// [`Self::step`] for a slip and a friction coefficient the caller has
    /// already held finite, as the pipeline computes them from admitted
    /// samples.
    pub(crate) fn step_finite(&mut self, slip_ratio: f32, mu: f32) -> RlsOutput {
        debug_assert!(
            slip_ratio.is_finite() && mu.is_finite(),
            "{slip_ratio} {mu}"
        );
        let mut output = self.held();
        if !self.adapting {
            return output;
        }
        if !self.started {
            self.mean_slip = slip_ratio;
            self.smoothed_slip = slip_ratio;
            self.smoothed_mu = mu;
            self.started = true;
        }
        self.smoothed_slip += (slip_ratio - self.smoothed_slip) * self.smoothing_gain;
        self.smoothed_mu += (mu - self.smoothed_mu) * self.smoothing_gain;
        let (slip_ratio, mu) = (self.smoothed_slip, self.smoothed_mu);
        let window = self.params.excitation_window_samples.at_least(1.0);
        self.mean_slip += (slip_ratio - self.mean_slip) / window;
        let excitation = (slip_ratio - self.mean_slip).abs();
        output.excitation = excitation;
        // NaN min_excitation compares false: no gate.
        if excitation < self.params.min_excitation {
            return output;
        }

        let error = mu - (self.gradient * slip_ratio + self.intercept);
        let p = self.covariance;
        // P phi with phi = [lambda, 1].
        let p_phi0 = p.p00 * slip_ratio + p.p01;
        let p_phi1 = p.p01 * slip_ratio + p.p11;
        let denominator = 1.0 + slip_ratio * p_phi0 + p_phi1;
        let gradient = self.gradient + p_phi0 / denominator * error;
        let intercept = self.intercept + p_phi1 / denominator * error;
        let updated = Covariance {
            p00: p.p00 - p_phi0 * p_phi0 / denominator,
            p01: p.p01 - p_phi0 * p_phi1 / denominator,
            p11: p.p11 - p_phi1 * p_phi1 / denominator,
        };
        // The covariance is kept positive definite and finite, so the
        // denominator is at least 1: only an estimate grown past `f32` is
        // left to catch, and the sum is not finite when either is not.
        if !(gradient + intercept).is_finite() {
            // Keep the estimate, restart the covariance.
            self.covariance = Covariance::initial(self.params.trace);
            return output;
        }
        self.gradient = gradient;
        self.intercept = intercept;
        self.covariance = self.rescaled(updated);

        output.gradient = gradient;
        output.intercept = intercept;
        output.prediction_error = error;
        output.updated = true;
        output
    }

    /// Hold the trace constant, restarting the covariance if it vanished or lost
    /// positive definiteness to rounding.
    fn rescaled(&self, p: Covariance) -> Covariance {
        let set_trace = self.params.trace;
        let trace = p.trace();
        let determinant = p.p00 * p.p11 - p.p01 * p.p01;
        if !(trace > MIN_TRACE_FRACTION * set_trace && determinant > 0.0 && trace.is_finite()) {
            return Covariance::initial(set_trace);
        }
        let scale = set_trace / trace;
        Covariance {
            p00: p.p00 * scale,
            p01: p.p01 * scale,
            p11: p.p11 * scale,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tiny xorshift64 for reproducible noise, uniform in [-1, 1).
    struct XorShift(u64);

    impl XorShift {
        fn next_unit(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    /// Burckhardt tyre curve `mu = c1 (1 - exp(-c2 lambda)) - c3 lambda`.
    #[derive(Clone, Copy)]
    struct Burckhardt {
        c1: f32,
        c2: f32,
        c3: f32,
    }

    const DRY_ASPHALT: Burckhardt = Burckhardt {
        c1: 1.2801,
        c2: 23.99,
        c3: 0.52,
    };
    const WET_ASPHALT: Burckhardt = Burckhardt {
        c1: 0.857,
        c2: 33.822,
        c3: 0.347,
    };

    impl Burckhardt {
        fn mu(self, slip: f32) -> f32 {
            self.c1 * (1.0 - (-self.c2 * slip).exp()) - self.c3 * slip
        }
        fn gradient(self, slip: f32) -> f32 {
            self.c1 * self.c2 * (-self.c2 * slip).exp() - self.c3
        }
        fn peak_slip(self) -> f32 {
            (self.c1 * self.c2 / self.c3).ln() / self.c2
        }
    }

    /// Without the smoothing (and with the gate its noise needs): the model alone.
    const UNSMOOTHED: RlsParams = RlsParams {
        smoothing_samples: 1.0,
        min_excitation: 0.002,
        trace: DEFAULT_TRACE,
        initial_gradient: DEFAULT_INITIAL_GRADIENT,
        initial_intercept: DEFAULT_INITIAL_INTERCEPT,
        excitation_window_samples: DEFAULT_EXCITATION_WINDOW_SAMPLES,
    };

    const SAMPLE_RATE_HZ: f32 = 1000.0;
    const SWEEP_S: f32 = 4.0;
    const SWEEP_END: f32 = 0.5;
    /// Uniform noise amplitudes: 0.5 % of mu (about 0.4 % of the dry peak), 0.05 % of slip.
    const MU_NOISE: f32 = 0.005;
    const SLIP_NOISE: f32 = 0.0005;

    /// Tolerances stated by the key test.
    /// Past the peak the gradient is flat (about -c3) and the error is noise: absolute.
    const POST_PEAK_TOLERANCE: f32 = 0.2;
    /// Before the peak the curve bends fast (d²mu/dlambda² up to -700) and the estimate,
    /// a tangent fitted over the recent samples, lags: it must lie between the analytic
    /// gradient here and that `LAG_SLIP` earlier, give or take `PRE_PEAK_MARGIN`.
    const LAG_SLIP: f32 = 0.02;
    const PRE_PEAK_MARGIN: f32 = 0.05;
    /// The estimated gradient first changes sign within this distance of the analytic peak,
    const PEAK_TOLERANCE_SLIP: f32 = 0.02;
    /// is positive from 0.03 to `PEAK_TOLERANCE_SLIP` before it and negative from
    /// `SETTLED_NEGATIVE_SLIP` after it on (noise flickers the sign just past the peak,
    /// where the true gradient is still small).
    const SETTLED_NEGATIVE_SLIP: f32 = 0.04;

    struct SweepReport {
        first_sign_change: f32,
        post_peak_max_error: f32,
        pre_peak_max_excess: f32,
        rms_error: f32,
        wrong_sign_samples: usize,
        last_positive: f32,
    }

    fn sweep(curve: Burckhardt, params: RlsParams, seed: u64) -> SweepReport {
        let mut rls = FixedTraceRls::new(params);
        let mut noise = XorShift(seed);
        let peak = curve.peak_slip();
        let n = (SWEEP_S * SAMPLE_RATE_HZ) as usize;
        let mut report = SweepReport {
            first_sign_change: f32::NAN,
            post_peak_max_error: 0.0,
            pre_peak_max_excess: 0.0,
            rms_error: 0.0,
            wrong_sign_samples: 0,
            last_positive: f32::NAN,
        };
        let mut sum_sq = 0.0f64;
        let mut count = 0usize;
        let mut previous = f32::NAN;
        for k in 0..n {
            let slip = SWEEP_END * k as f32 / (n - 1) as f32;
            let mu = curve.mu(slip) + MU_NOISE * noise.next_unit();
            let measured_slip = slip + SLIP_NOISE * noise.next_unit();
            let out = rls.step(measured_slip, mu);
            let a = out.gradient;
            let truth = curve.gradient(slip);
            if slip >= 0.05 {
                sum_sq += f64::from((a - truth) * (a - truth));
                count += 1;
            }
            if slip >= peak + 0.05 {
                report.post_peak_max_error = report.post_peak_max_error.max((a - truth).abs());
            }
            if (0.03..=peak - LAG_SLIP).contains(&slip) {
                let low = truth;
                let high = curve.gradient(slip - LAG_SLIP);
                let excess = (low - a).max(a - high).max(0.0);
                report.pre_peak_max_excess = report.pre_peak_max_excess.max(excess);
            }
            let must_be_positive = (0.03..=peak - PEAK_TOLERANCE_SLIP).contains(&slip);
            let must_be_negative = slip >= peak + SETTLED_NEGATIVE_SLIP;
            if a > 0.0 {
                report.last_positive = slip;
            }
            if (must_be_positive && a <= 0.0) || (must_be_negative && a >= 0.0) {
                report.wrong_sign_samples += 1;
            }
            if slip > 0.03 && previous > 0.0 && a <= 0.0 && report.first_sign_change.is_nan() {
                report.first_sign_change = slip;
            }
            previous = a;
        }
        report.rms_error = (sum_sq / count as f64).sqrt() as f32;
        report
    }

    fn assert_tracks(curve: Burckhardt, name: &str) {
        let peak = curve.peak_slip();
        for seed in [0x9E37_79B9_7F4A_7C15, 0x0123_4567_89AB_CDEF, 42] {
            let r = sweep(curve, RlsParams::default(), seed);
            let where_ = format!(
                "{name} seed {seed:#x}: sign change at {} (peak {peak}), post-peak max error {}, \
                 pre-peak excess {}, rms {}, wrong sign {}, last positive at {}",
                r.first_sign_change,
                r.post_peak_max_error,
                r.pre_peak_max_excess,
                r.rms_error,
                r.wrong_sign_samples,
                r.last_positive
            );
            assert!(r.post_peak_max_error < POST_PEAK_TOLERANCE, "{where_}");
            assert!(r.pre_peak_max_excess < PRE_PEAK_MARGIN, "{where_}");
            assert!(
                (r.first_sign_change - peak).abs() < PEAK_TOLERANCE_SLIP,
                "{where_}"
            );
            assert_eq!(r.wrong_sign_samples, 0, "{where_}");
            // The smoothing's lag of 30 samples costs some of it on the steep side.
            assert!(r.rms_error < 0.9, "{where_}");
        }
    }

    #[test]
    fn burckhardt_peaks_are_where_the_brief_says() {
        assert!((DRY_ASPHALT.peak_slip() - 0.17).abs() < 0.002);
        assert!(DRY_ASPHALT.gradient(DRY_ASPHALT.peak_slip()).abs() < 1e-4);
        assert!((WET_ASPHALT.peak_slip() - 0.131).abs() < 0.002);
    }

    #[test]
    fn sweep_tracks_gradient_on_dry_asphalt() {
        assert_tracks(DRY_ASPHALT, "dry");
    }

    #[test]
    fn sweep_tracks_gradient_on_wet_asphalt() {
        assert_tracks(WET_ASPHALT, "wet");
    }

    /// Converge on the unstable side, then hold the slip with noise for `hold_s`; returns
    /// the gradient 1 s into the hold (the recent mean has caught up by then) and at its end.
    fn hold_drift(params: RlsParams, hold_s: f32) -> (f32, f32) {
        let curve = DRY_ASPHALT;
        let mut rls = FixedTraceRls::new(params);
        let mut noise = XorShift(7);
        let n = (SWEEP_S * SAMPLE_RATE_HZ) as usize;
        let hold_slip = 0.3;
        for k in 0..n {
            let slip = hold_slip * k as f32 / (n - 1) as f32;
            rls.step(
                slip + SLIP_NOISE * noise.next_unit(),
                curve.mu(slip) + MU_NOISE * noise.next_unit(),
            );
        }
        let mut settled = f32::NAN;
        for k in 0..(hold_s * SAMPLE_RATE_HZ) as usize {
            if k == SAMPLE_RATE_HZ as usize {
                settled = rls.gradient();
            }
            rls.step(
                hold_slip + SLIP_NOISE * noise.next_unit(),
                curve.mu(hold_slip) + MU_NOISE * noise.next_unit(),
            );
        }
        (settled, rls.gradient())
    }

    #[test]
    fn constant_slip_does_not_drift_the_estimate() {
        let (settled, after) = hold_drift(RlsParams::default(), 20.0);
        let truth = DRY_ASPHALT.gradient(0.3);
        assert!(
            (settled - truth).abs() < POST_PEAK_TOLERANCE,
            "{settled} vs {truth}"
        );
        assert_eq!(after, settled, "{settled} -> {after}");
        // Without the excitation gate the noise walks the estimate away.
        let ungated = RlsParams {
            min_excitation: 0.0,
            ..UNSMOOTHED
        };
        let (settled, after) = hold_drift(ungated, 20.0);
        assert!(
            (after - settled).abs() > 0.2,
            "ungated {settled} -> {after}"
        );
    }

    /// A wheel under a speed loop: the slip ramps from rest to `ramp_to` over 1 s, then
    /// holds there for 2 s, while the loop's wiggle `w` (uniform, +-0.01 of slip) moves
    /// the measured slip by `w` and the friction by `-2.5 w` (less current for a wheel
    /// running fast). Returns the gradient at the end of the ramp and of the hold.
    fn under_a_speed_loop(params: RlsParams, ramp_to: f32) -> (f32, f32) {
        let curve = DRY_ASPHALT;
        let mut rls = FixedTraceRls::new(params);
        let mut noise = XorShift(11);
        let mut step = |slip: f32| {
            let wiggle = 0.01 * noise.next_unit();
            rls.step(slip + wiggle, curve.mu(slip) - 2.5 * wiggle)
                .gradient
        };
        let ramp = SAMPLE_RATE_HZ as usize;
        let mut ramped = f32::NAN;
        for k in 0..ramp {
            ramped = step(ramp_to * k as f32 / (ramp - 1) as f32);
        }
        let mut held = f32::NAN;
        for _ in 0..2 * ramp {
            held = step(ramp_to);
        }
        (ramped, held)
    }

    #[test]
    fn a_speed_loops_wiggles_do_not_turn_the_gradient_negative() {
        // Below the peak (0.17): the curve's gradient falls from 30 at rest to 9 at 0.05.
        let (ramped, held) = under_a_speed_loop(RlsParams::default(), 0.05);
        assert!(ramped > 3.0 && held > 3.0, "{ramped} {held}");
        // Unsmoothed, the fit takes the loop's slope (-2.5) for the curve's.
        let (ramped, held) = under_a_speed_loop(UNSMOOTHED, 0.05);
        assert!(ramped < 0.0 && held < -2.0, "{ramped} {held}");
    }

    /// The incremental alternative `d_mu = A d_lambda`, for comparison: differences between
    /// means of `block` samples, scalar fixed trace (a constant-gain NLMS). Returns the
    /// RMS error over slip >= 0.05 and the max error past the peak.
    fn incremental_sweep(curve: Burckhardt, trace: f32, block: usize, seed: u64) -> (f32, f32) {
        let mut noise = XorShift(seed);
        let peak = curve.peak_slip();
        let n = (SWEEP_S * SAMPLE_RATE_HZ) as usize;
        let mut gradient = DEFAULT_INITIAL_GRADIENT;
        let (mut sum_slip, mut sum_mu, mut count) = (0.0f32, 0.0f32, 0usize);
        let mut previous: Option<(f32, f32)> = None;
        let (mut sum_sq, mut samples, mut post_peak) = (0.0f64, 0usize, 0.0f32);
        for k in 0..n {
            let slip = SWEEP_END * k as f32 / (n - 1) as f32;
            let mu = curve.mu(slip) + MU_NOISE * noise.next_unit();
            sum_slip += slip + SLIP_NOISE * noise.next_unit();
            sum_mu += mu;
            count += 1;
            if count == block {
                let point = (sum_slip / block as f32, sum_mu / block as f32);
                if let Some((slip0, mu0)) = previous {
                    let d_slip = point.0 - slip0;
                    let error = (point.1 - mu0) - gradient * d_slip;
                    gradient += trace * d_slip * error / (1.0 + trace * d_slip * d_slip);
                }
                previous = Some(point);
                (sum_slip, sum_mu, count) = (0.0, 0.0, 0);
            }
            let truth = curve.gradient(slip);
            if slip >= 0.05 {
                sum_sq += f64::from((gradient - truth) * (gradient - truth));
                samples += 1;
            }
            if slip >= peak + 0.05 {
                post_peak = post_peak.max((gradient - truth).abs());
            }
        }
        ((sum_sq / samples as f64).sqrt() as f32, post_peak)
    }

    #[test]
    fn absolute_model_beats_the_per_sample_incremental_one() {
        for curve in [DRY_ASPHALT, WET_ASPHALT] {
            let seed = 0x9E37_79B9_7F4A_7C15;
            let absolute = sweep(curve, UNSMOOTHED, seed);
            for trace in [1e2, 1e3, 1e4, 1e5, 1e6] {
                let (rms, post_peak) = incremental_sweep(curve, trace, 1, seed);
                assert!(
                    absolute.rms_error < rms,
                    "trace {trace}: {} vs {rms}",
                    absolute.rms_error
                );
                assert!(
                    absolute.post_peak_max_error < 0.5 * post_peak,
                    "trace {trace}: {} vs {post_peak}",
                    absolute.post_peak_max_error
                );
            }
        }
    }

    #[test]
    fn trace_stays_fixed() {
        let mut rls = FixedTraceRls::new(RlsParams::default());
        let mut noise = XorShift(3);
        for k in 0..20_000 {
            // Back and forth between 0 and 0.3, 1 Hz.
            let slip = 0.15 - 0.15 * (k as f32 * core::f32::consts::TAU / SAMPLE_RATE_HZ).cos();
            let out = rls.step(slip, DRY_ASPHALT.mu(slip) + MU_NOISE * noise.next_unit());
            assert!(out.gradient.is_finite() && out.intercept.is_finite());
            let trace = rls.covariance_trace();
            assert!(
                (trace - DEFAULT_TRACE).abs() < 1e-3 * DEFAULT_TRACE,
                "{k}: {trace}"
            );
        }
    }

    #[test]
    fn nan_inputs_are_ignored() {
        let mut rls = FixedTraceRls::new(RlsParams::default());
        for k in 0..200 {
            rls.step(k as f32 * 1e-3, DRY_ASPHALT.mu(k as f32 * 1e-3));
        }
        let before = rls;
        for (slip, mu) in [
            (f32::NAN, 0.5),
            (0.1, f32::NAN),
            (f32::INFINITY, 0.5),
            (0.1, f32::NEG_INFINITY),
        ] {
            let out = rls.step(slip, mu);
            assert!(!out.updated);
            assert_eq!(out.gradient, before.gradient());
            assert_eq!(out.prediction_error, 0.0);
        }
        assert_eq!(rls, before);
    }

    #[test]
    fn reset_restores_initial_state() {
        let params = RlsParams {
            initial_gradient: 3.0,
            ..RlsParams::default()
        };
        let mut rls = FixedTraceRls::new(params);
        for k in 0..500 {
            let slip = k as f32 * 1e-3;
            rls.step(slip, WET_ASPHALT.mu(slip));
        }
        assert_ne!(rls.gradient(), 3.0);
        rls.reset();
        assert_eq!(rls, FixedTraceRls::new(params));
    }

    #[test]
    fn invalid_trace_disables_adaptation() {
        for trace in [0.0, -5.0, f32::NAN] {
            let mut rls = FixedTraceRls::new(RlsParams {
                trace,
                ..RlsParams::default()
            });
            for k in 0..500 {
                let slip = k as f32 * 1e-3;
                let out = rls.step(slip, DRY_ASPHALT.mu(slip));
                assert!(out.gradient.is_finite());
            }
            assert_eq!(rls.gradient(), DEFAULT_INITIAL_GRADIENT, "trace {trace}");
        }
    }
}
