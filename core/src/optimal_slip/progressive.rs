//! Progressive optimal-slip rule (eq. 19, Table 1) and its smoothed, clamped estimator.

use crate::math::Clamp as _;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;

/// Default `|A|` below which the rule holds the present slip (Table 1: 0.5).
pub const DEFAULT_SMALL_GRADIENT: f32 = 0.5;
/// Default `|A|` above which only the slip term acts (Table 1: 10000).
pub const DEFAULT_LARGE_GRADIENT: f32 = 10_000.0;
/// Default divisor of the gradient term `x = 2 A / scale` (Table 1: 10000).
pub const DEFAULT_GRADIENT_SCALE: f32 = 10_000.0;

/// Default smoothing time constant of the estimator, s.
pub const DEFAULT_TIME_CONSTANT_S: f32 = 0.2;
/// Default lower clamp of the estimate, slip (0: as the paper).
pub const DEFAULT_MIN_SLIP: f32 = 0.0;
/// Default upper clamp of the estimate, slip.
pub const DEFAULT_MAX_SLIP: f32 = 0.3;
/// Default estimate before any data and after a reset, slip.
pub const DEFAULT_INITIAL_SLIP: f32 = 0.1;

/// Gradient boundaries of Table 1.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProgressiveRegions {
    /// `|A|` up to this: `x = 0, y = 0` (hold the present slip), per unit slip.
    pub small_gradient: f32,
    /// `|A|` up to this: `x = 2 A / gradient_scale, y = ±S/2`; beyond: `x = 0, y = ±S/2`.
    pub large_gradient: f32,
    /// Divisor of the gradient term `x`, per unit slip.
    pub gradient_scale: f32,
}

impl Default for ProgressiveRegions {
    fn default() -> Self {
        Self {
            small_gradient: DEFAULT_SMALL_GRADIENT,
            large_gradient: DEFAULT_LARGE_GRADIENT,
            gradient_scale: DEFAULT_GRADIENT_SCALE,
        }
    }
}

/// Quadrant of the mu-lambda curve, from the signs of the slip `S` and the gradient `A`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum SlipRegion {
    /// Region 1: `S >= 0, A >= 0`, driving below the peak; the optimum is further out.
    DrivingStable = 1,
    /// Region 2: `S >= 0, A < 0`, driving past the peak; the optimum is below.
    DrivingUnstable = 2,
    /// Region 3: `S < 0, A >= 0`, braking below the peak.
    BrakingStable = 3,
    /// Region 4: `S < 0, A < 0`, braking past the peak.
    BrakingUnstable = 4,
}

impl SlipRegion {
    /// The paper's region number, 1 to 4.
    pub fn number(self) -> u8 {
        self as u8
    }
}

/// Result of the progressive rule: `optimal_slip = S (1 + x + y)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptimalSlip {
    /// Estimated optimal slip, same sign as the present slip.
    pub optimal_slip: f32,
    /// Quadrant the present operating point is in.
    pub region: SlipRegion,
    /// Gradient term `x`.
    pub x: f32,
    /// Slip term `y`.
    pub y: f32,
}

/// The progressive optimal-slip rule, eq. 19 with Table 1.
///
/// For `S >= 0` this is Table 1 to the letter. For braking (`S < 0`) the table's `y = ±S/2`
/// is read as `±|S|/2` so that regions 3 and 4 mirror 1 and 2 (`f(-S, A) = -f(S, A)`);
/// taken literally, a positive gradient would pull a braking slip towards zero.
/// On a boundary (`|A|` equal to 0.5 or 10000) the lower band applies. A NaN slip gives 0,
/// a NaN gradient counts as 0 (hold).
pub fn progressive_optimal_slip(
    present_slip: f32,
    gradient: f32,
    regions: &ProgressiveRegions,
) -> OptimalSlip {
    let slip = if present_slip.is_finite() {
        present_slip
    } else {
        0.0
    };
    let gradient = if gradient.is_nan() { 0.0 } else { gradient };
    finite_rule(slip, gradient, regions)
}

