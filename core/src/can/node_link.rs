//! The node's side of the CAN link, as each axis node drives it: its
//! pipeline's output turned into DATCOS frames (wheel state decimated to
//! `can_state_rate_hz`, every event start and end, a heartbeat at 10 Hz),
//! and the main computer's frames (references, thresholds transfers) taken.

use super::{
    CanFrame, CanMessage, EventStatusFrame, Heartbeat, NodeId, ThresholdAck, ThresholdAssembler,
    ThresholdRejection, WheelStateFrame,
};
#[cfg(not(feature = "std"))]
use crate::math::FloatMath64 as _;
use crate::pipeline::WheelOutput;
use crate::thresholds::{ReportingRates, Thresholds};

/// Heartbeat rate of a node, Hz.
pub const HEARTBEAT_HZ: f64 = 10.0;

/// The sending side of one axis node.
#[derive(Debug, Clone)]
pub struct NodeLink {
    node: NodeId,
    state_seq: u8,
    event_seq: u16,
    state_phase_s: f64,
    heartbeat_phase_s: f64,
    uptime_ms: u32,
    assembler: ThresholdAssembler,
}

/// What a frame from the main computer asks of a node. The set travels by
/// value: a transfer ends rarely, and boxing would allocate in the loop.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeCommand {
    /// Follow this speed reference, m/s.
    Reference(f32),
    /// A thresholds transfer finished: the set to run, or why it was refused.
    Thresholds(Result<Thresholds, ThresholdRejection>),
}

impl NodeLink {
    /// The link of node `node`.
    pub fn new(node: NodeId) -> Self {
        Self {
            node,
            state_seq: 0,
            event_seq: 0,
            state_phase_s: 0.0,
            heartbeat_phase_s: 0.0,
            uptime_ms: 0,
            assembler: ThresholdAssembler::new(),
        }
    }

    /// Takes a frame seen on the bus; `None` when it is not for this node or
    /// asks nothing yet (a transfer still open).
    pub fn receive(&mut self, frame: &CanFrame) -> Option<NodeCommand> {
        let (node, message) = CanMessage::decode(frame).ok()?;
        if node != self.node {
            return None;
        }
        match message {
            CanMessage::Reference(reference) => Some(NodeCommand::Reference(reference.ref_mps())),
            CanMessage::ThresholdTransfer(transfer) => self
                .assembler
                .feed(&transfer)
                .transpose()
                .map(NodeCommand::Thresholds),
            _ => None,
        }
    }

    /// The frame answering a thresholds transfer.
    pub fn ack(&self, ack: ThresholdAck) -> CanFrame {
        CanMessage::ThresholdAck(ack).encode(self.node)
    }

    /// The frames this sample sends, in the order the node queues them.
    pub fn frames(
        &mut self,
        output: &WheelOutput,
        rates: &ReportingRates,
        thresholds_version: u32,
        dt_s: f64,
        out: &mut impl Extend<CanFrame>,
    ) {
        self.uptime_ms = self.uptime_ms.wrapping_add((dt_s * 1000.0).round() as u32);
        for event in output.events.iter() {
            let frame = EventStatusFrame::from_event(event, self.event_seq);
            self.event_seq = self.event_seq.wrapping_add(1);
            out.extend([CanMessage::EventStatus(frame).encode(self.node)]);
        }
        self.state_phase_s += dt_s * f64::from(rates.can_state_rate_hz);
        if self.state_phase_s >= 1.0 {
            self.state_phase_s -= 1.0;
            let mut state = WheelStateFrame::from_physical(
                output.speed_mps(),
                output.current_a(),
                output.observer().state,
                output.observer().tcs_index,
                self.state_seq,
            );
            if output.command.motor_stopped {
                state.flags |= WheelStateFrame::FLAG_MOTOR_STOPPED;
            }
            self.state_seq = self.state_seq.wrapping_add(1);
            out.extend([CanMessage::WheelState(state).encode(self.node)]);
        }
        self.heartbeat_phase_s += dt_s * HEARTBEAT_HZ;
        if self.heartbeat_phase_s >= 1.0 {
            self.heartbeat_phase_s -= 1.0;
            let heartbeat = Heartbeat::new(self.uptime_ms, 0, thresholds_version);
            out.extend([CanMessage::Heartbeat(heartbeat).encode(self.node)]);
        }
    }
}
