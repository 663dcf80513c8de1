//! Low select and trajectory logic (Fig. 3-4): limit slipping wheels, keep the path's curvature.

/// Result of [`low_select`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LowSelect {
    /// Command to apply, `[left, right]`, in the units of the input.
    pub output: [f32; 2],
    /// Common factor applied to both commands, in `[0, 1]`.
    pub scale: f32,
    /// The wheel whose allowance set the scale (0 left, 1 right), `None` if unlimited.
    pub limited: Option<usize>,
}

/// Limit each wheel's command magnitude to what its slip allows, scaling both wheels by
/// the same factor so that their ratio, hence the path's curvature, is kept.
///
/// Index 0 is the left wheel, 1 the right. Signs are kept. Plain low select (Fig. 4)
/// would limit only the slipping wheel and turn the robot; the trajectory logic is the
/// common scale. A non-finite command counts as 0; a NaN or negative allowance as 0
/// (fail safe: stop rather than spin); an infinite allowance as no limit.
pub fn low_select(commanded: [f32; 2], allowed_magnitude: [f32; 2]) -> LowSelect {
    let mut scale = 1.0f32;
    let mut limited = None;
    let mut command = [0.0f32; 2];
    for wheel in 0..2 {
        let c = commanded[wheel];
        command[wheel] = if c.is_finite() { c } else { 0.0 };
        // NaN fails the comparison: treated as no allowance.
        let allowed = if allowed_magnitude[wheel] > 0.0 {
            allowed_magnitude[wheel]
        } else {
            0.0
        };
        let magnitude = command[wheel].abs();
        if magnitude > allowed {
            let ratio = allowed / magnitude;
            if ratio < scale {
                scale = ratio;
                limited = Some(wheel);
            }
        }
    }
    let mut output = [command[0] * scale, command[1] * scale];
    // Rounding must not leave a limited wheel a hair above its allowance.
    if let Some(wheel) = limited {
        let allowed = allowed_magnitude[wheel].max(0.0);
        output[wheel] = allowed.copysign(command[wheel]);
    }
    LowSelect {
        output,
        scale,
        limited,
    }
}

