//! Order-4 equiripple low-pass FIR: Parks-McClellan design of the taps and the per-sample filter that runs them.

/// Order of the node's low-pass FIR (degree of its transfer polynomial).
pub const FIR_ORDER: usize = 4;
/// Number of taps of the node's low-pass FIR.
pub const FIR_TAPS: usize = FIR_ORDER + 1;

/// Sample rate of a DATCOS wheel node: current and encoder are read at 1 kHz.
pub const DEFAULT_SAMPLE_RATE_HZ: f64 = 1000.0;
/// Default passband edge. Wheel speed and motor current of the robot change
/// on a time scale of tens of milliseconds, so 50 Hz keeps everything the slip
/// observer needs inside the passband.
pub const DEFAULT_PASSBAND_EDGE_HZ: f64 = 50.0;
/// Default stopband edge. Above 300 Hz the node only sees PWM current ripple
/// aliased down, ADC noise and encoder quantisation (which, being a difference
/// of position errors, piles up towards Nyquist). Five taps can only afford a
/// wide transition band; 50..300 Hz buys about 30 dB.
pub const DEFAULT_STOPBAND_EDGE_HZ: f64 = 300.0;
/// Default passband weight: equal weights split the Chebyshev error evenly,
/// giving about 3 % passband ripple for about 30 dB of stopband attenuation.
pub const DEFAULT_PASSBAND_WEIGHT: f64 = 1.0;
/// Default stopband weight (see [`DEFAULT_PASSBAND_WEIGHT`]).
pub const DEFAULT_STOPBAND_WEIGHT: f64 = 1.0;

/// Requirements for the node's equiripple low-pass FIR.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LowpassSpec {
    /// Sample rate the filter runs at.
    pub sample_rate_hz: f64,
    /// Upper edge of the passband `[0, passband_edge_hz]`.
    pub passband_edge_hz: f64,
    /// Lower edge of the stopband `[stopband_edge_hz, sample_rate_hz / 2]`.
    pub stopband_edge_hz: f64,
    /// Weight of the passband error in the minimax problem.
    pub passband_weight: f64,
    /// Weight of the stopband error in the minimax problem.
    pub stopband_weight: f64,
}

impl Default for LowpassSpec {
    /// The 1 kHz DATCOS node filter: 50 Hz passband, 300 Hz stopband, equal
    /// weights. With five taps its group delay is 2 samples (2 ms).
    fn default() -> Self {
        Self {
            sample_rate_hz: DEFAULT_SAMPLE_RATE_HZ,
            passband_edge_hz: DEFAULT_PASSBAND_EDGE_HZ,
            stopband_edge_hz: DEFAULT_STOPBAND_EDGE_HZ,
            passband_weight: DEFAULT_PASSBAND_WEIGHT,
            stopband_weight: DEFAULT_STOPBAND_WEIGHT,
        }
    }
}

impl LowpassSpec {
    /// Checks the spec: all values finite and positive, weights positive and
    /// `0 < passband_edge_hz < stopband_edge_hz < sample_rate_hz / 2`.
    pub fn validate(&self) -> Result<(), FilterDesignError> {
        positive("sample_rate_hz", self.sample_rate_hz)?;
        positive("passband_edge_hz", self.passband_edge_hz)?;
        positive("stopband_edge_hz", self.stopband_edge_hz)?;
        positive("passband_weight", self.passband_weight)?;
        positive("stopband_weight", self.stopband_weight)?;
        if self.passband_edge_hz >= self.stopband_edge_hz {
            return Err(FilterDesignError::InvalidSpec {
                field: "passband_edge_hz",
                value: self.passband_edge_hz,
                reason: "must be below stopband_edge_hz",
            });
        }
        if self.stopband_edge_hz >= 0.5 * self.sample_rate_hz {
            return Err(FilterDesignError::InvalidSpec {
                field: "stopband_edge_hz",
                value: self.stopband_edge_hz,
                reason: "must be below the Nyquist frequency sample_rate_hz / 2",
            });
        }
        Ok(())
    }
}

fn positive(field: &'static str, value: f64) -> Result<(), FilterDesignError> {
    let reason = if !value.is_finite() {
        "must be finite"
    } else if value <= 0.0 {
        "must be positive"
    } else {
        return Ok(());
    };
    Err(FilterDesignError::InvalidSpec {
        field,
        value,
        reason,
    })
}

