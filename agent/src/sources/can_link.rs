//! The CAN link between the axis nodes and the main computer, as the nodes
//! drive it: each node turns its pipeline's output into the DATCOS frames
//! (wheel state decimated to `can_state_rate_hz`, every event start and end,
//! a heartbeat at 10 Hz), and a simulated 1 Mbit/s bus delivers them frame by
//! frame, each taking its worst-case bit time, in arbitration order.

use std::collections::VecDeque;

use datcos_core::can::bus_load::{DATCOS_BITRATE_BPS, frame_bits_worst_case};
use datcos_core::can::{
    CanFrame, CanMessage, EventStatusFrame, Heartbeat, NodeId, ThresholdAck, ThresholdAssembler,
    ThresholdRejection, WheelStateFrame,
};
use datcos_core::pipeline::WheelOutput;
use datcos_core::thresholds::{ReportingRates, Thresholds};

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
        out: &mut Vec<CanFrame>,
    ) {
        self.uptime_ms = self.uptime_ms.wrapping_add((dt_s * 1000.0).round() as u32);
        for event in output.events.iter() {
            let frame = EventStatusFrame::from_event(event, self.event_seq);
            self.event_seq = self.event_seq.wrapping_add(1);
            out.push(CanMessage::EventStatus(frame).encode(self.node));
        }
        self.state_phase_s += dt_s * f64::from(rates.can_state_rate_hz);
        if self.state_phase_s >= 1.0 {
            self.state_phase_s -= 1.0;
            let mut state = WheelStateFrame::from_physical(
                output.speed_mps,
                output.current_a,
                output.observer.state,
                output.observer.tcs_index,
                self.state_seq,
            );
            if output.command.motor_stopped {
                state.flags |= WheelStateFrame::FLAG_MOTOR_STOPPED;
            }
            self.state_seq = self.state_seq.wrapping_add(1);
            out.push(CanMessage::WheelState(state).encode(self.node));
        }
        self.heartbeat_phase_s += dt_s * HEARTBEAT_HZ;
        if self.heartbeat_phase_s >= 1.0 {
            self.heartbeat_phase_s -= 1.0;
            let heartbeat = Heartbeat::new(self.uptime_ms, 0, thresholds_version);
            out.push(CanMessage::Heartbeat(heartbeat).encode(self.node));
        }
    }
}

/// A frame on the simulated bus, with the time its last bit left the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivered {
    /// When the frame was complete, microseconds of bus time.
    pub t_us: u64,
    /// The frame.
    pub frame: CanFrame,
}

/// Frames the simulated bus holds without growing its queue.
const BACKLOG_FRAMES: usize = 64;

/// A 1 Mbit/s CAN bus: frames queue, the lowest identifier wins arbitration
/// whenever the bus falls idle, and each frame occupies it for its
/// worst-case bit time.
#[derive(Debug, Clone, Default)]
pub struct SimBus {
    pending: VecDeque<(u64, CanFrame)>,
    busy_until_us: u64,
    bits_sent: u64,
}

impl SimBus {
    /// An idle bus, with room for the backlog a thresholds transfer
    /// leaves beside the 1 kHz traffic (so the loop never allocates).
    pub fn new() -> Self {
        Self {
            pending: VecDeque::with_capacity(BACKLOG_FRAMES),
            ..Self::default()
        }
    }

    /// Queues `frame`, ready to send at `t_us`.
    pub fn send(&mut self, t_us: u64, frame: CanFrame) {
        self.pending.push_back((t_us, frame));
    }

    /// Frames whose transmission completes by `t_us`, in bus order.
    pub fn deliver_until(&mut self, t_us: u64, out: &mut Vec<Delivered>) {
        loop {
            let start = self.busy_until_us;
            // Arbitration among the frames ready when the bus falls idle; an
            // idle bus waits for the earliest frame.
            let ready_at = self.pending.iter().map(|(t, _)| *t).min();
            let Some(ready_at) = ready_at else { return };
            let start = start.max(ready_at);
            if start >= t_us {
                return;
            }
            let winner = self
                .pending
                .iter()
                .enumerate()
                .filter(|(_, (t, _))| *t <= start)
                .min_by_key(|(_, (_, f))| f.id())
                .map(|(i, _)| i);
            let Some(index) = winner else { return };
            let Some((_, frame)) = self.pending.remove(index) else {
                return;
            };
            let bits = u64::from(frame_bits_worst_case(usize::from(frame.len())));
            let duration_us = (bits as f64 * 1e6 / DATCOS_BITRATE_BPS).ceil() as u64;
            self.busy_until_us = start + duration_us;
            self.bits_sent += bits;
            out.push(Delivered {
                t_us: self.busy_until_us,
                frame,
            });
        }
    }

    /// Frames waiting for the bus.
    pub fn backlog(&self) -> usize {
        self.pending.len()
    }

