//! Disturbance observer estimating a wheel's driving (friction) force from current and speed.

use crate::config::{
    DEFAULT_GEAR_EFFICIENCY, DEFAULT_GEAR_RATIO, DEFAULT_ROBOT_MASS_KG,
    DEFAULT_ROTOR_INERTIA_KG_M2, DEFAULT_TORQUE_CONSTANT_NM_PER_A, DEFAULT_WHEEL_RADIUS_M,
};
use crate::math::Clamp as _;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;

/// Default force per amp at the tyre, N/A: `K_t * gear * efficiency / r` = 8.154 N/A.
pub const DEFAULT_FORCE_PER_AMP_N: f32 =
    DEFAULT_TORQUE_CONSTANT_NM_PER_A * DEFAULT_GEAR_RATIO * DEFAULT_GEAR_EFFICIENCY
        / DEFAULT_WHEEL_RADIUS_M;

/// Default mass seen by one wheel, kg: half the robot plus the rotor inertia reflected
/// through the gear to the tyre, `J * gear² / r²` (1.206 kg), so 16.206 kg in all.
pub const DEFAULT_NOMINAL_MASS_KG: f32 = DEFAULT_ROBOT_MASS_KG / 2.0
    + DEFAULT_ROTOR_INERTIA_KG_M2 * DEFAULT_GEAR_RATIO * DEFAULT_GEAR_RATIO
        / (DEFAULT_WHEEL_RADIUS_M * DEFAULT_WHEEL_RADIUS_M);

/// Default observer bandwidth, rad/s.
pub const DEFAULT_CUTOFF_RAD_S: f32 = 60.0;

/// Normal forces below this, N, are treated as a lifted wheel by [`mu_estimate`].
pub const MIN_NORMAL_FORCE_N: f32 = 1.0;

/// Parameters of a [`DisturbanceObserver`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceParams {
    /// Tyre force per motor amp, N/A (`K_t * gear * efficiency / wheel radius`).
    pub force_per_amp_n: f32,
    /// Nominal mass seen by one wheel, kg, including the reflected rotor inertia.
    pub nominal_mass_kg: f32,
    /// Observer low-pass bandwidth `g`, rad/s.
    pub cutoff_rad_s: f32,
}

impl Default for DisturbanceParams {
    fn default() -> Self {
        Self {
            force_per_amp_n: DEFAULT_FORCE_PER_AMP_N,
            nominal_mass_kg: DEFAULT_NOMINAL_MASS_KG,
            cutoff_rad_s: DEFAULT_CUTOFF_RAD_S,
        }
    }
}

/// One observer sample; `force_n == motor_force_n - inertial_force_n` exactly.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct DisturbanceOutput {
    /// Estimated driving (friction) force the ground exerts on the wheel, N.
    pub force_n: f32,
    /// Motor force `k_f * I`, low-passed at the observer bandwidth, N.
    pub motor_force_n: f32,
    /// Inertial force `M_n * dV/dt`, low-passed at the observer bandwidth, N.
    pub inertial_force_n: f32,
}

/// Classic disturbance observer with pseudo-derivative:
/// `F_hat = LPF_g(k_f I - M_n dV/dt)`, i.e. `z' = g (k_f I + g M_n V - z)`,
/// `F_hat = z - g M_n V`, so speed is never differentiated on its own.
///
/// Discretised exactly for current held over the sample and speed linear between samples,
/// which makes the filter `y += (1 - e^(-g dt)) (u - y)` on both terms with
/// `M_n dV/dt` taken over the sample. Its gain `(1 - e^(-g dt)) / dt` never exceeds `g`,
/// so noise is amplified no more than by the continuous observer, at any `dt_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceObserver {
    params: DisturbanceParams,
    previous_speed_mps: f32,
    started: bool,
    output: DisturbanceOutput,
    /// The sample period the gain is for, s (NaN before the first).
    period_s: f32,
    /// `1 - e^(-g dt)` at that period.
    gain: f32,
}

