//! Loss of traction, told apart by what the reference asked when it began
//! (paper Table 1): `slip` while accelerating fast or holding speed,
//! `braking_slip` while decelerating, `line_crossing` for a short slip while
//! the speed changes slowly (paper 4.8: lines only show while the speed changes).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Phase};
use crate::observer::RefCondition;
use crate::thresholds::EventThresholds;

/// The grip fades: the contact force's magnitude falls faster than the threshold.
fn grip_fading(input: &DetectorInput, t: &EventThresholds) -> bool {
    input.contact_force_n.signum() * input.contact_force_rate_n_per_s <= -t.slip_grip_fade_n_per_s
}

/// Where a ground-speed source exists, the measured slip ratio decides:
/// positive when the wheel overruns the ground, negative when it lags.
fn measured_slip(input: &DetectorInput, t: &EventThresholds) -> Option<f32> {
    // At a crawl a few mm/s of sensor noise make a large ratio.
    if input.speed_mps.abs() < MEASURED_SLIP_MIN_SPEED_MPS {
        return None;
    }
    input
        .slip_ratio
        .filter(|s| s.is_finite() && s.abs() >= t.slip_ratio_on)
}

/// Below this wheel speed, m/s, the measured slip ratio is not trusted.
const MEASURED_SLIP_MIN_SPEED_MPS: f32 = 0.3;

/// A sliding wheel loses speed at least this fast, m/s^2.
const SLIDE_MIN_DECEL_MPS2: f32 = 1.0;

/// A spinning wheel gains speed at least this fast, m/s^2.
const SPIN_MIN_ACCEL_MPS2: f32 = 1.5;

/// The wheel runs ahead of the robot: the disturbance force of paper eq. 4
/// drops against the motion. The end of a speed ramp, where current and
/// acceleration fall together, keeps it near zero.
fn runs_ahead(input: &DetectorInput, t: &EventThresholds) -> bool {
    // A slipping wheel still drives against the ground; a pushed one is
    // driven by it (its contact force turns negative).
    -input.direction() * input.disturbance_n >= t.slip_force_drop_n
        && input.direction() * input.contact_force_n >= 0.0
}

/// The wheel falls behind the robot: a braking slide.
fn falls_behind(input: &DetectorInput, t: &EventThresholds) -> bool {
    input.direction() * input.disturbance_n >= t.slip_force_drop_n
}

/// Acceleration slip (paper 4.1), with its loss and recovery cycles bridged by
/// `slip_end_ms`.
#[derive(Debug, Clone, Default)]
pub struct SlipDetector {
    episode: Episode,
}

impl SlipDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let index = input.observer.tcs_index;
        let condition = input.observer.gate_condition;
        // A wheel running far ahead of the robot slips whatever the observer's
        // quadrant says (a wheel spinning up against an obstacle).
        // A push gives the same force with the wheel holding its speed.
        let spinning = -input.direction() * input.disturbance_n >= 2.0 * t.slip_force_drop_n
            && input.direction() * input.dv_mps2 > SPIN_MIN_ACCEL_MPS2;
        let measured = measured_slip(input, t).is_some_and(|s| s > 0.0);
        let start = measured
            || (runs_ahead(input, t)
                && (index >= t.slip_index_on || spinning)
                && matches!(
                    condition,
                    RefCondition::FastAcceleration | RefCondition::Constant
                ));
        self.episode.update_into(
            out,
            EventKind::Slip,
            Level::Local,
            Action::ReduceReference,
            // Over only when the wheel no longer runs ahead either.
            (
                start,
                index < t.slip_index_off
                    && !runs_ahead(input, t)
                    && measured_slip(input, t).is_none(),
            ),
            index,
            (t.slip_min_ms, t.slip_end_ms),
            input.dt_ms(),
        );
    }
}

/// Braking slip (paper 4.5): the wheel decelerates faster than the ground
/// allows, or the observer sees the slip quadrant while the reference brakes.
#[derive(Debug, Clone, Default)]
pub struct BrakingSlipDetector {
    episode: Episode,
}

impl BrakingSlipDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let index = input.observer.tcs_index;
        let decel = -input.direction() * input.dv_mps2;
        let condition = input.observer.gate_condition;
        let braking = condition.is_deceleration() || input.ref_mps.abs() < input.speed_mps.abs();
        let locking = decel > t.braking_decel_mps2;
        // A sliding wheel loses its braking load: the disturbance force jumps
        // along the motion while the observer sees the braking quadrant.
        let sliding = input.direction() * input.disturbance_n >= t.slip_force_drop_n;
        // Deceleration beyond what the ground can give proves the slide by
        // itself; otherwise the grip must be seen fading past its peak.
        let measured = measured_slip(input, t).is_some_and(|s| s < 0.0);
        let start = measured
            || braking
                && decel >= SLIDE_MIN_DECEL_MPS2
                && falls_behind(input, t)
                && (locking
                    || (grip_fading(input, t)
                        && (sliding
                            || (index >= t.slip_index_on
                                && condition == RefCondition::FastDeceleration))));
        // A steady load (pushing something) also holds the force up: a slide
        // is over once the wheel stops decelerating.
        let end = index < t.slip_index_off
            && decel < t.braking_decel_mps2 * 0.5
            && (!falls_behind(input, t) || decel < SLIDE_MIN_DECEL_MPS2);
        let severity = index.max(decel / (4.0 * t.braking_decel_mps2.max(f32::EPSILON)));
        self.episode.update_into(
            out,
            EventKind::BrakingSlip,
            Level::Local,
            Action::ReduceReference,
            (start, end),
            severity,
            (t.slip_min_ms, t.slip_end_ms),
            input.dt_ms(),
        );
    }
}

/// A short slip over a field line while the speed changes slowly.
#[derive(Debug, Clone, Default)]
pub struct LineCrossingDetector {
    episode: Episode,
}

impl LineCrossingDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, t: &EventThresholds, out: &mut EventBatch) {
        let index = input.observer.tcs_index;
        let slow = matches!(
            input.observer.gate_condition,
            RefCondition::SlowAcceleration | RefCondition::SlowDeceleration
        );
        let phase = self.episode.update_into(
            out,
            EventKind::LineCrossing,
            Level::Local,
            Action::ReduceReference,
            (
                index >= t.slip_index_on
                    && slow
                    && (runs_ahead(input, t) || falls_behind(input, t)),
                index < t.slip_index_off && !runs_ahead(input, t) && !falls_behind(input, t),
            ),
            index,
            (t.slip_min_ms, t.slip_end_ms * 0.5),
            input.dt_ms(),
        );
        // A line is crossed in a moment; anything longer is over by now.
        if phase.is_none()
            && self.episode.is_active()
            && self.episode.duration_ms() >= t.line_max_ms
        {
            self.episode.finish();
            out.push(self.episode.event(
                EventKind::LineCrossing,
                Phase::End,
                Level::Local,
                Action::ReduceReference,
                index,
            ));
        }
    }
}
