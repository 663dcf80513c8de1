//! Friction event detection: one detector per event kind of the contract,
//! each emitting `start` and `end` with the level (wheel or robot, paper
//! sec. 4.11), the action taken and a severity in [0, 1].
//!
//! Layout:
//! - [`episode`] for the debounced start/end bookkeeping every detector shares.
//! - [`traction_loss`] for `slip`, `braking_slip`, `line_crossing`.
//! - [`load`] for `blocking`, `pushed`.
//! - [`contact`] for `wheel_lifted`, `uneven_ground`.
//! - [`collision`] for `collision_landmark`, `collision_robot`.
//! - [`robot`] for what needs both wheels: `lateral_collision`.
//! - [`reversal`] for `reversal`.
//!
//! [`EventBank`] runs them all per sample into a fixed-capacity [`EventBatch`],
//! allocating nothing.

pub mod collision;
pub mod contact;
pub mod episode;
pub mod load;
pub mod reversal;
pub mod robot;
pub mod traction_loss;

use serde::{Deserialize, Serialize};

use crate::math::Clamp as _;
use crate::observer::{ObserverOutput, RefCondition, WheelState};
use crate::thresholds::{DetectorDetail, EventThresholds};

/// What happened to the wheel (the contract's `kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// Traction lost while accelerating (paper 4.1).
    Slip,
    /// Traction lost while braking (paper 4.5).
    BrakingSlip,
    /// The wheel is loaded and cannot follow its reference (paper 4.2).
    Blocking,
    /// Another robot pushes this one faster than its reference (paper 4.3).
    Pushed,
    /// The wheel lost ground contact (paper 4.7).
    WheelLifted,
    /// The robot ran into a fixed landmark (paper 4.6).
    CollisionLandmark,
    /// The robot ran into a still robot it can move (paper 4.6).
    CollisionRobot,
    /// A hit from the side (paper 4.6).
    LateralCollision,
    /// The reference reversed its sign (paper 4.4).
    Reversal,
    /// A short slip over a field line while the speed changes (paper 4.8).
    LineCrossing,
    /// Disturbed ground under the wheel (paper 4.9).
    UnevenGround,
}

impl EventKind {
    /// All kinds, in wire order.
    pub const ALL: [Self; 11] = [
        Self::Slip,
        Self::BrakingSlip,
        Self::Blocking,
        Self::Pushed,
        Self::WheelLifted,
        Self::CollisionLandmark,
        Self::CollisionRobot,
        Self::LateralCollision,
        Self::Reversal,
        Self::LineCrossing,
        Self::UnevenGround,
    ];

