//! One wheel's events at the robot level, where the chassis balance tells
//! what the wheel should carry: `wheel_lifted` (its load has vanished:
//! driven or braked hard with no friction, or carrying nothing of the
//! rolling load the chassis puts on it) and `reversal` (its command turned
//! against the way it moves, until it grips the new way).

use crate::config::{GRAVITY_MPS2, RobotConfig};
use crate::events::DetectorInput;
use crate::thresholds::{EventThresholds, RobotThresholds};

/// How long in ms regained contact must last to end a lift.
fn contact_ms(t: &RobotThresholds) -> f32 {
    t.lifted_min_ms * 0.5
}

/// Whether a wheel is off the ground: it carries less than a share of
/// what a grounded wheel needs for its own acceleration and its part of the
/// rolling load, and almost no friction at all (a wheel spinning on the
/// ground still carries its sliding friction).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LiftDetector {
    active: bool,
    mean_force_n: f32,
    mean_expected_n: f32,
    held_ms: f32,
}

impl LiftDetector {
    /// Whether the wheel is off the ground after the last sample.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Advances one sample; `normal_n` is the wheel's estimated load.
    /// Returns whether the lift starts (`Some(true)`) or ends (`Some(false)`).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        normal_n: f32,
        robot: &RobotConfig,
        t: (&EventThresholds, &RobotThresholds),
    ) -> Option<bool> {
        let (events, rt) = t;
        let dt_ms = input.dt_ms();
        let alpha = (dt_ms / (rt.lifted_window_ms + dt_ms)).clamp(0.0, 1.0);
        let rolling_n = if input.speed_mps.abs() > 0.05 {
            0.5 * robot.rolling_resistance * robot.mass_kg * GRAVITY_MPS2 * input.speed_mps.signum()
        } else {
            0.0
        };
        let expected_n = 0.5 * robot.mass_kg * input.accel_mps2 + rolling_n;
        if input.contact_force_n.is_finite() && expected_n.is_finite() {
            self.mean_force_n += alpha * (input.contact_force_n - self.mean_force_n);
            self.mean_expected_n += alpha * (expected_n - self.mean_expected_n);
        }
        // A grounded wheel would carry clearly more than the floor; this
        // one carries next to nothing.
        let expected = self.mean_expected_n.abs();
        let carried = self.mean_force_n.abs();
        let measurable = expected * rt.lifted_rolling_share >= rt.lifted_force_n;
        let mu = if normal_n > 1.0 {
            carried / normal_n
        } else {
            0.0
        };
        if self.active {
            let grounded =
                mu > events.lifted_contact_mu || (measurable && carried >= 2.0 * rt.lifted_force_n);
            self.held_ms = if grounded { self.held_ms + dt_ms } else { 0.0 };
            if self.held_ms >= contact_ms(rt) {
                self.active = false;
                self.held_ms = 0.0;
                return Some(false);
            }
            return None;
        }
        let lifted = input.speed_mps.abs() >= 0.1
            && measurable
            && carried < rt.lifted_force_n
            && mu < events.lifted_mu_max;
        self.held_ms = if lifted { self.held_ms + dt_ms } else { 0.0 };
        if self.held_ms >= rt.lifted_min_ms {
            self.active = true;
            self.held_ms = 0.0;
            return Some(true);
        }
        None
    }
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

    /// Advances one sample; `gripping` says the wheel has no traction loss.
    /// Returns whether a reversal starts (`Some(true)`) or ends (`Some(false)`).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        gripping: bool,
        t: &RobotThresholds,
    ) -> Option<bool> {
        let reference = input.ref_mps;
        let commanded = reference.abs() >= t.reversal_min_speed_mps;
        let mut started = false;
        if commanded {
            let flipped =
                self.command_direction != 0.0 && reference.signum() != self.command_direction;
            let moving_against = input.speed_mps.abs() >= t.reversal_min_speed_mps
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
