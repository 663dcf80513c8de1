//! The live stream (`/api/v1/live`, WebSocket): every message the robots
//! send, and presence, as one JSON object `{"type", "robot", "data"}` per
//! frame. Each client filters by type and robot and asks for a wheel-state
//! rate (server-side downsampling); it may change its filter at any time by
//! sending `{"types": [...], "robots": [...], "state_hz": N}`.
//!
//! Messages are serialised once and fanned out through a broadcast channel:
//! a client that falls behind loses its oldest messages (it is told how
//! many, and they are counted), and never slows the others or the recorder.

use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use axum::extract::ws::{Message, Utf8Bytes, WebSocket};
use futures_util::SinkExt as _;
use serde::Deserialize;
use tokio::sync::broadcast;

/// Messages a client may fall behind by before it loses the oldest.
pub const CLIENT_BACKLOG: usize = 4096;
/// Wheel-state rate per wheel a client gets unless it asks otherwise, Hz.
pub const DEFAULT_STATE_HZ: f64 = 25.0;

/// One message of the stream, serialised once.
#[derive(Debug, Clone)]
pub struct LiveMessage {
    /// `state`, `event`, `snapshot`, `health`, `pose`, `presence`, `alert`.
    pub kind: &'static str,
    /// The robot it is about.
    pub robot: String,
    /// The key it came on (per-wheel downsampling keys on it).
    pub key: String,
    /// The frame's JSON text.
    pub json: Utf8Bytes,
}

/// The fan-out and its counters.
#[derive(Debug)]
pub struct LiveHub {
    sender: broadcast::Sender<Arc<LiveMessage>>,
    clients: AtomicU64,
    dropped: AtomicU64,
}

impl Default for LiveHub {
    fn default() -> Self {
        Self {
            sender: broadcast::channel(CLIENT_BACKLOG).0,
            clients: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        }
    }
}

impl LiveHub {
    /// Sends `data` (a JSON document) as a message of `kind` about `robot`
    /// received on `key`. Nothing waits: with no client it goes nowhere.
    pub fn publish(&self, kind: &'static str, robot: &str, key: &str, data: &str) {
        if !self.has_clients() {
            return;
        }
        let robot_json = serde_json::to_string(robot).unwrap_or_else(|_| "\"\"".into());
        let json = format!("{{\"type\":\"{kind}\",\"robot\":{robot_json},\"data\":{data}}}");
        let _ = self.sender.send(Arc::new(LiveMessage {
            kind,
            robot: robot.to_owned(),
            key: key.to_owned(),
            json: json.into(),
        }));
    }

    /// Whether anyone listens: with no client, nothing need be formatted.
    pub fn has_clients(&self) -> bool {
        self.sender.receiver_count() > 0
    }

    /// Clients connected now.
    pub fn clients(&self) -> u64 {
        self.clients.load(Ordering::Relaxed)
    }

    /// Messages clients lost by falling behind, all clients.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// What a client wants.
#[derive(Debug, Clone, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Filter {
    /// Message types; all when absent.
    pub types: Option<BTreeSet<String>>,
    /// Robots; all when absent.
    pub robots: Option<BTreeSet<String>>,
    /// Wheel states per second per wheel.
    pub state_hz: Option<f64>,
}

impl Filter {
    /// A filter from the query string's comma lists (`types=state,event`).
    pub fn from_query(
        types: Option<&str>,
        robots: Option<&str>,
        state_hz: Option<f64>,
    ) -> Result<Self, (String, &'static str)> {
        let list = |s: Option<&str>| {
            s.map(|s| {
                s.split(',')
                    .filter(|p| !p.is_empty())
                    .map(str::to_owned)
                    .collect()
            })
        };
        let filter = Self {
            types: list(types),
            robots: list(robots),
            state_hz,
        };
        filter.check()?;
        Ok(filter)
    }

    /// Refuses unknown types and rates out of range, naming the field.
    pub fn check(&self) -> Result<(), (String, &'static str)> {
        const TYPES: [&str; 7] = [
            "state", "event", "snapshot", "health", "pose", "presence", "alert",
        ];
        if let Some(t) = self
            .types
            .iter()
            .flatten()
            .find(|t| !TYPES.contains(&t.as_str()))
        {
            return Err((format!("unknown message type '{t}'"), "types"));
        }
        if let Some(hz) = self.state_hz
            && !(hz.is_finite() && hz > 0.0 && hz <= 1000.0)
        {
            return Err((
                "state_hz must be above 0 and at most 1000".into(),
                "state_hz",
            ));
        }
        Ok(())
    }

    fn wants(&self, message: &LiveMessage) -> bool {
        self.types.as_ref().is_none_or(|t| t.contains(message.kind))
            && self
                .robots
                .as_ref()
                .is_none_or(|r| r.contains(&message.robot))
    }
}

/// Frames one client is written at once before they are flushed.
const FRAMES_PER_FLUSH: usize = 64;
/// Messages looked at in one batch, written or filtered out: a client that
/// wants little of a busy stream still yields to the others.
const MESSAGES_PER_BATCH: usize = 8 * FRAMES_PER_FLUSH;

/// What of the stream one client gets: its filter and the wheel-state pace.
struct ClientView {
    filter: Filter,
    last_state: HashMap<String, Instant>,
}

