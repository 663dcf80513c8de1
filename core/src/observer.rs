//! The four-state slip observer of the DATCOS paper (Algorithm 1), with
//! dead-bands, a minimum dwell, reference gating by the paper's Table 1, and
//! the friction index `tcs_index` (the paper's DATCOSTCS).
//!
//! The observer works on the signs of dI/dt and dV/dt in the wheel's direction
//! of motion, never on a second derivative of speed:
//!
//! | dI/dt | dV/dt | state        |
//! |-------|-------|--------------|
//! | < 0   | > 0   | slipping     |
//! | > 0   | < 0   | adherence    |
//! | > 0   | > 0   | accelerating |
//! | < 0   | < 0   | braking      |
//!
//! and `steady` when either derivative lies inside its dead-band.
//!
//! # The friction index
//!
//! `tcs_index` is a continuous number in `[0, 1]`: 0 is full adherence, values
//! toward 1 mean the wheel has lost traction. Per sample the observer measures
//! how deep the (dI/dt, dV/dt) pair lies inside the slipping quadrant beyond
//! the dead-bands, each axis scaled by its `*_scale` threshold:
//!
//! ```text
//! depth    = sqrt( max(0, -dI' - db_I) / scale_I  *  max(0, dV' - db_V) / scale_V )
//! evidence = gate * (1 - exp(-depth))
//! index   += (evidence - index) * dt / (tau + dt)
//! ```
//!
//! where `'` marks values in the direction of motion and `gate` weighs how
//! likely the reference makes a slip (paper Table 1), judged on the reference
//! condition from before the evidence began (a fast condition is taken at
//! once, since a new reference step is exactly when slip begins): 1 for fast accelerations
//! and decelerations, `slow_gate_weight` for slow ones, `steady_gate_weight`
//! while the reference holds still. The index is therefore zero outside the
//! slipping quadrant and inside the dead-bands, grows monotonically with both
//! the current's fall and the speed's rise, approaches 1 only for extreme
//! slips, and decays with
//! time constant `index_tau_ms` once the evidence stops.

use crate::math::Clamp as _;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use serde::{Deserialize, Serialize};

use crate::thresholds::{DetectorDetail, ObserverThresholds};

/// Friction state of one wheel.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum WheelState {
    /// Current rises while speed falls: the wheel regains grip.
    Adherence,
    /// Current falls while speed rises: the wheel loses grip.
    Slipping,
    /// Current and speed rise together.
    Accelerating,
    /// Current and speed fall together.
    Braking,
    /// Either derivative lies inside its dead-band.
    #[default]
    Steady,
}

impl WheelState {
    /// All states, in wire order.
    pub const ALL: [Self; 5] = [
        Self::Adherence,
        Self::Slipping,
        Self::Accelerating,
        Self::Braking,
        Self::Steady,
    ];

    /// Algorithm 1 on the derivatives in the direction of motion.
    pub fn classify(di_dir: f32, dv_dir: f32, di_deadband: f32, dv_deadband: f32) -> Self {
        if !(di_dir.abs() > di_deadband && dv_dir.abs() > dv_deadband) {
            return Self::Steady;
        }
        match (di_dir > 0.0, dv_dir > 0.0) {
            (false, true) => Self::Slipping,
            (true, false) => Self::Adherence,
            (true, true) => Self::Accelerating,
            (false, false) => Self::Braking,
        }
    }

    /// Wire code (CAN and compact arrays).
    pub fn code(self) -> u8 {
        match self {
            Self::Adherence => 0,
            Self::Slipping => 1,
            Self::Accelerating => 2,
            Self::Braking => 3,
            Self::Steady => 4,
        }
    }

    /// Inverse of [`WheelState::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }
}

/// What the reference asks of the wheel (paper Table 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum RefCondition {
    /// Speed magnitude must grow quickly (rows 1a, 4b).
    FastAcceleration,
    /// Speed magnitude grows, nearly there (rows 1b, 4a).
    SlowAcceleration,
    /// Speed magnitude must shrink quickly (rows 2b, 3a).
    FastDeceleration,
    /// Speed magnitude shrinks, nearly there (rows 2a, 3b).
    SlowDeceleration,
    /// The reference holds and the wheel follows it.
    #[default]
    Constant,
}

impl RefCondition {
    /// Whether slip is most likely (the fast rows of Table 1).
    pub fn is_fast(self) -> bool {
        matches!(self, Self::FastAcceleration | Self::FastDeceleration)
    }