/// [`progressive_optimal_slip`] of a finite slip and a gradient that is a
/// number.
fn finite_rule(slip: f32, gradient: f32, regions: &ProgressiveRegions) -> OptimalSlip {
    debug_assert!(slip.is_finite() && !gradient.is_nan(), "{slip} {gradient}");
    let stable = gradient >= 0.0;
    let region = match (slip >= 0.0, stable) {
        (true, true) => SlipRegion::DrivingStable,
        (true, false) => SlipRegion::DrivingUnstable,
        (false, true) => SlipRegion::BrakingStable,
        (false, false) => SlipRegion::BrakingUnstable,
    };
    let magnitude = gradient.abs();
    let toward_optimum = if stable { 1.0 } else { -1.0 };
    let (x, y) = if magnitude <= regions.small_gradient {
        (0.0, 0.0)
    } else if magnitude <= regions.large_gradient {
        let x = 2.0 * gradient / regions.gradient_scale;
        (
            if x.is_finite() { x } else { 0.0 },
            toward_optimum * slip.abs() / 2.0,
        )
    } else {
        (0.0, toward_optimum * slip.abs() / 2.0)
    };
    OptimalSlip {
        optimal_slip: slip * (1.0 + x + y),
        region,
        x,
        y,
    }
}

/// Parameters of an [`OptimalSlipEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OptimalSlipParams {
    /// Table 1 boundaries.
    pub regions: ProgressiveRegions,
    /// First-order smoothing time constant, s; zero or less passes the rule through.
    pub time_constant_s: f32,
    /// Lower clamp, slip; raising it lets a robot at rest (zero slip) still build slip,
    /// which the multiplicative rule alone never allows.
    pub min_slip: f32,
    /// Upper clamp, slip.
    pub max_slip: f32,
    /// Estimate at start and after a reset, slip.
    pub initial_slip: f32,
}

impl Default for OptimalSlipParams {
    fn default() -> Self {
        Self {
            regions: ProgressiveRegions::default(),
            time_constant_s: DEFAULT_TIME_CONSTANT_S,
            min_slip: DEFAULT_MIN_SLIP,
            max_slip: DEFAULT_MAX_SLIP,
            initial_slip: DEFAULT_INITIAL_SLIP,
        }
    }
}

/// One estimator sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OptimalSlipOutput {
    /// Smoothed optimal slip magnitude, within `[min_slip, max_slip]`.
    pub optimal_slip: f32,
    /// The rule's instantaneous result before smoothing and clamping.
    pub rule: OptimalSlip,
    /// Whether the rule's magnitude was clamped this sample.
    pub clamped: bool,
}

/// Smooths the progressive rule over time and clamps it to `[min_slip, max_slip]`.
///
/// Works on magnitudes: the rule is odd in the slip, so braking gives the same magnitude
/// as driving and the caller applies the sign of travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimalSlipEstimator {
    params: OptimalSlipParams,
    optimal_slip: f32,
    /// The sample period the gain is for, s (NaN before the first).
    period_s: f32,
    /// How far a step moves the estimate toward its target at that period.
    gain: f32,
}

impl OptimalSlipEstimator {
    /// An estimator at `params.initial_slip` (clamped).
    pub fn new(params: OptimalSlipParams) -> Self {
        let mut estimator = Self {
            params,
            optimal_slip: 0.0,
            period_s: f32::NAN,
            gain: f32::NAN,
        };
        estimator.reset();
        estimator
    }

    /// The parameters in use.
    pub fn params(&self) -> &OptimalSlipParams {
        &self.params
    }

    /// Present smoothed estimate, slip.
    pub fn optimal_slip(&self) -> f32 {
        self.optimal_slip
    }

