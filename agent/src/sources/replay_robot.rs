//! A robot replayed from a candump log: the logged frames go through the
//! main computer's code millisecond by millisecond on the log's own clock,
//! and the run ends with the log. A log of DATCOS nodes goes through
//! [`MainComputer`]; nothing can reach the recorded nodes, so a thresholds
//! set applies to the agent's reporting alone. A log of VESCs or `ODrive`s
//! goes through [`ControllerComputer`], each frame taken as received at its
//! logged time: the pipelines run here, so a thresholds set applies to
//! them, and the commands they answer with go nowhere.

use std::io::BufRead;

use datcos_core::can::NodeId;
use tracing::warn;

use crate::realtime::controller_computer::ControllerComputer;
use crate::realtime::main_computer::MainComputer;
use crate::realtime::motion::BodyCommand;
use crate::realtime::rt_loop::Step;
use crate::realtime::tick::{ApplyOutcome, LoopCommand, Tick};
use crate::sources::replay::{Pace, Replay, Replayed};

/// Refused frames said with their reason; more are only counted.
const TOLD_REFUSALS: usize = 8;

/// Track width assumed for a replayed robot's odometry, m.
pub const REPLAY_TRACK_WIDTH_M: f64 = 0.4;

/// The main computer a log is read by.
#[allow(clippy::large_enum_variant)]
enum ReplayMain {
    /// DATCOS nodes' frames.
    Datcos(MainComputer),
    /// Motor controllers' frames.
    Controllers(Box<ControllerComputer>),
}

/// The replayed robot.
pub struct ReplayRobot<R: BufRead> {
    replay: Replay<R>,
    next: Option<Replayed>,
    main: ReplayMain,
    foreign_frames: u64,
    told_refusals: usize,
    t_ms: u64,
    first_unix_us: Option<i64>,
    applied: Option<ApplyOutcome>,
    bad_lines_told: u64,
    ended: bool,
}

impl<R: BufRead> ReplayRobot<R> {
    /// The robot of `log`, whose wheels (left, right) are `nodes`.
    pub fn new(
        log: R,
        nodes: [NodeId; 2],
        thresholds: &datcos_core::thresholds::Thresholds,
    ) -> Self {
        let main = MainComputer::new(nodes, REPLAY_TRACK_WIDTH_M, thresholds);
        Self::reading(log, ReplayMain::Datcos(main))
    }

    /// The robot of `log`, a bus of motor controllers read by `computer`.
    pub fn with_controllers(log: R, computer: ControllerComputer) -> Self {
        Self::reading(log, ReplayMain::Controllers(Box::new(computer)))
    }

    fn reading(log: R, main: ReplayMain) -> Self {
        Self {
            // The loop keeps the pace; the replay only hands frames out.
            replay: Replay::new(log, Pace::Fastest),
            next: None,
            main,
            foreign_frames: 0,
            told_refusals: 0,
            t_ms: 0,
            first_unix_us: None,
            applied: None,
            bad_lines_told: 0,
            ended: false,
        }
    }

    /// Says which lines were damaged, once each (the first few with their
    /// reason, the rest counted).
    fn tell_bad_lines(&mut self) {
        let count = self.replay.bad_line_count();
        if count == self.bad_lines_told {
            return;
        }
        let kept = self.replay.bad_lines();
        for error in kept.iter().skip(self.bad_lines_told as usize) {
            warn!("candump line {}: {}; skipped", error.line, error.reason);
        }
        if count > kept.len() as u64 {
            warn!("{count} damaged candump lines skipped so far");
        }
        self.bad_lines_told = count;
    }
}

impl<R: BufRead> Step for ReplayRobot<R> {
    type Output = Tick;
    type Command = LoopCommand;

    fn command(&mut self, command: LoopCommand) {
        match (&mut self.main, command) {
            (ReplayMain::Datcos(main), LoopCommand::ApplyThresholds(set)) => {
                main.assume_running(&set);
                self.applied = Some(ApplyOutcome::Applied {
                    version: set.version,
                });
            }
            (ReplayMain::Controllers(main), command) => main.command(command),
            (ReplayMain::Datcos(_), LoopCommand::Teleop { .. }) => {}
        }
    }

