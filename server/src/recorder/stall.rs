//! The recorder's stall: when a write fails (a full disk) the cut file is
//! left, what it may not hold and everything after waits in a bounded
//! backlog (oldest dropped and counted past `BACKLOG_BYTES`), and every
//! second a new file is tried; one that takes the backlog and flushes ends
//! the stall.

use std::path::Path;

use tracing::{info, warn};

use super::{BACKLOG_BYTES, Pending, Recorder, with_causes};

impl Recorder {
    /// A write or flush failed: the open file is left as it is, and what
    /// it may not hold goes to the front of the backlog.
    pub(super) fn stall(&mut self, what: &str, e: &dyn std::fmt::Display) {
        self.note_error(what, e);
        if let Some(file) = self.file.take() {
            warn!(
                "recording stalled; {} is cut short, and is recovered when recording goes on",
                file.name
            );
        }
        self.stalled = true;
        for pending in std::mem::take(&mut self.unflushed).into_iter().rev() {
            self.backlog_bytes += pending.payload.len();
            self.backlog.push_front(pending);
        }
        if let Ok(mut s) = self.status.lock() {
            s.current = None;
            s.stalled = Some(format!("{what}: {e}"));
        }
        self.trim_backlog();
    }

    pub(super) fn hold(&mut self, pending: Pending) {
        self.backlog_bytes += pending.payload.len();
        self.backlog.push_back(pending);
        self.trim_backlog();
    }

    fn trim_backlog(&mut self) {
        let mut lost = 0;
        while self.backlog_bytes > BACKLOG_BYTES {
            let Some(oldest) = self.backlog.pop_front() else {
                break;
            };
            self.backlog_bytes -= oldest.payload.len();
            lost += 1;
        }
        if let Ok(mut s) = self.status.lock() {
            s.waiting = self.backlog.len() as u64;
            s.lost += lost;
        }
    }

    /// While stalled: a new file takes the backlog, or is removed again.
    pub(super) fn try_resume(&mut self) {
        let path = match self.open() {
            Ok(file) => file.path.clone(),
            Err(e) => return self.still_stalled(None, &e),
        };
        match self.write_backlog() {
            Ok(caught_up) => {
                self.stalled = false;
                info!("recording resumed; {caught_up} held messages written");
                if let Ok(mut s) = self.status.lock() {
                    s.stalled = None;
                    s.waiting = 0;
                }
                // The file the disk cut short, finished beside it: found
                // here, where the file being written is known, and read on
                // a thread of its own, as it may take seconds.
                let cut = crate::recover::unfinished(&self.config.dir, Some(&path));
                let recovering = std::thread::Builder::new()
                    .name("datcos-recover".into())
                    .spawn(move || crate::recover::recover_cut(&cut));
                if let Err(e) = recovering {
                    warn!("recovering the cut recording: {e}");
                }
            }
            Err(e) => self.still_stalled(Some(&path), &e),
        }
    }

    /// The backlog into the open file, flushed; on failure it stays whole.
    fn write_backlog(&mut self) -> Result<usize, String> {
        let backlog = std::mem::take(&mut self.backlog);
        let written = backlog
            .iter()
            .try_for_each(|pending| self.write_pending(pending))
            .and_then(|()| {
                let file = self.file.as_mut().ok_or("no file")?;
                file.writer.flush().map_err(|e| with_causes(&e))
            });
        if let Err(e) = written {
            self.backlog = backlog;
            return Err(e);
        }
        self.backlog_bytes = 0;
        self.unpublished += backlog.len() as u64;
        Ok(backlog.len())
    }

    /// A new file could not take the backlog: it goes (it holds nothing
    /// the backlog does not), and the next flush tries again.
    fn still_stalled(&mut self, started: Option<&Path>, e: &str) {
        self.file = None;
        if let Some(path) = started {
            let _ = std::fs::remove_file(path);
        }
        if let Ok(mut s) = self.status.lock() {
            s.current = None;
            s.stalled = Some(format!("starting a new file: {e}"));
        }
    }
}
