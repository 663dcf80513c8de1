//! Robot-level detection from both wheels at once, for what one wheel cannot
//! tell alone (paper sec. 3: the robot level knows the wheel configuration).
//! A lateral hit's yaw moment loads one wheel and unloads the other: their
//! disturbance forces step in opposite directions, where a frontal impact, a
//! reversal or a slip of both wheels moves them together. The main computer
//! runs this beside the nodes; its events concern the whole robot.

use super::episode::Episode;
use super::{Action, ActiveKinds, DetectorInput, EventBatch, EventKind, Level, Phase};
use crate::thresholds::EventThresholds;

/// Samples of disturbance force kept for a step, the longest window.
const HISTORY: usize = 64;
/// Each wheel's step must reach this share of the threshold, in opposite directions.
const OPPOSED_SHARE: f32 = 0.3;
/// A lateral step below this share of its threshold has passed.
const RELEASE_SHARE: f32 = 0.5;
/// How long in ms the step must stay below its release share.
const RELEASE_MS: f32 = 20.0;
/// How long in ms the step must last to count.
const HOLD_MS: f32 = 2.0;
/// A reference that moved less than this over the window holds, m/s.
const HOLDING_MPS: f32 = 0.05;

/// Change of a force over a fixed window, from a ring of past samples.
#[derive(Debug, Clone)]
pub struct WindowedStep {
    history_n: [f32; HISTORY],
    next: usize,
    filled: usize,
}

impl Default for WindowedStep {
    fn default() -> Self {
        Self {
            history_n: [0.0; HISTORY],
            next: 0,
            filled: 0,
        }
    }
}

impl WindowedStep {
    /// Records `force_n` and returns its change over the last `window`
    /// samples (0 until that much history exists), N.
    pub fn step(&mut self, force_n: f32, window: usize) -> f32 {
        let window = window.clamp(1, HISTORY - 1);
        let force_n = if force_n.is_finite() {
            force_n
        } else {
            self.history_n[(self.next + HISTORY - 1) % HISTORY]
        };
        let then = self.history_n[(self.next + HISTORY - window) % HISTORY];
        self.history_n[self.next] = force_n;
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);
        if self.filled <= window {
            0.0
        } else {
            force_n - then
        }
    }
}

/// A hit from the side: opposite steps of the two wheels' disturbance forces
/// while both references hold.
#[derive(Debug, Clone, Default)]
pub struct LateralCollisionDetector {
    episode: Episode,
    steps: [WindowedStep; 2],
    references: [WindowedStep; 2],
}

impl LateralCollisionDetector {
    /// Advances one sample of both wheels; `explained` says a wheel's own
    /// event (a slip, a bump, a block) accounts for the forces.
    pub fn step(
        &mut self,
        wheels: [&DetectorInput; 2],
        explained: bool,
        t: &EventThresholds,
        out: &mut EventBatch,
    ) {
        let window = (t.lateral_window_ms / wheels[0].dt_ms().max(f32::EPSILON)).round() as usize;
        let [left, right] = [0, 1].map(|i| {
            let w = wheels[i];
            w.direction() * self.steps[i].step(w.disturbance_n, window)
        });
        let spread_n = (left - right).abs();
        let opposed = left * right < 0.0
            && left.abs().min(right.abs()) >= OPPOSED_SHARE * t.lateral_force_step_n;
        // The references hold (the wheels' own tracking may not: the hit
        // slows one of them).
        let mut holding = true;
        for (reference, w) in self.references.iter_mut().zip(wheels) {
            holding &= reference.step(w.ref_mps, window).abs() < HOLDING_MPS && w.ref_mps != 0.0;
        }
        let hit = holding && !explained && opposed && spread_n > t.lateral_force_step_n;
        let dt_ms = wheels[0].dt_ms();
        let phase = self.episode.update_into(
            out,
            EventKind::LateralCollision,
            Level::Local,
            Action::MarkOdometry,
            (hit, spread_n < RELEASE_SHARE * t.lateral_force_step_n),
            spread_n / (3.0 * t.lateral_force_step_n.max(f32::EPSILON)),
            (HOLD_MS, RELEASE_MS),
            dt_ms,
        );
        if phase.is_none()
            && self.episode.is_active()
            && self.episode.duration_ms() >= t.lateral_max_ms
        {
            self.episode.finish();
            out.push(self.episode.event(
                EventKind::LateralCollision,
                Phase::End,
                Level::Local,
                Action::MarkOdometry,
                0.0,
            ));
        }
    }
}

