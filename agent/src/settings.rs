//! The agent's settings: built-in defaults, then a TOML file, then the
//! environment (`DATCOS_*`), then flags, each overriding the one before,
//! validated once into [`Settings`]. Errors name the flag, variable or
//! file key at fault.

use std::path::{Path, PathBuf};
use std::time::Duration;

use datcos_core::can::NodeId;
use datcos_sim::scenario::Scenario;
use serde::Deserialize;

use crate::net::event_log;
use crate::net::runtime::RuntimeConfig;
use crate::realtime::rt_loop::LoopPace;
use datcos_core::telemetry::keys::RobotKeys;
use datcos_net::session::SessionOptions;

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
/// The link protocols this build of Zenoh speaks.
const LINK_PROTOCOLS: [&str; 6] = ["tcp", "udp", "tls", "quic", "ws", "unixsock-stream"];

/// Node ids of the left and right wheels.
pub const DEFAULT_NODES: [u8; 2] = [1, 2];
/// Track width of a real robot when none is configured, m.
pub const DEFAULT_TRACK_WIDTH_M: f64 = 0.4;

/// The flags of a run (`datcos-agent --robot r1 ...`); each may also come
/// from the environment.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct RunArgs {
    /// This robot's name: its key prefix is `datcos/@v1/<team>/<robot>/`.
    #[arg(long, env = "DATCOS_ROBOT")]
    pub robot: Option<String>,
    /// The team's name [default: datcos].
    #[arg(long, env = "DATCOS_TEAM")]
    pub team: Option<String>,
    /// Zenoh endpoint of the coach's router; repeat for several [default: tcp/127.0.0.1:7447].
    #[arg(long = "connect", env = "DATCOS_CONNECT", value_delimiter = ',')]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on as well (none by default: a robot only connects out).
    #[arg(long = "listen", env = "DATCOS_LISTEN", value_delimiter = ',')]
    pub listen: Vec<String>,
    /// TOML settings file; its keys are these flags' long names with `_` for `-`.
    #[arg(long, env = "DATCOS_CONFIG")]
    pub config: Option<PathBuf>,
    /// Where the wheels' data comes from: `sim[:SCENARIO]` (a built-in name
    /// or a .toml file; `match` by default), `can:IFACE`, or `candump:FILE`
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
    /// A Zenoh configuration file (JSON5) to start the session from: TLS
    /// certificates, user and password (see deploy/zenoh/). The endpoints,
    /// lease and compression above override what it says of them.
    #[arg(long, env = "DATCOS_ZENOH_CONFIG")]
    pub zenoh_config: Option<PathBuf>,
}

/// The TOML file: the same names as the flags.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSettings {
    robot: Option<String>,
    team: Option<String>,
    connect: Option<Vec<String>>,
    listen: Option<Vec<String>>,
    source: Option<String>,
    pace: Option<String>,
    state_dir: Option<PathBuf>,
    seed: Option<u64>,
    lease_ms: Option<u64>,
    state_batch_ms: Option<u64>,
    event_buffer: Option<usize>,
    boot_timeout_ms: Option<u64>,
    compression: Option<bool>,
    tracker_pose: Option<bool>,
    zenoh_config: Option<PathBuf>,
    /// CAN node ids of the left and right wheels (real robots).
    nodes: Option<[u8; 2]>,
    /// Track width of a real robot, m.
    track_width_m: Option<f64>,
}

/// A setting is wrong.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// A value is missing or invalid; `setting` names it.
    #[error("{setting}: {reason}")]
    Invalid {
        /// The flag or file key.
        setting: String,
        /// What is wrong.
        reason: String,
    },
    /// The settings file could not be read.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

fn invalid(setting: &str, reason: impl Into<String>) -> SettingsError {
    SettingsError::Invalid {
        setting: setting.to_owned(),
        reason: reason.into(),
    }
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
}

/// A name that is one Zenoh key chunk and reads well in a file name.
fn check_name(setting: &str, name: &str) -> Result<(), SettingsError> {
    datcos_net::names::check_name(name).map_err(|e| invalid(setting, e.to_string()))
}

