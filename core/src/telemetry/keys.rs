//! The contract's key expressions (DESIGN.md section 2): one robot's keys,
//! the team-wide wildcards the coach subscribes to, and a key read back to
//! the team, robot, wheel and message kind it names.
//!
//! ```text
//! datcos/@v1/<team>/<robot>/@alive
//! datcos/@v1/<team>/<robot>/wheel/<wheel>/state
//! datcos/@v1/<team>/<robot>/{event,event/history,snapshot,health,config,cmd,pose}
//! datcos/@v1/<team>/server/{thresholds/<robot>,audit,@alive}
//! ```

use std::fmt;

/// Every key starts here; the version changes only with the contract.
pub const ROOT: &str = "datcos/@v1";

/// The schema name of the server's audit trail of threshold changes
/// (recorded on [`TeamKeys::server_audit`]).
pub const AUDIT_SCHEMA: &str = "datcos.Audit";

/// The messages a robot publishes, each on its own key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageKind {
    /// Decimated state of one wheel (`.../wheel/<wheel>/state`).
    State,
    /// A friction event (`.../event`).
    Event,
    /// The raw 1 kHz window around an event (`.../snapshot`).
    Snapshot,
    /// The robot summary (`.../health`).
    Health,
    /// The external pose (`.../pose`).
    Pose,
}

impl MessageKind {
    /// Every kind, in the order of the contract.
    pub const ALL: [Self; 5] = [
        Self::State,
        Self::Event,
        Self::Snapshot,
        Self::Health,
        Self::Pose,
    ];

    /// The kind's name: the last word of its key.
    pub fn name(self) -> &'static str {
        match self {
            Self::State => "state",
            Self::Event => "event",
            Self::Snapshot => "snapshot",
            Self::Health => "health",
            Self::Pose => "pose",
        }
    }

    /// The schema name recorded channels of this kind carry
    /// ([`super::schemas`]).
    pub fn schema(self) -> &'static str {
        match self {
            Self::State => "datcos.WheelState",
            Self::Event => "datcos.Event",
            Self::Snapshot => "datcos.Snapshot",
            Self::Health => "datcos.Health",
            Self::Pose => "datcos.Pose",
        }
    }

    /// The kind a recorded schema name stands for.
    pub fn of_schema(schema: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.schema() == schema)
    }

    /// What follows `<team>/<robot>/` in a key of this kind; `wheel` fills
    /// a state key.
    fn suffix(self, wheel: &str) -> String {
        match self {
            Self::State => format!("wheel/{wheel}/state"),
            other => other.name().to_owned(),
        }
    }
}

impl fmt::Display for MessageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The key expressions of one robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RobotKeys {
    prefix: String,
    team: String,
    robot: String,
}

impl RobotKeys {
    /// Keys of `robot` in `team`.
    pub fn new(team: &str, robot: &str) -> Self {
        Self {
            prefix: format!("{ROOT}/{team}/{robot}"),
            team: team.to_owned(),
            robot: robot.to_owned(),
        }
    }

    /// The team's name.
    pub fn team(&self) -> &str {
        &self.team
    }

    /// The robot's name.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// The key of a message of `kind`; `wheel` names the wheel of a state.
    pub fn message(&self, kind: MessageKind, wheel: &str) -> String {
        format!("{}/{}", self.prefix, kind.suffix(wheel))
    }

    /// Liveliness token while the agent runs.
    pub fn alive(&self) -> String {
        format!("{}/@alive", self.prefix)
    }

    /// Decimated state of one wheel.
    pub fn wheel_state(&self, wheel: &str) -> String {
        self.message(MessageKind::State, wheel)
    }

    /// Friction events.
    pub fn event(&self) -> String {
        self.message(MessageKind::Event, "")
    }

    /// The queryable of the events the agent keeps: `?since_seq=N` answers
    /// one JSON array of every kept event after `N`, oldest first.
    pub fn event_history(&self) -> String {
        format!("{}/event/history", self.prefix)
    }

