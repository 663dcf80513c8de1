//! Zenoh at the edge: the robot's publishers on the keys of DESIGN.md
//! section 2 (the session's configuration is `datcos_net::session`).
//! Wheel state, snapshots and health drop under congestion rather than
//! block; events (reliable, as every publication by default) block for
//! room, so none is lost; everything is JSON with the bytes counted for
//! health.

use std::sync::atomic::{AtomicU64, Ordering};

use datcos_core::telemetry::keys::RobotKeys;
use datcos_core::telemetry::{EventMsg, HealthMsg, PoseMsg, SnapshotMsg, WheelStateMsg};
use serde::Serialize;
use tokio::sync::RwLock;
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};

/// The listener to the event publisher's matching status.
pub type EventMatching = zenoh::matching::MatchingListener<
    zenoh::handlers::FifoChannelHandler<zenoh::matching::MatchingStatus>,
>;

/// A Zenoh operation failed.
#[derive(Debug, thiserror::Error)]
#[error("zenoh: {0}")]
pub struct ZenohError(String);

impl From<datcos_net::session::ConfigError> for ZenohError {
    fn from(e: datcos_net::session::ConfigError) -> Self {
        Self(e.to_string())
    }
}

impl ZenohError {
    fn from_any(e: impl std::fmt::Display) -> Self {
        Self(e.to_string())
    }

    /// The error of anything Zenoh returns.
    pub fn from_display(e: &dyn std::fmt::Display) -> Self {
        Self(e.to_string())
    }
}

/// The robot's publishers and its liveliness token.
pub struct RobotPublisher {
    session: Session,
    keys: RobotKeys,
    wheels: Vec<String>,
    declared: RwLock<Publishers>,
    alive: LivelinessToken,
    bytes_sent: AtomicU64,
}

/// One declaration of every publisher of the robot.
struct Publishers {
    states: Vec<(String, Publisher<'static>)>,
    event: Publisher<'static>,
    snapshot: Publisher<'static>,
    health: Publisher<'static>,
    pose: Publisher<'static>,
}

impl Publishers {
    async fn declare(
        session: &Session,
        keys: &RobotKeys,
        wheels: &[String],
    ) -> Result<Self, ZenohError> {
        let mut states = Vec::with_capacity(wheels.len());
        for wheel in wheels {
            let publisher = session
                .declare_publisher(keys.wheel_state(wheel))
                .encoding(Encoding::APPLICATION_JSON)
                .congestion_control(CongestionControl::Drop)
                .await
                .map_err(ZenohError::from_any)?;
            states.push((wheel.clone(), publisher));
        }
        let event = session
            .declare_publisher(keys.event())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::DataHigh)
            // Sent at once rather than batched: events are few and urgent.
            .express(true)
            .await
            .map_err(ZenohError::from_any)?;
        let snapshot = session
            .declare_publisher(keys.snapshot())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::DataLow)
            .await
            .map_err(ZenohError::from_any)?;
        let health = session
            .declare_publisher(keys.health())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .await
            .map_err(ZenohError::from_any)?;
        let pose = session
            .declare_publisher(keys.pose())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .await
            .map_err(ZenohError::from_any)?;
        Ok(Self {
            states,
            event,
            snapshot,
            health,
            pose,
        })
    }

    async fn undeclare(self) -> Result<(), ZenohError> {
        let every = self.states.into_iter().map(|(_, p)| p);
        for publisher in every.chain([self.event, self.snapshot, self.health, self.pose]) {
            publisher.undeclare().await.map_err(ZenohError::from_any)?;
        }
        Ok(())
    }
}

/// Which of the robot's publishers a message goes out on.
#[derive(Clone, Copy)]
enum Channel<'a> {
    State(&'a str),
    Event,
    Snapshot,
    Health,
    Pose,
}

impl RobotPublisher {
    /// Declares the token and the publishers for `wheels` on `session`.
    pub async fn declare(
        session: &Session,
        keys: RobotKeys,
        wheels: &[&str],
    ) -> Result<Self, ZenohError> {
        let alive = session
            .liveliness()
            .declare_token(keys.alive())
            .await
            .map_err(ZenohError::from_any)?;
        let wheels: Vec<String> = wheels.iter().map(|w| (*w).to_owned()).collect();
        let declared = Publishers::declare(session, &keys, &wheels).await?;
        Ok(Self {
            session: session.clone(),
            keys,
            wheels,
            declared: RwLock::new(declared),
            alive,
            bytes_sent: AtomicU64::new(0),
        })
    }

    /// Declares every publisher afresh and then undeclares the old ones, so
    /// the router hears of them again (and answers with the subscribers it
    /// has now). Messages go out on the old ones until the new are in place.
    pub async fn declare_again(&self) -> Result<(), ZenohError> {
        let fresh = Publishers::declare(&self.session, &self.keys, &self.wheels).await?;
        let old = std::mem::replace(&mut *self.declared.write().await, fresh);
        old.undeclare().await
    }

    /// A listener to whether anyone (the coach) listens to the events, on
    /// the event publisher declared now (it ends when that one is declared
    /// again).
    pub async fn event_matching(&self) -> Result<EventMatching, ZenohError> {
        self.declared
            .read()
            .await
            .event
            .matching_listener()
            .await
            .map_err(ZenohError::from_any)
    }

