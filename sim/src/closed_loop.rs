//! A scenario in closed loop with the real per-wheel pipeline of
//! `datcos-core`: each sample the nodes read their sensors, run the
//! pipeline, and their traction control sets the H-bridge voltage for the
//! next millisecond. Beside it runs VESC's own traction control as the
//! baseline, and the labeller records the truth; a finished run holds the
//! trace, the true and the detected intervals.

use datcos_core::baseline::VescTractionControl;
use datcos_core::events::robot::chassis::ChassisEstimate;
use datcos_core::events::robot::{RobotEventBank, RobotEvents, Site};
use datcos_core::events::{EventKind, Phase, WheelEvent};
use datcos_core::observer::WheelState;
use datcos_core::optimal_slip::{LoopOutput, OptimalSlipLoop};
use datcos_core::pipeline::{PipelineError, WheelOutput, WheelPipeline};
use datcos_core::thresholds::Thresholds;

use crate::controller_rig::{ControllerDrive, ControllerOptions};
use crate::eval::optimal_slip::OptimalSlipSamples;
use crate::friction::Surface;
use crate::scenario::{Scenario, ScenarioError};
use crate::simulation::{Simulation, Tick};
use crate::truth::{Interval, Labeller, RobotFacts};
use crate::world::Side;

/// A closed-loop run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The node pipeline could not be built.
    #[error("pipeline: {0}")]
    Pipeline(#[from] PipelineError),
}

/// One closed-loop sample.
#[derive(Debug, Clone, Copy)]
pub struct LoopTick {
    /// The plant's sample.
    pub tick: Tick,
    /// Each node's pipeline output.
    pub outputs: [WheelOutput; 2],
    /// The events the robot level reports from both wheels.
    pub robot_events: RobotEvents,
    /// Whether the baseline calls each wheel slipping.
    pub baseline_slip: [bool; 2],
    /// What the robot level's chassis balance showed.
    pub chassis: ChassisEstimate,
    /// Each wheel's slip ratio against the robot level's chassis model.
    pub slip_est: [f32; 2],
    /// Each wheel's traction phase at the robot level: 0 rolling, 1 suspect, 2 lost.
    pub traction_phase: [u8; 2],
    /// What the optimal-slip loop decided.
    pub control: LoopOutput,
}

/// Scenario, nodes, baseline and labeller stepping together.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    sim: Simulation,
    pipelines: [WheelPipeline; 2],
    robot: RobotEventBank,
    control: OptimalSlipLoop,
    baseline: VescTractionControl,
    labeller: Labeller,
    dt_s: f32,
    controllers: Option<Box<ControllerDrive>>,
}

impl ClosedLoop {
    /// Builds the loop for `scenario` with `thresholds`, noise from `seed`.
    pub fn new(scenario: &Scenario, thresholds: &Thresholds, seed: u64) -> Result<Self, RunError> {
        let sim = Simulation::new(scenario, seed)?;
        let wheel = sim.node_config();
        let pipeline = WheelPipeline::new(&wheel, thresholds)?;
        Ok(Self {
            labeller: Labeller::new(RobotFacts {
                static_load_n: sim.params().static_wheel_load_n(),
                field_peak_mu: scenario.surface.curve().peak_mu(),
                track_width_m: sim.params().chassis.track_width_m,
            }),
            dt_s: wheel.sample_period_s(),
            pipelines: [pipeline.clone(), pipeline],
            robot: RobotEventBank::new(scenario.robot.robot_config()),
            control: OptimalSlipLoop::new(&scenario.robot.robot_config()),
            baseline: VescTractionControl::for_wheel(&wheel),
            sim,
            controllers: None,
        })
    }

