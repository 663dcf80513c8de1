//! The world around the robot: pushes by another robot, a wall, a still robot
//! to run into, side hits, a wheel lifted off the ground, surface patches
//! (field lines, vinyl tape) and uneven ground under one wheel.
//!
//! Positions are in the field frame: the robot starts at the origin heading
//! along +x, so walls, robots and patches are placed by their x coordinate.
//! Times are seconds from the scenario's start.

use serde::{Deserialize, Serialize};

use crate::friction::Surface;

/// A driven wheel of the differential robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Left wheel (index 0).
    Left,
    /// Right wheel (index 1).
    Right,
}

impl Side {
    /// Both wheels, in index order.
    pub const BOTH: [Self; 2] = [Self::Left, Self::Right];

    /// Index into per-wheel arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The contract's wheel name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
        }
    }
}

/// A span of time, s, `[from_s, to_s)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Span {
    /// Start, s.
    pub from_s: f64,
    /// End, s.
    pub to_s: f64,
}

impl Span {
    /// Whether `t_s` lies inside.
    pub fn contains(&self, t_s: f64) -> bool {
        t_s >= self.from_s && t_s < self.to_s
    }

    /// A trapezoid that rises over `rise_s` after the start and falls over
    /// `rise_s` before the end: 0 outside, 1 on the plateau.
    pub fn envelope(&self, t_s: f64, rise_s: f64) -> f64 {
        if !self.contains(t_s) {
            return 0.0;
        }
        if rise_s <= 0.0 {
            return 1.0;
        }
        let up = (t_s - self.from_s) / rise_s;
        let down = (self.to_s - t_s) / rise_s;
        up.min(down).clamp(0.0, 1.0)
    }

    fn validate(&self, field: &str) -> Result<(), WorldError> {
        if !(self.from_s.is_finite() && self.to_s.is_finite() && self.from_s < self.to_s) {
            return Err(WorldError::new(field, "needs from_s < to_s"));
        }
        if self.from_s < 0.0 {
            return Err(WorldError::new(field, "from_s must not be negative"));
        }
        Ok(())
    }
}

/// Another robot pushing this one: along its forward axis from behind or
/// the front, or from one side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// When the push acts, s.
    #[serde(flatten)]
    pub span: Span,
    /// Force along the robot's forward axis, N (negative pushes it back);
    /// with `side`, its magnitude pushes towards the other side.
    pub force_n: f64,
    /// Time to build up and to release, s.
    #[serde(default = "default_rise_s")]
    pub rise_s: f64,
    /// The side pushed, for a push from the side; none pushes along the axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<Side>,
    /// For a push from the side: where it lands, m ahead of the driven axle.
    #[serde(default)]
    pub forward_m: f64,
    /// For a push along the axis: the pushing robot's own top speed, m/s.
    /// It cannot push a robot that runs away from it faster: the force
    /// fades to nothing over the next 0.2 m/s. None: a force whatever the speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pusher_speed_mps: Option<f64>,
}

/// Speed above the pusher's over which its push fades out, m/s.
const PUSH_FADE_MPS: f64 = 0.2;

/// A force across the robot and its yaw moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SideForce {
    /// Towards the right (positive when the left side is pushed), N.
    pub force_n: f64,
    /// Yaw moment, N m (positive turns left).
    pub moment_nm: f64,
}

impl SideForce {
    fn add(self, side: Side, magnitude_n: f64, forward_m: f64) -> Self {
        let towards_right = match side {
            Side::Left => magnitude_n,
            Side::Right => -magnitude_n,
        };
        // A force towards -y at forward_m ahead of the axle turns the robot clockwise.
        Self {
            force_n: self.force_n + towards_right,
            moment_nm: self.moment_nm - forward_m * towards_right,
        }
    }
}

/// A fixed landmark: a wall across the field at `x_m`, facing the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    /// Field x of the wall's face, m.
    pub x_m: f64,
    /// Point of the bumper that meets it, m left of the centre line (an
    /// off-centre hit turns the robot).
    #[serde(default)]
    pub contact_left_m: f64,
    /// Contact stiffness of bumper and wall, N/m.
    #[serde(default = "default_contact_stiffness")]
    pub stiffness_n_per_m: f64,
    /// Contact damping, N s/m.
    #[serde(default = "default_contact_damping")]
    pub damping_n_s_per_m: f64,
}

/// A still robot standing across the path, that the robot can push away.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StillRobot {
    /// Field x of its face, m.
    pub x_m: f64,
    /// Its mass, kg.
    pub mass_kg: f64,
    /// Its resistance to being pushed, share of its weight (braked wheels
    /// sliding sideways, or motors held).
    #[serde(default = "default_still_robot_resistance")]
    pub resistance: f64,
    /// Point of the bumper that meets it, m left of the centre line.
    #[serde(default)]
    pub contact_left_m: f64,
    /// Contact stiffness of the two bumpers, N/m.
    #[serde(default = "default_contact_stiffness")]
    pub stiffness_n_per_m: f64,
    /// Contact damping, N s/m.
    #[serde(default = "default_contact_damping")]
    pub damping_n_s_per_m: f64,
}

