//! The agent's settings: built-in defaults, then a TOML file, then the
//! environment (`DATCOS_*`), then flags, each overriding the one before
//! (layered by [`datcos_net::settings`]), validated once into
//! [`Settings`]. Errors name the setting by its file key.

use std::path::PathBuf;
use std::time::Duration;

use datcos_core::can::NodeId;
use datcos_core::can::bus_load::MotorController;
use datcos_core::can::controllers::ControllerSetup;
use datcos_core::config::WheelConfig;
use datcos_core::telemetry::keys::RobotKeys;
use datcos_net::session::SessionOptions;
use datcos_net::settings::{self as layers, SettingsError};
use datcos_sim::controller_rig::{ControllerOptions, DEFAULT_CONTROLLER_IDS, DEFAULT_POLE_PAIRS};
use datcos_sim::scenario::Scenario;
use serde::{Deserialize, Serialize};

use crate::net::event_log;
use crate::net::runtime::RuntimeConfig;
use crate::realtime::controller_computer::DEFAULT_SILENCE_MS;
use crate::realtime::rt_loop::LoopPace;

/// Team name when none is given.
pub const DEFAULT_TEAM: &str = "datcos";
/// The coach's router when none is given.
pub const DEFAULT_CONNECT: &str = "tcp/127.0.0.1:7447";
/// Where the last applied thresholds go when no directory is given.
pub const DEFAULT_STATE_DIR: &str = "datcos-state";
/// The simulator's scenario when `--source sim` names none.
pub const DEFAULT_SCENARIO: &str = "match";
/// Zenoh link lease, ms: the coach sees a silent robot go within two seconds.
pub const DEFAULT_LEASE_MS: u64 = 1000;
/// Wheel state goes out in bursts this far apart, ms.
pub const DEFAULT_STATE_BATCH_MS: u64 = 200;
/// How long a booting agent waits for the server's thresholds, ms.
pub const DEFAULT_BOOT_TIMEOUT_MS: u64 = 2000;
/// Node ids of the left and right wheels.
pub const DEFAULT_NODES: [u8; 2] = [1, 2];
/// Track width of a real robot when none is configured, m.
pub const DEFAULT_TRACK_WIDTH_M: f64 = 0.4;
/// Status frames per second a controller is set to send.
pub const DEFAULT_STATUS_RATE_HZ: f64 = 1000.0;

