//! MCAP recording of everything the robots send, on its own thread: one
//! channel per key expression, JSON messages with their JSON Schemas (so
//! Foxglove and the Python `mcap` reader decode them), zstd chunks. A chunk
//! is closed and flushed at least every second, so a crash loses at most a
//! second. A file is rotated by size, by duration, or on request (a new
//! match, labelled); each holds metadata (team, label, server version) and
//! the thresholds in force as an attachment, and is finished cleanly at
//! shutdown.
//!
//! When writing fails (the disk is full), the recorder stalls: it leaves the
//! cut file, keeps what was not yet safely flushed and everything arriving
//! after in a bounded backlog, and every second tries a new file. When one
//! takes the backlog and flushes, the recording goes on and the cut file is
//! recovered beside it (`stall`). The live view and the API never wait
//! on it. File names are made in `names`; the API lists the files through
//! `listing`.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, WriteOptions, Writer};
use serde::Serialize;
use tokio::sync::oneshot;
use tracing::{info, warn};

mod listing;
mod names;
mod stall;

pub use listing::{RecordingInfo, SummaryCache, list};
use names::file_name;
pub use names::{is_label, is_recording_name};

/// The longest a message waits in an open chunk.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);
/// Commands taken at once before the shared status is updated.
const BATCH: usize = 1024;
/// Rotation size when none is given, bytes.
pub const DEFAULT_MAX_BYTES: u64 = 1 << 30;
/// Rotation age when none is given.
pub const DEFAULT_MAX_AGE: Duration = Duration::from_secs(3600);
/// Payload bytes kept while the recording is stalled; the oldest go first
/// beyond this (counted as lost). About an hour of a five-robot match.
pub const BACKLOG_BYTES: usize = 256 << 20;
/// zstd level of the chunks. Level 1 spends some 10 % less of the server's
/// CPU a recorded message than zstd's default 3 at 200k msg/s, for files
/// under 2 % larger on a match's messages (BENCHMARKS.md).
pub const ZSTD_LEVEL: u32 = 1;

/// What the recorder takes.
#[derive(Debug)]
pub enum RecordCommand {
    /// A message received on `key`, whose schema is `schema` (a name of
    /// `datcos_core::telemetry::schemas`).
    Message {
        /// The key expression it came on.
        key: String,
        /// Its schema's name.
        schema: &'static str,
        /// The JSON payload as received.
        payload: Vec<u8>,
        /// When the server received it, ns since the Unix epoch.
        log_time_ns: u64,
        /// The message's own time, ns since the Unix epoch.
        publish_time_ns: u64,
    },
    /// Several commands handed over at once (one wake-up of the recorder).
    Batch(Vec<RecordCommand>),
    /// The thresholds now in force, attached to the file and to every later one.
    Thresholds(Vec<u8>),
    /// Close the file and start another; the reply names the new one.
    Rotate {
        /// The new file's label (a match name).
        label: Option<String>,
        /// The new file's name, or why it could not start.
        reply: oneshot::Sender<Result<String, String>>,
    },
    /// Finish the file and stop (shutdown).
    Finish,
}

/// The recorder's settings.
#[derive(Debug, Clone)]
pub struct RecorderConfig {
    /// Directory of the files.
    pub dir: PathBuf,
    /// Team name, in names and metadata.
    pub team: String,
    /// Rotate past this size, bytes.
    pub max_bytes: u64,
    /// Rotate past this age.
    pub max_age: Duration,
}

/// What the recorder has done, for `/metrics` and the API.
#[derive(Debug, Clone, Default, Serialize, PartialEq, Eq)]
pub struct RecorderStatus {
    /// The file being written, if one is open.
    pub current: Option<String>,
    /// Messages written over the server's run.
    pub messages: u64,
    /// Bytes of the current file so far (as of its last flush).
    pub current_bytes: u64,
    /// Write failures (the message is lost; the live view goes on).
    pub errors: u64,
    /// The last error, if any.
    pub last_error: Option<String>,
    /// Why recording is stalled, while it is (a write failed; retried every
    /// second).
    pub stalled: Option<String>,
    /// Messages held in memory until a file takes them.
    pub waiting: u64,
    /// Messages dropped from a full backlog while stalled.
    pub lost: u64,
}

