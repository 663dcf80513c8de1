//! A simulated 1 Mbit/s CAN bus: frames queue, the lowest identifier wins
//! arbitration whenever the bus falls idle, and each frame occupies the
//! wire for its worst-case bit time. The simulated robot's nodes and main
//! computer talk through it.

use std::collections::VecDeque;

use datcos_core::can::bus_load::{DATCOS_BITRATE_BPS, frame_bits_worst_case};
use datcos_core::can::{CanFrame, RawFrame};

/// What the bus needs of a frame: its place in arbitration and its length.
pub trait BusFrame: Copy {
    /// Lower wins arbitration.
    fn arbitration_key(&self) -> u32;
    /// Bit times with the most stuff bits its content can cause.
    fn bits_worst_case(&self) -> u32;
}

impl BusFrame for CanFrame {
    fn arbitration_key(&self) -> u32 {
        u32::from(self.id())
    }

    fn bits_worst_case(&self) -> u32 {
        frame_bits_worst_case(usize::from(self.len()))
    }
}

impl BusFrame for RawFrame {
    fn arbitration_key(&self) -> u32 {
        RawFrame::arbitration_key(self)
    }

    fn bits_worst_case(&self) -> u32 {
        RawFrame::bits_worst_case(self)
    }
}

/// A frame on the simulated bus, with the time its last bit left the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Delivered<F = CanFrame> {
    /// When the frame was complete, microseconds of bus time.
    pub t_us: u64,
    /// The frame.
    pub frame: F,
}

/// Frames the simulated bus holds without growing its queue.
const BACKLOG_FRAMES: usize = 64;

/// A 1 Mbit/s CAN bus: frames queue, the lowest identifier wins arbitration
/// whenever the bus falls idle, and each frame occupies it for its
/// worst-case bit time.
#[derive(Debug, Clone)]
pub struct SimBus<F = CanFrame> {
    pending: VecDeque<(u64, F)>,
    busy_until_us: u64,
    bits_sent: u64,
}

impl<F: BusFrame> Default for SimBus<F> {
    fn default() -> Self {
        Self::new()
    }
}

impl<F: BusFrame> SimBus<F> {
    /// An idle bus, with room for the backlog a thresholds transfer
    /// leaves beside the 1 kHz traffic (so the loop never allocates).
    pub fn new() -> Self {
        Self {
            pending: VecDeque::with_capacity(BACKLOG_FRAMES),
            busy_until_us: 0,
            bits_sent: 0,
        }
    }

    /// Queues `frame`, ready to send at `t_us`.
    pub fn send(&mut self, t_us: u64, frame: F) {
        self.pending.push_back((t_us, frame));
    }

    /// Frames whose transmission completes by `t_us`, in bus order.
    pub fn deliver_until(&mut self, t_us: u64, out: &mut Vec<Delivered<F>>) {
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
                .min_by_key(|(_, (_, f))| f.arbitration_key())
                .map(|(i, _)| i);
            let Some(index) = winner else { return };
            let Some((_, frame)) = self.pending.remove(index) else {
                return;
            };
            let bits = u64::from(frame.bits_worst_case());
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
    use crate::closed_loop::ClosedLoop;
    use crate::scenario::builtin;
    use datcos_core::can::node_link::NodeLink;
    use datcos_core::can::{CanMessage, MessageType, NodeId};
    use datcos_core::thresholds::Thresholds;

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
}
