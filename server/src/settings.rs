//! The server's settings: built-in defaults, then a TOML file, then the
//! environment (`DATCOS_*`), then flags (layered by
//! [`datcos_net::settings`]), validated once. Errors name the setting by
//! its file key.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use datcos_net::settings::{self as layers, SettingsError};
use serde::{Deserialize, Serialize};

use crate::ingest::ZenohOptions;
use crate::recorder::{DEFAULT_MAX_AGE, DEFAULT_MAX_BYTES};

/// HTTP address when none is given.
pub const DEFAULT_HTTP: &str = "127.0.0.1:8080";
/// The embedded router's endpoint when none is given.
pub const DEFAULT_ZENOH_LISTEN: &str = "tcp/0.0.0.0:7447";
/// Team name when none is given.
pub const DEFAULT_TEAM: &str = "datcos";
/// Recordings directory when none is given.
pub const DEFAULT_RECORD_DIR: &str = "recordings";
/// The server's own state (thresholds, token) when no directory is given.
pub const DEFAULT_STATE_DIR: &str = "datcos-server-state";

/// The server's settings: each one a flag (of every subcommand), a
/// `DATCOS_*` variable and a key of the `--config` file.
#[derive(Debug, Clone, Default, clap::Args, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServerArgs {
    /// TOML settings file; its keys are these flags' long names with `_` for `-`.
    #[arg(long, env = "DATCOS_SERVER_CONFIG", global = true)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// HTTP address of the API and dashboard [default: 127.0.0.1:8080].
    #[arg(long, env = "DATCOS_HTTP", global = true)]
    pub http: Option<String>,
    /// Endpoint the embedded Zenoh router listens on; repeat for several [default: tcp/0.0.0.0:7447].
    #[arg(
        long,
        env = "DATCOS_ZENOH_LISTEN",
        value_delimiter = ',',
        global = true
    )]
    pub zenoh_listen: Option<Vec<String>>,
    /// Join an existing zenohd at this endpoint instead of embedding a router.
    #[arg(
        long,
        env = "DATCOS_ZENOH_CONNECT",
        value_delimiter = ',',
        global = true
    )]
    pub zenoh_connect: Option<Vec<String>>,
    /// The team whose robots this server follows [default: datcos].
    #[arg(long, env = "DATCOS_TEAM", global = true)]
    pub team: Option<String>,
    /// Directory of the MCAP recordings [default: recordings].
    #[arg(long, env = "DATCOS_RECORD_DIR", global = true)]
    pub record_dir: Option<PathBuf>,
    /// Start a new recording file past this size, MiB [default: 1024].
    #[arg(long, env = "DATCOS_RECORD_MAX_MIB", global = true)]
    pub record_max_mib: Option<u64>,
    /// Start a new recording file past this age, minutes [default: 60].
    #[arg(long, env = "DATCOS_RECORD_MAX_MINUTES", global = true)]
    pub record_max_minutes: Option<f64>,
    /// File holding the write token; made (0600) with a fresh token if missing
    /// [default: `STATE_DIR/token`].
    #[arg(long, env = "DATCOS_TOKEN_FILE", global = true)]
    pub token_file: Option<PathBuf>,
    /// Directory of the server's thresholds book and token [default: datcos-server-state].
    #[arg(long, env = "DATCOS_STATE_DIR", global = true)]
    pub state_dir: Option<PathBuf>,
    /// Alert when a robot's slip share over the last minute exceeds this, 0 to 1 [default: 0.25].
    #[arg(long, env = "DATCOS_ALERT_SLIP_SHARE", global = true)]
    pub alert_slip_share: Option<f64>,
    /// Alert when a robot's health score falls below this, 0 to 100 [default: 50].
    #[arg(long, env = "DATCOS_ALERT_HEALTH_SCORE", global = true)]
    pub alert_health_score: Option<f64>,
    /// A Zenoh configuration file (JSON5) to start the session from: TLS
    /// certificates, access control of the embedded router (see
    /// deploy/zenoh/). The endpoints above override what it says of them.
    #[arg(long, env = "DATCOS_ZENOH_CONFIG", global = true)]
    pub zenoh_config: Option<PathBuf>,
    /// Serve the Foxglove WebSocket protocol at HOST:PORT for the Foxglove
    /// app, or `off` [default: off; 127.0.0.1:8765 in the demo].
    #[arg(long, env = "DATCOS_FOXGLOVE", global = true)]
    pub foxglove: Option<String>,
    /// Let Foxglove clients set threshold parameters (the protocol has no
    /// authentication: anyone who reaches the port could) [default: false].
    #[arg(
        long,
        env = "DATCOS_FOXGLOVE_WRITES",
        global = true,
        num_args = 0..=1,
        default_missing_value = "true"
    )]
    pub foxglove_writes: Option<bool>,
}

