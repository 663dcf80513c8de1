//! A real robot on a Linux CAN interface: the DATCOS nodes' frames come in
//! through `SocketCAN` without waiting, go through the main computer's code,
//! and the references and thresholds transfers go back out. Frames that are
//! not DATCOS's (29-bit, remote, error frames) and refused writes are
//! counted, and said once per kind of trouble.

use datcos_core::can::NodeId;
use datcos_core::thresholds::Thresholds;
use tracing::warn;

use crate::realtime::main_computer::MainComputer;
use crate::realtime::motion::BodyCommand;
use crate::realtime::rt_loop::Step;
use crate::realtime::tick::{LoopCommand, Tick};
use crate::sources::socketcan_io::SocketCanPort;

/// Frames read per millisecond at most: more than a 1 Mbit/s bus carries.
const MAX_FRAMES_PER_MS: usize = 16;

/// The robot on a CAN interface.
pub struct CanRobot {
    port: SocketCanPort,
    main: MainComputer,
    epoch_unix_us: i64,
    t_ms: u64,
    foreign_frames: u64,
    write_errors: u64,
    read_errors: u64,
    told_foreign: bool,
    told_write: bool,
    told_read: bool,
}

impl CanRobot {
    /// The robot on interface `name`, wheels (left, right) on `nodes`,
    /// `track_width_m` apart; its clock reads `epoch_unix_us` at the start,
    /// or when a paced loop starts it.
    pub fn open(
        name: &str,
        nodes: [NodeId; 2],
        track_width_m: f64,
        thresholds: &Thresholds,
        epoch_unix_us: i64,
    ) -> std::io::Result<Self> {
        Ok(Self {
            port: SocketCanPort::open(name, std::time::Duration::ZERO)?,
            main: MainComputer::new(nodes, track_width_m, thresholds),
            epoch_unix_us,
            t_ms: 0,
            foreign_frames: 0,
            write_errors: 0,
            read_errors: 0,
            told_foreign: false,
            told_write: false,
            told_read: false,
        })
    }
}

impl Step for CanRobot {
    type Output = Tick;
    type Command = LoopCommand;

    fn command(&mut self, command: LoopCommand) {
        self.main.command(command);
    }

    fn started(&mut self, first_step_unix_us: i64) {
        self.epoch_unix_us = first_step_unix_us - self.t_ms as i64 * 1000;
    }

    fn step(&mut self) -> Tick {
        let mut tick = Tick::new(self.t_ms, self.epoch_unix_us + self.t_ms as i64 * 1000);
        let port = &self.port;
        let mut write_errors = 0;
        let mut first_write_error = None;
        // With no teleop the robot stands: its game plan is not ours to make.
        self.main.drive(BodyCommand::default(), &mut |frame| {
            if let Err(e) = port.send(&frame) {
                write_errors += 1;
                first_write_error.get_or_insert(e);
            }
        });
        self.write_errors += write_errors;
        if let Some(e) = first_write_error
            && !self.told_write
        {
            warn!(
                "CAN {}: writes refused: {e}; counting them",
                self.port.name()
            );
            self.told_write = true;
        }
        for _ in 0..MAX_FRAMES_PER_MS {
            match self.port.recv() {
                Ok(Some(Ok(frame))) => self.main.receive(&frame, &mut tick),
                Ok(Some(Err(foreign))) => {
                    self.foreign_frames += 1;
                    if !self.told_foreign {
                        warn!("CAN {}: {foreign}; counting such frames", self.port.name());
                        self.told_foreign = true;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    self.read_errors += 1;
                    if !self.told_read {
                        warn!("CAN {}: read failed: {e}; counting", self.port.name());
                        self.told_read = true;
                    }
                    break;
                }
            }
        }
        self.main.finish(&mut tick);
        tick.link.bad_frames += self.foreign_frames + self.read_errors + self.write_errors;
        self.t_ms += 1;
        tick
    }
}
