//! The fixed-layout CAN messages: wheel state, event status, reference, mode
//! and heartbeat, with their conversions from and to physical units.
//!
//! Every multi-byte field is little-endian. Conversions to the wire saturate
//! at the field's range (Rust's float-to-int `as` saturates and maps NaN to 0),
//! so a wild value reads as the extreme, never as a wrapped opposite sign.

use serde::{Deserialize, Serialize};

use super::{CanError, CanFrame};
use crate::events::{Action, EventKind, Level, Phase, WheelEvent};
use crate::observer::WheelState;

/// A 0..1 share as a byte: 0 is 0, 255 is 1; outside values saturate.
fn unit_to_u8(share: f32) -> u8 {
    (share.clamp(0.0, 1.0) * 255.0).round() as u8
}

fn u8_to_unit(byte: u8) -> f32 {
    f32::from(byte) / 255.0
}

/// `value * scale` rounded into an `i16`, saturating (NaN becomes 0).
fn scaled_i16(value: f32, scale: f32) -> i16 {
    (value * scale).round() as i16
}

/// `value * scale` rounded into a `u16`, saturating (negatives and NaN become 0).
fn scaled_u16(value: f32, scale: f32) -> u16 {
    (value * scale).round() as u16
}

/// Decimated state of one wheel, node -> main, `can_state_rate_hz` per node.
///
/// Layout (8 bytes): `speed_mmps: i16, current_10ma: i16, state: u8,
/// tcs_index_u8: u8, seq: u8, flags: u8`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WheelStateFrame {
    /// Filtered wheel speed in mm/s (±32.767 m/s).
    pub speed_mmps: i16,
    /// Motor current in units of 10 mA (±327.67 A).
    pub current_10ma: i16,
    /// Friction state from the slip observer.
    pub state: WheelState,
    /// Friction (TCS) index times 255.
    pub tcs_index_u8: u8,
    /// Per-node counter, wrapping, so the main can count lost frames.
    pub seq: u8,
    /// `FLAG_*` bits; unassigned bits are carried through untouched.
    pub flags: u8,
}

impl WheelStateFrame {
    /// Wire length in bytes.
    pub const LEN: u8 = 8;
    /// Flag bit: traction control acts on this wheel.
    pub const FLAG_TRACTION_CONTROL: u8 = 1 << 0;
    /// Flag bit: the motor current is being limited.
    pub const FLAG_CURRENT_LIMITED: u8 = 1 << 1;
    /// Flag bit: the motor is stopped.
    pub const FLAG_MOTOR_STOPPED: u8 = 1 << 2;

    /// A frame from physical units, saturating each at its wire range; the
    /// flags start clear.
    pub fn from_physical(speed_mps: f32, current_a: f32, state: WheelState, tcs_index: f32, seq: u8) -> Self {
        Self {
            speed_mmps: scaled_i16(speed_mps, 1000.0),
            current_10ma: scaled_i16(current_a, 100.0),
            state,
            tcs_index_u8: unit_to_u8(tcs_index),
            seq,
            flags: 0,
        }
    }

    /// The same frame with the three known flags set from booleans (other
    /// bits kept).
    #[must_use]
    pub fn with_flags(mut self, traction_control: bool, current_limited: bool, motor_stopped: bool) -> Self {
        let known = Self::FLAG_TRACTION_CONTROL | Self::FLAG_CURRENT_LIMITED | Self::FLAG_MOTOR_STOPPED;
        self.flags &= !known;
        if traction_control {
            self.flags |= Self::FLAG_TRACTION_CONTROL;
        }
        if current_limited {
            self.flags |= Self::FLAG_CURRENT_LIMITED;
        }
        if motor_stopped {
            self.flags |= Self::FLAG_MOTOR_STOPPED;
        }
        self
    }

    /// Wheel speed in m/s.
    pub fn speed_mps(&self) -> f32 {
        f32::from(self.speed_mmps) / 1000.0
    }

