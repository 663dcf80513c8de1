//! Scores built-in scenarios for one seed and prints each miss and false
//! alarm with the true events around it: the tuning aid for the detectors.
#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::format_push_string,
    missing_docs
)]
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::eval::matching::{entailed, matches, score_run};
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::scenario::{all_builtin, builtin};
use datcos_sim::truth::Interval;

fn near(a: &Interval, b: &Interval) -> bool {
    a.start_ms < b.end_ms + 300 && b.start_ms < a.end_ms + 300
}

fn hit(t: &Interval, d: &Interval) -> bool {
    t.kind == d.kind && matches(t, d)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(2).map_or(1, |s| s.parse().unwrap());
    let grass = args.get(3).is_some_and(|s| s == "grass");
    let scenarios = match args.get(1).map(String::as_str) {
        None | Some("all") => all_builtin().unwrap(),
        Some(name) => vec![builtin(name).unwrap()],
    };
    for mut s in scenarios {
        if grass && s.surface == Surface::default() {
            s.surface = Surface::Preset(SurfacePreset::ArtificialGrass);
        }
        let run = run_scenario(&s, &s.thresholds().unwrap(), seed).unwrap();
        let score = score_run(
            &run.truth,
            &run.detected,
            &run.baseline,
            run.trace.len() as u64,
        );
        let mut line = format!("{:<22}", s.name);
        for (kind, c) in &score.pipeline.kinds {
            if c.required + c.true_detections + c.false_detections > 0 {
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
        for d in &run.detected {
            if !run.truth.iter().any(|t| hit(t, d)) && !entailed(d, &run.truth) {
                let around: Vec<String> = run
                    .truth
                    .iter()
                    .filter(|t| near(t, d))
                    .map(|t| format!("{}@{}-{}", t.kind.name(), t.start_ms, t.end_ms))
                    .collect();
                println!(
                    "   FP {} {:?} {}-{} near [{}]",
                    d.kind.name(),
                    d.wheel,
                    d.start_ms,
                    d.end_ms,
                    around.join(" ")
                );
            }
        }
        for t in &run.truth {
            if !entailed(t, &run.truth) && !run.detected.iter().any(|d| hit(t, d)) {
                println!(
                    "   FN {} {:?} {}-{}",
                    t.kind.name(),
                    t.wheel,
                    t.start_ms,
                    t.end_ms
                );
            }
        }
    }
}
