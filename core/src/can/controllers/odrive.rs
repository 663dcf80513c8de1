//! `ODrive` `CANSimple` frames, after `odriverobotics/ODrive`
//! (`docs/figures/can-protocol.csv`, `Firmware/communication/can/can_simple.cpp`):
//! 11-bit ids `node_id << 5 | command` (6-bit node, 5-bit command), every
//! field little-endian.
//!
//! | command | name | layout (bytes) |
//! |---|---|---|
//! | 0x001 | `Heartbeat` | `0 axis_error u32, 4 axis_state u8, 5 motor/encoder/controller error flags, 7 trajectory done` |
//! | 0x009 | `Get_Encoder_Estimates` | `0 pos f32 (turns), 4 vel f32 (turns/s)` |
//! | 0x014 | `Get_Iq` | `0 iq_setpoint f32 (A), 4 iq_measured f32 (A)` |
//! | 0x00D | `Set_Input_Vel` | `0 vel f32 (turns/s), 4 torque_ff f32 (N m)` |
//! | 0x00E | `Set_Input_Torque` | `0 torque f32 (N m)` |
//!
//! Positions and speeds are of the motor (before any gear). The cyclic
//! messages are sent every `axis.config.can.encoder_rate_ms` and
//! `iq_rate_ms` (0: not sent; `iq_rate_ms` exists from firmware 0.5.6),
//! the heartbeat every `heartbeat_rate_ms`.

use super::ControllerFrameError;

/// Largest 11-bit identifier.
pub const MAX_STANDARD_ID: u16 = 0x7FF;
/// `MSG_ODRIVE_HEARTBEAT`.
pub const CMD_HEARTBEAT: u8 = 0x01;
/// `MSG_GET_ENCODER_ESTIMATES`.
pub const CMD_GET_ENCODER_ESTIMATES: u8 = 0x09;
/// `MSG_SET_INPUT_VEL`.
pub const CMD_SET_INPUT_VEL: u8 = 0x0D;
/// `MSG_SET_INPUT_TORQUE`.
pub const CMD_SET_INPUT_TORQUE: u8 = 0x0E;
/// `MSG_GET_IQ`.
pub const CMD_GET_IQ: u8 = 0x14;

/// A cyclic frame an `ODrive` axis sends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdriveStatus {
    /// Heartbeat: the axis's error bits and state.
    Heartbeat {
        /// `axis.error` bits (0: none).
        axis_error: u32,
        /// `axis.current_state` (8: closed-loop control).
        axis_state: u8,
    },
    /// Motor position and speed.
    EncoderEstimates {
        /// Position, motor turns.
        pos_turns: f32,
        /// Speed, motor turns/s.
        vel_turns_per_s: f32,
    },
    /// Torque-producing current.
    Iq {
        /// Commanded, A.
        setpoint_a: f32,
        /// Measured, A.
        measured_a: f32,
    },
}

/// A command to an `ODrive` axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OdriveCommand {
    /// Hold this motor speed, turns/s, with a torque feed-forward, N m.
    SetInputVel {
        /// Motor speed, turns/s.
        vel_turns_per_s: f32,
        /// Torque feed-forward, N m.
        torque_ff_nm: f32,
    },
    /// Drive this motor torque, N m.
    SetInputTorque(f32),
}

/// The node id and command of an `ODrive` identifier.
pub fn split_id(id: u16) -> Result<(u8, u8), ControllerFrameError> {
    if id > MAX_STANDARD_ID {
        return Err(ControllerFrameError::IdOutOfRange {
            id: u32::from(id),
            bits: 11,
        });
    }
    Ok(((id >> 5) as u8, (id & 0x1F) as u8))
}

fn f32_at(data: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]])
}

