//! Prints a scenario's run as CSV, for looking at the physics: one row per
//! millisecond and wheel, then the true and the detected intervals as
//! `#` lines. `dump -- NAME|FILE.toml|random:SPLIT:BASE:INDEX [SEED] [grass]`.
#![allow(
    clippy::print_stdout,
    clippy::unwrap_used,
    clippy::format_push_string,
    clippy::case_sensitive_file_extension_comparisons,
    missing_docs
)]
use datcos_sim::closed_loop::run_scenario;
use datcos_sim::generator::{self, Split};
use datcos_sim::scenario::{Scenario, builtin};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("acceleration", String::as_str);
    let scenario = if name.ends_with(".toml") {
        Scenario::from_toml(&std::fs::read_to_string(name).unwrap()).unwrap()
    } else if let Some(spec) = name.strip_prefix("random:") {
        let parts: Vec<&str> = spec.split(':').collect();
        let split = Split::from_name(parts[0]).unwrap();
        generator::generate(split, parts[1].parse().unwrap(), parts[2].parse().unwrap())
    } else {
        builtin(name).unwrap()
    };
    let seed: u64 = args.get(2).map_or(scenario.seed, |s| s.parse().unwrap());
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
    let run = run_scenario(&scenario, &thresholds, seed).unwrap();
    let t = &run.trace;
    println!(
        "t,side,ref,refeff,speed,ground,raw_i,i,di,dv,state,idx,mu,slip,normal,fdist,fc,ftrue,body,ext,yaw,acc,slipest,nest,phase,mscale"
    );
    for k in 0..t.len() {
        for (s, w) in t.wheels.iter().enumerate() {
            println!(
                "{},{},{:.3},{:.3},{:.4},{:.4},{:.3},{:.3},{:.1},{:.2},{:?},{:.3},{:.3},{:.4},{:.1},{:.1},{:.1},{:.1},{:.4},{:.1},{:.2},{:.2},{:.4},{:.1},{},{:.3}",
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
                w.disturbance_n[k],
                w.contact_force_n[k],
                w.true_force_n[k],
                t.body_speed_mps[k],
                t.external_force_n[k],
                t.external_moment_nm[k],
                w.accel_mps2[k],
                w.slip_est[k],
                w.normal_est_n[k],
                w.traction_phase[k],
                t.mass_scale[k],
            );
        }
    }
    let wheel = |w: Option<datcos_sim::world::Side>| w.map_or("both", |w| w.name());
    for i in &run.truth {
        println!(
            "# truth {} {} {} {}",
            i.kind.name(),
            wheel(i.wheel),
            i.start_ms,
            i.end_ms
        );
    }
    for i in &run.detected {
        println!(
            "# detected {} {} {} {}",
            i.kind.name(),
            wheel(i.wheel),
            i.start_ms,
            i.end_ms
        );
    }
}
