//! The robot's main computer in the 1 kHz loop, the same for every source:
//! it reads the nodes' frames, runs motion control (the script's command, or
//! teleop while one holds) and sends the references, and carries thresholds
//! to both nodes as CAN transfers. A set runs only once both nodes ack it;
//! when one refuses or stays silent, the other is rolled back, so the two
//! wheels never run different sets.

use std::collections::VecDeque;

use datcos_core::can::{
    CanFrame, CanMessage, NodeId, ReferenceCommand, ThresholdAck, ThresholdResult, threshold_frames,
};
use datcos_core::thresholds::{FIELD_COUNT, Thresholds};
use datcos_core::traction::TractionMode;

use crate::realtime::main_side::{MainSide, NodeMessage};
use crate::realtime::motion::{BodyCommand, MotionControl, TeleopHold};
use crate::realtime::tick::{ApplyFailure, ApplyOutcome, EventSite, LoopCommand, Tick, WheelRow};

/// Transfer frames sent per millisecond: about 40 % of a 1 Mbit/s bus, so
/// a set reaches both nodes beside the regular traffic (two nodes' frames,
/// `2 (FIELD_COUNT + 2) / 3` ms: some 125 ms) and a `SocketCAN` transmit
/// queue never overflows.
pub const TRANSFER_FRAMES_PER_MS: usize = 3;

/// How long the nodes have to ack a transfer, ms.
pub const TRANSFER_TIMEOUT_MS: u64 = 1000;

/// Frames of one transfer to one node.
const FRAMES_PER_TRANSFER: usize = FIELD_COUNT + 2;

#[derive(Debug, Clone, Copy)]
struct Transfer {
    thresholds: Thresholds,
    started_ms: u64,
    acks: [Option<ThresholdAck>; 2],
}

/// The main computer's share of the loop.
#[derive(Debug, Clone)]
pub struct MainComputer {
    nodes: [NodeId; 2],
    link: MainSide,
    motion: MotionControl,
    measured_mps: [f64; 2],
    refs_mps: [f32; 2],
    ref_seq: u8,
    teleop: TeleopHold,
    running: Thresholds,
    transfer: Option<Transfer>,
    refused: Option<ApplyOutcome>,
    outbox: VecDeque<CanFrame>,
    t_ms: u64,
}

impl MainComputer {
    /// The main computer of a robot whose wheels (left, right) are served by
    /// `nodes`, `track_width_m` apart, the nodes running `thresholds`.
    pub fn new(nodes: [NodeId; 2], track_width_m: f64, thresholds: &Thresholds) -> Self {
        Self {
            nodes,
            link: MainSide::new(&nodes),
            motion: MotionControl::new(track_width_m),
            measured_mps: [0.0; 2],
            refs_mps: [0.0; 2],
            ref_seq: 0,
            teleop: TeleopHold::default(),
            running: *thresholds,
            transfer: None,
            refused: None,
            // A transfer to both nodes and a rollback to one fit without growing.
            outbox: VecDeque::with_capacity(3 * FRAMES_PER_TRANSFER),
            t_ms: 0,
        }
    }

    /// The thresholds every node runs.
    pub fn running(&self) -> &Thresholds {
        &self.running
    }

    /// Takes `thresholds` as running without a transfer: for a source whose
    /// nodes cannot be told (a replayed log).
    pub fn assume_running(&mut self, thresholds: &Thresholds) {
        self.running = *thresholds;
    }

    /// The motion control.
    pub fn motion(&self) -> &MotionControl {
        &self.motion
    }

    /// Whether a thresholds transfer waits for its acks.
    pub fn transfer_open(&self) -> bool {
        self.transfer.is_some()
    }

    /// Takes a command from the network side. A transfer that cannot start
    /// is answered in the next tick.
    pub fn command(&mut self, command: LoopCommand) {
        match command {
            LoopCommand::ApplyThresholds(thresholds) => {
                if self.transfer.is_some() {
                    self.refused = Some(ApplyOutcome::Rejected {
                        version: thresholds.version,
                        wheel: None,
                        failure: ApplyFailure::Busy,
                    });
                    return;
                }
                for node in self.nodes {
                    self.outbox.extend(threshold_frames(&thresholds, node));
                }
                self.transfer = Some(Transfer {
                    thresholds,
                    started_ms: self.t_ms,
                    acks: [None; 2],
                });
            }
            LoopCommand::Teleop {
                speed_mps,
                yaw_rate_rad_s,
                hold_ms,
            } => {
                let command = BodyCommand {
                    speed_mps,
                    yaw_rate_rad_s,
                };
                self.teleop.hold(command, self.t_ms, hold_ms);
            }
        }
    }

    /// One millisecond's output to the nodes: motion control on `script`
    /// (unless teleop holds), both references, and the next transfer frames.
    pub fn drive(&mut self, script: BodyCommand, send: &mut impl FnMut(CanFrame)) {
        let command = self.teleop.command(script, self.t_ms);
        let refs = self.motion.step(command, self.measured_mps, 0.001);
        for (i, node) in self.nodes.iter().enumerate() {
            let reference = ReferenceCommand::from_physical(refs[i] as f32, 0.0, self.ref_seq);
            self.refs_mps[i] = reference.ref_mps();
            send(CanMessage::Reference(reference).encode(*node));
        }
        self.ref_seq = self.ref_seq.wrapping_add(1);
        for _ in 0..TRANSFER_FRAMES_PER_MS {
            let Some(frame) = self.outbox.pop_front() else {
                break;
            };
            send(frame);
        }
    }

