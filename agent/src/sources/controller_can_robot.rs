//! A real robot whose wheels are VESCs or `ODrive`s on a Linux CAN
//! interface (`--source vesc:can0`, `--source odrive:can0`).
//!
//! A reader thread blocks on the interface and stamps each frame with the
//! time it woke for it, on the same monotonic clock the 1 kHz loop closes
//! its milliseconds on; the loop drains what arrived without waiting, runs
//! the pipelines on it ([`ControllerComputer`]) and writes each command back
//! through a socket of its own. So the sample period follows the frames'
//! receipt, not the loop's millisecond. Refused frames, read and write
//! errors are counted and said once per kind of trouble.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use datcos_core::can::RawFrame;
use tracing::warn;

use crate::realtime::controller_computer::ControllerComputer;
use crate::realtime::motion::BodyCommand;
use crate::realtime::rt_loop::Step;
use crate::realtime::tick::{LoopCommand, Tick};
use crate::sources::socketcan_io::{ForeignFrame, SocketCanPort};

/// Frames the reader may hold for the loop: 50 ms of two controllers at
/// 1 kHz with their commands looped back.
const READ_QUEUE: usize = 256;
/// How often the reader looks up from a quiet bus to see if it should stop.
const READ_TIMEOUT: Duration = Duration::from_millis(50);
/// How long the reader waits after a failed read before the next.
const READ_RETRY: Duration = Duration::from_millis(10);

/// What the reader hands the loop.
enum Read {
    Frame(i64, RawFrame),
    Foreign(ForeignFrame),
    Failed(std::io::Error),
}

/// The reader thread of one interface.
struct StampedReader {
    frames: Receiver<Read>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    dropped: Arc<std::sync::atomic::AtomicU64>,
}

impl StampedReader {
    fn start(name: &str, origin: Instant) -> std::io::Result<Self> {
        let port = SocketCanPort::open(name, READ_TIMEOUT)?;
        let (tx, frames) = sync_channel(READ_QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let dropped = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let (stop_seen, dropped_count) = (stop.clone(), dropped.clone());
        let thread = std::thread::Builder::new()
            .name(format!("datcos-can-{name}"))
            .spawn(move || {
                while !stop_seen.load(Ordering::Relaxed) {
                    let read = match port.recv_raw() {
                        Ok(None) => continue,
                        Ok(Some(Ok(frame))) => {
                            let t_us = origin.elapsed().as_micros() as i64;
                            Read::Frame(t_us, frame)
                        }
                        Ok(Some(Err(foreign))) => Read::Foreign(foreign),
                        Err(e) => {
                            // An interface that is down fails at once: do not spin on it.
                            std::thread::sleep(READ_RETRY);
                            Read::Failed(e)
                        }
                    };
                    match tx.try_send(read) {
                        Ok(()) => {}
                        Err(TrySendError::Full(_)) => {
                            dropped_count.fetch_add(1, Ordering::Relaxed);
                        }
                        Err(TrySendError::Disconnected(_)) => break,
                    }
                }
            })?;
        Ok(Self {
            frames,
            stop,
            thread: Some(thread),
            dropped,
        })
    }
}

impl Drop for StampedReader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Problems said once each.
#[derive(Debug, Default)]
struct Told {
    foreign: bool,
    refused: bool,
    read: bool,
    write: bool,
}

/// The robot on motor controllers on a CAN interface.
pub struct ControllerCanRobot {
    name: String,
    reader: StampedReader,
    writer: SocketCanPort,
    origin: Instant,
    main: ControllerComputer,
    epoch_unix_us: i64,
    t_ms: u64,
    troubles: u64,
    told: Told,
}

impl ControllerCanRobot {
    /// The robot on interface `name` read by `main`; its clock reads
    /// `epoch_unix_us` at the start, or when a paced loop starts it.
    pub fn open(name: &str, main: ControllerComputer, epoch_unix_us: i64) -> std::io::Result<Self> {
        let origin = Instant::now();
        Ok(Self {
            name: name.to_owned(),
            reader: StampedReader::start(name, origin)?,
            writer: SocketCanPort::open(name, Duration::ZERO)?,
            origin,
            main,
            epoch_unix_us,
            t_ms: 0,
            troubles: 0,
            told: Told::default(),
        })
    }

    fn send(&mut self, command: &RawFrame) {
        if let Err(e) = self.writer.send_raw(command) {
            self.troubles += 1;
            if !self.told.write {
                warn!("CAN {}: writes refused: {e}; counting them", self.name);
                self.told.write = true;
            }
        }
    }
}

impl Step for ControllerCanRobot {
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
        // With no teleop the robot stands: its game plan is not ours to make.
        self.main.drive(BodyCommand::default());
        while let Ok(read) = self.reader.frames.try_recv() {
            match read {
                Read::Frame(t_us, frame) => {
                    if let Some(command) = self.main.receive(&frame, t_us, &mut tick) {
                        self.send(&command);
                    }
                }
                Read::Foreign(foreign) => {
                    self.troubles += 1;
                    if !self.told.foreign {
                        warn!("CAN {}: {foreign}; counting such frames", self.name);
                        self.told.foreign = true;
                    }
                }
                Read::Failed(e) => {
                    self.troubles += 1;
                    if !self.told.read {
                        warn!("CAN {}: read failed: {e}; counting", self.name);
                        self.told.read = true;
                    }
                }
            }
        }
        if let Some(refusal) = self.main.take_refusal()
            && !self.told.refused
        {
            warn!("CAN {}: {refusal}; counting such frames", self.name);
            self.told.refused = true;
        }
        let now_us = self.origin.elapsed().as_micros() as i64;
        self.main.finish(now_us, &mut tick);
        tick.link.bad_frames += self.troubles;
        tick.link.lost_state_frames += self.reader.dropped.load(Ordering::Relaxed);
        self.t_ms += 1;
        tick
    }
}