/// Whether and where the Foxglove endpoint listens.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FoxgloveSetting {
    /// Nothing said: off, but the demo serves it at its own address.
    Unset,
    /// Off.
    Off,
    /// At this address.
    At(SocketAddr),
    /// At this address if it is free, else off with a warning (the demo's
    /// own address, which another demo may hold).
    Preferred(SocketAddr),
}

/// When the recorder starts its next file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rotation {
    /// Past this size, bytes.
    pub max_bytes: u64,
    /// Past this age.
    pub max_age: Duration,
}

impl Default for Rotation {
    fn default() -> Self {
        Self {
            max_bytes: DEFAULT_MAX_BYTES,
            max_age: DEFAULT_MAX_AGE,
        }
    }
}

/// The validated settings.
#[derive(Debug, Clone)]
pub struct Settings {
    /// HTTP address.
    pub http: SocketAddr,
    /// Zenoh.
    pub zenoh: ZenohOptions,
    /// Team.
    pub team: String,
    /// Recordings.
    pub record_dir: PathBuf,
    /// A recording file's size and age before the next file starts.
    pub rotation: Rotation,
    /// The token's file.
    pub token_file: PathBuf,
    /// The server's state.
    pub state_dir: PathBuf,
    /// Alert limits.
    pub limits: crate::alerts::Limits,
    /// The Foxglove live endpoint.
    pub foxglove: FoxgloveSetting,
    /// Whether Foxglove clients may set parameters.
    pub foxglove_writes: bool,
}

