//! The Zenoh configuration of every DATCOS session: explicit endpoints,
//! multicast scouting off unless asked for, a lease the other side notices
//! a lost link within, compression offered, connections retried within a
//! second, all on top of an optional Zenoh file (TLS certificates, users).

use std::path::PathBuf;

use zenoh::Config;

/// Which part a session plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// A robot: opens with its router unreachable and keeps trying.
    #[default]
    Peer,
    /// A member of an existing router's network.
    Client,
    /// The router itself: the coach's embedded one.
    Router,
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Self::Peer => "peer",
            Self::Client => "client",
            Self::Router => "router",
        }
    }
}

/// How a session joins the network.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SessionOptions {
    /// Endpoints to listen on (`tcp/127.0.0.1:7447`); none for a robot.
    pub listen: Vec<String>,
    /// Endpoints to connect to, retried until they answer.
    pub connect: Vec<String>,
    /// Whether to find peers by multicast scouting (off on a match field's
    /// shared wireless network, and in tests).
    pub multicast_scouting: bool,
    /// Link lease, ms: how soon the other side notices this one is gone.
    /// `None` keeps Zenoh's 10 s.
    pub lease_ms: Option<u64>,
    /// Whether to offer compression of the link (used when the other side
    /// offers it too).
    pub compression: bool,
    /// A Zenoh configuration file (JSON5) to start from: TLS certificates,
    /// user and password. The settings above override what it says of them.
    pub base_config: Option<PathBuf>,
}

/// A configuration that Zenoh refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The base file does not read.
    #[error("{path}: {reason}")]
    File {
        /// The file.
        path: PathBuf,
        /// What Zenoh said of it.
        reason: String,
    },
    /// One setting does not take (an endpoint that is no locator, ...).
    #[error("{key}: {reason}")]
    Setting {
        /// The configuration key.
        key: &'static str,
        /// What Zenoh said of its value.
        reason: String,
    },
}

/// The configuration of a session in `mode` with `options`.
pub fn config(mode: Mode, options: &SessionOptions) -> Result<Config, ConfigError> {
    let mut config = match &options.base_config {
        Some(path) => Config::from_file(path).map_err(|e| ConfigError::File {
            path: path.clone(),
            reason: e.to_string(),
        })?,
        None => Config::default(),
    };
    let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".to_owned());
    let flag = |on: bool| if on { "true" } else { "false" }.to_owned();
    let mut settings = vec![
        ("mode", format!("\"{}\"", mode.name())),
        ("listen/endpoints", list(&options.listen)),
        ("connect/endpoints", list(&options.connect)),
        (
            "scouting/multicast/enabled",
            flag(options.multicast_scouting),
        ),
        (
            "transport/unicast/compression/enabled",
            flag(options.compression),
        ),
        // A peer back in reach rejoins within a second, not Zenoh's 4 s.
        (
            "connect/retry",
            "{period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2}".to_owned(),
        ),
    ];
    if let Some(lease_ms) = options.lease_ms {
        settings.push(("transport/link/tx/lease", lease_ms.to_string()));
    }
    for (key, value) in settings {
        config
            .insert_json5(key, &value)
            .map_err(|e| ConfigError::Setting {
                key,
                reason: e.to_string(),
            })?;
    }
    Ok(config)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_mode_takes_the_options() {
        let options = SessionOptions {
            listen: vec!["tcp/127.0.0.1:0".into()],
            connect: vec!["tcp/127.0.0.1:7447".into()],
            lease_ms: Some(1000),
            compression: true,
            ..SessionOptions::default()
        };
        for mode in [Mode::Peer, Mode::Client, Mode::Router] {
            let config = config(mode, &options).unwrap();
            let json = |key| config.get_json(key).unwrap();
            assert_eq!(json("mode"), format!("\"{}\"", mode.name()));
            assert_eq!(json("scouting/multicast/enabled"), "false");
            assert_eq!(json("transport/unicast/compression/enabled"), "true");
            assert_eq!(json("transport/link/tx/lease"), "1000");
            assert!(json("connect/endpoints").contains("127.0.0.1:7447"));
        }
    }

    #[test]
    fn a_bad_endpoint_and_a_bad_file_are_named() {
        let bad_endpoint = SessionOptions {
            connect: vec!["not an endpoint".into()],
            ..SessionOptions::default()
        };
        let err = config(Mode::Peer, &bad_endpoint).unwrap_err();
        assert!(err.to_string().starts_with("connect/endpoints"), "{err}");
        let bad_file = SessionOptions {
            base_config: Some("no/such/zenoh.json5".into()),
            ..SessionOptions::default()
        };
        let err = config(Mode::Router, &bad_file).unwrap_err();
        assert!(err.to_string().starts_with("no/such/zenoh.json5"), "{err}");
    }
}
