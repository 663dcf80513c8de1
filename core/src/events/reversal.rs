//! Motion reversal (paper 4.4): the reference changes sign; the event lasts
//! until the wheel has traction in the new direction, so its duration is the
//! recovery time (about 1 s without traction control in the paper).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Tuning};
use crate::math::{Clamp as _, same_sign};
use crate::observer::WheelState;

/// Watches the reference's sign and the wheel's recovery after it flips.
#[derive(Debug, Clone, Default)]
pub struct ReversalDetector {
    episode: Episode,
    last_ref_mps: f32,
}

impl ReversalDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, (t, d): Tuning<'_>, out: &mut EventBatch) {
        let reference = input.ref_mps;
        let mut reversed = false;
        if reference.abs() >= d.min_ref_mps {
            reversed = self.last_ref_mps != 0.0
                && !same_sign(reference, self.last_ref_mps)
                && (reference - self.last_ref_mps).abs() >= t.reversal_min_delta_mps;
            self.last_ref_mps = reference;
        }
        let recovered = || {
            reference.abs() >= d.min_ref_mps
                && same_sign(input.speed_mps, reference)
                && (input.speed_mps - reference).abs() < t.reversal_tolerance_mps
                && input.state() != WheelState::Slipping
        };
        let duration_ms = self.episode.duration_ms();
        self.episode.update_into(
            out,
            EventKind::Reversal,
            Level::Local,
            Action::RampReference,
            (|| reversed, recovered),
            || (duration_ms / d.reversal_worst_ms).at_least(0.0),
            (0.0, d.reversal_settle_ms),
            input.dt_ms(),
        );
    }
}
