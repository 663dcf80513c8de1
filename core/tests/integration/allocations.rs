//! The 1 kHz path allocates nothing: the thread-local counting allocator of
//! `allocation-counter` watches 100,000 pipeline steps through every kind of
//! event, with a threshold update in between, and the robot-level bank
//! beside it.

use datcos_core::thresholds::Thresholds;

use crate::event_traces::every_kind_trace;
use crate::traces::DT_S;

#[test]
fn pipeline_allocates_nothing_in_100k_steps() {
    let thresholds = Thresholds::default();
    let trace = every_kind_trace();
    let wheel = datcos_core::config::WheelConfig::default();
    let mut pipeline =
        datcos_core::pipeline::WheelPipeline::new(&wheel, &thresholds).expect("builds");
    let mut robot = datcos_core::events::robot::RobotEventBank::new(
        datcos_core::config::RobotConfig::default(),
    );
    let mut previous = None;
    let samples: Vec<_> = trace.samples();
    let mut stricter = thresholds;
    stricter.version += 1;
    stricter.events.slip_index_on = 0.5;
    let mut events = 0usize;
    let mut steps = 0usize;
    let info = allocation_counter::measure(|| {
        while steps < 100_000 {
            let sample = &samples[steps % samples.len()];
            let out = pipeline.step(sample, DT_S);
            events += out.events.len();
            // The other wheel lags by one sample: the robot level sees two wheels.
            let other = previous.unwrap_or(out.detector_input);
            events += robot.step([&out.detector_input, &other], &thresholds).len();
            previous = Some(out.detector_input);
            if steps == 50_000 {
                pipeline.set_thresholds(&stricter).expect("valid");
            }
            steps += 1;
        }
    });
    assert_eq!(steps, 100_000);
    assert!(events > 20, "the run went through events ({events})");
    assert_eq!(
        info.count_total, 0,
        "allocations in the 1 kHz path: {info:?}"
    );
    // The counter really counts on this thread.
    let control = allocation_counter::measure(|| drop(std::hint::black_box(vec![0u8; 16])));
    assert_eq!(control.count_total, 1);
}
