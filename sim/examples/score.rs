//! Scores built-in scenarios for one seed on carpet and prints what went wrong.
#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::format_push_string,
    missing_docs
)]
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::eval::matching::score_run;
use datcos_sim::scenario::{all_builtin, builtin};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(2).map_or(1, |s| s.parse().unwrap());
    let scenarios = match args.get(1).map(String::as_str) {
        None | Some("all") => all_builtin().unwrap(),
        Some(name) => vec![builtin(name).unwrap()],
    };
    for s in scenarios {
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
                    " {}:{}/{} +{} -{}",
                    kind.name(),
                    c.found,
                    c.required,
                    c.true_detections,
                    c.false_detections
                );
            }
        }
        println!("{line} | fa {}", score.pipeline.normal_false_alarms);
        if args.len() > 3 {
            for i in &run.truth {
                println!(
                    "   T {:?} {:?} {}-{}",
                    i.kind, i.wheel, i.start_ms, i.end_ms
                );
            }
            for i in &run.detected {
                println!(
                    "   D {:?} {:?} {}-{}",
                    i.kind, i.wheel, i.start_ms, i.end_ms
                );
            }
        }
    }
}
