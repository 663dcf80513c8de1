//! The protective torque `T_pro` of one wheel (Fig. 3): the most the wheel may
//! be driven (or braked) and stay at the optimal slip on the present surface.
//!
//! The paper calls `T_pro` "the optimal torque based on the slip data" and
//! leaves its law open. Chosen here, in motor current (torque is
//! `K_t * gear * I`): the current that balances the ground's present force,
//! plus a proportional pull of the wheel's speed toward the speed at which
//! its slip would be the optimal one,
//!
//! `I_pro = F_hat / k_f + K (v_target - v_wheel)`, with
//! `v_target = v_ground + d * dv*`,
//!
//! where `d` is the direction the command drives the wheel (+1 forward),
//! `F_hat` the disturbance observer's contact force, `k_f` the force per
//! amp, `K` the speed loop's proportional gain, and `dv*` the slip speed of
//! the optimal slip `lambda*` under eq. 1's normaliser: driving (the wheel the
//! faster) `max(|v_ground| lambda* / (1 - lambda*), lambda* v_min)`, braking
//! (the ground the faster) `lambda* max(|v_ground|, v_min)`. A wheel beyond its
//! target gets less than the ground carries and slows back to it; one short
//! of it is allowed more than it needs, so low select leaves its command alone.
//!
//! Inputs and their limits: the ground speed must come from a source that
//! does not slip with the wheel. The free measuring wheel is the one used
//! (about 0.01 m/s of noise). The external tracker's speed would do at a
//! lag of its frame period (67 ms at 15 fps), too slow for a loss that
//! grows in 20 ms; the chassis model's ground speed is made from the driven
//! wheels themselves, so a slip on both drags it along and it is not used.
//! `lambda*` is the progressive estimate, only as good as the gradient's
//! identification, and never under `traction.optimal_slip_floor`.

use crate::math::Clamp as _;

/// What the protective torque of one wheel is computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtectiveInput {
    /// Wheel surface speed, m/s.
    pub wheel_speed_mps: f32,
    /// Ground speed under the wheel, m/s.
    pub ground_speed_mps: f32,
    /// Optimal slip ratio magnitude to hold.
    pub optimal_slip: f32,
    /// The ground's force on the wheel as the disturbance observer sees it, N.
    pub contact_force_n: f32,
    /// Tyre force per motor amp, N/A.
    pub force_per_amp_n: f32,
    /// Pull toward the target speed, A per m/s.
    pub gain_a_per_mps: f32,
    /// Eq. 1's normaliser floor, m/s (as the slip ratio uses it).
    pub min_speed_mps: f32,
}

/// Largest optimal slip the law holds: at 1 a driving wheel's target speed
/// would be infinite.
const MAX_HELD_SLIP: f32 = 0.9;

/// The signed protective current of a wheel driven in `direction` (its sign:
/// the command's), A; its magnitude along `direction` is the allowance low
/// select compares the command with. Non-finite inputs give no limit
/// (infinity along `direction`), so a fault upstream never stops a wheel.
pub fn protective_current_a(input: &ProtectiveInput, direction: f32) -> f32 {
    let d = if direction < 0.0 { -1.0 } else { 1.0 };
    let lambda = input.optimal_slip.abs().at_most(MAX_HELD_SLIP);
    let v_ground = input.ground_speed_mps;
    let braking = v_ground * d < 0.0;
    let slip_speed_mps = if braking {
        lambda * v_ground.abs().at_least(input.min_speed_mps)
    } else {
        (v_ground.abs() * lambda / (1.0 - lambda)).at_least(lambda * input.min_speed_mps)
    };
    let target_mps = v_ground + d * slip_speed_mps;
    let current_a = input.contact_force_n / input.force_per_amp_n
        + input.gain_a_per_mps * (target_mps - input.wheel_speed_mps);
    if current_a.is_finite() {
        current_a
    } else {
        f32::INFINITY * d
    }
}

/// The allowance of a command `command_a`: the most current low select lets
/// through in the command's direction, A (never negative).
pub fn protective_allowance_a(input: &ProtectiveInput, command_a: f32) -> f32 {
    let d = if command_a < 0.0 { -1.0 } else { 1.0 };
    (d * protective_current_a(input, d)).at_least(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(wheel: f32, ground: f32, force_n: f32) -> ProtectiveInput {
        ProtectiveInput {
            wheel_speed_mps: wheel,
            ground_speed_mps: ground,
            optimal_slip: 0.1,
            contact_force_n: force_n,
            force_per_amp_n: 8.0,
            gain_a_per_mps: 40.0,
            min_speed_mps: 0.3,
        }
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-4
    }

    #[test]
    fn a_wheel_past_its_optimal_slip_is_allowed_less_than_the_ground_carries() {
        // Ground 1.0 m/s, lambda* 0.1: the target wheel speed is
        // 1.0 / (1 - 0.1) = 1.1111 m/s. The wheel runs at 1.2 m/s with 40 N:
        // 40 / 8 + 40 (1.1111 - 1.2) = 5 - 3.5556 = 1.4444 A, under the 5 A
        // that balance the ground, so the wheel slows toward its target.
        let i = protective_current_a(&input(1.2, 1.0, 40.0), 1.0);
        assert!(close(i, 1.444_44), "{i}");
        assert!(close(
            protective_allowance_a(&input(1.2, 1.0, 40.0), 3.0),
            1.444_44
        ));
    }

    #[test]
    fn a_wheel_short_of_its_optimal_slip_is_allowed_more() {
        // Same ground, wheel at 1.05 m/s (slip 0.048): 5 + 40 (1.1111 - 1.05)
        // = 5 + 2.4444 = 7.4444 A.
        let i = protective_current_a(&input(1.05, 1.0, 40.0), 1.0);
        assert!(close(i, 7.444_44), "{i}");
    }

    #[test]
    fn braking_holds_the_wheel_under_the_ground_speed() {
        // Braking from 1.0 m/s: target 1.0 - 0.1 * 1.0 = 0.9 m/s. The wheel
        // at 0.8 m/s with the ground pushing it at -30 N: -30 / 8 + 40 (0.9 -
        // 0.8) = -3.75 + 4 = 0.25 A, so a braking command is allowed nothing.
        let probe = input(0.8, 1.0, -30.0);
        assert!(close(protective_current_a(&probe, -1.0), 0.25));
        assert_eq!(protective_allowance_a(&probe, -2.0), 0.0);
        // At 0.95 m/s: -3.75 + 40 (0.9 - 0.95) = -5.75 A: 5.75 A of braking.
        let probe = input(0.95, 1.0, -30.0);
        assert!(close(protective_allowance_a(&probe, -9.0), 5.75));
    }

    #[test]
    fn at_a_crawl_the_slip_speed_is_the_normalisers() {
        // Ground still: the target slip speed is 0.1 * 0.3 = 0.03 m/s, so a
        // still wheel with no force yet may take 40 * 0.03 = 1.2 A forward
        // and as much backward.
        assert!(close(protective_current_a(&input(0.0, 0.0, 0.0), 1.0), 1.2));
        assert!(close(
            protective_current_a(&input(0.0, 0.0, 0.0), -1.0),
            -1.2
        ));
    }

    #[test]
    fn faults_upstream_never_stop_the_wheel() {
        let mut probe = input(1.0, f32::NAN, 10.0);
        assert_eq!(protective_allowance_a(&probe, 2.0), f32::INFINITY);
        probe.ground_speed_mps = 1.0;
        probe.force_per_amp_n = 0.0;
        assert_eq!(protective_allowance_a(&probe, -2.0), f32::INFINITY);
    }
}
