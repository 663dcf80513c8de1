//! The CAN wire format between the axis-control nodes and the robot's main
//! computer: identifiers, message layouts, threshold transfer and bus load.
//!
//! The bus runs at 1 Mbit/s with classic frames and 11-bit identifiers. Each
//! driven wheel has one node, numbered 0 to 15 ([`NodeId`]).
//!
//! # Identifiers
//!
//! `id = (message_type << 4) | node_id`. For node -> main messages the node id
//! is the sender, for main -> node messages the addressee. A lower id wins
//! arbitration, so the message type, which sits in the high bits, sets the
//! priority: any node's event beats every reference, every reference beats
//! every wheel state, and so on.
//!
//! | type     | message               | ids         | direction    | when                         | bytes |
//! |----------|-----------------------|-------------|--------------|------------------------------|-------|
//! | 0x0      | reserved              | 0x000-0x00F |              | kept for a broadcast e-stop  |       |
//! | 0x1      | `EventStatus`         | 0x010-0x01F | node -> main | each event start and end     | 8     |
//! | 0x2      | `ReferenceCommand`    | 0x020-0x02F | main -> node | 200 Hz                       | 5     |
//! | 0x3      | `ModeCommand`         | 0x030-0x03F | main -> node | on change                    | 2     |
//! | 0x4      | `WheelState`          | 0x040-0x04F | node -> main | `can_state_rate_hz` (200 Hz) | 8     |
//! | 0x5      | `ThresholdTransfer`   | 0x050-0x05F | main -> node | per new thresholds set       | 7/7/5 |
//! | 0x6      | `ThresholdAck`        | 0x060-0x06F | node -> main | once per Commit              | 7     |
//! | 0x7      | `Heartbeat`           | 0x070-0x07F | node -> main | 10 Hz                        | 8     |
//! | 0x8-0x7F | unassigned: refused   | 0x080-0x7FF |              |                              |       |
//!
//! # Layouts
//!
//! All multi-byte fields little-endian; offsets in bytes.
//!
//! - **`EventStatus`** ([`EventStatusFrame`]): `0 kind u8` ([`EventKind::code`](crate::events::EventKind::code)),
//!   `1 phase_level u8` (bit 0: end, bit 1: global level, others 0),
//!   `2 action u8` ([`Action::code`](crate::events::Action::code)), `3 severity u8` (x255),
//!   `4 seq u16` (per node), `6 duration_ms u16` (saturating).
//! - **`ReferenceCommand`**: `0 ref_mmps i16`, `2 accel_limit_cmps2 u16`
//!   (0: node's own limit), `4 seq u8`.
//! - **`ModeCommand`**: `0 mode u8` (0 off, 1 speed, 2 current, 3 stop),
//!   `1 traction_control u8` (0 or 1).
//! - **`WheelState`** ([`WheelStateFrame`]): `0 speed_mmps i16`,
//!   `2 current_10ma i16`, `4 state u8` ([`WheelState::code`](crate::observer::WheelState::code)),
//!   `5 tcs_index u8` (x255), `6 seq u8`, `7 flags u8` (bit 0 traction control
//!   active, bit 1 current limited, bit 2 motor stopped).
//! - **`ThresholdTransfer`** ([`ThresholdTransfer`]), byte 0 is the sub-type:
//!   Begin `0x01, 1 version u32, 5 field_count u16`; Value
//!   `0x02, 1 index u16, 3 value f32`; Commit `0x03, 1 crc32 u32`
//!   ([`threshold_crc`]: CRC-32/IEEE over the version and all values).
//! - **`ThresholdAck`**: `0 version u32`, `4 result u8` (0 applied, else a
//!   [`RejectReason`] code), `5 field_index u16` (0xFFFF: none).
//! - **`Heartbeat`**: `0 uptime_ms u32`, `4 error_flags u16`
//!   (`Heartbeat::ERROR_*`), `6 thresholds_version u16` (low 16 bits).
//!
//! A frame whose length differs from its layout, or whose code bytes name no
//! known state, kind, action, mode or reason, is refused with a [`CanError`]
//! rather than guessed at. Decoding and encoding allocate nothing and never
//! panic.
//!
//! # Example
//!
//! ```
//! use datcos_core::can::{CanMessage, NodeId, WheelStateFrame};
//! use datcos_core::observer::WheelState;
//!
//! let node = NodeId::new(1)?;
//! let state = WheelStateFrame::from_physical(1.25, -3.0, WheelState::Slipping, 0.5, 7);
//! let frame = CanMessage::WheelState(state).encode(node);
//! assert_eq!(frame.id(), 0x041);
//! let (from, message) = CanMessage::decode(&frame)?;
//! assert_eq!((from, message), (node, CanMessage::WheelState(state)));
//! # Ok::<(), datcos_core::can::CanError>(())
//! ```
//!
//! Layout: [`frame`] (the DATCOS frame), [`raw_frame`] (11- or 29-bit, for
//! the motor controllers' protocols), [`controllers`] (VESC and `ODrive`),
//! [`messages`] (fixed-layout messages), [`threshold_transfer`] (multi-frame
//! thresholds and the node's assembler), [`crc32`], [`bus_load`](mod@bus_load).

