//! The one versioned, validated set of thresholds that tunes observer, event
//! detectors, traction control and reporting, live from the coach's REST API.
//!
//! Every tunable is an `f32` declared once in the `thresholds!` table below
//! with its default and its allowed range. The table generates the sections,
//! their defaults, validation, and a flat field index that the CAN threshold
//! transfer uses, so the JSON, the range checks and the wire cannot drift apart.

use serde::{Deserialize, Serialize};

use crate::schema_version::SchemaVersion;
#[cfg(feature = "std")]
use crate::telemetry::decode;

/// A thresholds object was rejected, the field at fault named by its dotted
/// JSON path (`events.blocking_current_a`). Its text is `field: reason`.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ThresholdError {
    /// A field is not a finite number.
    NotFinite {
        /// The field's path.
        field: &'static str,
    },
    /// A field is outside its range.
    OutOfRange {
        /// The field's path.
        field: &'static str,
        /// The value given.
        value: f32,
        /// Smallest accepted.
        min: f32,
        /// Largest accepted.
        max: f32,
    },
    /// Two fields in the wrong order.
    Order {
        /// The field's path.
        field: &'static str,
        /// The rule it breaks.
        reason: &'static str,
    },
    /// The JSON did not read as thresholds: the JSON path serde reported.
    #[cfg(feature = "std")]
    Json {
        /// The JSON path at fault.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl ThresholdError {
    /// The path of the field at fault.
    pub fn field(&self) -> &str {
        match self {
            Self::NotFinite { field }
            | Self::OutOfRange { field, .. }
            | Self::Order { field, .. } => field,
            #[cfg(feature = "std")]
            Self::Json { field, .. } => field,
        }
    }

    /// What is wrong with it, in words.
    pub fn reason(&self) -> impl core::fmt::Display + '_ {
        Reason(self)
    }
}

/// The reason part of a [`ThresholdError`]'s text.
struct Reason<'a>(&'a ThresholdError);

impl core::fmt::Display for Reason<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.0 {
            ThresholdError::NotFinite { .. } => f.write_str("must be a finite number"),
            ThresholdError::OutOfRange {
                value, min, max, ..
            } => write!(f, "{value} is out of range [{min}, {max}]"),
            ThresholdError::Order { reason, .. } => f.write_str(reason),
            #[cfg(feature = "std")]
            ThresholdError::Json { reason, .. } => f.write_str(reason),
        }
    }
}

impl core::fmt::Display for ThresholdError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field(), self.reason())
    }
}

impl core::error::Error for ThresholdError {}

/// One tunable as the flat index sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
pub struct FieldSpec {
    /// Dotted JSON path, `section.field`.
    pub path: &'static str,
    /// Value when nothing else is configured.
    pub default: f32,
    /// Smallest accepted value (inclusive).
    pub min: f32,
    /// Largest accepted value (inclusive).
    pub max: f32,
    /// What the field means, with its unit.
    pub doc: &'static str,
}

impl FieldSpec {
    fn check(&self, value: f32) -> Result<(), ThresholdError> {
        if !value.is_finite() {
            return Err(ThresholdError::NotFinite { field: self.path });
        }
        if value < self.min || value > self.max {
            return Err(ThresholdError::OutOfRange {
                field: self.path,
                value,
                min: self.min,
                max: self.max,
            });
        }
        Ok(())
    }
}

/// Two tunables of which the first must not exceed the second.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
pub struct OrderRule {
    /// The field that must be the smaller (or equal), dotted path.
    pub low: &'static str,
    /// The field that bounds it.
    pub high: &'static str,
    /// The refusal, said of `low`.
    pub reason: &'static str,
}

/// The rules between fields that `validate` checks after the ranges.
pub const ORDER_RULES: [OrderRule; 6] = [
    OrderRule {
        low: "events.slip_index_off",
        high: "events.slip_index_on",
        reason: "must not exceed events.slip_index_on",
    },
    OrderRule {
        low: "events.lifted_mu_max",
        high: "events.lifted_contact_mu",
        reason: "must not exceed events.lifted_contact_mu",
    },
    OrderRule {
        low: "traction.accel_limit_min_mps2",
        high: "traction.accel_limit_max_mps2",
        reason: "must not exceed traction.accel_limit_max_mps2",
    },
    OrderRule {
        low: "traction.blocking_current_limit_a",
        high: "traction.current_limit_a",
        reason: "must not exceed traction.current_limit_a",
    },
    OrderRule {
        low: "robot.mass_min_accel_mps2",
        high: "robot.mass_max_accel_mps2",
        reason: "must not exceed robot.mass_max_accel_mps2",
    },
    OrderRule {
        low: "detectors.mass_scale_min",
        high: "detectors.mass_scale_max",
        reason: "must not exceed detectors.mass_scale_max",
    },
];

