//! Local traction control of one wheel (paper sec. 3 and 4.11): a speed loop
//! whose reference is rate-limited by an adaptive acceleration limit, reduced
//! on slip and ramped back no faster than the grip the slip revealed, with
//! the current capped while the wheel is blocked and the motor stopped while
//! it is lifted.
//!
//! The adaptive limit is the papers' future work made concrete: an estimate
//! of the recent slip-event rate steers the limit so that the wheel slips
//! about `target_slip_rate_per_min` times a minute, lowering the ramp on
//! slippery ground and raising it where grip allows.

use crate::config::WheelConfig;
use crate::events::{ActiveKinds, EventBatch, EventKind, Phase};
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::math::{Clamp as _, same_sign};
use crate::signal::Memo;
use crate::thresholds::TractionGains;

/// Time in ms a stopped lifted wheel is driven again to probe for ground.
const LIFTED_PROBE_MS: f32 = 100.0;
/// Share of the ramp the ground proved it carries at a traction loss that
/// the reference uses after it.
const GRIP_RAMP_SHARE: f32 = 1.0;
/// Time constant in s with which the grip-limited ramp relaxes back to the
/// acceleration limit, so the next manoeuvre may find more grip.
const GRIP_RELAX_S: f32 = 1.0;

/// How a robot's traction control runs: two switches of the thresholds'
/// `traction` section, `enabled` (the node's local control) and
/// `optimal_slip_enabled` (the optimal-slip loop on the main computer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TractionMode {
    /// Neither acts: the speed loop follows the command as given.
    Off,
    /// The node's local control alone (the DATCOS paper).
    Datcos,
    /// The optimal-slip loop alone (the second paper), where a ground speed exists.
    OptimalSlip,
    /// The local control, with the optimal-slip loop's low select on top.
    Both,
}

impl TractionMode {
    /// Every mode, in the order of their names.
    pub const ALL: [Self; 4] = [Self::Off, Self::Datcos, Self::OptimalSlip, Self::Both];

    /// The mode the switches of `gains` select.
    pub fn of(gains: &TractionGains) -> Self {
        match (gains.enabled >= 0.5, gains.optimal_slip_enabled >= 0.5) {
            (false, false) => Self::Off,
            (true, false) => Self::Datcos,
            (false, true) => Self::OptimalSlip,
            (true, true) => Self::Both,
        }
    }

    /// Sets the switches of `gains` to this mode.
    pub fn apply(self, gains: &mut TractionGains) {
        let flag = |on: bool| if on { 1.0 } else { 0.0 };
        gains.enabled = flag(self.local_control());
        gains.optimal_slip_enabled = flag(self.optimal_slip());
    }

    /// Whether the node's local control acts.
    pub fn local_control(self) -> bool {
        matches!(self, Self::Datcos | Self::Both)
    }

    /// Whether the optimal-slip loop acts.
    pub fn optimal_slip(self) -> bool {
        matches!(self, Self::OptimalSlip | Self::Both)
    }

    /// The mode's name in the contract.
    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Datcos => "datcos",
            Self::OptimalSlip => "optimal_slip",
            Self::Both => "both",
        }
    }
}

/// What the traction controller commands this sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TractionOutput {
    /// Reference the speed loop follows after traction control, m/s.
    pub ref_eff_mps: f32,
    /// Motor current command, A.
    pub current_cmd_a: f32,
    /// Motor voltage command (current command plus back-EMF), V.
    pub voltage_cmd_v: f32,
    /// Proportional part of the current command, A.
    pub p_term_a: f32,
    /// Integral part of the current command, A.
    pub i_term_a: f32,
    /// Current limit in force, A.
    pub current_limit_a: f32,
    /// Acceleration limit in force, m/s^2.
    pub accel_limit_mps2: f32,
    /// Estimated slip events per minute.
    pub slip_rate_per_min: f32,
    /// Whether the motor is stopped because the wheel is lifted.
    pub motor_stopped: bool,
}