/// Decodes a cyclic frame: the sender's node id and what it says.
pub fn decode(id: u16, data: &[u8]) -> Result<(u8, OdriveStatus), ControllerFrameError> {
    let (node, command) = split_id(id)?;
    if !matches!(
        command,
        CMD_HEARTBEAT | CMD_GET_ENCODER_ESTIMATES | CMD_GET_IQ
    ) {
        return Err(ControllerFrameError::UnknownCommand {
            id: u32::from(id),
            command,
        });
    }
    if data.len() != 8 {
        return Err(ControllerFrameError::WrongLength {
            id: u32::from(id),
            command,
            expected: 8,
            got: data.len(),
        });
    }
    let status = match command {
        CMD_HEARTBEAT => OdriveStatus::Heartbeat {
            axis_error: u32::from_le_bytes([data[0], data[1], data[2], data[3]]),
            axis_state: data[4],
        },
        CMD_GET_ENCODER_ESTIMATES => OdriveStatus::EncoderEstimates {
            pos_turns: f32_at(data, 0),
            vel_turns_per_s: f32_at(data, 4),
        },
        _ => OdriveStatus::Iq {
            setpoint_a: f32_at(data, 0),
            measured_a: f32_at(data, 4),
        },
    };
    Ok((node, status))
}

/// Encodes a command to axis `node` (0 to 63): its 11-bit id and data.
pub fn encode(node: u8, command: OdriveCommand) -> (u16, [u8; 8], usize) {
    let id = |cmd: u8| u16::from(node & 0x3F) << 5 | u16::from(cmd);
    let mut data = [0; 8];
    match command {
        OdriveCommand::SetInputVel {
            vel_turns_per_s,
            torque_ff_nm,
        } => {
            data[..4].copy_from_slice(&vel_turns_per_s.to_le_bytes());
            data[4..].copy_from_slice(&torque_ff_nm.to_le_bytes());
            (id(CMD_SET_INPUT_VEL), data, 8)
        }
        OdriveCommand::SetInputTorque(nm) => {
            data[..4].copy_from_slice(&nm.to_le_bytes());
            (id(CMD_SET_INPUT_TORQUE), data, 4)
        }
    }
}

/// Encodes a cyclic frame as the firmware sends it (`can_simple.cpp`):
/// its 11-bit id and 8 bytes.
pub fn encode_status(node: u8, status: &OdriveStatus) -> (u16, [u8; 8]) {
    let mut data = [0; 8];
    let command = match *status {
        OdriveStatus::Heartbeat {
            axis_error,
            axis_state,
        } => {
            data[..4].copy_from_slice(&axis_error.to_le_bytes());
            data[4] = axis_state;
            CMD_HEARTBEAT
        }
        OdriveStatus::EncoderEstimates {
            pos_turns,
            vel_turns_per_s,
        } => {
            data[..4].copy_from_slice(&pos_turns.to_le_bytes());
            data[4..].copy_from_slice(&vel_turns_per_s.to_le_bytes());
            CMD_GET_ENCODER_ESTIMATES
        }
        OdriveStatus::Iq {
            setpoint_a,
            measured_a,
        } => {
            data[..4].copy_from_slice(&setpoint_a.to_le_bytes());
            data[4..].copy_from_slice(&measured_a.to_le_bytes());
            CMD_GET_IQ
        }
    };
    (u16::from(node & 0x3F) << 5 | u16::from(command), data)
}

