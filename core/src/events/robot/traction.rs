//! Traction losses of one wheel, told at the robot level against the
//! chassis model ([`super::ground`]): the wheel is suspect once it
//! accelerates away from what its ground can do, and it has lost traction
//! once its estimated slip ratio has run on past the slip at which its
//! friction was highest (past the peak of the friction curve), or has grown
//! past any grip. `slip` when it overruns the ground, `braking_slip` when it
//! lags it; [`super::RobotEventBank`] turns a loss on changed ground into a
//! `line_crossing` when both wheels meet it.

use super::RobotTuning;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::thresholds::RobotThresholds;

/// Where a wheel stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum TractionPhase {
    /// It rolls with the chassis.
    #[default]
    Rolling,
    /// It accelerates away from the ground: the model carries on alone.
    Suspect,
    /// It has lost traction.
    Lost,
}

/// What a wheel's traction did this sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TractionStep {
    /// The phase after this sample.
    pub phase: TractionPhase,
    /// A loss began this sample, with its slip ratio's sign (+1 overrun, -1 lag).
    pub started: Option<f32>,
    /// A loss ended this sample.
    pub ended: bool,
    /// Estimated slip ratio, signed.
    pub slip_ratio: f32,
    /// Friction in use, |contact force| / normal load.
    pub mu: f32,
    /// The wheel was lost for the longest time a loss can last, or carried
    /// less than a sliding wheel for a while: the model has lost it, not the
    /// ground.
    pub timed_out: bool,
    /// The wheel turns against its ground's motion, either at a slip's
    /// speed, and its contact force points the way it slips.
    pub counter_rotating: bool,
}

/// What the detector reads for one wheel in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSignals {
    /// Sample period, s.
    pub dt_s: f32,
    /// Wheel speed, m/s.
    pub speed_mps: f32,
    /// Wheel acceleration (filtered as the contact force), m/s^2.
    pub accel_mps2: f32,
    /// Contact force, N.
    pub contact_force_n: f32,
    /// Estimated normal load, N.
    pub normal_n: f32,
    /// Ground speed under the wheel from the chassis model, m/s.
    pub ground_mps: f32,
    /// Acceleration the forces give the ground point, m/s^2.
    pub ground_accel_mps2: f32,
    /// Whether the wheel rolls over uneven ground, whose bumps push the
    /// chassis where the model cannot see: only a gross slip is told there.
    pub rough: bool,
    /// Whether a lift holds either wheel: a lifted wheel carries nothing,
    /// sliding or not.
    pub lifted: bool,
}

/// What one sample shows of a wheel against its ground.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reading {
    slip: f32,
    mu: f32,
    /// The wheel or its ground moves fast enough to judge a slip.
    fast: bool,
    /// The slip is the way the contact force drives the wheel.
    consistent: bool,
    /// The wheel runs away from its ground.
    diverging: bool,
    /// The slip has run past the one the friction peaked at.
    past_peak: bool,
    /// A suspect wheel has run away from its ground by more than the
    /// model's error could have made.
    ran_away: bool,
}

/// One wheel's traction-loss detector.
#[derive(Debug, Clone, Default)]
pub struct TractionLossDetector {
    phase: TractionPhase,
    divergence_mps2: f32,
    diverging_ms: f32,
    settled_ms: f32,
    settled_slip: f32,
    /// Slip speed when the wheel became suspect, m/s.
    suspect_slip_mps: f32,
    /// The most slip speed the model's own error could have built since,
    /// m/s: the uncertain share of its acceleration, summed over the time.
    model_error_mps: f32,
    onset_slip: f32,
    phase_ms: f32,
    released_ms: f32,
    mu_filtered: f32,
    peak_mu: f32,
    peak_slip: f32,
    /// Time a lost wheel has carried less than a sliding one would, ms.
    unloaded_ms: f32,
}

/// Slip ratio of a wheel at `wheel_mps` over ground at `ground_mps`, with
/// the speed scale held at `min_mps` near standstill.
pub fn slip_ratio(wheel_mps: f32, ground_mps: f32, min_mps: f32) -> f32 {
    let scale = wheel_mps.abs().max(ground_mps.abs()).max(min_mps);
    let direction = if wheel_mps.abs() >= ground_mps.abs() {
        wheel_mps.signum()
    } else {
        ground_mps.signum()
    };
    (direction * (wheel_mps - ground_mps) / scale).clamp(-1.0, 1.0)
}

