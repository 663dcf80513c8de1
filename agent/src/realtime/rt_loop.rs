//! The 1 kHz loop on its own thread: it runs one step per period against
//! absolute deadlines, takes the async side's commands with `try_recv`,
//! hands each step's output back with `try_send` on a bounded channel and
//! counts what it drops, so the network never blocks it. (At the fastest
//! pace, for replays and measurements, it waits for room instead: nothing
//! is real-time there and nothing should be lost.) It measures its own timing (rate, and lateness of each
//! wake-up against its deadline) into a fixed histogram, and publishes a
//! snapshot about once a second without ever waiting for a lock.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Lateness is binned in whole microseconds up to this; later wake-ups land
/// in the last bin.
const HISTOGRAM_US: usize = 20_000;

/// One step of whatever the loop drives (the simulator and the nodes, or the
/// CAN bus of a real robot).
pub trait Step {
    /// What a step hands to the async side.
    type Output: Send + 'static;
    /// What the async side asks of the work.
    type Command: Send + 'static;

    /// Takes one command, before the next step.
    fn command(&mut self, command: Self::Command);

    /// Runs one period's work.
    fn step(&mut self) -> Self::Output;

    /// Told once, before the first step of a paced loop, the wall-clock
    /// time (µs since the Unix epoch) that step is due: work that stamps
    /// its output anchors its clock here, not when it was built.
    fn started(&mut self, _first_step_unix_us: i64) {}

    /// Whether the work has come to its end (a replayed log).
    fn finished(&self) -> bool {
        false
    }
}

/// How fast the loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopPace {
    /// One step per period, against absolute deadlines.
    Every(Duration),
    /// Step after step, waiting for room in the channel rather than dropping.
    Fastest,
}

/// Timing of the loop over some window.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LoopTiming {
    /// Steps run.
    pub cycles: u64,
    /// Outputs the async side had no room for.
    pub dropped: u64,
    /// Steps per second over the window.
    pub loop_hz: f64,
    /// Median lateness of a wake-up after its deadline, µs.
    pub jitter_p50_us: u32,
    /// 99th percentile of that lateness, µs.
    pub jitter_p99_us: u32,
    /// Largest lateness, µs.
    pub jitter_max_us: u32,
}

/// Lateness histogram: percentiles without storing samples or allocating
/// per step.
#[derive(Debug, Clone)]
pub struct LatenessHistogram {
    bins: Vec<u32>,
    count: u64,
    max_us: u32,
}

impl Default for LatenessHistogram {
    fn default() -> Self {
        Self {
            bins: vec![0; HISTOGRAM_US + 1],
            count: 0,
            max_us: 0,
        }
    }
}

impl LatenessHistogram {
    /// Records one wake-up `late_us` after its deadline.
    pub fn record(&mut self, late_us: u32) {
        let bin = (late_us as usize).min(HISTOGRAM_US);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_us = self.max_us.max(late_us);
    }

    /// The lateness below which `q` (0 to 1) of the wake-ups fall, µs.
    pub fn percentile_us(&self, q: f64) -> u32 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (us, n) in self.bins.iter().enumerate() {
            seen += u64::from(*n);
            if seen >= rank {
                return us as u32;
            }
        }
        self.max_us
    }

    /// Largest lateness, µs.
    pub fn max_us(&self) -> u32 {
        self.max_us
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.bins.iter_mut().for_each(|b| *b = 0);
        self.count = 0;
        self.max_us = 0;
    }
}

/// The loop's thread and what it shares.
#[derive(Debug)]
pub struct LoopHandle {
    join: JoinHandle<LoopTiming>,
    stop: Arc<AtomicBool>,
    timing: TimingReader,
}

/// A reader of the loop's timing for another thread.
#[derive(Debug, Clone)]
pub struct TimingReader {
    latest: Arc<Mutex<LoopTiming>>,
    dropped: Arc<AtomicU64>,
}

impl TimingReader {
    /// Timing of the last completed window (about a second), for health.
    pub fn latest(&self) -> LoopTiming {
        self.latest.lock().map(|t| *t).unwrap_or_default()
    }