/// The settings of a run (`datcos-agent --robot r1 ...`): each one a flag,
/// a `DATCOS_*` variable and a key of the `--config` file.
#[derive(Debug, Clone, Default, clap::Args, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunArgs {
    /// TOML settings file; its keys are these flags' long names with `_` for `-`.
    #[arg(long, env = "DATCOS_CONFIG")]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// This robot's name: its key prefix is `datcos/@v1/<team>/<robot>/`.
    #[arg(long, env = "DATCOS_ROBOT")]
    pub robot: Option<String>,
    /// The team's name [default: datcos].
    #[arg(long, env = "DATCOS_TEAM")]
    pub team: Option<String>,
    /// Zenoh endpoint of the coach's router; repeat for several [default: tcp/127.0.0.1:7447].
    #[arg(long, env = "DATCOS_CONNECT", value_delimiter = ',')]
    pub connect: Option<Vec<String>>,
    /// Zenoh endpoint to listen on as well (none by default: a robot only connects out).
    #[arg(long, env = "DATCOS_LISTEN", value_delimiter = ',')]
    pub listen: Option<Vec<String>>,
    /// Where the wheels' data comes from: `sim[:SCENARIO]` (a built-in name
    /// or a .toml file; `match` by default), `can:IFACE`, `vesc:IFACE` or
    /// `odrive:IFACE` (`can:` with that controller), or `candump:FILE`
    /// [default: sim].
    #[arg(long, env = "DATCOS_SOURCE")]
    pub source: Option<String>,
    /// `realtime` (1 kHz) or `fastest` (a replay or simulation as fast as it goes) [default: realtime].
    #[arg(long, env = "DATCOS_PACE")]
    pub pace: Option<String>,
    /// Directory for the last applied thresholds [default: datcos-state].
    #[arg(long, env = "DATCOS_STATE_DIR")]
    pub state_dir: Option<PathBuf>,
    /// First seed of the simulated scenario; each repeat takes the next [default: 1].
    #[arg(long, env = "DATCOS_SEED")]
    pub seed: Option<u64>,
    /// Zenoh link lease in ms: how soon the coach sees a silent robot go [default: 1000].
    #[arg(long, env = "DATCOS_LEASE_MS")]
    pub lease_ms: Option<u64>,
    /// Wheel state is sent in bursts this many ms apart, which compresses well [default: 200].
    #[arg(long, env = "DATCOS_STATE_BATCH_MS")]
    pub state_batch_ms: Option<u64>,
    /// Events kept for a coach that was out of reach [default: 10000].
    #[arg(long, env = "DATCOS_EVENT_BUFFER")]
    pub event_buffer: Option<usize>,
    /// How long to wait for the server's thresholds at boot, ms [default: 2000].
    #[arg(long, env = "DATCOS_BOOT_TIMEOUT_MS")]
    pub boot_timeout_ms: Option<u64>,
    /// Offer Zenoh link compression: `true` or `false` [default: true].
    #[arg(long, env = "DATCOS_COMPRESSION")]
    pub compression: Option<bool>,
    /// Publish the simulator's 15 fps tracker on `.../pose`, as a field camera would
    /// (`sim` source only) [default: false].
    #[arg(long, env = "DATCOS_TRACKER_POSE")]
    pub tracker_pose: Option<bool>,
    /// CAN node ids of the left and right wheels' axis nodes, 1 to 15 [default: 1,2].
    #[arg(long, env = "DATCOS_NODES", value_delimiter = ',')]
    pub nodes: Option<Vec<u8>>,
    /// Distance between the driven wheels of a real robot, m; the simulator
    /// takes its own from the scenario [default: 0.4].
    #[arg(long, env = "DATCOS_TRACK_WIDTH_M")]
    pub track_width_m: Option<f64>,
    /// What drives the wheels on the bus: `datcos` (DATCOS axis nodes),
    /// `vesc` or `odrive` (the pipelines then run on the main computer from
    /// the controllers' status frames); in the simulator too [default: datcos].
    #[arg(long, env = "DATCOS_CONTROLLER")]
    pub controller: Option<String>,
    /// CAN ids of the left and right wheels' controllers: VESC controller
    /// ids 0 to 255, `ODrive` node ids 0 to 63 [default: 1,2].
    #[arg(long, env = "DATCOS_CONTROLLER_IDS", value_delimiter = ',')]
    pub controller_ids: Option<Vec<u8>>,
    /// Status frames per second each controller is set to send (VESC
    /// `can_status_rate_1`, `ODrive` 1000 / `encoder_rate_ms`), 1 to 1000 [default: 1000].
    #[arg(long, env = "DATCOS_STATUS_RATE_HZ")]
    pub status_rate_hz: Option<f64>,
    /// A controller unheard this long is silent: no longer commanded, the
    /// robot stands, the coach sees a `node` alert, ms [default: 100].
    #[arg(long, env = "DATCOS_CONTROLLER_TIMEOUT_MS")]
    pub controller_timeout_ms: Option<u64>,
    /// Motor pole pairs (a VESC reports electrical RPM) [default: 7].
    #[arg(long, env = "DATCOS_POLE_PAIRS")]
    pub pole_pairs: Option<f32>,
    /// Motor turns per wheel turn of a real robot [default: 15].
    #[arg(long, env = "DATCOS_GEAR_RATIO")]
    pub gear_ratio: Option<f32>,
    /// Wheel radius of a real robot, m [default: 0.05].
    #[arg(long, env = "DATCOS_WHEEL_RADIUS_M")]
    pub wheel_radius_m: Option<f32>,
    /// Motor torque constant of a real robot, N m/A: the wheel's force per
    /// amp, and an `ODrive`'s torque command [default: 0.0302].
    #[arg(long, env = "DATCOS_TORQUE_CONSTANT_NM_PER_A")]
    pub torque_constant_nm_per_a: Option<f32>,
    /// A Zenoh configuration file (JSON5) to start the session from: TLS
    /// certificates, user and password (see deploy/zenoh/). The endpoints,
    /// lease and compression above override what it says of them.
    #[arg(long, env = "DATCOS_ZENOH_CONFIG")]
    pub zenoh_config: Option<PathBuf>,
}

