//! Scores scenarios and prints each miss and false detection with the true
//! events around it: the tuning aid for the detectors.
//!
//! `score -- all 1 [grass]` runs the built-ins (or one by name) with a seed;
//! `score -- random train 200 [BASE] [FAMILY]` runs generated scenarios of a
//! split (tune on `train` only). `FREE_WHEEL=1` keeps the scenarios with a free
//! measuring wheel, the ones the optimal-slip figures printed at the end come from.
#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::format_push_string,
    missing_docs
)]
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::eval::matching::{KindCounts, score_run};
use datcos_sim::eval::optimal_slip::OptimalSlipSamples;
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::generator::{self, Split};
use datcos_sim::scenario::{Scenario, all_builtin, builtin};
use datcos_sim::truth::Interval;

fn near(a: &Interval, b: &Interval) -> bool {
    a.start_ms < b.end_ms + 300 && b.start_ms < a.end_ms + 300
}

fn show(i: &Interval) -> String {
    let wheel = i.wheel.map_or("both", |w| w.name());
    format!("{}/{wheel}@{}-{}", i.kind.name(), i.start_ms, i.end_ms)
}

/// The scenario's thresholds with `SET="section.field=value,..."` applied,
/// for sweeping a value without rebuilding.
fn thresholds_of(s: &Scenario) -> datcos_core::thresholds::Thresholds {
    let mut value = serde_json::to_value(s.thresholds().unwrap()).unwrap();
    if let Ok(set) = std::env::var("SET") {
        for item in set.split(',').filter(|i| !i.is_empty()) {
            let (path, v) = item.split_once('=').unwrap();
            let (section, field) = path.split_once('.').unwrap();
            value[section][field] = serde_json::json!(v.parse::<f64>().unwrap());
        }
    }
    serde_json::from_value(value).unwrap()
}

/// The runs the command line asks for: generated scenarios of a split, or
/// built-ins with one seed.
fn runs() -> Vec<(Scenario, u64)> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize| args.get(i).map(String::as_str);
    if arg(1) == Some("random") {
        let split = Split::from_name(arg(2).unwrap_or("train")).unwrap();
        let n: usize = arg(3).map_or(100, |s| s.parse().unwrap());
        let base: u64 = arg(4).map_or(1, |s| s.parse().unwrap());
        generator::scenarios(split, base, n)
            .into_iter()
            .filter(|s| arg(5).is_none_or(|family| s.name.ends_with(family)))
            .filter(|s| {
                std::env::var_os("FREE_WHEEL").is_none()
                    || s.robot.sensors.ground_speed
                        == datcos_sim::params::GroundSpeedSource::FreeWheel
            })
            .map(|s| {
                let seed = s.seed;
                (s, seed)
            })
            .collect()
    } else {
        let seed: u64 = arg(2).map_or(1, |s| s.parse().unwrap());
        let grass = arg(3) == Some("grass");
        let scenarios = match arg(1) {
            None | Some("all") => all_builtin().unwrap(),
            Some(name) => vec![builtin(name).unwrap()],
        };
        scenarios
            .into_iter()
            .map(|mut s| {
                if grass && s.surface == Surface::default() {
                    s.surface = Surface::Preset(SurfacePreset::ArtificialGrass);
                }
                (s, seed)
            })
            .collect()
    }
}

fn main() {
    let runs = runs();
    let quiet = std::env::var_os("SUMMARY").is_some();
    let workers = std::thread::available_parallelism().map_or(1, usize::from);
    let chunk = runs.len().div_ceil(workers).max(1);
    let scored: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = runs
            .chunks(chunk)
            .map(|part| {
                scope.spawn(move || {
                    part.iter()
                        .map(|(s, seed)| {
                            let run = run_scenario(s, &thresholds_of(s), *seed).unwrap();
                            let score = score_run(
                                &run.truth,
                                &run.detected,
                                &run.baseline,
                                run.trace.len() as u64,
                            );
                            (s.clone(), run, score)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut total: std::collections::BTreeMap<_, KindCounts> = std::collections::BTreeMap::new();
    let mut latencies: std::collections::BTreeMap<_, Vec<f64>> = std::collections::BTreeMap::new();
    let (mut alarms, mut minutes) = (0, 0.0);
    let mut optimal_slip = OptimalSlipSamples::default();
    for (s, run, score) in scored {
        optimal_slip.merge(&run.optimal_slip);
        for (kind, c) in &score.pipeline.kinds {
            total.entry(*kind).or_default().add(c);
        }
        for (kind, l) in &score.pipeline.latencies_ms {
            latencies.entry(*kind).or_default().extend(l);
        }
        alarms += score.pipeline.normal_false_alarms;
        minutes += score.normal_minutes;
        if quiet {
            continue;
        }
        let mut line = format!("{:<40} {:<22}", s.name, s.surface.name());
        for (kind, c) in &score.pipeline.kinds {
            if c.exercised() {
                line += &format!(
                    " {}:{}/{} -{}",
                    kind.name(),
                    c.found,
                    c.required,
                    c.false_detections
                );
            }
        }
        println!("{line}");
        for d in &score.pipeline.false_alarms {
            let around: Vec<String> = run.truth.iter().filter(|t| near(t, d)).map(show).collect();
            println!("   FP {} near [{}]", show(d), around.join(" "));
        }
        for t in &score.pipeline.misses {
            let around: Vec<String> = run
                .detected
                .iter()
                .filter(|d| near(t, d))
                .map(show)
                .collect();
            println!("   FN {} detected [{}]", show(t), around.join(" "));
        }
    }
    println!("\nkind                 true found false   F1   lat p50 p95");
    for (kind, c) in &total {
        let mut l = latencies.get(kind).cloned().unwrap_or_default();
        l.sort_by(f64::total_cmp);
        let at = |q: f64| {
            l.get(((l.len().max(1) - 1) as f64 * q).round() as usize)
                .copied()
        };
        println!(
            "{:<20} {:>5} {:>5} {:>5} {:>5} {:>6} {:>6}",
            kind.name(),
            c.required,
            c.found,
            c.false_detections,
            c.f1().map_or("-".into(), |f| format!("{f:.2}")),
            at(0.5).map_or("-".into(), |v| format!("{v:.0}")),
            at(0.95).map_or("-".into(), |v| format!("{v:.0}")),
        );
    }
    println!("false alarms in normal driving: {alarms} over {minutes:.1} min");
    print_optimal_slip(&optimal_slip);
}

/// The optimal-slip figures of every run, by surface.
fn print_optimal_slip(samples: &OptimalSlipSamples) {
    println!("\nsurface               gated  sign agrees  optimal slip error p50  mu error p50");
    let cell = |v: Option<f64>, digits: usize| v.map_or("-".into(), |v| format!("{v:.digits$}"));
    for f in samples.figures() {
        println!(
            "{:<20} {:>7} {:>12} {:>23} {:>13}",
            f.surface,
            f.gated_samples,
            cell(f.sign_agreement, 2),
            cell(f.optimal_slip_error_p50, 3),
            cell(f.mu_error_p50, 3),
        );
    }
}
