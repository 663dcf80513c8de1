//! The sample period of a controller's status stream, from the frames'
//! arrival times rather than an assumed 1 ms.
//!
//! A controller sends its status on its own timer, so the true period is
//! steady while the arrival times jitter (bus arbitration, the reader's
//! wake-up). The clock is a phase-locked loop: each frame advances the
//! sample time by the whole number of periods nearest to its arrival (more
//! than one when frames went missing, which are counted), then pulls the
//! sample time a share of the way to the arrival and the period a smaller
//! share, so jitter averages out and a drifting controller clock is
//! followed. The pipeline's `dt` is the sample time's advance: over a run
//! the `dt`s sum to the time that passed, with no frame lost or counted
//! twice. A gap longer than [`MAX_GAP_PERIODS`] periods, or time going
//! back, starts the clock again.

#[cfg(not(feature = "std"))]
use crate::math::FloatMath64 as _;
/// Share of the phase error taken per frame.
pub const PHASE_GAIN: f32 = 0.1;
/// Share of the phase error taken into the period per frame.
pub const PERIOD_GAIN: f32 = 0.005;
/// The period stays within this factor of the nominal one.
pub const PERIOD_RANGE: f32 = 1.25;
/// Periods without a frame after which the clock starts again.
pub const MAX_GAP_PERIODS: f32 = 50.0;

/// What one frame's arrival means for the sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleStep {
    /// Time since the previous sample, s.
    pub dt_s: f32,
    /// Frames that went missing before this one.
    pub missed: u32,
    /// Whether the clock started again here (first frame, long gap).
    pub restarted: bool,
}

/// The sample clock of one status stream.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleClock {
    nominal_s: f32,
    period_s: f32,
    sample_us: Option<f64>,
}

impl SampleClock {
    /// A clock for frames nominally `nominal_period_s` apart.
    pub fn new(nominal_period_s: f32) -> Self {
        let nominal_s = if nominal_period_s.is_finite() && nominal_period_s > 0.0 {
            nominal_period_s
        } else {
            1e-3
        };
        Self {
            nominal_s,
            period_s: nominal_s,
            sample_us: None,
        }
    }

    /// The period the clock follows now, s.
    pub fn period_s(&self) -> f32 {
        self.period_s
    }

    /// Takes a frame that arrived at `t_us` (any monotonic microsecond clock).
    pub fn on_frame(&mut self, t_us: i64) -> SampleStep {
        let arrival = t_us as f64;
        let period_us = f64::from(self.period_s) * 1e6;
        let restart = SampleStep {
            dt_s: self.period_s,
            missed: 0,
            restarted: true,
        };
        let Some(sample) = self.sample_us else {
            self.sample_us = Some(arrival);
            return restart;
        };
        let since = arrival - sample;
        if since < -period_us || since > f64::from(MAX_GAP_PERIODS) * period_us {
            self.sample_us = Some(arrival);
            return restart;
        }
        let periods = (since / period_us).round().max(1.0);
        let predicted = sample + periods * period_us;
        let error_us = arrival - predicted;
        let next = predicted + f64::from(PHASE_GAIN) * error_us;
        let adjusted = self.period_s + PERIOD_GAIN * (error_us / periods * 1e-6) as f32;
        self.period_s =
            adjusted.clamp(self.nominal_s / PERIOD_RANGE, self.nominal_s * PERIOD_RANGE);
        self.sample_us = Some(next);
        SampleStep {
            dt_s: ((next - sample) * 1e-6) as f32,
            missed: periods as u32 - 1,
            restarted: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arrival times of frames every `period_us` with `jitter(i)` added.
    fn arrivals(n: i64, period_us: i64, jitter: impl Fn(i64) -> i64) -> Vec<i64> {
        (0..n)
            .map(|i| 1_000_000 + i * period_us + jitter(i))
            .collect()
    }

    #[test]
    fn jittered_frames_give_the_true_period_and_sum_to_the_time_passed() {
        let mut clock = SampleClock::new(1e-3);
        // A controller at 1002 us (its crystal 0.2 % slow), arrivals
        // jittered by up to +-300 us.
        let times = arrivals(5000, 1002, |i| (i * 7919 % 601) - 300);
        let steps: Vec<SampleStep> = times.iter().map(|t| clock.on_frame(*t)).collect();
        assert_eq!(steps.iter().map(|s| s.missed).sum::<u32>(), 0);
        assert!(
            (clock.period_s() - 1.002e-3).abs() < 5e-6,
            "{}",
            clock.period_s()
        );
        let late: Vec<f32> = steps[1000..].iter().map(|s| s.dt_s).collect();
        let spread = late
            .iter()
            .fold(0.0_f32, |m, d| m.max((d - 1.002e-3).abs()));
        assert!(
            spread < 1e-4,
            "dt spread {spread} s against 300 us of jitter"
        );
        let total: f32 = steps[1..].iter().map(|s| s.dt_s).sum();
        let passed = (times[4999] - times[0]) as f32 * 1e-6;
        assert!(
            (total - passed).abs() < 1e-3,
            "{total} s of dt over {passed} s"
        );
    }

    #[test]
    fn missing_frames_are_counted_and_their_time_kept() {
        let mut clock = SampleClock::new(2e-3);
        let times: Vec<i64> = arrivals(100, 2000, |_| 0)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| !(40..43).contains(i))
            .map(|(_, t)| t)
            .collect();
        let steps: Vec<SampleStep> = times.iter().map(|t| clock.on_frame(*t)).collect();
        let gap = steps[40];
        assert_eq!(gap.missed, 3);
        assert!((gap.dt_s - 8e-3).abs() < 1e-6, "{}", gap.dt_s);
        assert_eq!(steps.iter().map(|s| s.missed).sum::<u32>(), 3);
    }

    #[test]
    fn a_long_silence_or_time_going_back_restarts_the_clock() {
        let mut clock = SampleClock::new(1e-3);
        assert!(clock.on_frame(0).restarted);
        assert!(!clock.on_frame(1000).restarted);
        let after_silence = clock.on_frame(1000 + 60_000);
        assert!(after_silence.restarted);
        assert!((after_silence.dt_s - 1e-3).abs() < 1e-6);
        assert!(clock.on_frame(0).restarted);
        // A bad nominal period falls back to 1 ms.
        assert!((SampleClock::new(f32::NAN).period_s() - 1e-3).abs() < 1e-9);
    }
}