/// The H-bridge voltage that drives `current_a` through the winding at
/// `speed_mps`: resistive drop plus back-EMF, within the supply.
pub fn drive_voltage_v(wheel: &WheelConfig, current_a: f32, speed_mps: f32) -> f32 {
    (wheel.winding_resistance_ohm * current_a + wheel.back_emf_v_per_mps() * speed_mps)
        .within(-wheel.supply_voltage_v, wheel.supply_voltage_v)
}

/// The adaptive acceleration limit: slip-event rate in, ramp limit out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveAccelLimit {
    limit_mps2: f32,
    rate_per_min: f32,
}

impl AdaptiveAccelLimit {
    /// Starts at the highest limit with no slip history.
    pub fn new(gains: &TractionGains) -> Self {
        Self {
            limit_mps2: gains.accel_limit_max_mps2,
            rate_per_min: 0.0,
        }
    }

    /// Acceleration limit in force, m/s^2.
    pub fn limit_mps2(&self) -> f32 {
        self.limit_mps2
    }

    /// Estimated slip events per minute.
    pub fn rate_per_min(&self) -> f32 {
        self.rate_per_min
    }

    /// Advances by `dt_s`, counting `slips` new slip events.
    pub fn step(&mut self, slips: u32, gains: &TractionGains, dt_s: f32) -> f32 {
        // Exponentially weighted event count: in steady state it equals the
        // rate per minute.
        let window_s = gains.slip_rate_window_s;
        self.rate_per_min += slips as f32 * 60.0 / window_s - self.rate_per_min * dt_s / window_s;
        let target = gains.target_slip_rate_per_min;
        let error = (target - self.rate_per_min) / target.at_least(1.0);
        let exponent = gains.accel_adapt_gain_per_s * error.within(-1.0, 1.0) * dt_s;
        // At a bound and pushed further out, the clamp below holds the limit
        // whatever the factor: no `expf` then.
        let pinned = (self.limit_mps2 >= gains.accel_limit_max_mps2 && exponent >= 0.0)
            || (self.limit_mps2 <= gains.accel_limit_min_mps2 && exponent <= 0.0);
        if !pinned {
            self.limit_mps2 *= exponent.exp();
        }
        self.limit_mps2 = self
            .limit_mps2
            .within(gains.accel_limit_min_mps2, gains.accel_limit_max_mps2);
        self.limit_mps2
    }
}

/// Per-wheel traction controller.
#[derive(Debug, Clone)]
pub struct TractionController {
    ref_eff_mps: f32,
    integral_a: f32,
    /// The integral before this sample's step, for a command limited after it.
    integral_before_a: f32,
    adherent_speed_mps: f32,
    slip_current_cap_a: Option<f32>,
    grip_ramp_mps2: Option<f32>,
    lifted_ms: f32,
    accel_limit: AdaptiveAccelLimit,
    grip_relax: Memo,
}

/// Inputs of [`TractionController::step`] besides the gains.
#[derive(Debug, Clone, Copy)]
pub struct TractionInput<'a> {
    /// Speed reference from motion control, m/s.
    pub command_mps: f32,
    /// Filtered wheel speed, m/s.
    pub speed_mps: f32,
    /// Filtered motor current, A.
    pub current_a: f32,
    /// Estimated force between wheel and ground, N.
    pub contact_force_n: f32,
    /// Whether the observer currently sees full adherence.
    pub adherent: bool,
    /// Kinds active after this sample's detection.
    pub active: ActiveKinds,
    /// Events of this sample.
    pub events: &'a EventBatch,
}

impl TractionController {
    /// A controller at rest.
    pub fn new(gains: &TractionGains) -> Self {
        Self {
            ref_eff_mps: 0.0,
            integral_a: 0.0,
            integral_before_a: 0.0,
            adherent_speed_mps: 0.0,
            slip_current_cap_a: None,
            grip_ramp_mps2: None,
            lifted_ms: 0.0,
            accel_limit: AdaptiveAccelLimit::new(gains),
            grip_relax: Memo::default(),
        }
    }

