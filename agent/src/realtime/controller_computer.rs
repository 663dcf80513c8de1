//! The robot's main computer when VESCs or `ODrive`s drive the wheels: the
//! per-wheel pipelines run here on the controllers' status frames
//! ([`ControllerWheels`]), beside the same motion control, teleop and
//! reactions as with DATCOS nodes. Whatever the source (a `SocketCAN`
//! interface, a candump log, the simulated controllers), frames come in
//! with the time they were received.
//!
//! A controller that sends nothing for the silence timeout is **silent**:
//! its wheel is no longer commanded (its own firmware's timeout then
//! releases the motor: a VESC's `timeout_msec`), the other wheel's
//! reference goes to zero so the robot stands rather than turns on one
//! wheel, and the tick says so (the coach sees a `node` alert). Its next
//! frame starts its stream afresh. A thresholds set applies to both
//! pipelines at once, or to neither.

use datcos_core::can::controllers::{
    ControllerFrameError, ControllerSetup, ControllerWheels, Heard,
};
use datcos_core::can::{NO_FIELD, RawFrame, RejectReason};
use datcos_core::config::{RobotConfig, WheelConfig};
use datcos_core::events::robot::{RobotEvents, Site};
use datcos_core::pipeline::PipelineError;
use datcos_core::thresholds::Thresholds;
use datcos_core::traction::TractionMode;

use crate::realtime::main_side::LinkCounters;
use crate::realtime::motion::{BodyCommand, MotionControl, TeleopHold};
use crate::realtime::tick::{ApplyFailure, ApplyOutcome, EventSite, LoopCommand, Tick, WheelRow};

/// Silence after which a controller is taken as gone, ms: a VESC's own
/// `MAX_CAN_AGE` for the status of its peers is 100 ms.
pub const DEFAULT_SILENCE_MS: u64 = 100;

/// The main computer of a robot on motor controllers.
#[derive(Debug, Clone)]
pub struct ControllerComputer {
    wheels: ControllerWheels,
    motion: MotionControl,
    teleop: TeleopHold,
    measured_mps: [f64; 2],
    last_heard_us: [Option<i64>; 2],
    started_us: Option<i64>,
    silent: [bool; 2],
    silence_us: i64,
    applied: Option<ApplyOutcome>,
    refusal: Option<ControllerFrameError>,
    t_ms: u64,
}

impl ControllerComputer {
    /// The main computer of `setup`'s controllers sending status
    /// `status_rate_hz` times a second, the wheels described by `wheel`,
    /// the robot by `robot` with its wheels `track_width_m` apart; a
    /// controller unheard for `silence_ms` is silent.
    pub fn new(
        setup: ControllerSetup,
        wheel: &WheelConfig,
        robot: RobotConfig,
        track_width_m: f64,
        thresholds: &Thresholds,
        rates: (f32, u64),
    ) -> Result<Self, PipelineError> {
        let (status_rate_hz, silence_ms) = rates;
        Ok(Self {
            wheels: ControllerWheels::new(setup, wheel, robot, thresholds, status_rate_hz)?,
            motion: MotionControl::new(track_width_m),
            teleop: TeleopHold::default(),
            measured_mps: [0.0; 2],
            last_heard_us: [None; 2],
            started_us: None,
            silent: [false; 2],
            silence_us: i64::try_from(silence_ms.saturating_mul(1000)).unwrap_or(i64::MAX),
            applied: None,
            refusal: None,
            t_ms: 0,
        })
    }

    /// The thresholds both pipelines run.
    pub fn running(&self) -> &Thresholds {
        self.wheels.thresholds()
    }

    /// The ground speed at each wheel where the robot has a free wheel, m/s.
    pub fn set_ground_speeds(&mut self, ground_speeds_mps: [Option<f32>; 2]) {
        self.wheels.set_ground_speeds(ground_speeds_mps);
    }

    /// The last refused frame's reason, once: for the source to say.
    pub fn take_refusal(&mut self) -> Option<ControllerFrameError> {
        self.refusal.take()
    }

