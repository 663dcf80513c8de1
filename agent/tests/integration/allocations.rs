//! The agent's 1 kHz path allocates nothing: the simulated robot's whole
//! millisecond (plant, nodes, simulated bus, main computer, robot-level
//! bank) and the fixed-size tick it hands over, through the match scenario's
//! events and a thresholds transfer to both nodes.

use datcos_agent::realtime::rt_loop::Step;
use datcos_agent::realtime::tick::{ApplyOutcome, LoopCommand};
use datcos_agent::sources::sim_robot::SimRobot;
use datcos_core::thresholds::Thresholds;
use datcos_sim::scenario::builtin;

#[test]
fn the_simulated_robot_allocates_nothing_per_millisecond() {
    let scenario = builtin("match").unwrap();
    let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 1, 0).unwrap();
    // Queues and buffers reach their working size first.
    for _ in 0..5_000 {
        robot.step();
    }
    let mut set = Thresholds {
        version: 2,
        ..Thresholds::default()
    };
    set.events.slip_index_on = 0.35;
    let (mut events, mut applied, mut ms) = (0, None, 0);
    let info = allocation_counter::measure(|| {
        while ms < 30_000 {
            if ms == 10_000 {
                robot.command(LoopCommand::ApplyThresholds(set));
            }
            let tick = robot.step();
            events += tick.events().count();
            applied = applied.or(tick.applied);
            ms += 1;
        }
    });
    assert!(events > 10, "the match went through events ({events})");
    assert_eq!(applied, Some(ApplyOutcome::Applied { version: 2 }));
    assert_eq!(
        info.count_total, 0,
        "allocations in the 1 kHz path: {info:?}"
    );
    let control = allocation_counter::measure(|| drop(std::hint::black_box(vec![0_u8; 16])));
    assert_eq!(control.count_total, 1, "the counter counts on this thread");
}