/// Path curvature of a differential drive from its wheel speeds, 1/m; positive turns left
/// (right wheel faster). Turning on the spot gives ±infinity, standing still 0.
pub fn curvature_per_m(left_mps: f32, right_mps: f32, track_width_m: f32) -> f32 {
    let sum_mps = left_mps + right_mps;
    let difference_mps = right_mps - left_mps;
    if difference_mps == 0.0 {
        return 0.0;
    }
    if sum_mps == 0.0 {
        return f32::INFINITY.copysign(difference_mps);
    }
    2.0 * difference_mps / (track_width_m * sum_mps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const TRACK_WIDTH_M: f32 = 0.4;

    fn relative_close(a: f32, b: f32, tolerance: f32) -> bool {
        (a - b).abs() <= tolerance * a.abs().max(b.abs()).max(1.0)
    }

    #[test]
    fn unlimited_commands_pass_through() {
        let r = low_select([1.0, -0.5], [2.0, 2.0]);
        assert_eq!(r.output, [1.0, -0.5]);
        assert_eq!(r.scale, 1.0);
        assert_eq!(r.limited, None);
        // Exactly at the allowance is not limited.
        let r = low_select([2.0, 1.0], [2.0, 1.0]);
        assert_eq!((r.output, r.limited), ([2.0, 1.0], None));
    }

    #[test]
    fn limited_wheel_keeps_the_curvature() {
        let commanded = [0.8, 1.2];
        // Right wheel slipping: allowed only 0.9.
        let r = low_select(commanded, [2.0, 0.9]);
        assert_eq!(r.limited, Some(1));
        assert!((r.scale - 0.75).abs() < 1e-6);
        assert!((r.output[0] - 0.6).abs() < 1e-6 && (r.output[1] - 0.9).abs() < 1e-6);
        let before = curvature_per_m(commanded[0], commanded[1], TRACK_WIDTH_M);
        let after = curvature_per_m(r.output[0], r.output[1], TRACK_WIDTH_M);
        assert!((before - after).abs() < 1e-6, "{before} vs {after}");
        assert!((before - 1.0).abs() < 1e-6);
        // Plain low select would have changed it.
        let plain = curvature_per_m(0.8, 0.9, TRACK_WIDTH_M);
        assert!((plain - before).abs() > 0.5);
    }

    #[test]
    fn most_limited_wheel_sets_the_scale() {
        let r = low_select([1.0, 2.0], [0.5, 0.8]);
        // Left allows 50 %, right 40 %.
        assert_eq!(r.limited, Some(1));
        assert!((r.scale - 0.4).abs() < 1e-6);
        assert!(r.output[0] <= 0.5 && r.output[1] <= 0.8);
    }

    #[test]
    fn signs_are_kept() {
        let r = low_select([-1.0, 0.5], [0.5, 5.0]);
        assert_eq!(r.limited, Some(0));
        assert_eq!(r.output, [-0.5, 0.25]);
        let r = low_select([-2.0, -1.0], [1.0, 1.0]);
        assert_eq!(r.output, [-1.0, -0.5]);
        let r = low_select([0.0, -3.0], [0.0, 1.5]);
        assert_eq!(r.output, [0.0, -1.5]);
    }

    #[test]
    fn zero_and_nan_are_safe() {
        assert_eq!(low_select([0.0, 0.0], [0.0, 0.0]).output, [0.0, 0.0]);
        assert_eq!(low_select([0.0, 0.0], [0.0, 0.0]).limited, None);
        let r = low_select([1.0, 1.0], [0.0, 1.0]);
        assert_eq!((r.output, r.scale, r.limited), ([0.0, 0.0], 0.0, Some(0)));
        let r = low_select([f32::NAN, 1.0], [1.0, 1.0]);
        assert_eq!(r.output, [0.0, 1.0]);
        let r = low_select([1.0, 1.0], [f32::NAN, 1.0]);
        assert_eq!(r.output, [0.0, 0.0]);
        let r = low_select([f32::INFINITY, 1.0], [1.0, 1.0]);
        assert_eq!(r.output, [0.0, 1.0]);
        let r = low_select([3.0, 1.0], [f32::INFINITY, -2.0]);
        assert_eq!(r.output, [0.0, 0.0]);
        let r = low_select([3.0, 1.0], [f32::INFINITY, f32::INFINITY]);
        assert_eq!((r.output, r.limited), ([3.0, 1.0], None));
    }

    #[test]
    fn curvature_conventions() {
        assert_eq!(curvature_per_m(1.0, 1.0, TRACK_WIDTH_M), 0.0);
        assert_eq!(curvature_per_m(0.0, 0.0, TRACK_WIDTH_M), 0.0);
        assert!(curvature_per_m(0.5, 1.0, TRACK_WIDTH_M) > 0.0);
        assert_eq!(curvature_per_m(-1.0, 1.0, TRACK_WIDTH_M), f32::INFINITY);
        // Radius 1 m: wheels at r -/+ W/2.
        let k = curvature_per_m(0.8, 1.2, TRACK_WIDTH_M);
        assert!((k - 1.0).abs() < 1e-6);
    }

    proptest! {
        #[test]
        fn never_exceeds_allowance_and_keeps_the_ratio(
            left in -100.0f32..100.0,
            right in -100.0f32..100.0,
            allowed_left in 0.0f32..100.0,
            allowed_right in 0.0f32..100.0,
        ) {
            let r = low_select([left, right], [allowed_left, allowed_right]);
            prop_assert!(r.output[0].abs() <= allowed_left, "{r:?}");
            prop_assert!(r.output[1].abs() <= allowed_right, "{r:?}");
            prop_assert!((0.0..=1.0).contains(&r.scale));
            // Signs kept (or zeroed).
            prop_assert!(r.output[0] * left >= 0.0 && r.output[1] * right >= 0.0);
            // Ratio kept: output is the command times one factor.
            prop_assert!(relative_close(r.output[0], left * r.scale, 1e-6), "{r:?}");
            prop_assert!(relative_close(r.output[1], right * r.scale, 1e-6), "{r:?}");
            // Curvature divides by the speed sum: skip near turning on the spot, where
            // cancellation would amplify rounding beyond the tolerance.
            if r.scale > 0.0 && (left + right).abs() > 0.01 * (left.abs() + right.abs()) {
                let before = curvature_per_m(left, right, TRACK_WIDTH_M);
                let after = curvature_per_m(r.output[0], r.output[1], TRACK_WIDTH_M);
                prop_assert!(relative_close(before, after, 1e-4), "{before} vs {after}");
            }
            if r.limited.is_none() {
                prop_assert_eq!(r.output, [left, right]);
            }
        }
    }
}
