//! The per-wheel pipelines of a robot whose wheels are driven by VESCs or
//! `ODrive`s, run on the main computer from the controllers' status frames.
//!
//! Each status sample (see [`ControllerLink`]) goes through the same
//! [`WheelPipeline`] a DATCOS node runs, at the status rate:
//! - **Pairing** (`ODrive`): a speed and a current received within half a
//!   status period of each other are one sample, at the later receipt; one
//!   left waiting longer is replaced by the next of its kind (its partner
//!   was lost), so a lost frame never shifts the pairing.
//! - **Sample period**: the [`SampleClock`] of the frames' receipt times,
//!   so jitter averages out and a missing frame makes one longer step
//!   (counted in [`ControllerCounters::missed_samples`]).
//! - **Speed**: a controller reports speed, not encoder counts; the speed is
//!   integrated into a wheel position of [`CONTROLLER_TICKS_PER_REV`] counts,
//!   so the pipeline's conditioning differentiates it back to the reported
//!   speed, quantised far below any controller's own resolution.
//! - **Filter**: the node filter's band edges scale with the status rate
//!   ([`WheelConfig::at_sample_rate`]): the same taps, so at 200 Hz the
//!   filter delays five times longer.
//! - **Commands**: each sample's current command goes back at once to that
//!   wheel's controller, so a controller is commanded at its status rate and
//!   one that falls silent is no longer commanded.
//! - **Robot level**: it runs when both wheels have a sample it has not
//!   seen, on the latest of each; the two controllers' timers are not in
//!   step, so the pair is at most one status period apart.
//!
//! A ground speed, where the main computer reads one (a free wheel), comes
//! in beside the frames. The optimal-slip loop's low select is not run
//! here: it takes both wheels' commands of one instant, which two
//! controllers' streams do not give.

use super::{ControllerFrame, ControllerFrameError, ControllerLink, ControllerSetup, SampleClock};
use crate::can::RawFrame;
#[cfg(feature = "std")]
use crate::config::{RobotConfig, WheelConfig};
use crate::events::DetectorInput;
use crate::events::robot::{RobotEventBank, RobotEvents};
#[cfg(not(feature = "std"))]
use crate::math::FloatMath64 as _;
#[cfg(feature = "std")]
use crate::pipeline::PipelineError;
use crate::pipeline::{WheelOutput, WheelPipeline, WheelSample};
use crate::thresholds::{ThresholdError, Thresholds};

/// Counts per wheel turn of the position the reported speeds integrate to.
pub const CONTROLLER_TICKS_PER_REV: u32 = 1 << 22;

/// What the main computer counted of the controllers' frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControllerCounters {
    /// Frames read, of every kind.
    pub frames: u64,
    /// Samples run through a pipeline.
    pub samples: u64,
    /// Status frames missing from a controller's stream.
    pub missed_samples: u64,
    /// Frames refused.
    pub bad_frames: u64,
}

/// What one frame from the bus did. Returned by value: boxing the sample
/// would allocate per frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Heard {
    /// A wheel's sample ran through its pipeline.
    Sample {
        /// 0 left, 1 right.
        wheel: usize,
        /// The pipeline's output.
        output: WheelOutput,
        /// The command that goes back to that wheel's controller.
        command: RawFrame,
        /// What the robot level reported, if this sample completed a pair.
        robot_events: Option<RobotEvents>,
    },
    /// Something a controller said that is not a sample, or a command.
    Other,
}

/// Integrates reported speeds into a wrapping position count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct SpeedEncoder {
    ticks: i32,
    residual: f64,
}

impl SpeedEncoder {
    fn advance(&mut self, speed_mps: f32, dt_s: f32, meters_per_tick: f32) -> i32 {
        let exact =
            self.residual + f64::from(speed_mps) * f64::from(dt_s) / f64::from(meters_per_tick);
        let whole = exact.round();
        self.residual = exact - whole;
        // A step of more than 2^31 counts (500 wheel turns) cannot happen.
        self.ticks = self.ticks.wrapping_add(whole as i32);
        self.ticks
    }
}