    /// Outputs dropped since the loop started.
    pub fn dropped_total(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl LoopHandle {
    /// A reader of the timing that outlives this handle's borrow.
    pub fn timing_reader(&self) -> TimingReader {
        self.timing.clone()
    }

    /// Whether the loop has ended by itself (its work finished, or the
    /// receiving side went away at the fastest pace).
    pub fn is_finished(&self) -> bool {
        self.join.is_finished()
    }

    /// Stops the loop and returns its timing over the whole run.
    pub fn stop(self) -> LoopTiming {
        self.stop.store(true, Ordering::Relaxed);
        self.join.join().unwrap_or_default()
    }
}

/// Starts `work` on its own thread at `pace`, commands from `commands`,
/// outputs into `tx`.
pub fn spawn<W: Step + Send + 'static>(
    work: W,
    pace: LoopPace,
    tx: SyncSender<W::Output>,
    commands: Receiver<W::Command>,
) -> std::io::Result<LoopHandle> {
    let stop = Arc::new(AtomicBool::new(false));
    let timing = TimingReader {
        latest: Arc::new(Mutex::new(LoopTiming::default())),
        dropped: Arc::new(AtomicU64::new(0)),
    };
    let (stop_flag, published) = (Arc::clone(&stop), timing.clone());
    let join = std::thread::Builder::new()
        .name("datcos-1khz".into())
        .spawn(move || run(work, pace, &tx, &commands, &stop_flag, &published))?;
    Ok(LoopHandle { join, stop, timing })
}

/// The loop on its thread, until `stop`, the work's end or, at the fastest
/// pace, the receiver's; returns its timing over the whole run.
fn run<W: Step>(
    mut work: W,
    pace: LoopPace,
    tx: &SyncSender<W::Output>,
    commands: &Receiver<W::Command>,
    stop: &AtomicBool,
    published: &TimingReader,
) -> LoopTiming {
    let period = match pace {
        LoopPace::Every(period) => period,
        LoopPace::Fastest => Duration::ZERO,
    };
    let mut meter = Meter::new();
    if let LoopPace::Every(period) = pace {
        work.started(datcos_net::clock::unix_now_us() + period.as_micros() as i64);
    }
    let mut deadline = meter.start;
    while !stop.load(Ordering::Relaxed) && !work.finished() {
        deadline += period;
        let now = Instant::now();
        if let Some(wait) = deadline.checked_duration_since(now) {
            std::thread::sleep(wait);
        }
        meter.woke(late_us(deadline));
        while let Ok(command) = commands.try_recv() {
            work.command(command);
        }
        let output = work.step();
        meter.stepped();
        if pace == LoopPace::Fastest {
            if tx.send(output).is_err() {
                break;
            }
        } else if tx.try_send(output).is_err() {
            // Full or gone: either way the loop must not wait.
            let dropped = meter.dropped_one();
            published.dropped.store(dropped, Ordering::Relaxed);
        }
        meter.end_window_when_due(&published.latest);
        // Fell far behind (a suspended process): start afresh rather than burst.
        if Instant::now().saturating_duration_since(deadline) > period * 100 {
            deadline = Instant::now();
        }
    }
    meter.whole()
}

/// How long after `deadline` the loop woke, µs.
fn late_us(deadline: Instant) -> u32 {
    Instant::now()
        .saturating_duration_since(deadline)
        .as_micros()
        .min(u128::from(u32::MAX)) as u32
}

/// The loop's counts over the whole run and over the current window.
struct Meter {
    whole: LatenessHistogram,
    window: LatenessHistogram,
    cycles: u64,
    dropped: u64,
    window_cycles: u64,
    window_dropped: u64,
    start: Instant,
    window_start: Instant,
}

impl Meter {
    fn new() -> Self {
        let (whole, window) = (LatenessHistogram::default(), LatenessHistogram::default());
        let start = Instant::now();
        Self {
            whole,
            window,
            cycles: 0,
            dropped: 0,
            window_cycles: 0,
            window_dropped: 0,
            start,
            window_start: start,
        }
    }

    fn woke(&mut self, late_us: u32) {
        self.whole.record(late_us);
        self.window.record(late_us);
    }

    fn stepped(&mut self) {
        self.cycles += 1;
        self.window_cycles += 1;
    }

    /// Counts one output dropped; returns the run's total.
    fn dropped_one(&mut self) -> u64 {
        self.dropped += 1;
        self.window_dropped += 1;
        self.dropped
    }

    /// About once a second: the window's timing into `latest`, and a new window.
    fn end_window_when_due(&mut self, latest: &Mutex<LoopTiming>) {
        let elapsed = self.window_start.elapsed();
        if elapsed < Duration::from_secs(1) {
            return;
        }
        let timing = timing_of(
            &self.window,
            self.window_cycles,
            self.window_dropped,
            elapsed,
        );
        // Never wait for the reader: skip this update if it holds the lock.
        if let Ok(mut slot) = latest.try_lock() {
            *slot = timing;
        }
        self.window.clear();
        (self.window_cycles, self.window_dropped) = (0, 0);
        self.window_start = Instant::now();
    }

