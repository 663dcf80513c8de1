//! A simulated robot whose wheels are driven by VESCs or `ODrive`s: the two
//! controllers' firmware ([`crate::controllers`]) on a simulated 1 Mbit/s
//! bus ([`ControllerRig`]), and with the main computer's pipelines
//! ([`ControllerWheels`]) on the other side ([`ControllerDrive`]), which
//! take the status frames as they complete on the wire and send each
//! wheel's current command back over the same bus.

use datcos_core::can::RawFrame;
use datcos_core::can::bus_load::MotorController;
use datcos_core::can::controllers::{ControllerCounters, ControllerSetup, ControllerWheels, Heard};
use datcos_core::config::RobotConfig;
use datcos_core::events::robot::RobotEvents;
use datcos_core::pipeline::{PipelineError, WheelOutput, WheelPipeline, WheelSample};
use datcos_core::thresholds::Thresholds;

use crate::can_bus::{Delivered, SimBus};
use crate::controllers::ControllerFirmware;
use crate::sensors::NodeReading;
use crate::simulation::Simulation;
use crate::world::Side;

/// Pole pairs of the simulated motors when none are given (a typical
/// outrunner; only the ERPM scale depends on it).
pub const DEFAULT_POLE_PAIRS: f32 = 7.0;
/// Controller ids of the left and right wheels when none are given.
pub const DEFAULT_CONTROLLER_IDS: [u8; 2] = [1, 2];

/// Which controllers drive the simulated wheels, and how they are set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerOptions {
    /// VESC or `ODrive`.
    pub controller: MotorController,
    /// Status frames per second each controller sends.
    pub status_rate_hz: f64,
    /// Motor pole pairs.
    pub pole_pairs: f32,
    /// CAN ids of the left and right controllers.
    pub ids: [u8; 2],
}

impl ControllerOptions {
    /// `controller` at `status_rate_hz`, with the default motor and ids.
    pub fn new(controller: MotorController, status_rate_hz: f64) -> Self {
        Self {
            controller,
            status_rate_hz,
            pole_pairs: DEFAULT_POLE_PAIRS,
            ids: DEFAULT_CONTROLLER_IDS,
        }
    }

    /// The setup the main computer needs for the simulated robot `sim`.
    pub fn setup(&self, sim: &Simulation) -> ControllerSetup {
        ControllerSetup::for_wheel(
            self.controller,
            self.ids,
            self.pole_pairs,
            &sim.node_config(),
        )
    }
}

/// The controllers and their bus, with a main computer on the other side.
#[derive(Debug, Clone)]
pub struct ControllerRig {
    firmware: [ControllerFirmware; 2],
    bus: SimBus<RawFrame>,
    delivered: Vec<Delivered<RawFrame>>,
}

impl ControllerRig {
    /// The controllers of `setup` for the robot `sim`, sending status
    /// `status_rate_hz` times a second.
    pub fn new(setup: &ControllerSetup, sim: &Simulation, status_rate_hz: f64) -> Self {
        let wheel = sim.node_config();
        Self {
            firmware: [0, 1].map(|w| ControllerFirmware::new(setup, w, &wheel, status_rate_hz)),
            bus: SimBus::new(),
            delivered: Vec::with_capacity(16),
        }
    }

    /// Bits put on the bus so far.
    pub fn bus_bits(&self) -> u64 {
        self.bus.bits_sent()
    }

    /// One millisecond at `now_us`: the controllers read their motors and
    /// drive them, and every frame that completes on the wire goes, with its
    /// time, to the controllers and to `main`, whose answer (a command)
    /// goes onto the bus at once and may complete within the millisecond.
    pub fn step(
        &mut self,
        sim: &mut Simulation,
        readings: &[NodeReading; 2],
        now_us: u64,
        main: &mut impl FnMut(u64, &RawFrame) -> Option<RawFrame>,
    ) {
        let bus = &mut self.bus;
        for side in Side::BOTH {
            let i = side.index();
            let voltage = self.firmware[i].step(&readings[i], now_us, &mut |t, f| bus.send(t, f));
            sim.set_voltage(side, voltage);
        }
        loop {
            self.delivered.clear();
            self.bus.deliver_until(now_us + 1000, &mut self.delivered);
            if self.delivered.is_empty() {
                return;
            }
            for d in &self.delivered {
                for firmware in &mut self.firmware {
                    firmware.receive(&d.frame, d.t_us);
                }
                if let Some(answer) = main(d.t_us, &d.frame) {
                    self.bus.send(d.t_us, answer);
                }
            }
        }
    }
}

