//! One benchmark variant run over the benchmarks' one-second trace a given
//! number of times, with nothing else: for instruction counts under
//! callgrind, which are stable on a busy machine where times are not.
//! `scripts/bench/callgrind.sh` runs it twice and takes the difference, so
//! set-up and process start cancel out.
//!
//!     per_sample pipeline|no_ground_speed|baseline SECONDS

use datcos_core::baseline::VescTractionControl;
use datcos_core::config::WheelConfig;
use datcos_core::pipeline::WheelPipeline;
use datcos_core::thresholds::Thresholds;

#[path = "../benches/common/trace.rs"]
mod trace;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: per_sample pipeline|no_ground_speed|baseline SECONDS";
    let (Some(variant), Some(seconds)) = (args.get(1), args.get(2)) else {
        return Err(usage.into());
    };
    let seconds: usize = seconds.parse().map_err(|_| usage.to_owned())?;
    let mut samples = trace::samples();
    match variant.as_str() {
        "pipeline" | "no_ground_speed" => {
            if variant == "no_ground_speed" {
                for sample in &mut samples {
                    sample.ground_speed_mps = None;
                }
            }
            let mut pipeline = WheelPipeline::new(&WheelConfig::default(), &Thresholds::default())
                .map_err(|e| e.to_string())?;
            for _ in 0..seconds {
                trace::run_pipeline(&mut pipeline, &samples);
            }
        }
        "baseline" => {
            let mut check = VescTractionControl::default();
            for _ in 0..seconds {
                trace::run_baseline(&mut check, &samples);
            }
        }
        _ => return Err(usage.into()),
    }
    Ok(())
}