/// Both wheels' pipelines on the main computer.
#[derive(Debug, Clone)]
pub struct ControllerWheels {
    link: ControllerLink,
    pipelines: [WheelPipeline; 2],
    clocks: [SampleClock; 2],
    encoders: [SpeedEncoder; 2],
    robot: RobotEventBank,
    unpaired: [Option<DetectorInput>; 2],
    waiting_speed: [Option<(f32, i64)>; 2],
    waiting_current: [Option<(f32, i64)>; 2],
    pair_window_us: i64,
    refs_mps: [f32; 2],
    ground_speeds_mps: [Option<f32>; 2],
    outputs: [Option<WheelOutput>; 2],
    counters: ControllerCounters,
}

impl ControllerWheels {
    /// The pipelines (their filter designed here, `std` only) of `setup`'s controllers sending status
    /// `status_rate_hz` times a second, for wheels described by `wheel`
    /// (its encoder and sample rate are replaced by the controllers') on a
    /// robot described by `robot`.
    #[cfg(feature = "std")]
    pub fn new(
        setup: ControllerSetup,
        wheel: &WheelConfig,
        robot: RobotConfig,
        thresholds: &Thresholds,
        status_rate_hz: f32,
    ) -> Result<Self, PipelineError> {
        let mut wheel = wheel.at_sample_rate(status_rate_hz);
        wheel.encoder_ticks_per_rev = CONTROLLER_TICKS_PER_REV;
        wheel.current_sensor_abs = false;
        let pipeline = WheelPipeline::new(&wheel, thresholds)?;
        let clock = SampleClock::new(wheel.sample_period_s());
        Ok(Self {
            link: ControllerLink::new(setup),
            pipelines: [pipeline.clone(), pipeline],
            clocks: [clock; 2],
            encoders: [SpeedEncoder::default(); 2],
            robot: RobotEventBank::new(robot),
            unpaired: [None; 2],
            waiting_speed: [None; 2],
            waiting_current: [None; 2],
            pair_window_us: (5e5 / status_rate_hz.max(1.0)) as i64,
            refs_mps: [0.0; 2],
            ground_speeds_mps: [None; 2],
            outputs: [None; 2],
            counters: ControllerCounters::default(),
        })
    }

    /// The controllers' setup.
    pub fn setup(&self) -> &ControllerSetup {
        self.link.setup()
    }

    /// The thresholds both pipelines run.
    pub fn thresholds(&self) -> &Thresholds {
        self.pipelines[0].thresholds()
    }

    /// Applies a set to both pipelines, or to neither if it is invalid.
    pub fn set_thresholds(&mut self, thresholds: &Thresholds) -> Result<(), ThresholdError> {
        thresholds.validate()?;
        for pipeline in &mut self.pipelines {
            pipeline.set_thresholds(thresholds)?;
        }
        Ok(())
    }

    /// The speed references motion control asks of each wheel, m/s.
    pub fn set_references(&mut self, refs_mps: [f32; 2]) {
        self.refs_mps = refs_mps;
    }

    /// The ground speed at each wheel where the main computer reads one (a
    /// free wheel's encoder), m/s: the slip ratio and the optimal-slip
    /// estimate follow from it.
    pub fn set_ground_speeds(&mut self, ground_speeds_mps: [Option<f32>; 2]) {
        self.ground_speeds_mps = ground_speeds_mps;
    }

    /// The robot level.
    pub fn robot(&self) -> &RobotEventBank {
        &self.robot
    }

    /// Each wheel's latest output.
    pub fn outputs(&self) -> &[Option<WheelOutput>; 2] {
        &self.outputs
    }

    /// The sample period each wheel's stream shows, s.
    pub fn sample_period_s(&self, wheel: usize) -> f32 {
        self.clocks[wheel.min(1)].period_s()
    }

    /// What was counted so far.
    pub fn counters(&self) -> ControllerCounters {
        self.counters
    }

