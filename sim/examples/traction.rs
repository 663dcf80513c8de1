//! Prints the traction-control experiments per surface and seed, on and off.
#![allow(clippy::print_stdout, clippy::unwrap_used, missing_docs)]
use datcos_sim::eval::traction::{Experiment, run_experiment};
use datcos_sim::friction::{Surface, SurfacePreset};
use datcos_sim::scenario::builtin;

fn main() {
    for e in Experiment::ALL {
        for preset in [SurfacePreset::Carpet, SurfacePreset::ArtificialGrass] {
            let s = builtin(e.scenario_name())
                .unwrap()
                .on_surface(Surface::Preset(preset));
            for seed in 1..=3 {
                let on = run_experiment(e, &s, true, seed).unwrap();
                let off = run_experiment(e, &s, false, seed).unwrap();
                println!("{e:?} {preset:?} {seed}: on {on:?} | off {off:?}");
            }
        }
    }
}
