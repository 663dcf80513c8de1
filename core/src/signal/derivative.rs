//! Least-squares slope of the last N samples: the first-derivative FIR that gives dI/dt from current and dV/dt from speed.
//!
//! DATCOS never differentiates a signal twice: dV/dt comes from the speed in
//! one step, never from differencing a differenced speed, because each
//! differentiation multiplies the encoder quantisation noise by the sample
//! rate.

/// Default slope window at the 1 kHz node rate.
///
/// With 5000 ticks per turn on a 0.05 m radius wheel one tick is 62.8 µm, so
/// a speed taken as ticks per millisecond moves in steps of `q = 0.0628 m/s`.
/// Differentiating that over a short window is pure quantisation noise: the
/// speed error is a difference of two position errors of at most half a tick,
/// and the least-squares slope over N samples turns it into a dV/dt error of at
/// most `q / dt * 12 / (N (N + 1))`:
///
/// | N  | worst quantisation error | delay (N-1)/2 |
/// |----|--------------------------|---------------|
/// | 8  | 10.5 m/s²                | 3.5 ms        |
/// | 16 | 2.8 m/s²                 | 7.5 ms        |
/// | 24 | 1.26 m/s²                | 11.5 ms       |
/// | 32 | 0.71 m/s²                | 15.5 ms       |
///
/// 24 keeps the worst case near the 1 m/s² of a gentle ramp (typical error is
/// a fifth of that) while the 11.5 ms delay stays well under the tens of
/// milliseconds a slip takes to build up.
pub const DERIVATIVE_WINDOW: usize = 24;

/// The slope estimator with the [`DERIVATIVE_WINDOW`] window.
pub type DefaultSlopeEstimator = SlopeEstimator<DERIVATIVE_WINDOW>;

/// Least-squares slope (signal units per second) of the last `N` samples of
/// each of `C` signals sampled together.
///
/// This is the Savitzky-Golay first-derivative FIR of a straight-line fit:
/// weights `c_k = k - (N-1)/2` over the window, normalised by
/// `sum c_k^2 = N (N^2 - 1) / 12`. It is exact on ramps and its output refers
/// to the centre of the window, [`Self::delay_samples`] samples back.
///
/// The fit's moment `sum c_k x_k` and the window's sum are kept as running
/// sums in `f64` (a new sample changes the moment by
/// `(N-1)/2 x_oldest + (N+1)/2 x_new - sum`), so a sample costs a few
/// operations whatever `N`; every [`RESYNC_SAMPLES`] samples both are summed
/// afresh, so rounding cannot build up over a long run. Signals taken in
/// the same sample share the window's index, the period and the resync, so
/// a pipeline's three slopes cost one bookkeeping.
#[derive(Debug, Clone)]
pub struct SlopeEstimator<const N: usize, const C: usize = 1> {
    /// Each slot holds one sample of every signal, widened once as it comes
    /// in (exactly: every `f32` is an `f64`).
    history: [[f64; C]; N],
    /// Slot the next sample goes into; also the oldest sample.
    next: usize,
    /// Last valid sample period, 0 until one has been seen.
    dt_s: f32,
    /// `1 / (sum c_k^2 dt)` for that period, 0 until there is one (slopes
    /// 0): a node's FPU has no `f64` division, so it is taken once a
    /// period, not once a sample.
    scale: f64,
    /// False until the signal's first finite sample has filled its window.
    primed: [bool; C],
    /// Whether every signal is primed, the one test of the usual sample.
    all_primed: bool,
    /// `sum c_k x_k` over each signal's window.
    moment: [f64; C],
    /// `sum x_k` over each signal's window.
    sum: [f64; C],
    /// Samples until the sums are taken afresh.
    until_resync: u32,
}

/// Samples between two fresh summations of a slope's running sums.
pub const RESYNC_SAMPLES: u32 = 1024;

/// Centred sample offsets `k - (N-1)/2`, oldest first; half-integers, so
/// exact in `f32`.
const fn centred_offsets<const N: usize>() -> [f32; N] {
    let mut offsets = [0.0; N];
    let mut k = 0;
    while k < N {
        offsets[k] = k as f32 - (N - 1) as f32 / 2.0;
        k += 1;
    }
    offsets
}

impl<const N: usize> SlopeEstimator<N> {
    /// Pushes sample `x`, taken `dt_s` seconds after the previous one, and
    /// returns the slope in units per second (see [`Self::step_all`]).
    #[inline]
    pub fn step(&mut self, x: f32, dt_s: f32) -> f32 {
        let [slope] = self.step_all([x], dt_s);
        slope
    }