    /// Advances one sample.
    pub fn step(
        &mut self,
        input: &TractionInput<'_>,
        gains: &TractionGains,
        wheel: &WheelConfig,
        dt_s: f32,
    ) -> TractionOutput {
        let slips = self.follow_events(input, gains, wheel);
        let accel_limit = self.accel_limit.step(slips, gains, dt_s);
        let enabled = gains.enabled >= 0.5;
        self.relax_grip_ramp(input.active, accel_limit, dt_s);
        self.ramp_reference(input.command_mps, accel_limit, enabled, dt_s);
        let current_limit_a = self.current_limit_a(input.active, gains, enabled);
        let motor_stopped = enabled && self.lifted_motor_stopped(input.active, gains, dt_s);
        if motor_stopped {
            // Coast: keep the loop ready to take over where the wheel is.
            self.integral_a = 0.0;
            self.ref_eff_mps = input.speed_mps;
            return TractionOutput {
                ref_eff_mps: self.ref_eff_mps,
                current_limit_a: 0.0,
                accel_limit_mps2: accel_limit,
                slip_rate_per_min: self.accel_limit.rate_per_min(),
                motor_stopped,
                ..TractionOutput::default()
            };
        }
        let (current_cmd_a, p_term_a) =
            self.speed_loop(input.speed_mps, gains, current_limit_a, dt_s);
        let voltage_cmd_v = drive_voltage_v(wheel, current_cmd_a, input.speed_mps);
        TractionOutput {
            ref_eff_mps: self.ref_eff_mps,
            current_cmd_a,
            voltage_cmd_v,
            p_term_a,
            i_term_a: self.integral_a,
            current_limit_a,
            accel_limit_mps2: accel_limit,
            slip_rate_per_min: self.accel_limit.rate_per_min(),
            motor_stopped,
        }
    }

    /// Holds this sample's command to `current_a`, as the robot's low select
    /// limited it: the voltage follows, and the integral neither integrates
    /// this sample nor stays beyond the limited command, so the loop does not
    /// wind up against the limit (its proportional part stays whole).
    pub fn limit_current(
        &mut self,
        output: &TractionOutput,
        current_a: f32,
        speed_mps: f32,
        wheel: &WheelConfig,
    ) -> TractionOutput {
        if output.motor_stopped || !current_a.is_finite() {
            return *output;
        }
        let limit = output.current_limit_a;
        let current_a = current_a.within(-limit, limit);
        let held = current_a.abs();
        self.integral_a = self.integral_before_a.within(-held, held);
        TractionOutput {
            current_cmd_a: current_a,
            voltage_cmd_v: drive_voltage_v(wheel, current_a, speed_mps),
            i_term_a: self.integral_a,
            ..*output
        }
    }

    /// Answers this sample's traction losses and remembers the speed of a
    /// gripping wheel; returns how many losses started.
    fn follow_events(
        &mut self,
        input: &TractionInput<'_>,
        gains: &TractionGains,
        wheel: &WheelConfig,
    ) -> u32 {
        let mut slips = 0;
        for event in input
            .events
            .iter()
            .filter(|e| e.kind.is_traction_loss() && e.phase == Phase::Start)
        {
            slips += 1;
            self.on_traction_loss(event.kind, input, gains, wheel);
        }
        if !input.active.traction_lost() {
            self.slip_current_cap_a = None;
        }
        if input.adherent {
            self.adherent_speed_mps = input.speed_mps;
        }
        slips
    }

    /// Once the grip is back, lets the grip-limited ramp relax towards the
    /// acceleration limit, and drops it on reaching it.
    fn relax_grip_ramp(&mut self, active: ActiveKinds, accel_limit: f32, dt_s: f32) {
        if let Some(grip) = self.grip_ramp_mps2.as_mut()
            && !active.traction_lost()
        {
            *grip *= self.grip_relax.get(dt_s / GRIP_RELAX_S, f32::exp);
            if *grip >= accel_limit {
                self.grip_ramp_mps2 = None;
            }
        }
    }

