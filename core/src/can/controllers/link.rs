//! The main computer's side of a robot's two wheel controllers: their status
//! frames in as wheel samples, current commands out.
//!
//! - VESC: one `STATUS` frame is one sample (ERPM and motor current
//!   together); `STATUS_4` and `STATUS_5` are read and counted, not sampled.
//! - `ODrive`: `Get_Encoder_Estimates` (the motor's speed) and `Get_Iq`
//!   (its measured current) come as two frames each period, in the order
//!   arbitration puts them; the link hands each out on its own and
//!   [`ControllerWheels`](super::ControllerWheels) pairs those of one
//!   period by their receipt times.
//!
//! The commands a main computer sends (VESC `SET_CURRENT`,
//! `SET_CURRENT_BRAKE`, `SET_RPM`; `ODrive` `Set_Input_Vel`,
//! `Set_Input_Torque`) are known too, so a candump log of a running robot,
//! which holds them, replays without them counted as bad frames.

use super::odrive::{self, OdriveCommand, OdriveStatus};
use super::vesc::{self, VescCommand, VescStatus};
use super::{ControllerFrameError, WheelDrive};
use crate::can::RawFrame;
use crate::can::bus_load::MotorController;
use crate::config::WheelConfig;

/// The controllers of a robot's left and right wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSetup {
    /// Which protocol they speak.
    pub controller: MotorController,
    /// Their CAN ids, left then right (VESC controller id 0-255, `ODrive`
    /// node id 0-63).
    pub ids: [u8; 2],
    /// How each motor drives its wheel.
    pub drive: WheelDrive,
    /// Motor torque per amp, N m/A: an `ODrive` is commanded in torque.
    pub torque_constant_nm_per_a: f32,
}

impl ControllerSetup {
    /// Controllers `ids` (left, right) speaking `controller`, on motors of
    /// `pole_pairs` driving wheels like `wheel` (its gear, radius and torque
    /// constant).
    pub fn for_wheel(
        controller: MotorController,
        ids: [u8; 2],
        pole_pairs: f32,
        wheel: &WheelConfig,
    ) -> Self {
        Self {
            controller,
            ids,
            drive: WheelDrive {
                pole_pairs,
                gear_ratio: wheel.gear_ratio,
                wheel_radius_m: wheel.wheel_radius_m,
            },
            torque_constant_nm_per_a: wheel.torque_constant_nm_per_a,
        }
    }
}

/// What a frame from the bus is, once read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControllerFrame {
    /// A wheel's sample.
    Sample {
        /// 0 left, 1 right.
        wheel: usize,
        /// Motor current, A.
        current_a: f32,
        /// Wheel surface speed, m/s.
        speed_mps: f32,
    },
    /// A wheel's speed, waiting for its current (`ODrive`).
    Speed {
        /// 0 left, 1 right.
        wheel: usize,
        /// Wheel surface speed, m/s.
        speed_mps: f32,
    },
    /// A wheel's current, waiting for its speed (`ODrive`).
    Current {
        /// 0 left, 1 right.
        wheel: usize,
        /// Motor current, A.
        current_a: f32,
    },
    /// A status of a wheel's controller that is not a sample.
    Status {
        /// 0 left, 1 right.
        wheel: usize,
    },
    /// A command to a wheel's controller (a main computer's, as logged).
    Command {
        /// 0 left, 1 right.
        wheel: usize,
    },
}

/// The link to both controllers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerLink {
    setup: ControllerSetup,
}

impl ControllerLink {
    /// The link of `setup`.
    pub fn new(setup: ControllerSetup) -> Self {
        Self { setup }
    }

    /// The setup.
    pub fn setup(&self) -> &ControllerSetup {
        &self.setup
    }

    fn wheel_of(&self, id: u32, sender: u8) -> Result<usize, ControllerFrameError> {
        self.setup
            .ids
            .iter()
            .position(|own| *own == sender)
            .ok_or(ControllerFrameError::UnknownController { id, sender })
    }

    /// Reads a frame from the bus.
    pub fn receive(&self, frame: &RawFrame) -> Result<ControllerFrame, ControllerFrameError> {
        let id = frame.id();
        let wanted_extended = self.setup.controller == MotorController::Vesc;
        if frame.is_extended() != wanted_extended {
            return Err(ControllerFrameError::WrongIdWidth {
                id,
                extended: frame.is_extended(),
            });
        }
        match self.setup.controller {
            MotorController::Vesc => self.receive_vesc(id, frame.data()),
            MotorController::Odrive => self.receive_odrive(id as u16, frame.data()),
        }
    }

    fn receive_vesc(&self, id: u32, data: &[u8]) -> Result<ControllerFrame, ControllerFrameError> {
        let (sender, packet) = vesc::split_id(id)?;
        let wheel = self.wheel_of(id, sender)?;
        if matches!(
            packet,
            vesc::PACKET_SET_CURRENT | vesc::PACKET_SET_CURRENT_BRAKE | vesc::PACKET_SET_RPM
        ) {
            return Ok(ControllerFrame::Command { wheel });
        }
        Ok(match vesc::decode(id, data)?.1 {
            VescStatus::Status {
                erpm, current_a, ..
            } => ControllerFrame::Sample {
                wheel,
                current_a,
                speed_mps: self.setup.drive.wheel_mps_of_erpm(erpm as f32),
            },
            VescStatus::Status4 { .. } | VescStatus::Status5 { .. } => {
                ControllerFrame::Status { wheel }
            }
        })
    }