    /// Bits put on the wire so far.
    pub fn bits_sent(&self) -> u64 {
        self.bits_sent
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::sources::candump::{CandumpReader, CandumpRecord};
    use datcos_core::can::MessageType;
    use datcos_core::events::{EventKind, Phase};
    use datcos_core::thresholds::Thresholds;
    use datcos_sim::closed_loop::ClosedLoop;
    use datcos_sim::scenario::builtin;

    #[test]
    fn lowest_id_wins_and_frames_take_their_bit_time() {
        let mut bus = SimBus::new();
        let low = CanFrame::new(0x011, &[0; 8]).unwrap();
        let high = CanFrame::new(0x041, &[0; 8]).unwrap();
        bus.send(0, high);
        bus.send(0, low);
        let mut out = Vec::new();
        bus.deliver_until(1_000, &mut out);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].frame, low);
        // 135 worst-case bits at 1 Mbit/s.
        assert_eq!(out[0].t_us, 135);
        assert_eq!(out[1].t_us, 270);
        assert_eq!(bus.bits_sent(), 270);
        assert_eq!(bus.backlog(), 0);
    }

    #[test]
    fn a_frame_is_not_delivered_before_its_last_bit() {
        let mut bus = SimBus::new();
        bus.send(100, CanFrame::new(0x041, &[1, 2]).unwrap());
        let mut out = Vec::new();
        bus.deliver_until(100, &mut out);
        assert!(out.is_empty());
        bus.deliver_until(1_000, &mut out);
        assert_eq!(out.len(), 1);
        assert!(out[0].t_us > 100);
    }

    #[test]
    fn nodes_send_decimated_state_every_event_and_heartbeats() {
        let scenario = builtin("braking").unwrap();
        let thresholds = Thresholds::default();
        let mut sim = ClosedLoop::new(&scenario, &thresholds, 1).unwrap();
        let mut link = NodeLink::new(NodeId::new(1).unwrap());
        let mut frames = Vec::new();
        let mut events = 0;
        for _ in 0..2000 {
            let tick = sim.step();
            events += tick.outputs[0].events.len();
            link.frames(
                &tick.outputs[0],
                &thresholds.reporting,
                1,
                0.001,
                &mut frames,
            );
        }
        let count = |kind: MessageType| {
            frames
                .iter()
                .filter(|f| CanMessage::decode(f).unwrap().1.message_type() == kind)
                .count()
        };
        // 2 s at the default 200 Hz and 10 Hz.
        assert_eq!(count(MessageType::WheelState), 400);
        assert_eq!(count(MessageType::Heartbeat), 20);
        assert!(events > 0);
        assert_eq!(count(MessageType::EventStatus), events);
    }

    /// The `braking` scenario's two nodes on the simulated bus, as a candump log.
    fn braking_log() -> String {
        let scenario = builtin("braking").unwrap();
        let thresholds = Thresholds::default();
        let mut sim = ClosedLoop::new(&scenario, &thresholds, 1).unwrap();
        let mut links = [
            NodeLink::new(NodeId::new(1).unwrap()),
            NodeLink::new(NodeId::new(2).unwrap()),
        ];
        let mut bus = SimBus::new();
        let mut frames = Vec::new();
        let mut delivered = Vec::new();
        // A fixed epoch keeps the log reproducible: 2026-01-01T00:00:00Z.
        let epoch_us = 1_767_225_600_000_000_i64;
        let mut log = String::new();
        while !sim.is_finished() {
            let tick = sim.step();
            let t_us = tick.tick.t_ms * 1000;
            for (link, output) in links.iter_mut().zip(&tick.outputs) {
                frames.clear();
                link.frames(
                    output,
                    &thresholds.reporting,
                    thresholds.version,
                    0.001,
                    &mut frames,
                );
                for frame in &frames {
                    bus.send(t_us, *frame);
                }
            }
            delivered.clear();
            bus.deliver_until(t_us + 1000, &mut delivered);
            for d in &delivered {
                let record = CandumpRecord {
                    t_unix_us: epoch_us + d.t_us as i64,
                    interface: "vcan0".into(),
                    frame: d.frame,
                };
                log.push_str(&record.to_string());
                log.push('\n');
            }
        }
        log
    }

    fn fixture_path() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/braking.candump")
    }

    /// `DATCOS_BLESS=1 cargo test -p datcos-agent candump_fixture` rewrites the fixture.
    #[test]
    fn candump_fixture_is_the_simulated_bus_of_the_braking_scenario() {
        let log = braking_log();
        if std::env::var_os("DATCOS_BLESS").is_some() {
            std::fs::write(fixture_path(), &log).unwrap();
        }
        let fixture = std::fs::read_to_string(fixture_path()).unwrap();
        assert_eq!(fixture, log, "regenerate with DATCOS_BLESS=1");
    }

    #[test]
    fn candump_fixture_decodes_to_its_expected_messages() {
        let file = std::fs::File::open(fixture_path()).unwrap();
        let mut state = [0; 2];
        let mut heartbeats = 0;
        let mut braking_starts = 0;
        let mut last_t = 0;
        for record in CandumpReader::new(std::io::BufReader::new(file)) {
            let record = record.unwrap();
            assert!(record.t_unix_us >= last_t, "bus order is time order");
            last_t = record.t_unix_us;
            let (node, message) = CanMessage::decode(&record.frame).unwrap();
            match message {
                CanMessage::WheelState(_) => state[usize::from(node.get() - 1)] += 1,
                CanMessage::Heartbeat(_) => heartbeats += 1,
                CanMessage::EventStatus(e) => {
                    if e.kind == EventKind::BrakingSlip && e.phase == Phase::Start {
                        braking_starts += 1;
                    }
                }
                other => panic!("a node does not send {other:?}"),
            }
        }
        // 2.5 s at 200 Hz per node, 10 Hz heartbeats from both.
        assert_eq!(state, [500, 500]);
        assert_eq!(heartbeats, 50);
        assert!(
            braking_starts >= 2,
            "both wheels slide when the reference steps to zero"
        );
    }
}
