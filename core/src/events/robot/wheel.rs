//! One wheel's events at the robot level, where the chassis balance tells
//! what the wheel should carry: `wheel_lifted` (its load has vanished: it
//! carries no more than a wheel off the ground could while a grounded one
//! would carry clearly more) and `reversal` (its command turned against the
//! way it moves, until it grips the new way).

use super::LowPass;
use crate::config::{GRAVITY_MPS2, RobotConfig};
use crate::events::DetectorInput;
use crate::thresholds::RobotThresholds;

/// What the lift test of one wheel reads in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftSignals<'a> {
    /// The wheel judged.
    pub own: &'a DetectorInput,
    /// The other driven wheel.
    pub other: &'a DetectorInput,
    /// Whether the other wheel rolls with the chassis (no traction loss).
    pub other_gripping: bool,
    /// Time since the other wheel's last lift ended, ms (infinite if none).
    pub other_landed_ms: f32,
}

/// Whether a wheel is off the ground. A lifted wheel carries next to
/// nothing (a wheel under a twentieth of its load can carry no more than
/// that share of its grip), where a grounded one would carry clearly more:
///
/// - it is driven or braked freely: the chassis, rigid on two grounded
///   wheels, would need a large force from it for the accelerations both
///   wheels show (a lifted wheel follows its speed loop on its own inertia,
///   and stops dead when its motor is stopped);
/// - the other wheel has just taken over alone a large load from outside
///   (a push, a hit) that two grounded wheels would share.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftDetector {
    active: bool,
    force_n: LowPass,
    own_accel: LowPass,
    other_force_n: LowPass,
    other_accel: LowPass,
    /// The load difference between the wheels, and its slow mean.
    imbalance_n: LowPass,
    settled_imbalance_n: LowPass,
    held_ms: f32,
    contact_ms: f32,
    /// Time since the last lift ended, ms.
    landed_ms: f32,
}

impl Default for LiftDetector {
    fn default() -> Self {
        Self {
            active: false,
            force_n: LowPass::default(),
            own_accel: LowPass::default(),
            other_force_n: LowPass::default(),
            other_accel: LowPass::default(),
            imbalance_n: LowPass::default(),
            settled_imbalance_n: LowPass::default(),
            held_ms: 0.0,
            contact_ms: 0.0,
            landed_ms: f32::INFINITY,
        }
    }
}

impl LiftDetector {
    /// Whether the wheel is off the ground after the last sample.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Time since the wheel's last lift ended, ms: 0 while lifted, infinite
    /// before any.
    pub fn landed_ms(&self) -> f32 {
        if self.active { 0.0 } else { self.landed_ms }
    }

    /// Advances one sample. Returns whether the lift starts (`Some(true)`)
    /// or ends (`Some(false)`).
    pub fn step(
        &mut self,
        s: &LiftSignals,
        robot: &RobotConfig,
        t: &RobotThresholds,
    ) -> Option<bool> {
        let dt_ms = s.own.dt_ms();
        let filtered = self.filter(s, t, dt_ms);
        let static_n = robot.static_wheel_load_n();
        let (own_needed_n, other_needed_n) = needed_forces_n(s, &filtered, robot, t);
        let carried = filtered.force_n.abs();
        let nothing = carried < t.lifted_force_share * static_n;
        let driven_freely = own_needed_n.abs() >= t.lifted_needed_share * static_n
            && carried < t.lifted_carried_share * own_needed_n.abs();
        // The other wheel's load is from outside if its motion does not
        // explain it, and new if the wheels shared it until just now; one
        // that has just landed carries its own sliding friction instead.
        let outside_n = filtered.other_force_n - other_needed_n;
        let alone_n = t.lifted_alone_share * static_n;
        let other_alone = s.other_gripping
            && s.other_landed_ms >= t.lifted_landing_ms
            && filtered.other_force_n.abs() >= alone_n
            && outside_n.abs() >= alone_n
            && carried < t.lifted_carried_share * filtered.other_force_n.abs()
            && (filtered.imbalance_n - filtered.settled_imbalance_n).abs()
                >= t.lifted_onset_share * filtered.imbalance_n.abs();
        let lifted = nothing && (driven_freely || other_alone);

        if self.active {
            // The force must also be more than the rotor's own inertia
            // leaves unexplained when its motor stops it or it spins up.
            let contact = carried >= t.lifted_contact_share * static_n
                && carried >= t.lifted_carried_share * own_needed_n.abs();
            return self.follow_landing(contact, dt_ms, t);
        }
        self.follow_lift(lifted, dt_ms, t)
    }

