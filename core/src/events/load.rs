//! Load on the wheel that the wheel cannot answer alone: `blocking` (load up,
//! speed down, paper 4.2; persistent blocking goes to the robot) and `pushed`
//! (speed above the reference with low current, paper 4.3, a robot-level event).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Phase};
use crate::thresholds::EventThresholds;

/// References below this (m/s) ask for no motion worth judging.
const MIN_REF_MPS: f32 = 0.1;
/// How long in ms a released condition must stay released.
const RELEASE_MS: f32 = 50.0;

/// High current while the wheel cannot follow its reference.
#[derive(Debug, Clone, Default)]
pub struct BlockingDetector {
    episode: Episode,
    persistent: bool,
}

impl BlockingDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let blocked = input.current_a.abs() >= t.blocking_current_a
            && input.ref_mps.abs() >= MIN_REF_MPS
            && input.speed_mps.abs() < t.blocking_speed_ratio * input.ref_mps.abs();
        let severity = input.current_a.abs() / (2.0 * t.blocking_current_a.max(f32::EPSILON));
        let (level, action) = self.level_action();
        let phase = self.episode.update_into(
            out,
            EventKind::Blocking,
            level,
            action,
            (blocked, !blocked),
            severity,
            (t.blocking_min_ms, RELEASE_MS),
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
                severity,
            ));
            self.persistent = true;
            let (level, action) = self.level_action();
            out.push(self.episode.event(
                EventKind::Blocking,
                Phase::Start,
                level,
                action,
                severity,
            ));
        }
    }

    fn level_action(&self) -> (Level, Action) {
        if self.persistent {
            (Level::Global, Action::BackOff)
        } else {
            (Level::Local, Action::LimitCurrent)
        }
    }
}

/// Speed above the reference in the direction of motion with little current.
#[derive(Debug, Clone, Default)]
pub struct PushedDetector {
    episode: Episode,
}

impl PushedDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let direction = input.direction();
        let over_speed_mps = direction * (input.speed_mps - input.ref_mps);
        let pushed = direction != 0.0
            && input.speed_mps.abs() > MIN_REF_MPS
            && over_speed_mps > t.pushed_speed_margin_mps
            && direction * input.current_a < t.pushed_current_a;
        self.episode.update_into(
            out,
            EventKind::Pushed,
            Level::Global,
            Action::Yield,
            (pushed, !pushed),
            over_speed_mps,
            (t.pushed_min_ms, RELEASE_MS),
            input.dt_ms(),
        );
    }
}
