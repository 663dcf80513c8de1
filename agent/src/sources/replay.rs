//! Replaying a candump log into the main computer's side, at the recorded
//! pace or as fast as possible. Each frame is scheduled at its offset from
//! the first one; a bad line is counted and skipped, so one damaged line
//! never loses the rest of a recording.

use std::io::BufRead;
use std::time::{Duration, Instant};

use crate::sources::candump::{CandumpError, CandumpReader, CandumpRecord};

/// How fast to replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pace {
    /// At the pace it was recorded.
    Recorded,
    /// As fast as the reader takes it.
    Fastest,
}

/// A frame of the log with its offset from the first frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Replayed {
    /// Offset from the log's first frame, µs.
    pub offset_us: i64,
    /// The logged frame.
    pub record: CandumpRecord,
}

/// A candump log as a timed stream of frames.
pub struct Replay<R> {
    reader: CandumpReader<R>,
    pace: Pace,
    first_us: Option<i64>,
    started: Instant,
    bad_lines: Vec<CandumpError>,
    bad_line_count: u64,
}

/// Bad lines kept with their reasons; more are only counted.
const KEPT_ERRORS: usize = 32;

impl<R: BufRead> Replay<R> {
    /// A replay of `input` at `pace`.
    pub fn new(input: R, pace: Pace) -> Self {
        Self {
            reader: CandumpReader::new(input),
            pace,
            first_us: None,
            started: Instant::now(),
            bad_lines: Vec::new(),
            bad_line_count: 0,
        }
    }

    /// The first bad lines, with their reasons.
    pub fn bad_lines(&self) -> &[CandumpError] {
        &self.bad_lines
    }

    /// Bad lines so far, kept or not.
    pub fn bad_line_count(&self) -> u64 {
        self.bad_line_count
    }

    fn wait_for(&self, offset_us: i64) {
        if self.pace == Pace::Recorded
            && let Ok(offset) = u64::try_from(offset_us)
        {
            let due = self.started + Duration::from_micros(offset);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
    }
}

impl<R: BufRead> Iterator for Replay<R> {
    type Item = Replayed;

    fn next(&mut self) -> Option<Replayed> {
        loop {
            match self.reader.next()? {
                Ok(record) => {
                    let first = *self.first_us.get_or_insert(record.t_unix_us);
                    let offset_us = record.t_unix_us - first;
                    self.wait_for(offset_us);
                    return Some(Replayed { offset_us, record });
                }
                Err(e) => {
                    self.bad_line_count += 1;
                    if self.bad_lines.len() < KEPT_ERRORS {
                        self.bad_lines.push(e);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::realtime::main_side::{MainSide, NodeMessage};
    use datcos_core::can::NodeId;

    fn fixture() -> std::io::BufReader<std::fs::File> {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/braking.candump");
        std::io::BufReader::new(std::fs::File::open(path).unwrap())
    }

    #[test]
    fn the_fixture_replays_into_the_main_side_without_loss() {
        let nodes = [NodeId::new(1).unwrap(), NodeId::new(2).unwrap()];
        let mut main = MainSide::new(&nodes);
        let mut states = [0; 2];
        let mut last_offset = 0;
        let mut replay = Replay::new(fixture(), Pace::Fastest);
        for frame in replay.by_ref() {
            assert!(frame.offset_us >= last_offset);
            last_offset = frame.offset_us;
            if let (wheel, NodeMessage::State(_)) =
                main.receive(&frame.record.frame.datcos().unwrap()).unwrap()
            {
                states[wheel] += 1;
            }
        }
        assert_eq!(states, [500, 500]);
        assert_eq!(main.counters().lost_state_frames, 0);
        assert!(replay.bad_lines().is_empty());
        // The log spans the 2.5 s scenario.
        assert!(
            (2_490_000..=2_500_000).contains(&last_offset),
            "{last_offset}"
        );
    }

    #[test]
    fn damaged_lines_are_skipped_and_kept_with_their_reason() {
        let log = "(10.000000) can0 041#0000000004000000\nnot a frame\n(10.005000) can0 041#0000000004000100\n";
        let mut replay = Replay::new(log.as_bytes(), Pace::Fastest);
        let offsets: Vec<i64> = replay.by_ref().map(|r| r.offset_us).collect();
        assert_eq!(offsets, [0, 5000]);
        assert_eq!(replay.bad_lines().len(), 1);
        assert_eq!(replay.bad_lines()[0].line, 2);
    }

    #[test]
    fn recorded_pace_waits_for_each_frame() {
        let log = "(10.000000) can0 041#00\n(10.030000) can0 041#01\n";
        let start = Instant::now();
        let frames: Vec<_> = Replay::new(log.as_bytes(), Pace::Recorded).collect();
        assert_eq!(frames.len(), 2);
        // Never early: the second frame is due 30 ms in.
        assert!(start.elapsed() >= Duration::from_millis(30));
    }
}
