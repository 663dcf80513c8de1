//! Evaluation: how well the node pipeline finds each event kind in the
//! simulator, beside the VESC-style baseline in the same runs, and what
//! traction control changes. A sweep is scenarios x seeds x surfaces; each
//! run is scored on its own ([`matching`]) and the counts are summed, so the
//! report's precision and recall are over all true events of the sweep, and
//! each kind's F1 spread is taken over the seed and surface combinations.
//!
//! Runs are independent: the caller may run [`run_job`] in parallel.

pub mod matching;
pub mod modes;
pub mod optimal_slip;
pub mod traction;

use std::collections::BTreeMap;

use datcos_core::events::EventKind;
use serde::Serialize;

use crate::closed_loop::{ClosedLoop, RunError, run_scenario};
use crate::controller_rig::ControllerOptions;
use crate::friction::{Surface, SurfacePreset};
use crate::generator::{self, Split};
use crate::scenario::{Scenario, ScenarioError};
use datcos_core::traction::TractionMode;
use matching::{KindCounts, RunScore, score_run};
use modes::{MODE_SCENARIOS, ModeFigures, ModeRow, mode_table, run_modes};
use optimal_slip::{OptimalSlipSamples, SurfaceFigures};
use traction::{Experiment, TractionFigures, run_experiment};

/// One run of a sweep.
#[derive(Debug, Clone)]
pub struct Job {
    /// The scenario, on the surface of this run.
    pub scenario: Scenario,
    /// Noise seed.
    pub seed: u64,
    /// Name of the surface the run is on.
    pub surface: String,
    /// The runs whose F1 spread is reported are grouped by this.
    pub group: String,
    /// Motor controllers driving the wheels instead of DATCOS nodes, if any.
    pub controllers: Option<ControllerOptions>,
}

/// The sweep: every scenario with every seed on every surface. A surface
/// replaces only the field carpet: scenarios on other ground keep theirs.
pub fn jobs(scenarios: &[Scenario], seeds: &[u64], surfaces: &[Surface]) -> Vec<Job> {
    let mut out = Vec::new();
    for scenario in scenarios {
        for surface in surfaces {
            for &seed in seeds {
                let on_field = scenario.surface == Surface::Preset(SurfacePreset::Carpet);
                let scenario = if on_field {
                    scenario.clone().on_surface(*surface)
                } else {
                    scenario.clone()
                };
                out.push(Job {
                    surface: scenario.surface.name(),
                    group: format!("{} seed {seed}", scenario.surface.name()),
                    scenario,
                    seed,
                    controllers: None,
                });
            }
        }
    }
    out
}

/// `n` generated scenarios of `split`, each a run on its own surface and
/// seed; grouped by the kind of surface.
pub fn random_jobs(split: Split, base_seed: u64, n: usize) -> Vec<Job> {
    generator::scenarios(split, base_seed, n)
        .into_iter()
        .map(|scenario| Job {
            surface: scenario.surface.name(),
            group: match scenario.surface {
                Surface::Preset(preset) => preset.name().to_owned(),
                Surface::Custom(_) => "worn wheel set".to_owned(),
            },
            seed: scenario.seed,
            scenario,
            controllers: None,
        })
        .collect()
}

/// What one run of a sweep produced.
#[derive(Debug, Clone)]
pub struct JobResult {
    /// The detection scores.
    pub score: RunScore,
    /// For the traction experiments: figures with control on and off.
    pub traction: Option<(Experiment, TractionFigures, TractionFigures)>,
    /// The optimal-slip estimates against the truth.
    pub optimal_slip: OptimalSlipSamples,
    /// For the scenarios built for it: the run's figures in each traction mode.
    pub modes: Vec<(TractionMode, ModeFigures)>,
}