    fn whole(&self) -> LoopTiming {
        timing_of(&self.whole, self.cycles, self.dropped, self.start.elapsed())
    }
}

fn timing_of(h: &LatenessHistogram, cycles: u64, dropped: u64, elapsed: Duration) -> LoopTiming {
    LoopTiming {
        cycles,
        dropped,
        loop_hz: cycles as f64 / elapsed.as_secs_f64().max(f64::EPSILON),
        jitter_p50_us: h.percentile_us(0.5),
        jitter_p99_us: h.percentile_us(0.99),
        jitter_max_us: h.max_us(),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    struct Counter(u64);

    fn every_ms() -> LoopPace {
        LoopPace::Every(Duration::from_millis(1))
    }

    #[test]
    fn at_the_fastest_pace_nothing_is_dropped() {
        let (tx, rx) = std::sync::mpsc::sync_channel(4);
        let (_commands, commands_rx) = std::sync::mpsc::channel();
        let handle = spawn(Counter(0), LoopPace::Fastest, tx, commands_rx).unwrap();
        let received: Vec<u64> = rx.iter().take(1000).collect();
        assert_eq!(received, (1..=1000).collect::<Vec<_>>());
        drop(rx);
        let timing = handle.stop();
        assert_eq!(timing.dropped, 0);
    }

    impl Step for Counter {
        type Output = u64;
        type Command = u64;
        fn command(&mut self, jump: u64) {
            self.0 += jump;
        }
        fn step(&mut self) -> u64 {
            self.0 += 1;
            self.0
        }
    }

    /// Outputs each step's wall-clock stamp as it would: from its anchor.
    struct Stamped {
        anchor_us: i64,
        steps: i64,
    }

    impl Step for Stamped {
        type Output = (i64, i64);
        type Command = ();
        fn command(&mut self, (): ()) {}
        fn step(&mut self) -> (i64, i64) {
            let stamp = self.anchor_us + self.steps * 1000;
            self.steps += 1;
            (stamp, datcos_net::clock::unix_now_us())
        }
        fn started(&mut self, first_step_unix_us: i64) {
            self.anchor_us = first_step_unix_us;
        }
    }

    #[test]
    fn a_paced_loop_anchors_the_work_clock_at_its_first_step() {
        let (tx, rx) = std::sync::mpsc::sync_channel(64);
        let (_commands, commands_rx) = std::sync::mpsc::channel();
        // Built long before the loop starts, as a robot waiting on its boot.
        let work = Stamped {
            anchor_us: datcos_net::clock::unix_now_us() - 60_000_000,
            steps: 0,
        };
        let handle = spawn(work, every_ms(), tx, commands_rx).unwrap();
        let stamped: Vec<(i64, i64)> = rx.iter().take(20).collect();
        handle.stop();
        for (stamp, ran) in stamped {
            // A step runs at or after its due time, by less than a shared
            // machine's worst wake-up.
            assert!(ran - stamp > -200, "stamped {stamp}, ran {ran}");
            assert!(ran - stamp < 500_000, "stamped {stamp}, ran {ran}");
        }
    }

    #[test]
    fn percentiles_come_from_the_histogram() {
        let mut h = LatenessHistogram::default();
        for us in 1..=100 {
            h.record(us);
        }
        assert_eq!(h.percentile_us(0.5), 50);
        assert_eq!(h.percentile_us(0.99), 99);
        assert_eq!(h.max_us(), 100);
        h.record(1_000_000);
        assert_eq!(h.max_us(), 1_000_000);
        assert_eq!(h.percentile_us(1.0), HISTOGRAM_US as u32);
    }

    #[test]
    fn a_full_channel_drops_and_counts_instead_of_blocking() {
        let (tx, rx) = std::sync::mpsc::sync_channel(8);
        let (_commands, commands_rx) = std::sync::mpsc::channel();
        let handle = spawn(Counter(0), every_ms(), tx, commands_rx).unwrap();
        // Nobody reads: the loop must go on regardless.
        std::thread::sleep(Duration::from_millis(150));
        let timing = handle.stop();
        let received: Vec<u64> = rx.try_iter().collect();
        assert_eq!(
            received,
            (1..=8).collect::<Vec<_>>(),
            "the first eight got through"
        );
        assert!(timing.cycles > 8, "the loop kept stepping: {timing:?}");
        assert_eq!(timing.dropped, timing.cycles - 8);
    }

    #[test]
    fn outputs_arrive_in_order_while_the_reader_keeps_up() {
        let (tx, rx) = std::sync::mpsc::sync_channel(64);
        let (commands, commands_rx) = std::sync::mpsc::channel();
        let handle = spawn(Counter(0), every_ms(), tx, commands_rx).unwrap();
        let mut last = 0;
        for _ in 0..50 {
            let next = rx.recv_timeout(Duration::from_secs(5)).unwrap();
            assert_eq!(next, last + 1);
            last = next;
        }
        commands.send(1000).unwrap();
        let jumped = (0..100)
            .map(|_| rx.recv_timeout(Duration::from_secs(5)).unwrap())
            .find(|n| *n > 1000);
        assert!(jumped.is_some(), "the command reached the work");
        let timing = handle.stop();
        assert!(timing.cycles >= 50);
        assert!(timing.jitter_max_us >= timing.jitter_p99_us);
        assert!(timing.jitter_p99_us >= timing.jitter_p50_us);
    }
}