impl TractionLossDetector {
    /// The phase after the last sample.
    pub fn phase(&self) -> TractionPhase {
        self.phase
    }

    /// Whether the wheel rolls with the chassis.
    pub fn trusted(&self) -> bool {
        self.phase == TractionPhase::Rolling
    }

    /// Follows the highest friction lately and the slip it came at (the
    /// high fades while the wheel rolls, so it is the last manoeuvre's);
    /// returns whether the slip has run past it by the margin.
    fn past_peak(&mut self, slip: f32, mu: f32, dt_ms: f32, tuning: RobotTuning<'_>) -> bool {
        let (t, d) = tuning;
        let alpha = (dt_ms / (t.slip_mu_filter_ms + dt_ms)).clamp(0.0, 1.0);
        self.mu_filtered += alpha * (mu - self.mu_filtered);
        if self.phase == TractionPhase::Rolling {
            self.peak_mu -= dt_ms / t.slip_peak_memory_ms.max(f32::EPSILON) * self.peak_mu;
        }
        if self.mu_filtered > self.peak_mu + d.peak_margin_mu || self.peak_mu <= 0.0 {
            self.peak_mu = self.mu_filtered;
            self.peak_slip = slip.abs();
        }
        slip.abs() - self.peak_slip >= t.slip_past_peak
    }

    /// Advances one sample.
    pub fn step(&mut self, w: &WheelSignals, tuning: RobotTuning<'_>) -> TractionStep {
        let (t, _) = tuning;
        let dt_ms = w.dt_s * 1000.0;
        let slip = slip_ratio(w.speed_mps, w.ground_mps, t.slip_min_speed_mps);
        let mu = if w.normal_n > 1.0 {
            w.contact_force_n.abs() / w.normal_n
        } else {
            0.0
        };
        let mut out = TractionStep {
            phase: self.phase,
            slip_ratio: slip,
            mu,
            ..TractionStep::default()
        };
        let fast = w.speed_mps.abs().max(w.ground_mps.abs()) >= t.slip_min_speed_mps;
        // A slipping wheel drives the chassis the way it slides: a lag
        // under a driving force is a push, not a slide. The slip ratio is
        // signed against the direction of travel, the force along the axis.
        let travel = if w.speed_mps.abs() >= w.ground_mps.abs() {
            w.speed_mps.signum()
        } else {
            w.ground_mps.signum()
        };
        let consistent = slip * w.contact_force_n * travel > 0.0;
        out.counter_rotating = consistent && fast && w.speed_mps * w.ground_mps < 0.0;
        self.phase_ms += dt_ms;
        let diverging = self.follow_divergence(w, slip, fast, dt_ms, t);
        let past_peak = self.past_peak(slip, mu, dt_ms, tuning);
        // A wheel that slides carries the friction of sliding: one that
        // carries next to nothing rolls, and the model has drifted.
        let ran_away =
            self.phase == TractionPhase::Suspect && mu >= t.slip_mu_min && self.ran_away(w);
        let reading = Reading {
            slip,
            mu,
            fast,
            consistent,
            diverging,
            past_peak,
            ran_away,
        };
        self.advance_phase(w, &reading, dt_ms, t, &mut out);
        out.phase = self.phase;
        out
    }

    /// Follows how fast the wheel accelerates away from its ground, and how
    /// long its slip has held still; returns whether it runs away now.
    fn follow_divergence(
        &mut self,
        w: &WheelSignals,
        slip: f32,
        fast: bool,
        dt_ms: f32,
        t: &RobotThresholds,
    ) -> bool {
        let raw = w.accel_mps2 - w.ground_accel_mps2;
        if raw.is_finite() {
            let alpha = (dt_ms / (t.slip_divergence_filter_ms + dt_ms)).clamp(0.0, 1.0);
            self.divergence_mps2 += alpha * (raw - self.divergence_mps2);
        }
        let limit = t
            .slip_divergence_mps2
            .max(t.slip_divergence_share * w.ground_accel_mps2.abs());
        // The wheel runs away the way its force drives it.
        let along = self.divergence_mps2 * w.contact_force_n > 0.0;
        let diverging = fast && along && self.divergence_mps2.abs() >= limit;
        if self.phase == TractionPhase::Suspect {
            self.model_error_mps +=
                t.slip_model_error_share * w.ground_accel_mps2.abs() * dt_ms / 1000.0;
        }
        // Back with its ground: no divergence, and the slip no longer moving.
        let settled = self.divergence_mps2.abs() < 0.5 * limit;
        if settled && (slip - self.settled_slip).abs() < t.slip_release_ratio {
            self.settled_ms += dt_ms;
        } else {
            self.settled_ms = 0.0;
            self.settled_slip = slip;
        }
        diverging
    }

