//! Load on the wheel that the wheel cannot answer alone, read from the paper's
//! eq. 4 disturbance force: `blocking` (an obstacle loads the wheel, or it
//! stalls below its reference, paper 4.2; persistent blocking goes to the
//! robot) and `pushed` (a steady force along the motion that the speed loop
//! brakes against, paper 4.3, a robot-level event).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Phase, Tuning};
use crate::math::Clamp as _;
use crate::thresholds::DetectorDetail;

/// The wheel holds its reference at a steady speed: a steady disturbance
/// force then is a load or a push, not a speed change.
fn steady_on_reference(input: &DetectorInput, d: &DetectorDetail) -> bool {
    input.dv_mps2.abs() < d.blocked_max_accel_mps2
        && (input.speed_mps - input.ref_mps).abs() < d.tracking_mps
}

/// High current while the wheel cannot follow its reference, or a steady
/// disturbance force against the motion.
#[derive(Debug, Clone, Default)]
pub struct BlockingDetector {
    episode: Episode,
    persistent: bool,
}

impl BlockingDetector {
    /// Advances one sample; `spinning_explained` says a traction loss or a
    /// reversal accounts for a steady load (a wheel spinning at its reference).
    pub fn step(
        &mut self,
        input: &DetectorInput,
        spinning_explained: bool,
        (t, d): Tuning<'_>,
        out: &mut EventBatch,
    ) {
        let blocked = || {
            let along = input.ref_mps.signum();
            let stalled = || {
                input.current_a.abs() >= t.blocking_current_a
                    && input.speed_mps.abs() < t.blocking_speed_ratio * input.ref_mps.abs()
                    && along * input.dv_mps2 < d.blocked_max_accel_mps2
            };
            // At steady speed the load itself shows: the wheel may spin on a held obstacle.
            let loaded = || {
                along * input.disturbance_n >= t.blocking_force_n
                    && steady_on_reference(input, d)
                    && !spinning_explained
            };
            input.ref_mps.abs() >= d.min_ref_mps && (stalled() || loaded())
        };
        let severity =
            || input.current_a.abs() / (2.0 * t.blocking_current_a.at_least(f32::EPSILON));
        let (level, action) = self.level_action();
        let phase = self.episode.update_into(
            out,
            EventKind::Blocking,
            level,
            action,
            (blocked, || !blocked()),
            severity,
            (t.blocking_min_ms, d.load_release_ms),
            input.dt_ms(),
        );
        if phase == Some(Phase::End) {
            self.persistent = false;
        } else if self.episode.is_active()
            && !self.persistent
            && self.episode.duration_ms() >= t.blocking_global_ms
        {
            // Persistent: hand the event from the wheel to the robot.
            out.push(self.episode.event(
                EventKind::Blocking,
                Phase::End,
                Level::Local,
                Action::LimitCurrent,
                severity(),
            ));
            self.persistent = true;
            let (level, action) = self.level_action();
            out.push(self.episode.event(
                EventKind::Blocking,
                Phase::Start,
                level,
                action,
                severity(),
            ));
        }
    }

    /// Whether blocking is active after the last sample.
    pub fn is_active(&self) -> bool {
        self.episode.is_active()
    }

    fn level_action(&self) -> (Level, Action) {
        if self.persistent {
            (Level::Global, Action::BackOff)
        } else {
            (Level::Local, Action::LimitCurrent)
        }
    }
}

/// A steady disturbance force along the motion while the wheel holds its
/// reference: under speed control a pushed wheel keeps its speed and brakes
/// against the push (the open-loop sign of paper 4.3, speed above the
/// reference, is what ordinary braking at a ramp looks like in closed loop).
#[derive(Debug, Clone, Default)]
pub struct PushedDetector {
    episode: Episode,
}

impl PushedDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, (t, d): Tuning<'_>, out: &mut EventBatch) {
        let direction = input.direction();
        let helping_n = -direction * input.disturbance_n;
        let pushed = || {
            direction != 0.0
                && input.speed_mps.abs() > d.min_ref_mps
                && helping_n >= t.pushed_force_n
                && steady_on_reference(input, d)
        };
        self.episode.update_into(
            out,
            EventKind::Pushed,
            Level::Global,
            Action::Yield,
            (pushed, || !pushed()),
            || helping_n / (4.0 * t.pushed_force_n.at_least(f32::EPSILON)),
            (t.pushed_min_ms, d.load_release_ms),
            input.dt_ms(),
        );
    }
}