macro_rules! thresholds {
    ($(
        $(#[doc = $sdoc:literal])+
        $section:ident : $Section:ident {
            $(
                #[doc = $doc:literal]
                $field:ident = $default:literal in $min:literal ..= $max:literal;
            )+
        }
    )+) => {
        $(
            $(#[doc = $sdoc])+
            #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
            #[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
            #[serde(deny_unknown_fields)]
            pub struct $Section {
                $(
                    #[doc = $doc]
                    pub $field: f32,
                )+
            }

            impl Default for $Section {
                fn default() -> Self {
                    Self { $($field: $default,)+ }
                }
            }
        )+

        /// Every tunable of [`Thresholds`] in declaration order; a field's
        /// position here is its index in the CAN threshold transfer.
        pub const FIELDS: &[FieldSpec] = &[
            $($(FieldSpec {
                path: concat!(stringify!($section), ".", stringify!($field)),
                default: $default,
                min: $min,
                max: $max,
                doc: $doc,
            },)+)+
        ];

        /// Number of tunables, the length of [`Thresholds::values`].
        pub const FIELD_COUNT: usize = FIELDS.len();

        /// The thresholds object of the DATCOS contract: one version number and
        /// its sections, exactly what `GET` returns and `PUT` takes. A section
        /// left out takes its defaults (a set written before the section
        /// existed still reads); a section given must be whole. Sets saved by
        /// an older version are read with [`Thresholds::over_defaults`], so a
        /// field added since takes its default.
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[cfg_attr(feature = "std", derive(schemars::JsonSchema))]
        #[serde(deny_unknown_fields)]
        pub struct Thresholds {
            /// Message format version, always 1.
            #[serde(default)]
            pub v: SchemaVersion,
            /// Monotonic version of this set; the robot reports it back as applied.
            pub version: u32,
            $(
                $(#[doc = $sdoc])+
                #[serde(default)]
                pub $section: $Section,
            )+
        }

        impl Default for Thresholds {
            fn default() -> Self {
                Self {
                    v: SchemaVersion,
                    version: 1,
                    $($section: $Section::default(),)+
                }
            }
        }

        impl Thresholds {
            /// All tunables in [`FIELDS`] order.
            pub fn values(&self) -> [f32; FIELD_COUNT] {
                [$($(self.$section.$field,)+)+]
            }

            /// Rebuilds a set from a version and values in [`FIELDS`] order,
            /// validated.
            pub fn from_values(version: u32, values: &[f32; FIELD_COUNT]) -> Result<Self, ThresholdError> {
                let mut next = values.iter().copied();
                let thresholds = Self {
                    v: SchemaVersion,
                    version,
                    $($section: $Section {
                        $($field: next.next().unwrap_or(f32::NAN),)+
                    },)+
                };
                thresholds.validate()?;
                Ok(thresholds)
            }
        }
    };
}

thresholds! {
    /// Dead-bands, dwell and reference gating of the four-state slip observer.
    observer: ObserverThresholds {
        /// Dead-band on dI/dt in A/s: inside it the current counts as steady.
        di_deadband_a_per_s = 12.0 in 0.0 ..= 100_000.0;
        /// Dead-band on dV/dt in m/s^2: inside it the speed counts as steady.
        dv_deadband_mps2 = 0.5 in 0.0 ..= 1000.0;
        /// Minimum time in ms a new observer state must persist before it is reported.
        min_dwell_ms = 5.0 in 0.0 ..= 1000.0;
        /// Reference rate in m/s^2 above which a reference change is fast (paper Table 1, 1a/2b/3a/4b).
        fast_ref_accel_mps2 = 2.5 in 0.0 ..= 1000.0;
        /// Tracking error in m/s above which an acceleration or deceleration still counts as fast.
        fast_error_mps = 0.2 in 0.0 ..= 10.0;
        /// Weight of slip evidence while the reference changes slowly (Table 1, 1b/2a/3b/4a).
        slow_gate_weight = 0.6 in 0.0 ..= 1.0;
        /// Weight of slip evidence while the reference holds still.
        steady_gate_weight = 0.35 in 0.0 ..= 1.0;
        /// dI/dt in A/s beyond the dead-band that counts as full slip evidence.
        di_scale_a_per_s = 60.0 in 0.001 ..= 100_000.0;
        /// dV/dt in m/s^2 beyond the dead-band that counts as full slip evidence.
        dv_scale_mps2 = 4.0 in 0.001 ..= 1000.0;
        /// Time constant in ms of the friction index's smoothing.
        index_tau_ms = 15.0 in 0.1 ..= 10_000.0;
    }

    /// When each event kind starts and ends (DESIGN.md section 2 kinds).
    events: EventThresholds {
        /// Friction index at or above which a slip starts.
        slip_index_on = 0.3 in 0.0 ..= 1.0;
        /// Friction index below which a slip may end.
        slip_index_off = 0.12 in 0.0 ..= 1.0;
        /// Time in ms the index must stay above `slip_index_on` to start a slip.
        slip_min_ms = 4.0 in 0.0 ..= 1000.0;
        /// Time in ms the index must stay below `slip_index_off` to end a slip.
        slip_end_ms = 30.0 in 0.0 ..= 5000.0;
        /// Disturbance force in N that a traction loss shows at its start: against the motion for a slip, along it for a braking slide.
        slip_force_drop_n = 25.0 in 0.0 ..= 10_000.0;
        /// Fall of the contact force in N/s that shows the grip fading past its peak (paper eq. 4: slip is a sudden drop of the friction force).
        slip_grip_fade_n_per_s = 100.0 in 0.0 ..= 1_000_000.0;
        /// Measured slip ratio magnitude at which a wheel with a ground-speed source slips (optimal-slip paper eq. 1).
        slip_ratio_on = 0.3 in 0.0 ..= 1.0;
        /// Wheel deceleration in m/s^2 beyond which a braking wheel must be sliding.
        braking_decel_mps2 = 12.0 in 0.0 ..= 1000.0;
        /// Longest line crossing in ms; a slip over a line while the reference changes slowly.
        line_max_ms = 120.0 in 0.0 ..= 5000.0;
        /// Current magnitude in A above which a slow wheel is blocked.
        blocking_current_a = 12.0 in 0.0 ..= 500.0;
        /// A wheel slower than this share of its reference is not following it.
        blocking_speed_ratio = 0.35 in 0.0 ..= 1.0;
        /// Disturbance force in N against the motion at steady speed that marks a load the wheel cannot answer (an obstacle held, the wheel spinning on it).
        blocking_force_n = 36.0 in 0.0 ..= 10_000.0;
        /// Time in ms both blocking conditions must hold before blocking starts.
        blocking_min_ms = 60.0 in 0.0 ..= 10_000.0;
        /// Time in ms after which blocking is persistent and goes to the robot level.
        blocking_global_ms = 500.0 in 0.0 ..= 60_000.0;
        /// Disturbance force in N along the motion at steady speed that marks a push (the speed loop brakes against it).
        pushed_force_n = 40.0 in 0.0 ..= 10_000.0;
        /// Time in ms both pushed conditions must hold.
        pushed_min_ms = 80.0 in 0.0 ..= 10_000.0;
        /// Contact friction coefficient below which an accelerating wheel has no ground contact.
        lifted_mu_max = 0.08 in 0.0 ..= 10.0;
        /// Wheel acceleration in m/s^2 that proves the wheel is driven while lifted.
        lifted_accel_mps2 = 1.5 in 0.0 ..= 1000.0;
        /// Time in ms the lifted conditions must hold.
        lifted_min_ms = 30.0 in 0.0 ..= 10_000.0;
        /// Contact friction coefficient that proves the wheel touches ground again.
        lifted_contact_mu = 0.2 in 0.0 ..= 10.0;
        /// Deceleration in m/s^2, not asked for by the reference, that marks an impact.
        impact_decel_mps2 = 12.0 in 0.0 ..= 10_000.0;
        /// Disturbance force in N against the motion, not asked for by the reference, that marks an impact (the wheel may slip instead of slowing).
        impact_force_n = 60.0 in 0.0 ..= 10_000.0;
        /// Time in ms after an impact in which the collision is told apart.
        collision_window_ms = 200.0 in 1.0 ..= 10_000.0;
        /// Speed in m/s below which a wheel after an impact stands at a fixed landmark.
        landmark_speed_mps = 0.12 in 0.0 ..= 10.0;
        /// Current magnitude in A that a wheel held at a landmark keeps.
        landmark_current_a = 6.0 in 0.0 ..= 500.0;
        /// Spread in N between the two wheels' opposite disturbance-force steps over the lateral window that marks a side hit (robot level).
        lateral_force_step_n = 90.0 in 0.0 ..= 10_000.0;
        /// Window in ms over which the lateral force step is measured.
        lateral_window_ms = 20.0 in 1.0 ..= 1000.0;
        /// Longest lateral collision in ms before it is ended.
        lateral_max_ms = 150.0 in 1.0 ..= 10_000.0;
        /// Change of reference in m/s across zero that counts as a motion reversal.
        reversal_min_delta_mps = 0.8 in 0.0 ..= 20.0;
        /// Speed error in m/s within which a reversed wheel has regained traction.
        reversal_tolerance_mps = 0.15 in 0.0 ..= 10.0;
        /// Least standard deviation in N of the disturbance force at constant reference that marks uneven ground, whatever the mass the wheel drives.
        uneven_force_std_n = 0.0 in 0.0 ..= 10_000.0;
        /// Standard deviation of the disturbance force at constant reference, per kg of the mass the wheel drives (m/s^2), that marks uneven ground: a bump's push grows with the load on the wheel, and so does the encoder's noise in the force.
        uneven_accel_std_mps2 = 0.5 in 0.0 ..= 1000.0;
        /// Time constant in ms of the uneven-ground variance.
        uneven_window_ms = 120.0 in 1.0 ..= 10_000.0;
        /// Minimum wheel speed in m/s below which uneven ground is not judged.
        uneven_min_speed_mps = 0.3 in 0.0 ..= 20.0;
    }

    /// Gains and limits of the per-wheel traction control and the adaptive
    /// acceleration limit.
    traction: TractionGains {
        /// Speed loop proportional gain in A per m/s.
        speed_kp_a_per_mps = 40.0 in 0.0 ..= 10_000.0;
        /// Speed loop integral gain in A per m.
        speed_ki_a_per_m = 400.0 in 0.0 ..= 100_000.0;
        /// Largest current command magnitude in A.
        current_limit_a = 25.0 in 0.0 ..= 500.0;
        /// Current limit in A while the wheel is blocked.
        blocking_current_limit_a = 9.0 in 0.0 ..= 500.0;
        /// Share of the slip-onset current kept while a slip lasts (torque reduction).
        slip_current_share = 0.85 in 0.0 ..= 1.0;
        /// Lowest rate in m/s^2 at which the reduced reference ramps back after a slip (the ramp otherwise follows the grip the slip revealed).
        recovery_ramp_mps2 = 3.0 in 0.01 ..= 1000.0;
        /// Time in ms the motor of a lifted wheel stays stopped before it probes again.
        lifted_stop_ms = 300.0 in 0.0 ..= 60_000.0;
        /// Lowest adaptive acceleration limit in m/s^2.
        accel_limit_min_mps2 = 2.0 in 0.01 ..= 1000.0;
        /// Highest adaptive acceleration limit in m/s^2.
        accel_limit_max_mps2 = 8.0 in 0.01 ..= 1000.0;
        /// Slip-event rate per minute that the adaptive limit aims for.
        target_slip_rate_per_min = 3.0 in 0.0 ..= 10_000.0;
        /// Time constant in s of the slip-event rate estimate.
        slip_rate_window_s = 20.0 in 0.1 ..= 3600.0;
        /// Relative change of the acceleration limit per second at full rate error.
        accel_adapt_gain_per_s = 0.2 in 0.0 ..= 100.0;
        /// Whether the node's own traction control (the datcos local control: ramp, reduction on slip, caps, lifted stop) acts (1) or only observes (0).
        enabled = 1.0 in 0.0 ..= 1.0;
        /// Whether the optimal-slip loop acts (1): low select of each wheel's command against its protective torque on the main computer, the other wheel scaled to keep the path, and the moving mass where the robot has one. It needs a ground speed (a free wheel); without one it only observes.
        optimal_slip_enabled = 0.0 in 0.0 ..= 1.0;
        /// Least slip ratio magnitude the protective torque lets a wheel reach, whatever the progressive estimate: eq. 19 draws its estimate toward the present slip (to 0 at rest). The lowest peak slip of the grounds a robot meets (line paint, about 0.08): no ground is past its peak below it.
        optimal_slip_floor = 0.08 in 0.0 ..= 0.9;
        /// Proportional gain of the moving mass in rad of arm angle per unit of left-right slip difference (paper Fig. 6).
        arm_kp_rad = 5.0 in 0.0 ..= 1000.0;
        /// Derivative gain of the moving mass in rad s per unit of slip difference.
        arm_kd_rad_s = 0.05 in 0.0 ..= 100.0;
    }

    /// The robot level, where the main computer sees both wheels: the
    /// chassis balance of forces and every reported event decided from it.
    robot: RobotThresholds {
        /// Time constant in ms of the external force and moment estimates.
        external_filter_ms = 12.0 in 0.1 ..= 1000.0;
        /// Time in s over which the effective mass learnt from calm accelerations is forgotten.
        mass_memory_s = 5.0 in 0.01 ..= 3600.0;
        /// Acceleration in m/s^2 from which a calm sample teaches the effective mass.
        mass_min_accel_mps2 = 1.0 in 0.0 ..= 100.0;
        /// Acceleration in m/s^2 up to which a calm sample teaches the effective mass: a harder one may have the wheels creeping on a field that grips little, which would teach a lighter robot.
        mass_max_accel_mps2 = 2.5 in 0.0 ..= 100.0;
        /// Time constant in ms of the filter on acceleration and force that the mass is learnt from.
        mass_filter_ms = 20.0 in 0.0 ..= 10_000.0;
        /// Time constant in ms over which the chassis model takes up a lasting external force (a push it drives against); faster changes are the wheels' own.
        model_external_ms = 300.0 in 1.0 ..= 100_000.0;
        /// Time constant in ms with which the wheels that roll with the chassis draw the chassis model to their speeds; a wheel running away faster is not followed.
        ground_track_ms = 30.0 in 0.0 ..= 100_000.0;
        /// Wheel acceleration in m/s^2 beyond what the chassis gets from the contact forces that makes a wheel suspect of losing traction.
        slip_divergence_mps2 = 1.5 in 0.0 ..= 1000.0;
        /// ... or this share of the chassis' acceleration, whichever is larger (the robot's mass and motors are known only so well).
        slip_divergence_share = 0.3 in 0.0 ..= 10.0;
        /// Share of the chassis' acceleration to which the chassis model knows it (the robot's mass, motors and wheels as configured are known to about this share): summed since a wheel became suspect, the most slip speed the model's own error can have built.
        slip_model_error_share = 0.1 in 0.0 ..= 10.0;
        /// Time constant in ms of that divergence's filter (the encoder's steps make the acceleration spiky).
        slip_divergence_filter_ms = 8.0 in 0.0 ..= 1000.0;
        /// Time in ms the divergence must hold to make a wheel suspect.
        slip_suspect_ms = 3.0 in 0.0 ..= 1000.0;
        /// Estimated slip ratio magnitude from which a traction loss may start, with the grip no longer growing.
        slip_ratio_min = 0.05 in 0.0 ..= 1.0;
        /// Friction coefficient a wheel must have asked for at the peak of its grip for a traction loss: a wheel that carries little does not break loose, and an apparent loss there is the model's error.
        slip_mu_min = 0.2 in 0.0 ..= 10.0;
        /// Friction coefficient a sliding wheel carries at the least (a friction curve at full slip, Burckhardt's c1 - c3: 0.1 or more on every field surface, line and tape): a loss starts only with it, and a lost wheel that carries less rolls, the chassis model having drifted from it.
        slip_slide_mu = 0.1 in 0.0 ..= 10.0;
        /// Time in ms a lost wheel must carry under `slip_slide_mu` to roll again, the chassis model put back on the wheels' speeds; not while a lift holds a wheel (a lifted wheel carries nothing either), and longer than the lift test mostly takes to tell one (71 ms median, 112 ms at p95 on the held-out split).
        slip_slide_release_ms = 100.0 in 0.0 ..= 5000.0;
        /// Speed in m/s by which a wheel must run ahead of or lag its ground for a traction loss (at a crawl a small slip speed makes a large ratio).
        slip_speed_min_mps = 0.06 in 0.0 ..= 10.0;
        /// Estimated slip ratio magnitude from which a traction loss starts whatever the grip does.
        slip_ratio_hard = 0.45 in 0.0 ..= 1.0;
        /// Slip ratio a wheel must have run past the highest friction it reached for it to be past the friction curve's peak.
        slip_past_peak = 0.04 in 0.0 ..= 1.0;
        /// Time constant in ms of the friction filter of that peak search.
        slip_mu_filter_ms = 5.0 in 0.0 ..= 1000.0;
        /// Time constant in ms over which the highest friction fades while the wheel rolls.
        slip_peak_memory_ms = 100.0 in 1.0 ..= 100_000.0;
        /// Estimated slip ratio magnitude below which a traction loss is over.
        slip_release_ratio = 0.04 in 0.0 ..= 1.0;
        /// Time in ms the slip must stay below the release ratio to end a loss.
        slip_release_ms = 25.0 in 0.0 ..= 5000.0;
        /// A wheel losing traction again within this many ms of regaining it goes on with the same loss (the losing and recovering cycles of one slip, paper 4.1).
        slip_merge_ms = 100.0 in 0.0 ..= 5000.0;
        /// Longest time in ms a loss lasts with the other wheel rolling to anchor the chassis model.
        slip_max_ms = 1500.0 in 1.0 ..= 60_000.0;
        /// Longest time in ms the chassis model carries on from the forces alone, both wheels suspect: the world may have changed its push since.
        slip_model_alone_ms = 400.0 in 1.0 ..= 60_000.0;
        /// Wheel or chassis speed in m/s below which no slip is judged.
        slip_min_speed_mps = 0.15 in 0.0 ..= 20.0;
        /// A loss at a friction under this share of the grip the wheels have shown is on changed ground.
        line_grip_share = 0.85 in 0.0 ..= 1.0;
        /// Grip in friction coefficient the wheels must have shown before a loss below it can be blamed on the ground.
        line_min_grip_mu = 0.35 in 0.0 ..= 10.0;
        /// Peak friction coefficient the wheels reach on the field, as the team knows it from a run on it (0: unknown, only the grip the wheels have shown counts): a loss well under it is on changed ground even when the wheels have carried little yet, as when braking onto a line after cruising. Set it only from a run on the field itself: on a field that grips less, slips are taken for lines.
        field_grip_mu = 0.0 in 0.0 ..= 10.0;
        /// Time in s over which the grip shown is forgotten.
        line_grip_memory_s = 10.0 in 0.1 ..= 3600.0;
        /// Time in ms within which both wheels lose traction on changed ground for a field line (tape or a patch lies under one wheel).
        line_pair_ms = 8.0 in 0.0 ..= 1000.0;
        /// External force along the axis, share of the robot's weight on its driven wheels, that marks a push.
        pushed_share = 0.18 in 0.0 ..= 10.0;
        /// Smallest external yaw moment in N m taken for a push from the side (its release is a share of it).
        pushed_moment_nm = 4.0 in 0.0 ..= 10_000.0;
        /// Time in ms a push must hold.
        pushed_min_ms = 60.0 in 0.0 ..= 10_000.0;
        /// Share of its threshold under which a push or a block is over.
        release_share = 0.5 in 0.0 ..= 1.0;
        /// Time in ms a push or a block must stay released to end.
        release_ms = 80.0 in 0.0 ..= 10_000.0;
        /// Force holding the robot back while it is commanded forward, share of its weight on its driven wheels, that marks blocking.
        blocking_share = 0.15 in 0.0 ..= 10.0;
        /// Time in ms the block must hold.
        blocking_min_ms = 40.0 in 0.0 ..= 10_000.0;
        /// Speed command in m/s from which the robot pushes into what holds it.
        blocking_min_ref_mps = 0.1 in 0.0 ..= 20.0;
        /// Rise of the holding force within the impact window, share of the robot's weight on its driven wheels, that marks a contact, not a push.
        impact_share = 0.3 in 0.0 ..= 100.0;
        /// Window in ms of that rise.
        impact_rise_ms = 15.0 in 1.0 ..= 1000.0;
        /// Robot speed in m/s before a contact from which it is a collision.
        collision_min_speed_mps = 0.25 in 0.0 ..= 20.0;
        /// Time in ms after an impact in which a landmark is told from a robot that gives way.
        collision_window_ms = 220.0 in 1.0 ..= 10_000.0;
        /// Share of their speed before an impact under which the wheels come down with a chassis the obstacle stopped (a landmark); a robot that gives way takes only part of the momentum.
        give_way_share = 0.17 in 0.0 ..= 1.0;
        /// Smallest external yaw moment in N m ever taken for a side hit (below it the estimate is noise).
        lateral_moment_nm = 2.0 in 0.0 ..= 10_000.0;
        /// Time in ms within which a side hit's moment builds from quiet (a slower one is a push).
        lateral_rise_ms = 30.0 in 1.0 ..= 60.0;
        /// Longest side hit in ms.
        lateral_max_ms = 300.0 in 1.0 ..= 10_000.0;
        /// Command and motion in m/s under which a wheel has no direction, for reversals.
        reversal_min_speed_mps = 0.05 in 0.0 ..= 20.0;
        /// Contact force in N along the new direction that ends a reversal.
        reversal_force_n = 5.0 in 0.0 ..= 10_000.0;
        /// Time in ms the wheel must grip the new way to end a reversal.
        reversal_settle_ms = 20.0 in 0.0 ..= 10_000.0;
        // Load: pushes, blocking and collisions (load.rs).
        /// Share of an axial push the wheels' own force must brake against (the speed loop answers a push; a force it does not answer is the balance's error).
        push_resist_share = 0.75 in 0.0 ..= 10.0;
        /// Share of an axial external force's rise by which the wheels' own force moving with it (falling as it rises) marks the chassis catching up with wheels that crept ahead of it, not a push.
        push_fade_share = 0.1 in 0.0 ..= 10.0;
        /// Share of their speed before an impact from which the wheels kept it through the impact: they broke loose from a chassis the obstacle stopped (a robot that gives way takes at least this much of the momentum).
        loose_share = 0.86 in 0.0 ..= 10.0;
        /// Speed in m/s towards an obstacle from which the robot can meet it.
        contact_min_speed_mps = 0.05 in 0.0 ..= 20.0;
        /// Largest difference in m/s between command and speed at which an impact is judged (the robot drives at the speed it is asked).
        impact_follow_mps = 0.3 in 0.0 ..= 20.0;
        /// Share of the other wheel's half of the external force each wheel's half must reach, the same way, for a force along the axis (an impact on the bumper, a push; a side hit or a lifted wheel moves one half).
        axial_symmetry = 0.4 in 0.0 ..= 1.0;
        /// Time in ms both wheels must have rolled for a push to start (a wheel settling on its ground after a traction loss moves the balance).
        push_settle_ms = 150.0 in 0.0 ..= 10_000.0;
        /// Jump of the external force within the impact window, either way, share of the robot's weight on its driven wheels, after which the wheels are watched for a chassis an obstacle stopped.
        jolt_share = 0.15 in 0.0 ..= 100.0;
        /// Share of its speed before an impact the command must still ask for while the wheels come down, for a landmark (a robot told to stop stops its wheels).
        impact_asked_share = 0.5 in 0.0 ..= 10.0;
        /// Acceleration in m/s^2 along an external force that the command did not ask for, from which the robot gives way to a push its speed loop has not answered yet.
        push_yield_mps2 = 0.8 in 0.0 ..= 1000.0;
        /// Deceleration in m/s^2 the command did not ask for with which an obstacle the robot meets slows its wheels.
        impact_decel_mps2 = 0.5 in 0.0 ..= 1000.0;
        /// Longest time in ms after an impact in which wheels still coming down may find a chassis the obstacle stopped (a landmark).
        collision_stop_ms = 280.0 in 1.0 ..= 10_000.0;
        /// Time in ms within which wheels that came lower after an impact are still coming down (traction control lowers them in steps).
        falling_ms = 70.0 in 0.0 ..= 10_000.0;
        // Side hits and pushes from the side (events/robot/lateral.rs).
        /// Time constant in ms of the moment and force a side hit is judged on.
        lateral_filter_ms = 6.0 in 0.1 ..= 1000.0;
        /// Moment of a side hit as a share of the static wheel load times the track width: it asks each wheel for 0.2 of its grip at a friction of 0.6.
        lateral_share = 0.12 in 0.0 ..= 10.0;
        /// Share of the side hit moment from which the onset of a hit is judged.
        lateral_onset_share = 0.5 in 0.0 ..= 1.0;
        /// A hit's moment exceeds this multiple of what the axial external force could turn through a contact inside the track (half the track width times it): a force across the robot, not along it.
        lateral_track_ratio = 1.4 in 0.0 ..= 100.0;
        /// Share of the side hit moment under which the moment stays, with both wheels rolling, before a rise.
        lateral_quiet_share = 0.3 in 0.0 ..= 1.0;
        /// Time in ms of that quiet, ending the rise time before the onset.
        lateral_quiet_ms = 20.0 in 1.0 ..= 60.0;
        /// Time in ms the onset conditions must hold.
        lateral_hold_ms = 3.0 in 0.0 ..= 1000.0;
        /// Time in ms after the onset over which a side hit's moment must last before it is reported.
        lateral_confirm_ms = 60.0 in 1.0 ..= 1000.0;
        /// Share of the side hit moment that the moment keeps, the same way, through the confirmation once built (while it builds, the onset share).
        lateral_keep_share = 0.7 in 0.0 ..= 1.0;
        /// Share of its largest value in the confirmation that the moment has reached one rise time after the onset (a push keeps building).
        lateral_built_share = 0.8 in 0.0 ..= 1.0;
        /// Time constant in ms of the moment and force a push from the side is judged on.
        side_push_filter_ms = 12.0 in 0.1 ..= 1000.0;
        /// Time in ms a moment across the robot must hold, with both wheels rolling, to be a push from the side.
        side_push_hold_ms = 100.0 in 0.0 ..= 10_000.0;
        /// Time in ms after a side hit during which no push from the side is taken (the wheels still slide).
        side_push_after_hit_ms = 300.0 in 0.0 ..= 10_000.0;
        // Lifted wheels.
        /// Time constant in ms of the contact force the lift test reads (the disturbance observer's own lag is a few ms).
        lifted_force_filter_ms = 3.0 in 0.0 ..= 1000.0;
        /// Time constant in ms of the accelerations and of the other wheel's force the lift test reads (the encoder's steps make the acceleration spiky).
        lifted_window_ms = 20.0 in 1.0 ..= 10_000.0;
        /// Wheel speed in m/s under which a wheel's motion tells nothing of its load.
        lifted_min_speed_mps = 0.1 in 0.0 ..= 20.0;
        /// Share of its static load under which a wheel's contact force is no more than a lifted wheel could carry (under a twentieth of its load, times its grip).
        lifted_force_share = 0.08 in 0.0 ..= 1.0;
        /// Share of its static load that a grounded wheel would need for the chassis' accelerations before a wheel carrying far less is driven freely.
        lifted_needed_share = 0.15 in 0.0 ..= 10.0;
        /// Share of what a grounded wheel would carry (its part of the motion, or what the other wheel takes from outside) under which a wheel carries nothing of it.
        lifted_carried_share = 0.15 in 0.0 ..= 1.0;
        /// Share of its static load that the other wheel must take from outside (beyond its part of the motion) for a wheel carrying nothing of it to be lifted.
        lifted_alone_share = 0.35 in 0.0 ..= 10.0;
        /// Time constant in ms of the settled load difference between the wheels: a load the other wheel took over faster is new.
        lifted_onset_ms = 150.0 in 1.0 ..= 100_000.0;
        /// Share of the load difference that must be new for the other wheel to have just taken it over.
        lifted_onset_share = 0.5 in 0.0 ..= 1.0;
        /// Time in ms after a wheel's lift within which its landing slide moves the balance: the other wheel's force is no load from outside, and no jolt an impact.
        lifted_landing_ms = 300.0 in 0.0 ..= 60_000.0;
        /// Time in ms the lift evidence must build up to start a lift (an impact's nose-dive unloads the wheels for tens of ms).
        lifted_min_ms = 60.0 in 0.0 ..= 10_000.0;
        /// How many ms of evidence one ms without it takes back.
        lifted_forget_rate = 2.0 in 0.0 ..= 1000.0;
        /// Share of its static load that a wheel's contact force must reach to touch the ground again.
        lifted_contact_share = 0.12 in 0.0 ..= 10.0;
        /// Time in ms the contact must last to end a lift.
        lifted_contact_ms = 10.0 in 0.0 ..= 10_000.0;
    }

    /// What the node and the agent send, and how often.
    reporting: ReportingRates {
        /// Decimated wheel state published per wheel, in Hz.
        state_rate_hz = 50.0 in 0.1 ..= 1000.0;
        /// Robot health summary rate in Hz.
        health_rate_hz = 1.0 in 0.01 ..= 100.0;
        /// Wheel state CAN frames per node per second.
        can_state_rate_hz = 200.0 in 1.0 ..= 1000.0;
        /// Raw samples kept before an event in a snapshot, in ms.
        snapshot_pre_ms = 250.0 in 0.0 ..= 2000.0;
        /// Raw samples kept after an event in a snapshot, in ms.
        snapshot_post_ms = 250.0 in 0.0 ..= 2000.0;
        /// Events below this severity are counted but not reported.
        min_event_severity = 0.0 in 0.0 ..= 1.0;
        /// Largest snapshots sent per minute per robot; more are counted but dropped.
        snapshots_per_min = 30.0 in 0.0 ..= 6000.0;
    }

    /// The detectors' finer levels, times and hold-offs: the per-wheel
    /// observer and event bank (the node's) and the robot level's chassis
    /// model.
    detectors: DetectorDetail {
        // Observer reference gating (observer.rs).
        /// Time in s ahead that the reference's drift counts toward what the wheel must do.
        ref_lookahead_s = 0.1 in 0.0 ..= 10.0;
        /// Share of `observer.fast_error_mps` within which a wheel follows a constant reference.
        constant_band_share = 0.25 in 0.0 ..= 1.0;
        // Traction losses (events/traction_loss.rs).
        /// Wheel speed in m/s under which a measured slip ratio is not trusted (a few mm/s of sensor noise make a large ratio at a crawl).
        measured_slip_min_speed_mps = 0.3 in 0.0 ..= 20.0;
        /// Deceleration in m/s^2 that a sliding wheel has at least.
        slide_min_decel_mps2 = 1.0 in 0.0 ..= 1000.0;
        /// Acceleration in m/s^2 that a wheel spinning up has at least.
        spin_min_accel_mps2 = 1.5 in 0.0 ..= 1000.0;
        /// Contact force in N a wheel must have carried in a direction before a loss below it can be blamed on the ground.
        line_min_grip_n = 30.0 in 0.0 ..= 10_000.0;
        /// Share of the grip a wheel has carried under which a loss is the ground's (a line).
        line_grip_share = 0.75 in 0.0 ..= 1.0;
        /// Time in s over which the grip a wheel has carried is forgotten.
        grip_memory_s = 5.0 in 0.01 ..= 3600.0;
        /// Time constant in s of the recent force peak a loss is judged by (the force falls past the peak before the loss is confirmed).
        recent_peak_s = 0.03 in 0.0001 ..= 10.0;
        // Loads (events/load.rs).
        /// Reference in m/s under which a wheel is asked for no motion worth judging (blocking, pushes, reversals).
        min_ref_mps = 0.1 in 0.0 ..= 20.0;
        /// Time in ms a released block or push must stay released.
        load_release_ms = 50.0 in 0.0 ..= 10_000.0;
        /// Speed error in m/s within which a wheel follows its reference: a steady force then is a load or a push.
        tracking_mps = 0.25 in 0.0 ..= 20.0;
        /// Acceleration in m/s^2 above which a wheel is still gaining speed, not blocked.
        blocked_max_accel_mps2 = 1.5 in 0.0 ..= 1000.0;
        // Collisions (events/collision.rs) and the bank's hold-offs (events/mod.rs).
        /// Wheel speed in m/s under which a resisting force is not an impact.
        impact_min_speed_mps = 0.3 in 0.0 ..= 20.0;
        /// Share of its speed at impact that a wheel keeps through it when it broke loose from a body that stopped dead.
        loose_dip_share = 0.5 in 0.0 ..= 1.0;
        /// Multiple of `events.landmark_speed_mps` above which a wheel that a robot gave way to runs again.
        robot_recovery_factor = 1.5 in 0.0 ..= 100.0;
        /// Share of its reference from which a wheel runs at it (spinning on a held obstacle, or no longer slowed by a robot).
        at_reference_share = 0.9 in 0.0 ..= 1.0;
        /// Time in ms a collision's end condition must hold.
        collision_release_ms = 50.0 in 0.0 ..= 10_000.0;
        /// Time in ms after a traction loss or a reversal before an impact may be seen (a wheel regaining grip decelerates too).
        impact_holdoff_ms = 150.0 in 0.0 ..= 10_000.0;
        /// Time in ms after a collision in which a new impact is its rebound.
        collision_repeat_ms = 500.0 in 0.0 ..= 60_000.0;
        /// Time in ms after a reversal before a steady load counts as blocking, or a loss at little friction as changed ground (the body still catches up with the wheel).
        reversal_spin_holdoff_ms = 300.0 in 0.0 ..= 60_000.0;
        // Reversals (events/reversal.rs) and contact (events/contact.rs).
        /// Time in ms a reversed wheel must follow its new reference.
        reversal_settle_ms = 20.0 in 0.0 ..= 10_000.0;
        /// Recovery time in ms of a reversal that counts as severity 1.
        reversal_worst_ms = 1000.0 in 1.0 ..= 60_000.0;
        /// Time in ms regained contact must last to end a lift.
        lift_contact_ms = 10.0 in 0.0 ..= 10_000.0;
        /// Time in ms the reference must have held before the ground is judged (the force settling after a speed change is not unevenness).
        uneven_settle_ms = 250.0 in 0.0 ..= 60_000.0;
        /// Time in ms the force spread must exceed its threshold for uneven ground.
        uneven_hold_ms = 100.0 in 0.0 ..= 60_000.0;
        /// Time constant in ms of the settled force that the spread is measured from: slower changes (the speed loop hunting on the encoder's steps) are not the ground's bumps.
        uneven_mean_ms = 30.0 in 1.0 ..= 10_000.0;
        /// Share of its threshold under which the force spread is calm again.
        uneven_release_share = 0.8 in 0.0 ..= 1.0;
        /// Time in ms calm ground must last to end unevenness.
        uneven_release_ms = 100.0 in 0.0 ..= 60_000.0;
        // The robot level's chassis model (events/robot/).
        /// Smallest effective mass learnt, share of the configured mass.
        mass_scale_min = 0.7 in 0.01 ..= 10.0;
        /// Largest effective mass learnt, share of the configured mass.
        mass_scale_max = 1.4 in 0.01 ..= 10.0;
        /// Variance of the learnt mass share at the start and at most (how fast calm accelerations move it).
        mass_covariance = 0.0001 in 0.0 ..= 1.0;
        /// Rise in friction coefficient that counts as a new grip peak (the filtered friction's noise).
        peak_margin_mu = 0.005 in 0.0 ..= 1.0;
    }
}

/// Lays `overrides` over `base`, object by object.
#[cfg(feature = "std")]
fn merge(base: &mut serde_json::Value, overrides: serde_json::Value) {
    match (base, overrides) {
        (serde_json::Value::Object(base), serde_json::Value::Object(overrides)) => {
            for (key, value) in overrides {
                match base.get_mut(&key) {
                    Some(slot) => merge(slot, value),
                    None => {
                        base.insert(key, value);
                    }
                }
            }
        }
        (slot, value) => *slot = value,
    }
}

impl Thresholds {
    /// Checks every field's range and the cross-field rules.
    pub fn validate(&self) -> Result<(), ThresholdError> {
        let values = self.values();
        for (spec, value) in FIELDS.iter().zip(values) {
            spec.check(value)?;
        }
        let value = |path| Self::field(path).map(|(i, _)| values[i]);
        for rule in ORDER_RULES {
            if let (Some(low), Some(high)) = (value(rule.low), value(rule.high))
                && low > high
            {
                return Err(ThresholdError::Order {
                    field: rule.low,
                    reason: rule.reason,
                });
            }
        }
        Ok(())
    }

    /// The spec of a field by its dotted path.
    pub fn field(path: &str) -> Option<(usize, &'static FieldSpec)> {
        FIELDS
            .iter()
            .enumerate()
            .find(|(_, spec)| spec.path == path)
    }
}

/// Thresholds read from JSON (the contract's object, a partial set, a set
/// an earlier release saved).
#[cfg(feature = "std")]
impl Thresholds {
    /// Parses and validates a JSON thresholds object. Unknown, missing or
    /// mistyped fields are reported by their JSON path.
    pub fn from_json(json: &str) -> Result<Self, ThresholdError> {
        let thresholds: Self = decode(json.as_bytes()).map_err(|err| ThresholdError::Json {
            field: err.field,
            reason: err.reason,
        })?;
        thresholds.validate()?;
        Ok(thresholds)
    }

    /// These thresholds with the fields a JSON object names replaced (a
    /// partial set: `{"robot": {"field_grip_mu": 0.7}}`), validated.
    pub fn with_overrides(&self, json: &str) -> Result<Self, ThresholdError> {
        let overrides: serde_json::Value =
            decode(json.as_bytes()).map_err(|err| ThresholdError::Json {
                field: err.field,
                reason: err.reason,
            })?;
        let mut value = serde_json::to_value(self).map_err(|e| ThresholdError::Json {
            field: String::new(),
            reason: e.to_string(),
        })?;
        merge(&mut value, overrides);
        Self::from_json(&value.to_string())
    }

    /// A set saved or recorded by an earlier release, read over the
    /// defaults: a field added since takes its default, every saved value
    /// is kept and checked.
    pub fn over_defaults(json: &str) -> Result<Self, ThresholdError> {
        Self::default().with_overrides(json)
    }

    /// Deserializes a saved set as [`Thresholds::over_defaults`] reads it,
    /// for a field of a recorded message (`#[serde(deserialize_with)]`).
    pub fn deserialize_over_defaults<'de, D>(deserializer: D) -> Result<Self, D::Error>
    where
        D: serde::Deserializer<'de>,
    {
        let value = serde_json::Value::deserialize(deserializer)?;
        Self::over_defaults(&value.to_string()).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_json() -> serde_json::Value {
        serde_json::to_value(Thresholds::default()).expect("serialises")
    }

    #[test]
    fn defaults_validate_and_round_trip_through_json() {
        let defaults = Thresholds::default();
        defaults.validate().expect("defaults are valid");
        let json = serde_json::to_string(&defaults).expect("serialises");
        assert_eq!(Thresholds::from_json(&json), Ok(defaults));
        assert_eq!(default_json()["v"], 1);
        assert_eq!(default_json()["events"]["blocking_current_a"], 12.0);
    }

    #[test]
    fn overrides_replace_only_the_fields_they_name_and_are_checked() {
        let defaults = Thresholds::default();
        let set = defaults
            .with_overrides(r#"{"robot": {"field_grip_mu": 0.7}}"#)
            .expect("a partial set");
        assert_eq!(set.robot.field_grip_mu, 0.7);
        let mut expected = defaults;
        expected.robot.field_grip_mu = 0.7;
        assert_eq!(set, expected, "nothing else moved");
        let err = defaults
            .with_overrides(r#"{"robot": {"field_grip_mu": -1}}"#)
            .expect_err("out of range");
        assert_eq!(err.field(), "robot.field_grip_mu");
        let err = defaults
            .with_overrides(r#"{"robot": {"field_grip": 0.7}}"#)
            .expect_err("no such field");
        assert!(err.to_string().contains("field_grip"), "{err:?}");
        assert!(defaults.with_overrides("{robot").is_err(), "not JSON");
    }

    #[test]
    fn a_set_written_before_the_newer_sections_still_reads() {
        let mut json = default_json();
        json["version"] = 7.into();
        json["events"]["blocking_current_a"] = 10.0.into();
        for section in ["robot", "detectors"] {
            json.as_object_mut().expect("an object").remove(section);
        }
        let read = Thresholds::from_json(&json.to_string()).expect("reads");
        assert_eq!(read.version, 7);
        assert_eq!(read.events.blocking_current_a, 10.0);
        assert_eq!(read.robot, RobotThresholds::default());
        assert_eq!(read.detectors, DetectorDetail::default());
    }

    #[test]
    fn every_default_lies_in_its_own_range() {
        for spec in FIELDS {
            assert!(
                spec.min <= spec.default && spec.default <= spec.max,
                "{}",
                spec.path
            );
        }
        assert_eq!(Thresholds::default().values().len(), FIELD_COUNT);
    }

    #[test]
    fn values_round_trip_through_the_flat_index() {
        let mut thresholds = Thresholds {
            version: 42,
            ..Thresholds::default()
        };
        thresholds.events.pushed_min_ms = 99.0;
        let rebuilt = Thresholds::from_values(42, &thresholds.values()).expect("valid");
        assert_eq!(rebuilt, thresholds);
        let (index, spec) = Thresholds::field("events.pushed_min_ms").expect("exists");
        assert_eq!(thresholds.values()[index], 99.0);
        assert_eq!(spec.path, "events.pushed_min_ms");
    }

    #[test]
    fn unknown_fields_are_named() {
        let mut json = default_json();
        json["events"]["slip_treshold"] = 0.5.into();
        let err = Thresholds::from_json(&json.to_string()).expect_err("unknown field");
        assert_eq!(err.field(), "events.slip_treshold");
        assert!(err.to_string().contains("unknown field"), "{err}");

        let mut json = default_json();
        json["colour"] = "red".into();
        assert_eq!(
            Thresholds::from_json(&json.to_string())
                .expect_err("unknown")
                .field()
                .to_owned(),
            "colour"
        );
    }

    #[test]
    fn missing_and_mistyped_fields_are_named() {
        let mut json = default_json();
        json["traction"]
            .as_object_mut()
            .expect("object")
            .remove("speed_kp_a_per_mps");
        let err = Thresholds::from_json(&json.to_string()).expect_err("missing");
        assert_eq!(err.field(), "traction.speed_kp_a_per_mps");

        let mut json = default_json();
        json["observer"]["min_dwell_ms"] = "five".into();
        let err = Thresholds::from_json(&json.to_string()).expect_err("mistyped");
        assert_eq!(err.field(), "observer.min_dwell_ms");
    }

    #[test]
    fn out_of_range_and_negative_values_are_named() {
        let mut json = default_json();
        json["events"]["blocking_current_a"] = (-1.0).into();
        let err = Thresholds::from_json(&json.to_string()).expect_err("negative");
        assert_eq!(err.field(), "events.blocking_current_a");
        assert!(err.to_string().contains("out of range"), "{err}");

        let mut json = default_json();
        json["observer"]["slow_gate_weight"] = 1.5.into();
        assert_eq!(
            Thresholds::from_json(&json.to_string())
                .expect_err("range")
                .field()
                .to_owned(),
            "observer.slow_gate_weight"
        );
    }

    #[test]
    fn non_finite_values_are_rejected() {
        // JSON has no NaN; a set built in code (or from CAN) must still be refused.
        let mut thresholds = Thresholds::default();
        thresholds.observer.dv_deadband_mps2 = f32::NAN;
        assert_eq!(
            thresholds.validate().expect_err("nan").field().to_owned(),
            "observer.dv_deadband_mps2"
        );
        thresholds.observer.dv_deadband_mps2 = f32::INFINITY;
        assert_eq!(
            thresholds.validate().expect_err("inf").field().to_owned(),
            "observer.dv_deadband_mps2"
        );
        // A number too large for f32 arrives as infinity.
        let mut json = default_json();
        json["reporting"]["state_rate_hz"] = serde_json::Value::from(1e300);
        let err = Thresholds::from_json(&json.to_string()).expect_err("overflow");
        assert_eq!(err.field(), "reporting.state_rate_hz");
        assert!(Thresholds::from_json("{\"version\": NaN}").is_err());
    }

    #[test]
    fn cross_field_rules_hold() {
        let mut thresholds = Thresholds::default();
        thresholds.events.slip_index_off = 0.9;
        assert_eq!(
            thresholds.validate().expect_err("order").field().to_owned(),
            "events.slip_index_off"
        );
        let mut thresholds = Thresholds::default();
        thresholds.traction.accel_limit_min_mps2 = 20.0;
        thresholds.traction.accel_limit_max_mps2 = 10.0;
        assert_eq!(
            thresholds.validate().expect_err("order").field().to_owned(),
            "traction.accel_limit_min_mps2"
        );
    }

    #[test]
    fn wrong_message_version_is_refused() {
        let mut json = default_json();
        json["v"] = 2.into();
        let err = Thresholds::from_json(&json.to_string()).expect_err("v2");
        assert_eq!(err.field(), "v");
    }

    #[test]
    fn trailing_garbage_is_refused() {
        let json = format!("{} x", default_json());
        assert!(Thresholds::from_json(&json).is_err());
    }
}