    /// Fills the window with `value` (slope zero from here). A non-finite
    /// `value` returns the estimator to its unprimed state.
    pub fn reset(&mut self, value: f32) {
        self.reset_signal(0, value);
        self.next = 0;
        self.until_resync = RESYNC_SAMPLES;
    }
}

impl<const N: usize, const C: usize> SlopeEstimator<N, C> {
    /// Fit weights before the `1 / (sum c_k^2 dt)` scale, oldest sample first.
    const OFFSETS: [f32; N] = centred_offsets::<N>();
    /// `sum c_k^2`, the normalisation of the fit.
    const SUM_SQUARED_OFFSETS: f32 = ((N - 1) * N * (N + 1)) as f32 / 12.0;

    /// An estimator whose windows are each filled by their signal's first
    /// finite sample, so a signal that starts away from zero does not read
    /// as a huge slope.
    pub fn new() -> Self {
        const { assert!(N >= 2, "a slope needs at least two samples") };
        Self {
            history: [[0.0; C]; N],
            next: 0,
            dt_s: 0.0,
            scale: 0.0,
            primed: [false; C],
            all_primed: false,
            moment: [0.0; C],
            sum: [0.0; C],
            until_resync: RESYNC_SAMPLES,
        }
    }

    /// Fills signal `signal`'s window with `value`; a non-finite `value`
    /// leaves it unprimed.
    fn reset_signal(&mut self, signal: usize, value: f32) {
        self.primed[signal] = value.is_finite();
        self.all_primed = self.primed == [true; C];
        let value = if self.primed[signal] { value } else { 0.0 };
        for slot in &mut self.history {
            slot[signal] = f64::from(value);
        }
        self.moment[signal] = 0.0;
        self.sum[signal] = f64::from(value) * N as f64;
    }

    /// Pushes one sample of each signal, taken `dt_s` seconds after the
    /// previous ones, and returns their slopes in units per second. The fit
    /// assumes uniform sampling at `dt_s`. A non-finite sample repeats that
    /// signal's previous one (its slope is 0 until it has had a finite
    /// one); a non-finite or non-positive `dt_s` reuses the last valid
    /// period (slopes 0 until there is one).
    #[inline]
    pub fn step_all(&mut self, xs: [f32; C], dt_s: f32) -> [f32; C] {
        if dt_s.is_finite() && dt_s > 0.0 {
            self.set_period(dt_s);
        }
        let all_finite = xs.iter().fold(true, |finite, x| finite & x.is_finite());
        let xs = if all_finite && self.all_primed {
            xs
        } else {
            self.admit(xs)
        };
        self.push(xs)
    }

    /// [`Self::step_all`] at the period of the last
    /// [`Self::set_period`], for samples the caller has already held
    /// finite, as the pipeline admits them.
    #[inline]
    pub(crate) fn step_all_finite(&mut self, xs: [f32; C]) -> [f32; C] {
        debug_assert!(xs.iter().all(|x| x.is_finite()), "{xs:?}");
        debug_assert!(self.dt_s > 0.0, "{}", self.dt_s);
        let xs = if self.all_primed { xs } else { self.admit(xs) };
        self.push(xs)
    }

    /// Takes `dt_s` (positive) as the sample period from now on.
    #[inline]
    pub(crate) fn set_period(&mut self, dt_s: f32) {
        if dt_s.to_bits() != self.dt_s.to_bits() {
            self.dt_s = dt_s;
            self.scale = 1.0 / (f64::from(Self::SUM_SQUARED_OFFSETS) * f64::from(dt_s));
        }
    }

    /// Pushes admitted samples into the windows and returns the slopes.
    #[inline]
    fn push(&mut self, xs: [f32; C]) -> [f32; C] {
        let slot = self.next;
        let half = (N - 1) as f64 / 2.0;
        for (signal, &x) in xs.iter().enumerate() {
            let x = f64::from(x);
            let oldest = self.history[slot][signal];
            self.history[slot][signal] = x;
            self.sum[signal] += x - oldest;
            self.moment[signal] += half * oldest + (half + 1.0) * x - self.sum[signal];
        }
        self.next = if slot + 1 == N { 0 } else { slot + 1 };
        self.until_resync -= 1;
        if self.until_resync == 0 {
            self.resync();
        }
        let mut slopes = [0.0; C];
        for (slope, moment) in slopes.iter_mut().zip(&self.moment) {
            *slope = (moment * self.scale) as f32;
        }
        slopes
    }