/// A hit from the side by a moving robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideHit {
    /// When the hit acts, s.
    #[serde(flatten)]
    pub span: Span,
    /// The side that is hit.
    pub side: Side,
    /// Peak force towards the other side, N.
    pub force_n: f64,
    /// Where along the robot the hit lands, m ahead of the driven axle
    /// (sets the yaw moment).
    #[serde(default)]
    pub forward_m: f64,
    /// Time to build up and to release, s.
    #[serde(default = "default_hit_rise_s")]
    pub rise_s: f64,
}

/// A wheel held off the ground (robots tangled, paper 4.7).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lift {
    /// When the wheel is off the ground, s.
    #[serde(flatten)]
    pub span: Span,
    /// Which wheel.
    pub wheel: Side,
    /// Time to lose and regain the load, s.
    #[serde(default = "default_lift_rise_s")]
    pub rise_s: f64,
}

/// A region with another surface: a band of the field (`x_m`) or a time span
/// (`time_s`) under one wheel or both.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Patch {
    /// The surface there.
    pub surface: Surface,
    /// Field band `[from, to]` in x, m.
    #[serde(default)]
    pub x_m: Option<[f64; 2]>,
    /// Time span, s.
    #[serde(default)]
    pub time_s: Option<Span>,
    /// Only under this wheel; both when absent.
    #[serde(default)]
    pub wheel: Option<Side>,
    /// Whether the patch is a field line (its slips are `line_crossing`).
    #[serde(default)]
    pub line: bool,
}

/// Degraded ground under one wheel: its load varies with the bumps it rolls over.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Uneven {
    /// Which wheel.
    pub wheel: Side,
    /// Field band `[from, to]` in x, m.
    pub x_m: [f64; 2],
    /// Peak load change, share of the wheel's load.
    #[serde(default = "default_uneven_amplitude")]
    pub amplitude: f64,
    /// Bump height, m: the slopes push back on the wheel going up and forward going down.
    #[serde(default = "default_uneven_height_m")]
    pub height_m: f64,
    /// Bump spacing, m.
    #[serde(default = "default_uneven_wavelength_m")]
    pub wavelength_m: f64,
}

fn default_rise_s() -> f64 {
    0.05
}
fn default_hit_rise_s() -> f64 {
    0.01
}
fn default_lift_rise_s() -> f64 {
    0.01
}
fn default_contact_stiffness() -> f64 {
    1.0e5
}
fn default_contact_damping() -> f64 {
    // About 0.7 of critical for a 30 kg robot on its bumper: it hardly bounces.
    2500.0
}
fn default_still_robot_resistance() -> f64 {
    0.15
}
fn default_uneven_amplitude() -> f64 {
    0.45
}
fn default_uneven_height_m() -> f64 {
    0.003
}
fn default_uneven_wavelength_m() -> f64 {
    0.07
}

/// Everything in the world besides the robot.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct World {
    /// Pushes by another robot.
    pub push: Vec<Push>,
    /// A fixed landmark.
    pub wall: Option<Wall>,
    /// A still robot to run into.
    pub still_robot: Option<StillRobot>,
    /// Side hits.
    pub side_hit: Vec<SideHit>,
    /// Wheels lifted off the ground.
    pub lift: Vec<Lift>,
    /// Surface patches: lines, tape.
    pub patch: Vec<Patch>,
    /// Uneven ground.
    pub uneven: Vec<Uneven>,
}

/// A world description that cannot be simulated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("world.{field}: {reason}")]
pub struct WorldError {
    /// Where, as a dotted path with the entry's index.
    pub field: String,
    /// What is wrong.
    pub reason: String,
}

impl WorldError {
    fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

fn check_band(field: &str, band: [f64; 2]) -> Result<(), WorldError> {
    if band.iter().all(|v| v.is_finite()) && band[0] < band[1] {
        Ok(())
    } else {
        Err(WorldError::new(
            field,
            "needs a band [from, to] with from < to",
        ))
    }
}

fn check_positive(field: &str, value: f64) -> Result<(), WorldError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(WorldError::new(
            field,
            format!("must be positive, got {value}"),
        ))
    }
}

