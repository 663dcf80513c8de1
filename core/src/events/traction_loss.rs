//! Loss of traction: `slip` when the wheel runs ahead of the robot,
//! `braking_slip` when it falls behind, and `line_crossing` when either
//! happens at a force well below the grip this wheel has been carrying in
//! that direction: the ground under it changed, as on a field line, which
//! only shows while the speed changes (paper 4.8). [`GripMemory`] keeps that
//! grip.

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Phase, Tuning};
use crate::math::Clamp as _;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::observer::RefCondition;
use crate::thresholds::{DetectorDetail, EventThresholds};

/// The grip fades: the contact force's magnitude falls faster than the threshold.
fn grip_fading(input: &DetectorInput, t: &EventThresholds) -> bool {
    input.contact_force_n.signum() * input.contact_force_rate_n_per_s <= -t.slip_grip_fade_n_per_s
}

/// Where a ground-speed source exists, the measured slip ratio decides:
/// positive when the wheel overruns the ground, negative when it lags.
fn measured_slip(input: &DetectorInput, (t, d): Tuning<'_>) -> Option<f32> {
    if input.speed_mps.abs() < d.measured_slip_min_speed_mps {
        return None;
    }
    input.slip_ratio.filter(|s| s.abs() >= t.slip_ratio_on)
}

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

/// The largest contact force each wheel carried lately without slipping,
/// driving and braking apart (weight transfer makes them differ).
#[derive(Debug, Clone, Copy, Default)]
pub struct GripMemory {
    driving_n: f32,
    braking_n: f32,
    recent_n: f32,
    /// The sample period the decays are for, s (0 before the first).
    period_s: f32,
    /// A sample's decay of the grip remembered.
    grip_decay: f32,
    /// A sample's decay of the recent peak.
    recent_decay: f32,
}

impl GripMemory {
    /// Takes `dt_s` as the sample period of the steps to come, with the
    /// memory's time constants in `d`: the decays are worked out once.
    pub fn retime(&mut self, dt_s: f32, d: &DetectorDetail) {
        self.period_s = dt_s;
        self.grip_decay = (-dt_s / d.grip_memory_s).exp();
        self.recent_decay = (-dt_s / d.recent_peak_s).exp();
    }

    /// Remembers this sample's contact force unless the wheel is slipping,
    /// at the period of the last [`Self::retime`].
    pub fn step(&mut self, input: &DetectorInput, slipping: bool) {
        debug_assert_eq!(input.dt_s.to_bits(), self.period_s.to_bits());
        self.driving_n *= self.grip_decay;
        self.braking_n *= self.grip_decay;
        let along = input.direction() * input.contact_force_n;
        self.recent_n = (self.recent_n * self.recent_decay).at_least(along.abs());
        if slipping {
            return;
        }
        if along >= 0.0 {
            self.driving_n = self.driving_n.at_least(along);
        } else {
            self.braking_n = self.braking_n.at_least(-along);
        }
    }

    /// An ordinary loss began: from now on the grip in its direction is what
    /// the ground just gave, so repeated cycles of one loss are judged by it.
    /// A loss on changed ground keeps the memory of the normal ground.
    pub fn on_loss(&mut self, input: &DetectorInput, ground_changed: bool) {
        if ground_changed {
            return;
        }
        if input.direction() * input.contact_force_n >= 0.0 {
            self.driving_n = self.recent_n;
        } else {
            self.braking_n = self.recent_n;
        }
    }

    /// Whether a traction loss now happens at a force the wheel usually carries
    /// in this direction with ease: the ground changed.
    pub fn ground_changed(&self, input: &DetectorInput, d: &DetectorDetail) -> bool {
        let along = input.direction() * input.contact_force_n;
        // Until the wheel has braked hard, its driving grip stands in.
        let shown = if along >= 0.0 || self.braking_n < d.line_min_grip_n {
            self.driving_n
        } else {
            self.braking_n
        };
        shown >= d.line_min_grip_n && self.recent_n < d.line_grip_share * shown
    }
}

/// A slip begins: the wheel runs ahead, the observer or a spin-up says so,
/// unless the reference decelerates; or the measured slip ratio says so.
fn slip_onset(input: &DetectorInput, tuning: Tuning<'_>) -> bool {
    let (t, d) = tuning;
    // A wheel running far ahead of the robot slips whatever the observer's
    // quadrant says (a wheel spinning up against an obstacle); a push gives
    // the same force with the wheel holding its speed.
    let spinning = -input.direction() * input.disturbance_n >= 2.0 * t.slip_force_drop_n
        && input.direction() * input.dv_mps2 > d.spin_min_accel_mps2;
    measured_slip(input, tuning).is_some_and(|s| s > 0.0)
        || (runs_ahead(input, t)
            && (input.observer.tcs_index >= t.slip_index_on || spinning)
            && !input.observer.gate_condition.is_deceleration())
}

