//! What the world does to the whole robot, read from the chassis balance
//! ([`super::chassis`]), its forces measured against the robot's weight on
//! its driven wheels (what they can push with is that times the grip):
//!
//! - a **contact** begins where the force holding the robot back rises
//!   steeply (a bumper meeting something), where a pushing robot's force
//!   builds over tens of ms;
//! - a contact met at speed is a **collision**: how far the wheels' speed
//!   falls through the impact tells a **landmark** (it stops the robot, the
//!   wheels come down to it) from a **robot** that gives way (the two share
//!   the momentum and go on); wheels that keep their speed through an impact
//!   broke loose from a chassis the obstacle stopped;
//! - a robot commanded into what holds it is **blocking** (paper 4.2),
//!   through the bounces of an impact until it stops pressing;
//! - a lasting external force with no contact, along the axis or turning
//!   the robot slowly, that the speed loop brakes against is a **push**
//!   (paper 4.3).

use super::super::episode::Episode;
use super::super::{Action, DetectorInput, EventKind, Level, Phase, WheelEvent};
use crate::config::{GRAVITY_MPS2, ROLLING_SIGN_MPS, RobotConfig};
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::thresholds::{EventThresholds, RobotThresholds};

/// Samples of external force kept for the impact rise.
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
    /// Whether a wheel is lifted or has just landed: a jolt in the balance
    /// then is the lift or the landing's slide, not an impact.
    pub landing: bool,
    /// Each wheel's node signals.
    pub wheels: [DetectorInput; 2],
}

/// Events of the whole robot, at most four in a sample.
pub type LoadEvents = [Option<WheelEvent>; 4];

fn push(out: &mut LoadEvents, event: WheelEvent) {
    if let Some(slot) = out.iter_mut().find(|e| e.is_none()) {
        *slot = Some(event);
    }
}

/// The time after an impact in which its obstacle is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
struct CollisionWindow {
    elapsed_ms: f32,
    speed_before_mps: f32,
    lowest_share: f32,
    /// Time since the wheels last came lower, ms.
    since_lowest_ms: f32,
    /// Whether a contact showed: a holding force rising steeply, or the
    /// wheels finding a stopped chassis.
    confirmed: bool,
}

impl CollisionWindow {
    /// Follows the wheels through the impact: the lowest share of the speed
    /// before it that the slowest has come down to, and since when.
    fn follow(&mut self, slowest_mps: f32, dt_ms: f32) {
        self.elapsed_ms += dt_ms;
        let share = slowest_mps / self.speed_before_mps.max(f32::EPSILON);
        if share < self.lowest_share {
            self.lowest_share = share;
            self.since_lowest_ms = 0.0;
        } else {
            self.since_lowest_ms += dt_ms;
        }
    }
}

/// The bumper touching an obstacle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Contact {
    touching: bool,
    /// The way the robot drove into the obstacle: the obstacle presses back
    /// against it, whatever the command asks since.
    direction: f32,
    /// Time the obstacle's force has been released, ms.
    released_ms: f32,
}

impl Contact {
    /// The bumper meets an obstacle, driving `direction`.
    fn touch(&mut self, direction: f32) {
        *self = Self {
            touching: true,
            direction,
            released_ms: 0.0,
        };
    }
}

/// The balance one impact rise ago, held against the direction now.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RiseStart {
    holding_n: f32,
    halves_n: [f32; 2],
    speed_mps: f32,
}

/// What one sample shows of an impact.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Impact {
    /// The holding force rose steeply while the wheels slowed down: the
    /// bumper met something.
    sharp: bool,
    /// The balance jumped either way: only the wheels finding a stopped
    /// chassis can tell an impact.
    jolt: bool,
    /// Met fast enough for a collision.
    fast: bool,
    /// Speed towards the obstacle one rise ago, m/s.
    toward_mps: f32,
}

/// How the robot presses on what holds it in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Press {
    blocked: bool,
    over: bool,
    severity: f32,
}

/// The way the bumper faces: obstacles stand ahead of a robot driving
/// forward; backwards the bumper is the other way.
fn bumper_direction(s: &LoadSignals) -> f32 {
    if s.ref_mps.abs() >= 0.05 {
        s.ref_mps.signum()
    } else if s.speed_mps.abs() >= 0.05 {
        s.speed_mps.signum()
    } else {
        1.0
    }
}

/// The level and the action of a collision with `kind`'s obstacle.
fn collision_response(kind: EventKind) -> (Level, Action) {
    if kind == EventKind::CollisionRobot {
        (Level::Local, Action::LimitCurrent)
    } else {
        (Level::Global, Action::BackOff)
    }
}