    /// Moves the wheel on between rolling, suspect and lost.
    fn advance_phase(
        &mut self,
        w: &WheelSignals,
        r: &Reading,
        dt_ms: f32,
        t: &RobotThresholds,
        out: &mut TractionStep,
    ) {
        match self.phase {
            TractionPhase::Rolling => {
                self.diverging_ms = if r.diverging {
                    self.diverging_ms + dt_ms
                } else {
                    0.0
                };
                if self.diverging_ms >= t.slip_suspect_ms.max(dt_ms) {
                    self.enter(TractionPhase::Suspect);
                    self.suspect_slip_mps = (w.speed_mps - w.ground_mps).abs();
                    self.model_error_mps = 0.0;
                }
            }
            TractionPhase::Suspect => {
                if Self::lost(w, r, self.peak_mu, t) {
                    self.enter(TractionPhase::Lost);
                    self.onset_slip = r.slip.abs();
                    out.started = Some(r.slip.signum());
                } else if self.released(r.slip, r.fast, dt_ms, t)
                    || (self.settled_ms >= t.slip_release_ms && !r.ran_away)
                {
                    self.enter(TractionPhase::Rolling);
                }
            }
            TractionPhase::Lost => {
                // A wheel carrying less than any sliding wheel does rolls:
                // the model has lost it (the yaw a single trusted wheel
                // cannot correct), as when a loss lasts too long.
                self.unloaded_ms = if r.mu < t.slip_slide_mu && !w.lifted {
                    self.unloaded_ms + dt_ms
                } else {
                    0.0
                };
                out.timed_out =
                    self.phase_ms >= t.slip_max_ms || self.unloaded_ms >= t.slip_slide_release_ms;
                if self.released(r.slip, r.fast, dt_ms, t) || out.timed_out {
                    self.enter(TractionPhase::Rolling);
                    out.ended = true;
                }
            }
        }
    }

    /// Whether a suspect wheel has lost traction: still running away now
    /// (or run away further than the model's error reaches), by a speed
    /// that means something, with friction shown up to `peak_mu`.
    fn lost(w: &WheelSignals, r: &Reading, peak_mu: f32, t: &RobotThresholds) -> bool {
        let running = r.diverging || r.ran_away || r.slip.abs() >= t.slip_ratio_hard;
        let slip_speed = (w.speed_mps - w.ground_mps).abs();
        r.fast
            && r.consistent
            && running
            && peak_mu.max(r.mu) >= t.slip_mu_min
            && r.mu >= t.slip_slide_mu
            && slip_speed >= t.slip_speed_min_mps
            && (r.slip.abs() >= t.slip_ratio_hard
                || (r.slip.abs() >= t.slip_ratio_min && r.past_peak && !w.rough))
    }

    /// Ends whatever the wheel is suspect of or losing, trusting it again;
    /// returns whether a loss ended.
    pub fn reset(&mut self) -> bool {
        let lost = self.phase == TractionPhase::Lost;
        self.enter(TractionPhase::Rolling);
        lost
    }

    fn enter(&mut self, phase: TractionPhase) {
        self.phase = phase;
        self.phase_ms = 0.0;
        self.unloaded_ms = 0.0;
        self.released_ms = 0.0;
        self.diverging_ms = 0.0;
    }

    /// Whether the wheel has been back on its ground long enough (its
    /// slip small, or the wheel stopped), or lost for the longest time.
    fn released(&mut self, slip: f32, fast: bool, dt_ms: f32, t: &RobotThresholds) -> bool {
        // Back under the slip it broke loose at: in the friction curve's
        // stable part again.
        let release = if self.phase == TractionPhase::Lost {
            t.slip_release_ratio.max(0.8 * self.onset_slip)
        } else {
            t.slip_release_ratio
        };
        self.released_ms = if slip.abs() < release || !fast {
            self.released_ms + dt_ms
        } else {
            0.0
        };
        self.released_ms >= t.slip_release_ms || self.phase_ms >= t.slip_max_ms
    }

