//! Server-side alerts: a robot crossing a limit the coach set (its slip
//! share over the window, its health score) raises an alert once, and clears
//! it once when it is back within the limit. Changes go to the live stream;
//! the active ones are in the API.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::health::RobotHealth;
use crate::recorder::RecorderStatus;

/// Slip share over the window above which a robot is flagged.
pub const DEFAULT_SLIP_SHARE: f64 = 0.25;
/// Health score below which a robot is flagged.
pub const DEFAULT_HEALTH_SCORE: f64 = 50.0;

/// The limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Highest slip share (robot's wheels' mean over the window), 0 to 1.
    pub slip_share: f64,
    /// Lowest health score, 0 to 100.
    pub health_score: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            slip_share: DEFAULT_SLIP_SHARE,
            health_score: DEFAULT_HEALTH_SCORE,
        }
    }
}

/// One alert, raised or cleared.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct Alert {
    /// The robot.
    pub robot: String,
    /// `slip_share`, `health_score` or `node` (a wheel's node or motor
    /// controller silent) for a robot; `recording` or `zenoh_router` for
    /// the server itself.
    pub kind: &'static str,
    /// The robot's value when it changed.
    pub value: f64,
    /// The limit crossed.
    pub limit: f64,
    /// Whether it holds now (false: this is the clearing).
    pub active: bool,
    /// When it was raised, µs since the Unix epoch.
    pub since_unix_us: i64,
    /// What is wrong, in words, where a number does not say it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
}

/// Every alert kind, as [`Alert::kind`] names it (`/metrics` lists each).
pub const KINDS: [&str; 5] = [
    "slip_share",
    "health_score",
    "node",
    "recording",
    "zenoh_router",
];

/// The robot name of the server's own alerts.
pub const SERVER: &str = "server";
/// Seconds without a Zenoh router before the server says so: a router
/// restart takes about one.
pub const ROUTER_GRACE_S: f64 = 3.0;

