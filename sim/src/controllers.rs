//! The wheels' motor controllers as their firmware runs them, for a robot
//! driven by VESCs or `ODrive`s instead of DATCOS nodes.
//!
//! Each controller reads its motor every millisecond (the simulator's
//! current sensor, and its position sensor through a speed estimator), sends
//! its status frames at its configured rate through the firmware's own
//! scaling and rounding, and drives the last current it was commanded. What
//! each firmware does, modelled:
//!
//! - **Current**: the simulator's ADC reading with its sign, as phase-current
//!   sensing gives it even where the DATCOS node's sensor reads magnitudes.
//! - **Speed estimate**: the VESC's observer PLL and the `ODrive`'s encoder
//!   PLL (`encoder.config.bandwidth`, 1000 rad/s by default) as a
//!   first-order filter of [`SPEED_BANDWIDTH_RAD_S`] on the position's
//!   difference quotient.
//! - **Status frames**: a snapshot at send time, as `comm_can.c` and
//!   `can_simple.cpp` take it. VESC: `STATUS` (ERPM and current truncated by
//!   C's casts); `ODrive`: `Get_Encoder_Estimates` and `Get_Iq` (float32) each
//!   period, the heartbeat every [`ODRIVE_HEARTBEAT_MS`].
//! - **Current loop**: the commanded current within the millisecond (the
//!   firmware's loop runs at 20-30 kHz), the bridge voltage resistive drop
//!   plus back-EMF within the supply, as a DATCOS node drives it.
//! - **Command timeout**: a VESC releases the motor when no command came
//!   for [`VESC_TIMEOUT_MS`] (`app_configuration.timeout_msec`, 1000 by
//!   default); an `ODrive`'s watchdog is off by default, so it holds.

use datcos_core::can::RawFrame;
use datcos_core::can::bus_load::MotorController;
use datcos_core::can::controllers::odrive::{self, OdriveCommand, OdriveStatus};
use datcos_core::can::controllers::vesc::{self, VescCommand, VescStatus};
use datcos_core::can::controllers::{ControllerSetup, WheelDrive};
use datcos_core::config::WheelConfig;
use datcos_core::traction::drive_voltage_v;

use crate::sensors::NodeReading;

/// Bandwidth of the controllers' speed estimators, rad/s.
pub const SPEED_BANDWIDTH_RAD_S: f64 = 1000.0;
/// A VESC's command timeout, ms.
pub const VESC_TIMEOUT_MS: u64 = 1000;
/// An `ODrive`'s heartbeat period, ms (`heartbeat_rate_ms`).
pub const ODRIVE_HEARTBEAT_MS: u64 = 100;
/// `AXIS_STATE_CLOSED_LOOP_CONTROL`.
const ODRIVE_CLOSED_LOOP: u8 = 8;
/// Delay of the right controller's status after the left's, µs: two
/// controllers' timers are not in step.
const PHASE_STEP_US: u64 = 370;

/// One wheel's simulated controller.
#[derive(Debug, Clone)]
pub struct ControllerFirmware {
    controller: MotorController,
    id: u8,
    drive: WheelDrive,
    wheel: WheelConfig,
    torque_constant_nm_per_a: f32,
    status_period_us: u64,
    next_status_us: u64,
    last_ticks: Option<i32>,
    position_m: f64,
    speed_mps: f64,
    command_a: f32,
    commanded_at_us: Option<u64>,
    next_heartbeat_us: u64,
}

impl ControllerFirmware {
    /// Wheel `wheel`'s (0 left, 1 right) controller of `setup` on a motor
    /// described by `motor`, sending its status `status_rate_hz` times a
    /// second.
    pub fn new(
        setup: &ControllerSetup,
        wheel: usize,
        motor: &WheelConfig,
        status_rate_hz: f64,
    ) -> Self {
        let phase_us = PHASE_STEP_US * wheel as u64;
        Self {
            controller: setup.controller,
            id: setup.ids[wheel.min(1)],
            drive: setup.drive,
            wheel: *motor,
            torque_constant_nm_per_a: setup.torque_constant_nm_per_a,
            status_period_us: (1e6 / status_rate_hz.clamp(1.0, 1000.0)).round() as u64,
            next_status_us: phase_us,
            last_ticks: None,
            position_m: 0.0,
            speed_mps: 0.0,
            command_a: 0.0,
            commanded_at_us: None,
            next_heartbeat_us: phase_us,
        }
    }

    /// The current the controller drives now, A.
    pub fn command_a(&self) -> f32 {
        self.command_a
    }

