//! What a restarted server has already recorded: each robot's event `seq`s
//! of its latest run, read from the newest recordings at start. Seeded into
//! the robots' books, they make the first event after a restart ask the
//! robot only for what followed, and the events the agent sends again
//! (it keeps up to 10,000) count as repeats instead of being recorded anew.
//!
//! Only the newest [`FILES_READ`] recordings of the team are read, so a
//! long day's directory does not slow the start: `seq`s before the lowest
//! found are taken as recorded in older files (the server was running when
//! they came, or it asked for them then).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use datcos_core::telemetry::EventMsg;
use datcos_core::telemetry::keys::MessageKind;
use mcap::records::Record;

/// Recordings read, newest first.
pub const FILES_READ: usize = 2;

/// A robot's run as the recordings hold it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordedRun {
    /// The run's `boot_unix_us`.
    pub boot_unix_us: i64,
    /// Its event `seq`s found.
    pub seqs: BTreeSet<u64>,
}

/// Each robot's latest recorded run in the newest recordings of `team`
/// in `dir`; files that do not read are passed over (a damaged file reads
/// up to its damage).
pub fn latest_runs(dir: &Path, team: &str) -> BTreeMap<String, RecordedRun> {
    let mut runs: BTreeMap<String, RecordedRun> = BTreeMap::new();
    for path in newest_recordings(dir, team) {
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        let Ok(records) = crate::recover::records_up_to_damage(&bytes) else {
            continue;
        };
        let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
        let mut event_channels: BTreeSet<u16> = BTreeSet::new();
        for record in records.map_while(Result::ok) {
            match record {
                Record::Schema { header, .. } => {
                    schemas.insert(header.id, header.name.clone());
                }
                Record::Channel(c)
                    if schemas.get(&c.schema_id).map(String::as_str)
                        == Some(MessageKind::Event.schema()) =>
                {
                    event_channels.insert(c.id);
                }
                Record::Message { header, data } if event_channels.contains(&header.channel_id) => {
                    if let Ok(event) = serde_json::from_slice::<EventMsg>(&data) {
                        take(&mut runs, &event);
                    }
                }
                _ => {}
            }
        }
    }
    runs
}

/// A later run (a greater boot time) replaces an earlier one.
fn take(runs: &mut BTreeMap<String, RecordedRun>, event: &EventMsg) {
    let Some(boot) = event.boot_unix_us else {
        return;
    };
    let run = runs.entry(event.robot.clone()).or_default();
    if boot > run.boot_unix_us {
        *run = RecordedRun {
            boot_unix_us: boot,
            seqs: BTreeSet::new(),
        };
    }
    if boot == run.boot_unix_us {
        run.seqs.insert(event.seq);
    }
}

/// The team's recordings in `dir`, newest (last modified) first, at most
/// [`FILES_READ`].
fn newest_recordings(dir: &Path, team: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let prefix = format!("datcos-{team}-");
    let mut files: Vec<(std::time::SystemTime, PathBuf)> = entries
        .filter_map(Result::ok)
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.starts_with(&prefix) && crate::recorder::is_recording_name(&name)
        })
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .collect();
    files.sort_by_key(|f| std::cmp::Reverse(f.0));
    files.into_iter().take(FILES_READ).map(|(_, p)| p).collect()
}