    fn receive_odrive(
        &self,
        id: u16,
        data: &[u8],
    ) -> Result<ControllerFrame, ControllerFrameError> {
        let (sender, command) = odrive::split_id(id)?;
        let wheel = self.wheel_of(u32::from(id), sender)?;
        if matches!(
            command,
            odrive::CMD_SET_INPUT_VEL | odrive::CMD_SET_INPUT_TORQUE
        ) {
            return Ok(ControllerFrame::Command { wheel });
        }
        Ok(match odrive::decode(id, data)?.1 {
            OdriveStatus::Iq { measured_a, .. } => ControllerFrame::Current {
                wheel,
                current_a: measured_a,
            },
            OdriveStatus::EncoderEstimates {
                vel_turns_per_s, ..
            } => ControllerFrame::Speed {
                wheel,
                speed_mps: self.setup.drive.wheel_mps(vel_turns_per_s),
            },
            OdriveStatus::Heartbeat { .. } => ControllerFrame::Status { wheel },
        })
    }

    /// The frame that commands wheel `wheel` (0 left, 1 right) to drive
    /// `current_a` through its motor.
    pub fn command(&self, wheel: usize, current_a: f32) -> RawFrame {
        let own = self.setup.ids[wheel.min(1)];
        let frame = match self.setup.controller {
            MotorController::Vesc => {
                let (id, data) = vesc::encode(own, VescCommand::SetCurrent(current_a));
                RawFrame::extended(id, &data)
            }
            MotorController::Odrive => {
                let torque = current_a * self.setup.torque_constant_nm_per_a;
                let (id, data, len) = odrive::encode(own, OdriveCommand::SetInputTorque(torque));
                RawFrame::standard(id, &data[..len])
            }
        };
        // The encoders build ids within their width and at most 8 bytes.
        frame.unwrap_or_else(|_| unreachable!("controller commands always fit a frame"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup(controller: MotorController) -> ControllerSetup {
        ControllerSetup {
            controller,
            ids: [12, 13],
            drive: WheelDrive {
                pole_pairs: 7.0,
                gear_ratio: 10.0,
                wheel_radius_m: 0.05,
            },
            torque_constant_nm_per_a: 0.05,
        }
    }

    fn frame(extended: bool, id: u32, data: &[u8]) -> RawFrame {
        let frame = if extended {
            RawFrame::extended(id, data)
        } else {
            RawFrame::standard(id as u16, data)
        };
        frame.unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_vesc_status_is_a_sample_of_its_wheel() {
        let link = ControllerLink::new(setup(MotorController::Vesc));
        // Controller 13 (right): 42 000 ERPM, 12.3 A.
        let mut data = [0; 8];
        data[..4].copy_from_slice(&42_000_i32.to_be_bytes());
        data[4..6].copy_from_slice(&123_i16.to_be_bytes());
        let got = link.receive(&frame(true, 0x90D, &data));
        let Ok(ControllerFrame::Sample {
            wheel: 1,
            current_a,
            speed_mps,
        }) = got
        else {
            panic!("{got:?}")
        };
        assert!((current_a - 12.3).abs() < 1e-5);
        assert!((speed_mps - core::f32::consts::PI).abs() < 1e-4);
        assert_eq!(
            link.receive(&frame(true, 0x1B0C, &[0; 8])),
            Ok(ControllerFrame::Status { wheel: 0 })
        );
        // Its own command, as a log holds it.
        let command = link.command(0, 2.5);
        assert_eq!(
            (command.id(), command.data()),
            (0x10C, &[0, 0, 0x09, 0xC4][..])
        );
        assert_eq!(
            link.receive(&command),
            Ok(ControllerFrame::Command { wheel: 0 })
        );
    }

    #[test]
    fn an_odrive_speaks_speed_and_current_apart() {
        let link = ControllerLink::new(setup(MotorController::Odrive));
        let mut encoder = [0; 8];
        encoder[4..].copy_from_slice(&100.0_f32.to_le_bytes());
        let got = link.receive(&frame(false, 0x189, &encoder));
        let Ok(ControllerFrame::Speed {
            wheel: 0,
            speed_mps,
        }) = got
        else {
            panic!("{got:?}")
        };
        assert!((speed_mps - core::f32::consts::PI).abs() < 1e-4);
        let mut iq = [0; 8];
        iq[4..].copy_from_slice(&(-3.5_f32).to_le_bytes());
        assert_eq!(
            link.receive(&frame(false, 0x194, &iq)),
            Ok(ControllerFrame::Current {
                wheel: 0,
                current_a: -3.5
            })
        );
        // 2 A at 0.05 N m/A is 0.1 N m to node 13: id 13 << 5 | 0x0E.
        let command = link.command(1, 2.0);
        assert_eq!(command.id(), 0x1AE);
        assert_eq!(command.data(), &0.1_f32.to_le_bytes());
    }

    #[test]
    fn foreign_frames_are_refused_with_the_reason() {
        let vesc = ControllerLink::new(setup(MotorController::Vesc));
        assert_eq!(
            vesc.receive(&frame(true, 0x905, &[0; 8])),
            Err(ControllerFrameError::UnknownController {
                id: 0x905,
                sender: 5
            })
        );
        assert_eq!(
            vesc.receive(&frame(false, 0x041, &[0; 8])),
            Err(ControllerFrameError::WrongIdWidth {
                id: 0x041,
                extended: false
            })
        );
        assert!(matches!(
            vesc.receive(&frame(true, 0x90C, &[0; 3])),
            Err(ControllerFrameError::WrongLength { got: 3, .. })
        ));
        let odrive = ControllerLink::new(setup(MotorController::Odrive));
        assert!(matches!(
            odrive.receive(&frame(true, 0x189, &[0; 8])),
            Err(ControllerFrameError::WrongIdWidth { extended: true, .. })
        ));
    }
}