    /// Back to the initial estimate.
    pub fn reset(&mut self) {
        let initial = if self.params.initial_slip.is_finite() {
            self.params.initial_slip
        } else {
            0.0
        };
        self.optimal_slip = self.clamp(initial).0;
    }

    /// Advance by `dt_s` with the present slip ratio and the identified gradient.
    ///
    /// A non-finite or non-positive `dt_s` holds the estimate.
    pub fn step(&mut self, present_slip: f32, gradient: f32, dt_s: f32) -> OptimalSlipOutput {
        let rule = progressive_optimal_slip(present_slip, gradient, &self.params.regions);
        let valid_period = dt_s.is_finite() && dt_s > 0.0;
        if valid_period && dt_s.to_bits() != self.period_s.to_bits() {
            self.retime(dt_s);
        }
        self.follow(rule, valid_period)
    }

    /// Takes `dt_s` (positive) as the sample period of the steps to come:
    /// the smoothing's gain is worked out once for it.
    pub(crate) fn retime(&mut self, dt_s: f32) {
        let tau_s = self.params.time_constant_s;
        self.period_s = dt_s;
        // tau NaN or not positive: pass through.
        self.gain = if tau_s > 0.0 {
            -(-dt_s / tau_s).exp_m1()
        } else {
            1.0
        };
    }

    /// [`Self::step`] at the period of the last [`Self::retime`], for a
    /// finite slip and a finite gradient, as the pipeline computes them
    /// from admitted samples.
    pub(crate) fn step_finite(&mut self, present_slip: f32, gradient: f32) -> OptimalSlipOutput {
        debug_assert!(self.period_s > 0.0, "{}", self.period_s);
        let rule = finite_rule(present_slip, gradient, &self.params.regions);
        self.follow(rule, true)
    }

    /// Moves the estimate a step toward the rule's target, or holds it.
    #[inline]
    fn follow(&mut self, rule: OptimalSlip, moves: bool) -> OptimalSlipOutput {
        let (target, clamped) = self.clamp(rule.optimal_slip.abs());
        if moves {
            self.optimal_slip += self.gain * (target - self.optimal_slip);
        }
        OptimalSlipOutput {
            optimal_slip: self.optimal_slip,
            rule,
            clamped,
        }
    }