    /// Reads one frame received at `t_us` (any monotonic microsecond clock).
    pub fn receive(&mut self, frame: &RawFrame, t_us: i64) -> Result<Heard, ControllerFrameError> {
        self.counters.frames += 1;
        let read = self.link.receive(frame).inspect_err(|_| {
            self.counters.bad_frames += 1;
        })?;
        let window = self.pair_window_us;
        let partner = |waiting: &mut Option<(f32, i64)>| {
            waiting
                .take()
                .filter(|(_, at)| (t_us - at).abs() <= window)
                .map(|(value, _)| value)
        };
        let (wheel, current_a, speed_mps) = match read {
            ControllerFrame::Sample {
                wheel,
                current_a,
                speed_mps,
            } => (wheel, current_a, speed_mps),
            ControllerFrame::Speed { wheel, speed_mps } => {
                let Some(current_a) = partner(&mut self.waiting_current[wheel]) else {
                    self.waiting_speed[wheel] = Some((speed_mps, t_us));
                    return Ok(Heard::Other);
                };
                (wheel, current_a, speed_mps)
            }
            ControllerFrame::Current { wheel, current_a } => {
                let Some(speed_mps) = partner(&mut self.waiting_speed[wheel]) else {
                    self.waiting_current[wheel] = Some((current_a, t_us));
                    return Ok(Heard::Other);
                };
                (wheel, current_a, speed_mps)
            }
            ControllerFrame::Command { .. } | ControllerFrame::Status { .. } => {
                return Ok(Heard::Other);
            }
        };
        let step = self.clocks[wheel].on_frame(t_us);
        self.counters.samples += 1;
        self.counters.missed_samples += u64::from(step.missed);
        let meters_per_tick = self.pipelines[wheel].wheel().meters_per_tick();
        let sample = WheelSample {
            current_a,
            encoder_ticks: self.encoders[wheel].advance(speed_mps, step.dt_s, meters_per_tick),
            ref_mps: self.refs_mps[wheel],
            ground_speed_mps: self.ground_speeds_mps[wheel],
        };
        let output = self.pipelines[wheel].step(&sample, step.dt_s);
        self.outputs[wheel] = Some(output);
        self.unpaired[wheel] = Some(output.detector_input);
        let robot_events = self.pair();
        Ok(Heard::Sample {
            wheel,
            output,
            command: self.link.command(wheel, output.command.current_cmd_a),
            robot_events,
        })
    }

    /// The robot level on both wheels' latest samples, once both are new.
    fn pair(&mut self) -> Option<RobotEvents> {
        let [Some(left), Some(right)] = self.unpaired else {
            return None;
        };
        self.unpaired = [None; 2];
        let events = self
            .robot
            .step([&left, &right], self.pipelines[0].thresholds());
        for (pipeline, normal_n) in self.pipelines.iter_mut().zip(self.robot.chassis().normal_n) {
            pipeline.set_normal_force_n(normal_n);
        }
        Some(events)
    }