impl ClientView {
    /// The frame `message` makes for this client, if it wants it now.
    fn frame(&mut self, message: &LiveMessage) -> Option<Message> {
        if !self.filter.wants(message) {
            return None;
        }
        if message.kind == "state" {
            let hz = self.filter.state_hz.unwrap_or(DEFAULT_STATE_HZ);
            let gap = Duration::from_secs_f64(1.0 / hz);
            let now = Instant::now();
            // A little slack so 50 Hz asked of 50 Hz keeps every one.
            match self.last_state.get(&message.key) {
                Some(t) if now.duration_since(*t) < gap.mul_f64(0.8) => return None,
                _ => {
                    self.last_state.insert(message.key.clone(), now);
                }
            }
        }
        Some(Message::Text(message.json.clone()))
    }
}

/// A live client's read buffer. A client sends only its filter, a few
/// hundred bytes; and the WebSocket zero-fills its whole read buffer each
/// time it looks for a message, as [`serve_client`] does after every batch
/// it writes: at the default 128 KiB that was the largest single cost of a
/// server with a dashboard open. A longer message still grows it.
pub const READ_BUFFER_BYTES: usize = 4096;

/// Serves one client until it goes. What the stream holds when the client
/// is woken is written as one batch and flushed once: one write for a
/// burst, not one per frame.
pub async fn serve_client(mut socket: WebSocket, hub: Arc<LiveHub>, filter: Filter) {
    hub.clients.fetch_add(1, Ordering::Relaxed);
    let mut messages = hub.sender.subscribe();
    let mut view = ClientView {
        filter,
        last_state: HashMap::new(),
    };
    loop {
        tokio::select! {
            received = messages.recv() => {
                if write_batch(&mut socket, &hub, &mut messages, &mut view, received).await.is_err() {
                    break;
                }
            }
            incoming = socket.recv() => match incoming {
                Some(Ok(Message::Text(text))) => {
                    let update: Result<Filter, _> = serde_json::from_str(text.as_str());
                    let reply = match update.map_err(|e| (e.to_string(), "filter")).and_then(|f| f.check().map(|()| f)) {
                        Ok(f) => { view.filter = f; "{\"type\":\"filter\",\"ok\":true}".to_owned() }
                        Err((error, field)) => serde_json::json!({"type": "filter", "ok": false, "error": error, "field": field}).to_string(),
                    };
                    if socket.send(Message::Text(reply.into())).await.is_err() {
                        break;
                    }
                }
                Some(Ok(Message::Close(_)) | Err(_)) | None => break,
                Some(Ok(_)) => {}
            },
        }
    }
    hub.clients.fetch_sub(1, Ordering::Relaxed);
}

/// Writes `first` and whatever else the stream holds already (up to
/// [`FRAMES_PER_FLUSH`] frames of [`MESSAGES_PER_BATCH`] messages), then
/// flushes. `Err` when the client is gone or the stream closed.
async fn write_batch(
    socket: &mut WebSocket,
    hub: &LiveHub,
    messages: &mut broadcast::Receiver<Arc<LiveMessage>>,
    view: &mut ClientView,
    first: Result<Arc<LiveMessage>, broadcast::error::RecvError>,
) -> Result<(), ()> {
    use broadcast::error::{RecvError, TryRecvError};
    let mut next = Some(first);
    let (mut written, mut examined) = (0, 0);
    while let Some(received) = next.take() {
        examined += 1;
        let frame = match received {
            Ok(message) => view.frame(&message),
            Err(RecvError::Lagged(lost)) => {
                hub.dropped.fetch_add(lost, Ordering::Relaxed);
                Some(Message::Text(
                    format!("{{\"type\":\"dropped\",\"count\":{lost}}}").into(),
                ))
            }
            Err(RecvError::Closed) => return Err(()),
        };
        if let Some(frame) = frame {
            socket.feed(frame).await.map_err(|_| ())?;
            written += 1;
        }
        if written < FRAMES_PER_FLUSH && examined < MESSAGES_PER_BATCH {
            next = match messages.try_recv() {
                Ok(message) => Some(Ok(message)),
                Err(TryRecvError::Lagged(lost)) => Some(Err(RecvError::Lagged(lost))),
                Err(TryRecvError::Closed) => Some(Err(RecvError::Closed)),
                Err(TryRecvError::Empty) => None,
            };
        }
    }
    socket.flush().await.map_err(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_are_read_and_checked() {
        let f = Filter::from_query(Some("state,event"), Some("r1"), Some(10.0)).unwrap_or_default();
        let message = |kind, robot: &str| LiveMessage {
            kind,
            robot: robot.to_owned(),
            key: String::new(),
            json: Utf8Bytes::from_static("{}"),
        };
        assert!(f.wants(&message("event", "r1")));
        assert!(!f.wants(&message("health", "r1")));
        assert!(!f.wants(&message("event", "r2")));
        assert_eq!(
            Filter::from_query(Some("gossip"), None, None)
                .err()
                .map(|e| e.1),
            Some("types")
        );
        assert_eq!(
            Filter::from_query(None, None, Some(0.0)).err().map(|e| e.1),
            Some("state_hz")
        );
    }
}