    /// Takes a command from the network side.
    pub fn command(&mut self, command: LoopCommand) {
        match command {
            LoopCommand::ApplyThresholds(set) => {
                self.applied = Some(match self.wheels.set_thresholds(&set) {
                    Ok(()) => ApplyOutcome::Applied {
                        version: set.version,
                    },
                    Err(_) => ApplyOutcome::Rejected {
                        version: set.version,
                        wheel: None,
                        failure: ApplyFailure::Refused(RejectReason::InvalidValue, NO_FIELD),
                    },
                });
            }
            LoopCommand::Teleop {
                speed_mps,
                yaw_rate_rad_s,
                hold_ms,
            } => self.teleop.hold(
                BodyCommand {
                    speed_mps,
                    yaw_rate_rad_s,
                },
                self.t_ms,
                hold_ms,
            ),
        }
    }

    /// One millisecond of motion control on `script` (unless teleop holds):
    /// the wheels' references for the samples to come.
    pub fn drive(&mut self, script: BodyCommand) {
        let command = self.teleop.command(script, self.t_ms);
        let refs = self.motion.step(command, self.measured_mps, 0.001);
        let refs = if self.silent.iter().any(|s| *s) {
            [0.0; 2]
        } else {
            refs.map(|r| r as f32)
        };
        self.wheels.set_references(refs);
    }

    /// Reads one frame received at `t_us` into `tick`; returns the command
    /// to send back, if the frame was a sample.
    pub fn receive(&mut self, frame: &RawFrame, t_us: i64, tick: &mut Tick) -> Option<RawFrame> {
        let heard = match self.wheels.receive(frame, t_us) {
            Ok(heard) => heard,
            Err(refusal) => {
                self.refusal = Some(refusal);
                return None;
            }
        };
        let Heard::Sample {
            wheel,
            output,
            command,
            robot_events,
        } = heard
        else {
            return None;
        };
        self.last_heard_us[wheel] = Some(t_us);
        self.silent[wheel] = false;
        self.measured_mps[wheel] = f64::from(output.speed_mps());
        tick.rows[wheel] = Some(WheelRow::from_output(&output));
        tick.row_period_us = (self.wheels.sample_period_s(wheel) * 1e6).round() as u32;
        for (site, event) in robot_events.iter().flat_map(RobotEvents::iter) {
            let site = match site {
                Site::Left => EventSite::Wheel(0),
                Site::Right => EventSite::Wheel(1),
                Site::Both => EventSite::Both,
            };
            if let EventSite::Wheel(w) = site {
                self.motion.on_event(w, event);
            }
            tick.push_event(site, *event);
        }
        Some(command)
    }

