//! VESC CAN frames, after `vedderb/bldc` (`datatypes.h` enum `CAN_PACKET_ID`,
//! `comm/comm_can.c`): 29-bit extended ids `controller_id | packet << 8`,
//! every field big-endian.
//!
//! | packet | name | layout (bytes) | scale |
//! |---|---|---|---|
//! | 9 | `STATUS` | `0 erpm i32, 4 current i16, 6 duty i16` | current x10 (A), duty x1000 |
//! | 16 | `STATUS_4` | `0 temp_fet i16, 2 temp_motor i16, 4 current_in i16, 6 pid_pos i16` | x10 (C, C, A), x50 (deg) |
//! | 27 | `STATUS_5` | `0 tachometer i32, 4 v_in i16, 6 reserved i16` | `v_in` x10 (V) |
//! | 1 | `SET_CURRENT` | `0 current i32` | x1000 (A) |
//! | 2 | `SET_CURRENT_BRAKE` | `0 current i32` | x1000 (A) |
//! | 3 | `SET_RPM` | `0 erpm i32` | x1 |
//!
//! The status current is `mc_interface_get_tot_current_filtered`, the motor
//! current. The tachometer counts six steps per electrical turn, so a motor
//! turn is `6 * pole pairs` steps (`mcpwm_foc.c`). The status messages are
//! sent only when the controller is told to: `can_status_msgs_r1` is a
//! bitfield (bit 0 `STATUS`, bit 3 `STATUS_4`, bit 4 `STATUS_5`; default 0,
//! nothing) sent at `can_status_rate_1` Hz (default 50). `SET_CURRENT` is sent
//! with 4 bytes: the firmware reads a 6-byte one's optional off-delay field
//! in an order its own sender does not use.

use super::ControllerFrameError;

/// Largest 29-bit extended identifier.
pub const MAX_EXTENDED_ID: u32 = 0x1FFF_FFFF;
/// `CAN_PACKET_SET_CURRENT`.
pub const PACKET_SET_CURRENT: u8 = 1;
/// `CAN_PACKET_SET_CURRENT_BRAKE`.
pub const PACKET_SET_CURRENT_BRAKE: u8 = 2;
/// `CAN_PACKET_SET_RPM`.
pub const PACKET_SET_RPM: u8 = 3;
/// `CAN_PACKET_STATUS`.
pub const PACKET_STATUS: u8 = 9;
/// `CAN_PACKET_STATUS_4`.
pub const PACKET_STATUS_4: u8 = 16;
/// `CAN_PACKET_STATUS_5`.
pub const PACKET_STATUS_5: u8 = 27;

/// A status frame a VESC sends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VescStatus {
    /// `STATUS`: speed, motor current, duty.
    Status {
        /// Electrical RPM.
        erpm: i32,
        /// Motor current, A.
        current_a: f32,
        /// Duty cycle, -1 to 1.
        duty: f32,
    },
    /// `STATUS_4`: temperatures and input current.
    Status4 {
        /// MOSFET temperature, deg C.
        temp_fet_c: f32,
        /// Motor temperature, deg C.
        temp_motor_c: f32,
        /// Input (battery) current, A.
        current_in_a: f32,
        /// Position controller's position, deg.
        pid_pos_deg: f32,
    },
    /// `STATUS_5`: tachometer and input voltage.
    Status5 {
        /// Tachometer, steps (six per electrical turn).
        tachometer: i32,
        /// Input voltage, V.
        input_voltage_v: f32,
    },
}

/// A command to a VESC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VescCommand {
    /// Drive this motor current, A.
    SetCurrent(f32),
    /// Brake with this current, A (magnitude).
    SetCurrentBrake(f32),
    /// Hold this electrical RPM.
    SetRpm(f32),
}

/// The controller id and packet number of a VESC identifier.
pub fn split_id(id: u32) -> Result<(u8, u8), ControllerFrameError> {
    if id > MAX_EXTENDED_ID {
        return Err(ControllerFrameError::IdOutOfRange { id, bits: 29 });
    }
    Ok(((id & 0xFF) as u8, ((id >> 8) & 0xFF) as u8))
}

fn i16_at(data: &[u8], at: usize) -> f32 {
    f32::from(i16::from_be_bytes([data[at], data[at + 1]]))
}

fn i32_at(data: &[u8], at: usize) -> i32 {
    i32::from_be_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]])
}