/// Decodes a command as the firmware reads it: the addressee's node id
/// and the command.
pub fn decode_command(id: u16, data: &[u8]) -> Result<(u8, OdriveCommand), ControllerFrameError> {
    let (node, command) = split_id(id)?;
    let expected = match command {
        CMD_SET_INPUT_VEL => 8,
        CMD_SET_INPUT_TORQUE => 4,
        _ => {
            return Err(ControllerFrameError::UnknownCommand {
                id: u32::from(id),
                command,
            });
        }
    };
    if data.len() < expected {
        return Err(ControllerFrameError::WrongLength {
            id: u32::from(id),
            command,
            expected: expected as u8,
            got: data.len(),
        });
    }
    let decoded = if command == CMD_SET_INPUT_VEL {
        OdriveCommand::SetInputVel {
            vel_turns_per_s: f32_at(data, 0),
            torque_ff_nm: f32_at(data, 4),
        }
    } else {
        OdriveCommand::SetInputTorque(f32_at(data, 0))
    };
    Ok((node, decoded))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoder_estimates_read_as_the_firmware_wrote_them() {
        // Node 3's Get_Encoder_Estimates: id 3 << 5 | 0x09 = 0x069. 1.5 turns
        // is 0x3FC00000, -20 turns/s 0xC1A00000, both little-endian.
        let data = [0x00, 0x00, 0xC0, 0x3F, 0x00, 0x00, 0xA0, 0xC1];
        assert_eq!(
            decode(0x069, &data),
            Ok((
                3,
                OdriveStatus::EncoderEstimates {
                    pos_turns: 1.5,
                    vel_turns_per_s: -20.0
                }
            ))
        );
    }

    #[test]
    fn iq_and_heartbeat() {
        // Node 1's Get_Iq (0x034): setpoint 2.0 A (0x40000000), measured
        // 1.75 A (0x3FE00000).
        let data = [0, 0, 0, 0x40, 0, 0, 0xE0, 0x3F];
        assert_eq!(
            decode(0x034, &data),
            Ok((
                1,
                OdriveStatus::Iq {
                    setpoint_a: 2.0,
                    measured_a: 1.75
                }
            ))
        );
        // Node 1's heartbeat (0x021): no error, state 8 (closed loop).
        assert_eq!(
            decode(0x021, &[0, 0, 0, 0, 8, 0, 0, 0]),
            Ok((
                1,
                OdriveStatus::Heartbeat {
                    axis_error: 0,
                    axis_state: 8
                }
            ))
        );
    }

    #[test]
    fn bad_frames_are_named_and_refused() {
        assert!(matches!(
            decode(0x069, &[0; 4]),
            Err(ControllerFrameError::WrongLength { got: 4, .. })
        ));
        // Get_Encoder_Count (0x00A) is not read here.
        assert_eq!(
            decode(0x06A, &[0; 8]),
            Err(ControllerFrameError::UnknownCommand {
                id: 0x06A,
                command: 0x0A
            })
        );
        assert!(matches!(
            decode(0x800, &[0; 8]),
            Err(ControllerFrameError::IdOutOfRange { bits: 11, .. })
        ));
    }

    #[test]
    fn cyclic_frames_and_commands_round_trip() {
        let status = OdriveStatus::EncoderEstimates {
            pos_turns: 1.5,
            vel_turns_per_s: -20.0,
        };
        let (id, data) = encode_status(3, &status);
        assert_eq!(id, 0x069);
        assert_eq!(decode(id, &data), Ok((3, status)));
        let (id, data, len) = encode(2, OdriveCommand::SetInputTorque(0.5));
        assert_eq!(
            decode_command(id, &data[..len]),
            Ok((2, OdriveCommand::SetInputTorque(0.5)))
        );
        assert!(matches!(
            decode_command(0x04D, &[0; 4]),
            Err(ControllerFrameError::WrongLength { expected: 8, .. })
        ));
    }

    #[test]
    fn commands_are_little_endian_floats() {
        // Set_Input_Torque 0.5 N m to node 2: id 2 << 5 | 0x0E = 0x04E,
        // 0x3F000000.
        let (id, data, len) = encode(2, OdriveCommand::SetInputTorque(0.5));
        assert_eq!((id, &data[..len]), (0x04E, &[0, 0, 0, 0x3F][..]));
        let (id, data, len) = encode(
            2,
            OdriveCommand::SetInputVel {
                vel_turns_per_s: 1.5,
                torque_ff_nm: -20.0,
            },
        );
        assert_eq!(id, 0x04D);
        assert_eq!(&data[..len], &[0, 0, 0xC0, 0x3F, 0, 0, 0xA0, 0xC1]);
    }
}