    /// The samples to push when one is not finite or a signal is not yet
    /// primed: a signal's first finite sample fills its window, a
    /// non-finite one repeats the signal's previous sample, or pushes 0
    /// into a window still all zeros (slope 0) until it is primed.
    #[cold]
    fn admit(&mut self, xs: [f32; C]) -> [f32; C] {
        let previous = if self.next == 0 { N - 1 } else { self.next - 1 };
        let mut admitted = xs;
        for (signal, x) in admitted.iter_mut().enumerate() {
            if !x.is_finite() {
                *x = if self.primed[signal] {
                    // Narrowed back exactly: it came in as an `f32`.
                    self.history[previous][signal] as f32
                } else {
                    0.0
                };
            } else if !self.primed[signal] {
                self.reset_signal(signal, *x);
            }
        }
        admitted
    }

    /// Sums the windows afresh: once in [`RESYNC_SAMPLES`], so kept out of
    /// line to let the per-sample path inline.
    #[cold]
    #[inline(never)]
    fn resync(&mut self) {
        let (newer, older) = self.history.split_at(self.next);
        for signal in 0..C {
            let window = older.iter().chain(newer).map(|slot| slot[signal]);
            self.moment[signal] = window
                .clone()
                .zip(Self::OFFSETS.iter())
                .map(|(sample, &offset)| f64::from(offset) * sample)
                .sum();
            self.sum[signal] = window.sum();
        }
        self.until_resync = RESYNC_SAMPLES;
    }

    /// How far back (in samples) the estimated slope refers to: the centre
    /// of the window, `(N-1)/2`.
    pub fn delay_samples() -> f32 {
        (N - 1) as f32 / 2.0
    }
}

