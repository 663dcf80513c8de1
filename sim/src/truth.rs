//! Ground truth: which event kind is really happening, per wheel or per
//! robot and per millisecond, decided from the physics alone (slip ratio
//! against the surface's peak, contact load, external forces, the script's
//! references), and the true intervals of each kind.
//!
//! | kind | true while |
//! |---|---|
//! | `slip` | the wheel overruns the ground past the surface's peak slip |
//! | `braking_slip` | the wheel lags the ground past the peak slip |
//! | `line_crossing` | either of those on a field line (or just after it) |
//! | `wheel_lifted` | the wheel carries under 5 % of its load for at least 60 ms |
//! | `uneven_ground` | the wheel rolls over uneven ground at speed |
//! | `reversal` | from a reference sign change until the wheel has traction in the new direction |
//! | `blocking` | an obstacle pushes back with 50 N or more, or resists so that the robot moves at under 35 % of its reference |
//! | `pushed` | another robot pushes along the robot's axis |
//! | `collision_landmark` | the bumper presses on a wall |
//! | `collision_robot` | the bumper presses on another robot it ran into (not one it met gently) |
//! | `lateral_collision` | a side hit acts |
//!
//! Slips inside a reversal belong to the reversal; a lifted wheel has no slip.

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
/// Slip cycles closer than this are one event, ms (paper 4.1's cycles).
pub const SLIP_MERGE_MS: u64 = 40;
/// A slip this soon after leaving a line still counts as the line's, ms.
pub const LINE_TAIL_MS: u64 = 30;
/// Slips count only above this wheel or ground speed, m/s: at a crawl the
/// slip ratio of a few mm/s means nothing.
pub const SLIP_MIN_SPEED_MPS: f64 = 0.15;
/// A wheel carrying less than this share of its static load is lifted.
pub const LIFTED_LOAD_SHARE: f64 = 0.05;
/// Uneven ground counts from this wheel speed, m/s.
pub const UNEVEN_MIN_SPEED_MPS: f64 = 0.3;
/// A reference change across zero of at least this is a reversal, m/s.
pub const REVERSAL_MIN_DELTA_MPS: f64 = 0.8;
/// References below this have no direction, m/s.
pub const MIN_REF_MPS: f64 = 0.1;
/// A reversed wheel has traction again within this speed error, m/s.
pub const REVERSAL_TOLERANCE_MPS: f64 = 0.15;
/// ... held for this long, ms.
pub const REVERSAL_SETTLE_MS: u64 = 20;
/// Contact force with a wall or robot that starts a collision, N.
pub const COLLISION_ON_N: f64 = 30.0;
/// Contact force below which a collision is over, N.
pub const COLLISION_OFF_N: f64 = 10.0;
/// A contact with a robot that begins slower than this is a push, not a collision, m/s.
pub const COLLISION_MIN_CLOSING_MPS: f64 = 0.3;
/// Bounces closer than this are one collision, ms.
pub const COLLISION_MERGE_MS: u64 = 500;
/// Resisting force that can block the robot, N.
pub const BLOCKING_FORCE_N: f64 = 60.0;
/// An obstacle pushing back this hard loads the robot: it blocks, N.
pub const BLOCKING_LOAD_N: f64 = 50.0;
/// A blocked robot moves at less than this share of its reference.
pub const BLOCKING_SPEED_RATIO: f64 = 0.35;
/// Push force that makes the robot pushed, N.
pub const PUSH_ON_N: f64 = 40.0;
/// Side force that makes a lateral collision, N.
pub const SIDE_ON_N: f64 = 40.0;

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

    /// Whether an interval is open.
    pub fn is_open(&self) -> bool {
        self.open.is_some()
    }

    /// Closes what is open and hands over the intervals.
    pub fn finish(mut self) -> Vec<Interval> {
        self.close();
        self.done
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct WheelMemory {
    slipping: bool,
    last_line_ms: Option<u64>,
    last_ref_mps: f64,
    reversing: bool,
    settled_ms: u64,
}

/// Labels every sample with the kinds that are truly active.
#[derive(Debug, Clone)]
pub struct Labeller {
    static_load_n: f64,
    wheels: [WheelMemory; 2],
    wheel_builders: Vec<IntervalBuilder>,
    robot_builders: Vec<IntervalBuilder>,
    in_collision: [bool; 2],
    gentle_contact: bool,
    since_robot_collision_ms: u64,
}

const WHEEL_KINDS: [EventKind; 6] = [
    EventKind::Slip,
    EventKind::BrakingSlip,
    EventKind::LineCrossing,
    EventKind::WheelLifted,
    EventKind::UnevenGround,
    EventKind::Reversal,
];

const ROBOT_KINDS: [EventKind; 5] = [
    EventKind::Blocking,
    EventKind::Pushed,
    EventKind::CollisionLandmark,
    EventKind::CollisionRobot,
    EventKind::LateralCollision,
];

fn wheel_builder(kind: EventKind, side: Side) -> IntervalBuilder {
    let (merge, min) = match kind {
        EventKind::Slip | EventKind::BrakingSlip | EventKind::LineCrossing => {
            (SLIP_MERGE_MS, SLIP_MIN_MS)
        }
        EventKind::UnevenGround => (100, 40),
        // An impact's nose-dive unloads the wheels for tens of ms: a lift is longer.
        EventKind::WheelLifted => (20, 60),
        _ => (0, 1),
    };
    IntervalBuilder::new(kind, Some(side), merge, min)
}

fn robot_builder(kind: EventKind) -> IntervalBuilder {
    let (merge, min) = match kind {
        EventKind::CollisionLandmark | EventKind::CollisionRobot => (COLLISION_MERGE_MS, 5),
        EventKind::Blocking => (50, 20),
        _ => (20, 10),
    };
    IntervalBuilder::new(kind, None, merge, min)
}

/// The kinds truly active in one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TruthFlags {
    /// Per wheel, in [`Side`] order.
    pub wheels: [u16; 2],
    /// For the whole robot.
    pub robot: u16,
}