    /// Takes one sample of every filtered signal.
    fn filter(&mut self, s: &LiftSignals, t: &RobotThresholds, dt_ms: f32) -> LiftFiltered {
        let force_n = self
            .force_n
            .step(s.own.contact_force_n, t.lifted_force_filter_ms, dt_ms);
        let own_accel = self
            .own_accel
            .step(s.own.accel_mps2, t.lifted_window_ms, dt_ms);
        let other_force_n =
            self.other_force_n
                .step(s.other.contact_force_n, t.lifted_window_ms, dt_ms);
        let other_accel = self
            .other_accel
            .step(s.other.accel_mps2, t.lifted_window_ms, dt_ms);
        let imbalance_n = self.imbalance_n.step(
            s.other.contact_force_n - s.own.contact_force_n,
            t.lifted_window_ms,
            dt_ms,
        );
        let settled_imbalance_n =
            self.settled_imbalance_n
                .step(imbalance_n, t.lifted_onset_ms, dt_ms);
        LiftFiltered {
            force_n,
            own_accel,
            other_force_n,
            other_accel,
            imbalance_n,
            settled_imbalance_n,
        }
    }

    /// While lifted: the lift ends once the wheel has carried a contact's
    /// force long enough.
    fn follow_landing(&mut self, contact: bool, dt_ms: f32, t: &RobotThresholds) -> Option<bool> {
        self.contact_ms = if contact {
            self.contact_ms + dt_ms
        } else {
            0.0
        };
        if self.contact_ms >= t.lifted_contact_ms {
            self.active = false;
            self.contact_ms = 0.0;
            self.held_ms = 0.0;
            self.landed_ms = 0.0;
            return Some(false);
        }
        None
    }

    /// While grounded: the lift starts once its evidence has held long
    /// enough.
    fn follow_lift(&mut self, lifted: bool, dt_ms: f32, t: &RobotThresholds) -> Option<bool> {
        self.landed_ms += dt_ms;
        // A sample that breaks the evidence costs more than one that
        // holds it gains, so noise cannot add up to a lift but a spike
        // cannot reset one either.
        self.held_ms = if lifted {
            self.held_ms + dt_ms
        } else {
            (self.held_ms - t.lifted_forget_rate * dt_ms).max(0.0)
        };
        if self.held_ms >= t.lifted_min_ms {
            self.active = true;
            self.held_ms = 0.0;
            self.contact_ms = 0.0;
            return Some(true);
        }
        None
    }
}

/// The lift test's filtered signals of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LiftFiltered {
    /// The judged wheel's contact force, N.
    force_n: f32,
    own_accel: f32,
    other_force_n: f32,
    other_accel: f32,
    /// The load difference between the wheels, and its slow mean, N.
    imbalance_n: f32,
    settled_imbalance_n: f32,
}

