//! Centre-of-gravity shift: eq. 15-16 normal forces and the arm's PD slip-balancing law (Fig. 6).

#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
/// Default mass of the robot without the moving arm, kg.
pub const DEFAULT_BODY_MASS_KG: f32 = 26.0;
/// Default mass of the moving arm, kg.
pub const DEFAULT_ARM_MASS_KG: f32 = 4.0;
/// Default distance between the wheels' contact points `a`, m.
pub const DEFAULT_TRACK_WIDTH_M: f32 = 0.4;
/// Default distance of the arm's centre of mass from its pivot `x`, m.
pub const DEFAULT_ARM_DISTANCE_M: f32 = 0.3;
/// Default gravitational acceleration, m/s².
pub const DEFAULT_GRAVITY_MPS2: f32 = 9.81;

/// Default proportional gain, rad of arm per unit slip error.
pub const DEFAULT_KP_RAD: f32 = 5.0;
/// Default derivative gain, rad of arm per unit slip error per second (rad s).
pub const DEFAULT_KD_RAD_S: f32 = 0.05;
/// Default time constant of the derivative's low-pass, s.
pub const DEFAULT_DERIVATIVE_TIME_CONSTANT_S: f32 = 0.02;
/// Default arm angle limit either side of centre, rad.
pub const DEFAULT_MAX_ANGLE_RAD: f32 = 1.0;
/// Default arm rate limit, rad/s.
pub const DEFAULT_MAX_RATE_RAD_S: f32 = 2.0;

/// Geometry and masses of the moving-arm model (Fig. 5).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CogParams {
    /// Mass of the robot without the arm `m`, kg, centred between the wheels.
    pub body_mass_kg: f32,
    /// Mass of the arm `M`, kg.
    pub arm_mass_kg: f32,
    /// Distance between the wheels `a`, m.
    pub track_width_m: f32,
    /// Distance of the arm's centre of mass from its pivot `x`, m.
    pub arm_distance_m: f32,
    /// Gravitational acceleration `g`, m/s².
    pub gravity_mps2: f32,
}

impl Default for CogParams {
    fn default() -> Self {
        Self {
            body_mass_kg: DEFAULT_BODY_MASS_KG,
            arm_mass_kg: DEFAULT_ARM_MASS_KG,
            track_width_m: DEFAULT_TRACK_WIDTH_M,
            arm_distance_m: DEFAULT_ARM_DISTANCE_M,
            gravity_mps2: DEFAULT_GRAVITY_MPS2,
        }
    }
}

/// Normal (reaction) forces on the two wheels.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NormalForces {
    /// Left wheel, N.
    pub left_n: f32,
    /// Right wheel, N.
    pub right_n: f32,
}

/// Wheel normal forces for an arm angle (eq. 15-16); positive angles lean the arm toward
/// the right wheel.
///
/// `N_l + N_r = (m + M) g` and `a N_r = a/2 m g + (a/2 + x sin(theta)) M g`. Beyond the
/// tipping angle the model would give a negative force; they are clamped to
/// `[0, (m + M) g]`. A NaN angle counts as centred, a non-positive width splits evenly.
pub fn normal_forces(params: &CogParams, arm_angle_rad: f32) -> NormalForces {
    let total_n = (params.body_mass_kg + params.arm_mass_kg) * params.gravity_mps2;
    let angle_rad = if arm_angle_rad.is_finite() {
        arm_angle_rad
    } else {
        0.0
    };
    let shift_n = if params.track_width_m > 0.0 {
        params.arm_distance_m * angle_rad.sin() * params.arm_mass_kg * params.gravity_mps2
            / params.track_width_m
    } else {
        0.0
    };
    let right_n = (0.5 * total_n + shift_n).min(total_n).max(0.0);
    NormalForces {
        left_n: total_n - right_n,
        right_n,
    }
}

/// Parameters of a [`CogController`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CogControllerParams {
    /// Proportional gain, rad per unit slip error.
    pub kp_rad: f32,
    /// Derivative gain, rad s per unit slip error.
    pub kd_rad_s: f32,
    /// Low-pass time constant of the derivative, s; zero or less: raw backward difference.
    pub derivative_time_constant_s: f32,
    /// Arm angle limit either side of centre, rad.
    pub max_angle_rad: f32,
    /// Arm rate limit, rad/s.
    pub max_rate_rad_s: f32,
}