    /// The loop of a robot whose wheels are driven by the motor
    /// controllers of `options` instead of DATCOS nodes: their firmware
    /// sends status frames over a simulated bus and the main computer's
    /// pipelines run on them ([`ControllerDrive`]).
    pub fn with_controllers(
        scenario: &Scenario,
        thresholds: &Thresholds,
        seed: u64,
        options: &ControllerOptions,
    ) -> Result<Self, RunError> {
        let mut closed = Self::new(scenario, thresholds, seed)?;
        let drive = ControllerDrive::new(
            options,
            &closed.sim,
            scenario.robot.robot_config(),
            thresholds,
        )?;
        closed.controllers = Some(Box::new(drive));
        Ok(closed)
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Whether the scenario is over.
    pub fn is_finished(&self) -> bool {
        self.sim.is_finished()
    }

    /// One millisecond of plant, nodes, baseline and truth.
    pub fn step(&mut self) -> LoopTick {
        let tick = self.sim.step();
        if let Some(drive) = self.controllers.as_mut() {
            let now_us = tick.t_ms * 1000;
            let step = drive.step(&mut self.sim, &tick.nodes, tick.references_mps, now_us);
            let robot = drive.main().robot();
            let (chassis, slip_est, traction_phase) = (
                *robot.chassis(),
                robot.slip_ratio(),
                robot.traction_phases().map(|p| p as u8),
            );
            let control = LoopOutput::unlimited(step.outputs.map(|o| o.command.current_cmd_a));
            return self.judge(LoopTick {
                tick,
                outputs: step.outputs,
                robot_events: step.robot_events,
                baseline_slip: [false; 2],
                chassis,
                slip_est,
                traction_phase,
                control,
            });
        }
        let mut outputs = Side::BOTH.map(|side| {
            let i = side.index();
            let sample = tick.nodes[i].sample(tick.references_mps[i]);
            self.pipelines[i].step(&sample, self.dt_s)
        });
        let control = self
            .control
            .limit(&mut self.pipelines, &mut outputs, self.dt_s);
        for side in Side::BOTH {
            self.sim
                .set_voltage(side, outputs[side.index()].command.voltage_cmd_v);
        }
        self.sim.command_arm(control.arm_angle_rad);
        self.robot.set_arm_angle_rad(control.arm_angle_rad);
        let robot_events = self.robot.step(
            [&outputs[0].detector_input, &outputs[1].detector_input],
            self.pipelines[0].thresholds(),
        );
        for (pipeline, normal_n) in self.pipelines.iter_mut().zip(self.robot.chassis().normal_n) {
            pipeline.set_normal_force_n(normal_n);
        }
        let chassis = *self.robot.chassis();
        let slip_est = self.robot.slip_ratio();
        let traction_phase = self.robot.traction_phases().map(|p| p as u8);
        self.judge(LoopTick {
            tick,
            outputs,
            robot_events,
            baseline_slip: [false; 2],
            chassis,
            slip_est,
            traction_phase,
            control,
        })
    }

    /// The baseline and the truth of a millisecond whose outputs are known.
    fn judge(&mut self, mut step: LoopTick) -> LoopTick {
        let [left, right] = &step.outputs;
        step.baseline_slip = [
            self.baseline
                .step(left.speed_mps(), right.speed_mps(), left.ref_mps()),
            self.baseline
                .step(right.speed_mps(), left.speed_mps(), right.ref_mps()),
        ];
        let tick = &step.tick;
        self.labeller
            .step(tick.t_ms, &tick.truth, tick.references_mps);
        step
    }

    /// Runs to the scenario's end, recording everything.
    pub fn run(mut self) -> Run {
        let scenario = self.sim.scenario().clone();
        let samples = self.sim.duration_ms() as usize;
        let mut trace = Trace::with_capacity(samples, self.dt_s);
        let mut detections = DetectionLog::default();
        let mut baseline = [BaselineLog::new(Side::Left), BaselineLog::new(Side::Right)];
        let mut optimal_slip = OptimalSlipSamples::default();
        let static_load_n = self.sim.params().static_wheel_load_n();
        while !self.is_finished() {
            let step = self.step();
            trace.push(&step, scenario.surface);
            for (contact, output) in step.tick.truth.contacts.iter().zip(&step.outputs) {
                optimal_slip.record(contact, output, static_load_n);
            }
            for side in Side::BOTH {
                baseline[side.index()].update(step.tick.t_ms, step.baseline_slip[side.index()]);
            }
            for (site, event) in step.robot_events.iter() {
                let wheel = match site {
                    Site::Left => Some(Side::Left),
                    Site::Right => Some(Side::Right),
                    Site::Both => None,
                };
                detections.record(step.tick.t_ms, wheel, event);
            }
        }
        let end_ms = self.sim.t_ms() + 1;
        Run {
            scenario,
            truth: self.labeller.finish(),
            detected: detections.finish(end_ms),
            baseline: baseline
                .into_iter()
                .flat_map(|log| log.finish(end_ms))
                .collect(),
            trace,
            optimal_slip,
        }
    }
}

/// What one closed-loop run produced.
#[derive(Debug, Clone)]
pub struct Run {
    /// The scenario that ran.
    pub scenario: Scenario,
    /// True intervals.
    pub truth: Vec<Interval>,
    /// Intervals the nodes reported (per wheel) and the robot level (no wheel).
    pub detected: Vec<Interval>,
    /// Intervals the baseline called slip (kind `slip`).
    pub baseline: Vec<Interval>,
    /// Every sample's signals.
    pub trace: Trace,
    /// The optimal-slip estimates against the truth.
    pub optimal_slip: OptimalSlipSamples,
}

/// One wheel's signals, one entry per millisecond.
#[derive(Debug, Clone, Default)]
pub struct WheelTrace {
    /// Raw ADC current, A.
    pub raw_current_a: Vec<f32>,
    /// Filtered current, A.
    pub current_a: Vec<f32>,
    /// Filtered wheel speed, m/s.
    pub speed_mps: Vec<f32>,
    /// Commanded reference, m/s.
    pub ref_mps: Vec<f32>,
    /// Reference after traction control, m/s.
    pub ref_eff_mps: Vec<f32>,
    /// Current derivative, A/s.
    pub di_a_per_s: Vec<f32>,
    /// Speed derivative, m/s^2.
    pub dv_mps2: Vec<f32>,
    /// Acceleration filtered as the contact force, m/s^2.
    pub accel_mps2: Vec<f32>,
    /// Slip ratio the robot level estimates against its chassis model.
    pub slip_est: Vec<f32>,
    /// Normal load the robot level estimates, N.
    pub normal_est_n: Vec<f32>,
    /// The robot level's traction phase: 0 rolling, 1 suspect, 2 lost.
    pub traction_phase: Vec<u8>,
    /// Observer state.
    pub state: Vec<WheelState>,
    /// Friction index.
    pub tcs_index: Vec<f32>,
    /// Estimated friction coefficient.
    pub mu_est: Vec<f32>,
    /// Disturbance force of paper eq. 4, N.
    pub disturbance_n: Vec<f32>,
    /// Estimated contact force, N.
    pub contact_force_n: Vec<f32>,
    /// True contact force, N.
    pub true_force_n: Vec<f32>,
    /// True slip ratio.
    pub true_slip: Vec<f32>,
    /// True ground speed at the contact, m/s.
    pub ground_mps: Vec<f32>,
    /// True normal force, N.
    pub normal_n: Vec<f32>,
    /// True peak slip of the surface under the wheel (the true optimal slip).
    pub peak_slip: Vec<f32>,
    /// Estimated optimal slip, NaN without a ground speed.
    pub optimal_slip: Vec<f32>,
    /// Whether the wheel is on other ground than the field's (a patch or a line).
    pub on_patch: Vec<bool>,
}

/// The signals of a run, for plots and checks.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample period, s.
    pub dt_s: f32,
    /// Milliseconds of each sample.
    pub t_ms: Vec<u64>,
    /// Per wheel, in [`Side`] order.
    pub wheels: [WheelTrace; 2],
    /// Chassis forward speed, m/s.
    pub body_speed_mps: Vec<f32>,
    /// External force along the axis that the robot level estimates, N.
    pub external_force_n: Vec<f32>,
    /// External yaw moment that the robot level estimates, N m.
    pub external_moment_nm: Vec<f32>,
    /// The effective mass the robot level has learnt, over the described one.
    pub mass_scale: Vec<f32>,
    /// True field x of the driven axle's centre, m.
    pub x_m: Vec<f32>,
    /// True field y, m.
    pub y_m: Vec<f32>,
    /// True heading, rad.
    pub heading_rad: Vec<f32>,
    /// Whether the optimal-slip loop held the robot traction-limited.
    pub traction_limited: Vec<bool>,
    /// Arm angle command, rad.
    pub arm_angle_rad: Vec<f32>,
}

