//! `datcos-agent eval`: runs the simulator's sweep in parallel on every core
//! and prints the report as a table or as one JSON object: the built-in
//! scenarios over seeds and surfaces, or generated ones of a split.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use datcos_core::can::bus_load::MotorController;
use datcos_core::thresholds::{ThresholdError, Thresholds};
use datcos_sim::closed_loop::RunError;
use datcos_sim::controller_rig::ControllerOptions;
use datcos_sim::eval::{self, EvalReport, Job, JobResult, OnOff, TractionReport};
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::generator::Split;
use datcos_sim::scenario::{self, ScenarioError};

/// Seeds of the default sweep.
pub const DEFAULT_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// Field surfaces of the default sweep.
pub const DEFAULT_SURFACES: [SurfacePreset; 2] =
    [SurfacePreset::Carpet, SurfacePreset::ArtificialGrass];

/// The sweep could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// A scenario would not load, or a generated one would not write out.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// One run of the sweep failed.
    #[error("scenario {scenario} seed {seed}")]
    Run {
        /// The scenario's name.
        scenario: String,
        /// The run's noise seed.
        seed: u64,
        /// Why it failed.
        #[source]
        source: RunError,
    },
    /// Runs that left no result (their worker panicked).
    #[error("{missing} of {total} runs did not finish")]
    Unfinished {
        /// Runs without a result.
        missing: usize,
        /// Runs in the sweep.
        total: usize,
    },
    /// `--random` with more than one `--seed`.
    #[error("--random takes one --seed, the base seed of the generated scenarios")]
    RandomSeeds,
    /// The thresholds file could not be read.
    #[error("reading {path}")]
    ReadThresholds {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The thresholds file holds no valid set.
    #[error("in {path}")]
    Thresholds {
        /// The file.
        path: PathBuf,
        /// What is wrong in it.
        #[source]
        source: ThresholdError,
    },
    /// The directory for the generated scenarios could not be made.
    #[error("creating {path}")]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A generated scenario could not be written.
    #[error("writing {path}")]
    WriteScenario {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// Options of `eval`.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Built-in scenario name, a scenario TOML file, or `all` (repeatable).
    #[arg(long, default_value = "all", conflicts_with = "random")]
    pub scenario: Vec<String>,
    /// Noise seed (repeatable); default 1 to 5. With `--random`, the base
    /// seed of the generated scenarios (one; default 1).
    #[arg(long)]
    pub seed: Vec<u64>,
    /// Field surface preset to run on (repeatable); default `carpet` and `artificial_grass`.
    #[arg(long, value_parser = parse_surface, conflicts_with = "random")]
    pub surface: Vec<SurfacePreset>,
    /// Generate this many scenarios from the documented distributions
    /// (`sim/README.md`) instead of running the built-ins.
    #[arg(long, value_name = "N", requires = "split")]
    pub random: Option<usize>,
    /// Which half of the generated scenarios: `train` to tune on, `test` to report.
    #[arg(long, value_parser = parse_split, requires = "random")]
    pub split: Option<Split>,
    /// Write each generated scenario as a TOML file into this directory (to
    /// replay or plot one with `--scenario FILE`).
    #[arg(long, value_name = "DIR", requires = "random")]
    pub write: Option<PathBuf>,
    /// Thresholds JSON laid over each scenario's own: a whole set, or only the fields to change (`{"robot": {"field_grip_mu": 0.7}}`).
    #[arg(long)]
    pub thresholds: Option<PathBuf>,
    /// Drive the wheels by simulated motor controllers instead of DATCOS
    /// nodes: `vesc` or `odrive` (their firmware's status frames over a
    /// simulated bus, the pipelines on the main computer).
    #[arg(long, value_parser = parse_controller)]
    pub controller: Option<MotorController>,
    /// Status frames per second each controller sends, 1 to 1000.
    #[arg(long, default_value_t = 1000.0, requires = "controller", value_parser = parse_status_rate)]
    pub status_rate: f64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Parses a motor controller's name.
pub fn parse_controller(name: &str) -> Result<MotorController, String> {
    MotorController::from_name(name)
        .ok_or_else(|| format!("unknown controller '{name}' (vesc or odrive)"))
}

/// Parses a status rate, Hz.
pub fn parse_status_rate(text: &str) -> Result<f64, String> {
    let rate: f64 = text
        .parse()
        .map_err(|_| format!("status rate '{text}' is not a number"))?;
    if (1.0..=1000.0).contains(&rate) {
        Ok(rate)
    } else {
        Err(format!("status rate {rate} Hz is outside 1 to 1000"))
    }
}

/// The jobs with the controllers `args` name, if any.
fn with_controllers(args: &EvalArgs, mut jobs: Vec<Job>) -> Vec<Job> {
    if let Some(controller) = args.controller {
        let options = ControllerOptions::new(controller, args.status_rate);
        for job in &mut jobs {
            job.controllers = Some(options);
        }
    }
    jobs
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

/// Parses a split name.
pub fn parse_split(name: &str) -> Result<Split, String> {
    Split::from_name(name).ok_or_else(|| format!("unknown split '{name}' (train or test)"))
}

fn run_all(jobs: &[Job], thresholds: Option<&str>) -> Result<Vec<JobResult>, EvalError> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<JobResult>>> = Mutex::new(vec![None; jobs.len()]);
    let failure: Mutex<Option<EvalError>> = Mutex::new(None);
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
                        Err(source) => {
                            if let Ok(mut slot) = failure.lock() {
                                *slot = Some(EvalError::Run {
                                    scenario: job.scenario.name.clone(),
                                    seed: job.seed,
                                    source,
                                });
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
        return Err(EvalError::Unfinished {
            missing: jobs.len() - done.len(),
            total: jobs.len(),
        });
    }
    Ok(done)
}

/// The generated scenarios the arguments ask for, written out if asked.
fn random_jobs(args: &EvalArgs, n: usize, split: Split) -> Result<Vec<Job>, EvalError> {
    let base_seed = match args.seed.as_slice() {
        [] => 1,
        [one] => *one,
        _ => return Err(EvalError::RandomSeeds),
    };
    let jobs = eval::random_jobs(split, base_seed, n);
    if let Some(dir) = &args.write {
        std::fs::create_dir_all(dir).map_err(|source| EvalError::CreateDir {
            path: dir.clone(),
            source,
        })?;
        for job in &jobs {
            let path = dir.join(format!("{}.toml", job.scenario.name));
            let text = job.scenario.to_toml()?;
            if let Err(source) = std::fs::write(&path, text) {
                return Err(EvalError::WriteScenario { path, source });
            }
        }
    }
    Ok(jobs)
}

/// The thresholds file at `path`, checked over the defaults.
fn read_thresholds(path: &Path) -> Result<String, EvalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EvalError::ReadThresholds {
        path: path.to_owned(),
        source,
    })?;
    Thresholds::default()
        .with_overrides(&text)
        .map_err(|source| EvalError::Thresholds {
            path: path.to_owned(),
            source,
        })?;
    Ok(text)
}

/// Runs the sweep the arguments describe.
pub fn evaluate(args: &EvalArgs) -> Result<EvalReport, EvalError> {
    let thresholds = args
        .thresholds
        .as_deref()
        .map(read_thresholds)
        .transpose()?;
    if let (Some(n), Some(split)) = (args.random, args.split) {
        let jobs = with_controllers(args, random_jobs(args, n, split)?);
        let results = run_all(&jobs, thresholds.as_deref())?;
        return Ok(eval::report(&jobs, &results));
    }
    let scenarios = scenario::load_all(&args.scenario)?;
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
    let jobs = with_controllers(args, eval::jobs(&scenarios, &seeds, &surfaces));
    let results = run_all(&jobs, thresholds.as_deref())?;
    Ok(eval::report(&jobs, &results))
}

fn cell(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "-".to_owned(), |v| format!("{v:.digits$}"))
}

