//! Longitudinal slip ratio of one wheel (the paper's eq. 1), sign-aware and safe near standstill.

use crate::math::Clamp as _;

/// Slip ratio of a wheel from its circumferential speed and the ground speed.
///
/// Eq. 1 of Abeykoon and Ohnishi, `lambda = (V_w - V) / V_w`, generalised so that it is
/// usable in every quadrant:
///
/// - the difference is normalised by the faster of the two speeds, with that speed's sign.
///   While driving (`|V_w| >= |V|`) this is exactly eq. 1, driving backwards mirrors it
///   (`V_w = -1, V = -0.8` gives `+0.2`), and braking (`|V| > |V_w|`) gives the usual
///   negative braking slip `(V_w - V) / V`, so a locked wheel reads `-1`;
/// - the normaliser never drops below `min_speed_mps`, so starts and reversals give a
///   small, continuous value instead of `±1` from noise on two near-zero speeds;
/// - the result is clamped to `[-1, 1]`; a speed that is not finite, or a NaN
///   `min_speed_mps`, gives `0`.
pub fn slip_ratio(wheel_speed_mps: f32, ground_speed_mps: f32, min_speed_mps: f32) -> f32 {
    if !(wheel_speed_mps.is_finite() && ground_speed_mps.is_finite()) || min_speed_mps.is_nan() {
        return 0.0;
    }
    finite_slip_ratio(wheel_speed_mps, ground_speed_mps, min_speed_mps)
}

/// [`slip_ratio`] of finite speeds, as the pipeline admits them.
pub(crate) fn finite_slip_ratio(
    wheel_speed_mps: f32,
    ground_speed_mps: f32,
    min_speed_mps: f32,
) -> f32 {
    debug_assert!(wheel_speed_mps.is_finite() && ground_speed_mps.is_finite());
    // The faster speed is the reference; a tie goes to the wheel, as in eq. 1.
    let reference_mps = if wheel_speed_mps.abs() >= ground_speed_mps.abs() {
        wheel_speed_mps
    } else {
        ground_speed_mps
    };
    let normaliser_mps = reference_mps.abs().at_least(min_speed_mps);
    if normaliser_mps <= 0.0 {
        // Both speeds zero and no regularisation: no slip to speak of.
        return 0.0;
    }
    let direction = if reference_mps < 0.0 { -1.0 } else { 1.0 };
    // At most 2 in magnitude: the difference of two finite speeds over the
    // faster one's magnitude or more (only speeds whose difference
    // overflows `f32` give an infinity, which the bounds hold to 1).
    let ratio = direction * (wheel_speed_mps - ground_speed_mps) / normaliser_mps;
    ratio.within(-1.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::slip_ratio;

    const MIN_SPEED_MPS: f32 = 0.05;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn paper_examples_follow_eq_1() {
        assert!(close(slip_ratio(1.0, 0.8, MIN_SPEED_MPS), 0.2));
        assert!(close(slip_ratio(2.0, 1.0, MIN_SPEED_MPS), 0.5));
        assert!(close(slip_ratio(1.0, 1.0, MIN_SPEED_MPS), 0.0));
        // Wheel spinning on the spot: full slip.
        assert!(close(slip_ratio(1.0, 0.0, MIN_SPEED_MPS), 1.0));
    }

    #[test]
    fn driving_backwards_mirrors_driving_forwards() {
        for (vw, v) in [(1.0, 0.8), (2.0, 1.0), (0.3, 0.1), (1.0, 0.0)] {
            let forward = slip_ratio(vw, v, MIN_SPEED_MPS);
            let backward = slip_ratio(-vw, -v, MIN_SPEED_MPS);
            assert!(
                close(forward, backward),
                "{vw} {v}: {forward} vs {backward}"
            );
            assert!(forward >= 0.0);
        }
    }

    #[test]
    fn braking_is_negative() {
        assert!(close(slip_ratio(0.8, 1.0, MIN_SPEED_MPS), -0.2));
        assert!(close(slip_ratio(-0.8, -1.0, MIN_SPEED_MPS), -0.2));
        // Locked wheel while moving, either direction.
        assert!(close(slip_ratio(0.0, 1.0, MIN_SPEED_MPS), -1.0));
        assert!(close(slip_ratio(0.0, -1.0, MIN_SPEED_MPS), -1.0));
        assert!(close(slip_ratio(-0.0, 1.0, MIN_SPEED_MPS), -1.0));
    }

    #[test]
    fn regularised_near_standstill() {
        // 1 mm/s of encoder noise at standstill: eq. 1 would say 100 % slip.
        let noisy = slip_ratio(0.001, 0.0, MIN_SPEED_MPS);
        assert!(close(noisy, 0.001 / MIN_SPEED_MPS), "{noisy}");
        assert!(close(slip_ratio(0.0, 0.0, MIN_SPEED_MPS), 0.0));
        assert!(close(slip_ratio(0.0, 0.0, 0.0), 0.0));
        // Continuous through the regularisation threshold.
        let below = slip_ratio(MIN_SPEED_MPS * 0.999, 0.0, MIN_SPEED_MPS);
        let above = slip_ratio(MIN_SPEED_MPS * 1.001, 0.0, MIN_SPEED_MPS);
        assert!((above - below).abs() < 2e-3, "{below} {above}");
        // A reversal through zero with a small ground speed stays bounded and small.
        for k in -10..=10 {
            let vw = k as f32 * 0.002;
            let s = slip_ratio(vw, 0.001, MIN_SPEED_MPS);
            assert!(s.abs() <= 0.022 / MIN_SPEED_MPS, "{vw}: {s}");
        }
    }

    #[test]
    fn clamped_to_unit_interval() {
        // Wheel forward, robot pushed backwards: beyond eq. 1's range.
        assert!(close(slip_ratio(0.5, -0.5, MIN_SPEED_MPS), 1.0));
        // Robot moving backwards faster than a forward-turning wheel: a braking case.
        assert!(close(slip_ratio(0.3, -0.5, MIN_SPEED_MPS), -1.0));
        for vw in [-3.0, -1.0, -0.01, 0.0, 0.01, 1.0, 3.0] {
            for v in [-3.0, -1.0, -0.01, 0.0, 0.01, 1.0, 3.0] {
                let s = slip_ratio(vw, v, MIN_SPEED_MPS);
                assert!((-1.0..=1.0).contains(&s), "{vw} {v}: {s}");
            }
        }
    }

    #[test]
    fn nan_and_infinite_inputs_give_zero() {
        assert_eq!(slip_ratio(f32::NAN, 1.0, MIN_SPEED_MPS), 0.0);
        assert_eq!(slip_ratio(1.0, f32::NAN, MIN_SPEED_MPS), 0.0);
        assert_eq!(slip_ratio(1.0, 0.8, f32::NAN), 0.0);
        assert_eq!(slip_ratio(f32::INFINITY, f32::INFINITY, MIN_SPEED_MPS), 0.0);
        assert!(close(slip_ratio(f32::INFINITY, 1.0, MIN_SPEED_MPS), 0.0));
    }
}