/// A slip is over when the index is low and the wheel no longer runs ahead.
fn slip_over(input: &DetectorInput, tuning: Tuning<'_>) -> bool {
    let (t, _) = tuning;
    input.observer.tcs_index < t.slip_index_off
        && !runs_ahead(input, t)
        && measured_slip(input, tuning).is_none()
}

/// A braking slide begins: the wheel decelerates and falls behind, beyond
/// what the ground can give, or with its grip seen fading past the peak.
fn slide_onset(input: &DetectorInput, tuning: Tuning<'_>) -> bool {
    let (t, d) = tuning;
    let index = input.observer.tcs_index;
    let decel = -input.direction() * input.dv_mps2;
    let condition = input.observer.gate_condition;
    let braking = condition.is_deceleration() || input.ref_mps.abs() < input.speed_mps.abs();
    let locking = decel > t.braking_decel_mps2;
    let sliding = input.direction() * input.disturbance_n >= t.slip_force_drop_n;
    // A braking wheel runs at some slip anyway: the measured ratio counts only
    // while the wheel also falls behind.
    (measured_slip(input, tuning).is_some_and(|s| s < 0.0) && falls_behind(input, t))
        || braking
            && decel >= d.slide_min_decel_mps2
            && falls_behind(input, t)
            && (locking
                || (grip_fading(input, t)
                    && (sliding
                        || (index >= t.slip_index_on
                            && condition == RefCondition::FastDeceleration))))
}

/// A slide is over once the wheel stops decelerating: a steady load (pushing
/// something) also holds the force up.
fn slide_over(input: &DetectorInput, (t, d): Tuning<'_>) -> bool {
    let decel = -input.direction() * input.dv_mps2;
    input.observer.tcs_index < t.slip_index_off
        && decel < t.braking_decel_mps2 * 0.5
        && (!falls_behind(input, t) || decel < d.slide_min_decel_mps2)
}

/// Acceleration slip (paper 4.1), with its loss and recovery cycles bridged by
/// `slip_end_ms`.
#[derive(Debug, Clone, Default)]
pub struct SlipDetector {
    episode: Episode,
}

impl SlipDetector {
    /// Advances one sample; `ground_changed` hands the loss to line crossing.
    pub fn step(
        &mut self,
        input: &DetectorInput,
        ground_changed: bool,
        tuning: Tuning<'_>,
        out: &mut EventBatch,
    ) {
        let (t, _) = tuning;
        self.episode.update_into(
            out,
            EventKind::Slip,
            Level::Local,
            Action::ReduceReference,
            (
                || !ground_changed && slip_onset(input, tuning),
                || slip_over(input, tuning),
            ),
            || input.observer.tcs_index,
            (t.slip_min_ms, t.slip_end_ms),
            input.dt_ms(),
        );
    }
}

/// Braking slip (paper 4.5): the wheel decelerates faster than the ground
/// allows, or its grip fades while the reference brakes.
#[derive(Debug, Clone, Default)]
pub struct BrakingSlipDetector {
    episode: Episode,
}

impl BrakingSlipDetector {
    /// Advances one sample; `ground_changed` hands the loss to line crossing.
    pub fn step(
        &mut self,
        input: &DetectorInput,
        ground_changed: bool,
        tuning: Tuning<'_>,
        out: &mut EventBatch,
    ) {
        let (t, _) = tuning;
        let severity = || {
            let decel = -input.direction() * input.dv_mps2;
            let index = input.observer.tcs_index;
            index.max(decel / (4.0 * t.braking_decel_mps2.max(f32::EPSILON)))
        };
        self.episode.update_into(
            out,
            EventKind::BrakingSlip,
            Level::Local,
            Action::ReduceReference,
            (
                || !ground_changed && slide_onset(input, tuning),
                || slide_over(input, tuning),
            ),
            severity,
            (t.slip_min_ms, t.slip_end_ms),
            input.dt_ms(),
        );
    }
}

/// A short traction loss where the ground changed under the wheel: a field line.
#[derive(Debug, Clone, Default)]
pub struct LineCrossingDetector {
    episode: Episode,
}

impl LineCrossingDetector {
    /// Advances one sample; `ground_changed` comes from the wheel's [`GripMemory`].
    pub fn step(
        &mut self,
        input: &DetectorInput,
        ground_changed: bool,
        tuning: Tuning<'_>,
        out: &mut EventBatch,
    ) {
        let (t, _) = tuning;
        let index = input.observer.tcs_index;
        let phase = self.episode.update_into(
            out,
            EventKind::LineCrossing,
            Level::Local,
            Action::ReduceReference,
            (
                || ground_changed && (slip_onset(input, tuning) || slide_onset(input, tuning)),
                || slip_over(input, tuning) && slide_over(input, tuning),
            ),
            || index,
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