    /// Moves the reference towards the command, rate-limited while enabled.
    fn ramp_reference(&mut self, command_mps: f32, accel_limit: f32, enabled: bool, dt_s: f32) {
        // After a traction loss the reference ramps no faster than the
        // ground just proved it carries.
        let ramp = self
            .grip_ramp_mps2
            .map_or(accel_limit, |grip| grip.at_most(accel_limit));
        self.ref_eff_mps = if enabled {
            let max_step = ramp * dt_s;
            self.ref_eff_mps + (command_mps - self.ref_eff_mps).within(-max_step, max_step)
        } else {
            command_mps
        };
    }

    /// The current limit in force: capped while blocked and after a loss.
    fn current_limit_a(&self, active: ActiveKinds, gains: &TractionGains, enabled: bool) -> f32 {
        let mut current_limit_a = gains.current_limit_a;
        if enabled {
            if active.contains(EventKind::Blocking) {
                current_limit_a = current_limit_a.at_most(gains.blocking_current_limit_a);
            }
            if let Some(cap) = self.slip_current_cap_a {
                current_limit_a = current_limit_a.at_most(cap);
            }
        }
        current_limit_a
    }

    /// The PI speed loop on the reference; returns the current command and
    /// its proportional part.
    fn speed_loop(
        &mut self,
        speed_mps: f32,
        gains: &TractionGains,
        current_limit_a: f32,
        dt_s: f32,
    ) -> (f32, f32) {
        let error_mps = self.ref_eff_mps - speed_mps;
        let p_term_a = gains.speed_kp_a_per_mps * error_mps;
        self.integral_before_a = self.integral_a;
        let unclamped = p_term_a + self.integral_a;
        let saturated = unclamped.abs() >= current_limit_a && same_sign(unclamped, error_mps);
        if !saturated {
            // Conditional integration keeps the integral from winding up at the limit.
            self.integral_a += gains.speed_ki_a_per_m * error_mps * dt_s;
            self.integral_a = self.integral_a.within(-current_limit_a, current_limit_a);
        }
        let current_cmd_a = (p_term_a + self.integral_a).within(-current_limit_a, current_limit_a);
        (current_cmd_a, p_term_a)
    }

    /// Reference reduction at the start of a traction loss: back to the speed
    /// the wheel had while it still gripped (about the ground speed), so an
    /// accelerating wheel slows and a locking wheel spins up again. The
    /// contact force at the loss is the most the ground carries: the ramp
    /// from here on keeps below what that force can accelerate.
    fn on_traction_loss(
        &mut self,
        kind: EventKind,
        input: &TractionInput<'_>,
        gains: &TractionGains,
        wheel: &WheelConfig,
    ) {
        let ground = self.adherent_speed_mps;
        self.ref_eff_mps = match kind {
            EventKind::BrakingSlip => {
                if self.ref_eff_mps.abs() < ground.abs() {
                    ground
                } else {
                    self.ref_eff_mps
                }
            }
            _ => {
                if self.ref_eff_mps.abs() > ground.abs()
                    && self.ref_eff_mps.signum() == ground.signum()
                {
                    ground
                } else {
                    self.ref_eff_mps
                }
            }
        };
        let carried = input.contact_force_n.abs() / wheel.driven_mass_kg.at_least(f32::EPSILON);
        let grip = if carried.is_finite() {
            (GRIP_RAMP_SHARE * carried).at_least(gains.recovery_ramp_mps2)
        } else {
            gains.recovery_ramp_mps2
        };
        self.grip_ramp_mps2 = Some(self.grip_ramp_mps2.map_or(grip, |g| g.at_most(grip)));
        self.slip_current_cap_a =
            Some((input.current_a.abs() * gains.slip_current_share).at_least(f32::EPSILON));
        self.integral_a *= 0.5;
    }