impl Trace {
    fn with_capacity(samples: usize, dt_s: f32) -> Self {
        let wheel = || WheelTrace {
            raw_current_a: Vec::with_capacity(samples),
            current_a: Vec::with_capacity(samples),
            speed_mps: Vec::with_capacity(samples),
            ref_mps: Vec::with_capacity(samples),
            ref_eff_mps: Vec::with_capacity(samples),
            di_a_per_s: Vec::with_capacity(samples),
            dv_mps2: Vec::with_capacity(samples),
            accel_mps2: Vec::with_capacity(samples),
            slip_est: Vec::with_capacity(samples),
            normal_est_n: Vec::with_capacity(samples),
            traction_phase: Vec::with_capacity(samples),
            state: Vec::with_capacity(samples),
            tcs_index: Vec::with_capacity(samples),
            mu_est: Vec::with_capacity(samples),
            disturbance_n: Vec::with_capacity(samples),
            contact_force_n: Vec::with_capacity(samples),
            true_force_n: Vec::with_capacity(samples),
            true_slip: Vec::with_capacity(samples),
            ground_mps: Vec::with_capacity(samples),
            normal_n: Vec::with_capacity(samples),
            peak_slip: Vec::with_capacity(samples),
            optimal_slip: Vec::with_capacity(samples),
            on_patch: Vec::with_capacity(samples),
        };
        Self {
            dt_s,
            t_ms: Vec::with_capacity(samples),
            wheels: [wheel(), wheel()],
            body_speed_mps: Vec::with_capacity(samples),
            external_force_n: Vec::with_capacity(samples),
            external_moment_nm: Vec::with_capacity(samples),
            mass_scale: Vec::with_capacity(samples),
            x_m: Vec::with_capacity(samples),
            y_m: Vec::with_capacity(samples),
            heading_rad: Vec::with_capacity(samples),
            traction_limited: Vec::with_capacity(samples),
            arm_angle_rad: Vec::with_capacity(samples),
        }
    }