/// Where the wheels' data comes from.
#[derive(Debug, Clone)]
pub enum Source {
    /// The simulator, repeating a scenario.
    Sim {
        /// The scenario's name or file, as given.
        name: String,
        /// The scenario, read and checked.
        scenario: Box<Scenario>,
    },
    /// Real nodes on a CAN interface.
    Can {
        /// The interface (`can0`).
        interface: String,
    },
    /// A candump log.
    Candump {
        /// The log file.
        path: PathBuf,
    },
}

/// The motor controllers driving the wheels, as the settings give them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerSettings {
    /// VESC or `ODrive`.
    pub controller: MotorController,
    /// CAN ids of the left and right controllers.
    pub ids: [u8; 2],
    /// Status frames per second each sends.
    pub status_rate_hz: f64,
    /// Silence after which a controller is taken as gone, ms.
    pub timeout_ms: u64,
    /// Motor pole pairs.
    pub pole_pairs: f32,
    /// The real robot's wheel: gear, radius, torque constant (the
    /// simulator takes its own from the scenario).
    pub wheel: WheelConfig,
}

impl ControllerSettings {
    /// The setup the main computer reads a real robot's controllers by.
    pub fn setup(&self) -> ControllerSetup {
        ControllerSetup::for_wheel(self.controller, self.ids, self.pole_pairs, &self.wheel)
    }

    /// The simulated controllers these settings describe.
    pub fn simulated(&self) -> ControllerOptions {
        ControllerOptions {
            controller: self.controller,
            status_rate_hz: self.status_rate_hz,
            pole_pairs: self.pole_pairs,
            ids: self.ids,
        }
    }
}

/// The validated settings of a run.
#[derive(Debug, Clone)]
pub struct Settings {
    /// What the runtime takes.
    pub runtime: RuntimeConfig,
    /// The source.
    pub source: Source,
    /// First simulated seed.
    pub seed: u64,
    /// CAN nodes of the left and right wheels.
    pub nodes: [NodeId; 2],
    /// Track width of a real robot, m.
    pub track_width_m: f64,
    /// The motor controllers driving the wheels; none for DATCOS nodes.
    pub controllers: Option<ControllerSettings>,
}

/// The source, and the controller its name implies (`vesc:IFACE`).
fn parse_source(text: &str) -> Result<(Source, Option<MotorController>), SettingsError> {
    let (kind, rest) = text.split_once(':').unwrap_or((text, ""));
    if let Some(controller) = MotorController::from_name(kind) {
        if rest.is_empty() {
            return Err(SettingsError::invalid(
                "source",
                format!("'{text}' needs an interface after the colon"),
            ));
        }
        let source = Source::Can {
            interface: rest.to_owned(),
        };
        return Ok((source, Some(controller)));
    }
    parse_plain_source(text, kind, rest).map(|source| (source, None))
}

fn parse_plain_source(text: &str, kind: &str, rest: &str) -> Result<Source, SettingsError> {
    match kind {
        "sim" => {
            let name = if rest.is_empty() {
                DEFAULT_SCENARIO
            } else {
                rest
            };
            let scenario =
                datcos_sim::scenario::load(name).map_err(|e| SettingsError::Unusable {
                    setting: "source",
                    what: format!("scenario '{name}'"),
                    source: Box::new(e),
                })?;
            Ok(Source::Sim {
                name: name.to_owned(),
                scenario: Box::new(scenario),
            })
        }
        "can" if !rest.is_empty() => Ok(Source::Can {
            interface: rest.to_owned(),
        }),
        "candump" if !rest.is_empty() => {
            let path = PathBuf::from(rest);
            if !path.is_file() {
                return Err(SettingsError::invalid(
                    "source",
                    format!("candump log '{rest}' is not a readable file"),
                ));
            }
            Ok(Source::Candump { path })
        }
        "can" | "candump" => Err(SettingsError::invalid(
            "source",
            format!("'{text}' needs a name after the colon"),
        )),
        _ => Err(SettingsError::invalid(
            "source",
            format!(
                "'{text}' is none of sim[:SCENARIO], can:IFACE, vesc:IFACE, odrive:IFACE, candump:FILE"
            ),
        )),
    }
}

