//! A simulated robot whose wheels are driven by VESCs or `ODrive`s: the
//! plant and its sensors stand in for the motors, the controllers' firmware
//! (`datcos_sim::controllers`) sends its status frames over a simulated
//! bus, and the main computer runs the pipelines on them
//! ([`ControllerComputer`]) exactly as on a real robot's `SocketCAN`
//! interface. The scenario repeats with a new seed when it ends (or a
//! playlist goes on to its next); the controllers start afresh with it, the
//! main computer goes on.

use datcos_core::thresholds::Thresholds;
use datcos_sim::controller_rig::{ControllerOptions, ControllerRig};
use datcos_sim::playlist::Playlist;
use datcos_sim::scenario::Scenario;
use datcos_sim::simulation::Simulation;

use crate::realtime::controller_computer::{ControllerComputer, DEFAULT_SILENCE_MS};
use crate::realtime::motion::BodyCommand;
use crate::realtime::rt_loop::Step;
use crate::realtime::tick::{LoopCommand, Tick, TrackerPose};
use crate::sources::sim_robot::SimRobotError;

/// The simulated robot on motor controllers.
pub struct SimControllerRobot {
    playlist: Playlist,
    options: ControllerOptions,
    sim: Simulation,
    rig: ControllerRig,
    main: ControllerComputer,
    bus_bits_before: u64,
    epoch_unix_us: i64,
    t_ms: u64,
}

impl SimControllerRobot {
    /// Builds the robot for `scenario` on the controllers of `options`,
    /// first run with `seed`; its clock reads `epoch_unix_us` at the
    /// start, or when a paced loop starts it.
    pub fn new(
        scenario: &Scenario,
        options: ControllerOptions,
        thresholds: &Thresholds,
        seed: u64,
        epoch_unix_us: i64,
    ) -> Result<Self, SimRobotError> {
        Self::playing(
            Playlist::repeat(scenario, seed),
            options,
            thresholds,
            epoch_unix_us,
        )
    }

    /// Builds the robot that plays `playlist`, as [`Self::new`] otherwise.
    pub fn playing(
        playlist: Playlist,
        options: ControllerOptions,
        thresholds: &Thresholds,
        epoch_unix_us: i64,
    ) -> Result<Self, SimRobotError> {
        let scenario = playlist.current();
        let sim = Simulation::new(scenario, playlist.seed())?;
        let setup = options.setup(&sim);
        let main = ControllerComputer::new(
            setup,
            &sim.node_config(),
            scenario.robot.robot_config(),
            sim.params().chassis.track_width_m,
            thresholds,
            (options.status_rate_hz as f32, DEFAULT_SILENCE_MS),
        )?;
        Ok(Self {
            rig: ControllerRig::new(&setup, &sim, options.status_rate_hz),
            playlist,
            options,
            sim,
            main,
            bus_bits_before: 0,
            epoch_unix_us,
            t_ms: 0,
        })
    }

    /// The simulation in progress.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    fn restart(&mut self) -> Result<(), SimRobotError> {
        self.playlist.advance();
        let sim = Simulation::new(self.playlist.current(), self.playlist.seed())?;
        self.bus_bits_before += self.rig.bus_bits();
        self.rig = ControllerRig::new(&self.options.setup(&sim), &sim, self.options.status_rate_hz);
        self.sim = sim;
        Ok(())
    }

    /// One millisecond: motion control, the controllers and the bus, the
    /// main computer's pipelines.
    pub fn tick(&mut self) -> Tick {
        if self.sim.is_finished() {
            // The scenario built once, so it builds again; if not, the
            // finished run holds its last state.
            let _ = self.restart();
        }
        let now_us = self.t_ms * 1000;
        let mut tick = Tick::new(self.t_ms, self.epoch_unix_us + now_us as i64);
        let t_s = self.sim.t_ms() as f64 / 1000.0;
        let [left, right] = self.playlist.current().references(t_s);
        let track = self.sim.params().chassis.track_width_m;
        self.main.drive(BodyCommand {
            speed_mps: 0.5 * (left + right),
            yaw_rate_rad_s: (right - left) / track,
        });
        let step = self.sim.step();
        self.main
            .set_ground_speeds(step.nodes.each_ref().map(|r| r.ground_speed_mps));
        let main = &mut self.main;
        self.rig
            .step(&mut self.sim, &step.nodes, now_us, &mut |t_us, frame| {
                main.receive(frame, t_us as i64, &mut tick)
            });
        self.main.finish(now_us as i64 + 999, &mut tick);
        tick.bus_bits = self.bus_bits_before + self.rig.bus_bits();
        tick.seed = Some(self.playlist.seed());
        tick.pose = step.pose.map(|p| TrackerPose {
            x_m: p.x_m,
            y_m: p.y_m,
            heading_rad: p.heading_rad,
        });
        self.t_ms += 1;
        tick
    }
}

