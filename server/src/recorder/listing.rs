//! The read side the API lists recordings with: each file's size, and a
//! finished file's message count and time span from its MCAP summary,
//! read once while the file stays the same.

use std::collections::HashMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use serde::Serialize;

use super::names::is_recording_name;

/// One recording file, as the API lists it.
#[derive(Debug, Clone, Serialize, PartialEq, Eq, schemars::JsonSchema)]
pub struct RecordingInfo {
    /// File name.
    pub name: String,
    /// Size, bytes.
    pub bytes: u64,
    /// Messages, where the file's summary says (not while it is written).
    pub messages: Option<u64>,
    /// First message time, ns since the Unix epoch.
    pub start_ns: Option<u64>,
    /// Last message time, ns since the Unix epoch.
    pub end_ns: Option<u64>,
    /// Whether it is the file being written.
    pub recording: bool,
}

/// A finished file's (messages, first, last time) as its summary says.
type Stats = (u64, u64, u64);

/// A summary read, and the size and time of the file it was read from.
#[derive(Debug)]
struct Cached {
    bytes: u64,
    modified: SystemTime,
    stats: Option<Stats>,
}

/// Finished files' summaries by path, kept while their size and time stay
/// the same: listing reads a file once, not on every poll of the dashboard.
#[derive(Debug, Default)]
pub struct SummaryCache(std::sync::Mutex<HashMap<PathBuf, Cached>>);

impl SummaryCache {
    fn stats(&self, path: &Path, bytes: u64, modified: SystemTime) -> Option<Stats> {
        let mut cache = crate::state::lock(&self.0);
        if let Some(c) = cache.get(path)
            && c.bytes == bytes
            && c.modified == modified
        {
            return c.stats;
        }
        let stats = summary_stats(path);
        cache.insert(
            path.to_owned(),
            Cached {
                bytes,
                modified,
                stats,
            },
        );
        stats
    }
}

/// The recordings in `dir`, oldest first.
pub fn list(dir: &Path, current: Option<&str>, cache: &SummaryCache) -> Vec<RecordingInfo> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<RecordingInfo> = entries
        .filter_map(Result::ok)
        .filter_map(|entry| {
            let name = entry.file_name().into_string().ok()?;
            if !is_recording_name(&name) {
                return None;
            }
            let metadata = entry.metadata().ok()?;
            let bytes = metadata.len();
            let recording = current == Some(name.as_str());
            let stats = if recording {
                None
            } else {
                cache.stats(&entry.path(), bytes, metadata.modified().ok()?)
            };
            Some(RecordingInfo {
                name,
                bytes,
                messages: stats.map(|s| s.0),
                start_ns: stats.map(|s| s.1),
                end_ns: stats.map(|s| s.2),
                recording,
            })
        })
        .collect();
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// (messages, start, end) from a finished file's summary.
fn summary_stats(path: &Path) -> Option<Stats> {
    let file = File::open(path).ok()?;
    let map = read_all(&file)?;
    let summary = mcap::Summary::read(&map).ok()??;
    let stats = summary.stats?;
    Some((
        stats.message_count,
        stats.message_start_time,
        stats.message_end_time,
    ))
}

fn read_all(file: &File) -> Option<Vec<u8>> {
    use std::io::Read as _;
    let mut bytes = Vec::new();
    let mut reader = std::io::BufReader::new(file);
    reader.read_to_end(&mut bytes).ok()?;
    Some(bytes)
}