impl<const N: usize, const C: usize> Default for SlopeEstimator<N, C> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::TAU;

    const DT_S: f32 = 0.001;
    const N: usize = DERIVATIVE_WINDOW;

    /// Sum of `|c_k|` over the window, for error bounds.
    fn sum_abs_offsets() -> f64 {
        (0..N)
            .map(|k| (k as f64 - (N - 1) as f64 / 2.0).abs())
            .sum()
    }

    fn sum_squared_offsets() -> f64 {
        ((N - 1) * N * (N + 1)) as f64 / 12.0
    }

    #[test]
    fn exact_slope_on_ramp_after_window() {
        let slope = 2.0_f64;
        let mut est = DefaultSlopeEstimator::new();
        let mut max_err = 0.0_f64;
        for n in 0..2000 {
            let x = (0.5 + slope * f64::from(n) * f64::from(DT_S)) as f32;
            let y = f64::from(est.step(x, DT_S));
            if n >= N as i32 - 1 {
                max_err = max_err.max((y - slope).abs());
            }
        }
        // Only f32 rounding of samples up to 4.5: eps * 4.5 * sum|c| / (S dt).
        let bound = f64::from(f32::EPSILON) * 4.5 * sum_abs_offsets()
            / (sum_squared_offsets() * f64::from(DT_S));
        assert!(max_err <= bound, "{max_err} > {bound}");
        assert!(bound < 1e-4);
    }

    #[test]
    fn ramp_from_reset_is_exact_on_first_full_window() {
        let mut est = SlopeEstimator::<16>::new();
        est.reset(0.0);
        let mut y = 0.0;
        for n in 1..=16 {
            y = est.step(n as f32 * 0.25, 0.01);
        }
        assert!((y - 25.0).abs() < 1e-4, "{y}");
        assert_eq!(SlopeEstimator::<16>::delay_samples(), 7.5);
    }

    #[test]
    fn zero_on_constant_and_first_sample_primes() {
        let mut est = DefaultSlopeEstimator::new();
        // Starting at 3 m/s must not read as a 3000 m/s² jump from zero.
        for _ in 0..3 * N {
            assert_eq!(est.step(3.0, DT_S), 0.0);
        }
        est.reset(-7.25);
        assert_eq!(est.step(-7.25, DT_S), 0.0);
    }

    #[test]
    fn sine_slope_matches_delayed_derivative() {
        let amplitude = 1.0_f64;
        let freq_hz = 5.0_f64;
        let omega = TAU * freq_hz;
        let dt = f64::from(DT_S);
        let delay_s = f64::from(DefaultSlopeEstimator::delay_samples()) * dt;
        // A straight-line fit to a sine window sees slope
        // A w cos(w t_c) * G, G = sum c sin(w c dt) / (w dt sum c^2) < 1
        // (about 1 - (w N dt)^2 / 40 = 1.4 % low here); nothing else differs
        // but f32 rounding.
        let gain: f64 = (0..N)
            .map(|k| {
                let c = k as f64 - (N - 1) as f64 / 2.0;
                c * (omega * c * dt).sin()
            })
            .sum::<f64>()
            / (omega * dt * sum_squared_offsets());
        assert!(gain < 1.0 && gain > 0.98, "{gain}");
        let rounding = 1e-4 * amplitude * omega;
        let tolerance = (1.0 - gain) * amplitude * omega + rounding;

        let mut est = DefaultSlopeEstimator::new();
        for n in 0..1000 {
            let t = f64::from(n) * dt;
            let y = f64::from(est.step((amplitude * (omega * t).sin()) as f32, DT_S));
            if n >= N as i32 - 1 {
                let analytic = amplitude * omega * (omega * (t - delay_s)).cos();
                assert!(
                    (y - analytic).abs() <= tolerance,
                    "n {n}: {y} vs {analytic}"
                );
                assert!((y - gain * analytic).abs() <= rounding, "n {n}: {y}");
            }
        }
    }

    /// Encoder of the DATCOS wheel: 5000 ticks per turn, 0.05 m radius.
    const TICK_M: f64 = TAU * 0.05 / 5000.0;

    #[test]
    fn encoder_tick_ramp_stays_within_quantisation_bound() {
        // 1 m/s² from 0.5 m/s; position rounded to whole ticks, speed = ticks
        // per ms, i.e. steps of 0.0628 m/s.
        let accel = 1.0_f64;
        let dt = f64::from(DT_S);
        let speed_step = TICK_M / dt;
        assert!((speed_step - 0.0628).abs() < 1e-4);
        let ticks = |t: f64| ((0.5 * t + 0.5 * accel * t * t) / TICK_M).round();
        // Speed error is q (e_k - e_{k-1}), |e| <= 1/2: the fit weighs it by
        // at most (N - 1) ticks in total.
        let bound = speed_step * (N - 1) as f64 / (sum_squared_offsets() * dt);
        assert!((bound - 1.256).abs() < 1e-3, "{bound}");

        let mut est = DefaultSlopeEstimator::new();
        let (mut worst, mut sum, mut count) = (0.0_f64, 0.0, 0.0);
        for n in 1..3000 {
            let t = f64::from(n) * dt;
            let speed = (ticks(t) - ticks(t - dt)) * TICK_M / dt;
            let y = f64::from(est.step(speed as f32, DT_S));
            if n > N as i32 {
                worst = worst.max((y - accel).abs());
                sum += y;
                count += 1.0;
            }
        }
        assert!(worst <= bound + 1e-3, "{worst} > {bound}");
        assert!(
            (sum / count - accel).abs() < 0.02,
            "biased: {}",
            sum / count
        );
    }

    #[test]
    fn staircase_speed_stays_within_quantisation_bound() {
        // Speed itself rounded to 0.0628 m/s steps: each sample may be off by
        // q/2 independently, so the bound is q/2 * sum|c| / (S dt) = 3.9 m/s².
        let accel = 1.0_f64;
        let dt = f64::from(DT_S);
        let q = TICK_M / dt;
        let bound = 0.5 * q * sum_abs_offsets() / (sum_squared_offsets() * dt);
        let mut est = DefaultSlopeEstimator::new();
        let mut worst = 0.0_f64;
        for n in 0..3000 {
            let speed = q * ((0.5 + accel * f64::from(n) * dt) / q).round();
            let y = f64::from(est.step(speed as f32, DT_S));
            if n >= N as i32 {
                worst = worst.max((y - accel).abs());
            }
        }
        assert!(worst <= bound + 1e-3, "{worst} > {bound}");
    }

    #[test]
    fn bad_samples_and_periods_do_not_poison() {
        let mut est = DefaultSlopeEstimator::new();
        assert_eq!(est.step(f32::NAN, DT_S), 0.0);
        assert_eq!(est.step(1.0, f32::NAN), 0.0);
        let mut y = 0.0;
        for n in 1..=N {
            let dt = if n % 5 == 0 { -1.0 } else { DT_S };
            let x = if n % 7 == 0 {
                f32::INFINITY
            } else {
                1.0 + n as f32 * 0.001
            };
            y = est.step(x, dt);
            assert!(y.is_finite());
        }
        for n in 0..N {
            y = est.step(2.0 + n as f32 * 0.001, DT_S);
        }
        assert!((y - 1.0).abs() < 1e-3, "{y}");
    }
}