impl TruthFlags {
    /// Whether `kind` is active on `side` (robot-level kinds on either).
    pub fn contains(&self, kind: EventKind, side: Side) -> bool {
        let bit = 1 << kind.code();
        (self.wheels[side.index()] | self.robot) & bit != 0
    }

    /// Whether nothing is happening.
    pub fn is_empty(&self) -> bool {
        self.wheels == [0, 0] && self.robot == 0
    }
}

impl Labeller {
    /// A labeller for a robot whose driven wheels each carry `static_load_n`.
    pub fn new(static_load_n: f64) -> Self {
        Self {
            static_load_n,
            wheels: [WheelMemory::default(); 2],
            wheel_builders: Side::BOTH
                .iter()
                .flat_map(|side| WHEEL_KINDS.iter().map(|kind| wheel_builder(*kind, *side)))
                .collect(),
            robot_builders: ROBOT_KINDS
                .iter()
                .map(|kind| robot_builder(*kind))
                .collect(),
            in_collision: [false; 2],
            gentle_contact: false,
            since_robot_collision_ms: u64::MAX,
        }
    }

    /// Labels one sample, given the wheel references commanded then.
    pub fn step(&mut self, t_ms: u64, truth: &PhysicsTruth, refs_mps: [f32; 2]) -> TruthFlags {
        let mut flags = TruthFlags::default();
        for side in Side::BOTH {
            let bits = self.wheel_step(t_ms, truth, side, f64::from(refs_mps[side.index()]));
            flags.wheels[side.index()] = bits;
        }
        flags.robot = self.robot_step(truth, refs_mps);
        for (i, builder) in self.wheel_builders.iter_mut().enumerate() {
            let side = Side::BOTH[i / WHEEL_KINDS.len()];
            let kind = WHEEL_KINDS[i % WHEEL_KINDS.len()];
            builder.update(t_ms, flags.wheels[side.index()] & (1 << kind.code()) != 0);
        }
        for (builder, kind) in self.robot_builders.iter_mut().zip(ROBOT_KINDS) {
            builder.update(t_ms, flags.robot & (1 << kind.code()) != 0);
        }
        flags
    }