    /// Takes a frame from the bus: a command to this controller is obeyed,
    /// anything else ignored, as the firmware does.
    pub fn receive(&mut self, frame: &RawFrame, now_us: u64) {
        let current = match self.controller {
            MotorController::Vesc if frame.is_extended() => {
                match vesc::decode_command(frame.id(), frame.data()) {
                    Ok((id, VescCommand::SetCurrent(a))) if id == self.id => Some(a),
                    _ => None,
                }
            }
            MotorController::Odrive if !frame.is_extended() => {
                match odrive::decode_command(frame.id() as u16, frame.data()) {
                    Ok((id, OdriveCommand::SetInputTorque(nm))) if id == self.id => {
                        Some(nm / self.torque_constant_nm_per_a)
                    }
                    _ => None,
                }
            }
            _ => None,
        };
        if let Some(current_a) = current {
            self.command_a = if current_a.is_finite() {
                current_a
            } else {
                0.0
            };
            self.commanded_at_us = Some(now_us);
        }
    }

    /// One millisecond at `now_us`: reads the motor, sends the status frames
    /// due (with the time each is ready), and returns the bridge voltage.
    pub fn step(
        &mut self,
        reading: &NodeReading,
        now_us: u64,
        send: &mut impl FnMut(u64, RawFrame),
    ) -> f32 {
        let dt_s = 1e-3;
        let meters_per_tick = f64::from(self.wheel.meters_per_tick());
        if self.last_ticks.is_none() && now_us >= self.next_status_us + self.status_period_us {
            // Powered up on a running robot (a simulated robot's next
            // scenario): its schedules begin here, or it would send every
            // status since time zero at once.
            self.next_status_us += now_us;
            self.next_heartbeat_us += now_us;
        }
        let ticks = self
            .last_ticks
            .map_or(0, |last| reading.encoder_ticks.wrapping_sub(last));
        self.last_ticks = Some(reading.encoder_ticks);
        self.position_m += f64::from(ticks) * meters_per_tick;
        let raw_mps = f64::from(ticks) * meters_per_tick / dt_s;
        let alpha = 1.0 - (-SPEED_BANDWIDTH_RAD_S * dt_s).exp();
        self.speed_mps += alpha * (raw_mps - self.speed_mps);
        let timed_out = self.controller == MotorController::Vesc
            && self
                .commanded_at_us
                .is_some_and(|t| now_us.saturating_sub(t) >= VESC_TIMEOUT_MS * 1000);
        if timed_out {
            self.command_a = 0.0;
        }
        let voltage_v = drive_voltage_v(&self.wheel, self.command_a, self.speed_mps as f32);
        let window_end_us = now_us + 1000;
        while self.next_status_us < window_end_us {
            let at = self.next_status_us.max(now_us);
            self.send_status(reading, voltage_v, at, send);
            self.next_status_us += self.status_period_us;
        }
        if self.controller == MotorController::Odrive {
            while self.next_heartbeat_us < window_end_us {
                let at = self.next_heartbeat_us.max(now_us);
                let (id, data) = odrive::encode_status(
                    self.id,
                    &OdriveStatus::Heartbeat {
                        axis_error: 0,
                        axis_state: ODRIVE_CLOSED_LOOP,
                    },
                );
                send(at, standard(id, &data));
                self.next_heartbeat_us += ODRIVE_HEARTBEAT_MS * 1000;
            }
        }
        voltage_v
    }

    fn send_status(
        &self,
        reading: &NodeReading,
        voltage_v: f32,
        at_us: u64,
        send: &mut impl FnMut(u64, RawFrame),
    ) {
        let speed_mps = self.speed_mps as f32;
        match self.controller {
            MotorController::Vesc => {
                let status = VescStatus::Status {
                    // C's `(int32_t)` of the float ERPM.
                    erpm: self.drive.erpm_of_wheel_mps(speed_mps) as i32,
                    current_a: reading.signed_current_a,
                    duty: voltage_v / self.wheel.supply_voltage_v,
                };
                let (id, data) = vesc::encode_status(self.id, &status);
                send(at_us, extended(id, &data));
            }
            MotorController::Odrive => {
                // Metres to motor turns: the ratio of speeds, for a distance.
                let pos_turns = self.drive.motor_turns_per_s(self.position_m as f32);
                let estimates = OdriveStatus::EncoderEstimates {
                    pos_turns,
                    vel_turns_per_s: self.drive.motor_turns_per_s(speed_mps),
                };
                let iq = OdriveStatus::Iq {
                    setpoint_a: self.command_a,
                    measured_a: reading.signed_current_a,
                };
                // Both each period; the bus orders them by id, and the
                // main computer pairs them by their receipt times.
                for status in [iq, estimates] {
                    let (id, data) = odrive::encode_status(self.id, &status);
                    send(at_us, standard(id, &data));
                }
            }
        }
    }
}