pub mod bus_load;
pub mod controllers;
pub mod crc32;
pub mod frame;
pub mod messages;
pub mod node_link;
pub mod raw_frame;
pub mod threshold_transfer;

pub use bus_load::{
    BusLoad, BusRates, DATCOS_BITRATE_BPS, bus_load, frame_bits_unstuffed, frame_bits_worst_case,
    raw_streaming_load,
};
pub use frame::{CanFrame, MAX_DATA_LEN, MAX_STANDARD_ID};
pub use messages::{
    DriveMode, EventStatusFrame, Heartbeat, ModeCommand, ReferenceCommand, WheelStateFrame,
};
pub use raw_frame::{MAX_EXTENDED_ID, RawFrame};
pub use threshold_transfer::{
    NO_FIELD, RejectReason, ThresholdAck, ThresholdAssembler, ThresholdBegin, ThresholdCommit,
    ThresholdRejection, ThresholdResult, ThresholdTransfer, ThresholdValue, threshold_crc,
    threshold_frames,
};

/// A frame could not be built or read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum CanError {
    /// The identifier does not fit 11 bits.
    #[error("CAN id {id:#x} is not an 11-bit standard id")]
    IdOutOfRange {
        /// The identifier given.
        id: u16,
    },
    /// The identifier does not fit 29 bits.
    #[error("CAN id {id:#x} is not a 29-bit extended id")]
    ExtendedIdOutOfRange {
        /// The identifier given.
        id: u32,
    },
    /// More than 8 data bytes.
    #[error("a CAN frame carries at most 8 data bytes, got {len}")]
    TooLong {
        /// Bytes given.
        len: usize,
    },
    /// The identifier's message type is not in the table.
    #[error("CAN id {id:#05x}: unknown message type {message_type:#x}")]
    UnknownMessageType {
        /// The frame's identifier.
        id: u16,
        /// Its high 7 bits.
        message_type: u8,
    },
    /// The data length does not match the message's layout.
    #[error("{message} frame must have {expected} data bytes, got {got}")]
    WrongLength {
        /// Which message, e.g. `wheel_state`.
        message: &'static str,
        /// Length of its layout.
        expected: u8,
        /// Length received.
        got: u8,
    },
    /// A field holds a code or bits that mean nothing.
    #[error("{field}: value {value} is out of range")]
    OutOfRange {
        /// Which field, e.g. `wheel_state.state`.
        field: &'static str,
        /// The raw value received.
        value: u32,
    },
    /// A node id above 15.
    #[error("node id {node_id} is out of range 0..=15")]
    NodeIdOutOfRange {
        /// The id given.
        node_id: u8,
    },
}

impl CanError {
    fn wrong_length(message: &'static str, expected: u8, data: &[u8]) -> Self {
        Self::WrongLength {
            message,
            expected,
            got: data.len() as u8,
        }
    }
}

/// The address of one axis-control node, 0 to 15.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// Highest node id: four id bits.
    pub const MAX: u8 = 0x0F;

    /// A node id, if `node_id` is at most [`NodeId::MAX`].
    pub fn new(node_id: u8) -> Result<Self, CanError> {
        if node_id > Self::MAX {
            return Err(CanError::NodeIdOutOfRange { node_id });
        }
        Ok(Self(node_id))
    }

    /// The number, 0 to 15.
    pub fn get(self) -> u8 {
        self.0
    }

    /// Every node id, 0 to 15.
    pub fn all() -> impl Iterator<Item = Self> {
        (0..=Self::MAX).map(Self)
    }
}

