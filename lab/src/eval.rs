//! `datcos-agent eval`: runs the simulator's sweep in parallel on every core
//! and prints the report as a table or as one JSON object: the built-in
//! scenarios over seeds and surfaces, or generated ones of a split.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use datcos_core::thresholds::Thresholds;
use datcos_sim::eval::{self, EvalReport, Job, JobResult, OnOff};
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::generator::Split;
use datcos_sim::scenario;

/// Seeds of the default sweep.
pub const DEFAULT_SEEDS: [u64; 5] = [1, 2, 3, 4, 5];
/// Field surfaces of the default sweep.
pub const DEFAULT_SURFACES: [SurfacePreset; 2] =
    [SurfacePreset::Carpet, SurfacePreset::ArtificialGrass];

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

/// Parses a split name.
pub fn parse_split(name: &str) -> Result<Split, String> {
    Split::from_name(name).ok_or_else(|| format!("unknown split '{name}' (train or test)"))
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

/// The generated scenarios the arguments ask for, written out if asked.
fn random_jobs(args: &EvalArgs, n: usize, split: Split) -> Result<Vec<Job>> {
    let base_seed = match args.seed.as_slice() {
        [] => 1,
        [one] => *one,
        _ => bail!("--random takes one --seed, the base seed of the generated scenarios"),
    };
    let jobs = eval::random_jobs(split, base_seed, n);
    if let Some(dir) = &args.write {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for job in &jobs {
            let path = dir.join(format!("{}.toml", job.scenario.name));
            let text = job.scenario.to_toml()?;
            std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(jobs)
}

/// Runs the sweep the arguments describe.
pub fn evaluate(args: &EvalArgs) -> Result<EvalReport> {
    let thresholds = match &args.thresholds {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            Some(Thresholds::from_json(&text).with_context(|| format!("in {}", path.display()))?)
        }
        None => None,
    };
    if let (Some(n), Some(split)) = (args.random, args.split) {
        let jobs = random_jobs(args, n, split)?;
        let results = run_all(&jobs, thresholds.as_ref())?;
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
    let jobs = eval::jobs(&scenarios, &seeds, &surfaces);
    let results = run_all(&jobs, thresholds.as_ref())?;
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
        "{} runs: {} scenarios x {seeds} x {surfaces}\n",
        report.runs,
        report.scenarios.len(),
    );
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
    let tc = &report.traction_control;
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
            on_off_row(&mut out, name, figure, 3);
        }
    }
    if !report.optimal_slip.is_empty() {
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
    out
}