    /// The query for the kept events after `since_seq`.
    pub fn event_history_since(&self, since_seq: u64) -> String {
        format!("{}?since_seq={since_seq}", self.event_history())
    }

    /// Raw windows around events.
    pub fn snapshot(&self) -> String {
        self.message(MessageKind::Snapshot, "")
    }

    /// Robot health.
    pub fn health(&self) -> String {
        self.message(MessageKind::Health, "")
    }

    /// The thresholds queryable.
    pub fn config(&self) -> String {
        format!("{}/config", self.prefix)
    }

    /// Motion commands (teleop).
    pub fn cmd(&self) -> String {
        format!("{}/cmd", self.prefix)
    }

    /// External pose.
    pub fn pose(&self) -> String {
        self.message(MessageKind::Pose, "")
    }

    /// The server's queryable a booting agent fetches its thresholds from.
    pub fn server_thresholds(&self) -> String {
        TeamKeys::new(&self.team).server_thresholds(&self.robot)
    }
}

/// The key expressions that cover a whole team.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TeamKeys {
    team: String,
}

impl TeamKeys {
    /// Keys of `team`.
    pub fn new(team: &str) -> Self {
        Self {
            team: team.to_owned(),
        }
    }

    /// Every robot's messages of `kind` (of every wheel, for states).
    pub fn every_robot(&self, kind: MessageKind) -> String {
        format!("{ROOT}/{}/*/{}", self.team, kind.suffix("*"))
    }

    /// Every robot's liveliness token.
    pub fn every_alive(&self) -> String {
        format!("{ROOT}/{}/*/@alive", self.team)
    }

    /// The server's thresholds queryable for `robot`.
    pub fn server_thresholds(&self, robot: &str) -> String {
        format!("{ROOT}/{}/server/thresholds/{robot}", self.team)
    }

    /// The server's thresholds queryable for every robot.
    pub fn every_server_thresholds(&self) -> String {
        self.server_thresholds("*")
    }

    /// The server's audit trail of threshold changes.
    pub fn server_audit(&self) -> String {
        format!("{ROOT}/{}/server/audit", self.team)
    }

    /// The server's liveliness token while it follows the team: with it
    /// seen, an agent whose events nobody matches knows the coach is there.
    pub fn server_alive(&self) -> String {
        format!("{ROOT}/{}/server/@alive", self.team)
    }
}

/// What a robot's message key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageKey<'a> {
    /// The team.
    pub team: &'a str,
    /// The robot.
    pub robot: &'a str,
    /// The wheel of a state message.
    pub wheel: Option<&'a str>,
    /// The message kind.
    pub kind: MessageKind,
}

impl<'a> MessageKey<'a> {
    /// Reads a robot's message key back; `None` for any other key (the
    /// server's own, queryables, liveliness tokens, another version).
    pub fn parse(key: &'a str) -> Option<Self> {
        let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
        let mut parts = rest.split('/');
        let (team, robot) = (parts.next()?, parts.next()?);
        if team.is_empty() || robot.is_empty() || robot == "server" {
            return None;
        }
        let tail: Vec<&str> = parts.collect();
        let (kind, wheel) = match tail.as_slice() {
            ["wheel", wheel, "state"] if !wheel.is_empty() => (MessageKind::State, Some(*wheel)),
            [name] => (
                MessageKind::ALL
                    .into_iter()
                    .find(|k| *k != MessageKind::State && k.name() == *name)?,
                None,
            ),
            _ => return None,
        };
        Some(Self {
            team,
            robot,
            wheel,
            kind,
        })
    }
}

