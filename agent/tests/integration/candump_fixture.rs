//! The candump fixture `tests/data/braking.candump` is the `braking`
//! scenario's two nodes on the simulated bus, and decodes to what they send.

use datcos_agent::sources::candump::{CandumpReader, CandumpRecord};
use datcos_core::can::node_link::NodeLink;
use datcos_core::can::{CanMessage, NodeId};
use datcos_core::events::{EventKind, Phase};
use datcos_core::thresholds::Thresholds;
use datcos_sim::can_bus::SimBus;
use datcos_sim::closed_loop::ClosedLoop;
use datcos_sim::scenario::builtin;

/// The `braking` scenario's two nodes on the simulated bus, as a candump log.
fn braking_log() -> String {
    let scenario = builtin("braking").unwrap();
    let thresholds = Thresholds::default();
    let mut sim = ClosedLoop::new(&scenario, &thresholds, 1).unwrap();
    let mut links = [
        NodeLink::new(NodeId::new(1).unwrap()),
        NodeLink::new(NodeId::new(2).unwrap()),
    ];
    let mut bus = SimBus::new();
    let mut frames = Vec::new();
    let mut delivered = Vec::new();
    // A fixed epoch keeps the log reproducible: 2026-01-01T00:00:00Z.
    let epoch_us = 1_767_225_600_000_000_i64;
    let mut log = String::new();
    while !sim.is_finished() {
        let tick = sim.step();
        let t_us = tick.tick.t_ms * 1000;
        for (link, output) in links.iter_mut().zip(&tick.outputs) {
            frames.clear();
            link.frames(
                output,
                &thresholds.reporting,
                thresholds.version,
                0.001,
                &mut frames,
            );
            for frame in &frames {
                bus.send(t_us, *frame);
            }
        }
        delivered.clear();
        bus.deliver_until(t_us + 1000, &mut delivered);
        for d in &delivered {
            let record = CandumpRecord {
                t_unix_us: epoch_us + d.t_us as i64,
                interface: "vcan0".into(),
                frame: d.frame.into(),
            };
            log.push_str(&record.to_string());
            log.push('\n');
        }
    }
    log
}

fn fixture_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/braking.candump")
}

/// `DATCOS_BLESS=1 cargo test -p datcos-agent candump_fixture` rewrites the fixture.
#[test]
fn candump_fixture_is_the_simulated_bus_of_the_braking_scenario() {
    let log = braking_log();
    if std::env::var_os("DATCOS_BLESS").is_some() {
        std::fs::write(fixture_path(), &log).unwrap();
    }
    let fixture = std::fs::read_to_string(fixture_path()).unwrap();
    assert_eq!(fixture, log, "regenerate with DATCOS_BLESS=1");
}

#[test]
fn candump_fixture_decodes_to_its_expected_messages() {
    let file = std::fs::File::open(fixture_path()).unwrap();
    let mut state = [0; 2];
    let mut heartbeats = 0;
    let mut braking_starts = 0;
    let mut last_t = 0;
    for record in CandumpReader::new(std::io::BufReader::new(file)) {
        let record = record.unwrap();
        assert!(record.t_unix_us >= last_t, "bus order is time order");
        last_t = record.t_unix_us;
        let (node, message) = CanMessage::decode(&record.frame.datcos().unwrap()).unwrap();
        match message {
            CanMessage::WheelState(_) => state[usize::from(node.get() - 1)] += 1,
            CanMessage::Heartbeat(_) => heartbeats += 1,
            CanMessage::EventStatus(e) => {
                if e.kind == EventKind::BrakingSlip && e.phase == Phase::Start {
                    braking_starts += 1;
                }
            }
            other => panic!("a node does not send {other:?}"),
        }
    }
    // 2.5 s at 200 Hz per node, 10 Hz heartbeats from both.
    assert_eq!(state, [500, 500]);
    assert_eq!(heartbeats, 50);
    assert!(
        braking_starts >= 2,
        "both wheels slide when the reference steps to zero"
    );
}
