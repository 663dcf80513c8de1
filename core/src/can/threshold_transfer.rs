//! Moving a whole [`Thresholds`] set from the main computer to a node over
//! CAN: Begin, one Value frame per field, Commit with a CRC, then an Ack.
//!
//! The main side builds the frames with [`threshold_frames`]; the node side
//! feeds what it receives into a [`ThresholdAssembler`], which collects the
//! values in a fixed array, checks count, completeness and CRC, validates the
//! set with [`Thresholds::from_values`] and answers one [`ThresholdAck`] per
//! Commit. A fault found mid-transfer is latched and told at the Commit, so a
//! transfer always gets exactly one ack carrying its version; a new Begin
//! throws away whatever was collected before.

use core::fmt;

use super::crc32::Crc32;
use super::{CanError, CanFrame, CanMessage, NodeId};
use crate::thresholds::{FIELD_COUNT, Thresholds};

/// Sub-type byte of [`ThresholdBegin`].
const SUB_BEGIN: u8 = 0x01;
/// Sub-type byte of [`ThresholdValue`].
const SUB_VALUE: u8 = 0x02;
/// Sub-type byte of [`ThresholdCommit`].
const SUB_COMMIT: u8 = 0x03;

/// `field_index` of a rejection that concerns no single field.
pub const NO_FIELD: u16 = u16::MAX;

/// Opens a transfer: layout (7 bytes) `0x01, version: u32, field_count: u16`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThresholdBegin {
    /// Version of the set being sent.
    pub version: u32,
    /// Number of fields the sender's table has; must equal [`FIELD_COUNT`].
    pub field_count: u16,
}

/// One field: layout (7 bytes) `0x02, index: u16, value: f32`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdValue {
    /// Position in [`crate::thresholds::FIELDS`].
    pub index: u16,
    /// The value, bit-exact.
    pub value: f32,
}

/// Closes a transfer: layout (5 bytes) `0x03, crc32: u32`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThresholdCommit {
    /// [`threshold_crc`] of the version and all values.
    pub crc32: u32,
}

/// One frame of a threshold transfer (message type `ThresholdTransfer`; the
/// first data byte tells which).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ThresholdTransfer {
    /// Opens a transfer.
    Begin(ThresholdBegin),
    /// Carries one field.
    Value(ThresholdValue),
    /// Closes a transfer.
    Commit(ThresholdCommit),
}

impl ThresholdTransfer {
    /// Wire length of a Begin frame.
    pub const BEGIN_LEN: u8 = 7;
    /// Wire length of a Value frame.
    pub const VALUE_LEN: u8 = 7;
    /// Wire length of a Commit frame.
    pub const COMMIT_LEN: u8 = 5;

    pub(super) fn encode(self, id: u16) -> CanFrame {
        match self {
            Self::Begin(ThresholdBegin {
                version,
                field_count,
            }) => {
                let [v0, v1, v2, v3] = version.to_le_bytes();
                let [n0, n1] = field_count.to_le_bytes();
                CanFrame::from_payload(id, [SUB_BEGIN, v0, v1, v2, v3, n0, n1])
            }
            Self::Value(ThresholdValue { index, value }) => {
                let [i0, i1] = index.to_le_bytes();
                let [f0, f1, f2, f3] = value.to_le_bytes();
                CanFrame::from_payload(id, [SUB_VALUE, i0, i1, f0, f1, f2, f3])
            }
            Self::Commit(ThresholdCommit { crc32 }) => {
                let [c0, c1, c2, c3] = crc32.to_le_bytes();
                CanFrame::from_payload(id, [SUB_COMMIT, c0, c1, c2, c3])
            }
        }
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        match *data {
            [SUB_BEGIN, v0, v1, v2, v3, n0, n1] => Ok(Self::Begin(ThresholdBegin {
                version: u32::from_le_bytes([v0, v1, v2, v3]),
                field_count: u16::from_le_bytes([n0, n1]),
            })),
            [SUB_BEGIN, ..] => Err(CanError::wrong_length(
                "threshold_begin",
                Self::BEGIN_LEN,
                data,
            )),
            [SUB_VALUE, i0, i1, f0, f1, f2, f3] => Ok(Self::Value(ThresholdValue {
                index: u16::from_le_bytes([i0, i1]),
                value: f32::from_le_bytes([f0, f1, f2, f3]),
            })),
            [SUB_VALUE, ..] => Err(CanError::wrong_length(
                "threshold_value",
                Self::VALUE_LEN,
                data,
            )),
            [SUB_COMMIT, c0, c1, c2, c3] => Ok(Self::Commit(ThresholdCommit {
                crc32: u32::from_le_bytes([c0, c1, c2, c3]),
            })),
            [SUB_COMMIT, ..] => Err(CanError::wrong_length(
                "threshold_commit",
                Self::COMMIT_LEN,
                data,
            )),
            // Without even the sub-type byte the shortest valid frame is meant.
            [] => Err(CanError::wrong_length(
                "threshold_transfer",
                Self::COMMIT_LEN,
                data,
            )),
            [sub, ..] => Err(CanError::OutOfRange {
                field: "threshold_transfer.sub_type",
                value: u32::from(sub),
            }),
        }
    }
}