/// Push, blocking and collision detection.
#[derive(Debug, Clone)]
pub struct LoadDetectors {
    /// The robot's weight on its driven wheels, N.
    weight_n: f32,
    mass_kg: f32,
    rolling_n: f32,
    /// Each wheel's half of the external force, filtered as the whole, N.
    halves_n: [f32; 2],
    forces: [f32; HISTORY],
    half_forces: [[f32; 2]; HISTORY],
    speeds: [f32; HISTORY],
    next: usize,
    filled: usize,
    slipping_ms: f32,
    rolling_ms: f32,
    /// The wheels' force and the external force at the last sample nothing
    /// pushed the robot, N: a push is what changed since.
    calm_forces_n: (f32, f32),
    last_ref_mps: f32,
    /// The command's rate of change, filtered as the external force, m/s^2.
    ref_rate_mps2: f32,
    contact: Contact,
    window: Option<CollisionWindow>,
    collision: Option<(EventKind, Episode)>,
    blocking: Episode,
    blocking_persistent: bool,
    pushed: Episode,
}

impl LoadDetectors {
    /// Fresh detectors for the robot `config` describes.
    pub fn new(config: RobotConfig) -> Self {
        Self {
            weight_n: 2.0 * config.static_wheel_load_n(),
            mass_kg: config.mass_kg,
            halves_n: [0.0; 2],
            rolling_n: config.rolling_resistance * config.mass_kg * GRAVITY_MPS2,
            forces: [0.0; HISTORY],
            half_forces: [[0.0; 2]; HISTORY],
            speeds: [0.0; HISTORY],
            next: 0,
            filled: 0,
            slipping_ms: 0.0,
            rolling_ms: 0.0,
            calm_forces_n: (0.0, 0.0),
            last_ref_mps: 0.0,
            ref_rate_mps2: 0.0,
            contact: Contact::default(),
            window: None,
            collision: None,
            blocking: Episode::default(),
            blocking_persistent: false,
            pushed: Episode::default(),
        }
    }

    /// Whether something holds the robot (a contact is on).
    pub fn in_contact(&self) -> bool {
        self.contact.touching
    }

    /// Whether blocking is active.
    pub fn blocking(&self) -> bool {
        self.blocking.is_active()
    }

    /// Whether the bumper touches an obstacle or a collision is under way.
    pub fn meeting_obstacle(&self) -> bool {
        self.contact.touching || self.collision.is_some()
    }

    /// Whether an obstacle holds the chassis: blocking, or a collision with
    /// a landmark. The wheels may turn; the robot does not move.
    pub fn held(&self) -> bool {
        self.blocking.is_active()
            || matches!(self.collision, Some((EventKind::CollisionLandmark, _)))
    }

