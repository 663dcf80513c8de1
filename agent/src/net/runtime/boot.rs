//! The thresholds a booting agent runs: the server's (asked again within
//! the boot timeout while no queryable answers), else the last set applied
//! on this robot, else the defaults.

use std::time::{Duration, Instant};

use datcos_core::thresholds::Thresholds;
use tracing::{debug, info, warn};
use zenoh::Session;

use crate::net::thresholds_store::ThresholdsStore;
use datcos_core::telemetry::keys::RobotKeys;

use super::BootSource;

/// The thresholds to boot with: the server's, else the last applied, else
/// the defaults.
pub async fn boot_thresholds(
    session: &Session,
    keys: &RobotKeys,
    store: &ThresholdsStore,
    timeout: Duration,
) -> (Thresholds, BootSource) {
    match fetch_from_server(session, keys, timeout).await {
        Ok(Some(set)) => {
            if let Err(e) = store.save(&set) {
                warn!("keeping the server's thresholds on disk: {e}");
            }
            return (set, BootSource::Server);
        }
        Ok(None) => info!("no thresholds from the server within {timeout:?}"),
        Err(e) => warn!("the server's thresholds are refused: {e}"),
    }
    match store.load() {
        Ok(Some(set)) => (set, BootSource::Disk),
        Ok(None) => (Thresholds::default(), BootSource::Defaults),
        Err(e) => {
            warn!("the saved thresholds are refused, using the defaults: {e}");
            (Thresholds::default(), BootSource::Defaults)
        }
    }
}

/// Between two asks for the boot thresholds.
const BOOT_ASK_AGAIN: Duration = Duration::from_millis(100);

async fn fetch_from_server(
    session: &Session,
    keys: &RobotKeys,
    timeout: Duration,
) -> Result<Option<Thresholds>, String> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if let Some(set) = ask_server(session, keys, left).await? {
            return Ok(Some(set));
        }
        // A query that no queryable is known for ends at once: just after
        // the session opens, its router may not have told it of the
        // server's yet.
        if Instant::now() + BOOT_ASK_AGAIN >= deadline {
            return Ok(None);
        }
        tokio::time::sleep(BOOT_ASK_AGAIN).await;
    }
}

async fn ask_server(
    session: &Session,
    keys: &RobotKeys,
    timeout: Duration,
) -> Result<Option<Thresholds>, String> {
    let replies = session
        .get(keys.server_thresholds())
        .timeout(timeout)
        .await
        .map_err(|e| e.to_string())?;
    while let Ok(reply) = replies.recv_async().await {
        match reply.result() {
            Ok(sample) => {
                let text = sample
                    .payload()
                    .try_to_string()
                    .map_err(|e| e.to_string())?;
                return Thresholds::from_json(&text)
                    .map(Some)
                    .map_err(|e| e.to_string());
            }
            Err(e) => debug!(
                "server thresholds query answered with an error: {}",
                e.payload().try_to_string().unwrap_or_default()
            ),
        }
    }
    Ok(None)
}