/// The force the judged wheel and the other would need for the motion both
/// show, N: each wheel's share of the rigid chassis' motion is half of the
/// forward push, and the turn's moment over the track.
fn needed_forces_n(
    s: &LiftSignals,
    filtered: &LiftFiltered,
    robot: &RobotConfig,
    t: &RobotThresholds,
) -> (f32, f32) {
    let speed_mps = 0.5 * (s.own.speed_mps + s.other.speed_mps);
    let rolling_n = 0.5
        * robot.rolling_resistance
        * robot.mass_kg
        * GRAVITY_MPS2
        * (speed_mps / t.lifted_min_speed_mps.max(f32::EPSILON)).clamp(-1.0, 1.0);
    let forward = 0.25 * robot.mass_kg;
    let turn = robot.yaw_inertia_kg_m2 / (robot.track_width_m * robot.track_width_m);
    let share = |a: f32, b: f32| forward * (a + b) + turn * (a - b) + rolling_n;
    (
        share(filtered.own_accel, filtered.other_accel),
        share(filtered.other_accel, filtered.own_accel),
    )
}

/// A wheel's reversal: from its command turning against the way it moves
/// until it grips the new way.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReversalDetector {
    active: bool,
    command_direction: f32,
    settled_ms: f32,
    duration_ms: f32,
}

impl ReversalDetector {
    /// Whether a reversal is under way.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// How long the present or last reversal lasted, ms.
    pub fn duration_ms(&self) -> f32 {
        self.duration_ms
    }

    /// Advances one sample; `gripping` says the wheel has no traction loss,
    /// `held` that an obstacle holds the chassis (a wheel spinning against
    /// a wall moves no robot that could reverse). Returns whether a
    /// reversal starts (`Some(true)`) or ends (`Some(false)`).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        (gripping, held): (bool, bool),
        t: &RobotThresholds,
    ) -> Option<bool> {
        let reference = input.ref_mps;
        let commanded = reference.abs() >= t.reversal_min_speed_mps;
        let mut started = false;
        if commanded {
            let flipped =
                self.command_direction != 0.0 && reference.signum() != self.command_direction;
            let moving_against = !held
                && input.speed_mps.abs() >= t.reversal_min_speed_mps
                && input.speed_mps.signum() != reference.signum();
            if flipped && moving_against && !self.active {
                self.active = true;
                self.settled_ms = 0.0;
                self.duration_ms = 0.0;
                started = true;
            }
            self.command_direction = reference.signum();
        }
        if !self.active {
            return None;
        }
        if started {
            return Some(true);
        }
        self.duration_ms += input.dt_ms();
        let grips = gripping
            && input.contact_force_n * reference.signum() >= t.reversal_force_n
            && input.speed_mps * reference.signum() > 0.0;
        self.settled_ms = if grips {
            self.settled_ms + input.dt_ms()
        } else {
            0.0
        };
        if !commanded || self.settled_ms >= t.reversal_settle_ms {
            self.active = false;
            return Some(false);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::sample;

    /// Drives forward, turns the command back, then grips the new way; the
    /// reversal's start and end as the detector reports them, in ms.
    fn reverse(held: bool) -> Vec<(u32, bool)> {
        let t = RobotThresholds::default();
        let mut detector = ReversalDetector::default();
        let mut reports = Vec::new();
        for ms in 0..400 {
            let input = match ms {
                0..100 => sample(1.0, 1.0, 10.0),
                100..200 => sample(-1.0, 0.5, -20.0),
                _ => sample(-1.0, -0.8, -20.0),
            };
            if let Some(start) = detector.step(&input, (true, held), &t) {
                reports.push((ms, start));
            }
        }
        reports
    }

    #[test]
    fn a_command_turned_against_the_motion_is_a_reversal_until_the_wheel_grips_the_new_way() {
        let reports = reverse(false);
        assert_eq!(reports.first(), Some(&(100, true)));
        let (end_ms, started) = reports[1];
        assert!(!started);
        // It grips the new way from 200 ms and must hold that for the settle time.
        let settle = RobotThresholds::default().reversal_settle_ms as u32;
        assert!(
            (200 + settle - 1..=200 + settle + 1).contains(&end_ms),
            "{end_ms}"
        );
    }

    #[test]
    fn a_wheel_turning_against_an_obstacle_that_holds_the_robot_reverses_nothing() {
        assert_eq!(reverse(true), vec![]);
    }
}