    /// Follows each wheel's half of the balance and the command's rate, and
    /// keeps the sample; returns the balance one impact rise ago.
    fn record(
        &mut self,
        s: &LoadSignals,
        direction: f32,
        holding_n: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
    ) -> RiseStart {
        // Each wheel's half of the chassis balance: an obstacle met by the
        // bumper holds both halves back; a hit from the side or a wheel
        // off the ground moves one half against the other.
        let alpha = (dt_ms / (rt.external_filter_ms + dt_ms)).clamp(0.0, 1.0);
        let ref_rate = (s.ref_mps - self.last_ref_mps) / s.dt_s.max(f32::EPSILON);
        if ref_rate.is_finite() {
            self.ref_rate_mps2 += alpha * (ref_rate - self.ref_rate_mps2);
        }
        self.last_ref_mps = s.ref_mps;
        for (half, w) in self.halves_n.iter_mut().zip(&s.wheels) {
            let rolling = 0.5 * self.rolling_n * (w.speed_mps / ROLLING_SIGN_MPS).tanh();
            let raw = 0.5 * self.mass_kg * w.accel_mps2 - w.contact_force_n + rolling;
            if raw.is_finite() {
                *half += alpha * (raw - *half);
            }
        }
        let rise_samples =
            ((rt.impact_rise_ms / dt_ms.max(f32::EPSILON)).round() as usize).clamp(1, HISTORY - 1);
        let then = if self.filled > rise_samples {
            let i = (self.next + HISTORY - rise_samples) % HISTORY;
            // Held against the direction now: a reversal turns no force
            // into a rise.
            RiseStart {
                holding_n: -direction * self.forces[i],
                halves_n: self.half_forces[i].map(|f| -direction * f),
                speed_mps: self.speeds[i],
            }
        } else {
            RiseStart {
                holding_n,
                halves_n: self.halves_n.map(|f| -direction * f),
                speed_mps: s.speed_mps,
            }
        };
        self.forces[self.next] = s.external_force_n;
        self.half_forces[self.next] = self.halves_n;
        self.speeds[self.next] = s.speed_mps;
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);
        then
    }

    /// Advances one sample.
    pub fn step(&mut self, s: &LoadSignals, t: (&EventThresholds, &RobotThresholds)) -> LoadEvents {
        let (events, rt) = t;
        let mut out: LoadEvents = [None; 4];
        let dt_ms = s.dt_s * 1000.0;
        let direction = bumper_direction(s);
        let holding_n = -direction * s.external_force_n;
        self.count_slipping(s.slipping, dt_ms);
        let then = self.record(s, direction, holding_n, dt_ms, rt);
        let impact = self.impact(s, direction, holding_n, then, rt);
        if !s.landing {
            self.meet_impact(impact, direction, rt);
        }
        self.follow_release(s, dt_ms, rt);
        self.collisions(s, direction, dt_ms, rt, &mut out);
        self.blocking_step(s, holding_n, direction, dt_ms, (events, rt), &mut out);
        self.pushed_step(s, holding_n, dt_ms, rt, &mut out);
        out
    }

    /// Times how long the wheels have slipped, and rolled, without a break.
    fn count_slipping(&mut self, slipping: bool, dt_ms: f32) {
        self.slipping_ms = if slipping {
            self.slipping_ms + dt_ms
        } else {
            0.0
        };
        self.rolling_ms = if slipping {
            0.0
        } else {
            self.rolling_ms + dt_ms
        };
    }

    /// Whether the balance since `then` shows an impact.
    fn impact(
        &self,
        s: &LoadSignals,
        direction: f32,
        holding_n: f32,
        then: RiseStart,
        rt: &RobotThresholds,
    ) -> Impact {
        // A slipping wheel's acceleration is not the chassis': the rise
        // must have come while both rolled.
        let rolled = self.rolling_ms >= rt.impact_rise_ms;
        let rises = [0, 1].map(|i| -direction * self.halves_n[i] - then.halves_n[i]);
        // The bumper holds both halves back alike; a side hit or a lifted
        // wheel moves one half and not the other.
        let both_halves = rises[0] * rises[1] > 0.0
            && rises[0].abs().min(rises[1].abs())
                >= rt.axial_symmetry * rises[0].abs().max(rises[1].abs());
        // A push from ahead that grows is no contact.
        let pushed_ahead = self.pushed.is_active() && holding_n > 0.0;
        // An obstacle is met at the speed the robot drives, moving towards
        // it: while the wheels still change speed for a new command (a
        // brake, a reversal) their own slips move the balance.
        let toward = then.speed_mps * direction;
        // Within an impact's window the speed it was met at is the measure.
        let driven = self.window.map_or(toward, |w| w.speed_before_mps);
        let following = toward >= rt.contact_min_speed_mps
            && (s.ref_mps * direction - driven).abs() <= rt.impact_follow_mps;
        let rise_n = holding_n - then.holding_n;
        let steady = rolled && following && both_halves && !pushed_ahead;
        // Held back now, by an obstacle that slows the wheels down (the end
        // of a speed change leaves the chassis catching up with its wheels,
        // and a push that stops lets the robot go).
        let slowing = (0.5 * (s.wheels[0].accel_mps2 + s.wheels[1].accel_mps2)
            - self.ref_rate_mps2)
            * direction
            <= -rt.impact_decel_mps2;
        let sharp = steady
            && slowing
            && holding_n >= rt.blocking_share * self.weight_n
            && rise_n >= rt.impact_share * self.weight_n;
        // An impact may also unload the driven wheels (the robot noses onto
        // its castors) and leave them spinning free: the balance jumps either
        // way, and only the wheels finding a stopped chassis tell it.
        let jolt = steady && rise_n.abs() >= rt.jolt_share * self.weight_n;
        // A pushed robot's chassis outruns wheels that slide.
        let fast = toward >= rt.collision_min_speed_mps || self.pushed.is_active();
        Impact {
            sharp,
            jolt,
            fast,
            toward_mps: toward,
        }
    }

    /// Opens the window that judges a new impact, and touches on a sharp one.
    fn meet_impact(&mut self, impact: Impact, direction: f32, rt: &RobotThresholds) {
        if (impact.sharp || impact.jolt)
            && impact.fast
            && !self.contact.touching
            && self.window.is_none()
            && self.collision.is_none()
        {
            self.window = Some(CollisionWindow {
                elapsed_ms: 0.0,
                speed_before_mps: impact.toward_mps.max(rt.collision_min_speed_mps),
                lowest_share: 1.0,
                since_lowest_ms: 0.0,
                confirmed: false,
            });
        }
        if impact.sharp && !self.contact.touching {
            self.contact.touch(direction);
        }
        if impact.sharp
            && let Some(window) = &mut self.window
        {
            window.confirmed = true;
        }
    }

    /// Ends the contact once the obstacle's force has been released long
    /// enough.
    fn follow_release(&mut self, s: &LoadSignals, dt_ms: f32, rt: &RobotThresholds) {
        let blocking_n = rt.blocking_share * self.weight_n;
        // While a wheel slips the balance shows its slip: the contact holds.
        let pressed_n = -self.contact.direction * s.external_force_n;
        let released = !s.slipping && pressed_n < rt.release_share * blocking_n;
        if self.contact.touching {
            self.contact.released_ms = if released {
                self.contact.released_ms + dt_ms
            } else {
                0.0
            };
            if self.contact.released_ms >= rt.release_ms {
                self.contact.touching = false;
            }
        }
    }

    fn collisions(
        &mut self,
        s: &LoadSignals,
        direction: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        self.judge_window(s, direction, dt_ms, rt, out);
        self.follow_collision(s, direction, dt_ms, rt, out);
    }

    /// Follows an impact's window until it shows no impact, or which
    /// obstacle the robot met.
    fn judge_window(
        &mut self,
        s: &LoadSignals,
        direction: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        let Some(window) = &mut self.window else {
            return;
        };
        // A wheel driven forward runs at its ground or faster: the
        // slower one bounds the chassis.
        let slowest = (s.wheels[0].speed_mps * direction).min(s.wheels[1].speed_mps * direction);
        window.follow(slowest, dt_ms);
        // Wheels brought down to a stopped chassis while still asked to
        // drive tell a landmark at once; a robot that gives way is known
        // only once the window has shown the wheels did not come down
        // further.
        let asked = s.ref_mps * direction >= rt.impact_asked_share * window.speed_before_mps;
        let stopped = asked && window.lowest_share < rt.give_way_share;
        if stopped {
            window.confirmed = true;
            if !self.contact.touching {
                self.contact.touch(direction);
            }
        }
        // Wheels still coming down may yet find a stopped chassis.
        let falling = window.since_lowest_ms < rt.falling_ms;
        let over = window.elapsed_ms >= rt.collision_stop_ms
            || (window.confirmed && window.elapsed_ms >= rt.collision_window_ms && !falling);
        // A contact that is over before the robot's motion told which
        // obstacle it was left nothing to collide with (a lifted wheel
        // landing, a side hit's jolt).
        let left_behind = window.confirmed && !self.contact.touching;
        if (!window.confirmed && (over || !asked)) || (left_behind && over) {
            // A jolt the wheels came through: no impact.
            self.window = None;
        } else if stopped || over {
            let window = *window;
            self.start_collision(window, stopped, dt_ms, rt, out);
        }
    }

    /// Reports the collision `window` judged: a robot that gives way shares
    /// the momentum and goes on; a landmark stops the robot, or leaves its
    /// wheels spinning at the speed they had.
    fn start_collision(
        &mut self,
        window: CollisionWindow,
        stopped: bool,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        let loose = window.lowest_share >= rt.loose_share;
        let gave_way = !stopped && !loose;
        let kind = if gave_way {
            EventKind::CollisionRobot
        } else {
            EventKind::CollisionLandmark
        };
        let (level, action) = collision_response(kind);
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

    /// Ends a collision once the contact is over or the robot is no longer
    /// driven into it.
    fn follow_collision(
        &mut self,
        s: &LoadSignals,
        direction: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        if let Some((kind, episode)) = &mut self.collision {
            let over = !self.contact.touching || s.ref_mps * direction < rt.blocking_min_ref_mps;
            let (level, action) = collision_response(*kind);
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
        direction: f32,
        dt_ms: f32,
        t: (&EventThresholds, &RobotThresholds),
        out: &mut LoadEvents,
    ) {
        let (events, rt) = t;
        let press = self.press(s, holding_n, direction, rt);
        let (level, action) = if self.blocking_persistent {
            (Level::Global, Action::BackOff)
        } else {
            (Level::Local, Action::LimitCurrent)
        };
        let phase = self.blocking.update(
            press.blocked,
            press.over,
            press.severity,
            rt.blocking_min_ms,
            rt.release_ms,
            dt_ms,
        );
        match phase {
            Some(phase) => {
                push(
                    out,
                    self.blocking
                        .event(EventKind::Blocking, phase, level, action, press.severity),
                );
                if phase == Phase::End {
                    self.blocking_persistent = false;
                }
            }
            None if self.blocking.is_active()
                && !self.blocking_persistent
                && self.blocking.duration_ms() >= events.blocking_global_ms =>
            {
                self.hand_blocking_to_robot(press.severity, out);
            }
            None => {}
        }
    }

    /// Whether the robot, touching, is commanded into the obstacle and
    /// presses on it.
    fn press(
        &self,
        s: &LoadSignals,
        holding_n: f32,
        direction: f32,
        rt: &RobotThresholds,
    ) -> Press {
        let blocking_n = rt.blocking_share * self.weight_n;
        // Blocked is commanded into the obstacle touched, which presses back.
        let (direction, holding_n) = if self.contact.touching {
            let into = self.contact.direction;
            (into, -into * s.external_force_n)
        } else {
            (direction, holding_n)
        };
        let commanded = s.ref_mps * direction >= rt.blocking_min_ref_mps;
        // A wheel that slips against what holds the robot pushes on it too.
        let pressing = holding_n >= blocking_n || s.slipping;
        let blocked = self.contact.touching && commanded && pressing;
        let over = !commanded
            || !self.contact.touching
            || (!s.slipping && holding_n < rt.release_share * blocking_n);
        let severity = holding_n / (4.0 * blocking_n.max(f32::EPSILON));
        Press {
            blocked,
            over,
            severity,
        }
    }

    /// Persistent: hands the event from the wheel level to the robot's.
    fn hand_blocking_to_robot(&mut self, severity: f32, out: &mut LoadEvents) {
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

    /// Acceleration along `force_n` the command did not ask for, m/s^2:
    /// the robot giving way to a push before its speed loop answers.
    fn yielding(&self, s: &LoadSignals, force_n: f32) -> f32 {
        let accel = 0.5 * (s.wheels[0].accel_mps2 + s.wheels[1].accel_mps2);
        (accel - self.ref_rate_mps2) * force_n.signum()
    }

    fn pushed_step(
        &mut self,
        s: &LoadSignals,
        holding_n: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
        out: &mut LoadEvents,
    ) {
        let force_n = s.external_force_n;
        let pushed_n = rt.pushed_share * self.weight_n;
        // The speed loop brakes against a push: the wheels' force answers
        // it. An external force the wheels do not answer is the balance's
        // own error (a wheel's force misjudged, a wheel running away).
        let wheels_n = s.wheels[0].contact_force_n + s.wheels[1].contact_force_n
            - self.rolling_n * (s.speed_mps / ROLLING_SIGN_MPS).tanh();
        // A chassis catching up with wheels that crept ahead of it (an
        // acceleration's end) shows in the balance as a force against them
        // while their own force falls: it moves with the external force
        // since nothing pushed, where a push's answer moves against it.
        if force_n.abs() < rt.release_share * pushed_n && !self.pushed.is_active() {
            self.calm_forces_n = (wheels_n, force_n);
        }
        let (calm_wheels_n, calm_force_n) = self.calm_forces_n;
        let fading = (wheels_n - calm_wheels_n) * force_n.signum()
            > rt.push_fade_share * (force_n - calm_force_n).abs();
        let answered = (!fading
            && -wheels_n * force_n.signum() >= rt.push_resist_share * force_n.abs())
            || self.yielding(s, force_n) >= rt.push_yield_mps2;
        // After a traction loss the wheels take a while to settle on their
        // ground, and the balance holds that too.
        let settled = self.rolling_ms >= rt.push_settle_ms;
        // A push along the axis loads both halves of the balance alike.
        let [left_n, right_n] = self.halves_n;
        let both_halves = left_n * right_n > 0.0
            && left_n.abs().min(right_n.abs())
                >= rt.axial_symmetry * left_n.abs().max(right_n.abs());
        // Along the axis with nothing touching the bumper, or from the side.
        let along = !self.contact.touching && force_n.abs() >= pushed_n && answered && both_halves;
        let pushed = settled && (along || s.side_push);
        let over = force_n.abs() < rt.release_share * pushed_n
            && s.external_moment_nm.abs() < rt.release_share * rt.pushed_moment_nm;
        let severity = force_n.abs().max(holding_n.abs()) / (4.0 * pushed_n.max(f32::EPSILON));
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
