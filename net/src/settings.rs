//! One way for both binaries to read their settings. Each binary has one
//! struct that derives both `clap::Args` and `Deserialize`, every field an
//! `Option`, with the flag's long name equal to the file key with `-` for
//! `_`, and `DATCOS_<KEY>` as its environment variable. Clap merges the
//! environment under the flags; [`over_file`] puts the two over the TOML
//! file, once; the binary then fills what is still unset from its
//! defaults while it validates. Every error names the setting by its file
//! key, the one spelling the three layers share.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::Value;

/// The link protocols this build of Zenoh speaks.
const LINK_PROTOCOLS: [&str; 6] = ["tcp", "udp", "tls", "quic", "ws", "unixsock-stream"];

/// A setting is wrong, or the settings file is.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// A value is missing or invalid.
    #[error("{setting}: {reason}")]
    Invalid {
        /// The setting's file key (its flag is the same with `-` for `_`).
        setting: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// A value names something that cannot be used (a scenario that does
    /// not load); `source` says why.
    #[error("{setting}: {what}")]
    Unusable {
        /// The setting's file key.
        setting: &'static str,
        /// What it names.
        what: String,
        /// Why it cannot be used.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The settings file could not be read.
    #[error("config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The settings file is not TOML of known keys and the right types.
    #[error("config {path}: {source}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's account: line, column and key.
        #[source]
        source: toml::de::Error,
    },
    /// A value cannot be carried from one layer to the next (a path that
    /// is not UTF-8).
    #[error("settings: {0}")]
    Layering(#[source] serde_json::Error),
}

impl SettingsError {
    /// `setting` is wrong for `reason`.
    pub fn invalid(setting: &'static str, reason: impl Into<String>) -> Self {
        Self::Invalid {
            setting,
            reason: reason.into(),
        }
    }
}

/// `upper` (flags over environment) over the TOML file at `file`: every
/// field `upper` leaves unset takes the file's value. No file: `upper`.
///
/// # Errors
/// The file cannot be read, is not TOML, has a key `T` does not know or a
/// value of the wrong type.
pub fn over_file<T>(upper: &T, file: Option<&Path>) -> Result<T, SettingsError>
where
    T: Serialize + DeserializeOwned + Clone,
{
    let Some(path) = file else {
        return Ok(upper.clone());
    };
    let text = std::fs::read_to_string(path).map_err(|source| SettingsError::Read {
        path: path.to_owned(),
        source,
    })?;
    let lower: T = toml::from_str(&text).map_err(|source| SettingsError::Parse {
        path: path.to_owned(),
        source,
    })?;
    let upper = serde_json::to_value(upper).map_err(SettingsError::Layering)?;
    let lower = serde_json::to_value(lower).map_err(SettingsError::Layering)?;
    serde_json::from_value(over(upper, lower)).map_err(SettingsError::Layering)
}

/// The fields of `upper` that are set, the rest from `lower`.
fn over(upper: Value, lower: Value) -> Value {
    match (upper, lower) {
        (Value::Object(mut upper), Value::Object(lower)) => {
            for (key, value) in lower {
                let entry = upper.entry(key).or_insert(Value::Null);
                if entry.is_null() {
                    *entry = value;
                }
            }
            Value::Object(upper)
        }
        (Value::Null, lower) => lower,
        (upper, _) => upper,
    }
}

/// Where the layers of `T` disagree with the house rule: a flag without a
/// file key or an environment variable `DATCOS_<KEY>`, or a file key
/// without a flag. `T::default()` must serialize every field (as null).
/// `exempt` names the fields that cannot live in every layer (the path of
/// the settings file itself).
#[must_use]
pub fn layer_mismatches<T>(exempt: &[&str]) -> Vec<String>
where
    T: clap::Args + Serialize + Default,
{
    let command = T::augment_args(clap::Command::new("settings"));
    let keys: Vec<String> = match serde_json::to_value(T::default()) {
        Ok(Value::Object(map)) => map.keys().cloned().collect(),
        _ => return vec!["the settings do not serialize as a table".into()],
    };
    let mut problems = Vec::new();
    for arg in command.get_arguments() {
        let Some(flag) = arg.get_long() else { continue };
        let key = flag.replace('-', "_");
        if exempt.contains(&key.as_str()) {
            continue;
        }
        if !keys.contains(&key) {
            problems.push(format!("--{flag} has no file key {key}"));
        }
        let env = format!("DATCOS_{}", key.to_uppercase());
        if arg.get_env().and_then(|e| e.to_str()) != Some(env.as_str()) {
            problems.push(format!("--{flag} is not read from {env}"));
        }
    }
    for key in keys {
        let flag = key.replace('_', "-");
        if !command
            .get_arguments()
            .any(|a| a.get_long() == Some(flag.as_str()))
        {
            problems.push(format!("file key {key} has no flag --{flag}"));
        }
    }
    problems
}

/// The keys of `T` that `example`, a settings file meant to show every
/// one, neither sets (`key = ...`) nor shows commented out (`# key = ...`).
#[must_use]
pub fn keys_missing_from<T>(example: &str) -> Vec<String>
where
    T: Serialize + Default,
{
    let Ok(Value::Object(keys)) = serde_json::to_value(T::default()) else {
        return vec!["the settings do not serialize as a table".into()];
    };
    keys.keys()
        .filter(|key| {
            !example.lines().any(|line| {
                let line = line.strip_prefix("# ").unwrap_or(line);
                line.strip_prefix(key.as_str())
                    .is_some_and(|rest| rest.starts_with(" ="))
            })
        })
        .cloned()
        .collect()
}

/// A team or robot name, checked: one key chunk that reads well in a file
/// name.
///
/// # Errors
/// The name is empty, too long, or has a character other than letters,
/// digits, `-` and `_`.
pub fn name(setting: &'static str, value: String) -> Result<String, SettingsError> {
    crate::names::check_name(&value).map_err(|e| SettingsError::invalid(setting, e.to_string()))?;
    Ok(value)
}

/// Zenoh endpoints, each checked to be `PROTOCOL/ADDRESS` of a protocol
/// this build speaks.
///
/// # Errors
/// The first endpoint that is not one, by setting.
pub fn endpoints(setting: &'static str, list: Vec<String>) -> Result<Vec<String>, SettingsError> {
    for endpoint in &list {
        let protocol = endpoint.split('/').next().unwrap_or_default();
        if !endpoint.contains('/')
            || endpoint.parse::<zenoh::config::EndPoint>().is_err()
            || !LINK_PROTOCOLS.contains(&protocol)
        {
            return Err(SettingsError::invalid(
                setting,
                format!("'{endpoint}' is not a Zenoh endpoint (like tcp/192.168.1.10:7447)"),
            ));
        }
    }
    Ok(list)
}

/// A Zenoh configuration file, read once to check it.
///
/// # Errors
/// The file is unreadable or not a Zenoh configuration.
pub fn zenoh_config(
    setting: &'static str,
    path: Option<PathBuf>,
) -> Result<Option<PathBuf>, SettingsError> {
    if let Some(path) = &path {
        zenoh::Config::from_file(path)
            .map_err(|e| SettingsError::invalid(setting, format!("{}: {e}", path.display())))?;
    }
    Ok(path)
}

/// A number within `range`.
///
/// # Errors
/// It is outside, named by setting.
pub fn within<N>(
    setting: &'static str,
    value: N,
    range: std::ops::RangeInclusive<N>,
) -> Result<N, SettingsError>
where
    N: PartialOrd + std::fmt::Display,
{
    if range.contains(&value) {
        Ok(value)
    } else {
        Err(SettingsError::invalid(
            setting,
            format!("{value} is outside {} to {}", range.start(), range.end()),
        ))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, Default, PartialEq, clap::Args, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Example {
        #[arg(long, env = "DATCOS_CONFIG")]
        #[serde(skip)]
        config: Option<PathBuf>,
        #[arg(long, env = "DATCOS_TEAM")]
        team: Option<String>,
        #[arg(long, env = "DATCOS_LEASE_MS")]
        lease_ms: Option<u64>,
        #[arg(long, env = "DATCOS_CONNECT", value_delimiter = ',')]
        connect: Option<Vec<String>>,
    }

    fn file(dir: &Path, text: &str) -> PathBuf {
        let path = dir.join("settings.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn what_the_flags_leave_unset_comes_from_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = file(
            dir.path(),
            "team = \"iseporto\"\nlease_ms = 1500\nconnect = [\"tcp/10.0.0.1:7447\"]\n",
        );
        let flags = Example {
            lease_ms: Some(700),
            ..Example::default()
        };
        let merged = over_file(&flags, Some(&path)).unwrap();
        assert_eq!(merged.team.as_deref(), Some("iseporto"));
        assert_eq!(merged.lease_ms, Some(700));
        assert_eq!(merged.connect.unwrap(), ["tcp/10.0.0.1:7447"]);
        assert_eq!(over_file(&flags, None).unwrap(), flags);
    }

    #[test]
    fn a_bad_file_is_named_with_its_key() {
        let dir = tempfile::tempdir().unwrap();
        let unknown = file(dir.path(), "turbo = true\n");
        let e = over_file(&Example::default(), Some(&unknown)).unwrap_err();
        assert!(e.to_string().contains("turbo"), "{e}");
        let typed = file(dir.path(), "lease_ms = \"soon\"\n");
        let e = over_file(&Example::default(), Some(&typed)).unwrap_err();
        assert!(e.to_string().contains("lease_ms"), "{e}");
        let e = over_file(&Example::default(), Some(&dir.path().join("none.toml"))).unwrap_err();
        assert!(matches!(e, SettingsError::Read { .. }), "{e}");
        // The config file cannot name itself.
        let itself = file(dir.path(), "config = \"other.toml\"\n");
        assert!(over_file(&Example::default(), Some(&itself)).is_err());
    }

    #[test]
    fn every_setting_of_a_conforming_struct_is_in_every_layer() {
        #[derive(Debug, Clone, Default, clap::Args, Serialize, Deserialize)]
        struct Drifted {
            #[arg(long, env = "DATCOS_TEAM_NAME")]
            team: Option<String>,
            #[arg(skip)]
            nodes: Option<Vec<u8>>,
        }
        assert!(layer_mismatches::<Example>(&["config"]).is_empty());
        let problems = layer_mismatches::<Drifted>(&[]);
        assert_eq!(
            problems,
            [
                "--team is not read from DATCOS_TEAM",
                "file key nodes has no flag --nodes"
            ]
        );
    }

    #[test]
    fn an_example_file_missing_a_key_is_caught() {
        let whole = "team = \"t\"\n# lease_ms = 1000\nconnect = []\n";
        assert!(keys_missing_from::<Example>(whole).is_empty());
        assert_eq!(
            keys_missing_from::<Example>("team = \"t\"\nteam_name = 1\n"),
            ["connect", "lease_ms"]
        );
    }

    #[test]
    fn checks_name_the_setting() {
        let e = endpoints("connect", vec!["7447".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "connect: '7447' is not a Zenoh endpoint (like tcp/192.168.1.10:7447)"
        );
        assert!(endpoints("connect", vec!["pigeon/loft:1".into()]).is_err());
        assert!(endpoints("listen", vec!["tcp/0.0.0.0:7447".into()]).is_ok());
        assert_eq!(
            within("lease_ms", 50, 100..=60_000)
                .unwrap_err()
                .to_string(),
            "lease_ms: 50 is outside 100 to 60000"
        );
        assert!(
            name("team", "a b".into())
                .unwrap_err()
                .to_string()
                .starts_with("team: ")
        );
    }
}