/// Why a node refused a thresholds set (wire code in the ack).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectReason {
    /// The Begin announced a field count other than this node's
    /// [`FIELD_COUNT`]: node and main were built with different tables. The
    /// ack's field index carries the node's own count.
    FieldCountMismatch = 1,
    /// A Value named an index at or beyond [`FIELD_COUNT`] (the ack's index).
    IndexOutOfRange = 2,
    /// The Commit came while a field had no value (the first such index).
    MissingValue = 3,
    /// A Commit came with no transfer open (its Begin was lost).
    CommitWithoutBegin = 4,
    /// The values received do not match the Commit's CRC.
    CrcMismatch = 5,
    /// The validator refused the set (the index of the field it named).
    InvalidValue = 6,
}

impl RejectReason {
    /// All reasons, in wire order.
    pub const ALL: [Self; 6] = [
        Self::FieldCountMismatch,
        Self::IndexOutOfRange,
        Self::MissingValue,
        Self::CommitWithoutBegin,
        Self::CrcMismatch,
        Self::InvalidValue,
    ];

    /// Wire code, 1 to 6 (0 means applied).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`RejectReason::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|reason| reason.code() == code)
    }

    /// Short description for logs and the REST reply.
    pub fn describe(self) -> &'static str {
        match self {
            Self::FieldCountMismatch => "field count differs from the node's table",
            Self::IndexOutOfRange => "field index out of range",
            Self::MissingValue => "field value missing",
            Self::CommitWithoutBegin => "commit without begin",
            Self::CrcMismatch => "CRC mismatch",
            Self::InvalidValue => "value refused by validation",
        }
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.describe())
    }
}

/// Outcome of a transfer as the ack tells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ThresholdResult {
    /// The node runs the new set.
    Applied,
    /// The node kept its previous set.
    Rejected {
        /// Why.
        reason: RejectReason,
        /// Field concerned, or [`NO_FIELD`].
        field_index: u16,
    },
}

/// Node -> main answer to a Commit.
///
/// Layout (7 bytes): `version: u32, result: u8, field_index: u16`; `result`
/// is 0 when applied, else the [`RejectReason`] code; `field_index` is 0xFFFF
/// when applied or when no field is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ThresholdAck {
    /// Version of the transfer answered (0 when the node never saw its Begin).
    pub version: u32,
    /// Applied or why not.
    pub result: ThresholdResult,
}

impl ThresholdAck {
    /// Wire length in bytes.
    pub const LEN: u8 = 7;

    /// The ack for a set that was applied.
    pub fn applied(version: u32) -> Self {
        Self {
            version,
            result: ThresholdResult::Applied,
        }
    }

    pub(super) fn encode(self, id: u16) -> CanFrame {
        let (result, field_index) = match self.result {
            ThresholdResult::Applied => (0, NO_FIELD),
            ThresholdResult::Rejected {
                reason,
                field_index,
            } => (reason.code(), field_index),
        };
        let [v0, v1, v2, v3] = self.version.to_le_bytes();
        let [i0, i1] = field_index.to_le_bytes();
        CanFrame::from_payload(id, [v0, v1, v2, v3, result, i0, i1])
    }

    pub(super) fn decode(data: &[u8]) -> Result<Self, CanError> {
        let &[v0, v1, v2, v3, result, i0, i1] = data else {
            return Err(CanError::wrong_length("threshold_ack", Self::LEN, data));
        };
        let field_index = u16::from_le_bytes([i0, i1]);
        let result = if result == 0 {
            ThresholdResult::Applied
        } else {
            let reason = RejectReason::from_code(result).ok_or(CanError::OutOfRange {
                field: "threshold_ack.result",
                value: u32::from(result),
            })?;
            ThresholdResult::Rejected {
                reason,
                field_index,
            }
        };
        Ok(Self {
            version: u32::from_le_bytes([v0, v1, v2, v3]),
            result,
        })
    }
}