    /// Whether the wheel is asked to slow down.
    pub fn is_deceleration(self) -> bool {
        matches!(self, Self::FastDeceleration | Self::SlowDeceleration)
    }

    /// The row of the paper's Table 1 for this condition and reference sign.
    pub fn table_row(self, ref_mps: f32) -> Option<&'static str> {
        let forward = ref_mps >= 0.0;
        Some(match (self, forward) {
            (Self::FastAcceleration, true) => "1a",
            (Self::SlowAcceleration, true) => "1b",
            (Self::SlowDeceleration, true) => "2a",
            (Self::FastDeceleration, true) => "2b",
            (Self::FastDeceleration, false) => "3a",
            (Self::SlowDeceleration, false) => "3b",
            (Self::SlowAcceleration, false) => "4a",
            (Self::FastAcceleration, false) => "4b",
            (Self::Constant, _) => return None,
        })
    }

    /// Classifies the reference. `ref_rate_mps2` is the reference's smoothed
    /// rate of change; the sign of the speed's curvature, which the paper
    /// reads off Table 1, is estimated from the tracking error and that rate
    /// instead of by differentiating the measured speed twice.
    pub fn classify(
        ref_mps: f32,
        ref_rate_mps2: f32,
        speed_mps: f32,
        t: &ObserverThresholds,
        d: &DetectorDetail,
    ) -> Self {
        let direction = direction_of(ref_mps, speed_mps);
        if direction == 0.0 {
            return Self::Constant;
        }
        let error_dir = direction * (ref_mps - speed_mps);
        let rate_dir = direction * ref_rate_mps2;
        // Where the wheel must be shortly: error now plus the reference's drift.
        let demand = error_dir + rate_dir * d.ref_lookahead_s;
        if demand.abs() < t.fast_error_mps * d.constant_band_share
            && rate_dir.abs() < t.fast_ref_accel_mps2
        {
            return Self::Constant;
        }
        let fast = error_dir.abs() >= t.fast_error_mps || rate_dir.abs() >= t.fast_ref_accel_mps2;
        match (demand > 0.0, fast) {
            (true, true) => Self::FastAcceleration,
            (true, false) => Self::SlowAcceleration,
            (false, true) => Self::FastDeceleration,
            (false, false) => Self::SlowDeceleration,
        }
    }

    /// The slip-evidence weight of this condition.
    pub fn gate_weight(self, t: &ObserverThresholds) -> f32 {
        match self {
            Self::FastAcceleration | Self::FastDeceleration => 1.0,
            Self::SlowAcceleration | Self::SlowDeceleration => t.slow_gate_weight,
            Self::Constant => t.steady_gate_weight,
        }
    }
}

/// Speeds below this (m/s) have no direction of their own.
const DIRECTION_MIN_SPEED_MPS: f32 = 0.02;

/// +1 or -1 for the wheel's direction of motion: the reference's sign, or the
/// speed's when the reference is zero (braking to a stop); 0 at rest.
pub fn direction_of(ref_mps: f32, speed_mps: f32) -> f32 {
    if ref_mps.abs() > DIRECTION_MIN_SPEED_MPS {
        ref_mps.signum()
    } else if speed_mps.abs() > DIRECTION_MIN_SPEED_MPS {
        speed_mps.signum()
    } else {
        0.0
    }
}

/// What the observer needs per sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverInput {
    /// Filtered current derivative, A/s.
    pub di_a_per_s: f32,
    /// Filtered speed derivative, m/s^2.
    pub dv_mps2: f32,
    /// Filtered wheel speed, m/s.
    pub speed_mps: f32,
    /// Speed reference, m/s.
    pub ref_mps: f32,
    /// Smoothed rate of the reference, m/s^2.
    pub ref_rate_mps2: f32,
}

/// The observer's verdict with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserverOutput {
    /// State after the minimum dwell.
    pub state: WheelState,
    /// State of this sample alone, before the dwell.
    pub raw_state: WheelState,
    /// What the reference asks this sample (Table 1).
    pub ref_condition: RefCondition,
    /// What the reference asked when the wheel last showed no slip evidence:
    /// a slip changes the tracking error itself, so gating and the kind of a
    /// traction loss use the condition from before it began.
    pub gate_condition: RefCondition,
    /// +1 forward, -1 backward, 0 at rest.
    pub direction: f32,
    /// Slip evidence of this sample after gating, in [0, 1].
    pub evidence: f32,
    /// Gate weight applied to the evidence.
    pub gate_weight: f32,
    /// The friction index, in [0, 1].
    pub tcs_index: f32,
}