/// A message on its way to a file.
struct Pending {
    key: String,
    schema: &'static str,
    payload: Vec<u8>,
    times: (u64, u64),
}

struct OpenFile {
    name: String,
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    opened: Instant,
    channels: HashMap<String, u16>,
    schemas: HashMap<&'static str, u16>,
    sequence: u32,
}

/// The recorder's state on its thread.
pub struct Recorder {
    config: RecorderConfig,
    schemas: BTreeMap<&'static str, Vec<u8>>,
    file: Option<OpenFile>,
    label: Option<String>,
    thresholds: Option<Vec<u8>>,
    status: std::sync::Arc<std::sync::Mutex<RecorderStatus>>,
    /// Messages written since the status last counted them.
    unpublished: u64,
    /// Messages written to the open file since its last good flush: a
    /// failed flush may have lost them with the chunk.
    unflushed: Vec<Pending>,
    /// Messages waiting for a file while stalled, oldest first.
    backlog: VecDeque<Pending>,
    backlog_bytes: usize,
    /// Whether a write failed and no new file has taken the backlog yet.
    stalled: bool,
}

impl Recorder {
    /// A recorder writing into `config.dir`, sharing its status through `status`.
    pub fn new(
        config: RecorderConfig,
        status: std::sync::Arc<std::sync::Mutex<RecorderStatus>>,
    ) -> Self {
        let schemas = datcos_core::telemetry::schemas()
            .into_iter()
            .map(|(name, schema)| (name, serde_json::to_vec(&schema).unwrap_or_default()))
            .collect();
        Self {
            config,
            schemas,
            file: None,
            label: None,
            thresholds: None,
            status,
            unpublished: 0,
            unflushed: Vec::new(),
            backlog: VecDeque::new(),
            backlog_bytes: 0,
            stalled: false,
        }
    }

    /// Adds the messages written since last time to the shared status.
    fn publish_count(&mut self) {
        if let Ok(mut s) = self.status.lock() {
            s.messages += std::mem::take(&mut self.unpublished);
        }
    }

    fn note_error(&self, what: &str, e: &dyn std::fmt::Display) {
        warn!("recording: {what}: {e}");
        if let Ok(mut s) = self.status.lock() {
            s.errors += 1;
            s.last_error = Some(format!("{what}: {e}"));
        }
    }

