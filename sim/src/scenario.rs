//! Scenario files: the robot, the surface, the world, a timed script of wheel
//! or body references, threshold overrides and a seed, in TOML. The built-in
//! scenarios under `sim/scenarios/` are compiled in; any other file is read
//! the same way.

use datcos_core::thresholds::{ThresholdError, Thresholds};
use serde::{Deserialize, Serialize};

use crate::friction::Surface;
use crate::params::{ParamsError, RobotParams};
use crate::world::{Side, World, WorldError};

/// The built-in scenarios: one per event of the DATCOS paper's sections
/// 4.1-4.10, the vinyl-tape experiment of the optimal-slip paper, and a
/// two-minute `match` that chains them, and a match of each demo role
/// (`match_goalkeeper`, `match_defender`, `match_striker`).
pub const BUILTIN: &[(&str, &str)] = &[
    (
        "acceleration",
        include_str!("../scenarios/acceleration.toml"),
    ),
    ("blocking", include_str!("../scenarios/blocking.toml")),
    ("pushed", include_str!("../scenarios/pushed.toml")),
    ("reversal", include_str!("../scenarios/reversal.toml")),
    ("braking", include_str!("../scenarios/braking.toml")),
    (
        "lateral_collision",
        include_str!("../scenarios/lateral_collision.toml"),
    ),
    (
        "collision_landmark",
        include_str!("../scenarios/collision_landmark.toml"),
    ),
    (
        "collision_robot",
        include_str!("../scenarios/collision_robot.toml"),
    ),
    (
        "wheel_lifted",
        include_str!("../scenarios/wheel_lifted.toml"),
    ),
    (
        "line_crossing",
        include_str!("../scenarios/line_crossing.toml"),
    ),
    (
        "uneven_ground",
        include_str!("../scenarios/uneven_ground.toml"),
    ),
    (
        "wheel_characteristics",
        include_str!("../scenarios/wheel_characteristics.toml"),
    ),
    ("vinyl_tape", include_str!("../scenarios/vinyl_tape.toml")),
    ("match", include_str!("../scenarios/match.toml")),
    (
        "tape_straight",
        include_str!("../scenarios/tape_straight.toml"),
    ),
    (
        "patch_turning",
        include_str!("../scenarios/patch_turning.toml"),
    ),
    (
        "split_mu_start",
        include_str!("../scenarios/split_mu_start.toml"),
    ),
    (
        "stop_on_tape",
        include_str!("../scenarios/stop_on_tape.toml"),
    ),
    (
        "match_goalkeeper",
        include_str!("../scenarios/match_goalkeeper.toml"),
    ),
    (
        "match_defender",
        include_str!("../scenarios/match_defender.toml"),
    ),
    (
        "match_striker",
        include_str!("../scenarios/match_striker.toml"),
    ),
];

/// A scenario could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// Not valid TOML, or a field of the wrong name or type.
    #[error("{0}")]
    Syntax(String),
    /// A field with an impossible value.
    #[error("{field}: {reason}")]
    Invalid {
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
    /// No built-in scenario of that name.
    #[error("no built-in scenario named '{0}' (try one of: {names})", names = builtin_names().join(", "))]
    Unknown(String),
    /// A scenario file that does not read.
    #[error("reading {path}: {reason}")]
    Read {
        /// The file.
        path: String,
        /// What the system said.
        reason: String,
    },
    /// A scenario file that reads but is no scenario.
    #[error("in {path}")]
    File {
        /// The file.
        path: String,
        /// What is wrong in it.
        #[source]
        source: Box<ScenarioError>,
    },
}

impl From<ThresholdError> for ScenarioError {
    fn from(e: ThresholdError) -> Self {
        Self::invalid(format!("thresholds.{}", e.field()), e.reason().to_string())
    }
}

impl ScenarioError {
    fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

impl From<WorldError> for ScenarioError {
    fn from(e: WorldError) -> Self {
        Self::invalid(format!("world.{}", e.field), e.reason)
    }
}

impl From<ParamsError> for ScenarioError {
    fn from(e: ParamsError) -> Self {
        Self::invalid(format!("robot.{}", e.field), e.reason)
    }
}

/// Speed references for the two wheels, m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelRefs {
    /// Left wheel, m/s.
    pub left_mps: f64,
    /// Right wheel, m/s.
    pub right_mps: f64,
}

/// A body motion command.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyRef {
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s (positive turns left).
    #[serde(default)]
    pub yaw_rate_rad_s: f64,
}