/// Why a low-pass design could not be produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterDesignError {
    /// A field of the [`LowpassSpec`] is out of range.
    #[error("invalid low-pass spec: `{field}` = {value} {reason}")]
    InvalidSpec {
        /// Name of the offending [`LowpassSpec`] field.
        field: &'static str,
        /// The value it had.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// The Parks-McClellan exchange failed or did not converge.
    #[cfg(feature = "std")]
    #[error("Parks-McClellan design failed: {0}")]
    DesignFailed(String),
}

/// Direct-form FIR filter over the last [`FIR_TAPS`] samples of each of `C`
/// signals sampled together and filtered alike: their histories side by
/// side, so one sample's products are taken together.
#[derive(Debug, Clone)]
pub struct FirFilter<const C: usize = 1> {
    taps: [f32; FIR_TAPS],
    /// The last samples, newest first: `history[k]` meets `taps[k]`.
    history: [[f32; C]; FIR_TAPS],
}

impl FirFilter {
    /// Pushes sample `x` and returns the filtered output (see
    /// [`Self::step_all`]).
    pub fn step(&mut self, x: f32) -> f32 {
        let [y] = self.step_all([x]);
        y
    }

    /// Fills the history with `value` (see [`Self::reset_signal`]).
    pub fn reset(&mut self, value: f32) {
        self.reset_signal(0, value);
    }
}

impl<const C: usize> FirFilter<C> {
    /// A filter with the given taps (`taps[0]` multiplies the newest sample)
    /// and an all-zero history.
    pub fn new(taps: [f32; FIR_TAPS]) -> Self {
        Self {
            taps,
            history: [[0.0; C]; FIR_TAPS],
        }
    }

    /// Fills signal `signal`'s history with `value`, as if it had been the
    /// input forever, so a constant input continues without a start
    /// transient. A non-finite `value` resets to zero.
    pub fn reset_signal(&mut self, signal: usize, value: f32) {
        let value = if value.is_finite() { value } else { 0.0 };
        for slot in &mut self.history {
            slot[signal] = value;
        }
    }

    /// Pushes one sample of each signal and returns their filtered outputs.
    /// A non-finite sample is replaced by that signal's previous one, so one
    /// bad ADC read cannot poison the output for more than the window.
    pub fn step_all(&mut self, xs: [f32; C]) -> [f32; C] {
        let mut newest = xs;
        for (x, &previous) in newest.iter_mut().zip(&self.history[0]) {
            if !x.is_finite() {
                *x = previous;
            }
        }
        self.step_all_finite(newest)
    }

    /// [`Self::step_all`] for samples the caller has already held finite,
    /// as the pipeline admits them.
    pub(crate) fn step_all_finite(&mut self, newest: [f32; C]) -> [f32; C] {
        debug_assert!(newest.iter().all(|x| x.is_finite()), "{newest:?}");
        // A five-sample shift costs less than a ring's index arithmetic.
        self.history.copy_within(..FIR_TAPS - 1, 1);
        self.history[0] = newest;
        // Each signal summed oldest first, from h[N-1] down to h[0], from
        // the -0.0 that `Sum` starts from.
        let mut sums = [-0.0_f32; C];
        for (slot, tap) in self.history.iter().zip(&self.taps).rev() {
            for (sum, x) in sums.iter_mut().zip(slot) {
                *sum += x * tap;
            }
        }
        sums
    }