fn cells(values: [Option<f64>; 3]) -> String {
    values.map(|v| format!("{:>5}", cell(v, 2))).join(" ")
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
    write_sweep(&mut out, report);
    write_detection(&mut out, report);
    write_traction(&mut out, &report.traction_control);
    write_optimal_slip(&mut out, report);
    write_modes(&mut out, report);
    out
}

/// What was run: scenarios, seeds and surfaces.
fn write_sweep(out: &mut String, report: &EvalReport) {
    let surfaces = if report.surfaces.len() > 6 {
        format!("{} surfaces", report.surfaces.len())
    } else {
        report.surfaces.join(", ")
    };
    let seeds = if report.seeds.len() > 10 {
        format!("{} seeds", report.seeds.len())
    } else {
        format!("seeds {:?}", report.seeds)
    };
    let _ = writeln!(
        out,
        "{} runs: {} scenarios x {seeds} x {surfaces}; wheels: {}\n",
        report.runs,
        report.scenarios.len(),
        report.wheels.join(", "),
    );
}

/// Detection quality by event kind against the baseline, and false alarms.
fn write_detection(out: &mut String, report: &EvalReport) {
    let _ = writeln!(
        out,
        "{:<19} {:>6} {:>5} {:>5} {:>5} {:>11} {:>7} {:>7} | {:>5} {:>5} {:>5}",
        "kind", "events", "P", "R", "F1", "F1 spread", "lat p50", "lat p95", "bP", "bR", "bF1"
    );
    for (kind, k) in &report.kinds {
        if !k.exercised {
            let _ = writeln!(out, "{kind:<19} {:>6} not exercised", k.true_events);
            continue;
        }
        let baseline = if k.baseline.applicable {
            cells([k.baseline.precision, k.baseline.recall, k.baseline.f1])
        } else {
            format!("{:>5} {:>5} {:>5}", "-", "-", "-")
        };
        let _ = writeln!(
            out,
            "{kind:<19} {:>6} {} {:>5}-{:<5} {:>7} {:>7} | {baseline}",
            k.true_events,
            cells([k.precision, k.recall, k.f1]),
            cell(k.f1_min, 2),
            cell(k.f1_max, 2),
            cell(k.latency_ms_p50, 0),
            cell(k.latency_ms_p95, 0),
        );
    }
    let _ = writeln!(
        out,
        "\nfalse alarms per minute of normal driving: {:.2} (baseline {:.2}) over {:.1} min",
        report.false_alarms_per_min, report.baseline_false_alarms_per_min, report.normal_minutes
    );
}

