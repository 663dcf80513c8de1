//! Forces from the side, read from the external yaw moment of the chassis
//! balance ([`super::chassis`]): a **side hit** builds its moment from quiet
//! within a few tens of ms and holds it (paper 4.6); a moment across the
//! robot that builds more slowly and lasts is a **push** from the side.
//!
//! A force across the robot turns it without pushing it along: its moment
//! exceeds what any axial force could turn through a contact inside the
//! track, `b/2 |E|`. A wheel's own traction loss, a lift or a landing sits
//! on one wheel's line and turns exactly that much, a collision ahead less,
//! so the onset is judged on that ratio while both wheels still roll. The
//! roll of a hit soon unloads the wheel on the hit side; it slips and its
//! speed no longer shows the turn, so the moment is then carried on by the
//! wheel that still rolls alone: its balance with the forces of both, the
//! axial force taken as the other wheel's own doing.

use super::super::episode::Episode;
use super::super::{Action, EventKind, Level, Phase, WheelEvent};
use super::ExternalFilter;
use crate::config::RobotConfig;
#[cfg(not(feature = "std"))]
use crate::math::FloatMath32 as _;
use crate::thresholds::RobotThresholds;

/// Samples of moment, force and trust kept for the rise.
const HISTORY: usize = 128;

/// What the side detectors read in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralSignals {
    /// Sample period, s.
    pub dt_s: f32,
    /// External force along the robot's axis, unfiltered, N.
    pub external_force_n: f32,
    /// External yaw moment, unfiltered, N m.
    pub external_moment_nm: f32,
    /// Which wheels (left, right) roll with the chassis: neither losing
    /// traction nor lifted.
    pub trusted: [bool; 2],
    /// Whether the bumper meets an obstacle (contact or collision).
    pub contact: bool,
}

/// One sample of the rise history.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Past {
    moment_abs_nm: f32,
    force_n: f32,
    both_trusted: bool,
}

/// A hit under judgement: its moment must last and have been built fast.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Confirm {
    elapsed_ms: f32,
    sign: f32,
    /// External force before the rise, N: what the wheels did not cause.
    base_force_n: f32,
    max_nm: f32,
    /// Moment (signed the hit's way) when the rise window had passed.
    built_nm: Option<f32>,
}

/// Side hits and pushes from the side.
#[derive(Debug, Clone)]
pub struct LateralDetector {
    /// The force and moment a side hit is judged on.
    hit_external: ExternalFilter,
    /// The force and moment a push from the side is judged on.
    push_external: ExternalFilter,
    history: [Past; HISTORY],
    next: usize,
    filled: usize,
    onset_ms: f32,
    /// The rise has been judged: nothing starts before the moment is quiet.
    judged: bool,
    confirm: Option<Confirm>,
    /// The reported hit's sign and base force.
    hit: Option<(f32, f32)>,
    episode: Episode,
    since_hit_ms: f32,
    push_ms: f32,
}

impl Default for LateralDetector {
    fn default() -> Self {
        Self {
            hit_external: ExternalFilter::default(),
            push_external: ExternalFilter::default(),
            history: [Past::default(); HISTORY],
            next: 0,
            filled: 0,
            onset_ms: 0.0,
            judged: false,
            confirm: None,
            hit: None,
            episode: Episode::default(),
            since_hit_ms: f32::INFINITY,
            push_ms: 0.0,
        }
    }
}

/// Samples in `ms` at `dt_ms`, at least one.
fn samples(ms: f32, dt_ms: f32) -> usize {
    let n = (ms / dt_ms.max(f32::EPSILON)).round();
    if n.is_finite() && n >= 1.0 {
        // Bounded by the history below; the cast cannot wrap.
        (n.min(HISTORY as f32)) as usize
    } else {
        1
    }
}

impl LateralDetector {
    /// Whether a side hit is under way (reported).
    pub fn is_active(&self) -> bool {
        self.episode.is_active()
    }