/// Runs and scores one job; `overrides` (a thresholds JSON object, whole
/// or in part) are laid over the scenario's own.
pub fn run_job(job: &Job, overrides: Option<&str>) -> Result<JobResult, RunError> {
    let own = job.scenario.thresholds()?;
    let thresholds = match overrides {
        Some(json) => own.with_overrides(json).map_err(ScenarioError::from)?,
        None => own,
    };
    let run = match &job.controllers {
        Some(options) => {
            ClosedLoop::with_controllers(&job.scenario, &thresholds, job.seed, options)?.run()
        }
        None => run_scenario(&job.scenario, &thresholds, job.seed)?,
    };
    let duration_ms = run.trace.len() as u64;
    let score = score_run(&run.truth, &run.detected, &run.baseline, duration_ms);
    let experiment = Experiment::ALL
        .into_iter()
        .find(|e| e.scenario_name() == job.scenario.name);
    // The traction and mode experiments compare the nodes' own control.
    let experiment = experiment.filter(|_| job.controllers.is_none());
    let traction = match experiment {
        Some(e) => Some((
            e,
            run_experiment(e, &job.scenario, true, job.seed)?,
            run_experiment(e, &job.scenario, false, job.seed)?,
        )),
        None => None,
    };
    let modes = if job.controllers.is_none() && MODE_SCENARIOS.contains(&job.scenario.name.as_str())
    {
        run_modes(&job.scenario, &thresholds, job.seed)?
    } else {
        Vec::new()
    };
    Ok(JobResult {
        score,
        traction,
        optimal_slip: run.optimal_slip,
        modes,
    })
}

/// The baseline's figures for one kind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BaselineFigures {
    /// Share of its calls that were right.
    pub precision: Option<f64>,
    /// Share of true events it called.
    pub recall: Option<f64>,
    /// F1.
    pub f1: Option<f64>,
    /// Whether the baseline can detect this kind at all (it only calls slip).
    pub applicable: bool,
}

/// The figures of one kind over the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KindFigures {
    /// Whether the kind happened or was called at all in the sweep; when
    /// not, it has no precision, recall or F1.
    pub exercised: bool,
    /// Share of detections that were right.
    pub precision: Option<f64>,
    /// Share of true events found.
    pub recall: Option<f64>,
    /// F1 over the whole sweep.
    pub f1: Option<f64>,
    /// Median detection latency from true onset, ms.
    pub latency_ms_p50: Option<f64>,
    /// 95th percentile of the latency, ms.
    pub latency_ms_p95: Option<f64>,
    /// True events that had to be found.
    pub true_events: u32,
    /// Detections that matched a true event.
    pub true_detections: u32,
    /// Detections that matched none.
    pub false_detections: u32,
    /// Lowest F1 of a group of runs that exercised the kind (a seed and
    /// surface of the built-ins; a kind of surface of generated scenarios).
    pub f1_min: Option<f64>,
    /// Highest F1 of such a group.
    pub f1_max: Option<f64>,
    /// The baseline in the same runs.
    pub baseline: BaselineFigures,
}

/// One traction figure with control on and off (medians over the runs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OnOff {
    /// With traction control.
    pub on: Option<f64>,
    /// Without.
    pub off: Option<f64>,
    /// Runs that gave a figure with control on.
    pub runs_on: usize,
    /// Runs that gave a figure with control off.
    pub runs_off: usize,
}

/// Traction control on versus off.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TractionReport {
    /// Time to stop from 1.2 m/s, s.
    pub stop_time_s: OnOff,
    /// Time to regain traction after a 1.2 to -1.2 m/s reversal, s.
    pub reversal_recovery_s: OnOff,
    /// Time to reach 2 m/s from rest, s.
    pub accel_time_s: OnOff,
    /// Mean slip ratio on the way to 2 m/s.
    pub accel_mean_slip: OnOff,
}