/// Every robot-level detector.
#[derive(Debug, Clone, Default)]
pub struct RobotEventBank {
    lateral: LateralCollisionDetector,
}

impl RobotEventBank {
    /// Fresh detectors.
    pub fn new() -> Self {
        Self::default()
    }

    /// Runs every robot-level detector on one sample of the left and right
    /// wheel, with the kinds each wheel's node has active.
    pub fn step(
        &mut self,
        wheels: [&DetectorInput; 2],
        active: [ActiveKinds; 2],
        t: &EventThresholds,
    ) -> EventBatch {
        let mut batch = EventBatch::default();
        let explained = active.iter().any(|a| {
            a.traction_lost()
                || a.contains(EventKind::UnevenGround)
                || a.contains(EventKind::Blocking)
                || a.contains(EventKind::WheelLifted)
        });
        self.lateral.step(wheels, explained, t, &mut batch);
        batch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::{ObserverOutput, RefCondition, WheelState};
    use crate::thresholds::Thresholds;

    fn wheel(disturbance_n: f32) -> DetectorInput {
        DetectorInput {
            dt_s: 0.001,
            speed_mps: 1.0,
            ref_mps: 1.0,
            current_a: 1.0,
            dv_mps2: 0.0,
            contact_force_n: 5.0,
            mu_est: 0.05,
            contact_force_rate_n_per_s: 0.0,
            slip_ratio: None,
            disturbance_n,
            observer: ObserverOutput {
                state: WheelState::Steady,
                raw_state: WheelState::Steady,
                ref_condition: RefCondition::Constant,
                gate_condition: RefCondition::Constant,
                direction: 1.0,
                evidence: 0.0,
                gate_weight: 0.0,
                tcs_index: 0.0,
            },
        }
    }

    fn run(profile: impl Fn(usize) -> (f32, f32)) -> Vec<(usize, Phase)> {
        let t = Thresholds::default().events;
        let mut bank = RobotEventBank::new();
        let mut phases = Vec::new();
        for k in 0..600 {
            let (l, r) = profile(k);
            let calm = [ActiveKinds::default(); 2];
            for e in bank.step([&wheel(l), &wheel(r)], calm, &t).iter() {
                phases.push((k, e.phase));
            }
        }
        phases
    }

    #[test]
    fn opposite_steps_are_a_side_hit() {
        // From 300 ms the right wheel takes 110 N, the left is relieved of 30 N.
        let ramp = |k: usize| ((k.saturating_sub(300)) as f32 / 15.0).min(1.0);
        let phases = run(|k| (5.0 - 30.0 * ramp(k), 5.0 + 110.0 * ramp(k)));
        let start = phases
            .iter()
            .find(|(_, p)| *p == Phase::Start)
            .expect("a hit");
        assert!((300..330).contains(&start.0), "started at {}", start.0);
    }

    #[test]
    fn steps_together_are_not_a_side_hit() {
        // A frontal impact loads both wheels at once.
        let ramp = |k: usize| ((k.saturating_sub(300)) as f32 / 15.0).min(1.0);
        assert!(run(|k| (5.0 + 150.0 * ramp(k), 5.0 + 140.0 * ramp(k))).is_empty());
    }

    #[test]
    fn windowed_step_measures_the_change_over_its_window() {
        let mut step = WindowedStep::default();
        let out: Vec<f32> = (0..30).map(|k| step.step(k as f32, 10)).collect();
        assert_eq!(out[5], 0.0);
        assert_eq!(out[20], 10.0);
    }
}
