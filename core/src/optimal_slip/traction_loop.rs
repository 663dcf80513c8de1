//! The optimal-slip loop on the main computer, where both wheels are known
//! (Fig. 3): each wheel's command `T_com` against its protective torque `T_pro`
//! by low select, the trajectory logic's common scale on both wheels, and
//! the moving arm's PD law on the slip difference (Fig. 6).
//!
//! What the paper leaves open, and what was chosen:
//! - `T_pro`'s law: see [`protective_current_a`](super::protective_current_a).
//! - The trajectory logic's rule: both commands are scaled by the one factor
//!   that brings the most limited wheel to its allowance, so the ratio of the
//!   wheels' torques, hence the path's curvature, is the commanded one
//!   ([`low_select`](super::low_select)). The commands are the speed loops'
//!   currents, so the path is held as long as the loops agree on it.
//! - The arm's slip error is `|slip_right| - |slip_left|`: the paper speaks of
//!   the wheel that slips more, and a braking slide slips negative.
//! - The arm's limits are the robot's (`RobotConfig::arm_*`), its gains the
//!   thresholds' (`traction.arm_kp_rad`, `traction.arm_kd_rad_s`). With the
//!   loop off the arm goes back to centre at its rate.

use super::{
    CogController, CogControllerParams, DEFAULT_DERIVATIVE_TIME_CONSTANT_S, ProtectiveInput,
    low_select, protective_allowance_a,
};
use crate::config::RobotConfig;
use crate::pipeline::{WheelOutput, WheelPipeline};
use crate::thresholds::TractionGains;
use crate::traction::TractionMode;

/// Time in ms the robot stays traction-limited after low select last
/// acted: a wheel held at its optimal slip is limited on and off from one
/// sample to the next.
pub const LIMITED_HOLD_MS: f32 = 100.0;

/// One wheel as the loop sees it this sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopWheel {
    /// Current the wheel's speed loop commands (`T_com`), A.
    pub command_a: f32,
    /// What its protective torque is computed from, where a ground speed is known.
    pub protective: Option<ProtectiveInput>,
    /// Its slip ratio, where known.
    pub slip_ratio: Option<f32>,
}

impl LoopWheel {
    /// The wheel as its pipeline's output shows it.
    pub fn of(output: &WheelOutput) -> Self {
        Self {
            command_a: output.command.current_cmd_a,
            protective: output.protective,
            slip_ratio: output.slip_ratio(),
        }
    }
}

/// What the loop decided this sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOutput {
    /// Current each wheel is to drive, `[left, right]`, A.
    pub current_a: [f32; 2],
    /// Each wheel's allowance (`T_pro`'s magnitude along its command), A;
    /// infinite where no ground speed is known.
    pub allowance_a: [f32; 2],
    /// Common scale the trajectory logic applied, in `[0, 1]`.
    pub scale: f32,
    /// The wheel whose allowance set the scale this sample.
    pub limited_wheel: Option<usize>,
    /// Whether low select acted within the last [`LIMITED_HOLD_MS`].
    pub traction_limited: bool,
    /// Arm angle command, rad (positive toward the right wheel); 0 without an arm.
    pub arm_angle_rad: f32,
}

impl LoopOutput {
    /// What a robot without the loop does: each wheel drives its own
    /// command, nothing limited, the arm centred.
    pub fn unlimited(current_a: [f32; 2]) -> Self {
        Self {
            current_a,
            allowance_a: [f32::INFINITY; 2],
            scale: 1.0,
            limited_wheel: None,
            traction_limited: false,
            arm_angle_rad: 0.0,
        }
    }
}

/// Low select, trajectory logic and the moving arm of one robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimalSlipLoop {
    arm: Option<CogController>,
    since_limited_ms: f32,
}

impl OptimalSlipLoop {
    /// The loop of `robot`, its arm centred if it has one.
    pub fn new(robot: &RobotConfig) -> Self {
        let arm = robot.has_arm().then(|| {
            CogController::new(CogControllerParams {
                max_angle_rad: robot.arm_max_angle_rad,
                max_rate_rad_s: robot.arm_max_rate_rad_s,
                ..CogControllerParams::default()
            })
        });
        Self {
            arm,
            since_limited_ms: f32::INFINITY,
        }
    }

    /// The arm's angle command now, rad (0 without an arm).
    pub fn arm_angle_rad(&self) -> f32 {
        self.arm.map_or(0.0, |arm| arm.output().arm_angle_rad)
    }

