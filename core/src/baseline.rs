//! The baseline datcos is measured against: the traction control VESC itself
//! runs across its controllers (`vedderb/bldc`, `applications/app_adc.c`,
//! current mode with `tc` on; off by default there). Each controller finds
//! the lowest |ERPM| among the controllers it heard from in the last 0.1 s
//! (`MAX_CAN_AGE`), takes its own ERPM less that one along the commanded
//! direction, zeroes a difference under `TC_DIFF_MAX_PASS` (60 ERPM), clamps
//! it at `tc_max_diff` (default 3000 ERPM) and scales its current linearly
//! from the whole command at no difference to nothing at `tc_max_diff`.
//!
//! A wheel counts as slipping to it while that scale is under 1. It needs no
//! model, no current and no observer, and sees nothing when both wheels slip
//! together or the ground itself changes; on a differential drive every turn
//! is a speed difference, which is why VESC leaves it off.

use crate::can::controllers::WheelDrive;
use crate::config::WheelConfig;

/// `TC_DIFF_MAX_PASS`: a difference under this passes, ERPM.
pub const TC_DIFF_MAX_PASS_ERPM: f32 = 60.0;
/// `APPCONF_ADC_TC_MAX_DIFF`: the difference at which the current is cut to nothing, ERPM.
pub const DEFAULT_TC_MAX_DIFF_ERPM: f32 = 3000.0;

/// VESC's traction control of one wheel against its partner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VescTractionControl {
    /// How the motor drives the wheel (ERPM to wheel speed).
    pub drive: WheelDrive,
    /// `tc_max_diff`, ERPM.
    pub max_diff_erpm: f32,
}

impl Default for VescTractionControl {
    /// The rule on the default wheel.
    fn default() -> Self {
        Self::for_wheel(&WheelConfig::default())
    }
}

impl VescTractionControl {
    /// The rule on `wheel`'s gear and radius with one pole pair (a brushed
    /// DC motor, as VESC reports it) and VESC's default `tc_max_diff`.
    pub fn for_wheel(wheel: &WheelConfig) -> Self {
        Self {
            drive: WheelDrive {
                pole_pairs: 1.0,
                gear_ratio: wheel.gear_ratio,
                wheel_radius_m: wheel.wheel_radius_m,
            },
            max_diff_erpm: DEFAULT_TC_MAX_DIFF_ERPM,
        }
    }

    /// The share of the commanded current this wheel gets, 0 to 1, at
    /// `speed_mps` with its partner at `partner_speed_mps` and the command
    /// driving in the direction of `command_sign`.
    pub fn current_scale(&self, speed_mps: f32, partner_speed_mps: f32, command_sign: f32) -> f32 {
        let own = self.drive.erpm_of_wheel_mps(speed_mps);
        let partner = self.drive.erpm_of_wheel_mps(partner_speed_mps);
        let lowest = if partner.abs() < own.abs() {
            partner
        } else {
            own
        };
        let direction = if command_sign < 0.0 { -1.0 } else { 1.0 };
        let mut diff = direction * (own - lowest);
        if diff < TC_DIFF_MAX_PASS_ERPM {
            diff = 0.0;
        }
        let max_diff = self.max_diff_erpm.max(f32::EPSILON);
        let scale = 1.0 - diff.min(max_diff) / max_diff;
        if scale.is_finite() { scale } else { 1.0 }
    }

    /// Whether the rule cuts this wheel's current: the baseline's slip call.
    pub fn step(&self, speed_mps: f32, partner_speed_mps: f32, command_sign: f32) -> bool {
        self.current_scale(speed_mps, partner_speed_mps, command_sign) < 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_current_falls_linearly_with_the_speed_difference() {
        // One pole pair, 15:1, 0.05 m: 1 m/s is 1 / (2 pi 0.05) = 3.183 wheel
        // turns/s, 47.75 motor turns/s, 2864.8 ERPM.
        let tc = VescTractionControl::default();
        let per_mps = 60.0 * 15.0 / (core::f32::consts::TAU * 0.05);
        assert!((tc.drive.erpm_of_wheel_mps(1.0) - per_mps).abs() < 0.1);
        // 0.5 m/s faster than the partner: 1432 ERPM of 3000, scale 0.523.
        let scale = tc.current_scale(1.5, 1.0, 1.0);
        assert!(
            (scale - (1.0 - 0.5 * per_mps / 3000.0)).abs() < 1e-4,
            "{scale}"
        );
        assert!(tc.step(1.5, 1.0, 1.0));
        // The slower wheel is the lowest: it keeps all of its command.
        assert_eq!(tc.current_scale(1.0, 1.5, 1.0), 1.0);
        // Past tc_max_diff (1.047 m/s) nothing is left.
        assert_eq!(tc.current_scale(2.5, 1.0, 1.0), 0.0);
    }

    #[test]
    fn small_differences_pass_and_reversing_mirrors_it() {
        let tc = VescTractionControl::default();
        // 60 ERPM is 0.021 m/s: 0.015 m/s passes.
        assert!(!tc.step(1.015, 1.0, 1.0));
        // Driving backwards, the wheel spinning faster backwards is cut.
        assert!(tc.step(-1.5, -1.0, -1.0));
        assert!(!tc.step(-1.0, -1.5, -1.0));
        // Both wheels slipping together are invisible to it.
        assert!(!tc.step(2.5, 2.5, 1.0));
    }
}
