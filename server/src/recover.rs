//! `datcos-server recover FILE`: a readable recording from one a crash cut
//! short. The file is read record by record (chunks decompressed) up to the
//! first damage; every schema, channel, message, metadata record and
//! attachment before it goes into a new, finished file, with its ids kept.
//! The report says what was kept and where reading stopped.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::{MessageHeader, Record};
use mcap::{Attachment, McapError, WriteOptions, Writer};
use serde::Serialize;

/// The recording could not be recovered.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// A file could not be read or written.
    #[error("{path}: {reason}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// The input is not an MCAP file at all.
    #[error("{0}: not an MCAP file (it does not start with the MCAP magic)")]
    NotMcap(PathBuf),
}

/// What was kept.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct RecoverReport {
    /// The recovered file.
    pub output: PathBuf,
    /// Messages kept, by topic.
    pub messages_by_topic: BTreeMap<String, u64>,
    /// Messages kept in all.
    pub messages: u64,
    /// Metadata records kept.
    pub metadata: u64,
    /// Attachments kept.
    pub attachments: u64,
    /// Log time of the last message kept, ns since the Unix epoch.
    pub last_log_time_ns: Option<u64>,
    /// Why reading stopped before the file's end, if it did.
    pub stopped_by: Option<String>,
}

/// The default output beside `input`: `NAME-recovered.mcap`.
pub fn default_output(input: &Path) -> PathBuf {
    let stem = input
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    input.with_file_name(format!("{stem}-recovered.mcap"))
}

/// The records of a recording a crash may have cut short: chunks
/// decompressed, no end required; the first damage comes as an error item.
pub fn records_up_to_damage(bytes: &[u8]) -> Result<ChunkFlattener<'_>, McapError> {
    ChunkFlattener::new_with_options(bytes, enumset::EnumSet::only(Options::IgnoreEndMagic))
}

/// Recovers `input` into `output`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let io = |path: &Path, e: &dyn std::fmt::Display| RecoverError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    let bytes = std::fs::read(input).map_err(|e| io(input, &e))?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(RecoverError::NotMcap(input.to_owned()));
    }
    let out = File::create(output).map_err(|e| io(output, &e))?;
    let mut writer = WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(BufWriter::new(out))
        .map_err(|e| io(output, &e))?;
    let mut report = RecoverReport {
        output: output.to_owned(),
        ..RecoverReport::default()
    };
    let records = records_up_to_damage(&bytes).map_err(|e| io(input, &e))?;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    for record in records {
        let record = match record {
            Ok(record) => record,
            Err(e) => {
                report.stopped_by = Some(e.to_string());
                break;
            }
        };
        copy_record(&mut writer, record, &mut topics, &mut report).map_err(|e| io(output, &e))?;
    }
    writer.finish().map_err(|e| io(output, &e))?;
    Ok(report)
}

/// Writes `record` with its ids kept and counts it in `report`; `topics`
/// learns the channels' topics.
fn copy_record(
    writer: &mut Writer<BufWriter<File>>,
    record: Record<'_>,
    topics: &mut BTreeMap<u16, String>,
    report: &mut RecoverReport,
) -> Result<(), McapError> {
    match record {
        Record::Schema { header, data } => writer
            .add_schema_with_id(header.id, &header.name, &header.encoding, &data)
            .map(drop),
        Record::Channel(c) => {
            topics.insert(c.id, c.topic.clone());
            writer
                .add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .map(drop)
        }
        Record::Message { header, data } => {
            report.messages += 1;
            report.last_log_time_ns =
                Some(report.last_log_time_ns.unwrap_or(0).max(header.log_time));
            let topic = topics.get(&header.channel_id).cloned().unwrap_or_default();
            *report.messages_by_topic.entry(topic).or_default() += 1;
            writer.write_to_known_channel(
                &MessageHeader {
                    channel_id: header.channel_id,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                },
                &data,
            )
        }
        Record::Metadata(m) => {
            report.metadata += 1;
            writer.write_metadata(&m)
        }
        Record::Attachment { header, data, .. } => {
            report.attachments += 1;
            writer.attach(&Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data,
            })
        }
        _ => Ok(()),
    }
}

/// Whether `path` ends as a finished MCAP file does (with the magic).
fn is_finished(path: &Path) -> std::io::Result<bool> {
    use std::io::{Read as _, Seek as _, SeekFrom};
    let mut file = File::open(path)?;
    let len = file.metadata()?.len();
    if len < mcap::MAGIC.len() as u64 * 2 {
        return Ok(false);
    }
    file.seek(SeekFrom::End(-(mcap::MAGIC.len() as i64)))?;
    let mut end = [0_u8; 8];
    file.read_exact(&mut end)?;
    Ok(end[..] == *mcap::MAGIC)
}

/// The recordings in `dir` that a crash or a full disk left unfinished
/// (no MCAP magic at their end), oldest name first; `writing`, the file
/// being written, if any, is left out.
pub fn unfinished(dir: &Path, writing: Option<&Path>) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut cut: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap") && Some(p.as_path()) != writing)
        .filter(|p| is_finished(p).is_ok_and(|done| !done))
        .collect();
    cut.sort();
    cut
}

/// `input`, cut short, recovered beside it (`NAME-recovered.mcap`); the
/// original is kept as `NAME.mcap.cut`, out of the listing.
pub fn recover_aside(input: &Path) -> Result<RecoverReport, RecoverError> {
    let report = recover(input, &default_output(input))?;
    let mut aside = input.as_os_str().to_owned();
    aside.push(".cut");
    std::fs::rename(input, &aside).map_err(|e| RecoverError::Io {
        path: input.to_owned(),
        reason: e.to_string(),
    })?;
    Ok(report)
}

/// `cut` recordings (a crash or a full disk cut them short), each
/// recovered beside it and said in the log.
pub fn recover_cut(cut: &[PathBuf]) {
    for input in cut {
        match recover_aside(input) {
            Ok(r) => tracing::info!(
                "a recording cut short was recovered into {} ({} messages{})",
                r.output.display(),
                r.messages,
                r.stopped_by
                    .map(|s| format!("; read up to: {s}"))
                    .unwrap_or_default()
            ),
            Err(e) => tracing::warn!("a recording cut short could not be recovered: {e}"),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_file_from_another_tool_is_named_so() {
        let tmp = datcos_testkit::temp_dir("recover");
        let dir = tmp.path();
        let input = dir.join("notes.mcap");
        std::fs::write(&input, "just text").unwrap();
        let err = recover(&input, &default_output(&input)).unwrap_err();
        assert!(err.to_string().contains("not an MCAP file"), "{err}");
        assert_eq!(default_output(&input), dir.join("notes-recovered.mcap"));
    }
}
