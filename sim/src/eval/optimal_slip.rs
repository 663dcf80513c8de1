//! The optimal-slip estimates against the physics, per surface under the
//! wheel: how often the identified gradient dmu/dlambda has the sign of the
//! true one while the identification's excitation gate is open, how far
//! the progressive optimal slip lies from the surface's true peak slip, and
//! how far the contact friction estimate lies from the friction in use.
//! The presets are reported one by one; every custom curve (a worn wheel
//! set, a generated surface) is pooled into one `custom curves` row.

use datcos_core::pipeline::WheelOutput;
use serde::Serialize;

use crate::friction::{Surface, SurfacePreset};
use crate::plant::ContactTruth;

/// A wheel this slow tells nothing of its surface, m/s.
const MIN_SPEED_MPS: f64 = 0.3;
/// A wheel under this share of its static load is (nearly) lifted.
const MIN_LOAD_SHARE: f64 = 0.2;

/// What one surface's samples showed.
#[derive(Debug, Clone, PartialEq, Default)]
struct SurfaceSamples {
    gated: u64,
    sign_agreed: u64,
    slip_errors: Vec<f32>,
    mu_errors: Vec<f32>,
}

/// The row a surface's samples go to: its preset, or `None` for the
/// pooled custom curves.
type SurfaceRow = Option<SurfacePreset>;

fn row_of(surface: Surface) -> SurfaceRow {
    match surface {
        Surface::Preset(preset) => Some(preset),
        Surface::Custom(_) => None,
    }
}

fn row_name(row: SurfaceRow) -> String {
    row.map_or_else(|| "custom curves".to_owned(), |p| p.name().to_owned())
}

/// The samples of a run or a sweep, by surface.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OptimalSlipSamples {
    surfaces: Vec<(SurfaceRow, SurfaceSamples)>,
}

impl OptimalSlipSamples {
    fn entry(&mut self, surface: SurfaceRow) -> &mut SurfaceSamples {
        let at = self
            .surfaces
            .iter()
            .position(|(s, _)| *s == surface)
            .unwrap_or_else(|| {
                self.surfaces.push((surface, SurfaceSamples::default()));
                self.surfaces.len() - 1
            });
        &mut self.surfaces[at].1
    }

    /// Records one wheel's sample against its contact's truth.
    pub fn record(&mut self, contact: &ContactTruth, output: &WheelOutput, static_load_n: f64) {
        if contact.ground_mps.abs().max(contact.wheel_mps.abs()) < MIN_SPEED_MPS
            || contact.normal_n < MIN_LOAD_SHARE * static_load_n
        {
            return;
        }
        let samples = self.entry(row_of(contact.surface));
        samples
            .mu_errors
            .push((f64::from(output.mu_est().abs()) - contact.mu).abs() as f32);
        if let (Some(gradient), true) = (output.mu_gradient, output.gradient_updated) {
            samples.gated += 1;
            if (gradient >= 0.0) == (contact.mu_gradient >= 0.0) {
                samples.sign_agreed += 1;
            }
        }
        if let Some(optimal) = output.optimal_slip {
            samples
                .slip_errors
                .push((f64::from(optimal) - contact.peak_slip).abs() as f32);
        }
    }

    /// Adds another run's samples.
    pub fn merge(&mut self, other: &Self) {
        for (surface, theirs) in &other.surfaces {
            let ours = self.entry(*surface);
            ours.gated += theirs.gated;
            ours.sign_agreed += theirs.sign_agreed;
            ours.slip_errors.extend(&theirs.slip_errors);
            ours.mu_errors.extend(&theirs.mu_errors);
        }
    }

    /// The figures per surface, by name.
    pub fn figures(&self) -> Vec<SurfaceFigures> {
        let mut out: Vec<SurfaceFigures> = self
            .surfaces
            .iter()
            .map(|(surface, s)| SurfaceFigures {
                surface: row_name(*surface),
                samples: s.mu_errors.len(),
                gated_samples: s.gated,
                sign_agreement: (s.gated > 0).then(|| s.sign_agreed as f64 / s.gated as f64),
                optimal_slip_samples: s.slip_errors.len(),
                optimal_slip_error_p50: median(&s.slip_errors),
                mu_error_p50: median(&s.mu_errors),
            })
            .collect();
        out.sort_by(|a, b| a.surface.cmp(&b.surface));
        out
    }
}

fn median(values: &[f32]) -> Option<f64> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f32::total_cmp);
    sorted.get(sorted.len() / 2).map(|v| f64::from(*v))
}

/// One surface's optimal-slip figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SurfaceFigures {
    /// The surface under the wheel.
    pub surface: String,
    /// Samples of a loaded, moving wheel on it.
    pub samples: usize,
    /// Of those, samples with a ground speed and the excitation gate open.
    pub gated_samples: u64,
    /// Share of gated samples where the identified gradient had the true sign.
    pub sign_agreement: Option<f64>,
    /// Samples with an optimal-slip estimate (a ground speed).
    pub optimal_slip_samples: usize,
    /// Median distance of the optimal slip from the true peak slip.
    pub optimal_slip_error_p50: Option<f64>,
    /// Median distance of the friction estimate from the friction in use.
    pub mu_error_p50: Option<f64>,
}
