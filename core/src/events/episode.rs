//! Debounced start/end bookkeeping shared by every detector: a condition must
//! hold for a while to start an event and its end condition for a while to
//! end it; duration and peak severity are tracked in between.

use crate::math::Clamp as _;

use super::{Action, EventBatch, EventKind, Level, Phase, WheelEvent, unit_severity};

/// One event's life cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Episode {
    active: bool,
    duration_ms: f32,
    // Side by side, so an idle sample clears both in one store.
    pending_ms: f32,
    peak_severity: f32,
}

impl Episode {
    /// Whether the event is under way.
    pub fn is_active(&self) -> bool {
        self.active
    }

    /// Time since the start condition first held, ms.
    pub fn duration_ms(&self) -> f32 {
        self.duration_ms
    }

    /// Largest severity seen so far.
    pub fn peak_severity(&self) -> f32 {
        self.peak_severity
    }

    /// Advances one sample. While idle, `start` must hold for `start_after_ms`;
    /// while active, `end` must hold for `end_after_ms`. Returns the phase
    /// that this sample begins, if any.
    pub fn update(
        &mut self,
        start: bool,
        end: bool,
        severity: f32,
        start_after_ms: f32,
        end_after_ms: f32,
        dt_ms: f32,
    ) -> Option<Phase> {
        self.advance(
            (|| start, || end),
            || severity,
            (start_after_ms, end_after_ms),
            dt_ms,
        )
        .map(|(phase, _)| phase)
    }

    /// [`Self::update`] on conditions evaluated only where their answer is
    /// read: the start while idle, the end while active, the severity
    /// while active or starting. Idle with the start false, as most
    /// samples are, a detector then costs a test. Returns the phase begun
    /// and this sample's severity within 0 to 1.
    fn advance(
        &mut self,
        (start, end): (impl FnOnce() -> bool, impl FnOnce() -> bool),
        severity: impl FnOnce() -> f32,
        (start_after_ms, end_after_ms): (f32, f32),
        dt_ms: f32,
    ) -> Option<(Phase, f32)> {
        if self.active {
            let end = end();
            let severity = unit_severity(severity());
            self.duration_ms += dt_ms;
            self.peak_severity = self.peak_severity.at_least(severity);
            self.pending_ms = if end { self.pending_ms + dt_ms } else { 0.0 };
            if end && self.pending_ms >= end_after_ms {
                self.active = false;
                self.pending_ms = 0.0;
                return Some((Phase::End, severity));
            }
            return None;
        }
        if !start() {
            self.pending_ms = 0.0;
            self.peak_severity = 0.0;
            return None;
        }
        let severity = unit_severity(severity());
        self.pending_ms += dt_ms;
        self.peak_severity = self.peak_severity.at_least(severity);
        if self.pending_ms >= start_after_ms {
            self.active = true;
            // The event began when its condition first held.
            self.duration_ms = self.pending_ms;
            self.pending_ms = 0.0;
            return Some((Phase::Start, severity));
        }
        None
    }

    /// Ends an active event at once (a detector's own time limit, or a
    /// hand-over to a more specific kind). Returns whether it was active.
    pub fn finish(&mut self) -> bool {
        let was_active = self.active;
        self.active = false;
        self.pending_ms = 0.0;
        was_active
    }

    /// The event for `phase` with this episode's severity and duration.
    pub fn event(
        &self,
        kind: EventKind,
        phase: Phase,
        level: Level,
        action: Action,
        severity: f32,
    ) -> WheelEvent {
        let (severity, duration_ms) = match phase {
            Phase::Start => (severity, 0.0),
            Phase::End => (self.peak_severity, self.duration_ms),
        };
        WheelEvent {
            kind,
            phase,
            level,
            action,
            severity: unit_severity(severity),
            duration_ms,
        }
    }

    /// Advances on conditions evaluated only where they are read (the start
    /// while idle, the end while active, the severity while active or
    /// starting) and pushes the resulting event, if any, into `out`.
    #[allow(clippy::too_many_arguments)]
    pub fn update_into(
        &mut self,
        out: &mut EventBatch,
        kind: EventKind,
        level: Level,
        action: Action,
        conditions: (impl FnOnce() -> bool, impl FnOnce() -> bool),
        severity: impl FnOnce() -> f32,
        timing_ms: (f32, f32),
        dt_ms: f32,
    ) -> Option<Phase> {
        let (phase, severity) = self.advance(conditions, severity, timing_ms, dt_ms)?;
        out.push(self.event(kind, phase, level, action, severity));
        Some(phase)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_after_the_hold_and_ends_after_the_release() {
        let mut episode = Episode::default();
        let mut phases = Vec::new();
        let mut at_end = None;
        for k in 0..10 {
            let phase = episode.update(k < 6, k >= 6, 0.1 * k as f32, 3.0, 2.0, 1.0);
            if phase == Some(Phase::End) {
                at_end = Some((episode.duration_ms(), episode.peak_severity()));
            }
            phases.push(phase);
        }
        assert_eq!(phases[2], Some(Phase::Start));
        assert_eq!(phases[7], Some(Phase::End));
        assert_eq!(phases.iter().flatten().count(), 2);
        // Duration counts from when the condition first held (k=0) to the end (k=7).
        let (duration_ms, peak) = at_end.expect("ended");
        assert_eq!(duration_ms, 8.0);
        assert!((peak - 0.7).abs() < 1e-6);
    }

    #[test]
    fn an_interrupted_condition_restarts_the_hold() {
        let mut episode = Episode::default();
        for start in [true, true, false, true, true] {
            assert_eq!(episode.update(start, false, 0.5, 3.0, 1.0, 1.0), None);
        }
        assert_eq!(
            episode.update(true, false, 0.5, 3.0, 1.0, 1.0),
            Some(Phase::Start)
        );
    }

    #[test]
    fn end_event_carries_peak_and_duration() {
        let mut episode = Episode::default();
        episode.update(true, false, 0.9, 0.0, 0.0, 1.0);
        episode.update(false, false, 0.2, 0.0, 0.0, 1.0);
        episode.update(false, true, 0.2, 0.0, 0.0, 1.0);
        let end = episode.event(EventKind::Slip, Phase::End, Level::Local, Action::None, 0.2);
        assert_eq!(end.severity, 0.9);
        assert_eq!(end.duration_ms, 3.0);
        assert!(!episode.is_active());
    }
}
