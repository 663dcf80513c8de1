//! Ground truth: which event kind is really happening, per wheel or for the
//! whole robot and per millisecond, decided from the plant's state alone
//! (slip ratio against the surface's peak, normal loads, contact and
//! external forces, the chassis' motion, the commanded direction), and the
//! true intervals of each kind. Nothing here reads a detector's signal or
//! threshold: the constants below are physical statements, each with its unit.
//!
//! A force "felt" by the wheels is compared with the robot's traction
//! force: the peak friction of the field's surface times the driven
//! wheels' static load, per wheel or for both (`T`). Forces below a stated
//! share of it change nothing a wheel could tell from its own grip, and are
//! not events.
//!
//! | kind | true while | constants |
//! |---|---|---|
//! | `slip` | the wheel overruns the ground: slip ratio above the peak slip of the surface under it (off below 0.85 of it), wheel or ground at 0.15 m/s or more, the wheel loaded; cycles less than 100 ms apart are one slip | [`SLIP_ON_PEAK_FACTOR`], [`SLIP_OFF_PEAK_FACTOR`], [`SLIP_MIN_SPEED_MPS`], [`SLIP_MIN_MS`], [`SLIP_MERGE_MS`] |
//! | `braking_slip` | the same with the wheel lagging the ground | same |
//! | `line_crossing` | either of those on a field line, or within 30 ms of leaving it, where the line's peak friction is under 0.8 of the field's (elsewhere the line changes nothing and the loss is a plain slip) | [`LINE_TAIL_MS`], [`LINE_GRIP_SHARE`] |
//! | `wheel_lifted` | the wheel carries under 5 % of its static load for 60 ms or more | [`LIFTED_LOAD_SHARE`], [`LIFTED_MIN_MS`] |
//! | `uneven_ground` | the wheel rolls over uneven ground at 0.3 m/s or more, loaded | [`UNEVEN_MIN_SPEED_MPS`] |
//! | `reversal` | from the moment the wheel's command turns to the direction opposite to the ground's motion under it (both at 0.05 m/s or more; a bounce that turns the motion against the command is none) until the wheel's contact force points the commanded way (5 N or more) with the slip ratio under the peak slip, for 20 ms | [`REVERSAL_MIN_SPEED_MPS`], [`REVERSAL_FORCE_N`], [`REVERSAL_SETTLE_MS`] |
//! | `pushed` | a push along the robot's axis of 0.2 `T` or more (off under 0.1 `T`), or from the side with a yaw moment that asks each wheel for 0.2 `T`/2 or more | [`FELT_ON_SHARE`], [`FELT_OFF_SHARE`] |
//! | `lateral_collision` | a side hit whose yaw moment asks each wheel for 0.2 `T`/2 or more: the wheels feel a hit through the turn it forces on them (a hit through the driven axle turns nothing) | same |
//! | `collision_landmark` | the bumper meets an obstacle that does not give way (a wall, or a robot moved less than 3 cm in the first 300 ms of contact), closing at 0.3 m/s or more, until the contact force falls under 0.05 `T` (bounces within 500 ms are one collision) | [`COLLISION_MIN_CLOSING_MPS`], [`GIVE_WAY_M`], [`GIVE_WAY_MS`], [`COLLISION_MERGE_MS`] |
//! | `collision_robot` | the same with a robot that gives way | same |
//! | `blocking` | the robot is commanded towards an obstacle in contact (0.1 m/s or more) that presses back with 0.2 `T` or more (off under 0.1 `T`; bounces within 500 ms are one block) | [`BLOCKING_MIN_REF_MPS`], [`FELT_ON_SHARE`], [`BLOCKING_MERGE_MS`] |
//!
//! A lifted wheel has no slip. Which traction losses belong to another
//! event is the scoring's business ([`crate::eval::matching`]).

use datcos_core::events::EventKind;
use serde::Serialize;

use crate::simulation::PhysicsTruth;
use crate::world::Side;