    fn push(&mut self, step: &LoopTick, field: Surface) {
        self.t_ms.push(step.tick.t_ms);
        self.external_force_n.push(step.chassis.external_force_n);
        self.external_moment_nm
            .push(step.chassis.external_moment_nm);
        self.mass_scale.push(step.chassis.mass_scale);
        let chassis = &step.tick.truth.chassis;
        self.body_speed_mps.push(chassis.speed_mps as f32);
        self.x_m.push(chassis.x_m as f32);
        self.y_m.push(chassis.y_m as f32);
        self.heading_rad.push(chassis.heading_rad as f32);
        self.traction_limited.push(step.control.traction_limited);
        self.arm_angle_rad.push(step.control.arm_angle_rad);
        for side in Side::BOTH {
            let i = side.index();
            let out = &step.outputs[i];
            let contact = &step.tick.truth.contacts[i];
            let w = &mut self.wheels[i];
            w.raw_current_a.push(step.tick.nodes[i].current_a);
            w.current_a.push(out.current_a());
            w.speed_mps.push(out.speed_mps());
            w.ref_mps.push(out.ref_mps());
            w.ref_eff_mps.push(out.command.ref_eff_mps);
            w.di_a_per_s.push(out.di_a_per_s);
            w.dv_mps2.push(out.dv_mps2());
            w.accel_mps2.push(out.detector_input.accel_mps2);
            w.slip_est.push(step.slip_est[i]);
            w.traction_phase.push(step.traction_phase[i]);
            w.normal_est_n.push(step.chassis.normal_n[i]);
            w.state.push(out.observer().state);
            w.tcs_index.push(out.observer().tcs_index);
            w.mu_est.push(out.mu_est());
            w.disturbance_n.push(out.disturbance_n());
            w.contact_force_n.push(out.contact_force_n());
            w.true_force_n.push(contact.force_n as f32);
            w.true_slip.push(contact.slip_ratio as f32);
            w.ground_mps.push(contact.ground_mps as f32);
            w.normal_n.push(contact.normal_n as f32);
            w.peak_slip.push(contact.peak_slip as f32);
            w.optimal_slip.push(out.optimal_slip.unwrap_or(f32::NAN));
            w.on_patch.push(contact.surface != field);
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t_ms.len()
    }

    /// Whether the trace is empty.
    pub fn is_empty(&self) -> bool {
        self.t_ms.is_empty()
    }
}

/// Detected intervals from the nodes' start and end events. A blocking that
/// turns persistent (end local, start global in one sample) stays one interval.
#[derive(Debug, Clone, Default)]
struct DetectionLog {
    open: Vec<(EventKind, Option<Side>, u64)>,
    done: Vec<Interval>,
}

impl DetectionLog {
    fn record(&mut self, t_ms: u64, side: Option<Side>, event: &WheelEvent) {
        let key = |(k, s, _): &(EventKind, Option<Side>, u64)| *k == event.kind && *s == side;
        match event.phase {
            Phase::Start => {
                if let Some(reopened) = self
                    .done
                    .iter()
                    .rposition(|i| i.kind == event.kind && i.wheel == side && i.end_ms == t_ms)
                {
                    let interval = self.done.remove(reopened);
                    self.open.push((event.kind, side, interval.start_ms));
                } else if !self.open.iter().any(key) {
                    self.open.push((event.kind, side, t_ms));
                }
            }
            Phase::End => {
                if let Some(pos) = self.open.iter().position(key) {
                    let (kind, side, start_ms) = self.open.remove(pos);
                    self.done.push(Interval {
                        kind,
                        wheel: side,
                        start_ms,
                        end_ms: t_ms,
                    });
                }
            }
        }
    }

