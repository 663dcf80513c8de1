//! What one millisecond of the robot hands from the 1 kHz loop to the
//! network side, whatever the source (simulator, `SocketCAN`, candump
//! replay). It is fixed-size and `Copy`, so the loop builds it without
//! allocating and the bounded channel holds it by value.

use datcos_core::can::RejectReason;
use datcos_core::can::bus_load::MotorController;
use datcos_core::events::{EventBatch, WheelEvent};
use datcos_core::observer::WheelState;
use datcos_core::pipeline::WheelOutput;
use datcos_core::thresholds::Thresholds;
use datcos_core::traction::TractionMode;

use crate::realtime::main_side::LinkCounters;
use crate::realtime::motion::{Odometry, Reaction};

/// Driven wheels of a differential robot, in the order of every array here.
pub const WHEELS: [&str; 2] = ["left", "right"];

/// Where an event happened: one wheel or the whole robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EventSite {
    /// A wheel, by its index in [`WHEELS`].
    Wheel(usize),
    /// Both wheels (robot-level detections such as a lateral hit).
    Both,
}

impl EventSite {
    /// The contract's wheel name: `left`, `right` or `both`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Wheel(i) => WHEELS.get(i).copied().unwrap_or("both"),
            Self::Both => "both",
        }
    }
}

/// One wheel's signals at one instant, as published and kept for snapshots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelRow {
    /// Motor current, A.
    pub current_a: f32,
    /// Wheel speed, m/s.
    pub speed_mps: f32,
    /// Speed reference, m/s.
    pub ref_mps: f32,
    /// Observer state.
    pub state: WheelState,
    /// Friction index.
    pub tcs_index: f32,
    /// Slip ratio, where a measuring wheel or the pipeline knows it.
    pub slip_ratio: Option<f32>,
    /// Friction coefficient estimate, where known.
    pub mu_est: Option<f32>,
    /// Optimal slip estimate, where known.
    pub optimal_slip: Option<f32>,
    /// Contact force, N, where known.
    pub contact_force_n: Option<f32>,
    /// Identified friction gradient dmu/dlambda, where known.
    pub mu_gradient: Option<f32>,
}

impl WheelRow {
    /// The row of a node's full pipeline output (the simulator's nodes, which
    /// know everything the wire would quantise or leave out).
    pub fn from_output(output: &WheelOutput) -> Self {
        Self {
            current_a: output.current_a(),
            speed_mps: output.speed_mps(),
            ref_mps: output.ref_mps(),
            state: output.observer().state,
            tcs_index: output.observer().tcs_index,
            slip_ratio: output.slip_ratio(),
            mu_est: Some(output.mu_est()),
            optimal_slip: output.optimal_slip,
            contact_force_n: Some(output.contact_force_n()),
            mu_gradient: output.mu_gradient,
        }
    }
}

/// Why a thresholds set is not running.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApplyFailure {
    /// The node refused it.
    Refused(RejectReason, u16),
    /// The node did not answer in time.
    NoAnswer,
    /// Another transfer was still going on.
    Busy,
}

/// How a thresholds transfer to the nodes ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApplyOutcome {
    /// Every node runs the set.
    Applied {
        /// Its version.
        version: u32,
    },
    /// Not applied: every node runs the previous set.
    Rejected {
        /// Version of the refused set.
        version: u32,
        /// The wheel whose node refused or did not answer, if one did.
        wheel: Option<usize>,
        /// Why.
        failure: ApplyFailure,
    },
}

/// What the network side sends into the loop. A thresholds set travels by
/// value: commands are rare, and boxing would free memory in the loop.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopCommand {
    /// Transfer a validated thresholds set to the nodes.
    ApplyThresholds(Thresholds),
    /// Drive by this command for `hold_ms`, then fall back to the script.
    Teleop {
        /// Forward speed, m/s.
        speed_mps: f64,
        /// Yaw rate, rad/s.
        yaw_rate_rad_s: f64,
        /// How long the command holds without a new one, ms.
        hold_ms: u32,
    },
}

/// A fix of the robot's pose from an external tracker.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerPose {
    /// Field x, m.
    pub x_m: f64,
    /// Field y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
}

/// One millisecond of the robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Milliseconds since the loop started.
    pub t_ms: u64,
    /// Microseconds since the Unix epoch of this millisecond (the recording's
    /// clock for a replay).
    pub t_unix_us: i64,
    /// The freshest row of each wheel, if one came this millisecond.
    pub rows: [Option<WheelRow>; 2],
    /// Period of the rows, µs: 1000 when the nodes' 1 kHz signals are at
    /// hand (simulator), the CAN wheel-state period otherwise.
    pub row_period_us: u32,
    /// Events by site: `[left, right, both]`.
    pub events: [EventBatch; 3],
    /// A finished thresholds transfer.
    pub applied: Option<ApplyOutcome>,
    /// Link counters so far.
    pub link: LinkCounters,
    /// Bits on the CAN bus so far, where the source knows them.
    pub bus_bits: u64,
    /// Odometry so far.
    pub odometry: Odometry,
    /// Whether odometry is degraded now.
    pub odometry_degraded: bool,
    /// What the robot does about its events.
    pub reaction: Reaction,
    /// Whether a teleop command drives the robot now.
    pub teleop: bool,
    /// Version of the thresholds the nodes run.
    pub thresholds_version: u32,
    /// Seed of the simulated run in progress, if simulated.
    pub seed: Option<u64>,
    /// A tracker fix of this millisecond (the simulator's 15 fps tracker).
    pub pose: Option<TrackerPose>,
    /// Whether the optimal-slip loop holds the robot traction-limited.
    pub traction_limited: bool,
    /// How the robot's traction control runs.
    pub traction_mode: TractionMode,
    /// The motor controllers driving the wheels, if not DATCOS nodes.
    pub wheel_controller: Option<MotorController>,
    /// Wheels whose node or controller is silent past its timeout.
    pub silent_wheels: [bool; 2],
}

impl Tick {
    /// An empty tick at `t_ms`.
    pub fn new(t_ms: u64, t_unix_us: i64) -> Self {
        Self {
            t_ms,
            t_unix_us,
            rows: [None; 2],
            row_period_us: 1000,
            events: [EventBatch::default(); 3],
            applied: None,
            link: LinkCounters::default(),
            bus_bits: 0,
            odometry: Odometry::default(),
            odometry_degraded: false,
            reaction: Reaction::None,
            teleop: false,
            thresholds_version: 0,
            seed: None,
            pose: None,
            traction_limited: false,
            traction_mode: TractionMode::Datcos,
            wheel_controller: None,
            silent_wheels: [false; 2],
        }
    }

    /// Adds an event at `site`.
    pub fn push_event(&mut self, site: EventSite, event: WheelEvent) {
        let slot = match site {
            EventSite::Wheel(i) => i.min(1),
            EventSite::Both => 2,
        };
        self.events[slot].push(event);
    }

    /// Every event of this tick with its site, in site order.
    pub fn events(&self) -> impl Iterator<Item = (EventSite, &WheelEvent)> {
        let sites = [EventSite::Wheel(0), EventSite::Wheel(1), EventSite::Both];
        sites
            .into_iter()
            .zip(&self.events)
            .flat_map(|(site, batch)| batch.iter().map(move |e| (site, e)))
    }
}