impl Default for CogControllerParams {
    fn default() -> Self {
        Self {
            kp_rad: DEFAULT_KP_RAD,
            kd_rad_s: DEFAULT_KD_RAD_S,
            derivative_time_constant_s: DEFAULT_DERIVATIVE_TIME_CONSTANT_S,
            max_angle_rad: DEFAULT_MAX_ANGLE_RAD,
            max_rate_rad_s: DEFAULT_MAX_RATE_RAD_S,
        }
    }
}

/// One controller sample; `target_angle_rad` is `p_term + d_term` before the limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct CogOutput {
    /// Arm angle command after the angle and rate limits, rad (positive: toward right).
    pub arm_angle_rad: f32,
    /// Unlimited PD output, rad.
    pub target_angle_rad: f32,
    /// Slip error `slip_right - slip_left`.
    pub error: f32,
    /// Proportional term, rad.
    pub p_term: f32,
    /// Derivative term on the filtered error rate, rad.
    pub d_term: f32,
    /// Whether the angle or rate limit acted.
    pub limited: bool,
}

/// PD law from the slip error to the arm angle (Fig. 6): a right wheel slipping more
/// (positive error) moves the arm toward it, raising its normal force.
///
/// As in the paper the PD gives the angle itself, so the arm settles where the slips are
/// closer, not equal, and returns to centre when they are equal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CogController {
    params: CogControllerParams,
    filtered_error: f32,
    started: bool,
    output: CogOutput,
}