    /// Closes the millisecond at `now_us` (the receive clock): silence,
    /// the counters and the robot's state go into `tick`.
    pub fn finish(&mut self, now_us: i64, tick: &mut Tick) {
        let started = *self.started_us.get_or_insert(now_us);
        for wheel in 0..2 {
            let heard = self.last_heard_us[wheel].unwrap_or(started);
            let silent = now_us.saturating_sub(heard) > self.silence_us;
            if silent && !self.silent[wheel] {
                self.wheels.forget(wheel);
                self.measured_mps[wheel] = 0.0;
            }
            self.silent[wheel] = silent;
        }
        let c = self.wheels.counters();
        tick.link = LinkCounters {
            frames: c.frames,
            lost_state_frames: c.missed_samples,
            lost_event_frames: 0,
            bad_frames: c.bad_frames,
        };
        tick.applied = self.applied.take();
        tick.odometry = *self.motion.odometry();
        tick.odometry_degraded = self.motion.odometry_degraded();
        tick.reaction = self.motion.reaction();
        tick.teleop = self.teleop.active();
        tick.thresholds_version = self.running().version;
        tick.traction_mode = TractionMode::of(&self.running().traction);
        tick.wheel_controller = Some(self.wheels.setup().controller);
        tick.silent_wheels = self.silent;
        self.t_ms += 1;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::can::bus_load::MotorController;
    use datcos_core::can::controllers::vesc::{self, VescStatus};

    fn computer() -> ControllerComputer {
        let setup =
            ControllerSetup::for_wheel(MotorController::Vesc, [1, 2], 7.0, &WheelConfig::default());
        ControllerComputer::new(
            setup,
            &WheelConfig::default(),
            RobotConfig::default(),
            0.4,
            &Thresholds::default(),
            (1000.0, DEFAULT_SILENCE_MS),
        )
        .unwrap()
    }

    fn status(controller: u8) -> RawFrame {
        let (id, data) = vesc::encode_status(
            controller,
            &VescStatus::Status {
                erpm: 0,
                current_a: 0.5,
                duty: 0.0,
            },
        );
        RawFrame::extended(id, &data).unwrap()
    }

    /// One millisecond at `ms` with status from `controllers`; the
    /// commands sent back.
    fn ms(c: &mut ControllerComputer, ms: i64, controllers: &[u8]) -> (Tick, Vec<RawFrame>) {
        let mut tick = Tick::new(ms as u64, 0);
        c.drive(BodyCommand {
            speed_mps: 0.5,
            yaw_rate_rad_s: 0.0,
        });
        let mut sent = Vec::new();
        for (k, controller) in controllers.iter().enumerate() {
            let at = ms * 1000 + 100 + 300 * k as i64;
            sent.extend(c.receive(&status(*controller), at, &mut tick));
        }
        c.finish(ms * 1000 + 999, &mut tick);
        (tick, sent)
    }

    #[test]
    fn a_silent_controller_is_no_longer_commanded_and_the_robot_stands() {
        let mut c = computer();
        for t in 0..50 {
            let (tick, sent) = ms(&mut c, t, &[1, 2]);
            assert_eq!(sent.len(), 2);
            assert_eq!(tick.silent_wheels, [false; 2]);
            assert!(tick.rows.iter().all(Option::is_some));
        }
        // The right controller's cable comes off.
        let mut silent_at = None;
        for t in 50..300 {
            let (tick, sent) = ms(&mut c, t, &[1]);
            assert!(
                sent.iter().all(|f| f.id() == 0x101),
                "only the left is commanded"
            );
            if tick.silent_wheels == [false, true] && silent_at.is_none() {
                silent_at = Some(t);
            }
        }
        // Its last frame came at 49.4 ms: silent once 100 ms passed, at
        // the close of millisecond 149.
        assert_eq!(silent_at, Some(149));
        // The left wheel's reference went to zero with it.
        let (tick, _) = ms(&mut c, 300, &[1]);
        assert_eq!(tick.rows[0].map(|r| r.ref_mps), Some(0.0));
        // Back on the bus, it is heard and commanded again.
        let (tick, sent) = ms(&mut c, 301, &[1, 2]);
        assert_eq!(tick.silent_wheels, [false; 2]);
        assert_eq!(sent.len(), 2);
    }

    #[test]
    fn a_controller_never_heard_is_silent_and_bad_frames_are_counted() {
        let mut c = computer();
        let mut tick = Tick::new(0, 0);
        let junk = RawFrame::extended(0x901, &[1, 2]).unwrap();
        assert!(c.receive(&junk, 0, &mut tick).is_none());
        assert!(
            c.take_refusal()
                .is_some_and(|r| r.to_string().contains("8 bytes"))
        );
        assert!(c.take_refusal().is_none());
        let mut last = tick;
        for t in 0..200 {
            last = ms(&mut c, t, &[1]).0;
        }
        assert_eq!(last.silent_wheels, [false, true]);
        assert_eq!(last.link.bad_frames, 1);
        assert_eq!(last.wheel_controller, Some(MotorController::Vesc));
    }

    #[test]
    fn thresholds_apply_to_both_pipelines_at_once() {
        let mut c = computer();
        let set = Thresholds {
            version: 9,
            ..Thresholds::default()
        };
        c.command(LoopCommand::ApplyThresholds(set));
        let (tick, _) = ms(&mut c, 0, &[1, 2]);
        assert_eq!(tick.applied, Some(ApplyOutcome::Applied { version: 9 }));
        assert_eq!(tick.thresholds_version, 9);
    }
}