impl World {
    /// Checks every entry once, before a simulation starts.
    pub fn validate(&self) -> Result<(), WorldError> {
        for (i, push) in self.push.iter().enumerate() {
            push.span.validate(&format!("push[{i}]"))?;
            if !push.force_n.is_finite() || push.rise_s < 0.0 {
                return Err(WorldError::new(
                    format!("push[{i}]"),
                    "force and rise must be finite",
                ));
            }
            if let Some(speed) = push.pusher_speed_mps {
                check_positive(&format!("push[{i}].pusher_speed_mps"), speed)?;
            }
        }
        if let Some(wall) = &self.wall {
            check_positive("wall.stiffness_n_per_m", wall.stiffness_n_per_m)?;
            if !wall.x_m.is_finite() || wall.x_m <= 0.0 {
                return Err(WorldError::new("wall.x_m", "must lie ahead of the start"));
            }
        }
        if let Some(other) = &self.still_robot {
            check_positive("still_robot.mass_kg", other.mass_kg)?;
            check_positive("still_robot.stiffness_n_per_m", other.stiffness_n_per_m)?;
            if !other.x_m.is_finite() || other.x_m <= 0.0 {
                return Err(WorldError::new(
                    "still_robot.x_m",
                    "must lie ahead of the start",
                ));
            }
        }
        for (i, hit) in self.side_hit.iter().enumerate() {
            hit.span.validate(&format!("side_hit[{i}]"))?;
            check_positive(&format!("side_hit[{i}].force_n"), hit.force_n)?;
        }
        for (i, lift) in self.lift.iter().enumerate() {
            lift.span.validate(&format!("lift[{i}]"))?;
        }
        for (i, patch) in self.patch.iter().enumerate() {
            let field = format!("patch[{i}]");
            patch
                .surface
                .curve()
                .validate()
                .map_err(|reason| WorldError::new(format!("{field}.surface"), reason))?;
            match (&patch.x_m, &patch.time_s) {
                (Some(band), None) => check_band(&format!("{field}.x_m"), *band)?,
                (None, Some(span)) => span.validate(&format!("{field}.time_s"))?,
                _ => return Err(WorldError::new(field, "needs exactly one of x_m or time_s")),
            }
        }
        for (i, uneven) in self.uneven.iter().enumerate() {
            check_band(&format!("uneven[{i}].x_m"), uneven.x_m)?;
            check_positive(&format!("uneven[{i}].wavelength_m"), uneven.wavelength_m)?;
            if !(uneven.height_m.is_finite() && (0.0..=0.05).contains(&uneven.height_m)) {
                return Err(WorldError::new(
                    format!("uneven[{i}].height_m"),
                    "must be 0 to 0.05 m",
                ));
            }
            if !(0.0..=1.0).contains(&uneven.amplitude) {
                return Err(WorldError::new(
                    format!("uneven[{i}].amplitude"),
                    "must be 0 to 1",
                ));
            }
        }
        Ok(())
    }

    /// Force of the pushes along the robot's forward axis at `t_s` on a
    /// robot moving forward at `speed_mps`, N.
    pub fn push_force_n(&self, t_s: f64, speed_mps: f64) -> f64 {
        self.push
            .iter()
            .filter(|p| p.side.is_none())
            .map(|p| {
                let reach = p.pusher_speed_mps.map_or(1.0, |pusher| {
                    // How fast the robot runs away along the push.
                    let away = speed_mps * p.force_n.signum();
                    (1.0 - (away - pusher) / PUSH_FADE_MPS).clamp(0.0, 1.0)
                });
                p.force_n * p.span.envelope(t_s, p.rise_s) * reach
            })
            .sum()
    }

    /// Pushes from the side at `t_s`.
    pub fn side_push(&self, t_s: f64) -> SideForce {
        self.push.iter().fold(SideForce::default(), |sum, p| {
            p.side.map_or(sum, |side| {
                sum.add(
                    side,
                    p.force_n.abs() * p.span.envelope(t_s, p.rise_s),
                    p.forward_m,
                )
            })
        })
    }

    /// Side hits at `t_s`.
    pub fn side_hits(&self, t_s: f64) -> SideForce {
        self.side_hit.iter().fold(SideForce::default(), |sum, hit| {
            sum.add(
                hit.side,
                hit.force_n * hit.span.envelope(t_s, hit.rise_s),
                hit.forward_m,
            )
        })
    }

    /// Share of its load the wheel keeps, 0 when lifted.
    pub fn load_share(&self, wheel: Side, t_s: f64) -> f64 {
        self.lift
            .iter()
            .filter(|l| l.wheel == wheel)
            .fold(1.0, |share: f64, l| {
                let off = if l.rise_s > 0.0 {
                    let into = (t_s - l.span.from_s) / l.rise_s;
                    let out = (t_s - l.span.to_s) / l.rise_s;
                    into.clamp(0.0, 1.0) - out.clamp(0.0, 1.0)
                } else {
                    f64::from(u8::from(l.span.contains(t_s)))
                };
                share.min(1.0 - off)
            })
    }