    /// Whether a suspect wheel has run away from its ground by more than
    /// the model's error could have built since it became suspect. One
    /// back at a steady slip with nothing diverging was the model's error,
    /// unless the slip it settled at is more than that error makes (a
    /// wheel that broke loose at the start of a hard brake slides on at a
    /// steady lag).
    fn ran_away(&self, w: &WheelSignals) -> bool {
        let slip_mps = (w.speed_mps - w.ground_mps).abs();
        slip_mps - self.suspect_slip_mps > self.model_error_mps
    }
}

/// The largest friction the wheels carried lately, or the field's known
/// grip if more: a loss far below it happened on changed ground.
#[derive(Debug, Clone, Copy, Default)]
pub struct GripShown {
    mu: f32,
}

impl GripShown {
    /// Remembers the wheels' friction, forgetting over `memory_s`. Whatever
    /// a wheel does, rolling, suspect or sliding, the ground gave it the
    /// friction it carried: a hard brake shows the ground's grip before
    /// the wheel is found to slip.
    pub fn step(&mut self, mu: [f32; 2], dt_s: f32, memory_s: f32) {
        self.mu *= (-dt_s / memory_s.max(f32::EPSILON)).exp();
        for mu in mu {
            if mu.is_finite() {
                self.mu = self.mu.max(mu);
            }
        }
    }

    /// The grip shown, as a friction coefficient.
    pub fn mu(&self) -> f32 {
        self.mu
    }