    /// One sample of both wheels, with the traction gains in force.
    pub fn step(
        &mut self,
        wheels: &[LoopWheel; 2],
        gains: &TractionGains,
        dt_s: f32,
    ) -> LoopOutput {
        let acting = TractionMode::of(gains).optimal_slip();
        let commands = wheels.map(|w| w.command_a);
        let allowance_a = wheels.map(|w| {
            w.protective
                .map_or(f32::INFINITY, |p| protective_allowance_a(&p, w.command_a))
        });
        let allowed = if acting {
            allowance_a
        } else {
            [f32::INFINITY; 2]
        };
        let selected = low_select(commands, allowed);
        if selected.limited.is_some() {
            self.since_limited_ms = 0.0;
        } else {
            self.since_limited_ms += dt_s * 1000.0;
        }
        let arm_angle_rad = self.steer_arm(wheels, gains, acting, dt_s);
        LoopOutput {
            current_a: selected.output,
            allowance_a,
            scale: selected.scale,
            limited_wheel: selected.limited,
            traction_limited: self.since_limited_ms < LIMITED_HOLD_MS,
            arm_angle_rad,
        }
    }

    /// One sample of both wheels' pipelines, after their steps: decides,
    /// and holds each wheel's command to what low select left it (the
    /// outputs' voltages follow).
    pub fn limit(
        &mut self,
        pipelines: &mut [WheelPipeline; 2],
        outputs: &mut [WheelOutput; 2],
        dt_s: f32,
    ) -> LoopOutput {
        let gains = pipelines[0].thresholds().traction;
        let decided = self.step(&outputs.map(|o| LoopWheel::of(&o)), &gains, dt_s);
        for ((pipeline, output), current_a) in pipelines
            .iter_mut()
            .zip(outputs.iter_mut())
            .zip(decided.current_a)
        {
            if current_a != output.command.current_cmd_a {
                pipeline.limit_current(output, current_a);
            }
        }
        decided
    }