    fn finish(mut self, end_ms: u64) -> Vec<Interval> {
        for (kind, side, start_ms) in self.open.drain(..) {
            self.done.push(Interval {
                kind,
                wheel: side,
                start_ms,
                end_ms,
            });
        }
        self.done.sort_by_key(|i| (i.start_ms, i.kind.code()));
        self.done
    }
}

/// Baseline slip calls of one wheel as intervals.
#[derive(Debug, Clone)]
struct BaselineLog {
    side: Side,
    open: Option<u64>,
    done: Vec<Interval>,
}

impl BaselineLog {
    fn new(side: Side) -> Self {
        Self {
            side,
            open: None,
            done: Vec::new(),
        }
    }

    fn update(&mut self, t_ms: u64, slipping: bool) {
        match (self.open, slipping) {
            (None, true) => self.open = Some(t_ms),
            (Some(start), false) => {
                self.done.push(self.interval(start, t_ms));
                self.open = None;
            }
            _ => {}
        }
    }

    fn interval(&self, start_ms: u64, end_ms: u64) -> Interval {
        Interval {
            kind: EventKind::Slip,
            wheel: Some(self.side),
            start_ms,
            end_ms,
        }
    }

    fn finish(mut self, end_ms: u64) -> Vec<Interval> {
        if let Some(start) = self.open.take() {
            self.done.push(self.interval(start, end_ms));
        }
        self.done
    }
}

/// Runs `scenario` in closed loop to its end.
pub fn run_scenario(
    scenario: &Scenario,
    thresholds: &Thresholds,
    seed: u64,
) -> Result<Run, RunError> {
    Ok(ClosedLoop::new(scenario, thresholds, seed)?.run())
}