/// A refused transfer, as the node's assembler reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
#[error("thresholds version {version} rejected: {reason} (field index {field_index})")]
pub struct ThresholdRejection {
    /// Version of the refused transfer (0 when its Begin never arrived).
    pub version: u32,
    /// Why.
    pub reason: RejectReason,
    /// Field concerned, or [`NO_FIELD`].
    pub field_index: u16,
}

impl ThresholdRejection {
    /// The ack that tells the main about this rejection.
    pub fn ack(&self) -> ThresholdAck {
        ThresholdAck {
            version: self.version,
            result: ThresholdResult::Rejected {
                reason: self.reason,
                field_index: self.field_index,
            },
        }
    }
}

/// CRC-32/IEEE over `version` and every value, all little-endian, values in
/// index order: what a Commit carries.
pub fn threshold_crc(version: u32, values: &[f32; FIELD_COUNT]) -> u32 {
    let mut crc = Crc32::new();
    crc.update(&version.to_le_bytes());
    for value in values {
        crc.update(&value.to_le_bytes());
    }
    crc.finish()
}

/// The frames that send `thresholds` to `node_id`: Begin, one Value per field
/// in index order, Commit. The set is sent as it is, not validated: the node
/// validates.
pub fn threshold_frames(
    thresholds: &Thresholds,
    node_id: NodeId,
) -> impl Iterator<Item = CanFrame> + use<> {
    let version = thresholds.version;
    let values = thresholds.values();
    let begin = ThresholdTransfer::Begin(ThresholdBegin {
        version,
        field_count: FIELD_COUNT as u16,
    });
    let commit = ThresholdTransfer::Commit(ThresholdCommit {
        crc32: threshold_crc(version, &values),
    });
    let value_frames = (0..FIELD_COUNT as u16)
        .zip(values)
        .map(|(index, value)| ThresholdTransfer::Value(ThresholdValue { index, value }));
    core::iter::once(begin)
        .chain(value_frames)
        .chain(core::iter::once(commit))
        .map(move |transfer| CanMessage::ThresholdTransfer(transfer).encode(node_id))
}

/// An open transfer on the node.
#[derive(Debug, Clone, Copy)]
struct OpenTransfer {
    version: u32,
    values: [f32; FIELD_COUNT],
    received: [bool; FIELD_COUNT],
    /// First fault seen; told at the Commit.
    fault: Option<(RejectReason, u16)>,
}

/// Node-side collector of a threshold transfer; allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct ThresholdAssembler {
    open: Option<OpenTransfer>,
}

impl ThresholdAssembler {
    /// An assembler with no transfer open.
    pub fn new() -> Self {
        Self::default()
    }

    /// Whether a transfer is open (a Begin came and no Commit yet).
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Takes one received transfer frame. Begin and Value give `Ok(None)`; a
    /// Commit gives the validated set to apply, or the rejection to ack; either
    /// way the transfer is closed. Values with no transfer open are ignored
    /// (their Begin was lost; the Commit will be refused).
    pub fn feed(
        &mut self,
        message: &ThresholdTransfer,
    ) -> Result<Option<Thresholds>, ThresholdRejection> {
        match *message {
            ThresholdTransfer::Begin(begin) => {
                let fault = (usize::from(begin.field_count) != FIELD_COUNT)
                    .then_some((RejectReason::FieldCountMismatch, FIELD_COUNT as u16));
                self.open = Some(OpenTransfer {
                    version: begin.version,
                    values: [0.0; FIELD_COUNT],
                    received: [false; FIELD_COUNT],
                    fault,
                });
                Ok(None)
            }
            ThresholdTransfer::Value(value) => {
                if let Some(open) = self.open.as_mut().filter(|open| open.fault.is_none()) {
                    let index = usize::from(value.index);
                    match (open.values.get_mut(index), open.received.get_mut(index)) {
                        (Some(slot), Some(received)) => {
                            *slot = value.value;
                            *received = true;
                        }
                        _ => open.fault = Some((RejectReason::IndexOutOfRange, value.index)),
                    }
                }
                Ok(None)
            }
            ThresholdTransfer::Commit(commit) => {
                let Some(open) = self.open.take() else {
                    return Err(ThresholdRejection {
                        version: 0,
                        reason: RejectReason::CommitWithoutBegin,
                        field_index: NO_FIELD,
                    });
                };
                open.commit(commit.crc32).map(Some)
            }
        }
    }
}