/// Flags (and environment) over the file over the defaults.
///
/// # Errors
/// The first setting that is wrong, by its file key.
pub fn resolve(args: &ServerArgs) -> Result<Settings, SettingsError> {
    let s = layers::over_file(args, args.config.as_deref())?;
    let http = s.http.unwrap_or_else(|| DEFAULT_HTTP.to_owned());
    let http: SocketAddr = http.parse().map_err(|_| {
        SettingsError::invalid(
            "http",
            format!("'{http}' is not an address like 127.0.0.1:8080"),
        )
    })?;
    let foxglove = match s.foxglove.as_deref() {
        None => FoxgloveSetting::Unset,
        Some("off") => FoxgloveSetting::Off,
        Some(address) => FoxgloveSetting::At(address.parse().map_err(|_| {
            SettingsError::invalid(
                "foxglove",
                format!("'{address}' is neither an address like 127.0.0.1:8765 nor 'off'"),
            )
        })?),
    };
    let state_dir = s
        .state_dir
        .unwrap_or_else(|| PathBuf::from(DEFAULT_STATE_DIR));
    Ok(Settings {
        limits: crate::alerts::Limits {
            slip_share: layers::within(
                "alert_slip_share",
                s.alert_slip_share
                    .unwrap_or(crate::alerts::DEFAULT_SLIP_SHARE),
                0.0..=1.0,
            )?,
            health_score: layers::within(
                "alert_health_score",
                s.alert_health_score
                    .unwrap_or(crate::alerts::DEFAULT_HEALTH_SCORE),
                0.0..=100.0,
            )?,
        },
        http,
        foxglove,
        foxglove_writes: s.foxglove_writes.unwrap_or(false),
        zenoh: ZenohOptions {
            listen: layers::endpoints(
                "zenoh_listen",
                s.zenoh_listen
                    .unwrap_or_else(|| vec![DEFAULT_ZENOH_LISTEN.to_owned()]),
            )?,
            connect: layers::endpoints("zenoh_connect", s.zenoh_connect.unwrap_or_default())?,
            base_config: layers::zenoh_config("zenoh_config", s.zenoh_config)?,
        },
        team: layers::name("team", s.team.unwrap_or_else(|| DEFAULT_TEAM.to_owned()))?,
        record_dir: s
            .record_dir
            .unwrap_or_else(|| PathBuf::from(DEFAULT_RECORD_DIR)),
        rotation: Rotation {
            max_bytes: layers::within(
                "record_max_mib",
                s.record_max_mib.unwrap_or(DEFAULT_MAX_BYTES >> 20),
                1..=1 << 20,
            )? << 20,
            max_age: Duration::from_secs_f64(
                layers::within(
                    "record_max_minutes",
                    s.record_max_minutes
                        .unwrap_or(DEFAULT_MAX_AGE.as_secs_f64() / 60.0),
                    0.1..=10_080.0,
                )? * 60.0,
            ),
        },
        token_file: s.token_file.unwrap_or_else(|| state_dir.join("token")),
        state_dir,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn defaults_embed_a_router_and_serve_on_localhost() {
        let s = resolve(&ServerArgs::default()).unwrap();
        assert_eq!(s.http.to_string(), DEFAULT_HTTP);
        assert_eq!(s.zenoh.listen, [DEFAULT_ZENOH_LISTEN]);
        assert!(s.zenoh.connect.is_empty());
        assert_eq!(s.token_file, PathBuf::from(DEFAULT_STATE_DIR).join("token"));
    }

    #[test]
    fn every_setting_is_a_flag_a_variable_and_a_file_key() {
        // The settings file's own variable is DATCOS_SERVER_CONFIG, apart
        // from the agent's DATCOS_CONFIG on a machine that runs both.
        assert_eq!(
            layers::layer_mismatches::<ServerArgs>(&["config"]),
            Vec::<String>::new()
        );
    }

    #[test]
    fn the_example_file_holds_every_key_at_its_default() {
        let example =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../deploy/server.example.toml");
        let from_file = resolve(&ServerArgs {
            config: Some(example.clone()),
            ..ServerArgs::default()
        })
        .unwrap();
        let defaults = resolve(&ServerArgs::default()).unwrap();
        assert_eq!(format!("{from_file:?}"), format!("{defaults:?}"));
        let text = std::fs::read_to_string(example).unwrap();
        assert_eq!(
            layers::keys_missing_from::<ServerArgs>(&text),
            Vec::<String>::new()
        );
    }

    #[test]
    fn flags_override_the_file() {
        let dir = datcos_testkit::temp_dir("server-settings");
        let path = dir.path().join("server.toml");
        std::fs::write(&path, "team = \"iseporto\"\nalert_health_score = 30.0\n").unwrap();
        let mut args = ServerArgs {
            config: Some(path),
            ..ServerArgs::default()
        };
        let s = resolve(&args).unwrap();
        assert_eq!(s.team, "iseporto");
        assert!((s.limits.health_score - 30.0).abs() < 1e-12);
        assert_eq!(s.rotation.max_age, Duration::from_secs(3600));
        args.record_max_minutes = Some(10.0);
        args.record_max_mib = Some(64);
        let s = resolve(&args).unwrap();
        assert_eq!(s.rotation.max_age, Duration::from_secs(600));
        assert_eq!(s.rotation.max_bytes, 64 << 20);
        args.alert_health_score = Some(70.0);
        let s = resolve(&args).unwrap();
        assert!((s.limits.health_score - 70.0).abs() < 1e-12);
        assert_eq!(s.team, "iseporto", "the file still counts");
    }

    #[test]
    fn bad_settings_name_the_setting() {
        let err = |a: ServerArgs| resolve(&a).unwrap_err().to_string();
        assert!(
            err(ServerArgs {
                http: Some("localhost".into()),
                ..ServerArgs::default()
            })
            .starts_with("http:")
        );
        assert!(
            err(ServerArgs {
                zenoh_listen: Some(vec!["7447".into()]),
                ..ServerArgs::default()
            })
            .starts_with("zenoh_listen:")
        );
        assert!(
            err(ServerArgs {
                team: Some("a b".into()),
                ..ServerArgs::default()
            })
            .starts_with("team:")
        );
        assert_eq!(
            err(ServerArgs {
                alert_slip_share: Some(1.5),
                ..ServerArgs::default()
            }),
            "alert_slip_share: 1.5 is outside 0 to 1"
        );
        assert_eq!(
            err(ServerArgs {
                record_max_minutes: Some(0.0),
                ..ServerArgs::default()
            }),
            "record_max_minutes: 0 is outside 0.1 to 10080"
        );
        assert!(
            err(ServerArgs {
                foxglove: Some("8765".into()),
                ..ServerArgs::default()
            })
            .starts_with("foxglove: '8765' is neither an address")
        );
        let dir = datcos_testkit::temp_dir("server-settings");
        let not_json5 = dir.path().join("zenoh.json5");
        std::fs::write(&not_json5, "{ mode: ").unwrap();
        assert!(
            err(ServerArgs {
                zenoh_config: Some(not_json5),
                ..ServerArgs::default()
            })
            .starts_with("zenoh_config:")
        );
    }
}