/// One step of the script: from `at_s` on, these references hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptStep {
    /// When the step begins, s.
    pub at_s: f64,
    /// Body command, turned into wheel references by the kinematics.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub body: Option<BodyRef>,
    /// Wheel references directly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wheels: Option<WheelRefs>,
    /// Time to ramp from the previous references, s (0: a step).
    #[serde(default)]
    pub ramp_s: f64,
    /// Where the movable mass goes, m left of the centre line.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub movable_mass_left_m: Option<f64>,
}

/// How the real robot differs from the description its nodes are set up
/// with: each factor scales the plant's value, while the pipeline keeps the
/// nominal one (1 everywhere: the nodes know the robot exactly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantMismatch {
    /// The robot's true mass over the nominal one.
    pub mass_factor: f64,
    /// The motors' true torque constant over the nominal one.
    pub torque_constant_factor: f64,
    /// The wheels' true radius over the nominal one.
    pub wheel_radius_factor: f64,
}

impl Default for PlantMismatch {
    fn default() -> Self {
        Self {
            mass_factor: 1.0,
            torque_constant_factor: 1.0,
            wheel_radius_factor: 1.0,
        }
    }
}

impl PlantMismatch {
    /// Most a factor may stray from 1.
    pub const MAX_DEVIATION: f64 = 0.25;

    fn validate(&self) -> Result<(), ScenarioError> {
        for (field, value) in [
            ("mismatch.mass_factor", self.mass_factor),
            (
                "mismatch.torque_constant_factor",
                self.torque_constant_factor,
            ),
            ("mismatch.wheel_radius_factor", self.wheel_radius_factor),
        ] {
            if !(value.is_finite() && (value - 1.0).abs() <= Self::MAX_DEVIATION) {
                return Err(ScenarioError::invalid(
                    field,
                    format!("must lie within 1 +- {}", Self::MAX_DEVIATION),
                ));
            }
        }
        Ok(())
    }

    /// The plant of a robot described by `nominal`.
    pub fn apply(&self, nominal: &RobotParams) -> RobotParams {
        let mut plant = *nominal;
        plant.chassis.mass_kg *= self.mass_factor;
        plant.chassis.yaw_inertia_kg_m2 *= self.mass_factor;
        plant.chassis.movable_mass_kg *= self.mass_factor;
        plant.motor.torque_constant_nm_per_a *= self.torque_constant_factor;
        plant.drive.wheel_radius_m *= self.wheel_radius_factor;
        plant
    }
}

/// A whole scenario, as read from TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// The paper section it reproduces.
    #[serde(default)]
    pub paper: String,
    /// Length, s.
    pub duration_s: f64,
    /// Noise seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The field's surface.
    #[serde(default)]
    pub surface: Surface,
    /// Robot parameters (any subset; the rest default), as the nodes know them.
    #[serde(default)]
    pub robot: RobotParams,
    /// How the simulated robot differs from that description.
    #[serde(default)]
    pub mismatch: PlantMismatch,
    /// Obstacles, patches, lifts and pushes.
    #[serde(default)]
    pub world: World,
    /// Timed references.
    #[serde(default)]
    pub script: Vec<ScriptStep>,
    /// Overrides of the default thresholds, section by section.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thresholds: Option<toml::Table>,
}

fn default_seed() -> u64 {
    1
}

/// Names of the built-in scenarios.
pub fn builtin_names() -> Vec<&'static str> {
    BUILTIN.iter().map(|(name, _)| *name).collect()
}

/// A built-in scenario by name.
pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
    let (_, text) = BUILTIN
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| ScenarioError::Unknown(name.to_owned()))?;
    Scenario::from_toml(text)
}

/// Every built-in scenario, in order.
pub fn all_builtin() -> Result<Vec<Scenario>, ScenarioError> {
    BUILTIN
        .iter()
        .map(|(_, text)| Scenario::from_toml(text))
        .collect()
}

/// One scenario as a command line names it: a file when the name ends in
/// `.toml`, else a built-in.
pub fn load(name: &str) -> Result<Scenario, ScenarioError> {
    let is_file = std::path::Path::new(name)
        .extension()
        .is_some_and(|ext| ext.eq_ignore_ascii_case("toml"));
    if !is_file {
        return builtin(name);
    }
    let text = std::fs::read_to_string(name).map_err(|e| ScenarioError::Read {
        path: name.to_owned(),
        reason: e.to_string(),
    })?;
    Scenario::from_toml(&text).map_err(|e| ScenarioError::File {
        path: name.to_owned(),
        source: Box::new(e),
    })
}