    /// Whether a moment across the robot has turned it slowly and lastingly:
    /// a push from the side, not a hit.
    pub fn side_push(&self, rt: &RobotThresholds) -> bool {
        self.push_ms >= rt.side_push_hold_ms
    }

    /// The past sample `back` samples ago.
    fn past(&self, back: usize) -> Past {
        self.history[(self.next + HISTORY - back % HISTORY) % HISTORY]
    }

    /// The moment the rolling wheels show: both while both roll; one alone
    /// carries it on with the axial force since `base_force_n` taken as the
    /// other's own doing.
    fn carried_nm(&self, trusted: [bool; 2], base_force_n: f32, per_force_m: f32) -> f32 {
        let (force_n, moment_nm) = self.hit_external.value();
        let other = per_force_m * (force_n - base_force_n);
        match trusted {
            [true, false] => moment_nm - other,
            [false, true] => moment_nm + other,
            _ => moment_nm,
        }
    }

    /// A rise under confirmation: it must keep a hit's moment and have built
    /// it within the rise time (a push keeps building).
    fn confirm_step(
        &mut self,
        mut c: Confirm,
        s: &LateralSignals,
        (hit_nm, per_force_m): (f32, f32),
        dt_ms: f32,
        rt: &RobotThresholds,
    ) -> Option<WheelEvent> {
        c.elapsed_ms += dt_ms;
        let carried = c.sign * self.carried_nm(s.trusted, c.base_force_n, per_force_m);
        c.max_nm = c.max_nm.max(carried);
        if c.built_nm.is_none() && c.elapsed_ms >= rt.lateral_rise_ms {
            c.built_nm = Some(carried);
        }
        // While it builds it may not fall back under the onset; built,
        // it must keep most of a hit's moment.
        let keep_share = if c.elapsed_ms < rt.lateral_rise_ms {
            rt.lateral_onset_share
        } else {
            rt.lateral_keep_share
        };
        if s.contact || carried < keep_share * hit_nm {
            self.failed();
            None
        } else if c.elapsed_ms >= rt.lateral_confirm_ms {
            let built = c
                .built_nm
                .is_some_and(|b| b >= rt.lateral_built_share * c.max_nm);
            if built && c.max_nm >= hit_nm {
                self.hit = Some((c.sign, c.base_force_n));
                let severity = c.max_nm / (4.0 * hit_nm);
                self.episode
                    .update(true, false, severity, 0.0, 0.0, dt_ms)
                    .map(|phase| self.event(phase, severity))
            } else {
                self.failed();
                None
            }
        } else {
            self.confirm = Some(c);
            None
        }
    }

