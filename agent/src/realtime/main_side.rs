//! The main computer's end of the CAN link: which node is which wheel, and
//! what each frame from a node means. Wheel-state frames carry a wrapping
//! counter; a jump in it counts the frames the bus lost. A frame that does
//! not decode is reported with its reason and counted, never fatal.

use datcos_core::can::{
    CanError, CanFrame, CanMessage, EventStatusFrame, Heartbeat, NodeId, ReferenceCommand,
    ThresholdAck, WheelStateFrame,
};

/// What one frame from a node said.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeMessage {
    /// Decimated wheel state.
    State(WheelStateFrame),
    /// An event started or ended.
    Event(EventStatusFrame),
    /// The node is alive.
    Heartbeat(Heartbeat),
    /// The node's answer to a thresholds transfer.
    ThresholdAck(ThresholdAck),
    /// A reference to the node seen on the bus (a recorded log holds the
    /// main computer's own frames too).
    Reference(ReferenceCommand),
}

/// A frame the main side could not use.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// The frame does not decode.
    #[error("undecodable frame 0x{id:03X}: {source}")]
    Decode {
        /// Its identifier.
        id: u16,
        /// Why.
        source: CanError,
    },
    /// A node this robot does not have.
    #[error("frame from unknown node {0}")]
    UnknownNode(u8),
    /// A frame the main side sends, seen coming back.
    #[error("frame 0x{0:03X} is one the main computer sends, not a node")]
    NotFromNode(u16),
}

/// Counters of the link, for health.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Frames used.
    pub frames: u64,
    /// Wheel-state frames missing from the counters' sequence.
    pub lost_state_frames: u64,
    /// Event frames missing from the nodes' event counters.
    pub lost_event_frames: u64,
    /// Frames refused.
    pub bad_frames: u64,
}

/// The wheels' nodes as the main computer sees them.
#[derive(Debug, Clone)]
pub struct MainSide {
    nodes: Vec<NodeId>,
    last_state_seq: Vec<Option<u8>>,
    last_event_seq: Vec<Option<u16>>,
    counters: LinkCounters,
}

impl MainSide {
    /// A main side whose wheel `i` is served by `nodes[i]`.
    pub fn new(nodes: &[NodeId]) -> Self {
        Self {
            nodes: nodes.to_vec(),
            last_state_seq: vec![None; nodes.len()],
            last_event_seq: vec![None; nodes.len()],
            counters: LinkCounters::default(),
        }
    }

    /// Counters so far.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// Reads one frame: the wheel it is about and what it says.
    pub fn receive(&mut self, frame: &CanFrame) -> Result<(usize, NodeMessage), LinkError> {
        let result = self.interpret(frame);
        match &result {
            Ok(_) => self.counters.frames += 1,
            Err(_) => self.counters.bad_frames += 1,
        }
        result
    }

    fn interpret(&mut self, frame: &CanFrame) -> Result<(usize, NodeMessage), LinkError> {
        let (node, message) = CanMessage::decode(frame).map_err(|source| LinkError::Decode {
            id: frame.id(),
            source,
        })?;
        let wheel = self
            .nodes
            .iter()
            .position(|n| *n == node)
            .ok_or(LinkError::UnknownNode(node.get()))?;
        let message = match message {
            CanMessage::WheelState(state) => {
                if let Some(last) = self.last_state_seq[wheel] {
                    let gap = state.seq.wrapping_sub(last).wrapping_sub(1);
                    self.counters.lost_state_frames += u64::from(gap);
                }
                self.last_state_seq[wheel] = Some(state.seq);
                NodeMessage::State(state)
            }
            CanMessage::EventStatus(event) => {
                if let Some(last) = self.last_event_seq[wheel] {
                    let gap = event.seq.wrapping_sub(last).wrapping_sub(1);
                    self.counters.lost_event_frames += u64::from(gap);
                }
                self.last_event_seq[wheel] = Some(event.seq);
                NodeMessage::Event(event)
            }
            CanMessage::Heartbeat(heartbeat) => NodeMessage::Heartbeat(heartbeat),
            CanMessage::ThresholdAck(ack) => NodeMessage::ThresholdAck(ack),
            CanMessage::Reference(reference) => NodeMessage::Reference(reference),
            CanMessage::Mode(_) | CanMessage::ThresholdTransfer(_) => {
                return Err(LinkError::NotFromNode(frame.id()));
            }
        };
        Ok((wheel, message))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::observer::WheelState;

    fn nodes() -> [NodeId; 2] {
        [NodeId::new(1).unwrap(), NodeId::new(2).unwrap()]
    }

    fn state(node: NodeId, seq: u8) -> CanFrame {
        let frame = WheelStateFrame::from_physical(1.0, 2.0, WheelState::Steady, 0.1, seq);
        CanMessage::WheelState(frame).encode(node)
    }

    #[test]
    fn frames_map_to_their_wheel() {
        let [left, right] = nodes();
        let mut main = MainSide::new(&[left, right]);
        let (wheel, message) = main.receive(&state(right, 0)).unwrap();
        assert_eq!(wheel, 1);
        assert!(matches!(message, NodeMessage::State(s) if s.speed_mmps == 1000));
        assert_eq!(main.counters().frames, 1);
    }

    #[test]
    fn sequence_gaps_count_lost_frames_across_the_wrap() {
        let [left, right] = nodes();
        let mut main = MainSide::new(&[left, right]);
        for seq in [250, 251, 254, 255, 0, 3] {
            main.receive(&state(left, seq)).unwrap();
        }
        // 252, 253 and then 1, 2 are missing.
        assert_eq!(main.counters().lost_state_frames, 4);
    }

    #[test]
    fn bad_frames_are_counted_with_their_reason() {
        let [left, right] = nodes();
        let mut main = MainSide::new(&[left]);
        let err = main.receive(&state(right, 0)).unwrap_err();
        assert_eq!(err, LinkError::UnknownNode(2));
        let transfer = datcos_core::can::threshold_frames(
            &datcos_core::thresholds::Thresholds::default(),
            left,
        )
        .next()
        .unwrap();
        let err = main.receive(&transfer).unwrap_err();
        assert!(err.to_string().contains("main computer sends"), "{err}");
        let short = CanFrame::new(state(left, 0).id(), &[1, 2]).unwrap();
        assert!(matches!(
            main.receive(&short),
            Err(LinkError::Decode { .. })
        ));
        assert_eq!(main.counters().bad_frames, 3);
        assert_eq!(main.counters().frames, 0);
    }
}