    /// The arm's PD law on the slip difference while the loop acts; back to
    /// centre otherwise, or while a wheel's slip is unknown.
    fn steer_arm(
        &mut self,
        wheels: &[LoopWheel; 2],
        gains: &TractionGains,
        acting: bool,
        dt_s: f32,
    ) -> f32 {
        let Some(arm) = self.arm.as_mut() else {
            return 0.0;
        };
        arm.set_gains(
            gains.arm_kp_rad,
            gains.arm_kd_rad_s,
            DEFAULT_DERIVATIVE_TIME_CONSTANT_S,
        );
        let slips = match (acting, wheels[0].slip_ratio, wheels[1].slip_ratio) {
            (true, Some(left), Some(right)) => [left.abs(), right.abs()],
            _ => [0.0; 2],
        };
        arm.step(slips[0], slips[1], dt_s).arm_angle_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thresholds::Thresholds;

    fn gains(mode: TractionMode) -> TractionGains {
        let mut gains = Thresholds::default().traction;
        mode.apply(&mut gains);
        gains
    }

    /// A wheel on ground at 1 m/s with lambda* 0.1 (target speed 1.1111 m/s),
    /// 8 N/A, 40 A per m/s, turning at `wheel_mps` with `force_n` on it.
    fn wheel(command_a: f32, wheel_mps: f32, force_n: f32) -> LoopWheel {
        LoopWheel {
            command_a,
            protective: Some(ProtectiveInput {
                wheel_speed_mps: wheel_mps,
                ground_speed_mps: 1.0,
                optimal_slip: 0.1,
                contact_force_n: force_n,
                force_per_amp_n: 8.0,
                gain_a_per_mps: 40.0,
                min_speed_mps: 0.3,
            }),
            slip_ratio: Some((wheel_mps - 1.0) / wheel_mps),
        }
    }

    #[test]
    fn a_slipping_wheel_limits_both_and_keeps_their_ratio() {
        // Left on tape at 1.15 m/s carrying 16 N: T_pro = 16 / 8 + 40 (1.1111
        // - 1.15) = 2 - 1.5556 = 0.4444 A. Commanded 4 A on
        // both wheels: the scale is 0.4444 / 4 = 0.1111 and the right wheel,
        // gripping at 1.02 m/s (allowance 5 + 40 * 0.0911 = 8.64 A), gets
        // 4 * 0.1111 = 0.4444 A too: equal torques, a straight path.
        let mut control = OptimalSlipLoop::new(&RobotConfig::default());
        let wheels = [wheel(4.0, 1.15, 16.0), wheel(4.0, 1.02, 40.0)];
        let out = control.step(&wheels, &gains(TractionMode::OptimalSlip), 0.001);
        assert_eq!(out.limited_wheel, Some(0));
        assert!((out.allowance_a[0] - 0.4444).abs() < 1e-3, "{out:?}");
        assert!((out.allowance_a[1] - 8.6444).abs() < 1e-3, "{out:?}");
        assert!((out.scale - 0.1111).abs() < 1e-3);
        assert!((out.current_a[0] - 0.4444).abs() < 1e-3);
        assert!((out.current_a[1] - 0.4444).abs() < 1e-3);
        assert!(out.traction_limited);
    }

    #[test]
    fn the_loop_only_reports_when_its_mode_is_off() {
        let wheels = [wheel(4.0, 1.15, 16.0), wheel(4.0, 1.02, 40.0)];
        for mode in [TractionMode::Off, TractionMode::Datcos] {
            let mut control = OptimalSlipLoop::new(&RobotConfig::default());
            let out = control.step(&wheels, &gains(mode), 0.001);
            assert_eq!(out.current_a, [4.0, 4.0], "{mode:?}");
            assert_eq!(out.limited_wheel, None);
            assert!(!out.traction_limited);
            // The allowance is still computed, for the dashboard.
            assert!((out.allowance_a[0] - 0.4444).abs() < 1e-3);
        }
    }

    #[test]
    fn traction_limited_holds_for_a_while_after_low_select_acted() {
        let mut control = OptimalSlipLoop::new(&RobotConfig::default());
        let both = gains(TractionMode::Both);
        let slipping = [wheel(4.0, 1.15, 16.0), wheel(4.0, 1.02, 40.0)];
        let gripping = [wheel(1.0, 1.02, 40.0), wheel(1.0, 1.02, 40.0)];
        control.step(&slipping, &both, 0.001);
        for ms in 1..100 {
            let out = control.step(&gripping, &both, 0.001);
            assert_eq!(out.limited_wheel, None);
            assert!(out.traction_limited, "{ms} ms after");
        }
        assert!(!control.step(&gripping, &both, 0.001).traction_limited);
    }

    #[test]
    fn the_arm_leans_toward_the_wheel_that_slips_more() {
        // Slips 0.15 left and 0.05 right: error |0.05| - |0.15| = -0.1, P term
        // 5 * -0.1 = -0.5 rad (toward the left wheel), reached at 2 rad/s in
        // 250 ms; the D term vanishes once the error is steady.
        let robot = RobotConfig {
            arm_mass_kg: 4.0,
            ..RobotConfig::default()
        };
        let mut control = OptimalSlipLoop::new(&robot);
        let mut wheels = [wheel(1.0, 1.0, 10.0), wheel(1.0, 1.0, 10.0)];
        wheels[0].slip_ratio = Some(0.15);
        wheels[1].slip_ratio = Some(0.05);
        let on = gains(TractionMode::OptimalSlip);
        let after_100_ms = (0..100).map(|_| control.step(&wheels, &on, 0.001)).last();
        let angle = after_100_ms.map_or(f32::NAN, |o| o.arm_angle_rad);
        assert!(
            (angle + 0.2).abs() < 1e-3,
            "rate-limited to 2 rad/s: {angle}"
        );
        for _ in 0..400 {
            control.step(&wheels, &on, 0.001);
        }
        assert!((control.arm_angle_rad() + 0.5).abs() < 1e-3);
        // Braking slides count by their size: -0.15 left is still the more.
        wheels[0].slip_ratio = Some(-0.15);
        control.step(&wheels, &on, 0.001);
        assert!((control.arm_angle_rad() + 0.5).abs() < 1e-3);
        // Off: back to centre at the arm's rate.
        let off = gains(TractionMode::Datcos);
        for _ in 0..250 {
            control.step(&wheels, &off, 0.001);
        }
        assert!(control.arm_angle_rad().abs() < 1e-3);
        // A robot without an arm never moves one.
        let mut armless = OptimalSlipLoop::new(&RobotConfig::default());
        assert_eq!(armless.step(&wheels, &on, 0.001).arm_angle_rad, 0.0);
    }
}