fn extended(id: u32, data: &[u8]) -> RawFrame {
    RawFrame::extended(id, data).unwrap_or_else(|_| unreachable!("a VESC id fits 29 bits"))
}

fn standard(id: u16, data: &[u8]) -> RawFrame {
    RawFrame::standard(id, data).unwrap_or_else(|_| unreachable!("an ODrive id fits 11 bits"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::can::controllers::{ControllerFrame, ControllerLink};

    fn setup(controller: MotorController) -> ControllerSetup {
        ControllerSetup::for_wheel(controller, [1, 2], 7.0, &WheelConfig::default())
    }

    /// Runs one controller `ms` milliseconds at a steady 1 m/s and 2 A;
    /// returns the frames sent and the last voltage.
    fn run(
        firmware: &mut ControllerFirmware,
        ms: u64,
        start_us: u64,
    ) -> (Vec<(u64, RawFrame)>, f32) {
        let wheel = WheelConfig::default();
        let ticks_per_ms = 1.0 / f64::from(wheel.meters_per_tick()) / 1000.0;
        let mut frames = Vec::new();
        let mut voltage = 0.0;
        for k in 0..ms {
            let reading = NodeReading {
                current_a: 2.0,
                signed_current_a: 2.0,
                encoder_ticks: (k as f64 * ticks_per_ms).round() as i32,
                ground_speed_mps: None,
            };
            let now = start_us + k * 1000;
            voltage = firmware.step(&reading, now, &mut |t, f| frames.push((t, f)));
        }
        (frames, voltage)
    }

    #[test]
    fn a_vesc_sends_status_at_its_rate_and_the_main_computer_reads_it_back() {
        let s = setup(MotorController::Vesc);
        let mut firmware = ControllerFirmware::new(&s, 1, &WheelConfig::default(), 500.0);
        let (frames, _) = run(&mut firmware, 1000, 0);
        assert!((499..=501).contains(&frames.len()), "{}", frames.len());
        assert!(
            frames
                .iter()
                .all(|(_, f)| f.id() == 0x902 && f.is_extended())
        );
        let link = ControllerLink::new(s);
        let got = link.receive(&frames[400].1).unwrap();
        let ControllerFrame::Sample {
            wheel: 1,
            current_a,
            speed_mps,
        } = got
        else {
            panic!("{got:?}")
        };
        // 2 A exactly in tenths; the speed within an ERPM and the encoder.
        assert!((current_a - 2.0).abs() < 1e-6);
        assert!((speed_mps - 1.0).abs() < 0.01, "{speed_mps}");
    }

    #[test]
    fn a_vesc_obeys_its_current_command_then_times_out() {
        let s = setup(MotorController::Vesc);
        let wheel = WheelConfig::default();
        let mut firmware = ControllerFirmware::new(&s, 0, &wheel, 1000.0);
        let command = ControllerLink::new(s).command(0, 3.0);
        firmware.receive(&command, 0);
        assert!((firmware.command_a() - 3.0).abs() < 1e-6);
        let (_, voltage) = run(&mut firmware, 100, 0);
        let expected = drive_voltage_v(&wheel, 3.0, 1.0);
        assert!(
            (voltage - expected).abs() < 0.05,
            "{voltage} V, {expected} V"
        );
        // A command for the other controller is not this one's.
        firmware.receive(&ControllerLink::new(s).command(1, -9.0), 100_000);
        assert!((firmware.command_a() - 3.0).abs() < 1e-6);
        run(&mut firmware, 1000, 100_000);
        assert_eq!(firmware.command_a(), 0.0, "released after 1 s unheard");
    }

    #[test]
    fn an_odrive_sends_current_then_speed_and_a_heartbeat() {
        let s = setup(MotorController::Odrive);
        let mut firmware = ControllerFirmware::new(&s, 0, &WheelConfig::default(), 1000.0);
        let (frames, _) = run(&mut firmware, 200, 0);
        let commands: Vec<u32> = frames.iter().map(|(_, f)| f.id() & 0x1F).collect();
        assert_eq!(commands.iter().filter(|c| **c == 0x01).count(), 2);
        assert_eq!(commands.iter().filter(|c| **c == 0x14).count(), 200);
        assert_eq!(commands.iter().filter(|c| **c == 0x09).count(), 200);
        let link = ControllerLink::new(s);
        let speeds = frames
            .iter()
            .filter(|(_, f)| matches!(link.receive(f), Ok(ControllerFrame::Speed { wheel: 0, .. })))
            .count();
        assert_eq!(speeds, 200);
    }
}