    /// Forgets wheel `wheel`'s stream (its controller fell silent): its
    /// next frame starts the sample clock again and the robot level waits
    /// for a new pair.
    pub fn forget(&mut self, wheel: usize) {
        let wheel = wheel.min(1);
        self.clocks[wheel] = SampleClock::new(self.pipelines[wheel].wheel().sample_period_s());
        self.unpaired[wheel] = None;
        self.waiting_speed[wheel] = None;
        self.waiting_current[wheel] = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::bus_load::MotorController;
    use crate::can::controllers::WheelDrive;
    use crate::can::controllers::odrive::{self, OdriveStatus};
    use crate::can::controllers::vesc::{self, VescStatus};

    fn wheels(rate_hz: f32) -> ControllerWheels {
        let setup =
            ControllerSetup::for_wheel(MotorController::Vesc, [1, 2], 7.0, &WheelConfig::default());
        let built = ControllerWheels::new(
            setup,
            &WheelConfig::default(),
            RobotConfig::default(),
            &Thresholds::default(),
            rate_hz,
        );
        built.unwrap_or_else(|e| panic!("{e}"))
    }

    fn status(controller: u8, speed_mps: f32, current_a: f32) -> RawFrame {
        let drive = WheelDrive {
            pole_pairs: 7.0,
            gear_ratio: 15.0,
            wheel_radius_m: 0.05,
        };
        let (id, data) = vesc::encode_status(
            controller,
            &VescStatus::Status {
                erpm: drive.erpm_of_wheel_mps(speed_mps) as i32,
                current_a,
                duty: 0.0,
            },
        );
        RawFrame::extended(id, &data).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn status_samples_run_the_pipelines_at_their_own_pace() {
        let mut w = wheels(500.0);
        w.set_references([1.0, 1.0]);
        let mut pairs = 0;
        let mut last_command = None;
        for k in 0..500_i64 {
            // Both controllers at 2 ms, the right one 370 us later; one
            // left frame in fifty lost.
            let t = k * 2000;
            for (controller, at) in [(1, t), (2, t + 370)] {
                if controller == 1 && k % 50 == 25 {
                    continue;
                }
                let heard = w.receive(&status(controller, 1.0, 2.0), at + (k * 37 % 200));
                let Ok(Heard::Sample {
                    command,
                    robot_events,
                    ..
                }) = heard
                else {
                    panic!("{heard:?}")
                };
                pairs += usize::from(robot_events.is_some());
                last_command = Some(command);
            }
        }
        let counters = w.counters();
        assert_eq!(counters.samples, 990);
        assert_eq!(counters.missed_samples, 10);
        assert!(pairs >= 480, "{pairs} robot steps");
        assert!((w.sample_period_s(0) - 2e-3).abs() < 2e-5);
        // The pipeline sees the reported speed.
        let Some(out) = w.outputs()[1] else {
            panic!("no output")
        };
        assert!((out.speed_mps() - 1.0).abs() < 0.01, "{}", out.speed_mps());
        // The command goes to the right wheel's controller.
        assert_eq!(last_command.map(|c| c.id()), Some(0x102));
    }

    #[test]
    fn an_odrive_speed_and_current_pair_by_their_receipt_times() {
        let setup = ControllerSetup {
            controller: MotorController::Odrive,
            ..*wheels(500.0).setup()
        };
        let mut w = ControllerWheels::new(
            setup,
            &WheelConfig::default(),
            RobotConfig::default(),
            &Thresholds::default(),
            500.0,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let frame = |status: OdriveStatus| {
            let (id, data) = odrive::encode_status(1, &status);
            RawFrame::standard(id, &data).unwrap_or_else(|e| panic!("{e}"))
        };
        let speed = |v: f32| {
            frame(OdriveStatus::EncoderEstimates {
                pos_turns: 0.0,
                vel_turns_per_s: v,
            })
        };
        let current = |a: f32| {
            frame(OdriveStatus::Iq {
                setpoint_a: a,
                measured_a: a,
            })
        };
        let sampled = |heard: Result<Heard, ControllerFrameError>| match heard {
            Ok(Heard::Sample { output, .. }) => Some(output.current_a()),
            _ => None,
        };
        // Period 1: speed then current, 135 us apart: one sample.
        assert_eq!(sampled(w.receive(&speed(10.0), 0)), None);
        assert!(sampled(w.receive(&current(1.0), 135)).is_some());
        // Period 2 loses its current; period 3's speed replaces the lone
        // one, and pairs with period 3's current, not period 2's.
        assert_eq!(sampled(w.receive(&speed(10.0), 2000)), None);
        assert_eq!(sampled(w.receive(&speed(10.0), 4000)), None);
        assert!(sampled(w.receive(&current(3.0), 4135)).is_some());
        assert_eq!(w.counters().samples, 2);
        assert_eq!(w.counters().missed_samples, 1);
    }

    #[test]
    fn bad_frames_are_counted_and_the_pipelines_go_on() {
        let mut w = wheels(1000.0);
        let short = RawFrame::extended(0x901, &[0; 4]).unwrap_or_else(|e| panic!("{e}"));
        assert!(w.receive(&short, 0).is_err());
        assert!(w.receive(&status(9, 0.0, 0.0), 0).is_err());
        assert!(matches!(
            w.receive(&status(1, 0.5, 1.0), 1000),
            Ok(Heard::Sample { wheel: 0, .. })
        ));
        let counters = w.counters();
        assert_eq!(
            (counters.frames, counters.bad_frames, counters.samples),
            (3, 2, 1)
        );
    }
}
