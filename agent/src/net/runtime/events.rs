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

use super::Shared;

/// Puts events in order; keeps them; sends again those the coach may have
/// missed when it comes back.
pub(super) async fn event_task(
    shared: Arc<Shared>,
    mut events: mpsc::UnboundedReceiver<EventMsg>,
    matching: zenoh::matching::MatchingListener<
        zenoh::handlers::FifoChannelHandler<zenoh::matching::MatchingStatus>,
    >,
    lease_ms: u64,
) {
    // Until someone listens, everything put is as good as lost.
    let mut lost_at = Some(Instant::now());
    // Events put in the last lease before the loss was noticed may have
    // died with the link: send those again too.
    let margin = Duration::from_millis(lease_ms.saturating_mul(2));
    let mut listening = true;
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