    /// Wire code (CAN).
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`EventKind::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }

    /// The contract's name of this kind.
    pub fn name(self) -> &'static str {
        match self {
            Self::Slip => "slip",
            Self::BrakingSlip => "braking_slip",
            Self::Blocking => "blocking",
            Self::Pushed => "pushed",
            Self::WheelLifted => "wheel_lifted",
            Self::CollisionLandmark => "collision_landmark",
            Self::CollisionRobot => "collision_robot",
            Self::LateralCollision => "lateral_collision",
            Self::Reversal => "reversal",
            Self::LineCrossing => "line_crossing",
            Self::UnevenGround => "uneven_ground",
        }
    }

    /// Whether this kind is a loss of traction that traction control answers
    /// by reducing the reference.
    pub fn is_traction_loss(self) -> bool {
        matches!(self, Self::Slip | Self::BrakingSlip | Self::LineCrossing)
    }
}

/// Start or end of an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The event began.
    Start,
    /// The event is over.
    End,
}

/// Where the event is handled (paper sec. 4.11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// Transient: the wheel's own control handles it.
    Local,
    /// Persistent: robot motion control must react.
    Global,
}

/// What the control does about an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// Nothing beyond reporting.
    None,
    /// Lower the wheel's reference and ramp it back.
    ReduceReference,
    /// Cap the motor current.
    LimitCurrent,
    /// Stop the motor.
    StopMotor,
    /// Back off from the obstacle (robot level).
    BackOff,
    /// Yield to the pushing robot (robot level).
    Yield,
    /// Ramp the reference through the reversal.
    RampReference,
    /// Mark odometry as degraded.
    MarkOdometry,
}

impl Action {
    /// All actions, in wire order.
    pub const ALL: [Self; 8] = [
        Self::None,
        Self::ReduceReference,
        Self::LimitCurrent,
        Self::StopMotor,
        Self::BackOff,
        Self::Yield,
        Self::RampReference,
        Self::MarkOdometry,
    ];

    /// Wire code (CAN).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Inverse of [`Action::code`].
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.get(usize::from(code)).copied()
    }
}

/// One detected start or end, as the node reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelEvent {
    /// What happened.
    pub kind: EventKind,
    /// Start or end.
    pub phase: Phase,
    /// Wheel or robot level.
    pub level: Level,
    /// What the control does.
    pub action: Action,
    /// 0 to 1; at `end`, the peak over the event.
    pub severity: f32,
    /// 0 at `start`; the event's length at `end`, ms.
    pub duration_ms: f32,
}

/// Most events one sample can produce; more are counted as dropped.
pub const MAX_EVENTS_PER_STEP: usize = 8;

/// A fixed-capacity list: what does not fit is counted, not kept, so a
/// sample's events never allocate. Slots past `len` may hold what a cleared
/// list held before; nothing reads them, nor compares or shows them.
#[derive(Clone, Copy)]
pub struct Bounded<T: Copy, const N: usize> {
    items: [Option<T>; N],
    len: usize,
    dropped: u32,
}

impl<T: Copy, const N: usize> Default for Bounded<T, N> {
    fn default() -> Self {
        Self {
            items: [None; N],
            len: 0,
            dropped: 0,
        }
    }
}

impl<T: Copy + core::fmt::Debug, const N: usize> core::fmt::Debug for Bounded<T, N> {
    /// As a fresh list with the same items would show: slots past `len`
    /// empty.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut items = [None; N];
        items[..self.len].copy_from_slice(&self.items[..self.len]);
        f.debug_struct("Bounded")
            .field("items", &items)
            .field("len", &self.len)
            .field("dropped", &self.dropped)
            .finish()
    }
}

impl<T: Copy + PartialEq, const N: usize> PartialEq for Bounded<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.dropped == other.dropped && self.iter().eq(other.iter())
    }
}

impl<T: Copy, const N: usize> Bounded<T, N> {
    /// Empties the list for the next sample, without rewriting its slots.
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }

    /// Adds an item, or counts it as dropped when full.
    pub fn push(&mut self, item: T) {
        if let Some(slot) = self.items.get_mut(self.len) {
            *slot = Some(item);
            self.len += 1;
        } else {
            self.dropped += 1;
        }
    }

    /// The items in the order they came.
    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.items.iter().take(self.len).flatten()
    }

    /// Number of items held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Items that did not fit.
    pub fn dropped(&self) -> u32 {
        self.dropped
    }
}

/// The events of one sample, in detection order.
pub type EventBatch = Bounded<WheelEvent, MAX_EVENTS_PER_STEP>;

/// A severity as reported: within 0 to 1, 0 where it is not a number (and
/// 1 where it is infinitely large).
pub(crate) fn unit_severity(severity: f32) -> f32 {
    severity.at_least(0.0).at_most(1.0)
}

/// Everything a detector looks at for one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DetectorInput {
    /// Sample period, s.
    pub dt_s: f32,
    /// Filtered wheel speed, m/s.
    pub speed_mps: f32,
    /// Commanded speed reference (before traction control), m/s.
    pub ref_mps: f32,
    /// Filtered motor current, A.
    pub current_a: f32,
    /// Speed derivative, m/s^2.
    pub dv_mps2: f32,
    /// The wheel's acceleration filtered as the contact force is (the
    /// disturbance observer's inertial term), so that the two line up in
    /// time when the robot level balances forces against accelerations, m/s^2.
    pub accel_mps2: f32,
    /// Estimated contact force between wheel and ground, N.
    pub contact_force_n: f32,
    /// Estimated contact friction coefficient.
    pub mu_est: f32,
    /// Rate of change of the contact force, N/s.
    pub contact_force_rate_n_per_s: f32,
    /// Measured slip ratio, where the wheel has a ground-speed source.
    pub slip_ratio: Option<f32>,
    /// Disturbance force of paper eq. 4, `K I / r - M dV/dt` with the mass the
    /// wheel drives, N: near zero while the wheel rolls with the robot,
    /// negative when it runs ahead of the robot (slip), positive when it falls
    /// behind (a braking slide) or meets resistance.
    pub disturbance_n: f32,
    /// The observer's verdict.
    pub observer: ObserverOutput,
}

impl DetectorInput {
    /// Whether every measurement is a finite number, as the pipeline's are.
    pub fn is_finite(&self) -> bool {
        let o = &self.observer;
        [
            self.dt_s,
            self.speed_mps,
            self.ref_mps,
            self.current_a,
            self.dv_mps2,
            self.accel_mps2,
            self.contact_force_n,
            self.mu_est,
            self.contact_force_rate_n_per_s,
            self.slip_ratio.unwrap_or(0.0),
            self.disturbance_n,
            o.direction,
            o.evidence,
            o.gate_weight,
            o.tcs_index,
        ]
        .iter()
        .all(|x| x.is_finite())
    }

    /// +1 forward, -1 backward, 0 at rest.
    pub fn direction(&self) -> f32 {
        self.observer.direction
    }

    /// Reference condition of paper Table 1.
    pub fn ref_condition(&self) -> RefCondition {
        self.observer.ref_condition
    }

    /// Sample period in ms.
    pub fn dt_ms(&self) -> f32 {
        self.dt_s * 1000.0
    }

    /// Observer state.
    pub fn state(&self) -> WheelState {
        self.observer.state
    }
}

/// Which kinds are active, one bit per kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActiveKinds(u16);

impl ActiveKinds {
    /// Whether `kind` is active.
    pub fn contains(self, kind: EventKind) -> bool {
        self.0 & (1 << kind.code()) != 0
    }

    /// This set with `kind` active as well.
    #[must_use]
    pub fn with(mut self, kind: EventKind) -> Self {
        self.set(kind, true);
        self
    }

    fn set(&mut self, kind: EventKind, active: bool) {
        if active {
            self.0 |= 1 << kind.code();
        } else {
            self.0 &= !(1 << kind.code());
        }
    }

    /// Whether any traction-loss kind is active.
    pub fn traction_lost(self) -> bool {
        const LOSSES: u16 = 1 << EventKind::Slip.code()
            | 1 << EventKind::BrakingSlip.code()
            | 1 << EventKind::LineCrossing.code();
        self.0 & LOSSES != 0
    }
}

/// All detectors of one wheel.
#[derive(Debug, Clone, Default)]
pub struct EventBank {
    grip: traction_loss::GripMemory,
    slip: traction_loss::SlipDetector,
    braking_slip: traction_loss::BrakingSlipDetector,
    line_crossing: traction_loss::LineCrossingDetector,
    blocking: load::BlockingDetector,
    pushed: load::PushedDetector,
    lifted: contact::WheelLiftedDetector,
    uneven: contact::UnevenGroundDetector,
    impact: collision::ImpactWindow,
    landmark: collision::LandmarkCollisionDetector,
    robot: collision::RobotCollisionDetector,
    reversal: reversal::ReversalDetector,
    active: ActiveKinds,
    after_loss_or_reversal: Holdoff,
    after_reversal: Holdoff,
    after_collision: Holdoff,
}

/// What a per-wheel detector is tuned by: the levels of its kinds and the
/// detectors' finer detail.
pub type Tuning<'a> = (&'a EventThresholds, &'a DetectorDetail);

/// Holds for a while after a condition ends; a fresh bank holds nothing.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Holdoff {
    remaining_ms: f32,
}

impl Holdoff {
    /// Whether `active` holds now or ended less than `hold_ms` ago.
    pub(crate) fn step(&mut self, active: bool, hold_ms: f32, dt_ms: f32) -> bool {
        self.remaining_ms = if active {
            hold_ms
        } else {
            (self.remaining_ms - dt_ms).at_least(0.0)
        };
        active || self.remaining_ms > 0.0
    }
}

impl EventBank {
    /// Fresh detectors, nothing active, for a wheel that drives
    /// `driven_mass_kg`.
    pub fn new(driven_mass_kg: f32) -> Self {
        Self {
            uneven: contact::UnevenGroundDetector::new(driven_mass_kg),
            ..Self::default()
        }
    }

    /// Kinds active after the last step.
    pub fn active(&self) -> ActiveKinds {
        self.active
    }

    /// Takes `dt_s` as the sample period of the steps to come, with the
    /// time constants in `d`: what depends on them only is worked out once.
    /// Called before the first step, and again whenever either changes.
    pub fn retime(&mut self, dt_s: f32, d: &DetectorDetail) {
        self.grip.retime(dt_s, d);
    }

    /// Runs every detector on one sample, its events into a batch the caller
    /// keeps, emptied first: a node writes them where its output lives.
    /// The sample's period is the one of the last [`Self::retime`].
    /// The input is the pipeline's, finite in every field (see
    /// [`DetectorInput::is_finite`]), so no detector checks it again.
    pub fn step(
        &mut self,
        input: &DetectorInput,
        t: &EventThresholds,
        d: &DetectorDetail,
        batch: &mut EventBatch,
    ) {
        debug_assert!(input.is_finite(), "{input:?}");
        batch.clear();
        let ground_changed = self.grip.ground_changed(input, d);
        self.slip.step(input, ground_changed, (t, d), batch);
        self.braking_slip.step(input, ground_changed, (t, d), batch);
        self.line_crossing
            .step(input, ground_changed, (t, d), batch);
        let dt_ms = input.dt_ms();
        let reversing = self.active.contains(EventKind::Reversal);
        // Just after a reversal the body may still be catching up with a wheel
        // spinning at its new reference: that steady load is not blocking.
        let after_reversal = self
            .after_reversal
            .step(reversing, d.reversal_spin_holdoff_ms, dt_ms);
        let spinning_explained = self.active.traction_lost() || after_reversal;
        self.blocking.step(input, spinning_explained, (t, d), batch);
        self.pushed.step(input, (t, d), batch);
        self.lifted.step(input, (t, d), batch);
        let disturbed = self.active.traction_lost()
            || self.active.contains(EventKind::WheelLifted)
            || self.active.contains(EventKind::Blocking);
        self.uneven.step(input, disturbed, (t, d), batch);
        // A wheel regaining grip decelerates too: no impact during a traction
        // loss or a reversal, or shortly after; and a collision explains its
        // own bumps, for a while after it too.
        let regaining = self.after_loss_or_reversal.step(
            self.active.traction_lost() || reversing,
            d.impact_holdoff_ms,
            dt_ms,
        );
        let colliding = self.after_collision.step(
            self.active.contains(EventKind::CollisionLandmark)
                || self.active.contains(EventKind::CollisionRobot),
            d.collision_repeat_ms,
            dt_ms,
        );
        let explained = regaining || colliding;
        let verdict = self.impact.step(input, explained, (t, d));
        let blocked = self.blocking.is_active();
        self.landmark.step(input, verdict, blocked, (t, d), batch);
        self.robot.step(input, verdict, blocked, (t, d), batch);
        self.reversal.step(input, (t, d), batch);
        for event in batch.iter() {
            self.active.set(event.kind, event.phase == Phase::Start);
            if event.kind.is_traction_loss() && event.phase == Phase::Start {
                self.grip.on_loss(input, ground_changed);
            }
        }
        self.grip.step(input, self.active.traction_lost());
    }
}

/// One millisecond of a wheel at `speed_mps` commanded `ref_mps`,
/// pushing the ground with `force_n`, for the detectors' tests.
#[cfg(test)]
pub(crate) fn sample(ref_mps: f32, speed_mps: f32, force_n: f32) -> DetectorInput {
    DetectorInput {
        dt_s: 0.001,
        speed_mps,
        ref_mps,
        current_a: 0.0,
        dv_mps2: 0.0,
        accel_mps2: 0.0,
        contact_force_n: force_n,
        mu_est: 0.0,
        contact_force_rate_n_per_s: 0.0,
        slip_ratio: None,
        disturbance_n: 0.0,
        observer: ObserverOutput {
            state: WheelState::Steady,
            raw_state: WheelState::Steady,
            ref_condition: RefCondition::Constant,
            gate_condition: RefCondition::Constant,
            direction: speed_mps.signum(),
            evidence: 0.0,
            gate_weight: 0.0,
            tcs_index: 0.0,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_names_match_serde() {
        for kind in EventKind::ALL {
            assert_eq!(EventKind::from_code(kind.code()), Some(kind));
            assert_eq!(serde_json::to_value(kind).expect("serialises"), kind.name());
        }
        for action in Action::ALL {
            assert_eq!(Action::from_code(action.code()), Some(action));
        }
        assert_eq!(EventKind::from_code(11), None);
    }

    fn slip_start() -> WheelEvent {
        WheelEvent {
            kind: EventKind::Slip,
            phase: Phase::Start,
            level: Level::Local,
            action: Action::None,
            severity: 0.1,
            duration_ms: 0.0,
        }
    }

    #[test]
    fn batch_counts_overflow() {
        let mut batch = EventBatch::default();
        for _ in 0..MAX_EVENTS_PER_STEP + 2 {
            batch.push(slip_start());
        }
        assert_eq!(batch.len(), MAX_EVENTS_PER_STEP);
        assert_eq!(batch.dropped(), 2);
        assert_eq!(batch.iter().count(), MAX_EVENTS_PER_STEP);
    }

    #[test]
    fn a_cleared_batch_compares_and_shows_as_a_fresh_one() {
        let mut reused = EventBatch::default();
        for _ in 0..=MAX_EVENTS_PER_STEP {
            reused.push(slip_start());
        }
        reused.clear();
        reused.push(slip_start());
        let mut fresh = EventBatch::default();
        fresh.push(slip_start());
        assert_eq!(reused.dropped(), 0);
        assert_eq!(reused.iter().count(), 1);
        assert_eq!(reused, fresh);
        assert_eq!(format!("{reused:?}"), format!("{fresh:?}"));
        fresh.push(slip_start());
        assert_ne!(reused, fresh);
    }

    /// Every level, time and share a detector judges by is a thresholds
    /// field (retunable over REST, covered by the review's what-if): no
    /// detector file declares a number of its own but sizes.
    #[test]
    fn detectors_declare_no_tunable_constants() {
        let sources = [
            ("collision.rs", include_str!("collision.rs")),
            ("contact.rs", include_str!("contact.rs")),
            ("episode.rs", include_str!("episode.rs")),
            ("load.rs", include_str!("load.rs")),
            ("mod.rs", include_str!("mod.rs")),
            ("reversal.rs", include_str!("reversal.rs")),
            ("traction_loss.rs", include_str!("traction_loss.rs")),
            ("robot/chassis.rs", include_str!("robot/chassis.rs")),
            ("robot/ground.rs", include_str!("robot/ground.rs")),
            ("robot/lateral.rs", include_str!("robot/lateral.rs")),
            ("robot/load.rs", include_str!("robot/load.rs")),
            ("robot/mod.rs", include_str!("robot/mod.rs")),
            ("robot/traction.rs", include_str!("robot/traction.rs")),
            ("robot/wheel.rs", include_str!("robot/wheel.rs")),
        ];
        for (file, source) in sources {
            let tunables: Vec<&str> = source
                .lines()
                .map(str::trim_start)
                .filter(|line| {
                    let declaration = line.strip_prefix("pub ").unwrap_or(line);
                    declaration.starts_with("const ") && declaration.contains(": f32")
                })
                .collect();
            assert!(tunables.is_empty(), "{file} declares {tunables:?}");
        }
    }

    #[test]
    fn active_kinds_track_bits() {
        let mut active = ActiveKinds::default();
        active.set(EventKind::UnevenGround, true);
        active.set(EventKind::Slip, true);
        assert!(active.contains(EventKind::UnevenGround) && active.traction_lost());
        active.set(EventKind::Slip, false);
        assert!(!active.traction_lost());
    }
}