    /// Motor current in A.
    pub fn current_a(&self) -> f32 {
        f32::from(self.current_10ma) / 100.0
    }

    /// Friction index, 0 to 1.
    pub fn tcs_index(&self) -> f32 {
        u8_to_unit(self.tcs_index_u8)
    }

    /// Whether traction control acts on this wheel.
    pub fn traction_control_active(&self) -> bool {
        self.flags & Self::FLAG_TRACTION_CONTROL != 0
    }

    /// Whether the motor current is being limited.
    pub fn current_limited(&self) -> bool {
        self.flags & Self::FLAG_CURRENT_LIMITED != 0
    }

    /// Whether the motor is stopped.
    pub fn motor_stopped(&self) -> bool {
        self.flags & Self::FLAG_MOTOR_STOPPED != 0
    }

    pub(super) fn encode(&self, id: u16) -> CanFrame {
        let [s0, s1] = self.speed_mmps.to_le_bytes();
        let [c0, c1] = self.current_10ma.to_le_bytes();
        CanFrame::from_payload(
            id,
            [s0, s1, c0, c1, self.state.code(), self.tcs_index_u8, self.seq, self.flags],
        )
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[s0, s1, c0, c1, state, tcs_index_u8, seq, flags] = data else {
            return Err(CanError::wrong_length("wheel_state", Self::LEN, data));
        };
        Ok(Self {
            speed_mmps: i16::from_le_bytes([s0, s1]),
            current_10ma: i16::from_le_bytes([c0, c1]),
            state: WheelState::from_code(state).ok_or(CanError::OutOfRange {
                field: "wheel_state.state",
                value: u32::from(state),
            })?,
            tcs_index_u8,
            seq,
            flags,
        })
    }
}

/// One event start or end, node -> main, sent as it happens. Most urgent
/// message on the bus (paper fig. 3, *Event Status*).
///
/// Layout (8 bytes): `kind: u8, phase_level: u8 (bit0 end, bit1 global, other
/// bits 0), action: u8, severity_u8: u8, seq: u16, duration_ms: u16`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventStatusFrame {
    /// What happened.
    pub kind: EventKind,
    /// Start or end.
    pub phase: Phase,
    /// Wheel or robot level.
    pub level: Level,
    /// What the control does.
    pub action: Action,
    /// Severity times 255.
    pub severity_u8: u8,
    /// Per-node event counter, wrapping; a gap means a lost frame.
    pub seq: u16,
    /// Event length in ms (0 at start), saturating at 65535.
    pub duration_ms: u16,
}

impl EventStatusFrame {
    /// Wire length in bytes.
    pub const LEN: u8 = 8;
    const PHASE_END: u8 = 1 << 0;
    const LEVEL_GLOBAL: u8 = 1 << 1;

    /// The frame for a detected event, with this node's event counter.
    pub fn from_event(event: &WheelEvent, seq: u16) -> Self {
        Self {
            kind: event.kind,
            phase: event.phase,
            level: event.level,
            action: event.action,
            severity_u8: unit_to_u8(event.severity),
            seq,
            duration_ms: scaled_u16(event.duration_ms, 1.0),
        }
    }

    /// The event back, with severity and duration as quantised on the wire.
    pub fn to_event(&self) -> WheelEvent {
        WheelEvent {
            kind: self.kind,
            phase: self.phase,
            level: self.level,
            action: self.action,
            severity: self.severity(),
            duration_ms: f32::from(self.duration_ms),
        }
    }

    /// Severity, 0 to 1.
    pub fn severity(&self) -> f32 {
        u8_to_unit(self.severity_u8)
    }