/// The slip observer of one wheel.
#[derive(Debug, Clone)]
pub struct SlipObserver {
    state: WheelState,
    candidate: WheelState,
    candidate_ms: f32,
    tcs_index: f32,
    gate_condition: RefCondition,
}

impl Default for SlipObserver {
    fn default() -> Self {
        Self::new()
    }
}

impl SlipObserver {
    /// A fresh observer in `steady` with a zero index.
    pub fn new() -> Self {
        Self {
            state: WheelState::Steady,
            candidate: WheelState::Steady,
            candidate_ms: 0.0,
            tcs_index: 0.0,
            gate_condition: RefCondition::Constant,
        }
    }

    /// The friction index after the last step.
    pub fn tcs_index(&self) -> f32 {
        self.tcs_index
    }

    /// Advances by one sample of `dt_s` seconds; a derivative that is not
    /// finite counts as zero.
    pub fn step(
        &mut self,
        input: &ObserverInput,
        t: &ObserverThresholds,
        d: &DetectorDetail,
        dt_s: f32,
    ) -> ObserverOutput {
        let finite_or_zero = |x: f32| if x.is_finite() { x } else { 0.0 };
        let input = ObserverInput {
            di_a_per_s: finite_or_zero(input.di_a_per_s),
            dv_mps2: finite_or_zero(input.dv_mps2),
            ..*input
        };
        self.step_finite(&input, t, d, dt_s)
    }

    /// [`Self::step`] for the finite derivatives the pipeline computes from
    /// admitted samples.
    pub(crate) fn step_finite(
        &mut self,
        input: &ObserverInput,
        t: &ObserverThresholds,
        d: &DetectorDetail,
        dt_s: f32,
    ) -> ObserverOutput {
        debug_assert!(input.di_a_per_s.is_finite() && input.dv_mps2.is_finite());
        let direction = direction_of(input.ref_mps, input.speed_mps);
        let di_dir = direction * input.di_a_per_s;
        let dv_dir = direction * input.dv_mps2;
        let raw_state =
            WheelState::classify(di_dir, dv_dir, t.di_deadband_a_per_s, t.dv_deadband_mps2);
        self.dwell(raw_state, t.min_dwell_ms, dt_s * 1000.0);

        let ref_condition =
            RefCondition::classify(input.ref_mps, input.ref_rate_mps2, input.speed_mps, t, d);
        let depth_evidence = slip_depth_evidence(di_dir, dv_dir, t);
        if depth_evidence == 0.0 || ref_condition.is_fast() {
            self.gate_condition = ref_condition;
        }
        let gate_weight = self.gate_condition.gate_weight(t);
        let evidence = gate_weight * depth_evidence;
        let alpha = dt_s / (t.index_tau_ms * 1e-3 + dt_s);
        self.tcs_index += (evidence - self.tcs_index) * alpha.within(0.0, 1.0);
        ObserverOutput {
            state: self.state,
            raw_state,
            ref_condition,
            gate_condition: self.gate_condition,
            direction,
            evidence,
            gate_weight,
            tcs_index: self.tcs_index,
        }
    }

    fn dwell(&mut self, raw: WheelState, min_dwell_ms: f32, dt_ms: f32) {
        if raw == self.state {
            self.candidate = raw;
            self.candidate_ms = 0.0;
            return;
        }
        if raw == self.candidate {
            self.candidate_ms += dt_ms;
        } else {
            self.candidate = raw;
            self.candidate_ms = dt_ms;
        }
        if self.candidate_ms >= min_dwell_ms {
            self.state = raw;
            self.candidate_ms = 0.0;
        }
    }
}