    /// Whether anyone listens to the events now.
    pub async fn event_matched(&self) -> Result<bool, ZenohError> {
        let declared = self.declared.read().await;
        let status = declared
            .event
            .matching_status()
            .await
            .map_err(ZenohError::from_any)?;
        Ok(status.matching())
    }

    /// Undeclares the liveliness token and the publishers, so the coach
    /// sees the robot leave at once rather than at the lease's end.
    pub async fn undeclare(self) -> Result<(), ZenohError> {
        self.alive.undeclare().await.map_err(ZenohError::from_any)?;
        self.declared.into_inner().undeclare().await
    }

    /// The robot's keys.
    pub fn keys(&self) -> &RobotKeys {
        &self.keys
    }

    /// Payload bytes put on the network so far.
    pub fn bytes_sent(&self) -> u64 {
        self.bytes_sent.load(Ordering::Relaxed)
    }

    async fn put<T: Serialize>(&self, channel: Channel<'_>, message: &T) -> Result<(), ZenohError> {
        let payload = serde_json::to_vec(message).map_err(ZenohError::from_any)?;
        let declared = self.declared.read().await;
        let publisher = match channel {
            Channel::State(wheel) => declared
                .states
                .iter()
                .find(|(w, _)| w == wheel)
                .map(|(_, p)| p)
                .ok_or_else(|| ZenohError(format!("no publisher for wheel '{wheel}'")))?,
            Channel::Event => &declared.event,
            Channel::Snapshot => &declared.snapshot,
            Channel::Health => &declared.health,
            Channel::Pose => &declared.pose,
        };
        self.bytes_sent
            .fetch_add(payload.len() as u64, Ordering::Relaxed);
        publisher.put(payload).await.map_err(ZenohError::from_any)
    }

    /// Publishes one wheel's state.
    pub async fn state(&self, message: &WheelStateMsg) -> Result<(), ZenohError> {
        self.put(Channel::State(&message.wheel), message).await
    }

    /// Publishes an event, reliably.
    pub async fn event(&self, message: &EventMsg) -> Result<(), ZenohError> {
        self.put(Channel::Event, message).await
    }

    /// Publishes a snapshot; dropped rather than queued under congestion.
    pub async fn snapshot(&self, message: &SnapshotMsg) -> Result<(), ZenohError> {
        self.put(Channel::Snapshot, message).await
    }

    /// Publishes a tracker's pose fix.
    pub async fn pose(&self, message: &PoseMsg) -> Result<(), ZenohError> {
        self.put(Channel::Pose, message).await
    }

    /// Publishes health.
    pub async fn health(&self, message: &HealthMsg) -> Result<(), ZenohError> {
        self.put(Channel::Health, message).await
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;
    use datcos_core::events::{Action, EventKind, Level, Phase};
    use datcos_core::telemetry::{SchemaVersion, decode};
    use datcos_net::session::{self, Mode};
    use datcos_testkit::{connecting_to, free_port, listening_on};
    use std::time::Duration;

    /// A slip start of robot `r1` of team `t`, numbered `seq`.
    pub(crate) fn event(seq: u64) -> EventMsg {
        EventMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: "r1".into(),
            wheel: "left".into(),
            seq,
            t_unix_us: 1_767_225_600_000_000,
            kind: EventKind::Slip,
            phase: Phase::Start,
            level: Level::Local,
            action: Action::ReduceReference,
            severity: 0.5,
            duration_ms: None,
            boot_unix_us: None,
        }
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn events_and_liveliness_reach_a_subscriber_on_loopback() {
        let port = free_port();
        let robot_side = listening_on(port);
        let coach_side = connecting_to(port);
        let robot = zenoh::open(session::config(Mode::Peer, &robot_side).unwrap())
            .await
            .unwrap();
        let coach = zenoh::open(session::config(Mode::Peer, &coach_side).unwrap())
            .await
            .unwrap();
        let events = coach
            .declare_subscriber("datcos/@v1/t/*/event")
            .await
            .unwrap();
        let publisher =
            RobotPublisher::declare(&robot, RobotKeys::new("t", "r1"), &["left", "right"])
                .await
                .unwrap();
        // The subscription needs a moment to reach the robot's session.
        tokio::time::sleep(Duration::from_millis(500)).await;
        for seq in 1..=20 {
            publisher.event(&event(seq)).await.unwrap();
        }
        let mut seqs = Vec::new();
        while seqs.len() < 20 {
            let sample = tokio::time::timeout(Duration::from_secs(5), events.recv_async())
                .await
                .unwrap()
                .unwrap();
            assert_eq!(sample.key_expr().as_str(), "datcos/@v1/t/r1/event");
            let message: EventMsg = decode(&sample.payload().to_bytes()).unwrap();
            assert_eq!(message.kind, EventKind::Slip);
            seqs.push(message.seq);
        }
        assert_eq!(seqs, (1..=20).collect::<Vec<_>>(), "reliable and in order");
        assert!(publisher.bytes_sent() > 20 * 100);

        let alive = coach
            .liveliness()
            .get("datcos/@v1/t/*/@alive")
            .await
            .unwrap();
        let reply = tokio::time::timeout(Duration::from_secs(5), alive.recv_async())
            .await
            .unwrap()
            .unwrap();
        assert_eq!(
            reply.result().unwrap().key_expr().as_str(),
            "datcos/@v1/t/r1/@alive"
        );
        drop(publisher);
        robot.close().await.unwrap();
        coach.close().await.unwrap();
    }
}