    fn step(&mut self) -> Tick {
        let end_us = (self.t_ms as i64 + 1) * 1000;
        if self.next.is_none() {
            self.next = self.replay.next();
        }
        let first = self
            .first_unix_us
            .or_else(|| self.next.as_ref().map(|r| r.record.t_unix_us));
        self.first_unix_us = first;
        let mut tick = Tick::new(self.t_ms, first.unwrap_or(0) + self.t_ms as i64 * 1000);
        // What the logged main computer sent is in the log; ours goes nowhere.
        match &mut self.main {
            ReplayMain::Datcos(main) => main.drive(BodyCommand::default(), &mut |_| {}),
            ReplayMain::Controllers(main) => main.drive(BodyCommand::default()),
        }
        while let Some(next) = self.next.take_if(|r| r.offset_us < end_us) {
            let record = &next.record;
            match &mut self.main {
                ReplayMain::Datcos(main) => match record.frame.datcos() {
                    Some(frame) => main.receive(&frame, &mut tick),
                    None => self.foreign_frames += 1,
                },
                ReplayMain::Controllers(main) => {
                    main.receive(&record.frame, record.t_unix_us, &mut tick);
                }
            }
            self.next = self.replay.next();
        }
        self.ended = self.next.is_none();
        match &mut self.main {
            ReplayMain::Datcos(main) => {
                main.finish(&mut tick);
                tick.link.bad_frames += self.foreign_frames;
            }
            ReplayMain::Controllers(main) => {
                let now_us = first.unwrap_or(0) + end_us;
                main.finish(now_us, &mut tick);
                if let Some(refusal) = main.take_refusal()
                    && self.told_refusals < TOLD_REFUSALS
                {
                    warn!("candump: {refusal}; counting such frames");
                    self.told_refusals += 1;
                }
            }
        }
        if let Some(applied) = self.applied.take() {
            tick.applied = Some(applied);
        }
        self.tell_bad_lines();
        self.t_ms += 1;
        tick
    }

    fn finished(&self) -> bool {
        self.ended
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::realtime::controller_computer::DEFAULT_SILENCE_MS;
    use datcos_core::can::bus_load::MotorController;
    use datcos_core::can::controllers::ControllerSetup;
    use datcos_core::config::{RobotConfig, WheelConfig};
    use datcos_core::events::{EventKind, Phase};
    use datcos_core::thresholds::Thresholds;

    fn nodes() -> [NodeId; 2] {
        [NodeId::new(1).unwrap(), NodeId::new(2).unwrap()]
    }

    fn fixture() -> std::io::BufReader<std::fs::File> {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/braking.candump");
        std::io::BufReader::new(std::fs::File::open(path).unwrap())
    }

    #[test]
    fn the_fixture_replays_on_its_own_clock_to_its_end() {
        let mut robot = ReplayRobot::new(fixture(), nodes(), &Thresholds::default());
        let mut rows = [0; 2];
        let mut braking = 0;
        let mut ticks = Vec::new();
        while !robot.finished() {
            let tick = robot.step();
            for (i, row) in tick.rows.iter().enumerate() {
                rows[i] += usize::from(row.is_some());
            }
            braking += tick
                .events()
                .filter(|(_, e)| e.kind == EventKind::BrakingSlip && e.phase == Phase::Start)
                .count();
            ticks.push(tick);
        }
        assert_eq!(rows, [500, 500]);
        assert!(braking >= 2);
        // 2.5 s of log, on the log's clock: 2026-01-01T00:00:00Z onwards.
        assert!((2495..=2501).contains(&ticks.len()), "{}", ticks.len());
        assert!(ticks[0].t_unix_us >= 1_767_225_600_000_000);
        let last = ticks.last().unwrap();
        assert_eq!(last.t_unix_us - ticks[0].t_unix_us, last.t_ms as i64 * 1000);
        assert_eq!(last.row_period_us, 5000);
        assert_eq!(last.link.bad_frames, 0);
    }

    fn controller_fixture(controller: MotorController) -> String {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!(
            "../tests/data/braking-{}.candump",
            controller.name()
        ));
        std::fs::read_to_string(path).unwrap()
    }

