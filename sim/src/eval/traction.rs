//! Traction control on versus off, from the truth of the physics: time to
//! stop from 1.2 m/s (`braking`), time to regain traction after a 1.2 m/s to
//! -1.2 m/s reversal (`reversal`), and time and slip to reach 2 m/s from rest
//! (`acceleration`).

use datcos_core::events::EventKind;
use datcos_core::thresholds::Thresholds;
use serde::Serialize;

use crate::closed_loop::{Run, RunError, run_scenario};
use crate::scenario::{Scenario, ScriptStep};

/// A body stands still below this speed, m/s.
pub const STOPPED_MPS: f64 = 0.02;
/// The speed the acceleration test reaches for, m/s.
pub const TARGET_SPEED_MPS: f64 = 2.0;

/// The three measurements of one run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TractionFigures {
    /// Time from the braking step to standstill, s.
    pub stop_time_s: Option<f64>,
    /// Time from the reversal step until both wheels have traction, s.
    pub reversal_recovery_s: Option<f64>,
    /// Time from the start step to 2 m/s, s.
    pub accel_time_s: Option<f64>,
    /// Mean slip ratio magnitude of the driven wheels on the way to 2 m/s.
    pub accel_mean_slip: Option<f64>,
}

/// The experiment a scenario stands for, and when its step comes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// Stop from speed.
    Stop,
    /// Reverse.
    Reversal,
    /// Accelerate from rest.
    Acceleration,
}

impl Experiment {
    /// The built-in scenario each experiment runs.
    pub fn scenario_name(self) -> &'static str {
        match self {
            Self::Stop => "braking",
            Self::Reversal => "reversal",
            Self::Acceleration => "acceleration",
        }
    }

    /// Every experiment.
    pub const ALL: [Self; 3] = [Self::Stop, Self::Reversal, Self::Acceleration];

    fn is_step(self, step: &ScriptStep) -> bool {
        let speed = step.body.map_or(f64::NAN, |b| b.speed_mps);
        match self {
            Self::Stop => speed == 0.0 && step.ramp_s == 0.0,
            Self::Reversal => speed < 0.0,
            Self::Acceleration => speed > 0.0,
        }
    }

    /// Start of the step the experiment measures from, ms.
    pub fn step_ms(self, scenario: &Scenario) -> Option<u64> {
        scenario
            .script
            .iter()
            .find(|s| self.is_step(s))
            .map(|s| (s.at_s * 1000.0).round() as u64)
    }

    /// Measures one run of this experiment.
    pub fn measure(self, run: &Run) -> TractionFigures {
        let Some(step) = self.step_ms(&run.scenario) else {
            return TractionFigures::default();
        };
        let trace = &run.trace;
        let index_of = |t_ms: u64| trace.t_ms.iter().position(|t| *t >= t_ms);
        let seconds = |from: u64, to: u64| (to.saturating_sub(from)) as f64 / 1000.0;
        let mut figures = TractionFigures::default();
        match self {
            Self::Stop => {
                figures.stop_time_s = index_of(step).and_then(|i| {
                    trace.body_speed_mps[i..]
                        .iter()
                        .position(|v| f64::from(v.abs()) < STOPPED_MPS)
                        .map(|k| seconds(step, trace.t_ms[i + k]))
                });
            }
            Self::Reversal => {
                let ends: Vec<u64> = run
                    .truth
                    .iter()
                    .filter(|t| t.kind == EventKind::Reversal && t.start_ms + 5 >= step)
                    .map(|t| t.end_ms)
                    .collect();
                if ends.len() == 2 {
                    figures.reversal_recovery_s = ends.iter().max().map(|end| seconds(step, *end));
                }
            }
            Self::Acceleration => {
                if let Some(i) = index_of(step)
                    && let Some(k) = trace.body_speed_mps[i..]
                        .iter()
                        .position(|v| f64::from(*v) >= TARGET_SPEED_MPS)
                {
                    figures.accel_time_s = Some(seconds(step, trace.t_ms[i + k]));
                    let slips = trace.wheels.iter().flat_map(|w| &w.true_slip[i..=i + k]);
                    let (sum, n) =
                        slips.fold((0.0, 0.0), |(s, n), v| (s + f64::from(v.abs()), n + 1.0));
                    figures.accel_mean_slip = Some(sum / n);
                }
            }
        }
        figures
    }
}

/// Runs one experiment with traction control on (`enabled`) or off.
pub fn run_experiment(
    experiment: Experiment,
    scenario: &Scenario,
    enabled: bool,
    seed: u64,
) -> Result<TractionFigures, RunError> {
    let mut thresholds: Thresholds = scenario.thresholds()?;
    thresholds.traction.enabled = if enabled { 1.0 } else { 0.0 };
    let run = run_scenario(scenario, &thresholds, seed)?;
    Ok(experiment.measure(&run))
}