fn parse_pace(text: &str) -> Result<LoopPace, SettingsError> {
    match text {
        "realtime" => Ok(LoopPace::Every(Duration::from_millis(1))),
        "fastest" => Ok(LoopPace::Fastest),
        other => Err(SettingsError::invalid(
            "pace",
            format!("'{other}' is neither realtime nor fastest"),
        )),
    }
}

/// Flags (and environment) over the file over the defaults, validated.
///
/// # Errors
/// The first setting that is missing or wrong, by its file key.
pub fn resolve(args: &RunArgs) -> Result<Settings, SettingsError> {
    let s = layers::over_file(args, args.config.as_deref())?;
    let robot = s.robot.clone().ok_or_else(|| {
        SettingsError::invalid(
            "robot",
            "required: --robot NAME, DATCOS_ROBOT or `robot` in the file",
        )
    })?;
    let keys = RobotKeys::new(
        &layers::name(
            "team",
            s.team.clone().unwrap_or_else(|| DEFAULT_TEAM.to_owned()),
        )?,
        &layers::name("robot", robot)?,
    );
    let session = session(&s)?;
    let (source, named) = parse_source(s.source.as_deref().unwrap_or("sim"))?;
    let controllers = controllers(&s, named)?;
    let pace = parse_pace(s.pace.as_deref().unwrap_or("realtime"))?;
    let state_batch_ms = s.state_batch_ms.unwrap_or(DEFAULT_STATE_BATCH_MS);
    let event_buffer = s.event_buffer.unwrap_or(event_log::DEFAULT_CAPACITY);
    let boot_timeout_ms = s.boot_timeout_ms.unwrap_or(DEFAULT_BOOT_TIMEOUT_MS);
    let track_width_m = s.track_width_m.unwrap_or(DEFAULT_TRACK_WIDTH_M);
    Ok(Settings {
        runtime: RuntimeConfig {
            keys,
            session,
            state_batch: Duration::from_millis(layers::within(
                "state_batch_ms",
                state_batch_ms,
                0..=5000,
            )?),
            event_buffer: layers::within("event_buffer", event_buffer, 1..=10_000_000)?,
            boot_timeout: Duration::from_millis(layers::within(
                "boot_timeout_ms",
                boot_timeout_ms,
                0..=60_000,
            )?),
            state_dir: s
                .state_dir
                .unwrap_or_else(|| PathBuf::from(DEFAULT_STATE_DIR)),
            pace,
            tracker_pose: s.tracker_pose.unwrap_or(false),
        },
        source,
        seed: s.seed.unwrap_or(1),
        nodes: nodes(s.nodes.as_deref().unwrap_or(&DEFAULT_NODES))?,
        track_width_m: layers::within("track_width_m", track_width_m, 0.05..=5.0)?,
        controllers,
    })
}