/// Decodes a status frame: the sender's controller id and what it says.
pub fn decode(id: u32, data: &[u8]) -> Result<(u8, VescStatus), ControllerFrameError> {
    let (controller, packet) = split_id(id)?;
    let expected = match packet {
        PACKET_STATUS | PACKET_STATUS_4 | PACKET_STATUS_5 => 8,
        _ => {
            return Err(ControllerFrameError::UnknownCommand {
                id,
                command: packet,
            });
        }
    };
    if data.len() != expected {
        return Err(ControllerFrameError::WrongLength {
            id,
            command: packet,
            expected: expected as u8,
            got: data.len(),
        });
    }
    let status = match packet {
        PACKET_STATUS => VescStatus::Status {
            erpm: i32_at(data, 0),
            current_a: i16_at(data, 4) / 10.0,
            duty: i16_at(data, 6) / 1000.0,
        },
        PACKET_STATUS_4 => VescStatus::Status4 {
            temp_fet_c: i16_at(data, 0) / 10.0,
            temp_motor_c: i16_at(data, 2) / 10.0,
            current_in_a: i16_at(data, 4) / 10.0,
            pid_pos_deg: i16_at(data, 6) / 50.0,
        },
        _ => VescStatus::Status5 {
            tachometer: i32_at(data, 0),
            input_voltage_v: i16_at(data, 4) / 10.0,
        },
    };
    Ok((controller, status))
}

/// A value scaled to the wire's `i32`, saturating; not a number sends 0.
fn scaled_i32(value: f32, scale: f32) -> [u8; 4] {
    // `as` saturates and maps NaN to 0.
    ((value * scale) as i32).to_be_bytes()
}

/// Encodes a command to controller `controller`: its 29-bit id and 4 bytes.
pub fn encode(controller: u8, command: VescCommand) -> (u32, [u8; 4]) {
    let (packet, data) = match command {
        VescCommand::SetCurrent(a) => (PACKET_SET_CURRENT, scaled_i32(a, 1000.0)),
        VescCommand::SetCurrentBrake(a) => (PACKET_SET_CURRENT_BRAKE, scaled_i32(a.abs(), 1000.0)),
        VescCommand::SetRpm(erpm) => (PACKET_SET_RPM, scaled_i32(erpm, 1.0)),
    };
    (u32::from(controller) | u32::from(packet) << 8, data)
}

/// The wire value of a firmware float: C's `(int16_t)(value * scale)`
/// truncates toward zero, as Rust's `as` does (saturating).
fn firmware_i16(value: f32, scale: f32) -> [u8; 2] {
    ((value * scale) as i16).to_be_bytes()
}

/// Encodes a status frame as the firmware sends it (`comm_can.c`,
/// `send_status1` and the like): its 29-bit id and 8 bytes.
pub fn encode_status(controller: u8, status: &VescStatus) -> (u32, [u8; 8]) {
    let mut data = [0; 8];
    let packet = match *status {
        VescStatus::Status {
            erpm,
            current_a,
            duty,
        } => {
            data[..4].copy_from_slice(&erpm.to_be_bytes());
            data[4..6].copy_from_slice(&firmware_i16(current_a, 10.0));
            data[6..].copy_from_slice(&firmware_i16(duty, 1000.0));
            PACKET_STATUS
        }
        VescStatus::Status4 {
            temp_fet_c,
            temp_motor_c,
            current_in_a,
            pid_pos_deg,
        } => {
            data[..2].copy_from_slice(&firmware_i16(temp_fet_c, 10.0));
            data[2..4].copy_from_slice(&firmware_i16(temp_motor_c, 10.0));
            data[4..6].copy_from_slice(&firmware_i16(current_in_a, 10.0));
            data[6..].copy_from_slice(&firmware_i16(pid_pos_deg, 50.0));
            PACKET_STATUS_4
        }
        VescStatus::Status5 {
            tachometer,
            input_voltage_v,
        } => {
            data[..4].copy_from_slice(&tachometer.to_be_bytes());
            data[4..6].copy_from_slice(&firmware_i16(input_voltage_v, 10.0));
            PACKET_STATUS_5
        }
    };
    (u32::from(controller) | u32::from(packet) << 8, data)
}