impl TryFrom<u8> for NodeId {
    type Error = CanError;

    fn try_from(node_id: u8) -> Result<Self, CanError> {
        Self::new(node_id)
    }
}

impl From<NodeId> for u8 {
    fn from(node_id: NodeId) -> Self {
        node_id.0
    }
}

/// The high seven bits of an identifier, in priority order (lower wins).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageType {
    /// Node -> main: an event started or ended.
    EventStatus = 0x1,
    /// Main -> node: speed reference and acceleration limit.
    ReferenceCommand = 0x2,
    /// Main -> node: drive mode and traction control switch.
    ModeCommand = 0x3,
    /// Node -> main: decimated wheel state.
    WheelState = 0x4,
    /// Main -> node: one frame of a thresholds transfer.
    ThresholdTransfer = 0x5,
    /// Node -> main: the answer to a thresholds Commit.
    ThresholdAck = 0x6,
    /// Node -> main: liveness and health.
    Heartbeat = 0x7,
}

impl MessageType {
    /// All types, most urgent first.
    pub const ALL: [Self; 7] = [
        Self::EventStatus,
        Self::ReferenceCommand,
        Self::ModeCommand,
        Self::WheelState,
        Self::ThresholdTransfer,
        Self::ThresholdAck,
        Self::Heartbeat,
    ];

    /// The type's code, the identifier's high bits.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`MessageType::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|ty| ty.code() == code)
    }

    /// The identifier of this type for `node_id`.
    pub fn id(self, node_id: NodeId) -> u16 {
        (u16::from(self.code()) << 4) | u16::from(node_id.get())
    }

    /// Whether the node sends it (otherwise the main computer does).
    pub fn is_from_node(self) -> bool {
        matches!(
            self,
            Self::EventStatus | Self::WheelState | Self::ThresholdAck | Self::Heartbeat
        )
    }
}

/// Every message on the DATCOS bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CanMessage {
    /// Node -> main: an event started or ended.
    EventStatus(EventStatusFrame),
    /// Main -> node: speed reference.
    Reference(ReferenceCommand),
    /// Main -> node: drive mode.
    Mode(ModeCommand),
    /// Node -> main: decimated wheel state.
    WheelState(WheelStateFrame),
    /// Main -> node: a thresholds transfer frame.
    ThresholdTransfer(ThresholdTransfer),
    /// Node -> main: thresholds applied or rejected.
    ThresholdAck(ThresholdAck),
    /// Node -> main: liveness and health.
    Heartbeat(Heartbeat),
}

impl CanMessage {
    /// The identifier's message type of this message.
    pub fn message_type(&self) -> MessageType {
        match self {
            Self::EventStatus(_) => MessageType::EventStatus,
            Self::Reference(_) => MessageType::ReferenceCommand,
            Self::Mode(_) => MessageType::ModeCommand,
            Self::WheelState(_) => MessageType::WheelState,
            Self::ThresholdTransfer(_) => MessageType::ThresholdTransfer,
            Self::ThresholdAck(_) => MessageType::ThresholdAck,
            Self::Heartbeat(_) => MessageType::Heartbeat,
        }
    }

    /// The frame that carries this message from or to `node_id`.
    pub fn encode(&self, node_id: NodeId) -> CanFrame {
        let id = self.message_type().id(node_id);
        match *self {
            Self::EventStatus(message) => message.encode(id),
            Self::Reference(message) => message.encode(id),
            Self::Mode(message) => message.encode(id),
            Self::WheelState(message) => message.encode(id),
            Self::ThresholdTransfer(message) => message.encode(id),
            Self::ThresholdAck(message) => message.encode(id),
            Self::Heartbeat(message) => message.encode(id),
        }
    }