/// Traction control on and off, when the sweep ran its experiments.
fn write_traction(out: &mut String, tc: &TractionReport) {
    let rows = [
        ("stop from 1.2 m/s, s", &tc.stop_time_s),
        ("reversal recovery, s", &tc.reversal_recovery_s),
        ("time to 2 m/s, s", &tc.accel_time_s),
        ("mean slip to 2 m/s", &tc.accel_mean_slip),
    ];
    // Generated scenarios have no traction experiments: no empty table.
    if rows.iter().any(|(_, f)| f.on.is_some() || f.off.is_some()) {
        let _ = writeln!(out, "\ntraction control (median)     on      off");
        for (name, figure) in rows {
            on_off_row(out, name, figure, 3);
        }
    }
}

/// The optimal-slip estimate by surface, when there is one.
fn write_optimal_slip(out: &mut String, report: &EvalReport) {
    if report.optimal_slip.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "\noptimal slip, by surface   samples  gated  sign agrees  slip error p50  mu error p50"
    );
    for s in &report.optimal_slip {
        let _ = writeln!(
            out,
            "{:<26} {:>8} {:>6} {:>12} {:>15} {:>13}",
            s.surface,
            s.samples,
            s.gated_samples,
            cell(s.sign_agreement, 2),
            cell(s.optimal_slip_error_p50, 3),
            cell(s.mu_error_p50, 3),
        );
    }
}

/// The traction-control modes on the scenarios built for them, when they ran.
fn write_modes(out: &mut String, report: &EvalReport) {
    if report.traction_modes.is_empty() {
        return;
    }
    let _ = writeln!(
        out,
        "\ntraction modes (median)     mode          path m  head deg  slip mean L/R  slip peak L/R  near opt  to speed s  stop m  limited"
    );
    for row in &report.traction_modes {
        let _ = writeln!(
            out,
            "{:<27} {:<13} {:>6} {:>9} {:>6}/{:<6} {:>6}/{:<6} {:>9} {:>11} {:>7} {:>8}",
            row.scenario,
            row.mode,
            cell(row.path_deviation_m, 3),
            cell(row.heading_error_deg, 1),
            cell(row.mean_slip[0], 3),
            cell(row.mean_slip[1], 3),
            cell(row.peak_slip[0], 2),
            cell(row.peak_slip[1], 2),
            cell(row.near_optimum_share, 2),
            cell(row.time_to_speed_s, 2),
            cell(row.stopping_distance_m, 2),
            cell(row.limited_share, 2),
        );
    }
}