/// Slip starts when the slip ratio exceeds this multiple of the peak slip.
pub const SLIP_ON_PEAK_FACTOR: f64 = 1.0;
/// Slip ends below this multiple of the peak slip.
pub const SLIP_OFF_PEAK_FACTOR: f64 = 0.85;
/// A slip shorter than this is not an event, ms.
pub const SLIP_MIN_MS: u64 = 3;
/// Slip cycles closer than this are one event, ms: a wheel that grips
/// again for less has not recovered (paper 4.1: the losing and recovering
/// cycles of one slip over 0.25 s).
pub const SLIP_MERGE_MS: u64 = 100;
/// Slips count only with the wheel or the ground at this speed or more,
/// m/s: at a crawl the slip ratio of a few mm/s means nothing.
pub const SLIP_MIN_SPEED_MPS: f64 = 0.15;
/// A slip this soon after leaving a line still counts as the line's, ms.
pub const LINE_TAIL_MS: u64 = 30;
/// A line makes its losses line crossings only where its peak friction is
/// under this share of the field's.
pub const LINE_GRIP_SHARE: f64 = 0.8;
/// A wheel carrying less than this share of its static load is lifted.
pub const LIFTED_LOAD_SHARE: f64 = 0.05;
/// A lift lasts at least this long, ms: an impact's nose-dive unloads a
/// wheel for tens of ms.
pub const LIFTED_MIN_MS: u64 = 60;
/// Uneven ground counts from this ground speed, m/s.
pub const UNEVEN_MIN_SPEED_MPS: f64 = 0.3;
/// Commands and motions under this have no direction, m/s.
pub const REVERSAL_MIN_SPEED_MPS: f64 = 0.05;
/// A reversed wheel's contact force must point the new way by this much, N.
pub const REVERSAL_FORCE_N: f64 = 5.0;
/// ... with the slip ratio under the peak slip for this long, ms.
pub const REVERSAL_SETTLE_MS: u64 = 20;
/// A force of this share of the traction force or more is felt: it starts
/// a push, a hit or a block.
pub const FELT_ON_SHARE: f64 = 0.2;
/// Under this share it is over.
pub const FELT_OFF_SHARE: f64 = 0.1;
/// A contact closing at least this fast is an impact, m/s; slower, the
/// robot meets the obstacle and pushes it (blocking, not a collision).
pub const COLLISION_MIN_CLOSING_MPS: f64 = 0.3;
/// A collision is over when the contact force falls under this share of the
/// traction force.
pub const COLLISION_OFF_SHARE: f64 = 0.05;
/// Bounces closer than this are one collision, ms.
pub const COLLISION_MERGE_MS: u64 = 500;
/// An obstacle moved at least this far in the first [`GIVE_WAY_MS`] of
/// contact gives way: a robot, not a landmark, m.
pub const GIVE_WAY_M: f64 = 0.03;
/// See [`GIVE_WAY_M`], ms.
pub const GIVE_WAY_MS: u64 = 300;
/// A robot commanded at this speed or more towards an obstacle pushes
/// against it, m/s.
pub const BLOCKING_MIN_REF_MPS: f64 = 0.1;
/// A block a bounce interrupts for less than this goes on, ms: the bounce
/// that is one collision is one block.
pub const BLOCKING_MERGE_MS: u64 = COLLISION_MERGE_MS;

/// A true or detected event: its kind, wheel (none for the whole robot) and span.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Interval {
    /// Event kind.
    pub kind: EventKind,
    /// The wheel, or `None` for a robot-level event.
    pub wheel: Option<Side>,
    /// First millisecond.
    pub start_ms: u64,
    /// Millisecond after the last.
    pub end_ms: u64,
}

/// Whether a kind is a property of the whole robot rather than of one wheel.
pub fn is_robot_level(kind: EventKind) -> bool {
    matches!(
        kind,
        EventKind::Blocking
            | EventKind::Pushed
            | EventKind::CollisionLandmark
            | EventKind::CollisionRobot
            | EventKind::LateralCollision
    )
}

/// Turns a per-millisecond flag into intervals, merging short gaps and
/// dropping short blips.
#[derive(Debug, Clone)]
pub struct IntervalBuilder {
    kind: EventKind,
    wheel: Option<Side>,
    merge_ms: u64,
    min_ms: u64,
    open: Option<(u64, u64)>,
    done: Vec<Interval>,
}