    /// Reads a frame: the node it is from or for, and the message.
    pub fn decode(frame: &CanFrame) -> Result<(NodeId, Self), CanError> {
        let id = frame.id();
        let node_id = NodeId((id & 0x0F) as u8);
        let message_type = (id >> 4) as u8;
        let Some(ty) = MessageType::from_code(message_type) else {
            return Err(CanError::UnknownMessageType { id, message_type });
        };
        let data = frame.data();
        let message = match ty {
            MessageType::EventStatus => Self::EventStatus(EventStatusFrame::decode(data)?),
            MessageType::ReferenceCommand => Self::Reference(ReferenceCommand::decode(data)?),
            MessageType::ModeCommand => Self::Mode(ModeCommand::decode(data)?),
            MessageType::WheelState => Self::WheelState(WheelStateFrame::decode(data)?),
            MessageType::ThresholdTransfer => {
                Self::ThresholdTransfer(ThresholdTransfer::decode(data)?)
            }
            MessageType::ThresholdAck => Self::ThresholdAck(ThresholdAck::decode(data)?),
            MessageType::Heartbeat => Self::Heartbeat(Heartbeat::decode(data)?),
        };
        Ok((node_id, message))
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::events::{Action, EventKind, Level, Phase};
    use crate::observer::WheelState;

    fn node(id: u8) -> NodeId {
        NodeId::new(id).expect("valid node")
    }

    fn frame(id: u16, data: &[u8]) -> CanFrame {
        CanFrame::new(id, data).expect("valid frame")
    }

    /// One example of every message (and every transfer sub-type).
    fn examples() -> Vec<CanMessage> {
        vec![
            CanMessage::EventStatus(EventStatusFrame {
                kind: EventKind::Blocking,
                phase: Phase::End,
                level: Level::Global,
                action: Action::LimitCurrent,
                severity_u8: 204,
                seq: 0x1234,
                duration_ms: 750,
            }),
            CanMessage::Reference(ReferenceCommand {
                ref_mmps: -1500,
                accel_limit_cmps2: 450,
                seq: 9,
            }),
            CanMessage::Mode(ModeCommand {
                mode: DriveMode::Speed,
                traction_control: true,
            }),
            CanMessage::WheelState(WheelStateFrame {
                speed_mmps: 1234,
                current_10ma: -250,
                state: WheelState::Slipping,
                tcs_index_u8: 128,
                seq: 7,
                flags: 0b101,
            }),
            CanMessage::ThresholdTransfer(ThresholdTransfer::Begin(ThresholdBegin {
                version: 3,
                field_count: 59,
            })),
            CanMessage::ThresholdTransfer(ThresholdTransfer::Value(ThresholdValue {
                index: 2,
                value: 1.5,
            })),
            CanMessage::ThresholdTransfer(ThresholdTransfer::Commit(ThresholdCommit {
                crc32: 0xCBF4_3926,
            })),
            CanMessage::ThresholdAck(ThresholdAck {
                version: 3,
                result: ThresholdResult::Rejected {
                    reason: RejectReason::MissingValue,
                    field_index: 4,
                },
            }),
            CanMessage::Heartbeat(Heartbeat {
                uptime_ms: 0x0102_0304,
                error_flags: Heartbeat::ERROR_OVERCURRENT,
                thresholds_version: 3,
            }),
        ]
    }

    #[test]
    fn every_message_round_trips() {
        for message in examples() {
            for node_id in NodeId::all() {
                let frame = message.encode(node_id);
                assert_eq!(frame.id() >> 4, u16::from(message.message_type().code()));
                assert_eq!(
                    CanMessage::decode(&frame),
                    Ok((node_id, message)),
                    "{message:?}"
                );
            }
        }
    }

    #[test]
    fn layouts_are_pinned_byte_for_byte() {
        let bytes: Vec<(u16, Vec<u8>)> = examples()
            .iter()
            .map(|message| {
                let frame = message.encode(node(1));
                (frame.id(), frame.data().to_vec())
            })
            .collect();
        let expected: Vec<(u16, Vec<u8>)> = vec![
            // kind 2, end+global, action 2, severity 204, seq 0x1234, 750 ms.
            (0x011, vec![0x02, 0x03, 0x02, 0xCC, 0x34, 0x12, 0xEE, 0x02]),
            // -1500 mm/s, 450 cm/s^2, seq 9.
            (0x021, vec![0x24, 0xFA, 0xC2, 0x01, 0x09]),
            (0x031, vec![0x01, 0x01]),
            // 1234 mm/s, -250 x 10 mA, slipping, index 128, seq 7, flags 0b101.
            (0x041, vec![0xD2, 0x04, 0x06, 0xFF, 0x01, 0x80, 0x07, 0x05]),
            (0x051, vec![0x01, 0x03, 0x00, 0x00, 0x00, 0x3B, 0x00]),
            // 1.5f32 = 0x3FC00000.
            (0x051, vec![0x02, 0x02, 0x00, 0x00, 0x00, 0xC0, 0x3F]),
            (0x051, vec![0x03, 0x26, 0x39, 0xF4, 0xCB]),
            (0x061, vec![0x03, 0x00, 0x00, 0x00, 0x03, 0x04, 0x00]),
            (0x071, vec![0x04, 0x03, 0x02, 0x01, 0x02, 0x00, 0x03, 0x00]),
        ];
        assert_eq!(bytes, expected);
    }

    #[test]
    fn identifiers_follow_the_priority_table() {
        let bases: Vec<u16> = MessageType::ALL.iter().map(|ty| ty.id(node(0))).collect();
        assert_eq!(bases, [0x010, 0x020, 0x030, 0x040, 0x050, 0x060, 0x070]);
        // The type dominates arbitration: node 15's event beats node 0's reference.
        assert!(MessageType::EventStatus.id(node(15)) < MessageType::ReferenceCommand.id(node(0)));
        assert!(MessageType::WheelState.id(node(15)) < MessageType::ThresholdTransfer.id(node(0)));
        assert!(MessageType::ThresholdAck.id(node(15)) < MessageType::Heartbeat.id(node(0)));
        assert_eq!(MessageType::Heartbeat.id(node(15)), 0x07F);
        for ty in MessageType::ALL {
            assert_eq!(MessageType::from_code(ty.code()), Some(ty));
        }
        let from_node: Vec<bool> = MessageType::ALL
            .iter()
            .map(|ty| ty.is_from_node())
            .collect();
        assert_eq!(from_node, [true, false, false, true, false, true, true]);
    }

    #[test]
    fn node_ids_above_fifteen_are_rejected() {
        assert_eq!(NodeId::new(15).map(NodeId::get), Ok(15));
        assert_eq!(
            NodeId::new(16),
            Err(CanError::NodeIdOutOfRange { node_id: 16 })
        );
        assert_eq!(
            NodeId::try_from(255),
            Err(CanError::NodeIdOutOfRange { node_id: 255 })
        );
        assert_eq!(u8::from(node(4)), 4);
        assert_eq!(NodeId::all().count(), 16);
    }

    #[test]
    fn unknown_message_types_are_rejected() {
        for (id, message_type) in [(0x000, 0x0), (0x00F, 0x0), (0x085, 0x8), (0x7FF, 0x7F)] {
            assert_eq!(
                CanMessage::decode(&frame(id, &[0; 8])),
                Err(CanError::UnknownMessageType { id, message_type })
            );
        }
    }

    #[test]
    fn id_above_eleven_bits_never_becomes_a_frame() {
        assert_eq!(
            CanFrame::new(0x800, &[0; 8]),
            Err(CanError::IdOutOfRange { id: 0x800 })
        );
        assert_eq!(
            CanFrame::new(0x841, &[0; 8]),
            Err(CanError::IdOutOfRange { id: 0x841 })
        );
    }

    #[test]
    fn wrong_lengths_are_rejected_per_type() {
        let cases: [(u16, &str, u8); 5] = [
            (0x010, "event_status", 8),
            (0x020, "reference", 5),
            (0x030, "mode", 2),
            (0x040, "wheel_state", 8),
            (0x070, "heartbeat", 8),
        ];
        for (id, message, expected) in cases {
            for got in (0..=8).filter(|&len| len != expected) {
                // All-zero bytes are valid codes, so only the length is wrong.
                let data = [0_u8; 8];
                assert_eq!(
                    CanMessage::decode(&frame(id, &data[..usize::from(got)])),
                    Err(CanError::WrongLength {
                        message,
                        expected,
                        got
                    }),
                    "{message} with {got} bytes"
                );
            }
        }
        let ack = |data: &[u8]| CanMessage::decode(&frame(0x062, data));
        assert_eq!(
            ack(&[0; 8]),
            Err(CanError::WrongLength {
                message: "threshold_ack",
                expected: 7,
                got: 8
            })
        );
        let transfer = |data: &[u8]| CanMessage::decode(&frame(0x052, data));
        assert_eq!(
            transfer(&[0x01, 0, 0, 0, 0, 0]),
            Err(CanError::WrongLength {
                message: "threshold_begin",
                expected: 7,
                got: 6
            })
        );
        assert_eq!(
            transfer(&[0x02, 0, 0, 0, 0, 0, 0, 0]),
            Err(CanError::WrongLength {
                message: "threshold_value",
                expected: 7,
                got: 8
            })
        );
        assert_eq!(
            transfer(&[0x03, 0, 0]),
            Err(CanError::WrongLength {
                message: "threshold_commit",
                expected: 5,
                got: 3
            })
        );
        assert_eq!(
            transfer(&[]),
            Err(CanError::WrongLength {
                message: "threshold_transfer",
                expected: 5,
                got: 0
            })
        );
    }

    #[test]
    fn bad_codes_are_rejected_with_field_and_value() {
        let cases: [(u16, &[u8], &str, u32); 9] = [
            (0x040, &[0, 0, 0, 0, 5, 0, 0, 0], "wheel_state.state", 5),
            (
                0x040,
                &[0, 0, 0, 0, 0xFF, 0, 0, 0],
                "wheel_state.state",
                255,
            ),
            (0x010, &[11, 0, 0, 0, 0, 0, 0, 0], "event_status.kind", 11),
            (0x010, &[0, 0, 8, 0, 0, 0, 0, 0], "event_status.action", 8),
            (
                0x010,
                &[0, 0x04, 0, 0, 0, 0, 0, 0],
                "event_status.phase_level",
                4,
            ),
            (0x030, &[4, 0], "mode.mode", 4),
            (0x030, &[1, 2], "mode.traction_control", 2),
            (0x050, &[0x04, 0, 0, 0, 0], "threshold_transfer.sub_type", 4),
            (0x060, &[0, 0, 0, 0, 7, 0, 0], "threshold_ack.result", 7),
        ];
        for (id, data, field, value) in cases {
            assert_eq!(
                CanMessage::decode(&frame(id, data)),
                Err(CanError::OutOfRange { field, value }),
                "{field}"
            );
        }
    }

    #[test]
    fn errors_read_well() {
        assert_eq!(
            CanError::WrongLength {
                message: "wheel_state",
                expected: 8,
                got: 3
            }
            .to_string(),
            "wheel_state frame must have 8 data bytes, got 3"
        );
        assert_eq!(
            CanError::UnknownMessageType {
                id: 0x085,
                message_type: 8
            }
            .to_string(),
            "CAN id 0x085: unknown message type 0x8"
        );
        assert_eq!(
            CanError::OutOfRange {
                field: "mode.mode",
                value: 9
            }
            .to_string(),
            "mode.mode: value 9 is out of range"
        );
    }

    fn any_event() -> impl Strategy<Value = EventStatusFrame> {
        (
            prop::sample::select(EventKind::ALL.to_vec()),
            any::<bool>(),
            any::<bool>(),
            prop::sample::select(Action::ALL.to_vec()),
            any::<u8>(),
            any::<u16>(),
            any::<u16>(),
        )
            .prop_map(
                |(kind, end, global, action, severity_u8, seq, duration_ms)| EventStatusFrame {
                    kind,
                    phase: if end { Phase::End } else { Phase::Start },
                    level: if global { Level::Global } else { Level::Local },
                    action,
                    severity_u8,
                    seq,
                    duration_ms,
                },
            )
    }

    fn any_message() -> impl Strategy<Value = CanMessage> {
        let reject = (
            prop::sample::select(RejectReason::ALL.to_vec()),
            any::<u16>(),
        )
            .prop_map(|(reason, field_index)| ThresholdResult::Rejected {
                reason,
                field_index,
            });
        prop_oneof![
            any_event().prop_map(CanMessage::EventStatus),
            (any::<i16>(), any::<u16>(), any::<u8>()).prop_map(
                |(ref_mmps, accel_limit_cmps2, seq)| {
                    CanMessage::Reference(ReferenceCommand {
                        ref_mmps,
                        accel_limit_cmps2,
                        seq,
                    })
                }
            ),
            (prop::sample::select(DriveMode::ALL.to_vec()), any::<bool>()).prop_map(
                |(mode, traction_control)| CanMessage::Mode(ModeCommand {
                    mode,
                    traction_control
                })
            ),
            (
                any::<i16>(),
                any::<i16>(),
                prop::sample::select(WheelState::ALL.to_vec()),
                any::<u8>(),
                any::<u8>(),
                any::<u8>()
            )
                .prop_map(
                    |(speed_mmps, current_10ma, state, tcs_index_u8, seq, flags)| {
                        CanMessage::WheelState(WheelStateFrame {
                            speed_mmps,
                            current_10ma,
                            state,
                            tcs_index_u8,
                            seq,
                            flags,
                        })
                    }
                ),
            (any::<u32>(), any::<u16>()).prop_map(|(version, field_count)| {
                CanMessage::ThresholdTransfer(ThresholdTransfer::Begin(ThresholdBegin {
                    version,
                    field_count,
                }))
            }),
            // Every bit pattern, NaNs included.
            (any::<u16>(), any::<u32>()).prop_map(|(index, bits)| {
                CanMessage::ThresholdTransfer(ThresholdTransfer::Value(ThresholdValue {
                    index,
                    value: f32::from_bits(bits),
                }))
            }),
            any::<u32>().prop_map(|crc32| CanMessage::ThresholdTransfer(
                ThresholdTransfer::Commit(ThresholdCommit { crc32 })
            )),
            (
                any::<u32>(),
                prop_oneof![Just(ThresholdResult::Applied), reject]
            )
                .prop_map(|(version, result)| CanMessage::ThresholdAck(ThresholdAck {
                    version,
                    result
                })),
            (any::<u32>(), any::<u16>(), any::<u16>()).prop_map(
                |(uptime_ms, error_flags, thresholds_version)| {
                    CanMessage::Heartbeat(Heartbeat {
                        uptime_ms,
                        error_flags,
                        thresholds_version,
                    })
                }
            ),
        ]
    }

    fn has_nan(message: &CanMessage) -> bool {
        matches!(
            message,
            CanMessage::ThresholdTransfer(ThresholdTransfer::Value(ThresholdValue { value, .. })) if value.is_nan()
        )
    }

    proptest! {
        #[test]
        fn any_message_round_trips(message in any_message(), node_id in 0..=NodeId::MAX) {
            let node_id = node(node_id);
            let frame = message.encode(node_id);
            let (decoded_node, decoded) = CanMessage::decode(&frame).expect("own frames decode");
            prop_assert_eq!(decoded_node, node_id);
            // Frames compare bytes, so this is bit-exact even for NaN values.
            prop_assert_eq!(decoded.encode(decoded_node), frame);
            if !has_nan(&message) {
                prop_assert_eq!(decoded, message);
            }
        }

        #[test]
        fn decoding_arbitrary_frames_never_panics(id in 0..=MAX_STANDARD_ID, data in prop::collection::vec(any::<u8>(), 0..=8)) {
            let frame = CanFrame::new(id, &data).expect("in range");
            if let Ok((node_id, message)) = CanMessage::decode(&frame) {
                // Whatever decodes re-encodes to a frame of the same id and length.
                let again = message.encode(node_id);
                prop_assert_eq!(again.id(), id);
                prop_assert_eq!(again.len(), frame.len());
            }
        }

        #[test]
        fn building_arbitrary_frames_never_panics(id in any::<u16>(), data in prop::collection::vec(any::<u8>(), 0..=16)) {
            match CanFrame::new(id, &data) {
                Ok(frame) => {
                    prop_assert!(id <= MAX_STANDARD_ID && data.len() <= MAX_DATA_LEN);
                    prop_assert_eq!(frame.data(), &data[..]);
                    let _ = CanMessage::decode(&frame);
                }
                Err(err) => {
                    let expected = matches!(err, CanError::IdOutOfRange { .. } | CanError::TooLong { .. });
                    prop_assert!(expected, "{:?}", err);
                }
            }
        }
    }
}