    /// The surface under a wheel at field x `x_m` at `t_s`, and whether it is a line.
    pub fn surface_at(&self, base: &Surface, wheel: Side, x_m: f64, t_s: f64) -> (Surface, bool) {
        self.patch
            .iter()
            .rev()
            .find(|p| {
                p.wheel.is_none_or(|w| w == wheel)
                    && (p.x_m.is_some_and(|[a, b]| x_m >= a && x_m < b)
                        || p.time_s.is_some_and(|s| s.contains(t_s)))
            })
            .map_or((*base, false), |p| (p.surface, p.line))
    }

    /// Uneven ground under a wheel at field x `x_m`: the load factor (1 on
    /// even ground), the slope dz/dx, and whether the wheel is on it.
    pub fn unevenness(&self, wheel: Side, x_m: f64) -> (f64, f64, bool) {
        self.uneven
            .iter()
            .find(|u| u.wheel == wheel && x_m >= u.x_m[0] && x_m < u.x_m[1])
            .map_or((1.0, 0.0, false), |u| {
                let k = std::f64::consts::TAU / u.wavelength_m;
                let phase = k * (x_m - u.x_m[0]);
                // Two incommensurate bump spacings: irregular but reproducible.
                let bumps = 0.65 * phase.sin() + 0.35 * (2.7 * phase + 1.3).sin();
                let slope =
                    u.height_m * k * (0.65 * phase.cos() + 0.35 * 2.7 * (2.7 * phase + 1.3).cos());
                (1.0 + u.amplitude * bumps, slope, true)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envelopes_rise_hold_and_fall() {
        let span = Span {
            from_s: 1.0,
            to_s: 2.0,
        };
        assert_eq!(span.envelope(0.9, 0.1), 0.0);
        assert!((span.envelope(1.05, 0.1) - 0.5).abs() < 1e-9);
        assert_eq!(span.envelope(1.5, 0.1), 1.0);
        assert!((span.envelope(1.95, 0.1) - 0.5).abs() < 1e-9);
        assert_eq!(span.envelope(2.0, 0.1), 0.0);
    }

    #[test]
    fn lifted_wheel_loses_and_regains_its_load() {
        let world = World {
            lift: vec![Lift {
                span: Span {
                    from_s: 1.0,
                    to_s: 2.0,
                },
                wheel: Side::Left,
                rise_s: 0.01,
            }],
            ..World::default()
        };
        assert_eq!(world.load_share(Side::Left, 0.5), 1.0);
        assert_eq!(world.load_share(Side::Left, 1.5), 0.0);
        assert_eq!(world.load_share(Side::Right, 1.5), 1.0);
        assert_eq!(world.load_share(Side::Left, 2.5), 1.0);
    }

    #[test]
    fn patches_apply_by_band_or_time_and_later_ones_win() {
        let base = Surface::default();
        let world: World = toml::from_str(
            r#"
            [[patch]]
            surface = "line_marking"
            x_m = [1.0, 1.125]
            line = true
            [[patch]]
            surface = "vinyl_tape"
            wheel = "left"
            time_s = { from_s = 4.0, to_s = 5.0 }
            "#,
        )
        .expect("parses");
        world.validate().expect("valid");
        assert!(world.surface_at(&base, Side::Right, 1.05, 0.0).1);
        let (tape, line) = world.surface_at(&base, Side::Left, 0.0, 4.5);
        assert_eq!(tape.name(), "vinyl_tape");
        assert!(!line);
        assert_eq!(world.surface_at(&base, Side::Right, 0.0, 4.5).0, base);
    }

    #[test]
    fn bad_entries_name_their_place() {
        let world: World = toml::from_str(
            r#"
            [[patch]]
            surface = "carpet"
            "#,
        )
        .expect("parses");
        let err = world.validate().unwrap_err();
        assert_eq!(err.field, "patch[0]");
        let world: World = toml::from_str(
            r#"
            [[push]]
            from_s = 2.0
            to_s = 1.0
            force_n = 100.0
            "#,
        )
        .expect("parses");
        assert_eq!(world.validate().unwrap_err().field, "push[0]");
    }

    #[test]
    fn side_hits_push_towards_the_far_side_and_turn_the_robot() {
        let world = World {
            side_hit: vec![SideHit {
                span: Span {
                    from_s: 0.0,
                    to_s: 1.0,
                },
                side: Side::Left,
                force_n: 100.0,
                forward_m: 0.2,
                rise_s: 0.0,
            }],
            ..World::default()
        };
        let hit = world.side_hits(0.5);
        assert_eq!(hit.force_n, 100.0);
        assert!(hit.moment_nm < 0.0);
        assert_eq!(world.side_push(0.5), SideForce::default());
    }
}
