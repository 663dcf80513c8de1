//! A value sampled over a whole match in bounded memory: one point per
//! step of the robot's clock, and when the points fill up every other one
//! goes and the step doubles, so a long match keeps its shape at a coarser
//! grain. The team view draws a robot's health score from it.

/// Points kept at most.
pub const MAX_POINTS: usize = 240;
/// The step of a new series, µs: 20 minutes before the first thinning.
pub const FIRST_STEP_US: i64 = 5_000_000;

/// `(t_unix_us, value)` points, oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchSeries {
    step_us: i64,
    next_us: Option<i64>,
    points: Vec<(i64, f64)>,
}

impl Default for MatchSeries {
    fn default() -> Self {
        Self {
            step_us: FIRST_STEP_US,
            next_us: None,
            points: Vec::new(),
        }
    }
}

impl MatchSeries {
    /// Whether a point is due at `t_us`.
    pub fn due(&self, t_us: i64) -> bool {
        self.next_us.is_none_or(|next| t_us >= next)
    }

    /// Adds the point at `t_us`; call only when [`Self::due`].
    pub fn push(&mut self, t_us: i64, value: f64) {
        if self.points.len() == MAX_POINTS {
            let mut i = 0;
            self.points.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.step_us *= 2;
        }
        self.points.push((t_us, value));
        self.next_us = Some(t_us + self.step_us);
    }

    /// The points, oldest first.
    pub fn points(&self) -> &[(i64, f64)] {
        &self.points
    }

    /// The time between points now, µs.
    pub fn step_us(&self) -> i64 {
        self.step_us
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn fill(series: &mut MatchSeries, until_us: i64) {
        let mut t = 0;
        while t <= until_us {
            if series.due(t) {
                series.push(t, t as f64);
            }
            t += 100_000;
        }
    }

    #[test]
    fn samples_once_a_step_whatever_the_rate_of_calls() {
        let mut series = MatchSeries::default();
        fill(&mut series, 60_000_000);
        let times: Vec<i64> = series.points().iter().map(|p| p.0).collect();
        assert_eq!(
            times,
            (0..=12).map(|i| i * FIRST_STEP_US).collect::<Vec<_>>()
        );
    }

    #[test]
    fn a_long_match_is_thinned_to_a_coarser_step_and_keeps_its_ends() {
        let mut series = MatchSeries::default();
        let four_hours = 4 * 3600 * 1_000_000;
        fill(&mut series, four_hours);
        let points = series.points();
        assert!(points.len() <= MAX_POINTS, "{}", points.len());
        assert!(points.len() > MAX_POINTS / 2, "{}", points.len());
        assert_eq!(points[0].0, 0);
        assert!(four_hours - points.last().unwrap().0 <= series.step_us());
        assert!(series.step_us() >= 8 * FIRST_STEP_US);
        let steps: Vec<i64> = points.windows(2).map(|w| w[1].0 - w[0].0).collect();
        assert!(steps.iter().all(|&s| s <= series.step_us()), "{steps:?}");
    }
}