fn read_file(path: &Path) -> Result<FileSettings, SettingsError> {
    let text = std::fs::read_to_string(path).map_err(|e| SettingsError::File {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    toml::from_str(&text).map_err(|e| SettingsError::File {
        path: path.to_owned(),
        reason: e.to_string(),
    })
}

fn parse_source(text: &str) -> Result<Source, SettingsError> {
    let (kind, rest) = text.split_once(':').unwrap_or((text, ""));
    match kind {
        "sim" => {
            let name = if rest.is_empty() {
                DEFAULT_SCENARIO
            } else {
                rest
            };
            let scenario = datcos_sim::scenario::load(name).map_err(|e| {
                let e = anyhow::Error::from(e);
                invalid("source", format!("scenario '{name}': {e:#}"))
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
                return Err(invalid(
                    "source",
                    format!("candump log '{rest}' is not a readable file"),
                ));
            }
            Ok(Source::Candump { path })
        }
        "can" | "candump" => Err(invalid(
            "source",
            format!("'{text}' needs a name after the colon"),
        )),
        _ => Err(invalid(
            "source",
            format!("'{text}' is none of sim[:SCENARIO], can:IFACE, candump:FILE"),
        )),
    }
}

fn parse_pace(text: &str) -> Result<LoopPace, SettingsError> {
    match text {
        "realtime" => Ok(LoopPace::Every(Duration::from_millis(1))),
        "fastest" => Ok(LoopPace::Fastest),
        other => Err(invalid(
            "pace",
            format!("'{other}' is neither realtime nor fastest"),
        )),
    }
}

/// The numeric settings, checked against their ranges.
struct Numbers {
    lease_ms: u64,
    state_batch_ms: u64,
    event_buffer: usize,
    boot_timeout_ms: u64,
}

fn numbers(args: &RunArgs, file: &FileSettings) -> Result<Numbers, SettingsError> {
    let lease_ms = args.lease_ms.or(file.lease_ms).unwrap_or(DEFAULT_LEASE_MS);
    if !(100..=60_000).contains(&lease_ms) {
        return Err(invalid("lease_ms", "must be within 100..=60000"));
    }
    let state_batch_ms = args
        .state_batch_ms
        .or(file.state_batch_ms)
        .unwrap_or(DEFAULT_STATE_BATCH_MS);
    if state_batch_ms > 5000 {
        return Err(invalid("state_batch_ms", "must be at most 5000"));
    }
    let event_buffer = args
        .event_buffer
        .or(file.event_buffer)
        .unwrap_or(event_log::DEFAULT_CAPACITY);
    if !(1..=10_000_000).contains(&event_buffer) {
        return Err(invalid("event_buffer", "must be within 1..=10000000"));
    }
    let boot_timeout_ms = args
        .boot_timeout_ms
        .or(file.boot_timeout_ms)
        .unwrap_or(DEFAULT_BOOT_TIMEOUT_MS);
    if boot_timeout_ms > 60_000 {
        return Err(invalid("boot_timeout_ms", "must be at most 60000"));
    }
    Ok(Numbers {
        lease_ms,
        state_batch_ms,
        event_buffer,
        boot_timeout_ms,
    })
}

/// Flags (and environment) over the file over the defaults, validated.
pub fn resolve(args: &RunArgs) -> Result<Settings, SettingsError> {
    let file = match &args.config {
        Some(path) => read_file(path)?,
        None => FileSettings::default(),
    };
    let numbers = numbers(args, &file)?;
    let robot = args.robot.clone().or(file.robot).ok_or_else(|| {
        invalid(
            "robot",
            "required: --robot NAME, DATCOS_ROBOT or `robot` in the file",
        )
    })?;
    check_name("robot", &robot)?;
    let team = args
        .team
        .clone()
        .or(file.team)
        .unwrap_or_else(|| DEFAULT_TEAM.to_owned());
    check_name("team", &team)?;
    let pick = |flag: &[String], file: Option<Vec<String>>, default: &[&str]| {
        if !flag.is_empty() {
            flag.to_vec()
        } else if let Some(file) = file {
            file
        } else {
            default.iter().map(|s| (*s).to_owned()).collect()
        }
    };
    let connect = pick(&args.connect, file.connect, &[DEFAULT_CONNECT]);
    let listen = pick(&args.listen, file.listen, &[]);
    if connect.is_empty() && listen.is_empty() {
        return Err(invalid("connect", "no endpoint to connect to or listen on"));
    }
    for endpoint in connect.iter().chain(&listen) {
        let protocol = endpoint.split('/').next().unwrap_or_default();
        if endpoint.parse::<zenoh::config::EndPoint>().is_err()
            || !LINK_PROTOCOLS.contains(&protocol)
        {
            return Err(invalid(
                "connect",
                format!("'{endpoint}' is not a Zenoh endpoint (like tcp/192.168.1.10:7447)"),
            ));
        }
    }
    let source = parse_source(
        args.source
            .as_deref()
            .or(file.source.as_deref())
            .unwrap_or("sim"),
    )?;
    let pace = parse_pace(
        args.pace
            .as_deref()
            .or(file.pace.as_deref())
            .unwrap_or("realtime"),
    )?;
    let nodes = file.nodes.unwrap_or(DEFAULT_NODES);
    let nodes = [0, 1].map(|i| NodeId::new(nodes[i]));
    let [Ok(left), Ok(right)] = nodes else {
        return Err(invalid("nodes", "node ids are 1 to 15"));
    };
    if left == right {
        return Err(invalid("nodes", "the two wheels need two nodes"));
    }
    let base_config = args.zenoh_config.clone().or(file.zenoh_config);
    if let Some(path) = &base_config {
        zenoh::Config::from_file(path)
            .map_err(|e| invalid("zenoh_config", format!("{}: {e}", path.display())))?;
    }
    let track_width_m = file.track_width_m.unwrap_or(DEFAULT_TRACK_WIDTH_M);
    if !(track_width_m.is_finite() && track_width_m > 0.05 && track_width_m < 5.0) {
        return Err(invalid("track_width_m", "must be between 0.05 and 5 m"));
    }
    Ok(Settings {
        runtime: RuntimeConfig {
            keys: RobotKeys::new(&team, &robot),
            session: SessionOptions {
                listen,
                connect,
                multicast_scouting: false,
                lease_ms: Some(numbers.lease_ms),
                compression: args.compression.or(file.compression).unwrap_or(true),
                base_config,
            },
            state_batch: Duration::from_millis(numbers.state_batch_ms),
            event_buffer: numbers.event_buffer,
            boot_timeout: Duration::from_millis(numbers.boot_timeout_ms),
            state_dir: args
                .state_dir
                .clone()
                .or(file.state_dir)
                .unwrap_or_else(|| PathBuf::from(DEFAULT_STATE_DIR)),
            pace,
            tracker_pose: args.tracker_pose.or(file.tracker_pose).unwrap_or(false),
        },
        source,
        seed: args.seed.or(file.seed).unwrap_or(1),
        nodes: [left, right],
        track_width_m,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn args(robot: &str) -> RunArgs {
        RunArgs {
            robot: Some(robot.into()),
            ..RunArgs::default()
        }
    }

    fn file(name: &str, text: &str) -> PathBuf {
        let path = std::env::temp_dir().join(format!(
            "datcos-settings-{name}-{}.toml",
            std::process::id()
        ));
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
    fn flags_override_the_file_which_overrides_the_defaults() {
        let path = file(
            "layers",
            "robot = \"from-file\"\nteam = \"iseporto\"\nconnect = [\"tcp/10.0.0.1:7447\"]\nlease_ms = 1500\n",
        );
        let mut a = RunArgs {
            config: Some(path.clone()),
            ..RunArgs::default()
        };
        let s = resolve(&a).unwrap();
        assert_eq!(s.runtime.keys.robot(), "from-file");
        assert_eq!(s.runtime.keys.team(), "iseporto");
        assert_eq!(s.runtime.session.connect, ["tcp/10.0.0.1:7447"]);
        assert_eq!(s.runtime.session.lease_ms, Some(1500));
        a.robot = Some("r7".into());
        a.connect = vec!["tcp/127.0.0.1:7000".into()];
        let s = resolve(&a).unwrap();
        assert_eq!(s.runtime.keys.robot(), "r7");
        assert_eq!(s.runtime.session.connect, ["tcp/127.0.0.1:7000"]);
        assert_eq!(s.runtime.keys.team(), "iseporto", "the file still counts");
        std::fs::remove_file(path).unwrap();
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
        a.source = None;
        a.connect = vec!["carrier-pigeon".into()];
        assert!(err(&a).starts_with("connect:"), "{}", err(&a));
        a.connect.clear();
        a.pace = Some("ludicrous".into());
        assert!(err(&a).starts_with("pace:"), "{}", err(&a));
        let path = file("unknown", "robot = \"r1\"\nturbo = true\n");
        let e = err(&RunArgs {
            config: Some(path.clone()),
            ..RunArgs::default()
        });
        assert!(e.contains("turbo"), "{e}");
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn a_zenoh_configuration_file_is_read_and_a_bad_one_named() {
        let json5 = |name: &str, text: &str| {
            let path =
                std::env::temp_dir().join(format!("datcos-{name}-{}.json5", std::process::id()));
            std::fs::write(&path, text).unwrap();
            path
        };
        let good = json5(
            "zenoh-good",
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
        let bad = json5("zenoh-bad", "{ mode: ");
        a.zenoh_config = Some(bad.clone());
        let e = resolve(&a).unwrap_err().to_string();
        assert!(e.starts_with("zenoh_config:"), "{e}");
        std::fs::remove_file(good).unwrap();
        std::fs::remove_file(bad).unwrap();
    }
}
