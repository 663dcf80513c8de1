//! A simulated robot driven through the same code as a real one: the plant
//! and its sensors stand in for the hardware, each wheel's node runs the
//! core pipeline and talks DATCOS frames over a simulated 1 Mbit/s bus, and
//! the main computer's side decodes them, runs motion control and sends the
//! references back over the bus. The scenario repeats with a new seed when it
//! ends, for as long as the agent runs.

use datcos_core::can::{CanMessage, NodeId, ReferenceCommand};
use datcos_core::events::robot::RobotEventBank;
use datcos_core::pipeline::{PipelineError, WheelOutput, WheelPipeline};
use datcos_core::thresholds::Thresholds;
use datcos_sim::scenario::{Scenario, ScenarioError};
use datcos_sim::simulation::Simulation;
use datcos_sim::world::Side;

use crate::can_link::{Delivered, NodeLink, SimBus};
use crate::main_side::{LinkCounters, MainSide, NodeMessage};
use crate::motion::{BodyCommand, MotionControl};
use crate::rt_loop::Step;

/// The simulated robot could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SimRobotError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// A node's pipeline could not be built.
    #[error("node pipeline: {0}")]
    Pipeline(#[from] PipelineError),
}

/// What one millisecond of the simulated robot produced for the main
/// computer's async side.
#[derive(Debug, Clone)]
pub struct SimTick {
    /// Milliseconds since the agent started.
    pub t_ms: u64,
    /// Messages the main side received from the nodes, by wheel.
    pub messages: Vec<(usize, NodeMessage)>,
    /// Robot-level events of this millisecond (both wheels).
    pub robot_events: Vec<datcos_core::events::WheelEvent>,
    /// Each node's full pipeline output, for event snapshots.
    pub outputs: [WheelOutput; 2],
    /// Link counters so far.
    pub link: LinkCounters,
    /// Bits on the bus so far.
    pub bus_bits: u64,
    /// Seed of the scenario run in progress.
    pub seed: u64,
}

/// The simulated robot.
pub struct SimRobot {
    scenario: Scenario,
    thresholds: Thresholds,
    seed: u64,
    sim: Simulation,
    pipelines: [WheelPipeline; 2],
    node_refs_mps: [f32; 2],
    links: [NodeLink; 2],
    nodes: [NodeId; 2],
    bus: SimBus,
    main: MainSide,
    motion: MotionControl,
    robot: RobotEventBank,
    measured_mps: [f64; 2],
    ref_seq: u8,
    t_ms: u64,
    frames: Vec<datcos_core::can::CanFrame>,
    delivered: Vec<Delivered>,
}

impl SimRobot {
    /// Builds the robot for `scenario`, first run with `seed`.
    pub fn new(
        scenario: &Scenario,
        thresholds: &Thresholds,
        seed: u64,
    ) -> Result<Self, SimRobotError> {
        let sim = Simulation::new(scenario, seed)?;
        let wheel = sim.params().wheel_config();
        let pipeline = WheelPipeline::new(&wheel, thresholds)?;
        // Nodes 1 and 2 serve the left and right wheel.
        let mut ids = NodeId::all().skip(1);
        let (Some(left), Some(right)) = (ids.next(), ids.next()) else {
            unreachable!("the bus has sixteen node ids")
        };
        let nodes = [left, right];
        Ok(Self {
            motion: MotionControl::new(sim.params().chassis.track_width_m),
            scenario: scenario.clone(),
            thresholds: *thresholds,
            seed,
            sim,
            pipelines: [pipeline.clone(), pipeline],
            node_refs_mps: [0.0; 2],
            links: nodes.map(NodeLink::new),
            nodes,
            bus: SimBus::new(),
            main: MainSide::new(&nodes),
            robot: RobotEventBank::new(),
            measured_mps: [0.0; 2],
            ref_seq: 0,
            t_ms: 0,
            frames: Vec::with_capacity(16),
            delivered: Vec::with_capacity(16),
        })
    }

    /// The thresholds the nodes run.
    pub fn thresholds(&self) -> &Thresholds {
        &self.thresholds
    }

    /// The simulation in progress.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The motion control in progress.
    pub fn motion(&self) -> &MotionControl {
        &self.motion
    }

    fn restart(&mut self) -> Result<(), SimRobotError> {
        self.seed += 1;
        self.sim = Simulation::new(&self.scenario, self.seed)?;
        let wheel = self.sim.params().wheel_config();
        let pipeline = WheelPipeline::new(&wheel, &self.thresholds)?;
        self.pipelines = [pipeline.clone(), pipeline];
        self.node_refs_mps = [0.0; 2];
        Ok(())
    }