impl IntervalBuilder {
    /// A builder for one kind and wheel.
    pub fn new(kind: EventKind, wheel: Option<Side>, merge_ms: u64, min_ms: u64) -> Self {
        Self {
            kind,
            wheel,
            merge_ms,
            min_ms,
            open: None,
            done: Vec::new(),
        }
    }

    /// Records the flag at `t_ms`.
    pub fn update(&mut self, t_ms: u64, active: bool) {
        match (&mut self.open, active) {
            (Some((_, last)), true) => *last = t_ms,
            (None, true) => self.open = Some((t_ms, t_ms)),
            (Some((_, last)), false) if t_ms > *last + self.merge_ms => self.close(),
            _ => {}
        }
    }

    fn close(&mut self) {
        if let Some((start, last)) = self.open.take()
            && last + 1 - start >= self.min_ms
        {
            self.done.push(Interval {
                kind: self.kind,
                wheel: self.wheel,
                start_ms: start,
                end_ms: last + 1,
            });
        }
    }

    /// Closes what is open and hands over the intervals.
    pub fn finish(mut self) -> Vec<Interval> {
        self.close();
        self.done
    }
}

/// A flag with hysteresis: on at or above `on`, off below `off`.
fn hysteresis(active: &mut bool, value: f64, on: f64, off: f64) -> bool {
    *active = if *active { value >= off } else { value >= on };
    *active
}

#[derive(Debug, Clone, Copy, Default)]
struct WheelMemory {
    slipping: bool,
    last_line_ms: Option<u64>,
    /// Sign of the last command with a direction (0 before the first).
    command_direction: f64,
    reversing: bool,
    settled_ms: u64,
}

/// Which obstacle a collision is with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Obstacle {
    Wall,
    StillRobot,
}

/// One obstacle's contacts: impacts grouped into collisions whose kind is
/// known once the obstacle has had time to give way.
#[derive(Debug, Clone)]
struct ContactTracker {
    obstacle: Obstacle,
    touching: bool,
    /// Open collision: start, last touching ms, the obstacle's position at
    /// its start, and whether it gave way.
    open: Option<OpenCollision>,
    done: Vec<Interval>,
}

#[derive(Debug, Clone, Copy)]
struct OpenCollision {
    start_ms: u64,
    last_ms: u64,
    moved_at_start_m: f64,
    gave_way: Option<bool>,
}

impl ContactTracker {
    fn new(obstacle: Obstacle) -> Self {
        Self {
            obstacle,
            touching: false,
            open: None,
            done: Vec::new(),
        }
    }

    fn update(&mut self, t_ms: u64, force_n: f64, closing_mps: f64, moved_m: f64, t: &Traction) {
        let began = !self.touching && force_n >= FELT_ON_SHARE * t.robot_n;
        self.touching = if self.touching {
            force_n >= COLLISION_OFF_SHARE * t.robot_n
        } else {
            began
        };
        if let Some(open) = &mut self.open {
            if self.touching {
                open.last_ms = t_ms;
            } else if t_ms > open.last_ms + COLLISION_MERGE_MS {
                self.close();
            }
        }
        if began && self.open.is_none() && closing_mps >= COLLISION_MIN_CLOSING_MPS {
            self.open = Some(OpenCollision {
                start_ms: t_ms,
                last_ms: t_ms,
                moved_at_start_m: moved_m,
                gave_way: None,
            });
        }
        if let Some(open) = &mut self.open
            && open.gave_way.is_none()
        {
            let moved = (moved_m - open.moved_at_start_m).abs() >= GIVE_WAY_M;
            if moved || t_ms >= open.start_ms + GIVE_WAY_MS {
                open.gave_way = Some(moved && self.obstacle == Obstacle::StillRobot);
            }
        }
    }

    fn close(&mut self) {
        if let Some(open) = self.open.take() {
            let kind = if open.gave_way == Some(true) {
                EventKind::CollisionRobot
            } else {
                EventKind::CollisionLandmark
            };
            self.done.push(Interval {
                kind,
                wheel: None,
                start_ms: open.start_ms,
                end_ms: open.last_ms + 1,
            });
        }
    }