impl CogController {
    /// A controller with the arm centred.
    pub fn new(params: CogControllerParams) -> Self {
        Self {
            params,
            filtered_error: 0.0,
            started: false,
            output: CogOutput::default(),
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &CogControllerParams {
        &self.params
    }

    /// The last sample's output.
    pub fn output(&self) -> &CogOutput {
        &self.output
    }

    /// Takes new PD gains (as the thresholds change), keeping the arm where it is.
    pub fn set_gains(&mut self, kp_rad: f32, kd_rad_s: f32, derivative_time_constant_s: f32) {
        self.params.kp_rad = kp_rad;
        self.params.kd_rad_s = kd_rad_s;
        self.params.derivative_time_constant_s = derivative_time_constant_s;
    }

    /// Centre the arm and forget the error history.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Advance by `dt_s` with both wheels' slip ratios.
    ///
    /// Non-finite inputs or a non-positive `dt_s` hold the arm and return the last output.
    pub fn step(&mut self, slip_left: f32, slip_right: f32, dt_s: f32) -> CogOutput {
        if !(slip_left.is_finite() && slip_right.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return self.output;
        }
        let error = slip_right - slip_left;
        if !self.started {
            // No derivative kick on the first sample.
            self.filtered_error = error;
            self.started = true;
        }
        let tau_s = self.params.derivative_time_constant_s;
        let gain = if tau_s > 0.0 {
            -(-dt_s / tau_s).exp_m1()
        } else {
            1.0
        };
        // Mean slope of the low-passed error over the sample: bounded by 1/tau, not 1/dt.
        let error_rate = gain * (error - self.filtered_error) / dt_s;
        self.filtered_error += gain * (error - self.filtered_error);

        let p_term = self.params.kp_rad * error;
        let d_term = self.params.kd_rad_s * error_rate;
        let target_angle_rad = p_term + d_term;
        if !target_angle_rad.is_finite() {
            return self.output;
        }
        // NaN limits fall to 0 (arm held), never panic.
        let max_angle_rad = self.params.max_angle_rad.max(0.0);
        let max_step_rad = (self.params.max_rate_rad_s * dt_s).max(0.0);
        let bounded = target_angle_rad.max(-max_angle_rad).min(max_angle_rad);
        let previous = self.output.arm_angle_rad;
        let arm_angle_rad = previous + (bounded - previous).max(-max_step_rad).min(max_step_rad);
        self.output = CogOutput {
            arm_angle_rad,
            target_angle_rad,
            error,
            p_term,
            d_term,
            limited: arm_angle_rad != target_angle_rad,
        };
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f32 = 1e-3;

    #[test]
    fn normal_forces_sum_to_weight() {
        let params = CogParams::default();
        let weight_n = (params.body_mass_kg + params.arm_mass_kg) * params.gravity_mps2;
        for k in -20..=20 {
            let angle = k as f32 * 0.1;
            let n = normal_forces(&params, angle);
            assert!(
                (n.left_n + n.right_n - weight_n).abs() < 1e-3,
                "{angle}: {n:?}"
            );
        }
        let centred = normal_forces(&params, 0.0);
        assert!((centred.left_n - centred.right_n).abs() < 1e-4);
        // Arm horizontal to the right: N_r gains x M g / a = 0.3 * 4 * 9.81 / 0.4 = 29.43 N.
        let right = normal_forces(&params, core::f32::consts::FRAC_PI_2);
        assert!(
            (right.right_n - (0.5 * weight_n + 29.43)).abs() < 1e-2,
            "{right:?}"
        );
    }

    #[test]
    fn arm_toward_the_right_raises_right_normal_force() {
        let params = CogParams::default();
        let centred = normal_forces(&params, 0.0);
        let right = normal_forces(&params, 0.5);
        let left = normal_forces(&params, -0.5);
        assert!(right.right_n > centred.right_n && right.left_n < centred.left_n);
        assert!(left.left_n > centred.left_n && left.right_n < centred.right_n);
    }

    #[test]
    fn normal_forces_are_guarded() {
        let params = CogParams::default();
        let n = normal_forces(&params, f32::NAN);
        assert_eq!(n, normal_forces(&params, 0.0));
        let heavy_arm = CogParams {
            arm_mass_kg: 100.0,
            arm_distance_m: 2.0,
            ..params
        };
        let tipped = normal_forces(&heavy_arm, 1.5);
        assert!(tipped.left_n >= 0.0 && tipped.right_n >= 0.0, "{tipped:?}");
        let no_width = CogParams {
            track_width_m: 0.0,
            ..params
        };
        let n = normal_forces(&no_width, 1.0);
        assert!(n.left_n.is_finite() && (n.left_n - n.right_n).abs() < 1e-4);
    }

    #[test]
    fn right_slipping_moves_arm_right_and_raises_its_normal_force() {
        let params = CogParams::default();
        let mut controller = CogController::new(CogControllerParams::default());
        let mut out = CogOutput::default();
        for _ in 0..100 {
            out = controller.step(0.05, 0.15, DT_S);
        }
        assert!(out.error > 0.0 && out.arm_angle_rad > 0.0, "{out:?}");
        let n = normal_forces(&params, out.arm_angle_rad);
        assert!(n.right_n > n.left_n);
        // And the mirror.
        controller.reset();
        for _ in 0..100 {
            out = controller.step(0.15, 0.05, DT_S);
        }
        assert!(out.arm_angle_rad < 0.0);
        assert!(
            normal_forces(&params, out.arm_angle_rad).left_n > normal_forces(&params, 0.0).left_n
        );
    }

    /// Closed loop: each wheel needs the same traction and its slip grows as its normal
    /// force shrinks; the left wheel is on a slippery patch (twice the slip per load).
    /// Returns the slip error at the centred start, and the settled angle and error.
    fn closed_loop(params: CogControllerParams) -> (f32, f32, f32, f32) {
        let cog = CogParams::default();
        let mut controller = CogController::new(params);
        let slips = |angle: f32| {
            let n = normal_forces(&cog, angle);
            (2.0 * 15.0 / n.left_n, 15.0 / n.right_n)
        };
        let (left, right) = slips(0.0);
        let initial_error = right - left;
        let mut angle = 0.0;
        let mut one_second_before = 0.0;
        for k in 0..5000 {
            if k == 4000 {
                one_second_before = angle;
            }
            let (left, right) = slips(angle);
            angle = controller.step(left, right, DT_S).arm_angle_rad;
        }
        let (left, right) = slips(angle);
        (
            initial_error,
            angle,
            right - left,
            angle - one_second_before,
        )
    }

    #[test]
    fn closed_loop_moves_toward_the_slipping_wheel_and_settles() {
        let params = CogControllerParams::default();
        let (initial_error, angle, error, last_second_move) = closed_loop(params);
        assert!(initial_error < 0.0, "left slips more: {initial_error}");
        assert!(
            angle < 0.0,
            "arm must lean left, toward the slipping wheel: {angle}"
        );
        assert!(
            error.abs() < initial_error.abs(),
            "{initial_error} -> {error}"
        );
        assert!(
            last_second_move.abs() < 1e-6,
            "not settled: {last_second_move}"
        );
        // A proportional law: it settles where angle = kp * error, closer but not equal.
        assert!(
            (angle - params.kp_rad * error).abs() < 1e-4,
            "{angle} vs {}",
            params.kp_rad * error
        );
        let stiff = CogControllerParams {
            kp_rad: 4.0 * params.kp_rad,
            ..params
        };
        let (_, stiff_angle, stiff_error, _) = closed_loop(stiff);
        assert!(
            stiff_error.abs() < error.abs() && stiff_angle < angle,
            "{stiff_error} {error}"
        );
    }

    #[test]
    fn equal_slips_settle_at_centre() {
        let mut controller = CogController::new(CogControllerParams::default());
        for _ in 0..200 {
            controller.step(0.3, 0.1, DT_S);
        }
        let mut out = CogOutput::default();
        for _ in 0..2000 {
            out = controller.step(0.12, 0.12, DT_S);
        }
        assert_eq!(out.error, 0.0);
        assert!(out.arm_angle_rad.abs() < 1e-6, "{out:?}");
        assert!(out.d_term.abs() < 1e-6);
        let again = controller.step(0.12, 0.12, DT_S);
        assert!((again.arm_angle_rad - out.arm_angle_rad).abs() < 1e-7);
    }

    #[test]
    fn angle_and_rate_limits_hold() {
        let params = CogControllerParams::default();
        let mut controller = CogController::new(params);
        let mut previous = 0.0f32;
        for k in 0..2000 {
            let out = controller.step(0.0, 1.0, DT_S);
            assert!(out.arm_angle_rad <= params.max_angle_rad + 1e-6);
            assert!(
                (out.arm_angle_rad - previous).abs() <= params.max_rate_rad_s * DT_S + 1e-6,
                "{k}"
            );
            assert!(out.limited);
            previous = out.arm_angle_rad;
        }
        assert!((previous - params.max_angle_rad).abs() < 1e-6);
        // Rate limited on the way back too.
        let out = controller.step(1.0, 0.0, DT_S);
        assert!((previous - out.arm_angle_rad - params.max_rate_rad_s * DT_S).abs() < 1e-6);
    }

    #[test]
    fn derivative_is_filtered_against_noise() {
        let params = CogControllerParams::default();
        let mut controller = CogController::new(params);
        let mut state = 0x2545_F491_4F6C_DD1D_u64;
        let mut max_d_term = 0.0f32;
        let mut max_raw = 0.0f32;
        let mut previous_error = 0.0f32;
        for k in 0..2000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let noise = ((state >> 40) as f32 / (1u64 << 24) as f32) * 0.02 - 0.01;
            let out = controller.step(0.1, 0.1 + noise, DT_S);
            if k > 0 {
                max_raw =
                    max_raw.max(params.kd_rad_s * ((out.error - previous_error) / DT_S).abs());
            }
            previous_error = out.error;
            max_d_term = max_d_term.max(out.d_term.abs());
        }
        assert!(max_d_term < 0.1 * max_raw, "{max_d_term} vs raw {max_raw}");
        assert!(max_d_term <= params.kd_rad_s * 0.02 / params.derivative_time_constant_s + 1e-6);
    }

    #[test]
    fn bad_inputs_hold_the_arm() {
        let mut controller = CogController::new(CogControllerParams::default());
        for _ in 0..100 {
            controller.step(0.0, 0.1, DT_S);
        }
        let held = controller.step(0.0, 0.1, DT_S);
        for (l, r, dt) in [
            (f32::NAN, 0.1, DT_S),
            (0.0, f32::INFINITY, DT_S),
            (0.0, 0.1, 0.0),
            (0.0, 0.1, f32::NAN),
        ] {
            assert_eq!(controller.step(l, r, dt), held);
        }
        let odd = CogControllerParams {
            max_angle_rad: f32::NAN,
            max_rate_rad_s: -1.0,
            ..CogControllerParams::default()
        };
        let mut controller = CogController::new(odd);
        let out = controller.step(0.0, 0.5, DT_S);
        assert_eq!(out.arm_angle_rad, 0.0);
    }
}