/// The robot a liveliness token or any robot key is about:
/// `datcos/@v1/<team>/<robot>/...`; `None` for the server's own keys.
pub fn robot_of(key: &str) -> Option<&str> {
    let rest = key.strip_prefix(ROOT)?.strip_prefix('/')?;
    let robot = rest.split('/').nth(1)?;
    (!robot.is_empty() && robot != "server").then_some(robot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robots_keys_are_the_contracts() {
        let keys = RobotKeys::new("isep", "r1");
        assert_eq!(keys.alive(), "datcos/@v1/isep/r1/@alive");
        assert_eq!(
            keys.wheel_state("left"),
            "datcos/@v1/isep/r1/wheel/left/state"
        );
        assert_eq!(keys.event(), "datcos/@v1/isep/r1/event");
        assert_eq!(keys.event_history(), "datcos/@v1/isep/r1/event/history");
        assert_eq!(
            keys.event_history_since(4),
            "datcos/@v1/isep/r1/event/history?since_seq=4"
        );
        assert_eq!(keys.snapshot(), "datcos/@v1/isep/r1/snapshot");
        assert_eq!(keys.health(), "datcos/@v1/isep/r1/health");
        assert_eq!(keys.config(), "datcos/@v1/isep/r1/config");
        assert_eq!(keys.cmd(), "datcos/@v1/isep/r1/cmd");
        assert_eq!(keys.pose(), "datcos/@v1/isep/r1/pose");
        assert_eq!(
            keys.server_thresholds(),
            "datcos/@v1/isep/server/thresholds/r1"
        );
    }

    #[test]
    fn team_wildcards_cover_every_robot() {
        let team = TeamKeys::new("isep");
        assert_eq!(
            team.every_robot(MessageKind::State),
            "datcos/@v1/isep/*/wheel/*/state"
        );
        assert_eq!(
            team.every_robot(MessageKind::Event),
            "datcos/@v1/isep/*/event"
        );
        assert_eq!(team.every_alive(), "datcos/@v1/isep/*/@alive");
        assert_eq!(
            team.every_server_thresholds(),
            "datcos/@v1/isep/server/thresholds/*"
        );
        assert_eq!(team.server_audit(), "datcos/@v1/isep/server/audit");
        assert_eq!(team.server_alive(), "datcos/@v1/isep/server/@alive");
    }

    #[test]
    fn every_message_key_reads_back_to_what_made_it() {
        let keys = RobotKeys::new("isep", "r2");
        for kind in MessageKind::ALL {
            let key = keys.message(kind, "right");
            let parsed = MessageKey::parse(&key).expect(&key);
            assert_eq!(parsed.team, "isep");
            assert_eq!(parsed.robot, "r2");
            assert_eq!(parsed.kind, kind);
            let wheel = (kind == MessageKind::State).then_some("right");
            assert_eq!(parsed.wheel, wheel, "{key}");
            assert_eq!(MessageKind::of_schema(kind.schema()), Some(kind));
        }
    }

    #[test]
    fn keys_that_are_no_robot_message_do_not_parse() {
        for key in [
            "datcos/@v1/isep/r1/@alive",
            "datcos/@v1/isep/r1/config",
            "datcos/@v1/isep/r1/cmd",
            "datcos/@v1/isep/r1/event/history",
            "datcos/@v1/isep/r1/wheel/left",
            "datcos/@v1/isep/r1/wheel//state",
            "datcos/@v1/isep/r1/telemetry",
            "datcos/@v1/isep/server/audit",
            "datcos/@v2/isep/r1/event",
            "datcos/@v1//r1/event",
            "datcos/@v1/isep",
            "other/@v1/isep/r1/event",
        ] {
            assert_eq!(MessageKey::parse(key), None, "{key}");
        }
        assert_eq!(robot_of("datcos/@v1/isep/r3/@alive"), Some("r3"));
        assert_eq!(robot_of("datcos/@v1/isep"), None);
        // The server's token falls under every robot's wildcard: not a robot.
        assert_eq!(robot_of(&TeamKeys::new("isep").server_alive()), None);
        assert_eq!(robot_of("elsewhere/isep/r3"), None);
    }
}