    /// The taps this filter runs.
    pub fn taps(&self) -> &[f32; FIR_TAPS] {
        &self.taps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::fir_design::*;
    use core::f64::consts::{PI, TAU};

    /// Independent complex response `sum h[k] e^{-j 2 pi f k / fs}` as (re, im).
    fn response(taps: &[f32; FIR_TAPS], freq_hz: f64, fs: f64) -> (f64, f64) {
        let mut re = 0.0;
        let mut im = 0.0;
        for (k, &h) in taps.iter().enumerate() {
            let arg = -TAU * freq_hz * k as f64 / fs;
            re += f64::from(h) * arg.cos();
            im += f64::from(h) * arg.sin();
        }
        (re, im)
    }

    /// Zero-phase (signed) amplitude of symmetric taps.
    fn amplitude(taps: &[f64; FIR_TAPS], freq_hz: f64, fs: f64) -> f64 {
        let centre = (FIR_TAPS - 1) as f64 / 2.0;
        taps.iter()
            .enumerate()
            .map(|(k, h)| h * (TAU * freq_hz / fs * (k as f64 - centre)).cos())
            .sum()
    }

    fn dense_max(
        taps: &[f32; FIR_TAPS],
        fs: f64,
        lo: f64,
        hi: f64,
        metric: impl Fn(f64) -> f64,
    ) -> f64 {
        const POINTS: usize = 100_000;
        (0..=POINTS)
            .map(|i| {
                let (re, im) = response(taps, lo + (hi - lo) * i as f64 / POINTS as f64, fs);
                metric(re.hypot(im))
            })
            .fold(0.0, f64::max)
    }

    fn assert_design_properties(d: &FirDesign) {
        let fs = d.spec.sample_rate_hz;
        let (fp, fst) = (d.spec.passband_edge_hz, d.spec.stopband_edge_hz);

        // Linear phase: exact even symmetry, in f64 and after rounding.
        for k in 0..FIR_TAPS {
            assert_eq!(d.taps[k], d.taps[FIR_TAPS - 1 - k]);
            assert_eq!(d.design_taps[k], d.design_taps[FIR_TAPS - 1 - k]);
        }
        assert_eq!(d.group_delay_samples(), 2.0);

        // DC gain within the passband ripple of 1 (f32 rounding allowance).
        let dc: f64 = d.taps.iter().map(|&h| f64::from(h)).sum();
        assert!((dc - 1.0).abs() <= d.passband_ripple + 1e-7, "dc {dc}");

        // Equiripple: (N+1)/2 + 1 alternating extremals of equal |E|.
        let required_extremals = FIR_TAPS.div_ceil(2) + 1;
        assert!(d.extremal_freqs_hz.len() >= required_extremals);
        let errors: Vec<f64> = d
            .extremal_freqs_hz
            .iter()
            .map(|&f| {
                let a = amplitude(&d.design_taps, f, fs);
                if f <= fp + 1e-9 {
                    d.spec.passband_weight * (a - 1.0)
                } else {
                    assert!(f >= fst - 1e-9 && f <= fs / 2.0 + 1e-9, "extremal {f} Hz");
                    d.spec.stopband_weight * a
                }
            })
            .collect();
        for e in &errors {
            assert!(
                (e.abs() - d.weighted_error).abs() <= 1e-6 * d.weighted_error,
                "{errors:?} vs {}",
                d.weighted_error
            );
        }
        for pair in errors.windows(2) {
            assert!(pair[0] * pair[1] < 0.0, "no alternation: {errors:?}");
        }

        // Stated figures match an independent dense evaluation of the f32 taps.
        let ripple = dense_max(&d.taps, fs, 0.0, fp, |m| (m - 1.0).abs());
        let gain = dense_max(&d.taps, fs, fst, fs / 2.0, |m| m);
        assert!((ripple - d.passband_ripple).abs() < 1e-6, "{ripple}");
        assert!((gain - d.stopband_gain).abs() < 1e-6, "{gain}");
        assert!((-20.0 * gain.log10() - d.stopband_attenuation_db).abs() < 1e-3);
        // ...and the Remez delta, up to f32 rounding of the taps.
        assert!((d.passband_ripple - d.weighted_error / d.spec.passband_weight).abs() < 1e-6);
        assert!((d.stopband_gain - d.weighted_error / d.spec.stopband_weight).abs() < 1e-6);
        // frequency_response agrees with the independent evaluation.
        for f in [0.0, fp, 0.5 * (fp + fst), fst, fs / 2.0] {
            let (re, im) = response(&d.taps, f, fs);
            assert!((d.frequency_response(f) - re.hypot(im)).abs() < 1e-12);
        }

        // Phase is -2 pi f (N-1)/2 / fs, modulo the pi of a sign flip.
        for i in 1..=8 {
            let f = fp * f64::from(i) / 8.0;
            let (re, im) = response(&d.taps, f, fs);
            let expected = -TAU * f * d.group_delay_samples() / fs;
            let residual = (im.atan2(re) - expected).rem_euclid(PI);
            let residual = residual.min(PI - residual);
            assert!(residual < 1e-9, "phase residual {residual} at {f} Hz");
        }
    }

    #[test]
    fn default_design_is_equiripple_linear_phase() {
        let d = design_lowpass(&LowpassSpec::default()).expect("default design");
        assert_design_properties(&d);
        // Pin the default numbers the rest of DATCOS is tuned against.
        assert!((d.passband_ripple - 0.029_79).abs() < 1e-4, "{d:?}");
        assert!((d.stopband_attenuation_db - 30.52).abs() < 0.01, "{d:?}");
        assert!(d.iterations < 100);
    }

    #[test]
    fn other_band_edges_give_other_taps() {
        let default = design_lowpass(&LowpassSpec::default()).expect("default design");
        let spec = LowpassSpec {
            passband_edge_hz: 40.0,
            stopband_edge_hz: 250.0,
            stopband_weight: 2.0,
            ..LowpassSpec::default()
        };
        let d = design_lowpass(&spec).expect("design");
        assert_ne!(d.taps, default.taps);
        assert_design_properties(&d);
        // Doubling the stopband weight halves its share of the error.
        assert!((d.passband_ripple - 2.0 * d.stopband_gain).abs() < 1e-6);

        let spec = LowpassSpec {
            sample_rate_hz: 2000.0,
            passband_edge_hz: 100.0,
            stopband_edge_hz: 500.0,
            passband_weight: 3.0,
            ..LowpassSpec::default()
        };
        assert_design_properties(&design_lowpass(&spec).expect("design"));
    }

    fn invalid_field(spec: LowpassSpec) -> &'static str {
        match design_lowpass(&spec) {
            Err(FilterDesignError::InvalidSpec { field, .. }) => field,
            other => panic!("expected InvalidSpec, got {other:?}"),
        }
    }

