//! A simulated robot driven through the same code as a real one: the plant
//! and its sensors stand in for the hardware, each wheel's node runs the
//! core pipeline and talks DATCOS frames over a simulated 1 Mbit/s bus, and
//! the main computer's side decodes them, runs motion control and sends the
//! references back over the bus. The scenario repeats with a new seed when it
//! ends (or a playlist goes on to its next), for as long as the agent runs.

use datcos_core::can::{
    CanFrame, CanMessage, NO_FIELD, NodeId, RejectReason, ThresholdAck, ThresholdRejection,
    ThresholdResult,
};
use datcos_core::events::robot::{RobotEventBank, Site};
use datcos_core::optimal_slip::OptimalSlipLoop;
use datcos_core::pipeline::{PipelineError, WheelOutput, WheelPipeline};
use datcos_core::thresholds::Thresholds;
use datcos_sim::playlist::Playlist;
use datcos_sim::scenario::{Scenario, ScenarioError};
use datcos_sim::sensors::NodeReading;
use datcos_sim::simulation::Simulation;
use datcos_sim::world::Side;

use crate::realtime::main_computer::MainComputer;
use crate::realtime::motion::BodyCommand;
use crate::realtime::rt_loop::Step;
use crate::realtime::tick::{EventSite, LoopCommand, Tick, TrackerPose, WheelRow};
use datcos_core::can::node_link::{NodeCommand, NodeLink};
use datcos_sim::can_bus::{Delivered, SimBus};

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

/// Frames the bus may complete in one millisecond (1 Mbit/s, short frames).
const FRAMES_PER_MS: usize = 32;

/// The simulated robot.
pub struct SimRobot {
    playlist: Playlist,
    sim: Simulation,
    pipelines: [WheelPipeline; 2],
    node_refs_mps: [f32; 2],
    links: [NodeLink; 2],
    bus: SimBus,
    main: MainComputer,
    robot: RobotEventBank,
    optimal_slip: OptimalSlipLoop,
    traction_limited: bool,
    epoch_unix_us: i64,
    t_ms: u64,
    frames: Vec<CanFrame>,
    delivered: Vec<Delivered>,
}

impl SimRobot {
    /// Builds the robot for `scenario`, first run with `seed`; its clock
    /// reads `epoch_unix_us` at the start, or when a paced loop starts it.
    pub fn new(
        scenario: &Scenario,
        thresholds: &Thresholds,
        seed: u64,
        epoch_unix_us: i64,
    ) -> Result<Self, SimRobotError> {
        Self::playing(Playlist::repeat(scenario, seed), thresholds, epoch_unix_us)
    }

    /// Builds the robot that plays `playlist`, its clock as for [`Self::new`].
    pub fn playing(
        playlist: Playlist,
        thresholds: &Thresholds,
        epoch_unix_us: i64,
    ) -> Result<Self, SimRobotError> {
        let scenario = playlist.current();
        let sim = Simulation::new(scenario, playlist.seed())?;
        let wheel = sim.node_config();
        let pipeline = WheelPipeline::new(&wheel, thresholds)?;
        // Nodes 1 and 2 serve the left and right wheel.
        let mut ids = NodeId::all().skip(1);
        let (Some(left), Some(right)) = (ids.next(), ids.next()) else {
            unreachable!("the bus has sixteen node ids")
        };
        let nodes = [left, right];
        Ok(Self {
            main: MainComputer::new(nodes, sim.params().chassis.track_width_m, thresholds),
            sim,
            pipelines: [pipeline.clone(), pipeline],
            node_refs_mps: [0.0; 2],
            links: nodes.map(NodeLink::new),
            bus: SimBus::new(),
            robot: RobotEventBank::new(scenario.robot.robot_config()),
            optimal_slip: OptimalSlipLoop::new(&scenario.robot.robot_config()),
            playlist,
            traction_limited: false,
            epoch_unix_us,
            t_ms: 0,
            frames: Vec::with_capacity(FRAMES_PER_MS),
            delivered: Vec::with_capacity(FRAMES_PER_MS),
        })
    }

    /// The thresholds both nodes run.
    pub fn thresholds(&self) -> &Thresholds {
        self.main.running()
    }

    /// The simulation in progress.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// The main computer.
    pub fn main_computer(&self) -> &MainComputer {
        &self.main
    }

    fn restart(&mut self) -> Result<(), SimRobotError> {
        self.playlist.advance();
        self.sim = Simulation::new(self.playlist.current(), self.playlist.seed())?;
        let wheel = self.sim.node_config();
        for pipeline in &mut self.pipelines {
            *pipeline = WheelPipeline::new(&wheel, pipeline.thresholds())?;
        }
        self.node_refs_mps = [0.0; 2];
        self.optimal_slip = OptimalSlipLoop::new(&self.playlist.current().robot.robot_config());
        Ok(())
    }