/// Ungated evidence in [0, 1] from the depth into the slipping quadrant.
pub fn slip_depth_evidence(di_dir: f32, dv_dir: f32, t: &ObserverThresholds) -> f32 {
    let current_fall = (-di_dir - t.di_deadband_a_per_s).at_least(0.0) / t.di_scale_a_per_s;
    let speed_rise = (dv_dir - t.dv_deadband_mps2).at_least(0.0) / t.dv_scale_mps2;
    let product = current_fall * speed_rise;
    if product == 0.0 {
        // Outside the quadrant, as most samples are: 1 - exp(-0) is 0.
        return 0.0;
    }
    1.0 - (-product.sqrt()).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thresholds() -> ObserverThresholds {
        ObserverThresholds::default()
    }

    /// One millisecond of `observer` with the default detector detail.
    fn step_1ms(
        observer: &mut SlipObserver,
        input: &ObserverInput,
        t: &ObserverThresholds,
    ) -> ObserverOutput {
        observer.step(input, t, &DetectorDetail::default(), 0.001)
    }

    fn input(di: f32, dv: f32, speed: f32, reference: f32, ref_rate: f32) -> ObserverInput {
        ObserverInput {
            di_a_per_s: di,
            dv_mps2: dv,
            speed_mps: speed,
            ref_mps: reference,
            ref_rate_mps2: ref_rate,
        }
    }

    #[test]
    fn algorithm_1_truth_table() {
        let cases = [
            (-50.0, 3.0, WheelState::Slipping),
            (50.0, -3.0, WheelState::Adherence),
            (50.0, 3.0, WheelState::Accelerating),
            (-50.0, -3.0, WheelState::Braking),
            (5.0, 3.0, WheelState::Steady),
            (-50.0, 0.1, WheelState::Steady),
            (0.0, 0.0, WheelState::Steady),
        ];
        for (di, dv, expected) in cases {
            assert_eq!(
                WheelState::classify(di, dv, 12.0, 0.5),
                expected,
                "dI {di} dV {dv}"
            );
        }
    }

    #[test]
    fn backward_motion_mirrors_the_table() {
        let t = thresholds();
        let mut observer = SlipObserver::new();
        // Driving backwards: speed grows more negative while current magnitude falls.
        let mut out = step_1ms(&mut observer, &input(50.0, -3.0, -1.0, -1.0, 0.0), &t);
        for _ in 0..10 {
            out = step_1ms(&mut observer, &input(50.0, -3.0, -1.0, -1.0, 0.0), &t);
        }
        assert_eq!(out.direction, -1.0);
        assert_eq!(out.state, WheelState::Slipping);
    }

    #[test]
    fn dwell_suppresses_chatter() {
        let t = thresholds();
        let mut observer = SlipObserver::new();
        // Alternating one-sample blips never last the 5 ms dwell.
        for k in 0..100 {
            let di = if k % 2 == 0 { -50.0 } else { 50.0 };
            let out = step_1ms(&mut observer, &input(di, 3.0, 1.0, 1.0, 0.0), &t);
            assert_eq!(out.state, WheelState::Steady, "sample {k}");
        }
        // A state that persists is adopted once the dwell has passed.
        let mut adopted_after = None;
        for k in 1..=20 {
            let out = step_1ms(&mut observer, &input(-50.0, 3.0, 1.0, 1.0, 0.0), &t);
            if out.state == WheelState::Slipping {
                adopted_after = Some(k);
                break;
            }
        }
        assert_eq!(adopted_after, Some(5));
    }

    #[test]
    fn table_1_conditions() {
        let t = thresholds();
        let c = |reference, rate, speed| {
            RefCondition::classify(reference, rate, speed, &t, &DetectorDetail::default())
        };
        assert_eq!(c(1.2, 0.0, 0.2), RefCondition::FastAcceleration);
        assert_eq!(c(1.2, 0.0, 0.2).table_row(1.2), Some("1a"));
        assert_eq!(c(1.2, 0.5, 1.1), RefCondition::SlowAcceleration);
        assert_eq!(c(1.2, 0.5, 1.1).table_row(1.2), Some("1b"));
        assert_eq!(c(0.3, 0.0, 1.2), RefCondition::FastDeceleration);
        assert_eq!(c(0.3, 0.0, 1.2).table_row(0.3), Some("2b"));
        assert_eq!(c(1.0, -0.5, 1.1), RefCondition::SlowDeceleration);
        assert_eq!(c(1.0, -0.5, 1.1).table_row(1.0), Some("2a"));
        assert_eq!(c(-0.3, 0.0, -1.2), RefCondition::FastDeceleration);
        assert_eq!(c(-0.3, 0.0, -1.2).table_row(-0.3), Some("3a"));
        assert_eq!(c(-1.0, 0.5, -1.1).table_row(-1.0), Some("3b"));
        assert_eq!(c(-1.2, -0.5, -1.1).table_row(-1.2), Some("4a"));
        assert_eq!(c(-1.2, 0.0, -0.2).table_row(-1.2), Some("4b"));
        assert_eq!(c(1.0, 0.0, 1.0), RefCondition::Constant);
        assert_eq!(c(0.0, 0.0, 0.0), RefCondition::Constant);
        // Braking to zero takes its direction from the speed.
        assert_eq!(c(0.0, 0.0, 1.2), RefCondition::FastDeceleration);
        // A fast reference ramp is fast even while the wheel still follows.
        assert_eq!(c(1.0, 4.0, 1.0), RefCondition::FastAcceleration);
    }

    #[test]
    fn index_is_zero_outside_the_slipping_quadrant() {
        let t = thresholds();
        for (di, dv) in [
            (50.0, 3.0),
            (50.0, -3.0),
            (-50.0, -3.0),
            (-5.0, 3.0),
            (-50.0, 0.2),
        ] {
            let mut observer = SlipObserver::new();
            for _ in 0..200 {
                step_1ms(&mut observer, &input(di, dv, 0.5, 1.5, 0.0), &t);
            }
            assert_eq!(observer.tcs_index(), 0.0, "dI {di} dV {dv}");
        }
    }

    #[test]
    fn index_grows_with_slip_depth_and_stays_below_one() {
        let t = thresholds();
        let mut last = 0.0;
        for scale in [0.25_f32, 0.5, 1.0, 2.0, 4.0] {
            let evidence = slip_depth_evidence(
                -(t.di_deadband_a_per_s + scale * t.di_scale_a_per_s),
                t.dv_deadband_mps2 + scale * t.dv_scale_mps2,
                &t,
            );
            assert!(
                evidence > last && evidence < 1.0,
                "scale {scale}: {evidence}"
            );
            last = evidence;
        }
        // Depth 1 on both axes is 1 - 1/e.
        let unit = slip_depth_evidence(
            -(t.di_deadband_a_per_s + t.di_scale_a_per_s),
            t.dv_deadband_mps2 + t.dv_scale_mps2,
            &t,
        );
        assert!((unit - (1.0 - (-1.0_f32).exp())).abs() < 1e-6);
    }

    #[test]
    fn index_settles_at_the_gated_evidence_and_decays_with_tau() {
        let t = thresholds();
        let slip = input(
            -(t.di_deadband_a_per_s + t.di_scale_a_per_s),
            t.dv_deadband_mps2 + t.dv_scale_mps2,
            0.3,
            1.5,
            0.0,
        );
        let mut observer = SlipObserver::new();
        let mut out = step_1ms(&mut observer, &slip, &t);
        assert_eq!(out.ref_condition, RefCondition::FastAcceleration);
        for _ in 0..300 {
            out = step_1ms(&mut observer, &slip, &t);
        }
        let expected = 1.0 - (-1.0_f32).exp();
        assert!((out.tcs_index - expected).abs() < 1e-3, "{}", out.tcs_index);
        // One time constant of zero evidence leaves about 1/e of it.
        let quiet = input(0.0, 0.0, 1.5, 1.5, 0.0);
        let steps = t.index_tau_ms as usize;
        for _ in 0..steps {
            out = step_1ms(&mut observer, &quiet, &t);
        }
        let ratio = out.tcs_index / expected;
        assert!(
            (ratio - (-1.0_f32).exp()).abs() < 0.03,
            "decayed to {ratio}"
        );
    }

    #[test]
    fn gate_weighs_evidence_by_reference_condition() {
        let t = thresholds();
        let (di, dv) = (
            -(t.di_deadband_a_per_s + t.di_scale_a_per_s),
            t.dv_deadband_mps2 + t.dv_scale_mps2,
        );
        let mut fast = SlipObserver::new();
        let mut still = SlipObserver::new();
        let mut fast_out = step_1ms(&mut fast, &input(di, dv, 0.3, 1.5, 0.0), &t);
        let mut still_out = step_1ms(&mut still, &input(di, dv, 1.0, 1.0, 0.0), &t);
        for _ in 0..300 {
            fast_out = step_1ms(&mut fast, &input(di, dv, 0.3, 1.5, 0.0), &t);
            still_out = step_1ms(&mut still, &input(di, dv, 1.0, 1.0, 0.0), &t);
        }
        assert_eq!(still_out.ref_condition, RefCondition::Constant);
        assert!((still_out.tcs_index / fast_out.tcs_index - t.steady_gate_weight).abs() < 1e-3);
    }

    #[test]
    fn non_finite_derivatives_do_not_poison_the_index() {
        let t = thresholds();
        let mut observer = SlipObserver::new();
        let out = step_1ms(
            &mut observer,
            &input(f32::NAN, f32::INFINITY, 1.0, 1.0, 0.0),
            &t,
        );
        assert_eq!(out.tcs_index, 0.0);
        assert_eq!(out.raw_state, WheelState::Steady);
    }

    #[test]
    fn state_codes_round_trip() {
        for state in WheelState::ALL {
            assert_eq!(WheelState::from_code(state.code()), Some(state));
        }
        assert_eq!(WheelState::from_code(9), None);
    }
}
