//! The candump fixtures are the `braking` scenario on the simulated bus:
//! `tests/data/braking.candump` of its two DATCOS nodes,
//! `braking-vesc.candump` and `braking-odrive.candump` of two motor
//! controllers at 500 Hz with the main computer's commands; each decodes to
//! what was sent.

use datcos_agent::sources::candump::{CandumpReader, CandumpRecord};
use datcos_core::can::bus_load::MotorController;
use datcos_core::can::controllers::odrive::{self, OdriveStatus};
use datcos_core::can::controllers::{ControllerWheels, Heard, vesc};
use datcos_core::can::node_link::NodeLink;
use datcos_core::can::{CanMessage, NodeId};
use datcos_core::events::{EventKind, Phase};
use datcos_core::thresholds::Thresholds;
use datcos_sim::can_bus::SimBus;
use datcos_sim::closed_loop::ClosedLoop;
use datcos_sim::controller_rig::{ControllerOptions, ControllerRig};
use datcos_sim::scenario::builtin;
use datcos_sim::simulation::Simulation;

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

/// The `braking` scenario on two simulated `controller`s at 500 Hz, every
/// frame of their bus (status and the main computer's commands) as a
/// candump log.
fn controller_log(controller: MotorController) -> String {
    let scenario = builtin("braking").unwrap();
    let thresholds = Thresholds::default();
    let mut sim = Simulation::new(&scenario, 1).unwrap();
    let options = ControllerOptions::new(controller, 500.0);
    let setup = options.setup(&sim);
    let mut rig = ControllerRig::new(&setup, &sim, options.status_rate_hz);
    let mut main = ControllerWheels::new(
        setup,
        &sim.node_config(),
        scenario.robot.robot_config(),
        &thresholds,
        500.0,
    )
    .unwrap();
    let epoch_us = 1_767_225_600_000_000_i64;
    let mut log = String::new();
    while !sim.is_finished() {
        let tick = sim.step();
        main.set_references(tick.references_mps);
        rig.step(
            &mut sim,
            &tick.nodes,
            tick.t_ms * 1000,
            &mut |t_us, frame| {
                let record = CandumpRecord {
                    t_unix_us: epoch_us + t_us as i64,
                    interface: "can0".into(),
                    frame: *frame,
                };
                log.push_str(&record.to_string());
                log.push('\n');
                match main.receive(frame, t_us as i64) {
                    Ok(Heard::Sample { command, .. }) => Some(command),
                    Ok(Heard::Other) => None,
                    Err(e) => panic!("the simulated bus carries only good frames: {e}"),
                }
            },
        );
    }
    log
}

fn controller_fixture(controller: MotorController) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!(
        "../tests/data/braking-{}.candump",
        controller.name()
    ))
}

/// `DATCOS_BLESS=1 cargo test -p datcos-agent candump_fixture` rewrites them.
#[test]
fn controller_fixtures_are_the_simulated_bus_of_the_braking_scenario() {
    for controller in MotorController::ALL {
        let log = controller_log(controller);
        let path = controller_fixture(controller);
        if std::env::var_os("DATCOS_BLESS").is_some() {
            std::fs::write(&path, &log).unwrap();
        }
        let fixture = std::fs::read_to_string(&path).unwrap();
        assert!(
            fixture == log,
            "{} differs: regenerate with DATCOS_BLESS=1",
            path.display()
        );
    }
}

/// The fixture's frames, read back by our decoders: each controller's
/// status at 500 Hz and a command after each.
#[test]
fn controller_fixtures_decode_to_the_firmware_frames() {
    for controller in MotorController::ALL {
        let file = std::fs::File::open(controller_fixture(controller)).unwrap();
        let mut status = [0; 2];
        let mut commands = [0; 2];
        for record in CandumpReader::new(std::io::BufReader::new(file)) {
            let frame = record.unwrap().frame;
            assert_eq!(frame.is_extended(), controller == MotorController::Vesc);
            match controller {
                MotorController::Vesc => {
                    if let Ok((id, _)) = vesc::decode(frame.id(), frame.data()) {
                        status[usize::from(id - 1)] += 1;
                    } else {
                        let (id, _) = vesc::decode_command(frame.id(), frame.data()).unwrap();
                        commands[usize::from(id - 1)] += 1;
                    }
                }
                MotorController::Odrive => {
                    let id = frame.id() as u16;
                    match odrive::decode(id, frame.data()) {
                        Ok((node, OdriveStatus::EncoderEstimates { .. })) => {
                            status[usize::from(node - 1)] += 1;
                        }
                        Ok(_) => {}
                        Err(_) => {
                            let (node, _) = odrive::decode_command(id, frame.data()).unwrap();
                            commands[usize::from(node - 1)] += 1;
                        }
                    }
                }
            }
        }
        // 2.5 s at 500 Hz (the last may still be on the wire at the end);
        // a command answers each status.
        assert!(
            status.iter().all(|n| (1250..=1251).contains(n)),
            "{}: {status:?}",
            controller.name()
        );
        for (c, s) in commands.iter().zip(status) {
            assert!(s - c <= 1, "{}: {commands:?} commands", controller.name());
        }
    }
}
