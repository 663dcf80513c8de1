//! Collisions (paper 4.6). An impact is a deceleration the reference did not
//! ask for; what the wheel does in the window after it tells a fixed landmark
//! (speed stays near zero, current high and held: robot level) from a still
//! robot that gives way (speed rises again, slower). The event bank runs one
//! [`ImpactWindow`] per wheel and hands its verdict to both detectors. Lateral
//! hits need both wheels: see [`super::robot`].

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Tuning};
use crate::math::Clamp as _;
use crate::thresholds::EventThresholds;

/// Watches for an impact and reports the speed and current at the end of the
/// collision window after it.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ImpactWindow {
    elapsed_ms: Option<f32>,
    peak_decel_mps2: f32,
    entry_speed_mps: f32,
    min_speed_mps: f32,
}

/// What the wheel did during a collision window that just closed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactVerdict {
    /// Largest unasked deceleration, m/s^2.
    pub peak_decel_mps2: f32,
    /// Wheel speed magnitude at the window's end, m/s.
    pub speed_mps: f32,
    /// Current magnitude at the window's end, A.
    pub current_a: f32,
    /// Lowest wheel speed in the window as a share of the speed at impact.
    pub dip_share: f32,
}

impl ImpactWindow {
    /// Advances one sample; returns a verdict when a window closes.
    /// `explained` says a traction loss or a reversal accounts for any
    /// deceleration now (a wheel regaining grip, a reversing wheel).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        explained: bool,
        (t, d): Tuning<'_>,
    ) -> Option<ImpactVerdict> {
        let decel = -input.direction() * input.dv_mps2;
        let unasked = !input.ref_condition().is_deceleration() && !explained;
        match self.elapsed_ms.as_mut() {
            None => {
                // Moving: at a start the current leads the measured
                // acceleration and looks like resistance.
                let resisted = input.direction() * input.disturbance_n > t.impact_force_n
                    && input.speed_mps.abs() >= d.impact_min_speed_mps;
                if unasked && (decel > t.impact_decel_mps2 || resisted) {
                    self.elapsed_ms = Some(0.0);
                    self.peak_decel_mps2 = decel;
                    self.entry_speed_mps = input.speed_mps.abs();
                    self.min_speed_mps = input.speed_mps.abs();
                }
                None
            }
            Some(elapsed) => {
                *elapsed += input.dt_ms();
                self.peak_decel_mps2 = self.peak_decel_mps2.at_least(decel);
                self.min_speed_mps = self.min_speed_mps.at_most(input.speed_mps.abs());
                if *elapsed < t.collision_window_ms {
                    return None;
                }
                self.elapsed_ms = None;
                Some(ImpactVerdict {
                    peak_decel_mps2: self.peak_decel_mps2,
                    speed_mps: input.speed_mps.abs(),
                    current_a: input.current_a.abs(),
                    dip_share: self.min_speed_mps / self.entry_speed_mps.at_least(f32::EPSILON),
                })
            }
        }
    }
}

fn impact_severity(verdict: &ImpactVerdict, t: &EventThresholds) -> f32 {
    verdict.peak_decel_mps2 / (4.0 * t.impact_decel_mps2.at_least(f32::EPSILON))
}

/// Collision with a fixed landmark: stuck at zero speed, current held high.
#[derive(Debug, Clone, Default)]
pub struct LandmarkCollisionDetector {
    episode: Episode,
    severity: f32,
}

impl LandmarkCollisionDetector {
    /// Advances one sample; `verdict` is the impact window that closed now,
    /// `blocked` whether the wheel's blocking is active: an impact followed by
    /// blocking met something that does not give way, even where the wheel
    /// spins on it instead of standing (paper 4.11).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        verdict: Option<ImpactVerdict>,
        blocked: bool,
        (t, d): Tuning<'_>,
        out: &mut EventBatch,
    ) {
        // Held at zero with current up, or blocked with the wheel spinning at
        // its reference: either way the robot did not move the obstacle.
        let spinning_at_reference =
            |v: &ImpactVerdict| v.speed_mps >= d.at_reference_share * input.ref_mps.abs();
        // A wall stops the body so hard that the wheel breaks loose and keeps
        // turning; a robot that gives way takes the wheel's speed down with it.
        let broke_loose = |v: &ImpactVerdict| v.dip_share > d.loose_dip_share && blocked;
        let stuck = verdict.is_some_and(|v| {
            (v.speed_mps < t.landmark_speed_mps && v.current_a >= t.landmark_current_a)
                || (blocked && spinning_at_reference(&v))
                || broke_loose(&v)
        });
        if let Some(v) = verdict.filter(|_| stuck) {
            self.severity = impact_severity(&v, t);
        }
        let released = || {
            let standing_free = input.current_a.abs() < 0.5 * t.landmark_current_a
                || input.speed_mps.abs() > 2.0 * t.landmark_speed_mps;
            (standing_free && !blocked) || input.ref_mps.abs() < t.landmark_speed_mps
        };
        let severity = self.severity;
        self.episode.update_into(
            out,
            EventKind::CollisionLandmark,
            Level::Global,
            Action::BackOff,
            (|| stuck, released),
            || severity,
            (0.0, d.collision_release_ms),
            input.dt_ms(),
        );
    }
}

/// Collision with a still robot that gives way: the speed rises again, slowly.
#[derive(Debug, Clone, Default)]
pub struct RobotCollisionDetector {
    episode: Episode,
    severity: f32,
}

impl RobotCollisionDetector {
    /// Advances one sample; `verdict` is the impact window that closed now,
    /// `blocked` whether the wheel still pushes a load (the collision lasts
    /// while it does).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        verdict: Option<ImpactVerdict>,
        blocked: bool,
        (t, d): Tuning<'_>,
        out: &mut EventBatch,
    ) {
        let pushing = verdict.is_some_and(|v| {
            v.dip_share <= d.loose_dip_share
                && v.speed_mps >= d.robot_recovery_factor * t.landmark_speed_mps
                && v.speed_mps < d.at_reference_share * input.ref_mps.abs()
        });
        if let Some(v) = verdict.filter(|_| pushing) {
            self.severity = impact_severity(&v, t);
        }
        let released = || {
            let error = (input.speed_mps - input.ref_mps).abs();
            (error < 0.15 * input.ref_mps.abs() + 0.05 && !blocked)
                || input.ref_mps.abs() < t.landmark_speed_mps
        };
        let severity = self.severity;
        self.episode.update_into(
            out,
            EventKind::CollisionRobot,
            Level::Local,
            Action::LimitCurrent,
            (|| pushing, released),
            || severity,
            (0.0, d.collision_release_ms),
            input.dt_ms(),
        );
    }
}