    /// One millisecond: main computer, bus, plant and nodes.
    pub fn tick(&mut self) -> Tick {
        if self.sim.is_finished() && self.restart().is_err() {
            // The scenario built once, so it builds again; hold still if not.
            self.node_refs_mps = [0.0; 2];
        }
        let now_us = self.t_ms * 1000;
        let mut tick = Tick::new(self.t_ms, self.epoch_unix_us + now_us as i64);
        self.drive(now_us);
        let step = self.sim.step();
        let outputs = self.step_nodes(&step.nodes, now_us);
        self.robot_events(&outputs, &mut tick);
        for (pipeline, normal_n) in self.pipelines.iter_mut().zip(self.robot.chassis().normal_n) {
            pipeline.set_normal_force_n(normal_n);
        }
        tick.traction_limited = self.traction_limited;
        self.deliver(now_us, &mut tick);
        self.main.finish(&mut tick);
        // The simulated nodes' own 1 kHz signals stand in for what a real
        // node would keep for a snapshot.
        tick.rows = outputs.map(|o| Some(WheelRow::from_output(&o)));
        tick.row_period_us = 1000;
        tick.bus_bits = self.bus.bits_sent();
        tick.seed = Some(self.playlist.seed());
        tick.pose = step.pose.map(|p| TrackerPose {
            x_m: p.x_m,
            y_m: p.y_m,
            heading_rad: p.heading_rad,
        });
        self.t_ms += 1;
        tick
    }

    /// Main computer: the script's command through motion control, out on the bus.
    fn drive(&mut self, now_us: u64) {
        let t_s = self.sim.t_ms() as f64 / 1000.0;
        let [left, right] = self.playlist.current().references(t_s);
        let track = self.sim.params().chassis.track_width_m;
        let script = BodyCommand {
            speed_mps: 0.5 * (left + right),
            yaw_rate_rad_s: (right - left) / track,
        };
        let bus = &mut self.bus;
        self.main
            .drive(script, &mut |frame| bus.send(now_us, frame));
    }

    /// Each node's pipeline on its sensors: its voltage to the plant, its
    /// frames onto the bus.
    fn step_nodes(&mut self, nodes: &[NodeReading; 2], now_us: u64) -> [WheelOutput; 2] {
        let mut outputs = Side::BOTH.map(|side| {
            let i = side.index();
            self.pipelines[i].step(&nodes[i].sample(self.node_refs_mps[i]), 0.001)
        });
        // The main computer's optimal-slip loop takes the nodes' commands
        // within the same millisecond, as the robot level takes their
        // detector inputs: a shortcut of the simulated robot (a real bus
        // would carry T_com and T_pro up and the limits down).
        let decided = self
            .optimal_slip
            .limit(&mut self.pipelines, &mut outputs, 0.001);
        self.traction_limited = decided.traction_limited;
        self.sim.command_arm(decided.arm_angle_rad);
        self.robot.set_arm_angle_rad(decided.arm_angle_rad);
        Side::BOTH.map(|side| {
            let i = side.index();
            let output = outputs[i];
            self.sim.set_voltage(side, output.command.voltage_cmd_v);
            self.frames.clear();
            let thresholds = self.pipelines[i].thresholds();
            self.links[i].frames(
                &output,
                &thresholds.reporting,
                thresholds.version,
                0.001,
                &mut self.frames,
            );
            for frame in &self.frames {
                self.bus.send(now_us, *frame);
            }
            output
        })
    }

    /// The robot-level events of both wheels' detector inputs.
    fn robot_events(&mut self, outputs: &[WheelOutput; 2], tick: &mut Tick) {
        let running = *self.main.running();
        for (site, event) in self
            .robot
            .step(
                [&outputs[0].detector_input, &outputs[1].detector_input],
                &running,
            )
            .iter()
        {
            let site = match site {
                Site::Left => EventSite::Wheel(0),
                Site::Right => EventSite::Wheel(1),
                Site::Both => EventSite::Both,
            };
            tick.push_event(site, *event);
        }
    }

    /// The bus delivers what completed this millisecond to its receivers.
    fn deliver(&mut self, now_us: u64, tick: &mut Tick) {
        self.delivered.clear();
        self.bus.deliver_until(now_us + 1000, &mut self.delivered);
        for d in &self.delivered {
            if !is_for_nodes(&d.frame) {
                self.main.receive(&d.frame, tick);
                continue;
            }
            for (i, link) in self.links.iter_mut().enumerate() {
                match link.receive(&d.frame) {
                    Some(NodeCommand::Reference(ref_mps)) => self.node_refs_mps[i] = ref_mps,
                    Some(NodeCommand::Thresholds(result)) => {
                        let ack = apply_thresholds(&mut self.pipelines[i], &result);
                        self.bus.send(d.t_us, link.ack(ack));
                    }
                    None => {}
                }
            }
        }
    }
}

/// A node's answer to a finished thresholds transfer, the set applied if
/// its pipeline takes it.
fn apply_thresholds(
    pipeline: &mut WheelPipeline,
    result: &Result<Thresholds, ThresholdRejection>,
) -> ThresholdAck {
    match result {
        Ok(set) => match pipeline.set_thresholds(set) {
            Ok(()) => ThresholdAck::applied(set.version),
            Err(_) => ThresholdAck {
                version: set.version,
                result: ThresholdResult::Rejected {
                    reason: RejectReason::InvalidValue,
                    field_index: NO_FIELD,
                },
            },
        },
        Err(rejection) => rejection.ack(),
    }
}

