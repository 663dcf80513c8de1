//! Motion reversal (paper 4.4): the reference changes sign; the event lasts
//! until the wheel has traction in the new direction, so its duration is the
//! recovery time (about 1 s without traction control in the paper).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level};
use crate::observer::WheelState;
use crate::thresholds::EventThresholds;

/// References below this (m/s) have no direction.
const MIN_REF_MPS: f32 = 0.1;
/// How long in ms the wheel must follow the new reference.
const SETTLE_MS: f32 = 20.0;
/// Recovery time in ms that counts as severity 1.
const WORST_RECOVERY_MS: f32 = 1000.0;

/// Watches the reference's sign and the wheel's recovery after it flips.
#[derive(Debug, Clone, Default)]
pub struct ReversalDetector {
    episode: Episode,
    last_ref_mps: f32,
}

impl ReversalDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let reference = input.ref_mps;
        let mut reversed = false;
        if reference.abs() >= MIN_REF_MPS {
            reversed = self.last_ref_mps != 0.0
                && reference.signum() != self.last_ref_mps.signum()
                && (reference - self.last_ref_mps).abs() >= t.reversal_min_delta_mps;
            self.last_ref_mps = reference;
        }
        let recovered = reference.abs() >= MIN_REF_MPS
            && input.speed_mps.signum() == reference.signum()
            && (input.speed_mps - reference).abs() < t.reversal_tolerance_mps
            && input.state() != WheelState::Slipping;
        let severity = (self.episode.duration_ms() / WORST_RECOVERY_MS).max(0.0);
        self.episode.update_into(
            out,
            EventKind::Reversal,
            Level::Local,
            Action::RampReference,
            (reversed, recovered),
            severity,
            (0.0, SETTLE_MS),
            input.dt_ms(),
        );
    }
}
