//! Prints a scenario's run as columns, for looking at the physics.
#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::format_push_string,
    clippy::case_sensitive_file_extension_comparisons,
    missing_docs
)]
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::scenario::{Scenario, builtin};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("acceleration", String::as_str);
    let every: usize = args.get(2).map_or(10, |s| s.parse().unwrap());
    let scenario = if name.ends_with(".toml") {
        Scenario::from_toml(&std::fs::read_to_string(name).unwrap()).unwrap()
    } else {
        builtin(name).unwrap()
    };
    let scenario = if args.get(3).is_some_and(|s| s == "grass") {
        scenario.on_surface(datcos_sim::friction::Surface::Preset(
            datcos_sim::friction::SurfacePreset::ArtificialGrass,
        ))
    } else {
        scenario
    };
    let mut thresholds = scenario.thresholds().unwrap();
    if std::env::var_os("TC_OFF").is_some() {
        thresholds.traction.enabled = 0.0;
    }
    let run = run_scenario(&scenario, &thresholds, 1).unwrap();
    let t = &run.trace;
    println!("t_ms side ref refeff speed ground raw_i i di dv state idx mu slip N body fd");
    for k in (0..t.len()).step_by(every) {
        for (s, w) in t.wheels.iter().enumerate() {
            println!(
                "{} {} {:.2} {:.2} {:.3} {:.3} {:.2} {:.2} {:.0} {:.1} {:?} {:.2} {:.2} {:.3} {:.0} {:.3} {:.0}",
                t.t_ms[k],
                s,
                w.ref_mps[k],
                w.ref_eff_mps[k],
                w.speed_mps[k],
                w.ground_mps[k],
                w.raw_current_a[k],
                w.current_a[k],
                w.di_a_per_s[k],
                w.dv_mps2[k],
                w.state[k],
                w.tcs_index[k],
                w.mu_est[k],
                w.true_slip[k],
                w.normal_n[k],
                t.body_speed_mps[k],
                w.disturbance_n[k]
            );
        }
    }
    println!("TRUTH");
    for i in &run.truth {
        println!("{:?} {:?} {} {}", i.kind, i.wheel, i.start_ms, i.end_ms);
    }
    println!("DETECTED");
    for i in &run.detected {
        println!("{:?} {:?} {} {}", i.kind, i.wheel, i.start_ms, i.end_ms);
    }
    println!("BASELINE {}", run.baseline.len());
}
