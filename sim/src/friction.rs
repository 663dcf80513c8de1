//! Wheel-ground friction: Burckhardt mu(lambda) curves with the surface
//! presets of an MSL field, and the slip ratio regularised at low speed so
//! that starts and reversals stay well behaved.
//!
//! Carpet, artificial grass, the field-line strips and vinyl tape have no
//! published curves. The presets are assumptions, solved so that each curve
//! has its peak and its full-slide value where the table says. The sliding
//! values are low on purpose: the DATCOS paper (sec. 4.5) reports 600 ms to
//! stop without traction control on the field's low adherence; with these
//! curves locked wheels stop the simulated robot from 1.2 m/s in about 0.4 s.
//!
//!
//! | preset | peak mu | at lambda | mu at lambda 1 |
//! |---|---|---|---|
//! | `carpet` | 1.10 | 0.20 | 0.40 |
//! | `artificial_grass` | 0.75 | 0.40 | 0.45 |
//! | `line_marking` | 0.45 | 0.08 | 0.30 |
//! | `vinyl_tape` | 0.35 | 0.10 | 0.22 |

use serde::{Deserialize, Serialize};

/// Below this speed, m/s, the slip ratio's denominator is held: the contact
/// then acts as a stiff damper instead of dividing by zero.
pub const SLIP_REGULARISATION_MPS: f64 = 0.05;

/// Burckhardt's curve `mu = c1 (1 - exp(-c2 lambda)) - c3 lambda`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Burckhardt {
    /// Curve height.
    pub c1: f64,
    /// Curve steepness.
    pub c2: f64,
    /// Fall of the curve past its peak.
    pub c3: f64,
}

impl Burckhardt {
    /// Friction coefficient at slip ratio magnitude `lambda` (0 to 1).
    pub fn mu(&self, lambda: f64) -> f64 {
        let lambda = lambda.clamp(0.0, 1.0);
        (self.c1 * (1.0 - (-self.c2 * lambda).exp()) - self.c3 * lambda).max(0.0)
    }

    /// Gradient dmu/dlambda, the ground truth for the gradient estimator.
    pub fn gradient(&self, lambda: f64) -> f64 {
        self.c1 * self.c2 * (-self.c2 * lambda.clamp(0.0, 1.0)).exp() - self.c3
    }

    /// Slip ratio of the curve's peak (where the gradient vanishes), clamped to [0, 1].
    pub fn peak_slip(&self) -> f64 {
        if self.c3 <= 0.0 {
            return 1.0;
        }
        ((self.c1 * self.c2 / self.c3).ln() / self.c2).clamp(0.0, 1.0)
    }

    /// The curve's highest friction coefficient.
    pub fn peak_mu(&self) -> f64 {
        self.mu(self.peak_slip())
    }

    /// Checks that the curve is physical: positive height and steepness, a
    /// non-negative fall.
    pub fn validate(&self) -> Result<(), String> {
        let finite = self.c1.is_finite() && self.c2.is_finite() && self.c3.is_finite();
        if !finite || self.c1 <= 0.0 || self.c2 <= 0.0 || self.c3 < 0.0 {
            return Err(format!(
                "Burckhardt coefficients need c1 > 0, c2 > 0, c3 >= 0, got ({}, {}, {})",
                self.c1, self.c2, self.c3
            ));
        }
        Ok(())
    }
}

/// A named surface preset or user-given coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Surface {
    /// One of the presets, by name.
    Preset(SurfacePreset),
    /// User-given Burckhardt coefficients.
    Custom(Burckhardt),
}

impl Default for Surface {
    fn default() -> Self {
        Self::Preset(SurfacePreset::Carpet)
    }
}

impl Surface {
    /// The curve of this surface.
    pub fn curve(&self) -> Burckhardt {
        match self {
            Self::Preset(preset) => preset.curve(),
            Self::Custom(curve) => *curve,
        }
    }

    /// A short name for tables and plots.
    pub fn name(&self) -> String {
        match self {
            Self::Preset(preset) => preset.name().to_owned(),
            Self::Custom(c) => format!("custom({}, {}, {})", c.c1, c.c2, c.c3),
        }
    }
}

/// The surfaces of an MSL field, and the tape of the optimal-slip experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SurfacePreset {
    /// Field carpet.
    Carpet,
    /// Artificial grass: a lower, broad peak at high slip.
    ArtificialGrass,
    /// Plastic strips of the field lines.
    LineMarking,
    /// Vinyl tape (optimal-slip paper, sec. IV).
    VinylTape,
    /// Dry asphalt (Burckhardt), for comparison.
    DryAsphalt,
}

impl SurfacePreset {
    /// Every preset.
    pub const ALL: [Self; 5] = [
        Self::Carpet,
        Self::ArtificialGrass,
        Self::LineMarking,
        Self::VinylTape,
        Self::DryAsphalt,
    ];

    /// The preset's curve.
    pub fn curve(self) -> Burckhardt {
        let (c1, c2, c3) = match self {
            Self::Carpet => (1.3515, 15.45, 0.9501),
            Self::ArtificialGrass => (1.162, 5.5, 0.7082),
            Self::LineMarking => (0.466, 65.1, 0.166),
            Self::VinylTape => (0.368, 47.8, 0.148),
            Self::DryAsphalt => (1.2801, 23.99, 0.52),
        };
        Burckhardt { c1, c2, c3 }
    }