/// The whole evaluation, in the shape `datcos-agent eval --json` prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalReport {
    /// Scenarios run.
    pub scenarios: Vec<String>,
    /// Seeds run.
    pub seeds: Vec<u64>,
    /// Surfaces run.
    pub surfaces: Vec<String>,
    /// What drove the wheels: `datcos nodes`, or a controller and its
    /// status rate (`vesc at 500 Hz`).
    pub wheels: Vec<String>,
    /// Number of closed-loop runs scored.
    pub runs: usize,
    /// Per event kind.
    pub kinds: BTreeMap<String, KindFigures>,
    /// Pipeline false alarms per minute of normal driving.
    pub false_alarms_per_min: f64,
    /// Baseline false alarms per minute of normal driving.
    pub baseline_false_alarms_per_min: f64,
    /// Minutes of normal driving in the sweep.
    pub normal_minutes: f64,
    /// Traction control on versus off.
    pub traction_control: TractionReport,
    /// The optimal-slip estimates against the truth, per surface.
    pub optimal_slip: Vec<SurfaceFigures>,
    /// Per scenario built for it and per traction mode: medians over the
    /// sweep's seeds and surfaces (empty when none of them ran).
    pub traction_modes: Vec<ModeRow>,
}

/// How a run's wheels were driven, in words.
fn wheels_name(controllers: Option<&ControllerOptions>) -> String {
    match controllers {
        None => "datcos nodes".to_owned(),
        Some(c) => format!("{} at {} Hz", c.controller.name(), c.status_rate_hz),
    }
}