/// Scenarios as a command line names them: built-in names, files, or
/// `all` for every built-in.
pub fn load_all(names: &[String]) -> Result<Vec<Scenario>, ScenarioError> {
    let mut out = Vec::new();
    for name in names {
        if name == "all" {
            out.extend(all_builtin()?);
        } else {
            out.push(load(name)?);
        }
    }
    Ok(out)
}

impl Scenario {
    /// Reads and validates a scenario.
    pub fn from_toml(text: &str) -> Result<Self, ScenarioError> {
        let scenario: Self =
            toml::from_str(text).map_err(|e| ScenarioError::Syntax(e.to_string()))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Checks everything once.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= 3600.0) {
            return Err(ScenarioError::invalid(
                "duration_s",
                "must be in (0, 3600] s",
            ));
        }
        self.surface
            .curve()
            .validate()
            .map_err(|reason| ScenarioError::invalid("surface", reason))?;
        self.robot.validate()?;
        self.mismatch.validate()?;
        self.world.validate()?;
        let mut last = 0.0;
        for (i, step) in self.script.iter().enumerate() {
            let field = format!("script[{i}]");
            if !(step.at_s.is_finite() && step.at_s >= last) {
                return Err(ScenarioError::invalid(
                    format!("{field}.at_s"),
                    "steps must be in time order, from 0",
                ));
            }
            last = step.at_s;
            if step.body.is_some() == step.wheels.is_some() {
                return Err(ScenarioError::invalid(
                    field,
                    "needs exactly one of body or wheels",
                ));
            }
            if !(step.ramp_s.is_finite() && step.ramp_s >= 0.0) {
                return Err(ScenarioError::invalid(
                    format!("{field}.ramp_s"),
                    "must be 0 or more",
                ));
            }
        }
        self.thresholds()?;
        Ok(())
    }

    /// The default thresholds with this scenario's overrides, validated.
    pub fn thresholds(&self) -> Result<Thresholds, ScenarioError> {
        let Some(overrides) = &self.thresholds else {
            return Ok(Thresholds::default());
        };
        let overrides = serde_json::to_string(overrides)
            .map_err(|e| ScenarioError::invalid("thresholds", e.to_string()))?;
        Ok(Thresholds::default().with_overrides(&overrides)?)
    }

    /// The simulated robot: the description with the mismatch applied.
    pub fn plant_params(&self) -> RobotParams {
        self.mismatch.apply(&self.robot)
    }

    /// The scenario as a TOML file that reads back to the same scenario.
    pub fn to_toml(&self) -> Result<String, ScenarioError> {
        toml::to_string(self).map_err(|e| ScenarioError::Syntax(e.to_string()))
    }

    /// This scenario on another base surface.
    #[must_use]
    pub fn on_surface(mut self, surface: Surface) -> Self {
        self.surface = surface;
        self
    }

    /// Wheel references at `t_s`, m/s.
    pub fn references(&self, t_s: f64) -> [f64; 2] {
        let track = self.robot.chassis.track_width_m;
        let refs_of = |step: &ScriptStep| -> [f64; 2] {
            match (step.body, step.wheels) {
                (Some(body), _) => {
                    let turn = body.yaw_rate_rad_s * track / 2.0;
                    [body.speed_mps - turn, body.speed_mps + turn]
                }
                (None, Some(w)) => [w.left_mps, w.right_mps],
                (None, None) => [0.0, 0.0],
            }
        };
        let begun = self.script.iter().take_while(|s| s.at_s <= t_s).count();
        let mut current = [0.0, 0.0];
        for (i, step) in self.script[..begun].iter().enumerate() {
            // A step's ramp runs until the next step begins.
            let until_s = self.script[..begun]
                .get(i + 1)
                .map_or(t_s, |next| next.at_s);
            let previous = current;
            let target = refs_of(step);
            let progress = if step.ramp_s > 0.0 {
                ((until_s - step.at_s) / step.ramp_s).clamp(0.0, 1.0)
            } else {
                1.0
            };
            current = [
                previous[0] + (target[0] - previous[0]) * progress,
                previous[1] + (target[1] - previous[1]) * progress,
            ];
        }
        current
    }

    /// Where the script puts the movable mass at `t_s`, if it moves it.
    pub fn movable_mass_left_m(&self, t_s: f64) -> Option<f64> {
        self.script
            .iter()
            .take_while(|s| s.at_s <= t_s)
            .filter_map(|s| s.movable_mass_left_m)
            .last()
    }

    /// A wheel's reference at `t_s`, m/s.
    pub fn reference(&self, side: Side, t_s: f64) -> f64 {
        self.references(t_s)[side.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_line_name_loads_a_builtin_a_file_or_says_what_is_wrong() {
        assert_eq!(load("braking"), builtin("braking"));
        assert!(matches!(load("nope"), Err(ScenarioError::Unknown(_))));
        let missing = load("no/such/scenario.toml").expect_err("no file");
        assert!(
            missing
                .to_string()
                .starts_with("reading no/such/scenario.toml: "),
            "{missing}"
        );
        let dir = std::env::temp_dir().join(format!("datcos-scenario-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a temporary directory");
        let bad = dir.join("bad.toml");
        std::fs::write(&bad, "duration_s = -1\n").expect("written");
        let path = bad.to_string_lossy().into_owned();
        let err = load(&path).expect_err("a negative duration");
        std::fs::remove_dir_all(&dir).expect("removed");
        let ScenarioError::File {
            path: named,
            source,
        } = &err
        else {
            panic!("{err:?}");
        };
        assert_eq!(named, &path);
        assert!(source.to_string().contains("duration_s"), "{source}");
        let all = load_all(&["all".to_owned(), "braking".to_owned()]).expect("loads");
        assert_eq!(all.len(), BUILTIN.len() + 1);
    }

    #[test]
    fn every_builtin_parses_and_validates() {
        let all = all_builtin().expect("built-ins are valid");
        assert_eq!(all.len(), BUILTIN.len());
        for (scenario, (name, _)) in all.iter().zip(BUILTIN) {
            assert_eq!(&scenario.name, name);
        }
        let matched = builtin("match").expect("match exists");
        assert!((100.0..=150.0).contains(&matched.duration_s));
    }

    #[test]
    fn script_steps_and_ramps() {
        let s = Scenario::from_toml(
            r#"
            name = "t"
            duration_s = 3.0
            [[script]]
            at_s = 0.5
            body = { speed_mps = 1.0 }
            [[script]]
            at_s = 1.0
            wheels = { left_mps = 2.0, right_mps = 0.0 }
            ramp_s = 1.0
            "#,
        )
        .expect("valid");
        assert_eq!(s.references(0.2), [0.0, 0.0]);
        assert_eq!(s.references(0.7), [1.0, 1.0]);
        let mid = s.references(1.5);
        assert!((mid[0] - 1.5).abs() < 1e-9 && (mid[1] - 0.5).abs() < 1e-9);
        assert_eq!(s.references(2.5), [2.0, 0.0]);
    }

    #[test]
    fn turning_splits_the_body_command() {
        let s = Scenario::from_toml(
            r#"
            name = "t"
            duration_s = 1.0
            [[script]]
            at_s = 0.0
            body = { speed_mps = 1.0, yaw_rate_rad_s = 1.0 }
            "#,
        )
        .expect("valid");
        let [left, right] = s.references(0.5);
        assert!((left - 0.8).abs() < 1e-9 && (right - 1.2).abs() < 1e-9);
    }

    #[test]
    fn threshold_overrides_merge_and_are_validated() {
        let s = Scenario::from_toml(
            r#"
            name = "t"
            duration_s = 1.0
            [thresholds.traction]
            enabled = 0.0
            "#,
        )
        .expect("valid");
        let t = s.thresholds().expect("valid");
        assert_eq!(t.traction.enabled, 0.0);
        assert_eq!(t.events, Thresholds::default().events);
        let err = Scenario::from_toml(
            r#"
            name = "t"
            duration_s = 1.0
            [thresholds.events]
            blocking_current_a = -3.0
            "#,
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("thresholds.events.blocking_current_a"),
            "{err}"
        );
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let err = Scenario::from_toml("name = \"t\"\nduration_s = 1.0\nspeed = 3\n").unwrap_err();
        assert!(err.to_string().contains("speed"), "{err}");
        let err = Scenario::from_toml("name = \"t\"\nduration_s = -1.0\n").unwrap_err();
        assert!(err.to_string().contains("duration_s"), "{err}");
        let err = Scenario::from_toml("name = \"t\"\nduration_s = 1.0\n[[script]]\nat_s = 0.0\n")
            .unwrap_err();
        assert!(err.to_string().contains("script[0]"), "{err}");
        let err =
            Scenario::from_toml("name = \"t\"\nduration_s = 1.0\nsurface = \"ice\"\n").unwrap_err();
        assert!(err.to_string().contains("surface"), "{err}");
        assert!(matches!(builtin("nope"), Err(ScenarioError::Unknown(_))));
    }
}