    #[test]
    fn invalid_specs_name_the_field() {
        let d = LowpassSpec::default();
        let cases = [
            (
                LowpassSpec {
                    sample_rate_hz: f64::NAN,
                    ..d
                },
                "sample_rate_hz",
            ),
            (
                LowpassSpec {
                    passband_edge_hz: -50.0,
                    ..d
                },
                "passband_edge_hz",
            ),
            (
                LowpassSpec {
                    stopband_edge_hz: f64::INFINITY,
                    ..d
                },
                "stopband_edge_hz",
            ),
            (
                LowpassSpec {
                    passband_weight: 0.0,
                    ..d
                },
                "passband_weight",
            ),
            (
                LowpassSpec {
                    stopband_weight: -1.0,
                    ..d
                },
                "stopband_weight",
            ),
            (
                LowpassSpec {
                    passband_edge_hz: 300.0,
                    ..d
                },
                "passband_edge_hz",
            ),
            (
                LowpassSpec {
                    passband_edge_hz: 350.0,
                    ..d
                },
                "passband_edge_hz",
            ),
            (
                LowpassSpec {
                    stopband_edge_hz: 500.0,
                    ..d
                },
                "stopband_edge_hz",
            ),
            (
                LowpassSpec {
                    stopband_edge_hz: 600.0,
                    ..d
                },
                "stopband_edge_hz",
            ),
        ];
        for (spec, field) in cases {
            assert_eq!(invalid_field(spec), field, "{spec:?}");
        }
        let message = design_lowpass(&LowpassSpec {
            sample_rate_hz: f64::NAN,
            ..d
        })
        .expect_err("NaN")
        .to_string();
        assert!(message.contains("sample_rate_hz"), "{message}");
    }

