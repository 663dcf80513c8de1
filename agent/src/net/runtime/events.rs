//! The event task, which alone puts events on the network, in `seq` order,
//! keeps them in the [`crate::net::event_log::EventLog`] and sends again
//! what the coach may have missed when it comes back into reach; and the
//! snapshot task.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use datcos_core::telemetry::{EventMsg, SnapshotMsg};
use tokio::sync::mpsc;
use tracing::{debug, info, warn};
use zenoh::sample::SampleKind;

use super::Shared;
use crate::net::zenoh_io::EventMatching;

/// The subscription to the coach's liveliness token.
pub(super) type CoachPresence =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// With the coach's liveliness token seen and nobody matching the events
/// this long, the agent declares its publishers again: a session's
/// publishers can stay unmatched after a router restart while everything
/// else is back, and a fresh declaration makes the router answer anew.
/// Longer than a router takes to hear of the coach's subscribers after
/// either comes back (well under a second on a field network).
pub(super) const REMATCH_AFTER: Duration = Duration::from_secs(5);

/// Puts events in order; keeps them; sends again those the coach may have
/// missed when it comes back; declares the publishers again when the coach
/// is there and nobody matches them.
pub(super) async fn event_task(
    shared: Arc<Shared>,
    mut events: mpsc::UnboundedReceiver<EventMsg>,
    mut matching: EventMatching,
    coach: CoachPresence,
    lease_ms: u64,
) {
    // Until someone listens, everything put is as good as lost.
    let mut lost_at = Some(Instant::now());
    // Events put in the last lease before the loss was noticed may have
    // died with the link: send those again too.
    let margin = Duration::from_millis(lease_ms.saturating_mul(2));
    let (mut listening, mut watching) = (true, true);
    // Since when the coach's token is seen; when the publishers were last declared.
    let (mut coach_since, mut declared_at) = (None, Instant::now());
    let mut check = tokio::time::interval(Duration::from_secs(1));
    loop {
        tokio::select! {
            biased;
            status = matching.recv_async(), if listening => {
                let Ok(status) = status else {
                    // The listener is gone with the session: events still go out.
                    listening = false;
                    continue;
                };
                if status.matching() {
                    if let Some(since) = lost_at.take() {
                        resend(&shared, since.checked_sub(margin).unwrap_or(since)).await;
                    }
                } else if lost_at.is_none() {
                    info!("nobody listens to the events: keeping them for the coach");
                    lost_at = Some(Instant::now());
                }
            }
            sample = coach.recv_async(), if watching => match sample {
                Ok(sample) => coach_since = (sample.kind() == SampleKind::Put).then(Instant::now),
                Err(_) => watching = false,
            },
            _ = check.tick() => {
                let (Some(lost), Some(seen)) = (lost_at, coach_since) else { continue };
                if lost.max(seen).max(declared_at).elapsed() < REMATCH_AFTER {
                    continue;
                }
                declared_at = Instant::now();
                if let Some(fresh) = declare_again(&shared).await {
                    (matching, listening) = (fresh, true);
                    if shared.publisher.event_matched().await.unwrap_or(false) {
                        resend(&shared, lost.checked_sub(margin).unwrap_or(lost)).await;
                        lost_at = None;
                    }
                }
            }
            event = events.recv() => {
                let Some(event) = event else { return };
                if let Err(e) = shared.publisher.event(&event).await {
                    warn!(seq = event.seq, "event kept, not sent: {e}");
                }
                shared.events_sent.fetch_add(1, Ordering::Relaxed);
                if let Ok(mut log) = shared.log.lock() {
                    log.push(event, Instant::now());
                }
            }
        }
    }
}

/// Declares the publishers again; the new event publisher's matching
/// listener, or `None` (said) if Zenoh refused.
async fn declare_again(shared: &Shared) -> Option<EventMatching> {
    warn!(
        "the coach is there but nobody has matched the events for {REMATCH_AFTER:?}: declaring the publishers again"
    );
    shared.declared_again.fetch_add(1, Ordering::Relaxed);
    let fresh = match shared.publisher.declare_again().await {
        Ok(()) => shared.publisher.event_matching().await,
        Err(e) => Err(e),
    };
    fresh
        .inspect_err(|e| warn!("declaring the publishers again: {e}"))
        .ok()
}

async fn resend(shared: &Shared, since: Instant) {
    let again: Vec<EventMsg> = shared
        .log
        .lock()
        .map(|log| log.put_since(since).cloned().collect())
        .unwrap_or_default();
    if again.is_empty() {
        info!("the coach is back: no kept event to send again");
        return;
    }
    info!(
        "the coach is back: sending {} kept events again from seq {}",
        again.len(),
        again[0].seq
    );
    for event in &again {
        if let Err(e) = shared.publisher.event(event).await {
            warn!(seq = event.seq, "kept event not sent again: {e}");
        }
    }
}

pub(super) async fn snapshot_task(shared: Arc<Shared>, mut snapshots: mpsc::Receiver<SnapshotMsg>) {
    while let Some(snapshot) = snapshots.recv().await {
        if let Err(e) = shared.publisher.snapshot(&snapshot).await {
            debug!("snapshot not sent: {e}");
        }
    }
}