    /// One millisecond: main side, bus, plant and nodes.
    pub fn tick(&mut self) -> SimTick {
        if self.sim.is_finished() && self.restart().is_err() {
            // The scenario built once, so it builds again; hold still if not.
            self.node_refs_mps = [0.0; 2];
        }
        let now_us = self.t_ms * 1000;
        // Main computer: the script's command through motion control, out on the bus.
        let t_s = self.sim.t_ms() as f64 / 1000.0;
        let [left, right] = self.scenario.references(t_s);
        let track = self.sim.params().chassis.track_width_m;
        let command = BodyCommand {
            speed_mps: 0.5 * (left + right),
            yaw_rate_rad_s: (right - left) / track,
        };
        let refs = self.motion.step(command, self.measured_mps, 0.001);
        for (i, node) in self.nodes.iter().enumerate() {
            let reference = ReferenceCommand::from_physical(refs[i] as f32, 0.0, self.ref_seq);
            self.bus
                .send(now_us, CanMessage::Reference(reference).encode(*node));
        }
        self.ref_seq = self.ref_seq.wrapping_add(1);

        // The plant and the nodes.
        let tick = self.sim.step();
        let outputs = Side::BOTH.map(|side| {
            let i = side.index();
            let sample = tick.nodes[i].sample(self.node_refs_mps[i]);
            let output = self.pipelines[i].step(&sample, 0.001);
            self.sim.set_voltage(side, output.command.voltage_cmd_v);
            self.frames.clear();
            self.links[i].frames(
                &output,
                &self.thresholds.reporting,
                self.thresholds.version,
                0.001,
                &mut self.frames,
            );
            for frame in &self.frames {
                self.bus.send(now_us, *frame);
            }
            output
        });
        let robot_events: Vec<_> = self
            .robot
            .step(
                [&outputs[0].detector_input, &outputs[1].detector_input],
                [outputs[0].active, outputs[1].active],
                &self.thresholds.events,
            )
            .iter()
            .copied()
            .collect();

        // The bus delivers what completed this millisecond to its receivers.
        self.delivered.clear();
        self.bus.deliver_until(now_us + 1000, &mut self.delivered);
        let mut messages = Vec::new();
        for d in &self.delivered {
            match CanMessage::decode(&d.frame) {
                Ok((node, CanMessage::Reference(reference))) => {
                    if let Some(i) = self.nodes.iter().position(|n| *n == node) {
                        self.node_refs_mps[i] = reference.ref_mps();
                    }
                }
                _ => {
                    if let Ok((wheel, message)) = self.main.receive(&d.frame) {
                        match message {
                            NodeMessage::State(state) => {
                                self.measured_mps[wheel] = f64::from(state.speed_mmps) / 1000.0;
                            }
                            NodeMessage::Event(event) => {
                                self.motion.on_event(wheel, &event.to_event());
                            }
                            NodeMessage::Heartbeat(_) => {}
                        }
                        messages.push((wheel, message));
                    }
                }
            }
        }
        self.t_ms += 1;
        SimTick {
            t_ms: self.t_ms,
            messages,
            robot_events,
            outputs,
            link: self.main.counters(),
            bus_bits: self.bus.bits_sent(),
            seed: self.seed,
        }
    }
}

impl Step for SimRobot {
    type Output = SimTick;

    fn step(&mut self) -> SimTick {
        self.tick()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::events::{EventKind, Phase};
    use datcos_sim::scenario::builtin;

    #[test]
    fn the_braking_scenario_runs_over_the_bus_and_its_events_reach_the_main_side() {
        let scenario = builtin("braking").unwrap();
        let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 1).unwrap();
        let mut states = [0; 2];
        let mut braking_starts = 0;
        let mut last = None;
        for _ in 0..2500 {
            let tick = robot.tick();
            for (wheel, message) in &tick.messages {
                match message {
                    NodeMessage::State(_) => states[*wheel] += 1,
                    NodeMessage::Event(e)
                        if e.kind == EventKind::BrakingSlip && e.phase == Phase::Start =>
                    {
                        braking_starts += 1;
                    }
                    _ => {}
                }
            }
            last = Some(tick);
        }
        let last = last.unwrap();
        // 200 Hz wheel state from each node, none lost on a bus at 11 % load.
        assert!(states.iter().all(|n| (495..=500).contains(n)), "{states:?}");
        assert_eq!(last.link.lost_state_frames, 0);
        assert_eq!(last.link.bad_frames, 0);
        assert!(braking_starts >= 1, "the stop slides the wheels");
        // The robot followed its references through the bus: it stopped.
        let speed = robot.simulation().plant().chassis().speed_mps;
        assert!(speed.abs() < 0.05, "still moving at {speed} m/s");
        let load = last.bus_bits as f64 / 2.5 / 1e6;
        assert!(load > 0.05 && load < 0.3, "bus load {load}");
    }

    #[test]
    fn the_scenario_repeats_with_a_new_seed() {
        let mut scenario = builtin("braking").unwrap();
        scenario.duration_s = 0.2;
        let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 7).unwrap();
        let seeds: Vec<u64> = (0..450).map(|_| robot.tick().seed).collect();
        assert_eq!(seeds[0], 7);
        assert_eq!(seeds[449], 9);
    }
}