impl DisturbanceObserver {
    /// An observer at rest; the first sample only records the speed.
    pub fn new(params: DisturbanceParams) -> Self {
        Self {
            params,
            previous_speed_mps: 0.0,
            period_s: f32::NAN,
            gain: f32::NAN,
            started: false,
            output: DisturbanceOutput::default(),
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &DisturbanceParams {
        &self.params
    }

    /// Forget the estimate and restart from `speed_mps` (no inertial kick on the next step).
    pub fn reset(&mut self, speed_mps: f32) {
        self.output = DisturbanceOutput::default();
        self.previous_speed_mps = if speed_mps.is_finite() {
            speed_mps
        } else {
            0.0
        };
        self.started = speed_mps.is_finite();
    }

    /// Advance by `dt_s` with the motor current and the wheel's circumferential speed.
    ///
    /// Non-finite inputs, a non-positive `dt_s`, or finite inputs too large to filter leave
    /// the state untouched and return the previous output, so one bad sample cannot poison
    /// the filter.
    pub fn step(&mut self, current_a: f32, speed_mps: f32, dt_s: f32) -> DisturbanceOutput {
        if !(current_a.is_finite() && speed_mps.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return self.output;
        }
        if dt_s.to_bits() != self.period_s.to_bits() {
            self.retime(dt_s);
        }
        let before = *self;
        let output = self.step_finite(current_a, speed_mps);
        if output.motor_force_n.is_finite() && output.inertial_force_n.is_finite() {
            output
        } else {
            // Finite inputs too large to filter.
            *self = before;
            self.output
        }
    }

    /// Takes `dt_s` (positive) as the sample period of the steps to come:
    /// the filter's gain is worked out once for it.
    pub(crate) fn retime(&mut self, dt_s: f32) {
        let cutoff_rad_s = self.params.cutoff_rad_s.at_least(0.0);
        self.period_s = dt_s;
        self.gain = -(-cutoff_rad_s * dt_s).exp_m1();
    }

    /// [`Self::step`] at the period of the last [`Self::retime`], for
    /// inputs the caller has already held finite and within physical
    /// bounds, as the pipeline admits them, so that nothing computed from
    /// them can overflow.
    pub(crate) fn step_finite(&mut self, current_a: f32, speed_mps: f32) -> DisturbanceOutput {
        debug_assert!(current_a.is_finite() && speed_mps.is_finite() && self.period_s > 0.0);
        if !self.started {
            self.previous_speed_mps = speed_mps;
            self.started = true;
        }
        let (gain, dt_s) = (self.gain, self.period_s);
        let motor_force_n = self.params.force_per_amp_n * current_a;
        let inertial_force_n =
            self.params.nominal_mass_kg * (speed_mps - self.previous_speed_mps) / dt_s;
        self.previous_speed_mps = speed_mps;

        let motor = self.output.motor_force_n + gain * (motor_force_n - self.output.motor_force_n);
        let inertial =
            self.output.inertial_force_n + gain * (inertial_force_n - self.output.inertial_force_n);
        self.output = DisturbanceOutput {
            force_n: motor - inertial,
            motor_force_n: motor,
            inertial_force_n: inertial,
        };
        self.output
    }
}

/// Friction coefficient from driving and normal force (eq. 17).
///
/// A normal force below [`MIN_NORMAL_FORCE_N`] (lifted wheel) or non-finite inputs give `0`.
pub fn mu_estimate(force_n: f32, normal_force_n: f32) -> f32 {
    if !force_n.is_finite() {
        return 0.0;
    }
    finite_mu_estimate(force_n, normal_force_n)
}

/// [`mu_estimate`] of a finite force, as the pipeline's observer gives it:
/// finite too, since a normal force it divides by is at least
/// [`MIN_NORMAL_FORCE_N`].
pub(crate) fn finite_mu_estimate(force_n: f32, normal_force_n: f32) -> f32 {
    debug_assert!(force_n.is_finite(), "{force_n}");
    // False for a NaN too: one comparison.
    let loaded = normal_force_n >= MIN_NORMAL_FORCE_N;
    if !loaded {
        return 0.0;
    }
    force_n / normal_force_n
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f32 = 1e-3;

    /// Plant `M dV/dt = k_f I - F_ext`, integrated exactly for a constant force over a sample.
    struct Plant {
        speed_mps: f32,
    }

    impl Plant {
        fn step(&mut self, params: &DisturbanceParams, current_a: f32, external_n: f32) -> f32 {
            let accel_mps2 =
                (params.force_per_amp_n * current_a - external_n) / params.nominal_mass_kg;
            self.speed_mps += accel_mps2 * DT_S;
            self.speed_mps
        }
    }

    fn samples(duration_s: f32) -> usize {
        (duration_s / DT_S).round() as usize
    }

    #[test]
    fn default_constants_match_the_robot() {
        assert!((DEFAULT_FORCE_PER_AMP_N - 8.154).abs() < 1e-3);
        assert!((DEFAULT_NOMINAL_MASS_KG - 16.206).abs() < 1e-3);
    }

    #[test]
    fn converges_within_two_percent_after_five_time_constants() {
        let params = DisturbanceParams::default();
        let mut dob = DisturbanceObserver::new(params);
        let mut plant = Plant { speed_mps: 0.0 };
        let current_a = 2.0;
        let external_n = 10.0;
        dob.reset(0.0);
        let n = samples(5.0 / params.cutoff_rad_s);
        let mut out = DisturbanceOutput::default();
        for _ in 0..n {
            let v = plant.step(&params, current_a, external_n);
            out = dob.step(current_a, v, DT_S);
        }
        let rel = (out.force_n - external_n).abs() / external_n;
        assert!(
            rel < 0.02,
            "relative error {rel} after {n} samples: {out:?}"
        );
        assert_eq!(out.force_n, out.motor_force_n - out.inertial_force_n);
        // The robot accelerates, so the inertial term is what makes the estimate right.
        assert!(out.inertial_force_n > 0.2 * params.force_per_amp_n * current_a);
        // And it keeps converging.
        for _ in 0..n {
            let v = plant.step(&params, current_a, external_n);
            out = dob.step(current_a, v, DT_S);
        }
        assert!(
            (out.force_n - external_n).abs() / external_n < 1e-3,
            "{out:?}"
        );
    }

    #[test]
    fn force_step_is_tracked_with_time_constant_one_over_g() {
        let params = DisturbanceParams::default();
        let mut dob = DisturbanceObserver::new(params);
        let mut plant = Plant { speed_mps: 0.5 };
        dob.reset(0.5);
        let current_a = 3.0;
        for _ in 0..samples(1.0) {
            let v = plant.step(&params, current_a, 10.0);
            dob.step(current_a, v, DT_S);
        }
        // Step of the external force from 10 N to 14 N.
        let step_n = 4.0;
        let mut worst = 0.0f32;
        let mut at_tau = 0.0;
        let tau_samples = samples(1.0 / params.cutoff_rad_s);
        for k in 1..=samples(0.1) {
            let v = plant.step(&params, current_a, 10.0 + step_n);
            let out = dob.step(current_a, v, DT_S);
            let t_s = k as f32 * DT_S;
            let expected = 10.0 + step_n * (1.0 - (-params.cutoff_rad_s * t_s).exp());
            worst = worst.max((out.force_n - expected).abs());
            if k == tau_samples {
                at_tau = (out.force_n - 10.0) / step_n;
            }
        }
        // First order: the ideal response within 1 % of the step everywhere.
        assert!(worst < 0.01 * step_n, "worst deviation {worst} N");
        let expected_at_tau = 1.0 - (-params.cutoff_rad_s * tau_samples as f32 * DT_S).exp();
        assert!(
            (at_tau - expected_at_tau).abs() < 0.01,
            "{at_tau} vs {expected_at_tau}"
        );
        assert!((at_tau - (1.0 - (-1.0f32).exp())).abs() < 0.02, "{at_tau}");
    }

    #[test]
    fn constant_speed_gives_motor_force() {
        let params = DisturbanceParams::default();
        let mut dob = DisturbanceObserver::new(params);
        let mut out = DisturbanceOutput::default();
        for _ in 0..samples(0.5) {
            out = dob.step(1.5, 1.2, DT_S);
        }
        assert!(
            (out.force_n - 1.5 * params.force_per_amp_n).abs() < 1e-3,
            "{out:?}"
        );
        assert!(out.inertial_force_n.abs() < 1e-6);
    }

    #[test]
    fn first_sample_and_reset_give_no_inertial_kick() {
        let mut dob = DisturbanceObserver::new(DisturbanceParams::default());
        let out = dob.step(0.0, 2.0, DT_S);
        assert_eq!(out.inertial_force_n, 0.0);
        dob.step(0.0, 2.0, DT_S);
        dob.reset(-1.0);
        let out = dob.step(0.0, -1.0, DT_S);
        assert_eq!(out, DisturbanceOutput::default());
    }

    #[test]
    fn nan_inputs_do_not_poison_the_estimate() {
        let params = DisturbanceParams::default();
        let mut dob = DisturbanceObserver::new(params);
        let mut out = DisturbanceOutput::default();
        for k in 0..samples(0.5) {
            let (current_a, speed_mps, dt_s) = match k % 50 {
                7 => (f32::NAN, 1.0, DT_S),
                8 => (1.0, f32::NAN, DT_S),
                9 => (1.0, 1.0, f32::NAN),
                10 => (1.0, 1.0, 0.0),
                11 => (f32::INFINITY, 1.0, DT_S),
                _ => (1.0, 1.0, DT_S),
            };
            out = dob.step(current_a, speed_mps, dt_s);
            assert!(out.force_n.is_finite(), "sample {k}");
        }
        assert!(
            (out.force_n - params.force_per_amp_n).abs() < 1e-3,
            "{out:?}"
        );
    }

    #[test]
    fn mu_is_force_over_normal_force_and_guarded() {
        assert!((mu_estimate(60.0, 150.0) - 0.4).abs() < 1e-6);
        assert!((mu_estimate(-30.0, 150.0) + 0.2).abs() < 1e-6);
        assert_eq!(mu_estimate(10.0, 0.0), 0.0);
        assert_eq!(mu_estimate(10.0, -5.0), 0.0);
        assert_eq!(mu_estimate(10.0, 0.5), 0.0);
        assert_eq!(mu_estimate(10.0, f32::NAN), 0.0);
        assert_eq!(mu_estimate(f32::NAN, 100.0), 0.0);
        assert_eq!(mu_estimate(f32::INFINITY, 100.0), 0.0);
    }
}