/// The alerts of the team.
#[derive(Debug, Clone, Default)]
pub struct Alerts {
    limits: Limits,
    active: BTreeMap<(String, &'static str), Alert>,
}

impl Alerts {
    /// Alerts against `limits`.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            active: BTreeMap::new(),
        }
    }

    /// Checks `robot` at `now_us`; returns what was raised or cleared.
    pub fn check(&mut self, robot: &RobotHealth, now_us: i64) -> Vec<Alert> {
        let n = robot.wheels.len().max(1) as f64;
        let slip = robot
            .wheels
            .values()
            .map(|w| w.slip_share_window)
            .sum::<f64>()
            / n;
        let silent: &[String] = match &robot.last_health {
            Some(health) if robot.online => &health.silent_wheels,
            _ => &[],
        };
        let checks = [
            (
                "slip_share",
                slip,
                self.limits.slip_share,
                slip > self.limits.slip_share,
                None,
            ),
            (
                "health_score",
                robot.health_score,
                self.limits.health_score,
                robot.health_score < self.limits.health_score,
                None,
            ),
            (
                "node",
                silent.len() as f64,
                0.0,
                !silent.is_empty(),
                Some(format!(
                    "no frames from the {} wheel's node or controller; it is no longer commanded",
                    silent.join(" and ")
                )),
            ),
        ];
        let mut changes = Vec::new();
        for (kind, value, limit, crossed, reason) in checks {
            let key = (robot.robot.clone(), kind);
            match (crossed, self.active.contains_key(&key)) {
                (true, false) => {
                    let alert = Alert {
                        robot: robot.robot.clone(),
                        kind,
                        value,
                        limit,
                        active: true,
                        since_unix_us: now_us,
                        reason,
                    };
                    self.active.insert(key, alert.clone());
                    changes.push(alert);
                }
                (false, true) => {
                    if let Some(mut alert) = self.active.remove(&key) {
                        alert.active = false;
                        alert.value = value;
                        changes.push(alert);
                    }
                }
                _ => {}
            }
        }
        changes
    }

    /// The recording's state: kind `recording` is raised while it is
    /// stalled (its value the messages held in memory) and cleared when it
    /// goes on.
    pub fn recording(&mut self, status: &RecorderStatus, now_us: i64) -> Option<Alert> {
        let stalled = status.stalled.as_ref().map(|reason| {
            (
                status.waiting as f64,
                format!("recording stalled: {reason}"),
            )
        });
        self.server_condition("recording", stalled, "recording resumed", now_us)
    }

    /// The server's link to its Zenoh router (when it joins one): kind
    /// `zenoh_router` is raised once it has had none for
    /// [`ROUTER_GRACE_S`] (its value the seconds without), and cleared
    /// when one is back.
    pub fn router(&mut self, without_s: Option<f64>, now_us: i64) -> Option<Alert> {
        let without = without_s.filter(|s| *s >= ROUTER_GRACE_S).map(|s| {
            let reason = "the server has no Zenoh router: no robot can be heard".to_owned();
            (s.floor(), reason)
        });
        self.server_condition("zenoh_router", without, "Zenoh router back", now_us)
    }

    /// A condition of the server itself: raised with its value and reason
    /// while `holds`, its value kept up to date in the API (the stream
    /// hears of changes only), cleared with `cleared` as its reason.
    fn server_condition(
        &mut self,
        kind: &'static str,
        holds: Option<(f64, String)>,
        cleared: &str,
        now_us: i64,
    ) -> Option<Alert> {
        let key = (SERVER.to_owned(), kind);
        match (holds, self.active.get_mut(&key)) {
            (Some((value, reason)), None) => {
                let alert = Alert {
                    robot: SERVER.to_owned(),
                    kind,
                    value,
                    limit: 0.0,
                    active: true,
                    since_unix_us: now_us,
                    reason: Some(reason),
                };
                self.active.insert(key, alert.clone());
                Some(alert)
            }
            (Some((value, _)), Some(alert)) => {
                alert.value = value;
                None
            }
            (None, Some(_)) => self.active.remove(&key).map(|mut alert| {
                alert.active = false;
                alert.value = 0.0;
                alert.reason = Some(cleared.to_owned());
                alert
            }),
            (None, None) => None,
        }
    }

    /// The alerts that hold now.
    pub fn active(&self) -> Vec<Alert> {
        self.active.values().cloned().collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use datcos_core::telemetry::HealthMsg;

    fn robot(score: f64) -> RobotHealth {
        RobotHealth {
            robot: "r1".into(),
            health_score: score,
            ..RobotHealth::default()
        }
    }

    #[test]
    fn a_stalled_recording_is_an_alert_until_it_resumes() {
        let mut alerts = Alerts::new(Limits::default());
        let mut status = RecorderStatus {
            stalled: Some("writing: No space left on device".into()),
            waiting: 10,
            ..RecorderStatus::default()
        };
        let raised = alerts.recording(&status, 1).unwrap();
        assert!(raised.active);
        assert_eq!(raised.robot, SERVER);
        assert!(raised.reason.unwrap().contains("No space left"));
        status.waiting = 50;
        assert!(alerts.recording(&status, 2).is_none());
        assert_eq!(alerts.active()[0].value, 50.0);
        status.stalled = None;
        let cleared = alerts.recording(&status, 3).unwrap();
        assert!(!cleared.active);
        assert!(alerts.active().is_empty());
        assert!(alerts.recording(&status, 4).is_none());
    }

    #[test]
    fn a_server_without_its_router_for_a_few_seconds_is_an_alert() {
        let mut alerts = Alerts::new(Limits::default());
        // A router restart: gone for a moment, no alert.
        assert!(alerts.router(Some(1.0), 1).is_none());
        let raised = alerts.router(Some(ROUTER_GRACE_S + 0.4), 2).unwrap();
        assert_eq!(
            (raised.robot.as_str(), raised.kind),
            (SERVER, "zenoh_router")
        );
        assert!(raised.active && raised.reason.unwrap().contains("no robot can be heard"));
        assert!(alerts.router(Some(9.7), 3).is_none());
        assert_eq!(alerts.active()[0].value, 9.0);
        let cleared = alerts.router(None, 4).unwrap();
        assert!(!cleared.active);
        assert_eq!(cleared.reason.as_deref(), Some("Zenoh router back"));
        assert!(alerts.active().is_empty());
    }

    #[test]
    fn a_silent_wheel_raises_a_node_alert_while_the_robot_is_online() {
        let mut alerts = Alerts::new(Limits::default());
        let mut r = robot(90.0);
        r.online = true;
        r.last_health = Some(HealthMsg {
            silent_wheels: vec!["right".into()],
            ..HealthMsg::default()
        });
        let raised = alerts.check(&r, 1);
        assert_eq!(raised.len(), 1);
        assert_eq!((raised[0].kind, raised[0].value), ("node", 1.0));
        let reason = raised[0].reason.clone().unwrap();
        assert!(
            reason.contains("right wheel's node or controller"),
            "{reason}"
        );
        // Heard again: cleared; gone offline with it silent: not an alert of its own.
        r.last_health = Some(HealthMsg::default());
        assert!(!alerts.check(&r, 2)[0].active);
        r.last_health = Some(HealthMsg {
            silent_wheels: vec!["left".into()],
            ..HealthMsg::default()
        });
        r.online = false;
        assert!(alerts.check(&r, 3).is_empty());
    }

    #[test]
    fn an_alert_is_raised_once_and_cleared_once() {
        let mut alerts = Alerts::new(Limits::default());
        assert!(alerts.check(&robot(90.0), 0).is_empty());
        let raised = alerts.check(&robot(40.0), 1);
        assert_eq!(raised.len(), 1);
        assert_eq!((raised[0].kind, raised[0].active), ("health_score", true));
        assert!(alerts.check(&robot(35.0), 2).is_empty(), "raised once");
        assert_eq!(alerts.active().len(), 1);
        let cleared = alerts.check(&robot(80.0), 3);
        assert_eq!((cleared[0].active, cleared[0].since_unix_us), (false, 1));
        assert!(alerts.active().is_empty());
    }

    #[test]
    fn every_kind_raised_is_one_of_the_listed_kinds() {
        let mut alerts = Alerts::new(Limits::default());
        let mut r = robot(10.0);
        r.online = true;
        r.wheels
            .insert("left".into(), crate::health::WheelHealth::default());
        if let Some(wheel) = r.wheels.get_mut("left") {
            wheel.slip_share_window = 0.9;
        }
        r.last_health = Some(HealthMsg {
            silent_wheels: vec!["left".into()],
            ..HealthMsg::default()
        });
        let mut raised: Vec<&str> = alerts.check(&r, 1).iter().map(|a| a.kind).collect();
        let stalled = RecorderStatus {
            stalled: Some("disk full".into()),
            ..RecorderStatus::default()
        };
        raised.extend(alerts.recording(&stalled, 2).map(|a| a.kind));
        raised.extend(alerts.router(Some(60.0), 3).map(|a| a.kind));
        raised.sort_unstable();
        let mut kinds = KINDS.to_vec();
        kinds.sort_unstable();
        assert_eq!(raised, kinds);
    }
}
