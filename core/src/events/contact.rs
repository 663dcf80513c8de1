//! The wheel's contact with the field: `wheel_lifted` (no contact force while
//! the wheel is driven, paper 4.7, a robot-level event) and `uneven_ground`
//! (a fluctuating disturbance force at constant reference, paper 4.9).

use super::episode::Episode;
use super::{Action, DetectorInput, EventBatch, EventKind, Level, Tuning};
use crate::config::DEFAULT_DRIVEN_MASS_KG;
use crate::math::Clamp as _;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::observer::RefCondition;
use crate::thresholds::EventThresholds;

/// The wheel accelerates with no contact force: only its own inertia resists.
#[derive(Debug, Clone, Default)]
pub struct WheelLiftedDetector {
    episode: Episode,
}

impl WheelLiftedDetector {
    /// Advances one sample.
    pub fn step(&mut self, input: &DetectorInput, (t, d): Tuning<'_>, out: &mut EventBatch) {
        let mu = input.mu_est.abs();
        self.episode.update_into(
            out,
            EventKind::WheelLifted,
            Level::Global,
            Action::StopMotor,
            (
                || mu < t.lifted_mu_max && input.direction() * input.dv_mps2 > t.lifted_accel_mps2,
                || mu > t.lifted_contact_mu,
            ),
            || 1.0 - mu / t.lifted_mu_max.at_least(f32::EPSILON),
            (t.lifted_min_ms, d.lift_contact_ms),
            input.dt_ms(),
        );
    }
}

/// Spread of the disturbance force around its running mean at constant
/// reference, judged against the mass the wheel drives: a bump's push on
/// the axle grows with the load on it, and so does the encoder's noise in
/// the disturbance (the driven mass times a noisy acceleration).
#[derive(Debug, Clone)]
pub struct UnevenGroundDetector {
    episode: Episode,
    driven_mass_kg: f32,
    mean_force_n: f32,
    variance_n2: f32,
    cruise_ms: f32,
}

impl Default for UnevenGroundDetector {
    fn default() -> Self {
        Self::new(DEFAULT_DRIVEN_MASS_KG)
    }
}

impl UnevenGroundDetector {
    /// A detector for a wheel that drives `driven_mass_kg`.
    pub fn new(driven_mass_kg: f32) -> Self {
        Self {
            episode: Episode::default(),
            driven_mass_kg,
            mean_force_n: 0.0,
            variance_n2: 0.0,
            cruise_ms: 0.0,
        }
    }

    /// The spread in N that marks uneven ground for this wheel.
    fn threshold_n(&self, t: &EventThresholds) -> f32 {
        // Both validated finite: no NaN to weigh, as `f32::max` would.
        let per_mass_n = t.uneven_accel_std_mps2 * self.driven_mass_kg;
        if per_mass_n > t.uneven_force_std_n {
            per_mass_n
        } else {
            t.uneven_force_std_n
        }
    }

    /// Advances one sample.
    /// `disturbed` says another event of the wheel (a traction loss, a
    /// lift, a block) moves the force now: the ground is judged only in
    /// calm cruising.
    pub fn step(
        &mut self,
        input: &DetectorInput,
        disturbed: bool,
        (t, d): Tuning<'_>,
        out: &mut EventBatch,
    ) {
        // Within 0 to 1: a positive period, time constants validated positive.
        let smoothing = |tau_ms: f32| input.dt_ms() / (tau_ms + input.dt_ms());
        // Bumps push on the axle, not on the tyre's grip: they show in the
        // disturbance force of the whole driven mass.
        let force = input.disturbance_n;
        let steady_ref = input.ref_condition() == RefCondition::Constant
            && input.speed_mps.abs() >= t.uneven_min_speed_mps
            && !disturbed;
        self.cruise_ms = if steady_ref {
            self.cruise_ms + input.dt_ms()
        } else {
            0.0
        };
        let cruising = self.cruise_ms >= d.uneven_settle_ms;
        let spread_n = if cruising {
            let deviation = force - self.mean_force_n;
            self.mean_force_n += smoothing(d.uneven_mean_ms) * deviation;
            self.variance_n2 +=
                smoothing(t.uneven_window_ms) * (deviation * deviation - self.variance_n2);
            self.variance_n2.sqrt()
        } else {
            // Forget the transient: the spread is measured from the settled force.
            self.mean_force_n = force;
            self.variance_n2 = 0.0;
            0.0
        };
        let threshold_n = self.threshold_n(t);
        self.episode.update_into(
            out,
            EventKind::UnevenGround,
            Level::Local,
            Action::None,
            (
                || cruising && spread_n > threshold_n,
                || spread_n < d.uneven_release_share * threshold_n,
            ),
            || spread_n / (3.0 * threshold_n.at_least(f32::EPSILON)),
            (d.uneven_hold_ms, d.uneven_release_ms),
            input.dt_ms(),
        );
    }

    /// Current spread of the contact force, N.
    pub fn spread_n(&self) -> f32 {
        self.variance_n2.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::{Phase, sample};
    use crate::thresholds::{DetectorDetail, EventThresholds};

    /// Cruises at 1 m/s for 2 s with a disturbance force swinging by
    /// `amplitude_n` at `hz`; the uneven-ground events raised.
    fn cruise(amplitude_n: f32, hz: f32) -> usize {
        cruise_driving(amplitude_n, hz, DEFAULT_DRIVEN_MASS_KG)
    }

    /// [`cruise`] for a wheel that drives `driven_mass_kg`.
    fn cruise_driving(amplitude_n: f32, hz: f32, driven_mass_kg: f32) -> usize {
        let (t, d) = (EventThresholds::default(), DetectorDetail::default());
        let mut detector = UnevenGroundDetector::new(driven_mass_kg);
        let mut raised = 0;
        for ms in 0..2000u16 {
            let mut input = sample(1.0, 1.0, 20.0);
            let phase = core::f32::consts::TAU * hz * f32::from(ms) / 1000.0;
            input.disturbance_n = amplitude_n * phase.sin();
            let mut out = EventBatch::default();
            detector.step(&input, false, (&t, &d), &mut out);
            raised += out.iter().filter(|e| e.phase == Phase::Start).count();
        }
        raised
    }

    #[test]
    fn bumps_under_the_wheel_are_uneven_ground() {
        // 7 cm bumps at 1 m/s.
        assert_eq!(cruise(15.0, 14.0), 1);
    }

    #[test]
    fn the_speed_loop_hunting_slowly_is_not_uneven_ground() {
        assert_eq!(cruise(15.0, 2.0), 0);
        // Ground as calm as the sensor noise.
        assert_eq!(cruise(3.0, 14.0), 0);
    }

    #[test]
    fn the_spread_that_marks_uneven_ground_grows_with_the_mass_the_wheel_drives() {
        // A 41 kg robot's speed loop hunting on the encoder's steps: 7 N of
        // spread, its noise, not the ground.
        assert_eq!(cruise_driving(10.0, 21.0, 20.5), 0);
        // A 19 kg robot's bumps push with the load on its wheels: 5 N.
        assert_eq!(cruise_driving(7.0, 21.0, 9.5), 1);
    }
}