    pub(super) fn encode(&self, id: u16) -> CanFrame {
        let mut phase_level = 0;
        if self.phase == Phase::End {
            phase_level |= Self::PHASE_END;
        }
        if self.level == Level::Global {
            phase_level |= Self::LEVEL_GLOBAL;
        }
        let [q0, q1] = self.seq.to_le_bytes();
        let [d0, d1] = self.duration_ms.to_le_bytes();
        CanFrame::from_payload(
            id,
            [self.kind.code(), phase_level, self.action.code(), self.severity_u8, q0, q1, d0, d1],
        )
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[kind, phase_level, action, severity_u8, q0, q1, d0, d1] = data else {
            return Err(CanError::wrong_length("event_status", Self::LEN, data));
        };
        if phase_level & !(Self::PHASE_END | Self::LEVEL_GLOBAL) != 0 {
            return Err(CanError::OutOfRange {
                field: "event_status.phase_level",
                value: u32::from(phase_level),
            });
        }
        Ok(Self {
            kind: EventKind::from_code(kind).ok_or(CanError::OutOfRange {
                field: "event_status.kind",
                value: u32::from(kind),
            })?,
            phase: if phase_level & Self::PHASE_END == 0 {
                Phase::Start
            } else {
                Phase::End
            },
            level: if phase_level & Self::LEVEL_GLOBAL == 0 {
                Level::Local
            } else {
                Level::Global
            },
            action: Action::from_code(action).ok_or(CanError::OutOfRange {
                field: "event_status.action",
                value: u32::from(action),
            })?,
            severity_u8,
            seq: u16::from_le_bytes([q0, q1]),
            duration_ms: u16::from_le_bytes([d0, d1]),
        })
    }
}

impl From<EventStatusFrame> for WheelEvent {
    fn from(frame: EventStatusFrame) -> Self {
        frame.to_event()
    }
}

/// The wheel's reference, main -> node, every control period of the main
/// (200 Hz). Its arrival is also the node's proof that the main is alive.
///
/// Layout (5 bytes): `ref_mmps: i16, accel_limit_cmps2: u16, seq: u8`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReferenceCommand {
    /// Speed reference in mm/s (±32.767 m/s).
    pub ref_mmps: i16,
    /// Acceleration limit in cm/s^2 (0 to 655.35 m/s^2); 0 leaves the node's
    /// own adaptive limit in force.
    pub accel_limit_cmps2: u16,
    /// Per-node counter, wrapping.
    pub seq: u8,
}

impl ReferenceCommand {
    /// Wire length in bytes.
    pub const LEN: u8 = 5;

    /// A command from physical units, saturating (a negative limit becomes 0).
    pub fn from_physical(ref_mps: f32, accel_limit_mps2: f32, seq: u8) -> Self {
        Self {
            ref_mmps: scaled_i16(ref_mps, 1000.0),
            accel_limit_cmps2: scaled_u16(accel_limit_mps2, 100.0),
            seq,
        }
    }

    /// Speed reference in m/s.
    pub fn ref_mps(&self) -> f32 {
        f32::from(self.ref_mmps) / 1000.0
    }

    /// Acceleration limit in m/s^2 (0: the node's own limit).
    pub fn accel_limit_mps2(&self) -> f32 {
        f32::from(self.accel_limit_cmps2) / 100.0
    }

    pub(super) fn encode(&self, id: u16) -> CanFrame {
        let [r0, r1] = self.ref_mmps.to_le_bytes();
        let [a0, a1] = self.accel_limit_cmps2.to_le_bytes();
        CanFrame::from_payload(id, [r0, r1, a0, a1, self.seq])
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[r0, r1, a0, a1, seq] = data else {
            return Err(CanError::wrong_length("reference", Self::LEN, data));
        };
        Ok(Self {
            ref_mmps: i16::from_le_bytes([r0, r1]),
            accel_limit_cmps2: u16::from_le_bytes([a0, a1]),
            seq,
        })
    }
}

/// How the node drives its motor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    /// Power stage off: the wheel coasts.
    Off,
    /// Closed-loop speed control on the reference.
    Speed,
    /// Current (torque) control.
    Current,
    /// Brake to standstill and hold.
    Stop,
}

impl DriveMode {
    /// All modes, in wire order.
    pub const ALL: [Self; 4] = [Self::Off, Self::Speed, Self::Current, Self::Stop];