/// The controllers the settings name, checked; `named` is the one a
/// `vesc:`/`odrive:` source implies.
fn controllers(
    s: &RunArgs,
    named: Option<MotorController>,
) -> Result<Option<ControllerSettings>, SettingsError> {
    let given = match s.controller.as_deref() {
        None => None,
        Some("datcos") => {
            if let Some(named) = named {
                return Err(SettingsError::invalid(
                    "controller",
                    format!("'datcos' against the source's '{}'", named.name()),
                ));
            }
            return Ok(None);
        }
        Some(name) => Some(MotorController::from_name(name).ok_or_else(|| {
            SettingsError::invalid(
                "controller",
                format!("'{name}' is none of datcos, vesc, odrive"),
            )
        })?),
    };
    let controller = match (given, named) {
        (Some(given), Some(named)) if given != named => {
            return Err(SettingsError::invalid(
                "controller",
                format!("'{}' against the source's '{}'", given.name(), named.name()),
            ));
        }
        (Some(c), _) | (None, Some(c)) => c,
        (None, None) => return Ok(None),
    };
    let ids = match s
        .controller_ids
        .as_deref()
        .unwrap_or(&DEFAULT_CONTROLLER_IDS)
    {
        &[left, right] if left != right => [left, right],
        &[_, _] => {
            return Err(SettingsError::invalid(
                "controller_ids",
                "the two wheels need two controllers",
            ));
        }
        other => {
            return Err(SettingsError::invalid(
                "controller_ids",
                format!(
                    "two ids, the left wheel's and the right's, not {}",
                    other.len()
                ),
            ));
        }
    };
    if controller == MotorController::Odrive && ids.iter().any(|id| *id > 63) {
        return Err(SettingsError::invalid(
            "controller_ids",
            "ODrive node ids are 0 to 63",
        ));
    }
    let defaults = WheelConfig::default();
    let mut wheel = defaults;
    wheel.gear_ratio = layers::within(
        "gear_ratio",
        s.gear_ratio.unwrap_or(defaults.gear_ratio),
        0.1..=1000.0,
    )?;
    wheel.wheel_radius_m = layers::within(
        "wheel_radius_m",
        s.wheel_radius_m.unwrap_or(defaults.wheel_radius_m),
        0.005..=1.0,
    )?;
    wheel.torque_constant_nm_per_a = layers::within(
        "torque_constant_nm_per_a",
        s.torque_constant_nm_per_a
            .unwrap_or(defaults.torque_constant_nm_per_a),
        1e-4..=10.0,
    )?;
    Ok(Some(ControllerSettings {
        controller,
        ids,
        status_rate_hz: layers::within(
            "status_rate_hz",
            s.status_rate_hz.unwrap_or(DEFAULT_STATUS_RATE_HZ),
            1.0..=1000.0,
        )?,
        timeout_ms: layers::within(
            "controller_timeout_ms",
            s.controller_timeout_ms.unwrap_or(DEFAULT_SILENCE_MS),
            5..=10_000,
        )?,
        pole_pairs: layers::within(
            "pole_pairs",
            s.pole_pairs.unwrap_or(DEFAULT_POLE_PAIRS),
            1.0..=100.0,
        )?,
        wheel,
    }))
}

/// The Zenoh session of the layered settings.
fn session(s: &RunArgs) -> Result<SessionOptions, SettingsError> {
    let connect = layers::endpoints(
        "connect",
        s.connect
            .clone()
            .unwrap_or_else(|| vec![DEFAULT_CONNECT.to_owned()]),
    )?;
    let listen = layers::endpoints("listen", s.listen.clone().unwrap_or_default())?;
    if connect.is_empty() && listen.is_empty() {
        return Err(SettingsError::invalid(
            "connect",
            "no endpoint to connect to or listen on",
        ));
    }
    Ok(SessionOptions {
        listen,
        connect,
        multicast_scouting: false,
        lease_ms: Some(layers::within(
            "lease_ms",
            s.lease_ms.unwrap_or(DEFAULT_LEASE_MS),
            100..=60_000,
        )?),
        compression: s.compression.unwrap_or(true),
        base_config: layers::zenoh_config("zenoh_config", s.zenoh_config.clone())?,
    })
}

