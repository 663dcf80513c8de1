//! The fixed-layout CAN messages: wheel state, event status, reference, mode
//! and heartbeat, with their conversions from and to physical units.
//!
//! Every multi-byte field is little-endian. Conversions to the wire saturate
//! at the field's range (Rust's float-to-int `as` saturates and maps NaN to 0),
//! so a wild value reads as the extreme, never as a wrapped opposite sign.

#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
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
    pub fn from_physical(
        speed_mps: f32,
        current_a: f32,
        state: WheelState,
        tcs_index: f32,
        seq: u8,
    ) -> Self {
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
    pub fn with_flags(
        mut self,
        traction_control: bool,
        current_limited: bool,
        motor_stopped: bool,
    ) -> Self {
        let known =
            Self::FLAG_TRACTION_CONTROL | Self::FLAG_CURRENT_LIMITED | Self::FLAG_MOTOR_STOPPED;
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

    pub(super) fn encode(self, id: u16) -> CanFrame {
        let [s0, s1] = self.speed_mmps.to_le_bytes();
        let [c0, c1] = self.current_10ma.to_le_bytes();
        CanFrame::from_payload(
            id,
            [
                s0,
                s1,
                c0,
                c1,
                self.state.code(),
                self.tcs_index_u8,
                self.seq,
                self.flags,
            ],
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

    pub(super) fn encode(self, id: u16) -> CanFrame {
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
            [
                self.kind.code(),
                phase_level,
                self.action.code(),
                self.severity_u8,
                q0,
                q1,
                d0,
                d1,
            ],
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

    pub(super) fn encode(self, id: u16) -> CanFrame {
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

    pub(super) fn encode(self, id: u16) -> CanFrame {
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

    pub(super) fn encode(self, id: u16) -> CanFrame {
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

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn wheel_state_from_physical_rounds_and_saturates() {
        let frame = WheelStateFrame::from_physical(1.2344, -2.496, WheelState::Braking, 0.5, 3);
        assert_eq!(
            (frame.speed_mmps, frame.current_10ma, frame.tcs_index_u8),
            (1234, -250, 128)
        );
        assert_eq!(frame.speed_mps(), 1.234);
        assert_eq!(frame.current_a(), -2.5);
        assert_eq!(frame.flags, 0);
        // Saturation, never a wrapped sign.
        let wild = WheelStateFrame::from_physical(100.0, -1000.0, WheelState::Steady, 7.0, 0);
        assert_eq!(
            (wild.speed_mmps, wild.current_10ma, wild.tcs_index_u8),
            (i16::MAX, i16::MIN, 255)
        );
        let wild =
            WheelStateFrame::from_physical(-100.0, f32::INFINITY, WheelState::Steady, -1.0, 0);
        assert_eq!(
            (wild.speed_mmps, wild.current_10ma, wild.tcs_index_u8),
            (i16::MIN, i16::MAX, 0)
        );
        let nan =
            WheelStateFrame::from_physical(f32::NAN, f32::NAN, WheelState::Steady, f32::NAN, 0);
        assert_eq!(
            (nan.speed_mmps, nan.current_10ma, nan.tcs_index_u8),
            (0, 0, 0)
        );
    }

    #[test]
    fn wheel_state_flags() {
        let frame = WheelStateFrame::from_physical(0.0, 0.0, WheelState::Steady, 0.0, 0);
        let flagged = frame.with_flags(true, false, true);
        assert_eq!(flagged.flags, 0b101);
        assert!(
            flagged.traction_control_active()
                && !flagged.current_limited()
                && flagged.motor_stopped()
        );
        let reserved = WheelStateFrame {
            flags: 0xF0,
            ..frame
        }
        .with_flags(false, true, false);
        assert_eq!(reserved.flags, 0xF2, "unassigned bits are kept");
        assert_eq!(reserved.with_flags(false, false, false).flags, 0xF0);
    }

    #[test]
    fn event_status_from_and_to_wheel_event() {
        let event = WheelEvent {
            kind: EventKind::WheelLifted,
            phase: Phase::End,
            level: Level::Global,
            action: Action::StopMotor,
            severity: 0.8,
            duration_ms: 321.4,
        };
        let frame = EventStatusFrame::from_event(&event, 41);
        assert_eq!(
            (frame.severity_u8, frame.duration_ms, frame.seq),
            (204, 321, 41)
        );
        let back = WheelEvent::from(frame);
        assert_eq!(back.kind, EventKind::WheelLifted);
        assert_eq!(
            (back.phase, back.level, back.action),
            (Phase::End, Level::Global, Action::StopMotor)
        );
        assert!((back.severity - 0.8).abs() < 1e-6);
        assert_eq!(back.duration_ms, 321.0);
        // Durations past 65.5 s saturate; negatives and NaN read as 0.
        let long = WheelEvent {
            duration_ms: 1.0e7,
            severity: 3.0,
            ..event
        };
        let frame = EventStatusFrame::from_event(&long, 0);
        assert_eq!((frame.duration_ms, frame.severity_u8), (u16::MAX, 255));
        let odd = WheelEvent {
            duration_ms: -5.0,
            severity: f32::NAN,
            ..event
        };
        let frame = EventStatusFrame::from_event(&odd, 0);
        assert_eq!((frame.duration_ms, frame.severity_u8), (0, 0));
    }

    #[test]
    fn reference_from_physical_saturates() {
        let command = ReferenceCommand::from_physical(-1.5, 4.5, 9);
        assert_eq!(
            (command.ref_mmps, command.accel_limit_cmps2, command.seq),
            (-1500, 450, 9)
        );
        assert_eq!((command.ref_mps(), command.accel_limit_mps2()), (-1.5, 4.5));
        let wild = ReferenceCommand::from_physical(50.0, -3.0, 0);
        assert_eq!((wild.ref_mmps, wild.accel_limit_cmps2), (i16::MAX, 0));
        assert_eq!(
            ReferenceCommand::from_physical(0.0, 1.0e6, 0).accel_limit_cmps2,
            u16::MAX
        );
    }

    #[test]
    fn drive_mode_codes_round_trip() {
        for mode in DriveMode::ALL {
            assert_eq!(DriveMode::from_code(mode.code()), Some(mode));
        }
        let codes: Vec<u8> = DriveMode::ALL.iter().map(|mode| mode.code()).collect();
        assert_eq!(codes, [0, 1, 2, 3]);
        assert_eq!(DriveMode::from_code(4), None);
    }

    #[test]
    fn heartbeat_keeps_low_sixteen_version_bits() {
        let beat = Heartbeat::new(1000, Heartbeat::ERROR_ENCODER, 0x0001_0002);
        assert_eq!(beat.thresholds_version, 2);
        assert!(beat.runs_thresholds_version(0x0001_0002));
        assert!(beat.runs_thresholds_version(2));
        assert!(!beat.runs_thresholds_version(3));
    }

    proptest! {
        #[test]
        fn wheel_state_physical_round_trip_within_quantisation(
            speed_mps in -32.767_f32..=32.767,
            current_a in -327.67_f32..=327.67,
            tcs_index in 0.0_f32..=1.0,
            state in prop::sample::select(WheelState::ALL.to_vec()),
            seq in any::<u8>(),
        ) {
            let frame = WheelStateFrame::from_physical(speed_mps, current_a, state, tcs_index, seq);
            let (node, message) = super::super::CanMessage::decode(
                &super::super::CanMessage::WheelState(frame).encode(super::super::NodeId::new(2).expect("node")),
            ).expect("decodes");
            prop_assert_eq!(node.get(), 2);
            let super::super::CanMessage::WheelState(back) = message else {
                return Err(TestCaseError::fail("wrong message"));
            };
            prop_assert!((back.speed_mps() - speed_mps).abs() <= 0.0005 + 1e-5);
            prop_assert!((back.current_a() - current_a).abs() <= 0.005 + 1e-4);
            prop_assert!((back.tcs_index() - tcs_index).abs() <= 0.5 / 255.0 + 1e-6);
            prop_assert_eq!((back.state, back.seq), (state, seq));
        }

        #[test]
        fn physical_helpers_saturate_for_any_float(x in any::<f32>()) {
            let frame = WheelStateFrame::from_physical(x, x, WheelState::Steady, x, 0);
            if x.is_nan() {
                prop_assert_eq!((frame.speed_mmps, frame.current_10ma, frame.tcs_index_u8), (0, 0, 0));
            } else {
                // Same sign as the input (or zero): saturation, not wrap.
                prop_assert!(f32::from(frame.speed_mmps) * x >= 0.0);
                prop_assert!(f32::from(frame.current_10ma) * x >= 0.0);
                prop_assert!((frame.speed_mps() - x.clamp(-32.768, 32.767)).abs() <= 0.0005 + 1e-5);
            }
            let command = ReferenceCommand::from_physical(x, x, 0);
            prop_assert!((command.accel_limit_mps2() - x.clamp(0.0, 655.35)).abs() <= 0.005 + 1e-4 || x.is_nan());
        }

        #[test]
        fn event_physical_round_trip_within_quantisation(
            severity in 0.0_f32..=1.0,
            duration_ms in 0.0_f32..=65535.0,
        ) {
            let event = WheelEvent {
                kind: EventKind::Slip,
                phase: Phase::Start,
                level: Level::Local,
                action: Action::ReduceReference,
                severity,
                duration_ms,
            };
            let back = EventStatusFrame::from_event(&event, 1).to_event();
            prop_assert!((back.severity - severity).abs() <= 0.5 / 255.0 + 1e-6);
            prop_assert!((back.duration_ms - duration_ms).abs() <= 0.5);
        }

        #[test]
        fn reference_physical_round_trip_within_quantisation(
            ref_mps in -32.767_f32..=32.767,
            accel_limit_mps2 in 0.0_f32..=655.35,
        ) {
            let command = ReferenceCommand::from_physical(ref_mps, accel_limit_mps2, 0);
            prop_assert!((command.ref_mps() - ref_mps).abs() <= 0.0005 + 1e-5);
            prop_assert!((command.accel_limit_mps2() - accel_limit_mps2).abs() <= 0.005 + 1e-4);
        }
    }
}