    /// Wire code.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`DriveMode::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }
}

/// Drive mode and traction control switch, main -> node, on change.
///
/// Layout (2 bytes): `mode: u8, traction_control: u8 (0 or 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeCommand {
    /// How to drive the motor.
    pub mode: DriveMode,
    /// Whether local traction control acts (otherwise it only observes).
    pub traction_control: bool,
}

impl ModeCommand {
    /// Wire length in bytes.
    pub const LEN: u8 = 2;

    pub(super) fn encode(&self, id: u16) -> CanFrame {
        CanFrame::from_payload(id, [self.mode.code(), u8::from(self.traction_control)])
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[mode, traction_control] = data else {
            return Err(CanError::wrong_length("mode", Self::LEN, data));
        };
        Ok(Self {
            mode: DriveMode::from_code(mode).ok_or(CanError::OutOfRange {
                field: "mode.mode",
                value: u32::from(mode),
            })?,
            traction_control: match traction_control {
                0 => false,
                1 => true,
                other => {
                    return Err(CanError::OutOfRange {
                        field: "mode.traction_control",
                        value: u32::from(other),
                    });
                }
            },
        })
    }
}

/// Node liveness and health, node -> main, 10 Hz. Least urgent.
///
/// Layout (8 bytes): `uptime_ms: u32, error_flags: u16, thresholds_version: u16`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Heartbeat {
    /// Time since the node booted in ms, wrapping after 49.7 days; a drop
    /// means the node rebooted.
    pub uptime_ms: u32,
    /// `ERROR_*` bits; unassigned bits are carried through untouched.
    pub error_flags: u16,
    /// Low 16 bits of the thresholds version the node runs.
    pub thresholds_version: u16,
}

impl Heartbeat {
    /// Wire length in bytes.
    pub const LEN: u8 = 8;
    /// Error bit: no reference arrived within the node's timeout; it stopped.
    pub const ERROR_REFERENCE_TIMEOUT: u16 = 1 << 0;
    /// Error bit: the hardware over-current trip fired.
    pub const ERROR_OVERCURRENT: u16 = 1 << 1;
    /// Error bit: the encoder signal is implausible.
    pub const ERROR_ENCODER: u16 = 1 << 2;
    /// Error bit: the power stage is too hot.
    pub const ERROR_OVERTEMPERATURE: u16 = 1 << 3;
    /// Error bit: the supply voltage is too low.
    pub const ERROR_UNDERVOLTAGE: u16 = 1 << 4;
    /// Error bit: the node's CAN receive buffer overran.
    pub const ERROR_CAN_OVERRUN: u16 = 1 << 5;

    /// A heartbeat carrying the low 16 bits of the full thresholds version.
    pub fn new(uptime_ms: u32, error_flags: u16, thresholds_version: u32) -> Self {
        Self {
            uptime_ms,
            error_flags,
            thresholds_version: thresholds_version as u16,
        }
    }

    /// Whether the node runs `version` (compared on its low 16 bits).
    pub fn runs_thresholds_version(&self, version: u32) -> bool {
        self.thresholds_version == version as u16
    }

    pub(super) fn encode(&self, id: u16) -> CanFrame {
        let [u0, u1, u2, u3] = self.uptime_ms.to_le_bytes();
        let [e0, e1] = self.error_flags.to_le_bytes();
        let [v0, v1] = self.thresholds_version.to_le_bytes();
        CanFrame::from_payload(id, [u0, u1, u2, u3, e0, e1, v0, v1])
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[u0, u1, u2, u3, e0, e1, v0, v1] = data else {
            return Err(CanError::wrong_length("heartbeat", Self::LEN, data));
        };
        Ok(Self {
            uptime_ms: u32::from_le_bytes([u0, u1, u2, u3]),
            error_flags: u16::from_le_bytes([e0, e1]),
            thresholds_version: u16::from_le_bytes([v0, v1]),
        })
    }
}