    /// Reads one frame from the bus into `tick`: a wheel-state frame becomes
    /// that wheel's row. Frames that are not a node's are counted by the
    /// link and otherwise ignored.
    pub fn receive(&mut self, frame: &CanFrame, tick: &mut Tick) {
        let Ok((wheel, message)) = self.link.receive(frame) else {
            return;
        };
        match message {
            NodeMessage::State(state) => {
                self.measured_mps[wheel] = f64::from(state.speed_mps());
                tick.rows[wheel] = Some(WheelRow {
                    current_a: state.current_a(),
                    speed_mps: state.speed_mps(),
                    ref_mps: self.refs_mps[wheel],
                    state: state.state,
                    tcs_index: state.tcs_index(),
                    slip_ratio: None,
                    mu_est: None,
                    optimal_slip: None,
                    contact_force_n: None,
                    mu_gradient: None,
                });
                tick.row_period_us =
                    (1e6 / self.running.reporting.can_state_rate_hz.max(1.0)).round() as u32;
            }
            NodeMessage::Reference(reference) => self.refs_mps[wheel] = reference.ref_mps(),
            NodeMessage::Event(status) => {
                let event = status.to_event();
                self.motion.on_event(wheel, &event);
                tick.push_event(EventSite::Wheel(wheel), event);
            }
            NodeMessage::ThresholdAck(ack) => self.on_ack(wheel, ack, tick),
            NodeMessage::Heartbeat(_) => {}
        }
    }

    fn on_ack(&mut self, wheel: usize, ack: ThresholdAck, tick: &mut Tick) {
        let Some(transfer) = self.transfer.as_mut() else {
            return;
        };
        if ack.version != transfer.thresholds.version {
            return;
        }
        transfer.acks[wheel] = Some(ack);
        let refused = transfer.acks.iter().enumerate().find_map(|(w, a)| match a {
            Some(ThresholdAck {
                result:
                    ThresholdResult::Rejected {
                        reason,
                        field_index,
                    },
                ..
            }) => Some((w, ApplyFailure::Refused(*reason, *field_index))),
            _ => None,
        });
        if let Some((wheel, failure)) = refused {
            tick.applied = Some(self.abandon(Some(wheel), failure));
        } else if transfer.acks.iter().all(Option::is_some) {
            self.running = transfer.thresholds;
            tick.applied = Some(ApplyOutcome::Applied {
                version: transfer.thresholds.version,
            });
            self.transfer = None;
        }
    }

    /// Ends the open transfer unapplied: the nodes that took it go back to
    /// the running set.
    fn abandon(&mut self, wheel: Option<usize>, failure: ApplyFailure) -> ApplyOutcome {
        let Some(transfer) = self.transfer.take() else {
            return ApplyOutcome::Rejected {
                version: self.running.version,
                wheel,
                failure,
            };
        };
        // Whatever of the transfer has not gone out yet never will.
        self.outbox.clear();
        for (node, ack) in self.nodes.iter().zip(transfer.acks) {
            let took_it = !matches!(
                ack,
                Some(ThresholdAck {
                    result: ThresholdResult::Rejected { .. },
                    ..
                })
            );
            if took_it {
                self.outbox.extend(threshold_frames(&self.running, *node));
            }
        }
        ApplyOutcome::Rejected {
            version: transfer.thresholds.version,
            wheel,
            failure,
        }
    }