    fn finish(mut self) -> Vec<Interval> {
        self.close();
        self.done
    }
}

/// The traction force that felt forces are measured against, N.
#[derive(Debug, Clone, Copy)]
struct Traction {
    /// One wheel's: peak friction of the field times its static load.
    wheel_n: f64,
    /// Both driven wheels'.
    robot_n: f64,
}

/// What the labeller knows of the robot and its field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotFacts {
    /// Static normal load on one driven wheel, N.
    pub static_load_n: f64,
    /// Peak friction coefficient of the field's surface.
    pub field_peak_mu: f64,
    /// Distance between the driven wheels, m.
    pub track_width_m: f64,
}

/// Labels every sample with the kinds that are truly active.
#[derive(Debug, Clone)]
pub struct Labeller {
    facts: RobotFacts,
    traction: Traction,
    wheels: [WheelMemory; 2],
    wheel_builders: Vec<IntervalBuilder>,
    robot_builders: Vec<IntervalBuilder>,
    contacts: [ContactTracker; 2],
    pushed: bool,
    lateral: bool,
    blocked: bool,
}

const WHEEL_KINDS: [EventKind; 6] = [
    EventKind::Slip,
    EventKind::BrakingSlip,
    EventKind::LineCrossing,
    EventKind::WheelLifted,
    EventKind::UnevenGround,
    EventKind::Reversal,
];

/// Robot-level kinds labelled flag by flag (collisions have their trackers).
const ROBOT_KINDS: [EventKind; 3] = [
    EventKind::Blocking,
    EventKind::Pushed,
    EventKind::LateralCollision,
];

fn wheel_builder(kind: EventKind, side: Side) -> IntervalBuilder {
    let (merge, min) = match kind {
        EventKind::Slip | EventKind::BrakingSlip | EventKind::LineCrossing => {
            (SLIP_MERGE_MS, SLIP_MIN_MS)
        }
        EventKind::UnevenGround => (100, 40),
        EventKind::WheelLifted => (20, LIFTED_MIN_MS),
        _ => (0, 1),
    };
    IntervalBuilder::new(kind, Some(side), merge, min)
}

fn robot_builder(kind: EventKind) -> IntervalBuilder {
    let (merge, min) = match kind {
        EventKind::Blocking => (BLOCKING_MERGE_MS, 20),
        _ => (20, 10),
    };
    IntervalBuilder::new(kind, None, merge, min)
}

fn bit(kind: EventKind) -> u16 {
    1 << kind.code()
}

impl Labeller {
    /// A labeller for a robot and its field.
    pub fn new(facts: RobotFacts) -> Self {
        let wheel_n = facts.field_peak_mu * facts.static_load_n;
        Self {
            facts,
            traction: Traction {
                wheel_n,
                robot_n: 2.0 * wheel_n,
            },
            wheels: [WheelMemory::default(); 2],
            wheel_builders: Side::BOTH
                .iter()
                .flat_map(|side| WHEEL_KINDS.iter().map(|kind| wheel_builder(*kind, *side)))
                .collect(),
            robot_builders: ROBOT_KINDS
                .iter()
                .map(|kind| robot_builder(*kind))
                .collect(),
            contacts: [
                ContactTracker::new(Obstacle::Wall),
                ContactTracker::new(Obstacle::StillRobot),
            ],
            pushed: false,
            lateral: false,
            blocked: false,
        }
    }

    /// Labels one sample, given the wheel references commanded then.
    pub fn step(&mut self, t_ms: u64, truth: &PhysicsTruth, refs_mps: [f32; 2]) {
        let mut wheel_bits = [0_u16; 2];
        for side in Side::BOTH {
            wheel_bits[side.index()] =
                self.wheel_step(t_ms, truth, side, f64::from(refs_mps[side.index()]));
        }
        let robot_bits = self.robot_step(t_ms, truth, refs_mps);
        for (i, builder) in self.wheel_builders.iter_mut().enumerate() {
            let side = Side::BOTH[i / WHEEL_KINDS.len()];
            let kind = WHEEL_KINDS[i % WHEEL_KINDS.len()];
            builder.update(t_ms, wheel_bits[side.index()] & bit(kind) != 0);
        }
        for (builder, kind) in self.robot_builders.iter_mut().zip(ROBOT_KINDS) {
            builder.update(t_ms, robot_bits & bit(kind) != 0);
        }
    }

