//! Forces from the side, read from the external yaw moment of the chassis
//! balance ([`super::chassis`]): a **side hit** builds its moment within a
//! few tens of ms (paper 4.6); a moment that builds more slowly and lasts is
//! a **push** from the side.

use super::super::episode::Episode;
use super::super::{Action, EventKind, Level, Phase, WheelEvent};
use crate::thresholds::RobotThresholds;

/// Samples of moment kept for the rise.
const HISTORY: usize = 128;

/// A hit from the side: an external yaw moment that builds within a few
/// tens of ms (paper 4.6); slower ones are pushes.
#[derive(Debug, Clone)]
pub struct LateralDetector {
    moments: [f32; HISTORY],
    next: usize,
    filled: usize,
    episode: Episode,
}

impl Default for LateralDetector {
    fn default() -> Self {
        Self {
            moments: [0.0; HISTORY],
            next: 0,
            filled: 0,
            episode: Episode::default(),
        }
    }
}

impl LateralDetector {
    /// Whether a side hit is under way.
    pub fn is_active(&self) -> bool {
        self.episode.is_active()
    }

    /// Whether a moment turns the robot slowly and lastingly: a push from
    /// the side, not a hit.
    pub fn side_push(&self, moment_nm: f32, rt: &RobotThresholds) -> bool {
        !self.episode.is_active() && moment_nm.abs() >= rt.pushed_moment_nm
    }

    /// Advances one sample; `explained` says a wheel's own traction loss
    /// moves the balance now.
    pub fn step(
        &mut self,
        moment_nm: f32,
        dt_s: f32,
        explained: bool,
        rt: &RobotThresholds,
    ) -> Option<WheelEvent> {
        let dt_ms = dt_s * 1000.0;
        let rise_samples =
            ((rt.lateral_rise_ms / dt_ms.max(f32::EPSILON)).round() as usize).clamp(1, HISTORY - 1);
        let then = if self.filled > rise_samples {
            self.moments[(self.next + HISTORY - rise_samples) % HISTORY]
        } else {
            moment_nm
        };
        self.moments[self.next] = moment_nm;
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);
        // Built within the rise window: most of it is new.
        let built = (moment_nm - then).abs() >= 0.7 * moment_nm.abs();
        let hit = !explained && moment_nm.abs() >= rt.lateral_moment_nm && built;
        let over = moment_nm.abs() < rt.release_share * rt.lateral_moment_nm;
        let severity = moment_nm.abs() / (4.0 * rt.lateral_moment_nm.max(f32::EPSILON));
        let phase = self
            .episode
            .update(hit, over, severity, dt_ms, rt.release_ms * 0.25, dt_ms);
        if let Some(phase) = phase {
            return Some(self.episode.event(
                EventKind::LateralCollision,
                phase,
                Level::Local,
                Action::MarkOdometry,
                severity,
            ));
        }
        if self.episode.is_active() && self.episode.duration_ms() >= rt.lateral_max_ms {
            self.episode.finish();
            return Some(self.episode.event(
                EventKind::LateralCollision,
                Phase::End,
                Level::Local,
                Action::MarkOdometry,
                severity,
            ));
        }
        None
    }
}