impl Step for SimControllerRobot {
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
    use datcos_core::can::bus_load::MotorController;
    use datcos_core::events::{EventKind, Phase};
    use datcos_sim::scenario::builtin;

    #[test]
    fn a_vesc_robot_brakes_and_its_events_come_from_the_main_computer() {
        let scenario = builtin("braking").unwrap();
        let options = ControllerOptions::new(MotorController::Vesc, 1000.0);
        let mut robot =
            SimControllerRobot::new(&scenario, options, &Thresholds::default(), 1, 0).unwrap();
        let mut braking_starts = 0;
        let mut rows = 0;
        let mut last = None;
        for _ in 0..2500 {
            let tick = robot.tick();
            braking_starts += tick
                .events()
                .filter(|(_, e)| e.kind == EventKind::BrakingSlip && e.phase == Phase::Start)
                .count();
            rows += tick.rows.iter().flatten().count();
            last = Some(tick);
        }
        let last = last.unwrap();
        assert!(braking_starts >= 1, "the stop slides the wheels");
        // A row per status frame of each wheel.
        assert!((4990..=5000).contains(&rows), "{rows} rows");
        assert_eq!(last.row_period_us, 1000);
        assert_eq!(last.link.bad_frames, 0);
        assert_eq!(last.link.lost_state_frames, 0);
        assert_eq!(last.silent_wheels, [false; 2]);
        assert_eq!(last.wheel_controller, Some(MotorController::Vesc));
        let speed = robot.simulation().plant().chassis().speed_mps;
        assert!(speed.abs() < 0.05, "still moving at {speed} m/s");
        // 2 x 1000 STATUS (8 bytes) and SET_CURRENT (4 bytes) a second:
        // some 57 % of the bus at worst-case stuffing.
        let load = last.bus_bits as f64 / 2.5 / 1e6;
        assert!((0.5..0.6).contains(&load), "bus load {load}");
    }

    #[test]
    fn the_next_scenario_starts_its_controllers_afresh_without_flooding_the_bus() {
        let mut first = builtin("braking").unwrap();
        first.duration_s = 1.0;
        let playlist = Playlist::new(vec![first.clone(), first], 1).unwrap();
        for controller in [MotorController::Vesc, MotorController::Odrive] {
            let options = ControllerOptions::new(controller, 1000.0);
            let mut robot =
                SimControllerRobot::playing(playlist.clone(), options, &Thresholds::default(), 0)
                    .unwrap();
            let ticks: Vec<Tick> = (0..3000).map(|_| robot.tick()).collect();
            // The bus carries the same traffic in each second, the plays
            // after the first too, and no wheel ever falls silent.
            let per_second: Vec<u64> = [999, 1999, 2999]
                .iter()
                .map(|&ms| {
                    ticks[ms].bus_bits
                        - if ms < 1000 {
                            0
                        } else {
                            ticks[ms - 1000].bus_bits
                        }
                })
                .collect();
            let spread = per_second.iter().max().unwrap() - per_second.iter().min().unwrap();
            assert!(
                spread * 20 < per_second[0],
                "{controller:?}: bits a second {per_second:?}"
            );
            assert!(
                ticks.iter().all(|t| t.silent_wheels == [false; 2]),
                "{controller:?}"
            );
            assert_eq!(ticks.iter().filter_map(|t| t.seed).max(), Some(3));
        }
    }

    #[test]
    fn an_odrive_robot_at_200_hz_reports_its_slower_rows() {
        let scenario = builtin("acceleration").unwrap();
        let options = ControllerOptions::new(MotorController::Odrive, 200.0);
        let mut robot =
            SimControllerRobot::new(&scenario, options, &Thresholds::default(), 1, 0).unwrap();
        let ticks: Vec<Tick> = (0..1000).map(|_| robot.tick()).collect();
        let rows: usize = ticks.iter().map(|t| t.rows.iter().flatten().count()).sum();
        assert!((398..=400).contains(&rows), "{rows} rows");
        let last = ticks.iter().rev().find(|t| t.rows[0].is_some()).unwrap();
        assert_eq!(last.row_period_us, 5000);
        assert_eq!(last.link.bad_frames, 0);
        assert!(robot.simulation().plant().chassis().speed_mps > 0.3);
    }
}