impl OpenTransfer {
    fn commit(&self, crc32: u32) -> Result<Thresholds, ThresholdRejection> {
        let reject = |reason, field_index| ThresholdRejection {
            version: self.version,
            reason,
            field_index,
        };
        if let Some((reason, field_index)) = self.fault {
            return Err(reject(reason, field_index));
        }
        if let Some(missing) = self.received.iter().position(|received| !received) {
            return Err(reject(RejectReason::MissingValue, missing as u16));
        }
        if threshold_crc(self.version, &self.values) != crc32 {
            return Err(reject(RejectReason::CrcMismatch, NO_FIELD));
        }
        Thresholds::from_values(self.version, &self.values).map_err(|err| {
            let field_index =
                Thresholds::field(err.field()).map_or(NO_FIELD, |(index, _)| index as u16);
            reject(RejectReason::InvalidValue, field_index)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::thresholds::FIELDS;

    fn node() -> NodeId {
        NodeId::new(3).expect("valid node")
    }

    /// The decoded transfer messages for `thresholds`, as the node sees them.
    fn transfer(thresholds: &Thresholds) -> Vec<ThresholdTransfer> {
        threshold_frames(thresholds, node())
            .map(|frame| match CanMessage::decode(&frame) {
                Ok((id, CanMessage::ThresholdTransfer(message))) => {
                    assert_eq!(id, node());
                    message
                }
                other => panic!("not a transfer frame: {other:?}"),
            })
            .collect()
    }

    /// Feeds all messages; returns the result of the last one.
    fn run(
        assembler: &mut ThresholdAssembler,
        messages: &[ThresholdTransfer],
    ) -> Result<Option<Thresholds>, ThresholdRejection> {
        let (last, rest) = messages.split_last().expect("at least one message");
        for message in rest {
            assert_eq!(assembler.feed(message), Ok(None), "{message:?}");
        }
        assembler.feed(last)
    }

    fn bits(thresholds: &Thresholds) -> Vec<u32> {
        thresholds
            .values()
            .iter()
            .map(|value| value.to_bits())
            .collect()
    }

    fn index_of(path: &str) -> u16 {
        Thresholds::field(path).expect("field exists").0 as u16
    }

    #[test]
    fn frames_are_begin_values_commit() {
        let thresholds = Thresholds::default();
        let messages = transfer(&thresholds);
        assert_eq!(messages.len(), FIELD_COUNT + 2);
        assert_eq!(
            messages[0],
            ThresholdTransfer::Begin(ThresholdBegin {
                version: 1,
                field_count: FIELD_COUNT as u16,
            })
        );
        for (index, (message, spec)) in messages[1..=FIELD_COUNT].iter().zip(FIELDS).enumerate() {
            assert_eq!(
                *message,
                ThresholdTransfer::Value(ThresholdValue {
                    index: index as u16,
                    value: spec.default,
                })
            );
        }
        assert_eq!(
            messages[FIELD_COUNT + 1],
            ThresholdTransfer::Commit(ThresholdCommit {
                crc32: threshold_crc(1, &thresholds.values()),
            })
        );
        let frames: Vec<CanFrame> = threshold_frames(&thresholds, node()).collect();
        assert!(frames.iter().all(|frame| frame.id() == 0x053));
        assert_eq!(frames[0].data(), &[0x01, 1, 0, 0, 0, FIELD_COUNT as u8, 0]);
        assert_eq!(frames[FIELD_COUNT + 1].len(), 5);
    }

    #[test]
    fn crc_covers_version_and_values_little_endian() {
        let values = Thresholds::default().values();
        let mut bytes = 1_u32.to_le_bytes().to_vec();
        for value in values {
            bytes.extend_from_slice(&value.to_le_bytes());
        }
        assert_eq!(
            threshold_crc(1, &values),
            super::super::crc32::crc32(&bytes)
        );
        assert_ne!(threshold_crc(1, &values), threshold_crc(2, &values));
    }

    #[test]
    fn default_thresholds_arrive_bit_exact() {
        let defaults = Thresholds::default();
        let mut assembler = ThresholdAssembler::new();
        let applied = run(&mut assembler, &transfer(&defaults))
            .expect("accepted")
            .expect("committed");
        assert_eq!(applied, defaults);
        assert_eq!(bits(&applied), bits(&defaults));
        assert!(!assembler.is_open());
    }

    #[test]
    fn modified_thresholds_arrive_bit_exact() {
        let mut thresholds = Thresholds {
            version: 0xDEAD_BEEF,
            ..Thresholds::default()
        };
        thresholds.observer.di_deadband_a_per_s = 17.318_31;
        thresholds.events.slip_index_on = 0.45;
        thresholds.events.pushed_force_n = 62.5;
        thresholds.traction.enabled = 0.0;
        thresholds.reporting.can_state_rate_hz = 100.0;
        thresholds.reporting.min_event_severity = f32::from_bits(1); // smallest subnormal
        let applied = run(&mut ThresholdAssembler::new(), &transfer(&thresholds))
            .expect("accepted")
            .expect("committed");
        assert_eq!(applied.version, 0xDEAD_BEEF);
        assert_eq!(bits(&applied), bits(&thresholds));
        assert_eq!(applied, thresholds);
    }

    #[test]
    fn crc_mismatch_is_rejected() {
        let mut messages = transfer(&Thresholds::default());
        // One value altered in flight, the commit unchanged.
        messages[5] = ThresholdTransfer::Value(ThresholdValue {
            index: 4,
            value: 0.25,
        });
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("crc");
        assert_eq!(
            rejection,
            ThresholdRejection {
                version: 1,
                reason: RejectReason::CrcMismatch,
                field_index: NO_FIELD,
            }
        );

        let mut messages = transfer(&Thresholds::default());
        let last = messages.len() - 1;
        messages[last] = ThresholdTransfer::Commit(ThresholdCommit { crc32: 0x1234_5678 });
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("crc");
        assert_eq!(rejection.reason, RejectReason::CrcMismatch);
    }

    #[test]
    fn missing_value_is_rejected_with_its_index() {
        let mut messages = transfer(&Thresholds::default());
        messages.remove(1 + 7);
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("missing");
        assert_eq!(rejection.reason, RejectReason::MissingValue);
        assert_eq!(rejection.field_index, 7);
        assert_eq!(rejection.version, 1);
    }

    #[test]
    fn out_of_range_index_is_rejected_with_its_index() {
        let mut messages = transfer(&Thresholds::default());
        let bad = ThresholdTransfer::Value(ThresholdValue {
            index: FIELD_COUNT as u16,
            value: 1.0,
        });
        messages.insert(3, bad);
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("index");
        assert_eq!(rejection.reason, RejectReason::IndexOutOfRange);
        assert_eq!(usize::from(rejection.field_index), FIELD_COUNT);

        let mut messages = transfer(&Thresholds::default());
        messages.insert(
            1,
            ThresholdTransfer::Value(ThresholdValue {
                index: u16::MAX,
                value: 0.0,
            }),
        );
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("index");
        assert_eq!(
            (rejection.reason, rejection.field_index),
            (RejectReason::IndexOutOfRange, u16::MAX)
        );
    }

    #[test]
    fn wrong_field_count_is_rejected() {
        let mut messages = transfer(&Thresholds::default());
        messages[0] = ThresholdTransfer::Begin(ThresholdBegin {
            version: 9,
            field_count: FIELD_COUNT as u16 + 1,
        });
        let rejection = run(&mut ThresholdAssembler::new(), &messages).expect_err("count");
        assert_eq!(
            rejection,
            ThresholdRejection {
                version: 9,
                reason: RejectReason::FieldCountMismatch,
                field_index: FIELD_COUNT as u16,
            }
        );
    }

    #[test]
    fn values_the_validator_refuses_are_rejected_with_the_field_index() {
        let mut nan = Thresholds::default();
        nan.observer.dv_deadband_mps2 = f32::NAN;
        let rejection = run(&mut ThresholdAssembler::new(), &transfer(&nan)).expect_err("nan");
        assert_eq!(rejection.reason, RejectReason::InvalidValue);
        assert_eq!(rejection.field_index, index_of("observer.dv_deadband_mps2"));

        let mut negative = Thresholds {
            version: 5,
            ..Thresholds::default()
        };
        negative.events.blocking_current_a = -1.0;
        let rejection =
            run(&mut ThresholdAssembler::new(), &transfer(&negative)).expect_err("negative");
        assert_eq!(
            rejection,
            ThresholdRejection {
                version: 5,
                reason: RejectReason::InvalidValue,
                field_index: index_of("events.blocking_current_a"),
            }
        );
        assert_eq!(FIELDS[usize::from(rejection.field_index)].min, 0.0);

        // A cross-field rule names its field too.
        let mut crossed = Thresholds::default();
        crossed.events.slip_index_off = 0.9;
        let rejection =
            run(&mut ThresholdAssembler::new(), &transfer(&crossed)).expect_err("order");
        assert_eq!(rejection.field_index, index_of("events.slip_index_off"));
    }

    #[test]
    fn commit_without_begin_is_rejected() {
        let mut assembler = ThresholdAssembler::new();
        let commit = ThresholdTransfer::Commit(ThresholdCommit { crc32: 0 });
        let rejection = assembler.feed(&commit).expect_err("no begin");
        assert_eq!(
            rejection,
            ThresholdRejection {
                version: 0,
                reason: RejectReason::CommitWithoutBegin,
                field_index: NO_FIELD,
            }
        );
        // A lost Begin: the values are ignored, the commit refused.
        let mut messages = transfer(&Thresholds::default());
        messages.remove(0);
        let rejection = run(&mut assembler, &messages).expect_err("lost begin");
        assert_eq!(rejection.reason, RejectReason::CommitWithoutBegin);
        // A second commit of a finished transfer is refused too.
        assert!(run(&mut assembler, &transfer(&Thresholds::default())).is_ok());
        assert_eq!(
            assembler.feed(&commit).expect_err("closed").reason,
            RejectReason::CommitWithoutBegin
        );
    }

    #[test]
    fn lost_frame_then_restart_by_new_begin_succeeds() {
        let mut thresholds = Thresholds {
            version: 12,
            ..Thresholds::default()
        };
        thresholds.traction.current_limit_a = 20.0;
        let full = transfer(&thresholds);
        let mut assembler = ThresholdAssembler::new();

        // First attempt: a value frame and the commit are lost; the main
        // times out and starts over.
        let mut partial = full.clone();
        partial.truncate(full.len() - 1);
        partial.remove(10);
        for message in &partial {
            assert_eq!(assembler.feed(message), Ok(None));
        }
        assert!(assembler.is_open());
        let applied = run(&mut assembler, &full)
            .expect("accepted")
            .expect("committed");
        assert_eq!(bits(&applied), bits(&thresholds));

        // A rejected attempt followed by a good one.
        let mut lossy = full.clone();
        lossy.remove(2);
        assert_eq!(
            run(&mut assembler, &lossy).expect_err("missing").reason,
            RejectReason::MissingValue
        );
        assert_eq!(run(&mut assembler, &full), Ok(Some(thresholds)));
    }

    #[test]
    fn a_new_begin_discards_old_values() {
        // Transfer A is complete but its commit lost; transfer B loses a value
        // that A had sent. B must not borrow A's value.
        let a = transfer(&Thresholds::default());
        let changed = Thresholds {
            version: 2,
            ..Thresholds::default()
        };
        let mut b = transfer(&changed);
        b.remove(1 + 4);
        let mut assembler = ThresholdAssembler::new();
        for message in &a[..a.len() - 1] {
            assert_eq!(assembler.feed(message), Ok(None));
        }
        let rejection = run(&mut assembler, &b).expect_err("missing");
        assert_eq!(
            (rejection.version, rejection.reason, rejection.field_index),
            (2, RejectReason::MissingValue, 4)
        );
    }

    #[test]
    fn rejection_becomes_an_ack_that_round_trips() {
        let rejection = ThresholdRejection {
            version: 77,
            reason: RejectReason::InvalidValue,
            field_index: 12,
        };
        let ack = rejection.ack();
        let frame = CanMessage::ThresholdAck(ack).encode(node());
        assert_eq!(frame.id(), 0x063);
        assert_eq!(frame.data(), &[77, 0, 0, 0, 6, 12, 0]);
        assert_eq!(
            CanMessage::decode(&frame),
            Ok((node(), CanMessage::ThresholdAck(ack)))
        );
        let applied = CanMessage::ThresholdAck(ThresholdAck::applied(78)).encode(node());
        assert_eq!(applied.data(), &[78, 0, 0, 0, 0, 0xFF, 0xFF]);
        assert_eq!(
            rejection.to_string(),
            "thresholds version 77 rejected: value refused by validation (field index 12)"
        );
    }

    #[test]
    fn reject_reason_codes_round_trip() {
        for reason in RejectReason::ALL {
            assert_eq!(RejectReason::from_code(reason.code()), Some(reason));
        }
        assert_eq!(RejectReason::from_code(0), None);
        assert_eq!(RejectReason::from_code(7), None);
    }
}