    fn wheel_step(&mut self, t_ms: u64, truth: &PhysicsTruth, side: Side, ref_mps: f64) -> u16 {
        let contact = &truth.contacts[side.index()];
        let memory = &mut self.wheels[side.index()];
        let mut bits = 0_u16;

        let lifted = contact.normal_n < LIFTED_LOAD_SHARE * self.facts.static_load_n;
        if lifted {
            bits |= bit(EventKind::WheelLifted);
        }

        let lambda = contact.slip_ratio.abs();
        let adherent = lambda < contact.peak_slip;
        // Reversal: the command turns to point against the ground's motion
        // under the wheel (a bounce that turns the motion against the
        // command is none), until the wheel grips the new way.
        let commanded = ref_mps.abs() >= REVERSAL_MIN_SPEED_MPS;
        if commanded {
            let flipped =
                memory.command_direction != 0.0 && ref_mps.signum() != memory.command_direction;
            let moving_against = contact.ground_mps.abs() >= REVERSAL_MIN_SPEED_MPS
                && contact.ground_mps.signum() != ref_mps.signum();
            if flipped && moving_against {
                memory.reversing = true;
                memory.settled_ms = 0;
            }
            memory.command_direction = ref_mps.signum();
        }
        if memory.reversing {
            let gripping = contact.force_n * ref_mps.signum() >= REVERSAL_FORCE_N && adherent;
            memory.settled_ms = if gripping { memory.settled_ms + 1 } else { 0 };
            if !commanded || memory.settled_ms >= REVERSAL_SETTLE_MS {
                memory.reversing = false;
            } else {
                bits |= bit(EventKind::Reversal);
            }
        }

        let fast = contact.wheel_mps.abs().max(contact.ground_mps.abs()) >= SLIP_MIN_SPEED_MPS;
        memory.slipping = !lifted
            && fast
            && if memory.slipping {
                lambda > SLIP_OFF_PEAK_FACTOR * contact.peak_slip
            } else {
                lambda > SLIP_ON_PEAK_FACTOR * contact.peak_slip
            };
        if contact.on_line && contact.peak_mu < LINE_GRIP_SHARE * self.facts.field_peak_mu {
            memory.last_line_ms = Some(t_ms);
        }
        let near_line = memory
            .last_line_ms
            .is_some_and(|line| t_ms <= line + LINE_TAIL_MS);
        if memory.slipping {
            bits |= if near_line {
                bit(EventKind::LineCrossing)
            } else if contact.slip_ratio > 0.0 {
                bit(EventKind::Slip)
            } else {
                bit(EventKind::BrakingSlip)
            };
        }
        if contact.on_uneven && !lifted && contact.ground_mps.abs() >= UNEVEN_MIN_SPEED_MPS {
            bits |= bit(EventKind::UnevenGround);
        }
        bits
    }

    fn robot_step(&mut self, t_ms: u64, truth: &PhysicsTruth, refs_mps: [f32; 2]) -> u16 {
        let f = &truth.forces;
        let t = self.traction;
        let mut bits = 0_u16;
        self.contacts[0].update(t_ms, f.wall_n, f.wall_closing_mps, 0.0, &t);
        self.contacts[1].update(t_ms, f.robot_n, f.robot_closing_mps, f.robot_moved_m, &t);
        // What a force across the robot asks of each wheel: its yaw moment
        // shared by the two.
        let per_wheel = |moment_nm: f64| moment_nm.abs() / self.facts.track_width_m / t.wheel_n;
        let push_share = (f.push_n.abs() / t.robot_n).max(per_wheel(f.side_push.moment_nm));
        if hysteresis(&mut self.pushed, push_share, FELT_ON_SHARE, FELT_OFF_SHARE) {
            bits |= bit(EventKind::Pushed);
        }
        let hit_share = per_wheel(f.side_hit.moment_nm);
        if hysteresis(&mut self.lateral, hit_share, FELT_ON_SHARE, FELT_OFF_SHARE) {
            bits |= bit(EventKind::LateralCollision);
        }
        // Obstacles face the robot from ahead: pushing into them takes a
        // forward command.
        let ref_mps = 0.5 * f64::from(refs_mps[0] + refs_mps[1]);
        let obstacle_share = (f.wall_n + f.robot_n) / t.robot_n;
        let pressing = hysteresis(
            &mut self.blocked,
            obstacle_share,
            FELT_ON_SHARE,
            FELT_OFF_SHARE,
        );
        if pressing && ref_mps >= BLOCKING_MIN_REF_MPS {
            bits |= bit(EventKind::Blocking);
        }
        bits
    }