    /// Whether a loss at friction `mu` is on ground that grips less than
    /// the wheels have shown, or than the field is known to.
    pub fn changed_ground(&self, mu: f32, t: &RobotThresholds) -> bool {
        let shown = self.mu.max(t.field_grip_mu);
        shown >= t.line_min_grip_mu && mu < t.line_grip_share * shown
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thresholds::Thresholds;

    /// A wheel at `speed` m/s over ground the model puts at `ground`,
    /// accelerating away from it at `accel`, driving with 60 N on 70 N.
    fn wheel(speed: f32, ground: f32, accel: f32) -> WheelSignals {
        WheelSignals {
            dt_s: 0.001,
            speed_mps: speed,
            accel_mps2: accel,
            contact_force_n: 60.0,
            normal_n: 70.0,
            ground_mps: ground,
            ground_accel_mps2: 0.0,
            rough: false,
            lifted: false,
        }
    }

    #[test]
    fn a_loss_the_model_never_lets_go_times_out_once() {
        let t = Thresholds::default();
        let tuning = (&t.robot, &t.detectors);
        let mut detector = TractionLossDetector::default();
        let mut started = 0;
        let mut timed_out_at = Vec::new();
        for ms in 0..2_000_u32 {
            // Spinning up away from a ground that stays at 1 m/s for 50 ms,
            // then held at twice its speed.
            let speed = if ms < 50 { 1.0 + 0.02 * ms as f32 } else { 2.0 };
            let accel = if ms < 50 { 20.0 } else { 0.0 };
            let step = detector.step(&wheel(speed, 1.0, accel), tuning);
            started += usize::from(step.started.is_some());
            if step.timed_out {
                timed_out_at.push(ms);
            }
            assert!(!step.counter_rotating, "both turn forward");
        }
        assert_eq!(started, 1);
        assert_eq!(timed_out_at.len(), 1, "{timed_out_at:?}");
        let lost_for_ms = timed_out_at[0] as f32;
        assert!(
            lost_for_ms >= t.robot.slip_max_ms && lost_for_ms < t.robot.slip_max_ms + 100.0,
            "{lost_for_ms}"
        );
    }

    /// Spins a wheel loose as in the test above, then holds it at twice its
    /// ground's speed carrying `force_n` (on 70 N) from 300 ms on, `lifted`
    /// or not; returns the ms after 300 at which the loss ended, if it did
    /// within a second.
    fn lost_then_carrying(force_n: f32, lifted: bool) -> Option<u32> {
        let t = Thresholds::default();
        let tuning = (&t.robot, &t.detectors);
        let mut detector = TractionLossDetector::default();
        for ms in 0..1_300_u32 {
            let speed = if ms < 50 { 1.0 + 0.02 * ms as f32 } else { 2.0 };
            let accel = if ms < 50 { 20.0 } else { 0.0 };
            let mut w = wheel(speed, 1.0, accel);
            if ms >= 300 {
                w.contact_force_n = force_n;
                w.lifted = lifted;
            }
            let step = detector.step(&w, tuning);
            if ms < 300 {
                assert!(!step.ended, "the slide holds at {ms} ms");
            } else if step.ended {
                assert!(step.timed_out, "the model is put back on the wheels");
                return Some(ms - 300);
            }
        }
        None
    }

    #[test]
    fn a_lost_wheel_carrying_less_than_any_sliding_one_rolls_unless_a_lift_holds_a_wheel() {
        let release_ms = Thresholds::default().robot.slip_slide_release_ms;
        // 4 N on 70 N: mu 0.06, under any sliding friction.
        let ended = lost_then_carrying(4.0, false);
        assert!(
            ended.is_some_and(|ms| ms as f32 >= release_ms - 1.0 && (ms as f32) < release_ms + 5.0),
            "{ended:?}"
        );
        // 14 N: mu 0.2, a wheel that slides on.
        assert_eq!(lost_then_carrying(14.0, false), None);
        // A lifted wheel carries nothing whether it slides or not.
        assert_eq!(lost_then_carrying(4.0, true), None);
    }

    #[test]
    fn a_loss_far_under_the_fields_grip_is_on_changed_ground_before_any_grip_was_shown() {
        let mut t = Thresholds::default().robot;
        // Cruising: the wheels carried mu 0.05, too little to compare with.
        let mut grip = GripShown::default();
        grip.step([0.05; 2], 0.001, t.line_grip_memory_s);
        // A loss at mu 0.4 (a line's peak): under 0.85 of a field known to
        // grip 0.7 (0.595), so the ground changed...
        t.field_grip_mu = 0.7;
        assert!(grip.changed_ground(0.4, &t));
        // ... but not under a field that grips 0.45 (0.38), nor with the
        // field unknown and only mu 0.05 shown.
        t.field_grip_mu = 0.45;
        assert!(!grip.changed_ground(0.4, &t));
        t.field_grip_mu = 0.0;
        assert!(!grip.changed_ground(0.4, &t));
    }

    /// Braking: the ground slows at 4 m/s^2 from 1.5 m/s; the wheel breaks
    /// loose over 40 ms while its braking force builds to 50 N, then slides
    /// on at the lag it reached, with `sliding_force_n` from then on.
    /// Returns the ms at which a loss started, if one did.
    fn steady_slide(sliding_force_n: f32) -> Option<u32> {
        let t = Thresholds::default();
        let tuning = (&t.robot, &t.detectors);
        let mut detector = TractionLossDetector::default();
        let mut lag = 0.0;
        for ms in 0..200_u32 {
            let breaking_loose = ms < 40;
            let extra_decel = if breaking_loose { 8.0 } else { 0.0 };
            lag += extra_decel * 0.001;
            let ground = 1.5 - 4.0 * ms as f32 * 0.001;
            let mut w = wheel(ground - lag, ground, -4.0 - extra_decel);
            w.ground_accel_mps2 = -4.0;
            w.contact_force_n = if breaking_loose {
                -50.0 * ms as f32 / 40.0
            } else {
                sliding_force_n
            };
            if detector.step(&w, tuning).started.is_some() {
                return Some(ms);
            }
        }
        None
    }

    #[test]
    fn a_wheel_sliding_on_at_a_steady_lag_past_the_models_error_has_lost_traction() {
        // 0.32 m/s of lag, where the model's error could have built some 0.04
        // m/s by then: the wheel slides, carrying the friction of sliding.
        let started = steady_slide(-50.0);
        assert!(started.is_some_and(|ms| ms > 40 && ms < 150), "{started:?}");
        // The same lag with the wheel carrying nothing is the model's drift.
        assert_eq!(steady_slide(-1.0), None);
    }

    #[test]
    fn a_wheel_spun_against_its_ground_counter_rotates() {
        let t = Thresholds::default();
        let spun_against = |ground: f32| {
            let mut signals = wheel(-0.8, ground, -10.0);
            signals.contact_force_n = -60.0;
            TractionLossDetector::default().step(&signals, (&t.robot, &t.detectors))
        };
        let step = spun_against(0.6);
        assert!(step.counter_rotating);
        assert!(step.slip_ratio > 0.0, "an overrun the new way");
        // The chassis still creeping the old way, slower than a slip counts.
        assert!(spun_against(0.05).counter_rotating);
    }
}
