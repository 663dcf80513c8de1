//! `datcos-agent eval`: runs the simulator's sweep in parallel on every core
//! and prints the report as a table or as one JSON object.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use datcos_core::thresholds::Thresholds;
use datcos_sim::eval::{self, EvalReport, Job, JobResult, OnOff};
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::scenario::{self, Scenario};

/// Seeds of the default sweep.
pub const DEFAULT_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// Field surfaces of the default sweep.
pub const DEFAULT_SURFACES: [SurfacePreset; 2] =
    [SurfacePreset::Carpet, SurfacePreset::ArtificialGrass];

/// Options of `eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Built-in scenario name, a scenario TOML file, or `all` (repeatable).
    #[arg(long, default_value = "all")]
    pub scenario: Vec<String>,
    /// Noise seed (repeatable); default 1 to 5.
    #[arg(long)]
    pub seed: Vec<u64>,
    /// Field surface preset to run on (repeatable); default `carpet` and `artificial_grass`.
    #[arg(long, value_parser = parse_surface)]
    pub surface: Vec<SurfacePreset>,
    /// Thresholds JSON to evaluate instead of each scenario's own.
    #[arg(long)]
    pub thresholds: Option<PathBuf>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Parses a surface preset name.
pub fn parse_surface(name: &str) -> Result<SurfacePreset, String> {
    SurfacePreset::ALL
        .into_iter()
        .find(|p| p.name() == name)
        .ok_or_else(|| {
            let names: Vec<&str> = SurfacePreset::ALL.iter().map(|p| p.name()).collect();
            format!("unknown surface '{name}' (one of: {})", names.join(", "))
        })
}

/// Reads scenario arguments: built-in names, files, or `all`.
pub fn load_scenarios(names: &[String]) -> Result<Vec<Scenario>> {
    let mut out = Vec::new();
    for name in names {
        if name == "all" {
            out.extend(scenario::all_builtin()?);
        } else {
            out.push(load_scenario(name)?);
        }
    }
    Ok(out)
}

/// Reads one scenario: a file when the name ends in `.toml`, else a built-in.
pub fn load_scenario(name: &str) -> Result<Scenario> {
    let is_file = std::path::Path::new(name)
        .extension()
        .is_some_and(|ext| ext.eq_ignore_ascii_case("toml"));
    if is_file {
        let text = std::fs::read_to_string(name).with_context(|| format!("reading {name}"))?;
        Scenario::from_toml(&text).with_context(|| format!("in {name}"))
    } else {
        Ok(scenario::builtin(name)?)
    }
}

fn run_all(jobs: &[Job], thresholds: Option<&Thresholds>) -> Result<Vec<JobResult>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<JobResult>>> = Mutex::new(vec![None; jobs.len()]);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let workers = std::thread::available_parallelism().map_or(1, usize::from);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    match eval::run_job(job, thresholds) {
                        Ok(result) => {
                            if let Ok(mut slots) = results.lock() {
                                slots[i] = Some(result);
                            }
                        }
                        Err(e) => {
                            if let Ok(mut slot) = failure.lock() {
                                *slot = Some(anyhow::Error::new(e).context(format!(
                                    "scenario {} seed {}",
                                    job.scenario.name, job.seed
                                )));
                            }
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(e);
    }
    let slots = results.into_inner().ok().unwrap_or_default();
    let done: Vec<JobResult> = slots.into_iter().flatten().collect();
    if done.len() != jobs.len() {
        bail!(
            "{} of {} runs did not finish",
            jobs.len() - done.len(),
            jobs.len()
        );
    }
    Ok(done)
}

/// Runs the sweep the arguments describe.
pub fn evaluate(args: &EvalArgs) -> Result<EvalReport> {
    let scenarios = load_scenarios(&args.scenario)?;
    let seeds = if args.seed.is_empty() {
        DEFAULT_SEEDS.to_vec()
    } else {
        args.seed.clone()
    };
    let presets = if args.surface.is_empty() {
        DEFAULT_SURFACES.to_vec()
    } else {
        args.surface.clone()
    };
    let surfaces: Vec<Surface> = presets.into_iter().map(Surface::Preset).collect();
    let thresholds = match &args.thresholds {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            Some(Thresholds::from_json(&text).with_context(|| format!("in {}", path.display()))?)
        }
        None => None,
    };
    let jobs = eval::jobs(&scenarios, &seeds, &surfaces);
    let results = run_all(&jobs, thresholds.as_ref())?;
    Ok(eval::report(&jobs, &results))
}

fn cell(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "-".to_owned(), |v| format!("{v:.digits$}"))
}

fn on_off_row(out: &mut String, name: &str, figure: &OnOff, digits: usize) {
    let _ = writeln!(
        out,
        "{name:<24} {:>8} {:>8}",
        cell(figure.on, digits),
        cell(figure.off, digits)
    );
}

/// The report as the tables the README shows.
pub fn render_table(report: &EvalReport) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} runs: {} scenarios x seeds {:?} x surfaces {}\n",
        report.runs,
        report.scenarios.len(),
        report.seeds,
        report.surfaces.join(", ")
    );
    let _ = writeln!(
        out,
        "{:<19} {:>6} {:>5} {:>5} {:>4} {:>5} {:>11} {:>7} {:>7} | {:>5} {:>5} {:>5}",
        "kind", "events", "P", "R", "F1", "", "F1 spread", "lat p50", "lat p95", "bP", "bR", "bF1"
    );
    for (kind, k) in &report.kinds {
        let baseline = if k.baseline.applicable {
            format!(
                "{:>5.2} {:>5.2} {:>5.2}",
                k.baseline.precision, k.baseline.recall, k.baseline.f1
            )
        } else {
            format!("{:>5} {:>5} {:>5}", "-", "-", "-")
        };
        let _ = writeln!(
            out,
            "{kind:<19} {:>6} {:>5.2} {:>5.2} {:>4.2} {:>5} {:>5.2}-{:<5.2} {:>7} {:>7} | {baseline}",
            k.true_events,
            k.precision,
            k.recall,
            k.f1,
            "",
            k.f1_min,
            k.f1_max,
            cell(k.latency_ms_p50, 0),
            cell(k.latency_ms_p95, 0),
        );
    }
    let _ = writeln!(
        out,
        "\nfalse alarms per minute of normal driving: {:.2} (baseline {:.2}) over {:.1} min",
        report.false_alarms_per_min, report.baseline_false_alarms_per_min, report.normal_minutes
    );
    let tc = &report.traction_control;
    let _ = writeln!(out, "\ntraction control (median)     on      off");
    on_off_row(&mut out, "stop from 1.2 m/s, s", &tc.stop_time_s, 3);
    on_off_row(&mut out, "reversal recovery, s", &tc.reversal_recovery_s, 3);
    on_off_row(&mut out, "time to 2 m/s, s", &tc.accel_time_s, 3);
    on_off_row(&mut out, "mean slip to 2 m/s", &tc.accel_mean_slip, 3);
    out
}