    /// Lifted wheel: motor stopped for `lifted_stop_ms`, then driven for a
    /// short probe to find out whether the ground is back.
    fn lifted_motor_stopped(
        &mut self,
        active: ActiveKinds,
        gains: &TractionGains,
        dt_s: f32,
    ) -> bool {
        if !active.contains(EventKind::WheelLifted) {
            self.lifted_ms = 0.0;
            return false;
        }
        self.lifted_ms += dt_s * 1000.0;
        let cycle_ms = gains.lifted_stop_ms + LIFTED_PROBE_MS;
        self.lifted_ms % cycle_ms < gains.lifted_stop_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{Action, Level, WheelEvent};
    use crate::thresholds::Thresholds;

    fn gains() -> TractionGains {
        Thresholds::default().traction
    }

    fn input(
        command: f32,
        speed: f32,
        events: &EventBatch,
        active: ActiveKinds,
    ) -> TractionInput<'_> {
        TractionInput {
            command_mps: command,
            speed_mps: speed,
            current_a: 10.0,
            contact_force_n: 20.0,
            adherent: true,
            active,
            events,
        }
    }

    #[test]
    fn reference_ramps_at_the_acceleration_limit() {
        let g = gains();
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        let mut out = TractionOutput::default();
        for _ in 0..100 {
            out = controller.step(
                &input(2.0, 0.0, &none, ActiveKinds::default()),
                &g,
                &wheel,
                0.001,
            );
        }
        // 100 ms at the 8 m/s^2 starting limit.
        assert!((out.ref_eff_mps - 0.8).abs() < 0.01, "{}", out.ref_eff_mps);
        assert_eq!(out.current_cmd_a, g.current_limit_a);
        assert!(out.voltage_cmd_v > 0.0 && out.voltage_cmd_v <= wheel.supply_voltage_v);
    }

    #[test]
    fn the_two_switches_make_the_four_modes() {
        let mut g = gains();
        assert_eq!(TractionMode::of(&g), TractionMode::Datcos, "the default");
        for mode in TractionMode::ALL {
            mode.apply(&mut g);
            assert_eq!(TractionMode::of(&g), mode);
        }
        g.enabled = 0.0;
        g.optimal_slip_enabled = 1.0;
        assert_eq!(TractionMode::of(&g).name(), "optimal_slip");
    }

    #[test]
    fn a_limited_command_does_not_wind_the_loop_up() {
        // The wheel stands while its reference ramps to 1 m/s: the speed
        // loop asks for up to 25 A.
        let g = gains();
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        let mut held = 0.0;
        for _ in 0..200 {
            let out = controller.step(
                &input(1.0, 0.0, &none, ActiveKinds::default()),
                &g,
                &wheel,
                0.001,
            );
            // Low select holds it to 2 A each sample.
            held = controller
                .limit_current(&out, 2.0, 0.0, &wheel)
                .current_cmd_a;
        }
        assert_eq!(held, 2.0);
        // The integral never went past what was allowed.
        assert!(
            controller.integral_a.abs() <= 2.0,
            "{}",
            controller.integral_a
        );
    }

    #[test]
    fn disabled_control_passes_the_command_through() {
        let mut g = gains();
        g.enabled = 0.0;
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        let out = controller.step(
            &input(2.0, 0.0, &none, ActiveKinds::default()),
            &g,
            &wheel,
            0.001,
        );
        assert_eq!(out.ref_eff_mps, 2.0);
    }

