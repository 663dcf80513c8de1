//! The naive baseline datcos is measured against: a VESC-style traction check
//! that calls a wheel slipping when it turns faster than the other driven
//! wheel by a margin. It needs no model, no current and no observer, and sees
//! nothing when both wheels slip together or the ground itself changes.

/// Default absolute speed margin, m/s.
pub const DEFAULT_SPEED_MARGIN_MPS: f32 = 0.3;
/// Default relative speed margin, share of the other wheel's speed.
pub const DEFAULT_SPEED_RATIO: f32 = 0.2;
/// Default time the difference must persist, ms.
pub const DEFAULT_HOLD_MS: f32 = 5.0;

/// Speed-difference slip check of one wheel against its partner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedDifferenceCheck {
    /// Absolute margin, m/s.
    pub margin_mps: f32,
    /// Relative margin, share of the partner's speed.
    pub ratio: f32,
    /// Time the difference must persist, ms.
    pub hold_ms: f32,
    over_ms: f32,
}

impl Default for SpeedDifferenceCheck {
    fn default() -> Self {
        Self {
            margin_mps: DEFAULT_SPEED_MARGIN_MPS,
            ratio: DEFAULT_SPEED_RATIO,
            hold_ms: DEFAULT_HOLD_MS,
            over_ms: 0.0,
        }
    }
}

impl SpeedDifferenceCheck {
    /// Whether this wheel counts as slipping after this sample.
    pub fn step(&mut self, speed_mps: f32, partner_speed_mps: f32, dt_s: f32) -> bool {
        let excess = speed_mps.abs() - partner_speed_mps.abs();
        let margin = self.margin_mps.max(self.ratio * partner_speed_mps.abs());
        if excess <= margin {
            self.over_ms = 0.0;
            return false;
        }
        self.over_ms += dt_s * 1000.0;
        self.over_ms >= self.hold_ms
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_a_wheel_faster_than_its_partner() {
        let mut check = SpeedDifferenceCheck::default();
        let flags: Vec<bool> = (0..10).map(|_| check.step(1.8, 1.0, 0.001)).collect();
        assert!(!flags[3] && flags[4] && flags[9]);
        assert!(!check.step(1.1, 1.0, 0.001));
    }

    #[test]
    fn relative_margin_grows_with_speed_and_direction_does_not_matter() {
        let mut check = SpeedDifferenceCheck {
            hold_ms: 0.0,
            ..SpeedDifferenceCheck::default()
        };
        // At 2 m/s the margin is 0.4 m/s.
        assert!(!check.step(2.35, 2.0, 0.001));
        assert!(check.step(-2.45, -2.0, 0.001));
        // Both wheels spinning together are invisible to it.
        assert!(!check.step(2.5, 2.5, 0.001));
    }
}
