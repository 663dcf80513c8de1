//! Reading recordings for the review: every channel's JSON decoded by its
//! schema name, the thresholds attachments and the audit log, the metadata.
//! A file cut short is read up to its damage (and `recover` suggested), a
//! file from another tool or an empty one is named so, and messages of an
//! unknown schema version are counted and left out.

use datcos_core::telemetry::keys::{AUDIT_SCHEMA, MessageKind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datcos_core::telemetry::{EventMsg, HealthMsg, PoseMsg, SnapshotMsg, WheelStateMsg, decode};
use datcos_core::thresholds::Thresholds;
use mcap::records::Record;
use serde::{Deserialize, Serialize};

/// A recording that cannot be reviewed at all.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be read.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Not an MCAP file.
    #[error(
        "{0}: not an MCAP file (it does not start with the MCAP magic); is it a recording of datcos-server?"
    )]
    NotMcap(PathBuf),
    /// Cut short before its first message.
    #[error(
        "{0}: cut short before any message could be read ({1}); `datcos-server recover` keeps what can be kept"
    )]
    Truncated(PathBuf, String),
    /// An MCAP file with nothing of ours in it.
    #[error("{0}: no datcos messages in this recording (empty, or written by another tool)")]
    Empty(PathBuf),
}

/// One thresholds change from the audit channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AuditEntry {
    /// When, µs since the Unix epoch.
    pub t_unix_us: u64,
    /// `team` or the robot's name.
    pub scope: String,
    /// The set; one recorded before a field existed reads with its default.
    #[serde(deserialize_with = "Thresholds::deserialize_over_defaults")]
    pub thresholds: Thresholds,
}

/// What one recording holds.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Where it was read.
    pub path: PathBuf,
    /// The `datcos` metadata record (team, label, server version).
    pub metadata: BTreeMap<String, String>,
    /// Wheel states, in file order.
    pub states: Vec<WheelStateMsg>,
    /// Events (first copies only), in file order.
    pub events: Vec<EventMsg>,
    /// Snapshots.
    pub snapshots: Vec<SnapshotMsg>,
    /// Robot health messages.
    pub health: Vec<HealthMsg>,
    /// External tracker fixes.
    pub poses: Vec<PoseMsg>,
    /// Thresholds attachments: (log time ns, set).
    pub thresholds: Vec<(u64, Thresholds)>,
    /// Thresholds changes made during the match.
    pub audit: Vec<AuditEntry>,
    /// What was left out, and why: one line each kind of trouble.
    pub problems: Vec<String>,
    /// Where reading stopped before the end, if it did.
    pub truncated: Option<String>,
}

impl Recording {
    /// Its label, or its file name.
    pub fn name(&self) -> String {
        self.metadata
            .get("label")
            .filter(|l| !l.is_empty())
            .cloned()
            .unwrap_or_else(|| {
                self.path
                    .file_name()
                    .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
            })
    }

    /// First and last wheel-state or event time, µs since the Unix epoch
    /// (messages are in file order, not always in time order).
    pub fn span_unix_us(&self) -> Option<(i64, i64)> {
        let times = self
            .states
            .iter()
            .map(|s| s.t_unix_us)
            .chain(self.events.iter().map(|e| e.t_unix_us));
        times.fold(None, |span, t| {
            Some(span.map_or((t, t), |(a, b): (i64, i64)| (a.min(t), b.max(t))))
        })
    }

    /// Messages read, all kinds.
    pub fn message_count(&self) -> usize {
        self.states.len()
            + self.events.len()
            + self.snapshots.len()
            + self.health.len()
            + self.poses.len()
            + self.audit.len()
    }
}

#[derive(Default)]
struct Trouble {
    unknown_version: BTreeMap<String, u64>,
    undecodable: BTreeMap<String, (u64, String)>,
    repeated_events: u64,
}

fn take<T: serde::de::DeserializeOwned>(
    data: &[u8],
    schema: &str,
    trouble: &mut Trouble,
    into: &mut Vec<T>,
) {
    match decode::<T>(data) {
        Ok(message) => into.push(message),
        Err(e) => {
            let version = serde_json::from_slice::<serde_json::Value>(data)
                .ok()
                .and_then(|v| v.get("v").and_then(serde_json::Value::as_u64));
            if version.is_some_and(|v| v != 1) {
                *trouble
                    .unknown_version
                    .entry(schema.to_owned())
                    .or_default() += 1;
            } else {
                let entry = trouble
                    .undecodable
                    .entry(schema.to_owned())
                    .or_insert((0, format!("{}: {}", e.field, e.reason)));
                entry.0 += 1;
            }
        }
    }
}