    /// Clamp without panicking on odd bounds: `max_slip` wins over `min_slip`, NaN bounds
    /// are ignored, and a NaN bound set gives 0.
    fn clamp(&self, slip: f32) -> (f32, bool) {
        let clamped = slip
            .at_least(self.params.min_slip)
            .at_most(self.params.max_slip)
            .at_least(0.0);
        let clamped = if clamped.is_finite() { clamped } else { 0.0 };
        (clamped, clamped != slip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: f32 = 0.2;

    fn check(slip: f32, gradient: f32, region: SlipRegion, x: f32, y: f32) {
        let r = progressive_optimal_slip(slip, gradient, &ProgressiveRegions::default());
        assert_eq!(r.region, region, "{slip} {gradient}");
        assert!((r.x - x).abs() < 1e-7, "x {} vs {x}", r.x);
        assert!((r.y - y).abs() < 1e-7, "y {} vs {y}", r.y);
        let optimal = slip * (1.0 + x + y);
        assert!(
            (r.optimal_slip - optimal).abs() < 1e-7,
            "{} vs {optimal}",
            r.optimal_slip
        );
    }

    #[test]
    fn region_1_small_gradient_holds_the_slip() {
        check(S, 0.3, SlipRegion::DrivingStable, 0.0, 0.0);
        check(S, 0.5, SlipRegion::DrivingStable, 0.0, 0.0);
        check(S, 0.0, SlipRegion::DrivingStable, 0.0, 0.0);
        let r = progressive_optimal_slip(S, 0.3, &ProgressiveRegions::default());
        assert_eq!(r.optimal_slip, S);
    }

    #[test]
    fn region_1_mid_gradient_uses_both_terms() {
        // x = 2A/10000, y = S/2: 0.2 * (1 + 0.006 + 0.1) = 0.2212.
        check(S, 30.0, SlipRegion::DrivingStable, 0.006, 0.1);
        let r = progressive_optimal_slip(S, 30.0, &ProgressiveRegions::default());
        assert!((r.optimal_slip - 0.2212).abs() < 1e-6);
        check(S, 5000.0, SlipRegion::DrivingStable, 1.0, 0.1);
        check(S, 10_000.0, SlipRegion::DrivingStable, 2.0, 0.1);
    }

    #[test]
    fn region_1_large_gradient_uses_the_slip_term_only() {
        check(S, 10_001.0, SlipRegion::DrivingStable, 0.0, 0.1);
        check(S, f32::INFINITY, SlipRegion::DrivingStable, 0.0, 0.1);
    }

    #[test]
    fn region_2_small_gradient_holds_the_slip() {
        check(S, -0.3, SlipRegion::DrivingUnstable, 0.0, 0.0);
        check(S, -0.5, SlipRegion::DrivingUnstable, 0.0, 0.0);
    }

    #[test]
    fn region_2_mid_gradient_lowers_the_slip() {
        // x = 2A/10000 = -0.006, y = -S/2: 0.2 * (1 - 0.006 - 0.1) = 0.1788.
        check(S, -30.0, SlipRegion::DrivingUnstable, -0.006, -0.1);
        let r = progressive_optimal_slip(S, -30.0, &ProgressiveRegions::default());
        assert!((r.optimal_slip - 0.1788).abs() < 1e-6);
        assert!(r.optimal_slip < S);
    }

    #[test]
    fn region_2_large_gradient_uses_the_slip_term_only() {
        check(S, -20_000.0, SlipRegion::DrivingUnstable, 0.0, -0.1);
    }

    #[test]
    fn regions_3_and_4_mirror_driving() {
        check(-S, 0.3, SlipRegion::BrakingStable, 0.0, 0.0);
        check(-S, 30.0, SlipRegion::BrakingStable, 0.006, 0.1);
        check(-S, 20_000.0, SlipRegion::BrakingStable, 0.0, 0.1);
        check(-S, -0.3, SlipRegion::BrakingUnstable, 0.0, 0.0);
        check(-S, -30.0, SlipRegion::BrakingUnstable, -0.006, -0.1);
        check(-S, -20_000.0, SlipRegion::BrakingUnstable, 0.0, -0.1);
        let regions = ProgressiveRegions::default();
        for a in [-20_000.0, -30.0, -0.3, 0.0, 0.3, 30.0, 20_000.0] {
            let driving = progressive_optimal_slip(S, a, &regions).optimal_slip;
            let braking = progressive_optimal_slip(-S, a, &regions).optimal_slip;
            assert_eq!(braking, -driving, "A = {a}");
        }
    }

    #[test]
    fn region_numbers() {
        assert_eq!(SlipRegion::DrivingStable.number(), 1);
        assert_eq!(SlipRegion::DrivingUnstable.number(), 2);
        assert_eq!(SlipRegion::BrakingStable.number(), 3);
        assert_eq!(SlipRegion::BrakingUnstable.number(), 4);
    }

    #[test]
    fn nan_inputs_are_safe() {
        let regions = ProgressiveRegions::default();
        let r = progressive_optimal_slip(f32::NAN, 30.0, &regions);
        assert_eq!(r.optimal_slip, 0.0);
        let r = progressive_optimal_slip(S, f32::NAN, &regions);
        assert_eq!((r.optimal_slip, r.x, r.y), (S, 0.0, 0.0));
        let zero_scale = ProgressiveRegions {
            gradient_scale: 0.0,
            ..regions
        };
        assert!(
            progressive_optimal_slip(S, 30.0, &zero_scale)
                .optimal_slip
                .is_finite()
        );
    }

    #[test]
    fn estimator_smooths_with_its_time_constant() {
        let params = OptimalSlipParams::default();
        let mut estimator = OptimalSlipEstimator::new(params);
        assert_eq!(estimator.optimal_slip(), DEFAULT_INITIAL_SLIP);
        let dt_s = 1e-3;
        // Target 0.2 * 1.106 = 0.2212.
        let target = 0.2212;
        let n = (params.time_constant_s / dt_s).round() as usize;
        let mut out = estimator.step(S, 30.0, dt_s);
        assert!(
            out.optimal_slip > DEFAULT_INITIAL_SLIP && out.optimal_slip < 0.101,
            "{out:?}"
        );
        for _ in 1..n {
            out = estimator.step(S, 30.0, dt_s);
        }
        let expected = target + (DEFAULT_INITIAL_SLIP - target) * (-1.0f32).exp();
        assert!(
            (out.optimal_slip - expected).abs() < 1e-4,
            "{} vs {expected}",
            out.optimal_slip
        );
        assert!(!out.clamped);
        for _ in 0..10 * n {
            out = estimator.step(S, 30.0, dt_s);
        }
        assert!((out.optimal_slip - target).abs() < 1e-4);
        // A sample of noise barely moves it.
        let spike = estimator.step(0.29, -30.0, dt_s);
        assert!((spike.optimal_slip - target).abs() < 0.001);
    }

    #[test]
    fn estimator_clamps() {
        let params = OptimalSlipParams {
            time_constant_s: 0.0,
            ..OptimalSlipParams::default()
        };
        let mut estimator = OptimalSlipEstimator::new(params);
        let out = estimator.step(0.5, 30.0, 1e-3);
        assert!(out.clamped);
        assert_eq!(out.optimal_slip, DEFAULT_MAX_SLIP);
        assert!(out.rule.optimal_slip > DEFAULT_MAX_SLIP);
        // Braking gives the same magnitude, never a negative estimate.
        let out = estimator.step(-0.2, 30.0, 1e-3);
        assert!((out.optimal_slip - 0.2212).abs() < 1e-6);
        let out = estimator.step(0.0, 30.0, 1e-3);
        assert_eq!(out.optimal_slip, 0.0);
        // A floor keeps a robot at rest able to build slip.
        let floored = OptimalSlipParams {
            min_slip: 0.05,
            ..params
        };
        let mut estimator = OptimalSlipEstimator::new(floored);
        assert_eq!(estimator.step(0.0, 30.0, 1e-3).optimal_slip, 0.05);
        // Crossed or NaN bounds neither panic nor escape [0, max].
        for (min_slip, max_slip) in [(0.4, 0.2), (f32::NAN, 0.2), (0.1, f32::NAN), (-1.0, -0.5)] {
            let odd = OptimalSlipParams {
                min_slip,
                max_slip,
                ..params
            };
            let mut estimator = OptimalSlipEstimator::new(odd);
            let out = estimator.step(0.25, 30.0, 1e-3);
            assert!(
                out.optimal_slip.is_finite() && out.optimal_slip >= 0.0,
                "{odd:?}: {out:?}"
            );
            if max_slip.is_finite() {
                assert!(out.optimal_slip <= max_slip.max(0.0), "{odd:?}: {out:?}");
            }
        }
    }

    #[test]
    fn estimator_holds_on_bad_dt_and_resets() {
        let mut estimator = OptimalSlipEstimator::new(OptimalSlipParams::default());
        for dt_s in [0.0, -1e-3, f32::NAN, f32::INFINITY] {
            let out = estimator.step(S, 30.0, dt_s);
            assert_eq!(out.optimal_slip, DEFAULT_INITIAL_SLIP);
        }
        estimator.step(S, 30.0, 1.0);
        assert_ne!(estimator.optimal_slip(), DEFAULT_INITIAL_SLIP);
        estimator.reset();
        assert_eq!(estimator.optimal_slip(), DEFAULT_INITIAL_SLIP);
    }
}