/// Decodes a command as the firmware reads it (`comm_can.c`,
/// `decode_msg`): the addressee's controller id and the command. Only the
/// 4-byte current field is read, as the firmware does first.
pub fn decode_command(id: u32, data: &[u8]) -> Result<(u8, VescCommand), ControllerFrameError> {
    let (controller, packet) = split_id(id)?;
    if !matches!(
        packet,
        PACKET_SET_CURRENT | PACKET_SET_CURRENT_BRAKE | PACKET_SET_RPM
    ) {
        return Err(ControllerFrameError::UnknownCommand {
            id,
            command: packet,
        });
    }
    if data.len() < 4 {
        return Err(ControllerFrameError::WrongLength {
            id,
            command: packet,
            expected: 4,
            got: data.len(),
        });
    }
    let value = i32_at(data, 0) as f32;
    let command = match packet {
        PACKET_SET_CURRENT => VescCommand::SetCurrent(value / 1000.0),
        PACKET_SET_CURRENT_BRAKE => VescCommand::SetCurrentBrake(value / 1000.0),
        _ => VescCommand::SetRpm(value),
    };
    Ok((controller, command))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_frame_reads_as_the_firmware_wrote_it() {
        // Controller 12 sends STATUS: id 12 | 9 << 8 = 0x90C. ERPM -20000 is
        // 0xFFFFB1E0; 12.3 A x10 = 123 = 0x007B; duty -0.5 x1000 = -500 = 0xFE0C.
        let data = [0xFF, 0xFF, 0xB1, 0xE0, 0x00, 0x7B, 0xFE, 0x0C];
        let (controller, status) = decode(0x90C, &data).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(controller, 12);
        let VescStatus::Status {
            erpm,
            current_a,
            duty,
        } = status
        else {
            panic!("{status:?}")
        };
        assert_eq!(erpm, -20_000);
        assert!((current_a - 12.3).abs() < 1e-5 && (duty + 0.5).abs() < 1e-6);
    }

    #[test]
    fn status_5_carries_the_tachometer_and_the_input_voltage() {
        // Controller 1, packet 27: id 0x1B01. Tachometer 420 = 0x000001A4,
        // 24.8 V x10 = 248 = 0x00F8.
        let data = [0x00, 0x00, 0x01, 0xA4, 0x00, 0xF8, 0x00, 0x00];
        let (_, status) = decode(0x1B01, &data).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            status,
            VescStatus::Status5 {
                tachometer: 420,
                input_voltage_v: 24.8
            }
        );
    }

    #[test]
    fn bad_frames_are_named_and_refused() {
        assert_eq!(
            decode(0x90C, &[0; 6]),
            Err(ControllerFrameError::WrongLength {
                id: 0x90C,
                command: 9,
                expected: 8,
                got: 6
            })
        );
        assert_eq!(
            decode(0x0E0C, &[0; 8]),
            Err(ControllerFrameError::UnknownCommand {
                id: 0x0E0C,
                command: 14
            })
        );
        assert!(matches!(
            decode(0x2000_0000, &[0; 8]),
            Err(ControllerFrameError::IdOutOfRange { bits: 29, .. })
        ));
        let message = decode(0x90C, &[0; 2]).err().map(|e| e.to_string());
        assert_eq!(
            message.as_deref(),
            Some("CAN id 0x90c: command 9 carries 8 bytes, got 2")
        );
    }

    #[test]
    fn status_frames_encode_as_the_firmware_truncates_and_read_back() {
        // 12.39 A x10 is 123.9, which C's cast truncates to 123; -0.5006
        // duty x1000 to -500.
        let (id, data) = encode_status(
            12,
            &VescStatus::Status {
                erpm: -20_000,
                current_a: 12.39,
                duty: -0.5006,
            },
        );
        assert_eq!(id, 0x90C);
        assert_eq!(data, [0xFF, 0xFF, 0xB1, 0xE0, 0x00, 0x7B, 0xFE, 0x0C]);
        let status = VescStatus::Status5 {
            tachometer: 420,
            input_voltage_v: 24.8,
        };
        let (id, data) = encode_status(1, &status);
        assert_eq!(decode(id, &data), Ok((1, status)));
        let (id, data) = encode(3, VescCommand::SetCurrent(-5.5));
        assert_eq!(
            decode_command(id, &data),
            Ok((3, VescCommand::SetCurrent(-5.5)))
        );
        assert!(matches!(
            decode_command(0x103, &[0; 2]),
            Err(ControllerFrameError::WrongLength { got: 2, .. })
        ));
    }

    #[test]
    fn commands_are_scaled_big_endian_and_saturate() {
        // SET_CURRENT 5.5 A to controller 3: id 3 | 1 << 8 = 0x103, 5500 =
        // 0x0000157C.
        assert_eq!(
            encode(3, VescCommand::SetCurrent(5.5)),
            (0x103, [0x00, 0x00, 0x15, 0x7C])
        );
        // A braking current is a magnitude: -2 A brakes with 2000 = 0x07D0.
        assert_eq!(
            encode(3, VescCommand::SetCurrentBrake(-2.0)),
            (0x203, [0x00, 0x00, 0x07, 0xD0])
        );
        assert_eq!(
            encode(3, VescCommand::SetRpm(-1.0)),
            (0x303, [0xFF, 0xFF, 0xFF, 0xFF])
        );
        assert_eq!(encode(3, VescCommand::SetCurrent(f32::NAN)).1, [0; 4]);
        assert_eq!(
            encode(3, VescCommand::SetCurrent(1e12)).1,
            i32::MAX.to_be_bytes()
        );
    }
}