/// What the main computer's pipelines produced in one millisecond.
#[derive(Debug, Clone, Copy)]
pub struct WheelsStep {
    /// Each wheel's latest pipeline output (held between status samples).
    pub outputs: [WheelOutput; 2],
    /// Robot-level events of the pairs completed this millisecond.
    pub robot_events: RobotEvents,
}

/// A rig with the main computer's pipelines on the other side: what the
/// closed loop of the evaluation runs.
#[derive(Debug, Clone)]
pub struct ControllerDrive {
    rig: ControllerRig,
    main: ControllerWheels,
    held: [WheelOutput; 2],
    refused: u64,
}

impl ControllerDrive {
    /// The drive of `options` for the robot `sim`, its pipelines on
    /// `thresholds`.
    pub fn new(
        options: &ControllerOptions,
        sim: &Simulation,
        robot: RobotConfig,
        thresholds: &Thresholds,
    ) -> Result<Self, PipelineError> {
        let setup = options.setup(sim);
        let wheel = sim.node_config();
        let main = ControllerWheels::new(
            setup,
            &wheel,
            robot,
            thresholds,
            options.status_rate_hz as f32,
        )?;
        // Until the first status the main computer holds a wheel at rest.
        let rest = WheelPipeline::new(&wheel, thresholds)?.step(
            &WheelSample {
                current_a: 0.0,
                encoder_ticks: 0,
                ref_mps: 0.0,
                ground_speed_mps: None,
            },
            wheel.sample_period_s(),
        );
        Ok(Self {
            rig: ControllerRig::new(&setup, sim, options.status_rate_hz),
            main,
            held: [rest; 2],
            refused: 0,
        })
    }

    /// The main computer's pipelines.
    pub fn main(&self) -> &ControllerWheels {
        &self.main
    }

    /// Frames the main computer counted.
    pub fn counters(&self) -> ControllerCounters {
        self.main.counters()
    }

    /// One millisecond at `now_us` with the wheels to follow `refs_mps`.
    pub fn step(
        &mut self,
        sim: &mut Simulation,
        readings: &[NodeReading; 2],
        refs_mps: [f32; 2],
        now_us: u64,
    ) -> WheelsStep {
        self.main.set_references(refs_mps);
        // The main computer reads the free wheel, where the robot has one.
        self.main
            .set_ground_speeds(readings.each_ref().map(|r| r.ground_speed_mps));
        let mut robot_events = RobotEvents::default();
        let (main, held, refused) = (&mut self.main, &mut self.held, &mut self.refused);
        self.rig
            .step(
                sim,
                readings,
                now_us,
                &mut |t_us, frame| match main.receive(frame, t_us as i64) {
                    Ok(Heard::Sample {
                        wheel,
                        output,
                        command,
                        robot_events: events,
                    }) => {
                        held[wheel] = output;
                        for event in events.iter().flat_map(RobotEvents::iter) {
                            robot_events.push(*event);
                        }
                        Some(command)
                    }
                    Ok(Heard::Other) => None,
                    Err(_) => {
                        *refused += 1;
                        None
                    }
                },
            );
        WheelsStep {
            outputs: self.held,
            robot_events,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin;

    #[test]
    fn a_vesc_robot_follows_its_references_over_the_bus() {
        let scenario = builtin("acceleration").unwrap();
        let mut sim = Simulation::new(&scenario, 1).unwrap();
        let options = ControllerOptions::new(MotorController::Vesc, 500.0);
        let thresholds = scenario.thresholds().unwrap();
        let mut drive =
            ControllerDrive::new(&options, &sim, scenario.robot.robot_config(), &thresholds)
                .unwrap();
        let mut last = None;
        for k in 0..1500_u64 {
            let tick = sim.step();
            let s = drive.step(&mut sim, &tick.nodes, tick.references_mps, k * 1000);
            last = Some((s, tick.references_mps));
        }
        let (s, refs) = last.unwrap();
        let frames = drive.counters().frames;
        // 500 status frames and 500 commands a second to and from each
        // controller, over 1.5 s.
        assert!((2990..=3000).contains(&frames), "{frames} frames");
        assert_eq!(drive.refused, 0);
        let counters = drive.counters();
        assert_eq!(counters.missed_samples, 0);
        for (output, reference) in s.outputs.iter().zip(refs) {
            assert!(
                (output.speed_mps() - reference).abs() < 0.15,
                "{} m/s for {reference} m/s",
                output.speed_mps()
            );
        }
        let chassis = sim.plant().chassis().speed_mps;
        assert!(chassis > 0.5, "the robot moves: {chassis} m/s");
    }
}