    #[test]
    fn spec_serde_round_trip_and_rejects_unknown_fields() {
        let spec = LowpassSpec::default();
        let json = serde_json::to_string(&spec).expect("serialise");
        assert_eq!(
            serde_json::from_str::<LowpassSpec>(&json).expect("parse"),
            spec
        );
        let extra = json.replace('}', r#","order":4}"#);
        assert!(serde_json::from_str::<LowpassSpec>(&extra).is_err());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        #[test]
        fn any_valid_spec_designs_equiripple(
            sample_rate_hz in 100.0..10_000.0_f64,
            passband_frac in 0.001..0.45_f64,
            transition_frac in 0.02..0.98_f64,
            passband_weight in 0.1..10.0_f64,
            stopband_weight in 0.1..10.0_f64,
        ) {
            let passband_edge_hz = passband_frac * sample_rate_hz;
            let stopband_edge_hz = passband_edge_hz
                + transition_frac * (0.5 * sample_rate_hz - passband_edge_hz);
            let spec = LowpassSpec {
                sample_rate_hz,
                passband_edge_hz,
                stopband_edge_hz,
                passband_weight,
                stopband_weight,
            };
            let d = design_lowpass(&spec).expect("valid spec must design");
            assert_design_properties(&d);
        }
    }

    fn default_filter() -> (FirDesign, FirFilter) {
        let d = design_lowpass(&LowpassSpec::default()).expect("default design");
        let f = FirFilter::from(&d);
        (d, f)
    }

    #[test]
    fn runtime_filter_has_unit_dc_gain() {
        let design = design_lowpass(&LowpassSpec::default()).expect("designs");
        let mut filter = FirFilter::from(&design);
        let mut out = 0.0;
        for _ in 0..FIR_TAPS {
            out = filter.step(2.5);
        }
        assert!((out - 2.5).abs() < 1e-6, "{out}");
        let taps = design.unit_dc_taps();
        assert_eq!(taps[0], taps[FIR_TAPS - 1], "still linear phase");
    }

    #[test]
    fn impulse_response_equals_taps() {
        let (d, mut f) = default_filter();
        assert_eq!(f.taps(), &d.unit_dc_taps());
        let out: Vec<f32> = (0..2 * FIR_TAPS)
            .map(|n| f.step(if n == 0 { 1.0 } else { 0.0 }))
            .collect();
        assert_eq!(&out[..FIR_TAPS], &d.unit_dc_taps());
        assert!(out[FIR_TAPS..].iter().all(|&y| y == 0.0));
    }

    #[test]
    fn step_response_settles_at_unit_dc_gain() {
        let (d, mut f) = default_filter();
        let sum: f32 = d.unit_dc_taps().iter().sum();
        assert!((sum - 1.0).abs() < 1e-6);
        let mut y = 0.0;
        for _ in 0..3 * FIR_TAPS {
            y = f.step(1.0);
        }
        assert!((y - sum).abs() < 1e-6, "{y} vs {sum}");
    }

    #[test]
    fn reset_passes_constant_without_transient() {
        let (d, mut f) = default_filter();
        let value = 2.75_f32;
        f.reset(value);
        let first = f.step(value);
        let dc: f32 = d.unit_dc_taps().iter().sum();
        assert!((first - value * dc).abs() <= 1e-6 * value, "{first}");
        for _ in 0..3 * FIR_TAPS {
            assert_eq!(f.step(value), first);
        }
    }

    #[test]
    fn non_finite_sample_repeats_last_good_one() {
        let (_, mut f) = default_filter();
        let mut reference = f.clone();
        f.reset(1.5);
        reference.reset(1.5);
        for x in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1.5] {
            let y = f.step(x);
            assert!(y.is_finite());
            assert_eq!(y, reference.step(1.5));
        }
        f.reset(f32::NAN);
        assert_eq!(f.step(0.0), 0.0);
    }

    #[test]
    fn stopband_sine_is_attenuated_to_stated_gain() {
        let (d, mut f) = default_filter();
        let fs = d.spec.sample_rate_hz;
        let freq_hz = 400.0;
        let expected = d.frequency_response(freq_hz);
        assert!(expected <= d.stopband_gain);
        let mut peak = 0.0_f64;
        for n in 0..1000 {
            let x = (TAU * freq_hz * f64::from(n) / fs).sin() as f32;
            let y = f.step(x);
            if n >= FIR_TAPS as i32 {
                peak = peak.max(f64::from(y.abs()));
            }
        }
        assert!(peak <= d.stopband_gain + 1e-6, "{peak}");
        // The five sample phases of a 400 Hz sine at 1 kHz reach sin(0.4 pi).
        assert!(peak >= 0.95 * expected * (0.4 * PI).sin(), "{peak}");
    }
}
