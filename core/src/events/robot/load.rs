//! What the world does to the whole robot, read from the chassis balance
//! ([`super::chassis`]):
//!
//! - a **contact** begins where the force holding the robot back rises
//!   steeply (a bumper meeting something), where a pushing robot's force
//!   builds over tens of ms;
//! - a contact met at speed is a **collision**: the robot's speed through
//!   the impact tells a **landmark** (it stops the robot dead) from a
//!   **robot** that gives way (the two share the momentum and go on);
//! - a robot commanded into what holds it is **blocking** (paper 4.2);
//! - a lasting external force with no contact, along the axis or turning
//!   the robot slowly, is a **push** (paper 4.3).

use super::super::episode::Episode;
use super::super::{Action, EventKind, Level, Phase, WheelEvent};
use crate::thresholds::{EventThresholds, RobotThresholds};

/// Samples of holding force kept for the impact rise.
const HISTORY: usize = 128;

/// What the load detectors read in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadSignals {
    /// Sample period, s.
    pub dt_s: f32,
    /// External force along the axis, filtered, forward positive, N.
    pub external_force_n: f32,
    /// External yaw moment, filtered, N m.
    pub external_moment_nm: f32,
    /// Forward speed from both wheels, m/s.
    pub speed_mps: f32,
    /// Forward speed command, m/s.
    pub ref_mps: f32,
    /// Whether a wheel is suspect of or losing traction (the balance then
    /// holds its slip as well).
    pub slipping: bool,
    /// Whether a force from the side turns the robot slowly (a push).
    pub side_push: bool,
}

/// Events of the whole robot, at most four in a sample.
pub type LoadEvents = [Option<WheelEvent>; 4];