    fn wheel_step(&mut self, t_ms: u64, truth: &PhysicsTruth, side: Side, ref_mps: f64) -> u16 {
        let contact = &truth.contacts[side.index()];
        let memory = &mut self.wheels[side.index()];
        let mut bits = 0_u16;
        let mut set = |kind: EventKind| bits |= 1 << kind.code();

        let lifted = contact.normal_n < LIFTED_LOAD_SHARE * self.static_load_n;
        if lifted {
            set(EventKind::WheelLifted);
        }

        // Reversal: from the reference's sign change until traction in the new direction.
        if ref_mps.abs() >= MIN_REF_MPS {
            if memory.last_ref_mps != 0.0
                && ref_mps.signum() != memory.last_ref_mps.signum()
                && (ref_mps - memory.last_ref_mps).abs() >= REVERSAL_MIN_DELTA_MPS
            {
                memory.reversing = true;
                memory.settled_ms = 0;
            }
            memory.last_ref_mps = ref_mps;
        }
        if memory.reversing {
            let following = contact.ground_mps.signum() == ref_mps.signum()
                && (contact.ground_mps - ref_mps).abs() < REVERSAL_TOLERANCE_MPS
                && contact.slip_ratio.abs() < contact.peak_slip;
            memory.settled_ms = if following { memory.settled_ms + 1 } else { 0 };
            if memory.settled_ms >= REVERSAL_SETTLE_MS || ref_mps.abs() < MIN_REF_MPS {
                memory.reversing = false;
            } else {
                set(EventKind::Reversal);
            }
        }

        let lambda = contact.slip_ratio.abs();
        let moving = contact.wheel_mps.abs().max(contact.ground_mps.abs()) >= SLIP_MIN_SPEED_MPS;
        memory.slipping = !lifted
            && moving
            && if memory.slipping {
                lambda > SLIP_OFF_PEAK_FACTOR * contact.peak_slip
            } else {
                lambda > SLIP_ON_PEAK_FACTOR * contact.peak_slip
            };
        if contact.on_line {
            memory.last_line_ms = Some(t_ms);
        }
        let near_line = memory
            .last_line_ms
            .is_some_and(|line| t_ms <= line + LINE_TAIL_MS);
        if memory.slipping && !memory.reversing {
            if near_line {
                set(EventKind::LineCrossing);
            } else if contact.slip_ratio > 0.0 {
                set(EventKind::Slip);
            } else {
                set(EventKind::BrakingSlip);
            }
        }
        if contact.on_uneven && !lifted && contact.ground_mps.abs() >= UNEVEN_MIN_SPEED_MPS {
            set(EventKind::UnevenGround);
        }
        bits
    }

    fn robot_step(&mut self, truth: &PhysicsTruth, refs_mps: [f32; 2]) -> u16 {
        let f = &truth.forces;
        let mut bits = 0_u16;
        let mut set = |kind: EventKind| bits |= 1 << kind.code();
        for (i, (force, kind)) in [
            (f.wall_n, EventKind::CollisionLandmark),
            (f.robot_n, EventKind::CollisionRobot),
        ]
        .into_iter()
        .enumerate()
        {
            let threshold = if self.in_collision[i] {
                COLLISION_OFF_N
            } else {
                COLLISION_ON_N
            };
            let touching = force > threshold;
            // A contact soon after a collision is still that collision.
            if kind == EventKind::CollisionRobot
                && touching
                && !self.in_collision[i]
                && self.since_robot_collision_ms > COLLISION_MERGE_MS
            {
                self.gentle_contact = f.robot_closing_mps < COLLISION_MIN_CLOSING_MPS;
            }
            self.in_collision[i] = touching;
            let gentle = kind == EventKind::CollisionRobot && self.gentle_contact;
            if touching && !gentle {
                set(kind);
            }
            if kind == EventKind::CollisionRobot {
                self.since_robot_collision_ms = if touching && !gentle {
                    0
                } else {
                    self.since_robot_collision_ms.saturating_add(1)
                };
            }
        }
        if f.push_n.abs() >= PUSH_ON_N {
            set(EventKind::Pushed);
        }
        if f.side_n.abs() >= SIDE_ON_N {
            set(EventKind::LateralCollision);
        }
        // Paper 4.2: the load rises against an obstacle the robot holds or
        // pushes; or it is held back so that it barely moves.
        let ref_mps = 0.5 * f64::from(refs_mps[0] + refs_mps[1]);
        let obstacle = f.wall_n + f.robot_n;
        let against = (obstacle - f.push_n * ref_mps.signum()).max(0.0);
        let held = against >= BLOCKING_FORCE_N
            && truth.chassis.speed_mps.abs() < BLOCKING_SPEED_RATIO * ref_mps.abs();
        if ref_mps.abs() >= MIN_REF_MPS && (obstacle >= BLOCKING_LOAD_N || held) {
            set(EventKind::Blocking);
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
            .collect();
        all.sort_by_key(|i| (i.start_ms, i.kind.code()));
        all
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