/// Two distinct node ids, left then right.
fn nodes(ids: &[u8]) -> Result<[NodeId; 2], SettingsError> {
    let &[left, right] = ids else {
        return Err(SettingsError::invalid(
            "nodes",
            format!(
                "two ids, the left wheel's and the right's, not {}",
                ids.len()
            ),
        ));
    };
    let [Ok(left), Ok(right)] = [left, right].map(NodeId::new) else {
        return Err(SettingsError::invalid("nodes", "node ids are 1 to 15"));
    };
    if left == right {
        return Err(SettingsError::invalid(
            "nodes",
            "the two wheels need two nodes",
        ));
    }
    Ok([left, right])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::path::Path;

    fn args(robot: &str) -> RunArgs {
        RunArgs {
            robot: Some(robot.into()),
            ..RunArgs::default()
        }
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn defaults_run_the_match_against_a_local_router() {
        let s = resolve(&args("r1")).unwrap();
        assert_eq!(s.runtime.keys.alive(), "datcos/@v1/datcos/r1/@alive");
        assert_eq!(s.runtime.session.connect, [DEFAULT_CONNECT]);
        assert!(s.runtime.session.listen.is_empty());
        assert!(!s.runtime.session.multicast_scouting);
        assert!(matches!(&s.source, Source::Sim { name, .. } if name == "match"));
        assert_eq!(s.runtime.pace, LoopPace::Every(Duration::from_millis(1)));
    }

    #[test]
    fn every_setting_is_a_flag_a_variable_and_a_file_key() {
        assert_eq!(
            layers::layer_mismatches::<RunArgs>(&["config"]),
            Vec::<String>::new()
        );
    }

    #[test]
    fn the_example_file_holds_every_key_at_its_default() {
        let example =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/agent.example.toml");
        let from_file = resolve(&RunArgs {
            config: Some(example.clone()),
            ..RunArgs::default()
        })
        .unwrap();
        let defaults = resolve(&args("r1")).unwrap();
        assert_eq!(format!("{from_file:?}"), format!("{defaults:?}"));
        let text = std::fs::read_to_string(example).unwrap();
        assert_eq!(
            layers::keys_missing_from::<RunArgs>(&text),
            Vec::<String>::new()
        );
    }

    #[test]
    fn flags_override_the_file_which_overrides_the_defaults() {
        let dir = datcos_testkit::temp_dir("settings");
        let path = write(
            dir.path(),
            "agent.toml",
            "robot = \"from-file\"\nteam = \"iseporto\"\nconnect = [\"tcp/10.0.0.1:7447\"]\nlease_ms = 1500\nnodes = [3, 4]\n",
        );
        let mut a = RunArgs {
            config: Some(path),
            ..RunArgs::default()
        };
        let s = resolve(&a).unwrap();
        assert_eq!(s.runtime.keys.robot(), "from-file");
        assert_eq!(s.runtime.keys.team(), "iseporto");
        assert_eq!(s.runtime.session.connect, ["tcp/10.0.0.1:7447"]);
        assert_eq!(s.runtime.session.lease_ms, Some(1500));
        assert_eq!(s.nodes.map(NodeId::get), [3, 4]);
        a.robot = Some("r7".into());
        a.connect = Some(vec!["tcp/127.0.0.1:7000".into()]);
        a.nodes = Some(vec![5, 6]);
        a.track_width_m = Some(0.52);
        let s = resolve(&a).unwrap();
        assert_eq!(s.runtime.keys.robot(), "r7");
        assert_eq!(s.runtime.session.connect, ["tcp/127.0.0.1:7000"]);
        assert_eq!(s.nodes.map(NodeId::get), [5, 6]);
        assert!((s.track_width_m - 0.52).abs() < 1e-12);
        assert_eq!(s.runtime.keys.team(), "iseporto", "the file still counts");
    }

    #[test]
    fn a_controller_source_reads_its_wheels_settings() {
        let mut a = args("r1");
        a.source = Some("vesc:can1".into());
        a.controller_ids = Some(vec![10, 11]);
        a.status_rate_hz = Some(500.0);
        a.pole_pairs = Some(14.0);
        a.gear_ratio = Some(12.0);
        let s = resolve(&a).unwrap();
        assert!(matches!(&s.source, Source::Can { interface } if interface == "can1"));
        let c = s.controllers.unwrap();
        assert_eq!(c.controller, MotorController::Vesc);
        assert_eq!(c.ids, [10, 11]);
        let setup = c.setup();
        assert!((setup.drive.gear_ratio - 12.0).abs() < 1e-6);
        assert!((setup.drive.pole_pairs - 14.0).abs() < 1e-6);
        assert_eq!(c.timeout_ms, DEFAULT_SILENCE_MS);
        // The same by `can:` and the controller named, and the simulator too.
        a.source = Some("can:can1".into());
        a.controller = Some("vesc".into());
        assert_eq!(resolve(&a).unwrap().controllers, Some(c));
        a.source = None;
        a.controller = Some("odrive".into());
        let s = resolve(&a).unwrap();
        assert!(matches!(s.source, Source::Sim { .. }));
        assert_eq!(
            s.controllers.map(|c| c.controller),
            Some(MotorController::Odrive)
        );
        assert!(resolve(&args("r1")).unwrap().controllers.is_none());
    }

    #[test]
    fn bad_settings_name_what_is_wrong() {
        let err = |a: &RunArgs| resolve(a).unwrap_err().to_string();
        assert!(err(&RunArgs::default()).starts_with("robot: required"));
        assert!(err(&args("r/1")).starts_with("robot:"));
        let mut a = args("r1");
        a.source = Some("usb:0".into());
        assert!(err(&a).contains("none of sim"), "{}", err(&a));
        a.source = Some("sim:no_such_scenario".into());
        assert!(err(&a).contains("no_such_scenario"), "{}", err(&a));
        a.source = Some("candump:/no/such/log".into());
        assert!(err(&a).contains("not a readable file"), "{}", err(&a));
        a.source = Some("vesc:".into());
        assert!(err(&a).contains("needs an interface"), "{}", err(&a));
        a.source = Some("vesc:can0".into());
        a.controller = Some("odrive".into());
        assert!(
            err(&a).starts_with("controller: 'odrive' against"),
            "{}",
            err(&a)
        );
        a.controller = Some("stepper".into());
        assert!(
            err(&a).contains("none of datcos, vesc, odrive"),
            "{}",
            err(&a)
        );
        a.controller = None;
        a.controller_ids = Some(vec![3, 3]);
        assert!(
            err(&a).starts_with("controller_ids: the two wheels"),
            "{}",
            err(&a)
        );
        a.source = Some("odrive:can0".into());
        a.controller_ids = Some(vec![1, 64]);
        assert!(err(&a).contains("0 to 63"), "{}", err(&a));
        a.controller_ids = None;
        a.status_rate_hz = Some(2000.0);
        assert!(err(&a).starts_with("status_rate_hz:"), "{}", err(&a));
        a.status_rate_hz = None;
        a.source = None;
        a.connect = Some(vec!["carrier-pigeon".into()]);
        assert!(err(&a).starts_with("connect:"), "{}", err(&a));
        a.connect = None;
        a.pace = Some("ludicrous".into());
        assert!(err(&a).starts_with("pace:"), "{}", err(&a));
        a.pace = None;
        a.nodes = Some(vec![1]);
        assert!(err(&a).starts_with("nodes: two ids"), "{}", err(&a));
        a.nodes = Some(vec![2, 2]);
        assert!(err(&a).starts_with("nodes: the two wheels"), "{}", err(&a));
        a.nodes = None;
        a.lease_ms = Some(10);
        assert_eq!(err(&a), "lease_ms: 10 is outside 100 to 60000");
        let dir = datcos_testkit::temp_dir("settings");
        let path = write(dir.path(), "unknown.toml", "robot = \"r1\"\nturbo = true\n");
        let e = err(&RunArgs {
            config: Some(path),
            ..RunArgs::default()
        });
        assert!(e.contains("turbo"), "{e}");
    }

    #[test]
    fn a_zenoh_configuration_file_is_read_and_a_bad_one_named() {
        let dir = datcos_testkit::temp_dir("settings");
        let good = write(
            dir.path(),
            "good.json5",
            "{ transport: { link: { tls: { enable_mtls: true } } } }",
        );
        let mut a = args("r1");
        a.zenoh_config = Some(good.clone());
        let s = resolve(&a).unwrap();
        assert_eq!(s.runtime.session.base_config.as_ref(), Some(&good));
        // The session starts from it, with the settings' endpoints on top.
        let config =
            datcos_net::session::config(datcos_net::session::Mode::Peer, &s.runtime.session)
                .unwrap();
        assert_eq!(
            config.get_json("transport/link/tls/enable_mtls").unwrap(),
            "true"
        );
        assert!(
            config
                .get_json("connect/endpoints")
                .unwrap()
                .contains("7447")
        );
        a.zenoh_config = Some(write(dir.path(), "bad.json5", "{ mode: "));
        let e = resolve(&a).unwrap_err().to_string();
        assert!(e.starts_with("zenoh_config:"), "{e}");
    }
}