/// Decodes one message by its schema name into `r`.
fn take_message(
    r: &mut Recording,
    schema: &str,
    data: &[u8],
    trouble: &mut Trouble,
    seen_events: &mut std::collections::BTreeSet<(String, Option<i64>, u64)>,
) {
    match (MessageKind::of_schema(schema), schema) {
        (Some(MessageKind::State), _) => take(data, schema, trouble, &mut r.states),
        (Some(MessageKind::Event), _) => {
            let before = r.events.len();
            take(data, schema, trouble, &mut r.events);
            if r.events.len() > before {
                let e = &r.events[before];
                if !seen_events.insert((e.robot.clone(), e.boot_unix_us, e.seq)) {
                    r.events.pop();
                    trouble.repeated_events += 1;
                }
            }
        }
        (Some(MessageKind::Snapshot), _) => take(data, schema, trouble, &mut r.snapshots),
        (Some(MessageKind::Health), _) => take(data, schema, trouble, &mut r.health),
        (Some(MessageKind::Pose), _) => take(data, schema, trouble, &mut r.poses),
        (None, AUDIT_SCHEMA) => take(data, schema, trouble, &mut r.audit),
        (None, other) => {
            let entry = trouble
                .undecodable
                .entry(other.to_owned())
                .or_insert((0, "not a datcos schema".to_owned()));
            entry.0 += 1;
        }
    }
}

/// Reads `path`; `progress` is told each message.
pub fn read(path: &Path, progress: &mut dyn FnMut()) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).map_err(|e| ReadError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(ReadError::NotMcap(path.to_owned()));
    }
    let mut recording = Recording {
        path: path.to_owned(),
        ..Recording::default()
    };
    let records = crate::recover::records_up_to_damage(&bytes).map_err(|e| ReadError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    let trouble = take_records(&mut recording, records, progress);
    recording.problems = problems(&trouble, recording.truncated.as_deref(), path);
    if recording.message_count() == 0 {
        return Err(match recording.truncated {
            Some(why) => ReadError::Truncated(path.to_owned(), why),
            None => ReadError::Empty(path.to_owned()),
        });
    }
    Ok(recording)
}

/// Takes every record into `r` up to the first damage (said in
/// `r.truncated`); returns what was left out.
fn take_records(
    r: &mut Recording,
    records: mcap::read::ChunkFlattener<'_>,
    progress: &mut dyn FnMut(),
) -> Trouble {
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, String> = BTreeMap::new();
    let mut trouble = Trouble::default();
    let mut seen_events = std::collections::BTreeSet::new();
    for record in records {
        let record = match record {
            Ok(record) => record,
            Err(e) => {
                r.truncated = Some(e.to_string());
                break;
            }
        };
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name.clone());
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channels.insert(c.id, schema);
            }
            Record::Message { header, data } => {
                progress();
                let schema = channels.get(&header.channel_id).map_or("", String::as_str);
                take_message(r, schema, &data, &mut trouble, &mut seen_events);
            }
            Record::Metadata(m) if m.name == "datcos" => r.metadata = m.metadata,
            Record::Attachment { header, data, .. } if header.name == "thresholds.json" => {
                // A set recorded before a field existed reads with its default.
                let read = std::str::from_utf8(&data).map(Thresholds::over_defaults);
                if let Ok(Ok(set)) = read {
                    r.thresholds.push((header.log_time, set));
                }
            }
            _ => {}
        }
    }
    trouble
}

/// One line each kind of trouble, and where the file ends early.
fn problems(trouble: &Trouble, truncated: Option<&str>, path: &Path) -> Vec<String> {
    let mut problems = Vec::new();
    for (schema, n) in &trouble.unknown_version {
        problems.push(format!(
            "{n} {schema} messages of an unknown schema version left out"
        ));
    }
    for (schema, (n, first)) in &trouble.undecodable {
        problems.push(format!("{n} {schema} messages left out (first: {first})"));
    }
    if trouble.repeated_events > 0 {
        problems.push(format!(
            "{} repeated events (sent again after a reconnection) counted once",
            trouble.repeated_events
        ));
    }
    if let Some(why) = truncated {
        problems.push(format!(
            "the file ends early ({why}): reviewed up to there; `datcos-server recover {}` makes a finished copy",
            path.display()
        ));
    }
    problems
}