    /// Advances one sample of the robot `config` describes.
    pub fn step(
        &mut self,
        s: &LateralSignals,
        config: &RobotConfig,
        rt: &RobotThresholds,
    ) -> Option<WheelEvent> {
        let dt_ms = s.dt_s * 1000.0;
        let half_track_m = 0.5 * config.track_width_m;
        // A wheel's own axial anomaly turns the chassis by this much per N
        // as its speed shows it (the other wheel's balance cancels it).
        let per_force_m =
            config.yaw_inertia_kg_m2 / (config.mass_kg * half_track_m).max(f32::EPSILON);
        let hit_nm = (rt.lateral_share * config.static_wheel_load_n() * config.track_width_m)
            .max(rt.lateral_moment_nm)
            .max(f32::EPSILON);
        let (force, moment) = self.hit_external.step(
            s.external_force_n,
            s.external_moment_nm,
            rt.lateral_filter_ms,
            dt_ms,
        );
        let both = s.trusted[0] && s.trusted[1];

        // Quiet and rolling before the rise window, and the force then.
        let rise_n = samples(rt.lateral_rise_ms, dt_ms).min(HISTORY / 2);
        let quiet_n = samples(rt.lateral_quiet_ms, dt_ms).min(HISTORY / 2 - 1);
        let quiet_nm = rt.lateral_quiet_share * hit_nm;
        let settled = self.filled >= rise_n + quiet_n
            && (rise_n..rise_n + quiet_n).all(|back| {
                let p = self.past(back);
                p.both_trusted && p.moment_abs_nm <= quiet_nm
            });
        let base_force_n = if self.filled >= rise_n {
            self.past(rise_n).force_n
        } else {
            force
        };
        self.history[self.next] = Past {
            moment_abs_nm: moment.abs(),
            force_n: force,
            both_trusted: both,
        };
        self.next = (self.next + 1) % HISTORY;
        self.filled = (self.filled + 1).min(HISTORY);

        if moment.abs() < quiet_nm {
            self.judged = false;
        }
        self.since_hit_ms += dt_ms;
        let across = moment.abs() >= rt.lateral_track_ratio * half_track_m * force.abs();

        let event = if self.episode.is_active() {
            self.hit_step(s, hit_nm, per_force_m, dt_ms, rt)
        } else if let Some(c) = self.confirm.take() {
            self.confirm_step(c, s, (hit_nm, per_force_m), dt_ms, rt)
        } else {
            let onset = !self.judged
                && settled
                && !s.contact
                && across
                && moment.abs() >= rt.lateral_onset_share * hit_nm;
            self.onset_ms = if onset { self.onset_ms + dt_ms } else { 0.0 };
            if self.onset_ms >= rt.lateral_hold_ms.max(dt_ms) {
                self.onset_ms = 0.0;
                self.confirm = Some(Confirm {
                    elapsed_ms: 0.0,
                    sign: moment.signum(),
                    base_force_n,
                    max_nm: moment.abs(),
                    built_nm: None,
                });
            }
            None
        };

        self.push_step(s, hit_nm, half_track_m, dt_ms, rt);
        event
    }

    /// The rise was no hit: the next may start once the moment is quiet.
    fn failed(&mut self) {
        self.onset_ms = 0.0;
        self.judged = true;
    }

    /// Follows a reported hit to its end.
    fn hit_step(
        &mut self,
        s: &LateralSignals,
        hit_nm: f32,
        per_force_m: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
    ) -> Option<WheelEvent> {
        let (sign, base_force_n) = self.hit.unwrap_or((1.0, 0.0));
        let carried = sign * self.carried_nm(s.trusted, base_force_n, per_force_m);
        let severity = carried / (4.0 * hit_nm);
        let over = carried < rt.release_share * hit_nm;
        let phase = self
            .episode
            .update(false, over, severity, 0.0, rt.release_ms * 0.25, dt_ms)
            .or_else(|| {
                (self.episode.duration_ms() >= rt.lateral_max_ms && self.episode.finish())
                    .then_some(Phase::End)
            });
        let phase = phase?;
        self.hit = None;
        self.judged = true;
        self.since_hit_ms = 0.0;
        Some(self.event(phase, severity))
    }

    /// Follows a moment across the robot that builds slowly and lasts.
    fn push_step(
        &mut self,
        s: &LateralSignals,
        hit_nm: f32,
        half_track_m: f32,
        dt_ms: f32,
        rt: &RobotThresholds,
    ) {
        let (force, moment) = self.push_external.step(
            s.external_force_n,
            s.external_moment_nm,
            rt.side_push_filter_ms,
            dt_ms,
        );
        let pushing = s.trusted[0]
            && s.trusted[1]
            && !s.contact
            && !self.episode.is_active()
            && self.confirm.is_none()
            && self.since_hit_ms >= rt.side_push_after_hit_ms
            && moment.abs() >= hit_nm.max(rt.pushed_moment_nm)
            && moment.abs() >= rt.lateral_track_ratio * half_track_m * force.abs();
        self.push_ms = if pushing { self.push_ms + dt_ms } else { 0.0 };
    }

    fn event(&self, phase: Phase, severity: f32) -> WheelEvent {
        self.episode.event(
            EventKind::LateralCollision,
            phase,
            Level::Local,
            Action::MarkOdometry,
            severity,
        )
    }
}