    fn controller_computer(controller: MotorController) -> ControllerComputer {
        let setup = ControllerSetup::for_wheel(controller, [1, 2], 7.0, &WheelConfig::default());
        ControllerComputer::new(
            setup,
            &WheelConfig::default(),
            RobotConfig::default(),
            REPLAY_TRACK_WIDTH_M,
            &Thresholds::default(),
            (500.0, DEFAULT_SILENCE_MS),
        )
        .unwrap()
    }

    /// Replays `log` to its end: the ticks.
    fn replay(log: &str, controller: MotorController) -> Vec<Tick> {
        let mut robot =
            ReplayRobot::with_controllers(log.as_bytes(), controller_computer(controller));
        let mut ticks = Vec::new();
        while !robot.finished() {
            ticks.push(robot.step());
        }
        ticks
    }

    #[test]
    fn controller_logs_run_the_pipelines_here() {
        for controller in MotorController::ALL {
            let ticks = replay(&controller_fixture(controller), controller);
            let rows: usize = ticks.iter().map(|t| t.rows.iter().flatten().count()).sum();
            let braking = ticks
                .iter()
                .flat_map(Tick::events)
                .filter(|(_, e)| e.kind == EventKind::BrakingSlip && e.phase == Phase::Start)
                .count();
            let last = ticks.last().unwrap();
            let name = controller.name();
            assert!((2500..=2502).contains(&rows), "{name}: {rows} rows");
            assert!(braking >= 1, "{name}: the stop slides the wheels");
            assert_eq!(last.link.bad_frames, 0, "{name}");
            assert_eq!(last.link.lost_state_frames, 0, "{name}");
            assert_eq!(last.silent_wheels, [false; 2], "{name}");
            assert_eq!(last.wheel_controller, Some(controller));
        }
    }

    #[test]
    fn a_controller_gone_from_the_log_is_silent_and_damage_is_counted() {
        // The right VESC's frames stop after 1 s; one frame is cut short.
        let log: String = controller_fixture(MotorController::Vesc)
            .lines()
            .filter(|line| {
                let t: f64 = line[1..18].parse().unwrap();
                !(line.contains(" 00000902#") && t > 1_767_225_601.0)
            })
            .enumerate()
            .map(|(i, line)| {
                if i == 10 {
                    "(1767225600.005000) can0 00000901#0000".to_owned()
                } else {
                    line.to_owned()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let ticks = replay(&log, MotorController::Vesc);
        let silent_from = ticks.iter().position(|t| t.silent_wheels == [false, true]);
        // Silent 100 ms after the last frame at about 1 s.
        assert!(
            silent_from.is_some_and(|ms| (1095..=1102).contains(&ms)),
            "{silent_from:?}"
        );
        let last = ticks.last().unwrap();
        assert_eq!(last.silent_wheels, [false, true]);
        assert_eq!(last.link.bad_frames, 1);
        assert!(last.rows[1].is_none());
    }

    #[test]
    fn damaged_lines_are_skipped_and_the_rest_replays() {
        let log = "(10.000000) can0 041#0000000004000000\nnot a frame\n(10.005000) can0 041#0000000004000100\n";
        let mut robot = ReplayRobot::new(log.as_bytes(), nodes(), &Thresholds::default());
        let mut rows = 0;
        while !robot.finished() {
            rows += robot.step().rows.iter().flatten().count();
        }
        assert_eq!(rows, 2);
        assert_eq!(robot.replay.bad_line_count(), 1);
        assert_eq!(robot.bad_lines_told, 1);
    }

    #[test]
    fn thresholds_apply_to_the_reporting_at_once() {
        let mut robot = ReplayRobot::new(fixture(), nodes(), &Thresholds::default());
        let set = Thresholds {
            version: 4,
            ..Thresholds::default()
        };
        robot.command(LoopCommand::ApplyThresholds(set));
        let tick = robot.step();
        assert_eq!(tick.applied, Some(ApplyOutcome::Applied { version: 4 }));
        assert_eq!(tick.thresholds_version, 4);
    }
}
