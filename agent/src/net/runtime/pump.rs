//! The pump: the loop's ticks drained every millisecond into the
//! [`Reporter`], wheel state sent in bursts, health at its rate, snapshots
//! queued, events handed to the event task, thresholds applies settled.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, TryRecvError};

use datcos_core::telemetry::{EventMsg, SnapshotMsg};
use tokio::sync::mpsc;
use tracing::debug;

use crate::net::report::{Outgoing, Reporter};
use crate::realtime::rt_loop::{self};
use crate::realtime::tick::{ApplyOutcome, Tick};

use super::{PUMP_PERIOD, Shared};

pub(super) struct Pump {
    pub(super) events: mpsc::UnboundedSender<EventMsg>,
    pub(super) snapshots: mpsc::Sender<SnapshotMsg>,
    pub(super) state_batch_ms: u64,
    pub(super) timing: rt_loop::TimingReader,
}

/// Drains ticks into the reporter until the loop's sender goes; returns the
/// ticks seen.
pub(super) async fn pump(
    shared: Arc<Shared>,
    ticks: Receiver<Tick>,
    mut reporter: Reporter,
    out: Pump,
) -> u64 {
    let mut every = tokio::time::interval(PUMP_PERIOD);
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut messages = Vec::new();
    // Wheel state and tracker fixes, sent together in bursts.
    let mut batch: Vec<Outgoing> = Vec::new();
    let mut next_flush_ms = 0;
    // The first health waits for the loop's first timing window.
    let mut next_health_ms = 1000;
    let mut last_health: Option<(u64, u64)> = None;
    let mut seen = 0_u64;
    let mut snapshots_refused = 0_u64;
    loop {
        every.tick().await;
        let mut ended = false;
        loop {
            let tick = match ticks.try_recv() {
                Ok(tick) => tick,
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    ended = true;
                    break;
                }
            };
            seen += 1;
            if let Some(outcome) = tick.applied {
                settle_apply(&shared, &mut reporter, outcome);
            }
            messages.clear();
            reporter.on_tick(&tick, &mut messages);
            for message in messages.drain(..) {
                match message {
                    state @ (Outgoing::State(_) | Outgoing::Pose(_)) => batch.push(state),
                    Outgoing::Event(event) => {
                        // The event task outlives the pump.
                        let _ = out.events.send(event);
                    }
                    Outgoing::Snapshot(snapshot) => {
                        if out.snapshots.try_send(snapshot).is_err() {
                            snapshots_refused += 1;
                        }
                    }
                }
            }
            if tick.t_ms >= next_flush_ms {
                next_flush_ms = tick.t_ms + out.state_batch_ms.max(1);
                publish_batch(&shared, &mut batch).await;
            }
            if tick.t_ms >= next_health_ms {
                let rate = f64::from(reporter.rates().health_rate_hz).max(0.01);
                next_health_ms = tick.t_ms + (1000.0 / rate) as u64;
                let bus_load = last_health.map(|(t_ms, bits)| {
                    let span_s = (tick.t_ms.saturating_sub(t_ms)).max(1) as f64 / 1000.0;
                    (tick.bus_bits.saturating_sub(bits) as f64 / span_s / 1e6) as f32
                });
                last_health = Some((tick.t_ms, tick.bus_bits));
                let timing = out.timing.latest();
                let buffered = shared.log.lock().map_or(0, |l| l.len() as u64);
                let mut health = reporter.health(
                    &tick,
                    &timing,
                    shared.publisher.bytes_sent(),
                    buffered,
                    bus_load.filter(|_| tick.bus_bits > 0),
                );
                health.dropped_samples = out.timing.dropped_total();
                health.snapshots_dropped += snapshots_refused;
                if let Err(e) = shared.publisher.health(&health).await {
                    debug!("health not sent: {e}");
                }
            }
        }
        if ended {
            publish_batch(&shared, &mut batch).await;
            return seen;
        }
    }
}

async fn publish_batch(shared: &Shared, batch: &mut Vec<Outgoing>) {
    for message in batch.drain(..) {
        let sent = match &message {
            Outgoing::State(state) => shared.publisher.state(state).await,
            Outgoing::Pose(pose) => shared.publisher.pose(pose).await,
            Outgoing::Event(_) | Outgoing::Snapshot(_) => Ok(()),
        };
        if let Err(e) = sent {
            debug!("wheel state or pose not sent: {e}");
        }
    }
}

/// A thresholds transfer ended: answer whoever waits for this set, and let
/// the reporter follow it if applied. The outcome of a set whose asker gave
/// up waiting finds no one.
fn settle_apply(shared: &Shared, reporter: &mut Reporter, outcome: ApplyOutcome) {
    let version = match outcome {
        ApplyOutcome::Applied { version } | ApplyOutcome::Rejected { version, .. } => version,
    };
    let pending = shared
        .pending
        .lock()
        .ok()
        .and_then(|mut slot| slot.take_if(|p| p.set.version == version));
    let Some(pending) = pending else { return };
    if matches!(outcome, ApplyOutcome::Applied { .. }) {
        reporter.set_rates(&pending.set.reporting);
        if let Ok(mut active) = shared.active.lock() {
            *active = pending.set;
        }
    }
    let _ = pending.reply.send(outcome);
}
