//! The server's settings: built-in defaults, then a TOML file, then the
//! environment (`DATCOS_*`), then flags, validated once.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::ingest::ZenohOptions;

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

/// The server's flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ServerArgs {
    /// TOML settings file; its keys are these flags' long names with `_` for `-`.
    #[arg(long, env = "DATCOS_SERVER_CONFIG", global = true)]
    pub config: Option<PathBuf>,
    /// HTTP address of the API and dashboard [default: 127.0.0.1:8080].
    #[arg(long, env = "DATCOS_HTTP", global = true)]
    pub http: Option<String>,
    /// Endpoint the embedded Zenoh router listens on; repeat for several [default: tcp/0.0.0.0:7447].
    #[arg(
        long = "zenoh-listen",
        env = "DATCOS_ZENOH_LISTEN",
        value_delimiter = ',',
        global = true
    )]
    pub zenoh_listen: Vec<String>,
    /// Join an existing zenohd at this endpoint instead of embedding a router.
    #[arg(
        long = "zenoh-connect",
        env = "DATCOS_ZENOH_CONNECT",
        value_delimiter = ',',
        global = true
    )]
    pub zenoh_connect: Vec<String>,
    /// The team whose robots this server follows [default: datcos].
    #[arg(long, env = "DATCOS_TEAM", global = true)]
    pub team: Option<String>,
    /// Directory of the MCAP recordings [default: recordings].
    #[arg(long, env = "DATCOS_RECORD_DIR", global = true)]
    pub record_dir: Option<PathBuf>,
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
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSettings {
    http: Option<String>,
    zenoh_listen: Option<Vec<String>>,
    zenoh_connect: Option<Vec<String>>,
    team: Option<String>,
    record_dir: Option<PathBuf>,
    token_file: Option<PathBuf>,
    state_dir: Option<PathBuf>,
    alert_slip_share: Option<f64>,
    alert_health_score: Option<f64>,
    zenoh_config: Option<PathBuf>,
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
    /// The token's file.
    pub token_file: PathBuf,
    /// The server's state.
    pub state_dir: PathBuf,
    /// Alert limits.
    pub limits: crate::alerts::Limits,
}

/// A setting is wrong: `setting` names it.
#[derive(Debug, thiserror::Error)]
#[error("{setting}: {reason}")]
pub struct SettingsError {
    /// The flag or file key.
    pub setting: String,
    /// What is wrong.
    pub reason: String,
}

fn invalid(setting: &str, reason: impl Into<String>) -> SettingsError {
    SettingsError {
        setting: setting.to_owned(),
        reason: reason.into(),
    }
}

fn read_file(path: &Path) -> Result<FileSettings, SettingsError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| invalid("config", format!("{}: {e}", path.display())))?;
    toml::from_str(&text).map_err(|e| invalid("config", format!("{}: {e}", path.display())))
}

fn endpoints(setting: &str, list: Vec<String>) -> Result<Vec<String>, SettingsError> {
    for endpoint in &list {
        if endpoint.parse::<zenoh::config::EndPoint>().is_err() || !endpoint.contains('/') {
            return Err(invalid(
                setting,
                format!("'{endpoint}' is not a Zenoh endpoint (like tcp/0.0.0.0:7447)"),
            ));
        }
    }
    Ok(list)
}

/// Flags (and environment) over the file over the defaults.
pub fn resolve(args: &ServerArgs) -> Result<Settings, SettingsError> {
    let file = match &args.config {
        Some(path) => read_file(path)?,
        None => FileSettings::default(),
    };
    let http = args
        .http
        .clone()
        .or(file.http)
        .unwrap_or_else(|| DEFAULT_HTTP.to_owned());
    let http: SocketAddr = http.parse().map_err(|_| {
        invalid(
            "http",
            format!("'{http}' is not an address like 127.0.0.1:8080"),
        )
    })?;
    let pick = |flag: &[String], file: Option<Vec<String>>, default: &[&str]| {
        if flag.is_empty() {
            file.unwrap_or_else(|| default.iter().map(|s| (*s).to_owned()).collect())
        } else {
            flag.to_vec()
        }
    };
    let listen = endpoints(
        "zenoh-listen",
        pick(
            &args.zenoh_listen,
            file.zenoh_listen,
            &[DEFAULT_ZENOH_LISTEN],
        ),
    )?;
    let connect = endpoints(
        "zenoh-connect",
        pick(&args.zenoh_connect, file.zenoh_connect, &[]),
    )?;
    let base_config = args.zenoh_config.clone().or(file.zenoh_config);
    if let Some(path) = &base_config {
        zenoh::Config::from_file(path)
            .map_err(|e| invalid("zenoh-config", format!("{}: {e}", path.display())))?;
    }
    let team = args
        .team
        .clone()
        .or(file.team)
        .unwrap_or_else(|| DEFAULT_TEAM.to_owned());
    datcos_net::names::check_name(&team).map_err(|e| invalid("team", e.to_string()))?;
    let state_dir = args
        .state_dir
        .clone()
        .or(file.state_dir)
        .unwrap_or_else(|| PathBuf::from(DEFAULT_STATE_DIR));
    let slip_share = args
        .alert_slip_share
        .or(file.alert_slip_share)
        .unwrap_or(crate::alerts::DEFAULT_SLIP_SHARE);
    if !(0.0..=1.0).contains(&slip_share) {
        return Err(invalid("alert-slip-share", "must be within 0 to 1"));
    }
    let health_score = args
        .alert_health_score
        .or(file.alert_health_score)
        .unwrap_or(crate::alerts::DEFAULT_HEALTH_SCORE);
    if !(0.0..=100.0).contains(&health_score) {
        return Err(invalid("alert-health-score", "must be within 0 to 100"));
    }
    Ok(Settings {
        limits: crate::alerts::Limits {
            slip_share,
            health_score,
        },
        http,
        zenoh: ZenohOptions {
            listen,
            connect,
            base_config,
        },
        team,
        record_dir: args
            .record_dir
            .clone()
            .or(file.record_dir)
            .unwrap_or_else(|| PathBuf::from(DEFAULT_RECORD_DIR)),
        token_file: args
            .token_file
            .clone()
            .or(file.token_file)
            .unwrap_or_else(|| state_dir.join("token")),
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
        // Every key of the file's struct is written out in the example.
        let text = std::fs::read_to_string(example).unwrap();
        for key in [
            "http",
            "zenoh_listen",
            "zenoh_connect",
            "team",
            "record_dir",
            "state_dir",
            "token_file",
            "alert_slip_share",
            "alert_health_score",
            "zenoh_config",
        ] {
            // A key with no default is shown commented out.
            assert!(
                text.lines().any(|l| l.starts_with(&format!("{key} =")))
                    || text.lines().any(|l| l.starts_with(&format!("# {key} ="))),
                "{key}"
            );
        }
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
                zenoh_listen: vec!["7447".into()],
                ..ServerArgs::default()
            })
            .starts_with("zenoh-listen:")
        );
        assert!(
            err(ServerArgs {
                team: Some("a b".into()),
                ..ServerArgs::default()
            })
            .starts_with("team:")
        );
        let not_json5 =
            std::env::temp_dir().join(format!("datcos-zenoh-{}.json5", std::process::id()));
        std::fs::write(&not_json5, "{ mode: ").unwrap();
        assert!(
            err(ServerArgs {
                zenoh_config: Some(not_json5.clone()),
                ..ServerArgs::default()
            })
            .starts_with("zenoh-config:")
        );
        std::fs::remove_file(not_json5).unwrap();
    }
}