/// Percentile `q` (0 to 1) by nearest rank.
pub fn percentile(values: &[f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = (q * (sorted.len() - 1) as f64).round() as usize;
    sorted.get(rank).copied()
}

fn on_off(results: &[JobResult], pick: impl Fn(&TractionFigures) -> Option<f64>) -> OnOff {
    let on: Vec<f64> = results
        .iter()
        .filter_map(|r| r.traction.as_ref().and_then(|(_, on, _)| pick(on)))
        .collect();
    let off: Vec<f64> = results
        .iter()
        .filter_map(|r| r.traction.as_ref().and_then(|(_, _, off)| pick(off)))
        .collect();
    OnOff {
        on: percentile(&on, 0.5),
        off: percentile(&off, 0.5),
        runs_on: on.len(),
        runs_off: off.len(),
    }
}

fn distinct<T: PartialEq + Clone>(items: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for item in items {
        if !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// The counts of a sweep's runs, summed.
#[derive(Debug, Default)]
struct SweepTotals {
    pipeline: BTreeMap<EventKind, KindCounts>,
    baseline: BTreeMap<EventKind, KindCounts>,
    latencies: BTreeMap<EventKind, Vec<f64>>,
    /// Per group of runs, the pipeline's counts.
    groups: BTreeMap<String, BTreeMap<EventKind, KindCounts>>,
    optimal_slip: OptimalSlipSamples,
    alarms: u32,
    baseline_alarms: u32,
    minutes: f64,
}

impl SweepTotals {
    fn sum(jobs: &[Job], results: &[JobResult]) -> Self {
        let mut totals = Self::default();
        for (job, result) in jobs.iter().zip(results) {
            totals.optimal_slip.merge(&result.optimal_slip);
            let group = totals.groups.entry(job.group.clone()).or_default();
            for (kind, counts) in &result.score.pipeline.kinds {
                totals.pipeline.entry(*kind).or_default().add(counts);
                group.entry(*kind).or_default().add(counts);
            }
            for (kind, counts) in &result.score.baseline.kinds {
                totals.baseline.entry(*kind).or_default().add(counts);
            }
            for (kind, values) in &result.score.pipeline.latencies_ms {
                totals.latencies.entry(*kind).or_default().extend(values);
            }
            totals.alarms += result.score.pipeline.normal_false_alarms;
            totals.baseline_alarms += result.score.baseline.normal_false_alarms;
            totals.minutes += result.score.normal_minutes;
        }
        totals
    }

    /// The figures of `kind` over the sweep.
    fn kind_figures(&self, kind: EventKind) -> KindFigures {
        let counts = self.pipeline.get(&kind).copied().unwrap_or_default();
        let group_f1: Vec<f64> = self
            .groups
            .values()
            .filter_map(|g| g.get(&kind))
            .filter_map(KindCounts::f1)
            .collect();
        let lat = self.latencies.get(&kind).map_or(&[][..], Vec::as_slice);
        KindFigures {
            exercised: counts.exercised(),
            precision: counts.precision(),
            recall: counts.recall(),
            f1: counts.f1(),
            latency_ms_p50: percentile(lat, 0.5),
            latency_ms_p95: percentile(lat, 0.95),
            true_events: counts.required,
            true_detections: counts.true_detections,
            false_detections: counts.false_detections,
            f1_min: group_f1.iter().copied().reduce(f64::min),
            f1_max: group_f1.iter().copied().reduce(f64::max),
            baseline: baseline_figures(self.baseline.get(&kind)),
        }
    }

    /// `n` false alarms per minute of normal driving.
    fn per_min(&self, n: u32) -> f64 {
        if self.minutes > 0.0 {
            f64::from(n) / self.minutes
        } else {
            0.0
        }
    }
}

/// The baseline's figures from its counts of a kind; not applicable where
/// it has none.
fn baseline_figures(counts: Option<&KindCounts>) -> BaselineFigures {
    counts.map_or(
        BaselineFigures {
            precision: None,
            recall: None,
            f1: None,
            applicable: false,
        },
        |c| BaselineFigures {
            precision: c.precision(),
            recall: c.recall(),
            f1: c.f1(),
            applicable: true,
        },
    )
}

/// Traction control on versus off over the runs.
fn traction_report(results: &[JobResult]) -> TractionReport {
    TractionReport {
        stop_time_s: on_off(results, |f| f.stop_time_s),
        reversal_recovery_s: on_off(results, |f| f.reversal_recovery_s),
        accel_time_s: on_off(results, |f| f.accel_time_s),
        accel_mean_slip: on_off(results, |f| f.accel_mean_slip),
    }
}

/// Sums the runs of a sweep into the report.
pub fn report(jobs: &[Job], results: &[JobResult]) -> EvalReport {
    let totals = SweepTotals::sum(jobs, results);
    let kinds = EventKind::ALL
        .into_iter()
        .map(|kind| (kind.name().to_owned(), totals.kind_figures(kind)))
        .collect();
    EvalReport {
        scenarios: distinct(jobs.iter().map(|j| j.scenario.name.clone())),
        seeds: distinct(jobs.iter().map(|j| j.seed)),
        surfaces: distinct(jobs.iter().map(|j| j.surface.clone())),
        wheels: distinct(jobs.iter().map(|j| wheels_name(j.controllers.as_ref()))),
        runs: results.len(),
        kinds,
        false_alarms_per_min: totals.per_min(totals.alarms),
        baseline_false_alarms_per_min: totals.per_min(totals.baseline_alarms),
        normal_minutes: totals.minutes,
        traction_control: traction_report(results),
        traction_modes: mode_table(
            &jobs
                .iter()
                .zip(results)
                .flat_map(|(job, result)| {
                    result
                        .modes
                        .iter()
                        .map(|(mode, figures)| (job.scenario.name.clone(), *mode, *figures))
                })
                .collect::<Vec<_>>(),
        ),
        optimal_slip: totals.optimal_slip.figures(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_by_nearest_rank() {
        let values = [5.0, 1.0, 3.0, 2.0, 4.0];
        assert_eq!(percentile(&values, 0.5), Some(3.0));
        assert_eq!(percentile(&values, 0.0), Some(1.0));
        assert_eq!(percentile(&values, 1.0), Some(5.0));
        assert_eq!(percentile(&[], 0.5), None);
    }

    #[test]
    fn surfaces_replace_only_the_field_carpet() {
        let scenarios = [
            crate::scenario::builtin("braking").expect("exists"),
            crate::scenario::builtin("wheel_characteristics").expect("exists"),
        ];
        let grass = Surface::Preset(SurfacePreset::ArtificialGrass);
        let jobs = jobs(&scenarios, &[1, 2], &[Surface::default(), grass]);
        assert_eq!(jobs.len(), 8);
        assert!(jobs.iter().any(|j| j.surface == "artificial_grass"));
        assert!(
            jobs.iter()
                .filter(|j| j.scenario.name == "wheel_characteristics")
                .all(|j| j.surface.starts_with("custom"))
        );
    }
}