    /// A new file under a name no file has: a second file within the same
    /// second gets `-2`, and so on; an existing one is never overwritten.
    fn create_new_file(&self) -> Result<(String, PathBuf, File), String> {
        let base = file_name(&self.config.team, self.label.as_deref());
        for n in 1_u32.. {
            let name = if n == 1 {
                base.clone()
            } else {
                base.replace(".mcap", &format!("-{n}.mcap"))
            };
            let path = self.config.dir.join(&name);
            match File::create_new(&path) {
                Ok(out) => return Ok((name, path, out)),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 1000 => {}
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
        Err("no free file name".to_owned())
    }

    /// The MCAP writer of a new file, its metadata written.
    fn start_writer(&self, out: File) -> Result<Writer<BufWriter<File>>, String> {
        let mut writer = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .profile("")
            .library(concat!("datcos-server ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(out))
            .map_err(|e| with_causes(&e))?;
        let mut metadata = BTreeMap::new();
        metadata.insert("team".to_owned(), self.config.team.clone());
        metadata.insert("label".to_owned(), self.label.clone().unwrap_or_default());
        metadata.insert(
            "server_version".to_owned(),
            env!("CARGO_PKG_VERSION").to_owned(),
        );
        writer
            .write_metadata(&Metadata {
                name: "datcos".to_owned(),
                metadata,
            })
            .map_err(|e| with_causes(&e))?;
        Ok(writer)
    }

    fn open(&mut self) -> Result<&mut OpenFile, String> {
        if self.file.is_none() {
            std::fs::create_dir_all(&self.config.dir)
                .map_err(|e| format!("{}: {e}", self.config.dir.display()))?;
            let (name, path, out) = self.create_new_file()?;
            // A file that cannot even start (a full disk) is not left behind.
            let writer = self.start_writer(out).inspect_err(|_| {
                let _ = std::fs::remove_file(&path);
            })?;
            info!("recording into {}", path.display());
            if let Ok(mut s) = self.status.lock() {
                s.current = Some(name.clone());
                s.current_bytes = 0;
            }
            self.file = Some(OpenFile {
                name,
                path,
                writer,
                opened: Instant::now(),
                channels: HashMap::new(),
                schemas: HashMap::new(),
                sequence: 0,
            });
            if let Some(json) = self.thresholds.clone() {
                self.attach_thresholds(&json);
            }
        }
        self.file.as_mut().ok_or_else(|| "no file".to_owned())
    }

    fn attach_thresholds(&mut self, json: &[u8]) {
        let now = datcos_net::clock::unix_now_ns();
        if let Some(file) = self.file.as_mut() {
            let attachment = Attachment {
                log_time: now,
                create_time: now,
                name: "thresholds.json".to_owned(),
                media_type: "application/json".to_owned(),
                data: std::borrow::Cow::Borrowed(json),
            };
            if let Err(e) = file.writer.attach(&attachment) {
                self.note_error("attaching the thresholds", &e);
            }
        }
    }

    fn write_pending(&mut self, pending: &Pending) -> Result<(), String> {
        let Pending {
            key,
            schema,
            payload,
            times,
        } = pending;
        let (schema, times) = (*schema, *times);
        self.open()?;
        let Some(file) = self.file.as_mut() else {
            return Err("no file".to_owned());
        };
        let schema_id = if let Some(id) = file.schemas.get(schema) {
            *id
        } else {
            // The server's own records (the audit log) have no published schema.
            let schema_data = self
                .schemas
                .get(schema)
                .map_or(&br#"{"type":"object"}"#[..], Vec::as_slice);
            let id = file
                .writer
                .add_schema(schema, "jsonschema", schema_data)
                .map_err(|e| with_causes(&e))?;
            file.schemas.insert(schema, id);
            id
        };
        let channel_id = if let Some(id) = file.channels.get(key) {
            *id
        } else {
            let id = file
                .writer
                .add_channel(schema_id, key, "json", &BTreeMap::new())
                .map_err(|e| with_causes(&e))?;
            file.channels.insert(key.clone(), id);
            id
        };
        file.sequence = file.sequence.wrapping_add(1);
        file.writer
            .write_to_known_channel(
                &MessageHeader {
                    channel_id,
                    sequence: file.sequence,
                    log_time: times.0,
                    publish_time: times.1,
                },
                payload,
            )
            .map_err(|e| with_causes(&e))
    }

    fn flush(&mut self) {
        if self.stalled {
            self.try_resume();
            return;
        }
        let Some(file) = self.file.as_mut() else {
            return;
        };
        let result = file.writer.flush();
        let bytes = std::fs::metadata(&file.path).map_or(0, |m| m.len());
        let due = bytes >= self.config.max_bytes || file.opened.elapsed() >= self.config.max_age;
        if let Err(e) = result {
            self.stall("flushing", &with_causes(&e));
            return;
        }
        // Counted once on disk, and shown then: the last messages before a
        // quiet spell must not wait for the next one to be counted.
        self.unpublished += self.unflushed.len() as u64;
        self.unflushed.clear();
        if let Ok(mut s) = self.status.lock() {
            s.current_bytes = bytes;
        }
        self.publish_count();
        if due {
            self.close();
        }
    }

    /// Finishes the open file, if any.
    pub fn close(&mut self) {
        if self.stalled {
            self.try_resume();
            if self.stalled {
                warn!(
                    "recording still stalled: {} held messages are not written",
                    self.backlog.len()
                );
            }
        }
        if let Some(mut file) = self.file.take() {
            match file.writer.finish() {
                Ok(_) => {
                    self.unpublished += self.unflushed.len() as u64;
                    info!("recording {} finished", file.name);
                }
                Err(e) => self.note_error("finishing", &with_causes(&e)),
            }
            if let Ok(mut s) = self.status.lock() {
                s.current = None;
            }
        }
        self.unflushed.clear();
        self.publish_count();
    }

    /// Runs until the sender side is gone, then finishes the file.
    pub fn run(mut self, commands: &Receiver<RecordCommand>) {
        let mut last_flush = Instant::now();
        loop {
            let wait = FLUSH_EVERY.saturating_sub(last_flush.elapsed());
            match commands.recv_timeout(wait) {
                Ok(RecordCommand::Finish) | Err(RecvTimeoutError::Disconnected) => break,
                Ok(command) => {
                    self.take(command);
                    // Whatever else is queued, before the status is updated.
                    let mut finish = false;
                    for _ in 0..BATCH {
                        match commands.try_recv() {
                            Ok(RecordCommand::Finish) => {
                                finish = true;
                                break;
                            }
                            Ok(command) => self.take(command),
                            Err(_) => break,
                        }
                    }
                    self.publish_count();
                    if finish {
                        break;
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
            }
            if last_flush.elapsed() >= FLUSH_EVERY {
                self.flush();
                last_flush = Instant::now();
            }
        }
        self.close();
    }

    fn take(&mut self, command: RecordCommand) {
        match command {
            RecordCommand::Message {
                key,
                schema,
                payload,
                log_time_ns,
                publish_time_ns,
            } => {
                let pending = Pending {
                    key,
                    schema,
                    payload,
                    times: (log_time_ns, publish_time_ns),
                };
                if self.stalled {
                    self.hold(pending);
                    return;
                }
                let written = self.write_pending(&pending);
                self.unflushed.push(pending);
                if let Err(e) = written {
                    self.stall("writing", &e);
                }
            }
            // Pushed once per robot: attached when it differs from the last.
            RecordCommand::Thresholds(json) if self.thresholds.as_ref() == Some(&json) => {}
            RecordCommand::Thresholds(json) => {
                self.attach_thresholds(&json);
                self.thresholds = Some(json);
            }
            RecordCommand::Batch(commands) => {
                for command in commands {
                    self.take(command);
                }
            }
            RecordCommand::Finish => self.close(),
            RecordCommand::Rotate { label, reply } => {
                self.close();
                self.label = label;
                let opened = self.open().map(|f| f.name.clone());
                let _ = reply.send(opened);
            }
        }
    }
}

/// An error and what caused it ("I/O error: No space left on device"):
/// the mcap writer's own message does not say.
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text = format!("{text}: {c}");
        cause = c.source();
    }
    text
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::path::Path;

    /// A recorder into a fresh `dir`, rotating past `max_bytes`.
    fn recorder_in(
        dir: &Path,
        max_bytes: u64,
    ) -> (Recorder, std::sync::Arc<std::sync::Mutex<RecorderStatus>>) {
        let status = std::sync::Arc::default();
        let config = RecorderConfig {
            dir: dir.to_owned(),
            team: "t".into(),
            max_bytes,
            max_age: DEFAULT_MAX_AGE,
        };
        (
            Recorder::new(config, std::sync::Arc::clone(&status)),
            status,
        )
    }

    #[test]
    fn a_recording_reads_back_with_its_schemas_metadata_and_attachment() {
        let tmp = datcos_testkit::temp_dir("rec");
        let dir = tmp.path().join("rec");
        let (mut recorder, status) = recorder_in(&dir, DEFAULT_MAX_BYTES);
        recorder.take(RecordCommand::Thresholds(b"{\"version\":3}".to_vec()));
        for i in 0..10_u64 {
            // The same set pushed to every robot is attached once.
            if i == 5 {
                recorder.take(RecordCommand::Thresholds(b"{\"version\":3}".to_vec()));
            }
            recorder.take(RecordCommand::Message {
                key: "datcos/@v1/t/r1/event".into(),
                schema: "datcos.Event",
                payload: format!("{{\"seq\":{i}}}").into_bytes(),
                log_time_ns: i,
                publish_time_ns: i,
            });
        }
        recorder.close();
        let files = list(&dir, None, &SummaryCache::default());
        assert_eq!(files.len(), 1);
        assert_eq!(files[0].messages, Some(10));
        let bytes = std::fs::read(dir.join(&files[0].name)).unwrap();
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(Result::unwrap)
            .collect();
        assert_eq!(messages.len(), 10);
        let channel = &messages[0].channel;
        assert_eq!(channel.topic, "datcos/@v1/t/r1/event");
        assert_eq!(channel.message_encoding, "json");
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(
            (schema.name.as_str(), schema.encoding.as_str()),
            ("datcos.Event", "jsonschema")
        );
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        assert_eq!(summary.attachment_indexes.len(), 1);
        assert_eq!(summary.metadata_indexes.len(), 1);
        assert_eq!(status.lock().unwrap().messages, 10);
    }

    fn event(seq: u64) -> RecordCommand {
        RecordCommand::Message {
            key: "datcos/@v1/t/r1/event".into(),
            schema: "datcos.Event",
            payload: format!("{{\"seq\":{seq}}}").into_bytes(),
            log_time_ns: seq,
            publish_time_ns: seq,
        }
    }

    /// Every message's (log time) in the readable files of `dir`.
    fn recorded_times(dir: &Path) -> Vec<u64> {
        let mut times = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let bytes = std::fs::read(entry.unwrap().path()).unwrap();
            for message in mcap::MessageStream::new(&bytes).unwrap() {
                times.push(message.unwrap().log_time);
            }
        }
        times.sort_unstable();
        times
    }

    #[test]
    fn a_stalled_recording_holds_its_messages_and_resumes_when_it_can_write() {
        let tmp = datcos_testkit::temp_dir("stall");
        let dir = tmp.path().join("stall");
        let aside = dir.with_extension("aside");
        let (mut recorder, status) = recorder_in(&dir, DEFAULT_MAX_BYTES);
        for seq in 0..5 {
            recorder.take(event(seq));
        }
        recorder.flush();
        // The directory is taken away: a new file cannot start.
        let (done, _) = oneshot::channel();
        std::fs::rename(&dir, &aside).unwrap();
        std::fs::write(&dir, b"not a directory").unwrap();
        recorder.take(RecordCommand::Rotate {
            label: None,
            reply: done,
        });
        for seq in 5..12 {
            recorder.take(event(seq));
        }
        {
            let s = status.lock().unwrap();
            assert!(
                s.stalled.as_deref().unwrap().starts_with("writing"),
                "{s:?}"
            );
            assert_eq!(s.waiting, 7);
            assert_eq!(s.messages, 5);
        }
        // Still no room: held, not lost.
        recorder.flush();
        assert_eq!(status.lock().unwrap().waiting, 7);
        std::fs::remove_file(&dir).unwrap();
        std::fs::rename(&aside, &dir).unwrap();
        recorder.flush();
        recorder.take(event(12));
        recorder.close();
        let s = status.lock().unwrap().clone();
        assert_eq!((s.stalled, s.waiting, s.lost), (None, 0, 0));
        assert_eq!(s.messages, 13);
        assert_eq!(recorded_times(&dir), (0..13).collect::<Vec<_>>());
    }

    #[test]
    fn a_flush_counts_what_it_wrote_with_no_message_after_it() {
        let tmp = datcos_testkit::temp_dir("count");
        let (mut recorder, status) = recorder_in(&tmp.path().join("count"), DEFAULT_MAX_BYTES);
        for seq in 0..3 {
            recorder.take(event(seq));
        }
        assert_eq!(status.lock().unwrap().messages, 0);
        recorder.flush();
        assert_eq!(status.lock().unwrap().messages, 3);
    }

    #[test]
    fn a_second_file_in_the_same_second_never_overwrites_the_first() {
        let tmp = datcos_testkit::temp_dir("names");
        let dir = tmp.path().join("names");
        let (mut recorder, _) = recorder_in(&dir, 1);
        for seq in 0..3 {
            recorder.take(event(seq));
            recorder.flush();
        }
        assert_eq!(recorded_times(&dir), [0, 1, 2]);
    }

    #[test]
    fn files_rotate_by_size() {
        let tmp = datcos_testkit::temp_dir("rotate");
        let dir = tmp.path().join("rotate");
        let (mut recorder, _) = recorder_in(&dir, 1);
        for round in 0..3_u64 {
            recorder.take(RecordCommand::Message {
                key: "datcos/@v1/t/r1/event".into(),
                schema: "datcos.Event",
                payload: format!("{{\"seq\":{round}}}").into_bytes(),
                log_time_ns: round,
                publish_time_ns: round,
            });
            // Past the size at each flush: the file is finished.
            recorder.flush();
            assert!(recorder.file.is_none());
        }
        let cache = SummaryCache::default();
        let files = list(&dir, None, &cache);
        assert_eq!(files.len(), 3, "{files:?}");
        assert!(files.iter().all(|f| f.messages == Some(1)));

        // A file is read again only when its size or time changes: the same
        // size and time with other bytes still show the kept summary.
        let path = dir.join(&files[0].name);
        let modified = std::fs::metadata(&path).unwrap().modified().unwrap();
        let garbage = vec![0_u8; usize::try_from(files[0].bytes).unwrap()];
        std::fs::write(&path, &garbage).unwrap();
        let file = File::options().write(true).open(&path).unwrap();
        file.set_modified(modified).unwrap();
        assert_eq!(list(&dir, None, &cache)[0].messages, Some(1));
        file.set_modified(modified + Duration::from_secs(1))
            .unwrap();
        assert_eq!(list(&dir, None, &cache)[0].messages, None);
    }

    #[test]
    fn a_file_cut_short_keeps_everything_flushed_after_recovery() {
        let tmp = datcos_testkit::temp_dir("cut");
        let dir = tmp.path().join("cut");
        let (mut recorder, _) = recorder_in(&dir, DEFAULT_MAX_BYTES);
        let message = |i: u64| RecordCommand::Message {
            key: "datcos/@v1/t/r1/event".into(),
            schema: "datcos.Event",
            payload: format!("{{\"seq\":{i}}}").into_bytes(),
            log_time_ns: i,
            publish_time_ns: i,
        };
        for i in 0..100 {
            recorder.take(message(i));
        }
        recorder.flush();
        for i in 100..150 {
            recorder.take(message(i));
        }
        // The crash: the file as it stands, a chunk open and no summary.
        let path = recorder.file.as_ref().unwrap().path.clone();
        let cut = dir.join("cut.mcap");
        std::fs::copy(&path, &cut).unwrap();
        assert!(
            mcap::MessageStream::new(&std::fs::read(&cut).unwrap()).is_ok_and(|s| s.count() < 150)
        );
        let out = crate::recover::default_output(&cut);
        let report = crate::recover::recover(&cut, &out).unwrap();
        assert_eq!(report.messages, 100, "{report:?}");
        assert_eq!(report.last_log_time_ns, Some(99));
        assert_eq!(report.attachments, 0);
        assert_eq!(report.metadata, 1);
        let bytes = std::fs::read(&out).unwrap();
        let seqs: Vec<u64> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .map(|m| {
                serde_json::from_slice::<serde_json::Value>(&m.unwrap().data).unwrap()["seq"]
                    .as_u64()
                    .unwrap()
            })
            .collect();
        assert_eq!(seqs, (0..100).collect::<Vec<_>>());
        recorder.close();
    }
}