    #[test]
    fn slip_pulls_the_reference_back_to_the_ground_speed() {
        let g = gains();
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        for _ in 0..200 {
            controller.step(
                &input(2.0, 1.0, &none, ActiveKinds::default()),
                &g,
                &wheel,
                0.001,
            );
        }
        let mut slip = EventBatch::default();
        slip.push(WheelEvent {
            kind: EventKind::Slip,
            phase: Phase::Start,
            level: Level::Local,
            action: Action::ReduceReference,
            severity: 0.5,
            duration_ms: 0.0,
        });
        let active = ActiveKinds::default().with(EventKind::Slip);
        let spinning = TractionInput {
            adherent: false,
            ..input(2.0, 1.6, &slip, active)
        };
        let out = controller.step(&spinning, &g, &wheel, 0.001);
        // Back to the last adherent speed (1.0), then ramping at the recovery rate.
        assert!(
            (out.ref_eff_mps - (1.0 + g.recovery_ramp_mps2 * 0.001)).abs() < 1e-4,
            "{}",
            out.ref_eff_mps
        );
        // The current is capped at the kept share of the onset current (10 A).
        assert!((out.current_limit_a - 10.0 * g.slip_current_share).abs() < 1e-4);
        assert!(out.current_cmd_a <= out.current_limit_a);
    }

    #[test]
    fn blocking_caps_the_current() {
        let g = gains();
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        let active = ActiveKinds::default().with(EventKind::Blocking);
        let mut out = TractionOutput::default();
        for _ in 0..500 {
            out = controller.step(&input(1.0, 0.0, &none, active), &g, &wheel, 0.001);
        }
        assert_eq!(out.current_cmd_a, g.blocking_current_limit_a);
    }

    #[test]
    fn lifted_wheel_stops_its_motor_then_probes() {
        let g = gains();
        let wheel = WheelConfig::default();
        let mut controller = TractionController::new(&g);
        let none = EventBatch::default();
        let active = ActiveKinds::default().with(EventKind::WheelLifted);
        let stopped: Vec<bool> = (0..(g.lifted_stop_ms as usize + 50))
            .map(|_| {
                controller
                    .step(&input(1.0, 1.0, &none, active), &g, &wheel, 0.001)
                    .motor_stopped
            })
            .collect();
        assert!(
            stopped[..(g.lifted_stop_ms as usize - 1)]
                .iter()
                .all(|s| *s)
        );
        assert!(
            stopped[(g.lifted_stop_ms as usize + 1)..]
                .iter()
                .all(|s| !*s)
        );
        let out = controller.step(
            &input(1.0, 1.0, &none, ActiveKinds::default()),
            &g,
            &wheel,
            0.001,
        );
        assert!(!out.motor_stopped);
    }

    #[test]
    fn adaptive_limit_falls_with_frequent_slips_and_recovers_without() {
        let g = gains();
        let mut limit = AdaptiveAccelLimit::new(&g);
        // One slip every 2 s (30 per minute, ten times the target) for 60 s.
        for k in 0..60_000 {
            limit.step(u32::from(k % 2000 == 0), &g, 0.001);
        }
        assert!(
            (limit.rate_per_min() - 30.0).abs() < 5.0,
            "rate {}",
            limit.rate_per_min()
        );
        assert_eq!(limit.limit_mps2(), g.accel_limit_min_mps2);
        // Two quiet minutes bring it back to the top.
        for _ in 0..120_000 {
            limit.step(0, &g, 0.001);
        }
        assert!(limit.rate_per_min() < 0.1);
        assert_eq!(limit.limit_mps2(), g.accel_limit_max_mps2);
    }

    #[test]
    fn adaptive_limit_settles_between_bounds_near_the_target_rate() {
        let g = gains();
        let mut limit = AdaptiveAccelLimit::new(&g);
        // Exactly the target rate keeps the limit where it is, on average.
        let period_ms = (60_000.0 / g.target_slip_rate_per_min) as usize;
        for k in 0..(10 * period_ms) {
            limit.step(u32::from(k % period_ms == 0), &g, 0.001);
        }
        let before = limit.limit_mps2();
        for k in 0..(10 * period_ms) {
            limit.step(u32::from(k % period_ms == 0), &g, 0.001);
        }
        assert!(
            (limit.limit_mps2() / before - 1.0).abs() < 0.2,
            "{before} -> {}",
            limit.limit_mps2()
        );
    }
}