fn push(out: &mut LoadEvents, event: WheelEvent) {
    if let Some(slot) = out.iter_mut().find(|e| e.is_none()) {
        *slot = Some(event);
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CollisionWindow {
    elapsed_ms: f32,
    speed_before_mps: f32,
    lowest_share: f32,
}

/// Push, blocking and collision detection.
#[derive(Debug, Clone)]
pub struct LoadDetectors {
    holding: [f32; HISTORY],
    speeds: [f32; HISTORY],
    next: usize,
    filled: usize,
    contact: bool,
    released_ms: f32,
    window: Option<CollisionWindow>,
    collision: Option<(EventKind, Episode)>,
    blocking: Episode,
    blocking_persistent: bool,
    pushed: Episode,
}

impl Default for LoadDetectors {
    fn default() -> Self {
        Self {
            holding: [0.0; HISTORY],
            speeds: [0.0; HISTORY],
            next: 0,
            filled: 0,
            contact: false,
            released_ms: 0.0,
            window: None,
            collision: None,
            blocking: Episode::default(),
            blocking_persistent: false,
            pushed: Episode::default(),
        }
    }
}

impl LoadDetectors {
    /// Whether something holds the robot (a contact is on).
    pub fn in_contact(&self) -> bool {
        self.contact
    }

    /// Whether blocking is active.
    pub fn blocking(&self) -> bool {
        self.blocking.is_active()
    }

    /// Whether a collision is active.
    pub fn colliding(&self) -> bool {
        self.collision.is_some()
    }

    /// Advances one sample.
    pub fn step(&mut self, s: &LoadSignals, t: (&EventThresholds, &RobotThresholds)) -> LoadEvents {
        let (events, rt) = t;
        let mut out: LoadEvents = [None; 4];
        let dt_ms = s.dt_s * 1000.0;
        // Obstacles stand ahead of a robot driving forward; backwards the
        // bumper is the other way.
        let direction = if s.ref_mps.abs() >= 0.05 {
            s.ref_mps.signum()
        } else if s.speed_mps.abs() >= 0.05 {
            s.speed_mps.signum()
        } else {
            1.0
        };
        let holding_n = -direction * s.external_force_n;
        let rise_samples =
            ((rt.impact_rise_ms / dt_ms.max(f32::EPSILON)).round() as usize).clamp(1, HISTORY - 1);
        let (then_holding, then_speed) = if self.filled > rise_samples {
            let i = (self.next + HISTORY - rise_samples) % HISTORY;
            (self.holding[i], self.speeds[i])
        } else {
            (holding_n, s.speed_mps)
        };
        self.holding[self.next] = holding_n;
        self.speeds[self.next] = s.speed_mps;
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);

        // A slipping wheel's acceleration is not the chassis': the balance
        // then shows no contact.
        let sharp = !s.slipping && holding_n - then_holding >= rt.impact_force_n;
        if sharp && !self.contact {
            self.contact = true;
            self.released_ms = 0.0;
            let before = then_speed * direction;
            if before >= rt.collision_min_speed_mps && self.collision.is_none() {
                self.window = Some(CollisionWindow {
                    elapsed_ms: 0.0,
                    speed_before_mps: before,
                    lowest_share: 1.0,
                });
            }
        }
        let released = holding_n < rt.release_share * rt.blocking_force_n;
        if self.contact {
            self.released_ms = if released {
                self.released_ms + dt_ms
            } else {
                0.0
            };
            if self.released_ms >= rt.release_ms {
                self.contact = false;
            }
        }
        self.collisions(s, direction, dt_ms, rt, &mut out);
        self.blocking_step(s, holding_n, dt_ms, (events, rt), &mut out);
        self.pushed_step(s, holding_n, dt_ms, rt, &mut out);
        out
    }

    fn collisions(
        &mut self,
        s: &LoadSignals,
        direction: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        if let Some(window) = &mut self.window {
            window.elapsed_ms += dt_ms;
            let share = (s.speed_mps * direction) / window.speed_before_mps.max(f32::EPSILON);
            window.lowest_share = window.lowest_share.min(share);
            if window.elapsed_ms >= rt.collision_window_ms {
                // A robot that gives way shares the momentum and goes on; a
                // landmark stops the robot, or leaves its wheels spinning.
                let gave_way = window.lowest_share >= rt.give_way_share
                    && share >= rt.give_way_share
                    && !s.slipping;
                let (kind, level, action) = if gave_way {
                    (
                        EventKind::CollisionRobot,
                        Level::Local,
                        Action::LimitCurrent,
                    )
                } else {
                    (EventKind::CollisionLandmark, Level::Global, Action::BackOff)
                };
                let severity = (1.0 - window.lowest_share).clamp(0.0, 1.0);
                let mut episode = Episode::default();
                episode.update(true, false, severity, 0.0, 0.0, dt_ms);
                push(
                    out,
                    episode.event(kind, Phase::Start, level, action, severity),
                );
                self.collision = Some((kind, episode));
                self.window = None;
            }
        }
        if let Some((kind, episode)) = &mut self.collision {
            let over = !self.contact || s.ref_mps * direction < rt.blocking_min_ref_mps;
            let (level, action) = if *kind == EventKind::CollisionRobot {
                (Level::Local, Action::LimitCurrent)
            } else {
                (Level::Global, Action::BackOff)
            };
            if episode.update(false, over, 0.0, 0.0, 0.0, dt_ms) == Some(Phase::End) {
                push(out, episode.event(*kind, Phase::End, level, action, 0.0));
                self.collision = None;
            }
        }
    }

    fn blocking_step(
        &mut self,
        s: &LoadSignals,
        holding_n: f32,
        dt_ms: f32,
        t: (&EventThresholds, &RobotThresholds),
        out: &mut LoadEvents,
    ) {
        let (events, rt) = t;
        let commanded = s.ref_mps.abs() >= rt.blocking_min_ref_mps;
        let blocked = self.contact && commanded && holding_n >= rt.blocking_force_n;
        let over =
            !commanded || !self.contact || holding_n < rt.release_share * rt.blocking_force_n;
        let severity = holding_n / (4.0 * rt.blocking_force_n.max(f32::EPSILON));
        let (level, action) = if self.blocking_persistent {
            (Level::Global, Action::BackOff)
        } else {
            (Level::Local, Action::LimitCurrent)
        };
        let phase = self.blocking.update(
            blocked,
            over,
            severity,
            rt.blocking_min_ms,
            rt.release_ms,
            dt_ms,
        );
        match phase {
            Some(phase) => {
                push(
                    out,
                    self.blocking
                        .event(EventKind::Blocking, phase, level, action, severity),
                );
                if phase == Phase::End {
                    self.blocking_persistent = false;
                }
            }
            None if self.blocking.is_active()
                && !self.blocking_persistent
                && self.blocking.duration_ms() >= events.blocking_global_ms =>
            {
                // Persistent: hand the event from the wheel level to the robot's.
                push(
                    out,
                    self.blocking.event(
                        EventKind::Blocking,
                        Phase::End,
                        Level::Local,
                        Action::LimitCurrent,
                        severity,
                    ),
                );
                self.blocking_persistent = true;
                push(
                    out,
                    self.blocking.event(
                        EventKind::Blocking,
                        Phase::Start,
                        Level::Global,
                        Action::BackOff,
                        severity,
                    ),
                );
            }
            None => {}
        }
    }

    fn pushed_step(
        &mut self,
        s: &LoadSignals,
        holding_n: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        // Along the axis with nothing touching the bumper, or from the side.
        let along = !self.contact && s.external_force_n.abs() >= rt.pushed_force_n;
        let pushed = (along || s.side_push) && !s.slipping;
        let over = s.external_force_n.abs() < rt.release_share * rt.pushed_force_n
            && s.external_moment_nm.abs() < rt.release_share * rt.pushed_moment_nm;
        let severity = s.external_force_n.abs().max(holding_n.abs())
            / (4.0 * rt.pushed_force_n.max(f32::EPSILON));
        if let Some(phase) = self.pushed.update(
            pushed,
            over,
            severity,
            rt.pushed_min_ms,
            rt.release_ms,
            dt_ms,
        ) {
            push(
                out,
                self.pushed.event(
                    EventKind::Pushed,
                    phase,
                    Level::Global,
                    Action::Yield,
                    severity,
                ),
            );
        }
    }
}