/// Whether a frame goes from the main computer to the nodes.
fn is_for_nodes(frame: &CanFrame) -> bool {
    matches!(
        CanMessage::decode(frame),
        Ok((
            _,
            CanMessage::Reference(_) | CanMessage::Mode(_) | CanMessage::ThresholdTransfer(_)
        ))
    )
}

impl Step for SimRobot {
    type Output = Tick;
    type Command = LoopCommand;

    fn command(&mut self, command: LoopCommand) {
        self.main.command(command);
    }

    fn step(&mut self) -> Tick {
        self.tick()
    }

    fn started(&mut self, first_step_unix_us: i64) {
        self.epoch_unix_us = first_step_unix_us - self.t_ms as i64 * 1000;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::realtime::tick::ApplyOutcome;
    use datcos_core::events::{EventKind, Phase};
    use datcos_sim::scenario::builtin;

    #[test]
    fn the_braking_scenario_runs_over_the_bus_and_its_events_reach_the_main_side() {
        let scenario = builtin("braking").unwrap();
        let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 1, 0).unwrap();
        let mut braking_starts = 0;
        let mut last = None;
        for _ in 0..2500 {
            let tick = robot.tick();
            braking_starts += tick
                .events()
                .filter(|(_, e)| e.kind == EventKind::BrakingSlip && e.phase == Phase::Start)
                .count();
            assert!(tick.rows.iter().all(Option::is_some));
            last = Some(tick);
        }
        let last = last.unwrap();
        // 200 Hz wheel state and 10 Hz heartbeats from each node, and the
        // events, none lost on a bus at 11 % load.
        assert!((1050..=1100).contains(&last.link.frames), "{:?}", last.link);
        assert_eq!(last.link.lost_state_frames, 0);
        assert_eq!(last.link.lost_event_frames, 0);
        assert_eq!(last.link.bad_frames, 0);
        assert!(braking_starts >= 1, "the stop slides the wheels");
        // The robot followed its references through the bus: it stopped.
        let speed = robot.simulation().plant().chassis().speed_mps;
        assert!(speed.abs() < 0.05, "still moving at {speed} m/s");
        let load = last.bus_bits as f64 / 2.5 / 1e6;
        assert!(load > 0.05 && load < 0.3, "bus load {load}");
    }

    #[test]
    fn the_optimal_slip_loop_limits_the_wheel_on_tape_and_the_tick_says_so() {
        use datcos_core::traction::TractionMode;
        let scenario = builtin("split_mu_start").unwrap();
        let run = |mode: TractionMode| {
            let mut set = Thresholds::default();
            mode.apply(&mut set.traction);
            let mut robot = SimRobot::new(&scenario, &set, 1, 0).unwrap();
            let ticks: Vec<Tick> = (0..1500).map(|_| robot.tick()).collect();
            let limited = ticks.iter().filter(|t| t.traction_limited).count();
            (limited, ticks.last().map(|t| t.traction_mode))
        };
        // The left wheel starts on tape: low select holds it a good part of
        // the first 1.5 s.
        let (limited, mode) = run(TractionMode::OptimalSlip);
        assert!(limited > 200, "limited {limited} ms");
        assert_eq!(mode, Some(TractionMode::OptimalSlip));
        assert_eq!(run(TractionMode::Datcos), (0, Some(TractionMode::Datcos)));
    }

    #[test]
    fn the_scenario_repeats_with_a_new_seed() {
        let mut scenario = builtin("braking").unwrap();
        scenario.duration_s = 0.2;
        let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 7, 0).unwrap();
        let seeds: Vec<Option<u64>> = (0..450).map(|_| robot.tick().seed).collect();
        assert_eq!(seeds[0], Some(7));
        assert_eq!(seeds[449], Some(9));
    }

    #[test]
    fn thresholds_reach_both_nodes_over_the_bus_and_are_acked() {
        let scenario = builtin("acceleration").unwrap();
        let mut robot = SimRobot::new(&scenario, &Thresholds::default(), 1, 0).unwrap();
        let mut set = Thresholds {
            version: 5,
            ..Thresholds::default()
        };
        set.reporting.can_state_rate_hz = 100.0;
        robot.command(LoopCommand::ApplyThresholds(set));
        let outcome = (0..200).find_map(|_| robot.tick().applied);
        assert_eq!(outcome, Some(ApplyOutcome::Applied { version: 5 }));
        assert_eq!(robot.thresholds().version, 5);
        assert!(robot.pipelines.iter().all(|p| p.thresholds() == &set));
        // The nodes now send state at their new rate.
        let before = robot.tick().link.frames;
        let mut last = before;
        for _ in 0..1000 {
            last = robot.tick().link.frames;
        }
        let per_s = last - before;
        assert!((215..=225).contains(&per_s), "{per_s} frames in 1 s");
    }
}