    /// Closes open intervals and returns all true intervals, by start.
    pub fn finish(self) -> Vec<Interval> {
        let mut all: Vec<Interval> = self
            .wheel_builders
            .into_iter()
            .chain(self.robot_builders)
            .flat_map(IntervalBuilder::finish)
            .chain(self.contacts.into_iter().flat_map(ContactTracker::finish))
            .collect();
        all.sort_by_key(|i| (i.start_ms, i.kind.code()));
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::{ChassisState, ContactTruth, ExternalForces};
    use crate::world::SideForce;

    const FACTS: RobotFacts = RobotFacts {
        static_load_n: 100.0,
        field_peak_mu: 1.0,
        track_width_m: 0.4,
    };

    fn rolling(speed_mps: f64) -> ContactTruth {
        ContactTruth {
            normal_n: 100.0,
            force_n: 2.0,
            wheel_mps: speed_mps,
            ground_mps: speed_mps,
            slip_ratio: 0.0,
            peak_slip: 0.2,
            peak_mu: 1.0,
            mu: 0.02,
            ..ContactTruth::default()
        }
    }

    fn physics(contact: ContactTruth, forces: ExternalForces) -> PhysicsTruth {
        PhysicsTruth {
            contacts: [contact, rolling(contact.ground_mps)],
            forces,
            chassis: ChassisState::default(),
        }
    }

    /// Runs `ms` samples from `sample(t)`, and the wheel references `refs(t)`.
    fn label(
        ms: u64,
        sample: impl Fn(u64) -> PhysicsTruth,
        refs: impl Fn(u64) -> [f32; 2],
    ) -> Vec<Interval> {
        let mut labeller = Labeller::new(FACTS);
        for t in 0..ms {
            labeller.step(t, &sample(t), refs(t));
        }
        labeller.finish()
    }

    fn kinds(intervals: &[Interval]) -> Vec<(EventKind, u64)> {
        intervals.iter().map(|i| (i.kind, i.start_ms)).collect()
    }

    #[test]
    fn builder_merges_gaps_and_drops_blips() {
        let mut b = IntervalBuilder::new(EventKind::Slip, Some(Side::Left), 5, 3);
        // On 10-12 and 15, a gap of two within the merge window, a one-sample blip at 40.
        for t in 0..60 {
            b.update(t, matches!(t, 10..=12 | 15 | 40));
        }
        let out = b.finish();
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!((out[0].start_ms, out[0].end_ms), (10, 16));
    }

    #[test]
    fn robot_level_kinds_are_the_body_ones() {
        assert!(is_robot_level(EventKind::Pushed));
        assert!(!is_robot_level(EventKind::Slip));
        assert!(!is_robot_level(EventKind::WheelLifted));
    }

    #[test]
    fn a_slip_is_the_slip_ratio_past_the_peak_and_a_lifted_wheel_has_none() {
        let spinning = |t: u64, normal_n: f64| {
            let mut c = rolling(1.0);
            if (100..200).contains(&t) {
                c.wheel_mps = 1.5;
                c.slip_ratio = 0.33;
                c.normal_n = normal_n;
            }
            physics(c, ExternalForces::default())
        };
        let out = label(400, |t| spinning(t, 100.0), |_| [1.0, 1.0]);
        assert_eq!(kinds(&out), vec![(EventKind::Slip, 100)]);
        // The same spin without load is a lift, not a slip.
        let out = label(400, |t| spinning(t, 1.0), |_| [1.0, 1.0]);
        assert_eq!(kinds(&out), vec![(EventKind::WheelLifted, 100)]);
    }

    #[test]
    fn a_line_counts_only_where_its_grip_is_below_the_fields() {
        let on_line = |peak_mu: f64| {
            move |t: u64| {
                let mut c = rolling(1.0);
                if (100..150).contains(&t) {
                    c.on_line = true;
                    c.peak_mu = peak_mu;
                    c.wheel_mps = 1.3;
                    c.slip_ratio = 0.25;
                }
                physics(c, ExternalForces::default())
            }
        };
        let low = label(300, on_line(0.45), |_| [1.0, 1.0]);
        assert_eq!(kinds(&low), vec![(EventKind::LineCrossing, 100)]);
        let as_grippy = label(300, on_line(0.9), |_| [1.0, 1.0]);
        assert_eq!(kinds(&as_grippy), vec![(EventKind::Slip, 100)]);
    }

    #[test]
    fn a_reversal_lasts_until_the_wheel_grips_the_new_way() {
        // Command -1 from 100 ms; the wheel slides backwards until 300 ms,
        // then grips with its force pointing backwards.
        let sample = |t: u64| {
            let mut c = rolling(if t < 250 { 0.8 } else { -0.3 });
            if (100..300).contains(&t) {
                c.wheel_mps = -0.5;
                c.slip_ratio = -1.0;
                c.force_n = -60.0;
            } else if t >= 300 {
                c.force_n = -40.0;
            }
            physics(c, ExternalForces::default())
        };
        let refs = |t: u64| if t < 100 { [1.0, 1.0] } else { [-1.0, -1.0] };
        let out = label(600, sample, refs);
        let reversal = out
            .iter()
            .find(|i| i.kind == EventKind::Reversal && i.wheel == Some(Side::Left))
            .expect("a reversal");
        assert_eq!((reversal.start_ms, reversal.end_ms), (100, 319));
        // A command to stop is no reversal, whatever the wheel does.
        let stop = label(
            600,
            sample,
            |t| if t < 100 { [1.0, 1.0] } else { [0.0, 0.0] },
        );
        assert!(
            stop.iter().all(|i| i.kind != EventKind::Reversal),
            "{stop:?}"
        );
    }

    #[test]
    fn a_ramped_reversal_counts_and_a_bounce_does_not() {
        // The command ramps from +1 to -1 over 400 ms from 100 ms; the ground
        // lags it by 0.2 m/s and the wheel grips all along, braking.
        let command = |t: u64| 1.0 - 2.0 * (t.saturating_sub(100) as f64 / 400.0).min(1.0);
        let sample = |t: u64| {
            let mut c = rolling(command(t) + 0.2);
            c.force_n = if t > 100 { -30.0 } else { 2.0 };
            physics(c, ExternalForces::default())
        };
        let refs = |t: u64| [command(t) as f32; 2];
        let out = label(800, sample, refs);
        let reversal = out
            .iter()
            .find(|i| i.kind == EventKind::Reversal && i.wheel == Some(Side::Left))
            .expect("a reversal");
        // It starts where the command turns against the motion (-0.05 m/s).
        assert!((309..=311).contains(&reversal.start_ms), "{reversal:?}");
        // Bounced off a wall, the robot moves back against a forward
        // command: the command never turned, so there is no reversal.
        let bounce = |t: u64| {
            let mut c = rolling(if t < 300 { 0.8 } else { -0.3 });
            c.force_n = 20.0;
            physics(c, ExternalForces::default())
        };
        let out = label(800, bounce, |_| [1.0, 1.0]);
        assert!(out.iter().all(|i| i.kind != EventKind::Reversal), "{out:?}");
    }

    #[test]
    fn truth_reads_no_detector_threshold() {
        let source = include_str!("truth.rs");
        let forbidden = ["datcos_core", "::thresholds"].concat();
        assert!(
            !source.contains(&forbidden),
            "truth must not use the detectors' thresholds"
        );
    }

    #[test]
    fn pushes_and_hits_count_only_when_the_wheels_feel_them() {
        let robot_n = 2.0 * FACTS.field_peak_mu * FACTS.static_load_n;
        let push = |force_n: f64| {
            move |t: u64| {
                let forces = ExternalForces {
                    push_n: if (100..600).contains(&t) {
                        force_n
                    } else {
                        0.0
                    },
                    ..ExternalForces::default()
                };
                physics(rolling(0.5), forces)
            }
        };
        let felt = label(800, push(0.3 * robot_n), |_| [0.5, 0.5]);
        assert_eq!(kinds(&felt), vec![(EventKind::Pushed, 100)]);
        assert!(label(800, push(0.1 * robot_n), |_| [0.5, 0.5]).is_empty());
        // A side hit through the axle turns nothing; ahead of it, it does.
        let hit = |moment_nm: f64| {
            move |t: u64| {
                let forces = ExternalForces {
                    side_hit: SideForce {
                        force_n: 300.0,
                        moment_nm: if (100..250).contains(&t) {
                            moment_nm
                        } else {
                            0.0
                        },
                    },
                    ..ExternalForces::default()
                };
                physics(rolling(0.5), forces)
            }
        };
        assert!(label(400, hit(0.0), |_| [0.5, 0.5]).is_empty());
        let turned = label(400, hit(-30.0), |_| [0.5, 0.5]);
        assert_eq!(kinds(&turned), vec![(EventKind::LateralCollision, 100)]);
    }

    #[test]
    fn a_bounce_off_an_obstacle_is_one_block() {
        // Pressed on a wall, bounced off it for 160 ms, pressed again: the
        // robot commanded into it all along is blocked once.
        let blocks = |gap_end_ms: u64| {
            let pressing = move |t: u64| {
                let touching = (100..140).contains(&t) || (gap_end_ms..900).contains(&t);
                let forces = ExternalForces {
                    wall_n: if touching { 150.0 } else { 0.0 },
                    wall_closing_mps: 0.1,
                    ..ExternalForces::default()
                };
                physics(rolling(0.5), forces)
            };
            label(1600, pressing, |_| [1.0, 1.0])
                .into_iter()
                .filter(|i| i.kind == EventKind::Blocking)
                .map(|i| (i.start_ms, i.end_ms))
                .collect::<Vec<_>>()
        };
        assert_eq!(blocks(300), vec![(100, 900)]);
        // Away longer than a bounce, it meets the wall anew.
        let apart = blocks(100 + 40 + BLOCKING_MERGE_MS + 10);
        assert_eq!(apart.len(), 2, "{apart:?}");
    }

    #[test]
    fn an_obstacle_that_gives_way_is_a_robot_and_one_that_does_not_a_landmark() {
        let contact = |moved_per_ms_m: f64| {
            move |t: u64| {
                let touching = (100..900).contains(&t);
                let forces = ExternalForces {
                    robot_n: if touching { 150.0 } else { 0.0 },
                    robot_closing_mps: 1.0,
                    robot_moved_m: t.saturating_sub(100) as f64 * moved_per_ms_m,
                    ..ExternalForces::default()
                };
                physics(rolling(0.5), forces)
            }
        };
        let gives_way = label(1600, contact(0.0002), |_| [1.0, 1.0]);
        assert!(
            kinds(&gives_way).contains(&(EventKind::CollisionRobot, 100)),
            "{gives_way:?}"
        );
        assert!(kinds(&gives_way).contains(&(EventKind::Blocking, 100)));
        let stands = label(1600, contact(0.0), |_| [1.0, 1.0]);
        assert!(kinds(&stands).contains(&(EventKind::CollisionLandmark, 100)));
        // Met slowly, it is blocking alone.
        let gentle = label(
            1600,
            |t| {
                let mut p = contact(0.0)(t);
                p.forces.robot_closing_mps = 0.1;
                p
            },
            |_| [1.0, 1.0],
        );
        assert_eq!(kinds(&gentle), vec![(EventKind::Blocking, 100)]);
    }
}