    /// Closes the millisecond: a transfer's timeout, the counters and the
    /// robot's state go into `tick`.
    pub fn finish(&mut self, tick: &mut Tick) {
        if let Some(refused) = self.refused.take() {
            tick.applied = Some(refused);
        }
        if let Some(transfer) = self.transfer
            && self.t_ms >= transfer.started_ms + TRANSFER_TIMEOUT_MS
        {
            let silent = transfer.acks.iter().position(Option::is_none);
            tick.applied = Some(self.abandon(silent, ApplyFailure::NoAnswer));
        }
        tick.link = self.link.counters();
        tick.odometry = *self.motion.odometry();
        tick.odometry_degraded = self.motion.odometry_degraded();
        tick.reaction = self.motion.reaction();
        tick.teleop = self.teleop.active();
        tick.thresholds_version = self.running.version;
        tick.traction_mode = TractionMode::of(&self.running.traction);
        self.t_ms += 1;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::can::node_link::{NodeCommand, NodeLink};
    use datcos_core::can::{RejectReason, ThresholdRejection};

    fn nodes() -> [NodeId; 2] {
        [NodeId::new(1).unwrap(), NodeId::new(2).unwrap()]
    }

    /// Runs `ms` milliseconds with nodes that answer as `answer` says.
    fn run(
        main: &mut MainComputer,
        links: &mut [NodeLink; 2],
        ms: usize,
        answer: impl Fn(usize, Result<Thresholds, ThresholdRejection>) -> Option<ThresholdAck>,
    ) -> Vec<ApplyOutcome> {
        let mut outcomes = Vec::new();
        for _ in 0..ms {
            let mut tick = Tick::new(0, 0);
            let mut sent = Vec::new();
            main.drive(BodyCommand::default(), &mut |f| sent.push(f));
            for frame in &sent {
                for (wheel, link) in links.iter_mut().enumerate() {
                    if let Some(NodeCommand::Thresholds(result)) = link.receive(frame)
                        && let Some(ack) = answer(wheel, result)
                    {
                        main.receive(&link.ack(ack), &mut tick);
                    }
                }
            }
            main.finish(&mut tick);
            outcomes.extend(tick.applied);
        }
        outcomes
    }

    #[allow(clippy::large_types_passed_by_value)]
    fn ack_of(result: Result<Thresholds, ThresholdRejection>) -> ThresholdAck {
        match result {
            Ok(t) => ThresholdAck::applied(t.version),
            Err(rejection) => rejection.ack(),
        }
    }

    fn version(v: u32) -> Thresholds {
        Thresholds {
            version: v,
            ..Thresholds::default()
        }
    }

    #[test]
    fn a_set_runs_once_both_nodes_ack_it() {
        let mut main = MainComputer::new(nodes(), 0.4, &version(1));
        let mut links = nodes().map(NodeLink::new);
        main.command(LoopCommand::ApplyThresholds(version(2)));
        // Both nodes' frames at the transfer's pace, and a few ms for the acks.
        let frames = 2 * (FIELD_COUNT + 2);
        let ms = frames.div_ceil(TRANSFER_FRAMES_PER_MS) + 10;
        let outcomes = run(&mut main, &mut links, ms, |_, r| Some(ack_of(r)));
        assert_eq!(outcomes, vec![ApplyOutcome::Applied { version: 2 }]);
        assert_eq!(main.running().version, 2);
        assert!(!main.transfer_open());
    }

    #[test]
    fn one_node_refusing_rolls_the_other_back() {
        let mut main = MainComputer::new(nodes(), 0.4, &version(1));
        let mut links = nodes().map(NodeLink::new);
        main.command(LoopCommand::ApplyThresholds(version(2)));
        let refused = ThresholdRejection {
            version: 2,
            reason: RejectReason::CrcMismatch,
            field_index: datcos_core::can::NO_FIELD,
        };
        let outcomes = run(&mut main, &mut links, 200, |wheel, r| {
            Some(if wheel == 1 && r.is_ok_and(|t| t.version == 2) {
                refused.ack()
            } else {
                ack_of(r)
            })
        });
        assert_eq!(
            outcomes,
            vec![ApplyOutcome::Rejected {
                version: 2,
                wheel: Some(1),
                failure: ApplyFailure::Refused(RejectReason::CrcMismatch, 0xFFFF),
            }]
        );
        assert_eq!(main.running().version, 1);
        // The left node got version 1 again: a second transfer is accepted.
        main.command(LoopCommand::ApplyThresholds(version(3)));
        assert!(main.transfer_open());
    }

    #[test]
    fn a_silent_node_times_the_transfer_out_and_a_second_one_waits_its_turn() {
        let mut main = MainComputer::new(nodes(), 0.4, &version(1));
        let mut links = nodes().map(NodeLink::new);
        main.command(LoopCommand::ApplyThresholds(version(2)));
        main.command(LoopCommand::ApplyThresholds(version(3)));
        let outcomes = run(&mut main, &mut links, 1100, |wheel, r| {
            (wheel == 0).then(|| ack_of(r))
        });
        assert_eq!(
            outcomes,
            vec![
                ApplyOutcome::Rejected {
                    version: 3,
                    wheel: None,
                    failure: ApplyFailure::Busy,
                },
                ApplyOutcome::Rejected {
                    version: 2,
                    wheel: Some(1),
                    failure: ApplyFailure::NoAnswer,
                }
            ]
        );
        assert_eq!(main.running().version, 1);
    }

    #[test]
    fn teleop_holds_for_its_time_then_the_script_drives_again() {
        let mut main = MainComputer::new(nodes(), 0.4, &Thresholds::default());
        main.command(LoopCommand::Teleop {
            speed_mps: 1.0,
            yaw_rate_rad_s: 0.0,
            hold_ms: 5,
        });
        let mut refs = Vec::new();
        for _ in 0..8 {
            let mut tick = Tick::new(0, 0);
            let mut sent = Vec::new();
            main.drive(BodyCommand::default(), &mut |f| sent.push(f));
            let (_, CanMessage::Reference(r)) = CanMessage::decode(&sent[0]).unwrap() else {
                panic!("the first frame is the left reference");
            };
            main.finish(&mut tick);
            refs.push((r.ref_mps() > 0.5, tick.teleop));
        }
        assert_eq!(refs[..5], [(true, true); 5]);
        assert_eq!(refs[5..], [(false, false); 3]);
    }
}