    /// The preset's name in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Carpet => "carpet",
            Self::ArtificialGrass => "artificial_grass",
            Self::LineMarking => "line_marking",
            Self::VinylTape => "vinyl_tape",
            Self::DryAsphalt => "dry_asphalt",
        }
    }
}

/// Signed slip ratio `(V_w - V) / max(|V_w|, |V|)`, with the denominator held
/// at [`SLIP_REGULARISATION_MPS`] near standstill. Positive when the wheel
/// turns faster than the ground moves under it, in either direction of travel.
pub fn slip_ratio(wheel_mps: f64, ground_mps: f64) -> f64 {
    let scale = wheel_mps
        .abs()
        .max(ground_mps.abs())
        .max(SLIP_REGULARISATION_MPS);
    let direction = if wheel_mps.abs() >= ground_mps.abs() {
        wheel_mps.signum()
    } else {
        ground_mps.signum()
    };
    (direction * (wheel_mps - ground_mps) / scale).clamp(-1.0, 1.0)
}

/// Longitudinal force of the ground on the wheel's contact patch along the
/// robot's forward axis, N: it drives the chassis forward when the wheel
/// turns faster forward than the ground.
pub fn contact_force_n(curve: &Burckhardt, normal_n: f64, wheel_mps: f64, ground_mps: f64) -> f64 {
    if normal_n <= 0.0 {
        return 0.0;
    }
    let relative = wheel_mps - ground_mps;
    let scale = wheel_mps
        .abs()
        .max(ground_mps.abs())
        .max(SLIP_REGULARISATION_MPS);
    let lambda = (relative.abs() / scale).min(1.0);
    relative.signum() * normal_n * curve.mu(lambda)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_peak_where_documented() {
        let cases = [
            (SurfacePreset::Carpet, 1.10, 0.20, 0.40),
            (SurfacePreset::ArtificialGrass, 0.75, 0.40, 0.45),
            (SurfacePreset::LineMarking, 0.45, 0.08, 0.30),
            (SurfacePreset::VinylTape, 0.35, 0.10, 0.22),
        ];
        for (preset, mu, lambda, slide) in cases {
            let c = preset.curve();
            assert!(
                (c.peak_slip() - lambda).abs() < 0.01,
                "{preset:?} peak slip"
            );
            assert!((c.peak_mu() - mu).abs() < 0.01, "{preset:?} peak mu");
            assert!((c.mu(1.0) - slide).abs() < 0.01, "{preset:?} sliding mu");
        }
    }

    #[test]
    fn peak_is_the_curve_maximum_and_gradient_vanishes_there() {
        for preset in SurfacePreset::ALL {
            let c = preset.curve();
            let peak = c.peak_slip();
            assert!(c.gradient(peak).abs() < 1e-9, "{preset:?}");
            let best = (0..=1000)
                .map(|i| f64::from(i) / 1000.0)
                .fold(0.0_f64, |m, l| m.max(c.mu(l)));
            assert!((best - c.peak_mu()).abs() < 1e-3, "{preset:?}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let c = SurfacePreset::Carpet.curve();
        for lambda in [0.05, 0.2, 0.5, 0.9] {
            let h = 1e-6;
            let numeric = (c.mu(lambda + h) - c.mu(lambda - h)) / (2.0 * h);
            assert!((numeric - c.gradient(lambda)).abs() < 1e-4);
        }
    }

    #[test]
    fn slip_ratio_is_signed_and_regularised() {
        assert!((slip_ratio(1.0, 0.8) - 0.2).abs() < 1e-12);
        assert!((slip_ratio(-1.0, -0.8) - 0.2).abs() < 1e-12);
        assert!(slip_ratio(0.8, 1.0) < 0.0);
        assert_eq!(slip_ratio(0.0, 0.0), 0.0);
        // At standstill a small creep gives a finite ratio, not a full slide.
        assert!((slip_ratio(0.01, 0.0) - 0.2).abs() < 1e-12);
    }

    #[test]
    fn contact_force_opposes_relative_motion_and_vanishes_when_lifted() {
        let c = SurfacePreset::Carpet.curve();
        assert!(contact_force_n(&c, 100.0, 1.2, 1.0) > 0.0);
        assert!(contact_force_n(&c, 100.0, 0.8, 1.0) < 0.0);
        assert_eq!(contact_force_n(&c, 0.0, 2.0, 0.0), 0.0);
        assert_eq!(contact_force_n(&c, 100.0, 1.0, 1.0), 0.0);
    }

    #[test]
    fn surfaces_parse_as_names_or_coefficients() {
        let preset: Surface = serde_json::from_str("\"vinyl_tape\"").expect("preset");
        assert_eq!(preset, Surface::Preset(SurfacePreset::VinylTape));
        let custom: Surface =
            serde_json::from_str(r#"{"c1": 1.0, "c2": 20.0, "c3": 0.4}"#).expect("custom");
        assert_eq!(custom.curve().c2, 20.0);
        assert!(serde_json::from_str::<Surface>("\"ice_rink\"").is_err());
    }
}
