//! The traction-control modes compared on the scenarios built for them
//! (`tape_straight`, `patch_turning`, `split_mu_start`, `stop_on_tape`, each
//! with a free measuring wheel), from the truth of the physics:
//!
//! | figure | definition |
//! |---|---|
//! | `path_deviation_m` | largest distance of the driven axle's centre from the commanded path (the script's body commands integrated from the start pose), m |
//! | `heading_error_deg` | at the end, the heading less the commanded path's heading at its nearest point, degrees, magnitude |
//! | `mean_slip`, `peak_slip` | true slip ratio magnitude per wheel `[left, right]` while it moves (wheel or ground above [`MOVING_MPS`]) |
//! | `near_optimum_share` | share of the samples a wheel spends moving on a patch with its slip within [`NEAR_OPTIMUM`] of the patch's true peak slip |
//! | `time_to_speed_s` | from the last speed-up step until the chassis reaches [`SPEED_REACHED_SHARE`] of it, s |
//! | `stopping_distance_m` | from the stop step until the chassis stands ([`STOPPED_MPS`]), m |
//! | `limited_share` | share of the run the optimal-slip loop held the robot traction-limited |

use datcos_core::thresholds::Thresholds;
use datcos_core::traction::TractionMode;
use serde::Serialize;

use crate::closed_loop::{Run, RunError, run_scenario};
use crate::eval::percentile;
use crate::eval::traction::STOPPED_MPS;
use crate::scenario::Scenario;

/// The scenarios the modes are compared on.
pub const MODE_SCENARIOS: [&str; 4] = [
    "tape_straight",
    "patch_turning",
    "split_mu_start",
    "stop_on_tape",
];
/// A wheel or its ground faster than this moves, m/s.
pub const MOVING_MPS: f64 = 0.3;
/// Slip within this of the true peak slip is near the optimum.
pub const NEAR_OPTIMUM: f64 = 0.05;
/// Share of a commanded speed that counts as reached.
pub const SPEED_REACHED_SHARE: f64 = 0.95;

/// What one run in one mode showed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ModeFigures {
    /// Largest distance from the commanded path, m.
    pub path_deviation_m: f64,
    /// Heading error at the end, degrees.
    pub heading_error_deg: f64,
    /// Mean slip ratio magnitude per wheel while moving.
    pub mean_slip: [f64; 2],
    /// Peak slip ratio magnitude per wheel while moving.
    pub peak_slip: [f64; 2],
    /// Share of the moving samples on a patch with the slip near the true optimum.
    pub near_optimum_share: Option<f64>,
    /// Time to the commanded speed, s.
    pub time_to_speed_s: Option<f64>,
    /// Stopping distance, m.
    pub stopping_distance_m: Option<f64>,
    /// Share of the run traction-limited.
    pub limited_share: f64,
}

/// The commanded path: the script's body commands integrated at the
/// trace's rate from the origin, heading along +x.
fn commanded_path(scenario: &Scenario, samples: usize, dt_s: f64) -> Vec<[f64; 3]> {
    let track = scenario.robot.chassis.track_width_m;
    let (mut x, mut y, mut heading) = (0.0, 0.0, 0.0);
    (0..samples)
        .map(|k| {
            let [left, right] = scenario.references(k as f64 * dt_s);
            let speed = 0.5 * (left + right);
            let yaw_rate = (right - left) / track;
            let mid = heading + 0.5 * yaw_rate * dt_s;
            x += speed * mid.cos() * dt_s;
            y += speed * mid.sin() * dt_s;
            heading += yaw_rate * dt_s;
            [x, y, heading]
        })
        .collect()
}

/// The nearest point of `path` to `(x, y)`: its index and distance.
fn nearest(path: &[[f64; 3]], x: f64, y: f64) -> (usize, f64) {
    path.iter()
        .enumerate()
        .map(|(i, p)| (i, (p[0] - x).hypot(p[1] - y)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((0, 0.0))
}

/// Samples between path checks: 10 ms is 25 mm at 2.5 m/s.
const PATH_STRIDE: usize = 10;

/// The path figures of a run: largest deviation, and the heading error at the end.
fn path_figures(run: &Run) -> (f64, f64) {
    let trace = &run.trace;
    let path = commanded_path(&run.scenario, trace.len(), f64::from(trace.dt_s));
    let mut deviation = 0.0_f64;
    for k in (0..trace.len()).step_by(PATH_STRIDE) {
        let (_, d) = nearest(&path, f64::from(trace.x_m[k]), f64::from(trace.y_m[k]));
        deviation = deviation.max(d);
    }
    let Some(last) = trace.len().checked_sub(1) else {
        return (0.0, 0.0);
    };
    let (at, _) = nearest(
        &path,
        f64::from(trace.x_m[last]),
        f64::from(trace.y_m[last]),
    );
    let error = f64::from(trace.heading_rad[last]) - path[at][2];
    let wrapped =
        (error + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    (deviation, wrapped.abs().to_degrees())
}

/// Mean and peak slip magnitude per wheel, and the share near the optimum on patches.
fn slip_figures(run: &Run) -> ([f64; 2], [f64; 2], Option<f64>) {
    let mut mean = [0.0; 2];
    let mut peak = [0.0_f64; 2];
    let (mut near, mut on_patch) = (0_u32, 0_u32);
    for (i, w) in run.trace.wheels.iter().enumerate() {
        let mut n = 0_u32;
        for k in 0..w.true_slip.len() {
            let moving = f64::from(w.speed_mps[k].abs().max(w.ground_mps[k].abs())) > MOVING_MPS;
            if !moving {
                continue;
            }
            let slip = f64::from(w.true_slip[k].abs());
            mean[i] += slip;
            peak[i] = peak[i].max(slip);
            n += 1;
            if w.on_patch[k] {
                on_patch += 1;
                near += u32::from((slip - f64::from(w.peak_slip[k])).abs() <= NEAR_OPTIMUM);
            }
        }
        mean[i] /= f64::from(n.max(1));
    }
    let share = (on_patch > 0).then(|| f64::from(near) / f64::from(on_patch));
    (mean, peak, share)
}

/// Time from the last speed-up step to its speed, and the stopping
/// distance from the stop step.
fn speed_figures(run: &Run) -> (Option<f64>, Option<f64>) {
    let trace = &run.trace;
    let dt_s = f64::from(trace.dt_s);
    let at = |t_s: f64| ((t_s / dt_s).round() as usize).min(trace.len());
    let body = |s: &crate::scenario::ScriptStep| s.body.map(|b| b.speed_mps);
    let speed_up = run
        .scenario
        .script
        .iter()
        .rev()
        .find(|s| body(s).is_some_and(|v| v > 0.0));
    let time_to_speed = speed_up.and_then(|step| {
        let target = body(step)?;
        let from = at(step.at_s);
        trace.body_speed_mps[from..]
            .iter()
            .position(|v| f64::from(*v) >= SPEED_REACHED_SHARE * target)
            .map(|k| k as f64 * dt_s)
    });
    let stop = run
        .scenario
        .script
        .iter()
        .find(|s| body(s) == Some(0.0) && s.ramp_s == 0.0);
    let stopping_distance = stop.and_then(|step| {
        let from = at(step.at_s);
        let stands = trace.body_speed_mps[from..]
            .iter()
            .position(|v| f64::from(v.abs()) < STOPPED_MPS)?;
        Some(
            trace.body_speed_mps[from..from + stands]
                .iter()
                .map(|v| f64::from(v.abs()) * dt_s)
                .sum(),
        )
    });
    (time_to_speed, stopping_distance)
}

/// Measures one run.
pub fn measure(run: &Run) -> ModeFigures {
    let (path_deviation_m, heading_error_deg) = path_figures(run);
    let (mean_slip, peak_slip, near_optimum_share) = slip_figures(run);
    let (time_to_speed_s, stopping_distance_m) = speed_figures(run);
    let limited = run.trace.traction_limited.iter().filter(|l| **l).count();
    ModeFigures {
        path_deviation_m,
        heading_error_deg,
        mean_slip,
        peak_slip,
        near_optimum_share,
        time_to_speed_s,
        stopping_distance_m,
        limited_share: limited as f64 / run.trace.len().max(1) as f64,
    }
}

/// Runs `scenario` once per mode, on `thresholds` with each mode's switches.
pub fn run_modes(
    scenario: &Scenario,
    thresholds: &Thresholds,
    seed: u64,
) -> Result<Vec<(TractionMode, ModeFigures)>, RunError> {
    TractionMode::ALL
        .into_iter()
        .map(|mode| {
            let mut set = *thresholds;
            mode.apply(&mut set.traction);
            Ok((mode, measure(&run_scenario(scenario, &set, seed)?)))
        })
        .collect()
}

/// Medians over the runs of one scenario in one mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeRow {
    /// The scenario.
    pub scenario: String,
    /// The mode's name.
    pub mode: String,
    /// Runs (seeds x surfaces) the medians are over.
    pub runs: usize,
    /// Median largest distance from the commanded path, m.
    pub path_deviation_m: Option<f64>,
    /// Median heading error at the end, degrees.
    pub heading_error_deg: Option<f64>,
    /// Median mean slip per wheel.
    pub mean_slip: [Option<f64>; 2],
    /// Median peak slip per wheel.
    pub peak_slip: [Option<f64>; 2],
    /// Median share near the true optimum on patches.
    pub near_optimum_share: Option<f64>,
    /// Median time to the commanded speed, s.
    pub time_to_speed_s: Option<f64>,
    /// Median stopping distance, m.
    pub stopping_distance_m: Option<f64>,
    /// Median share of the run traction-limited.
    pub limited_share: Option<f64>,
}

/// The table: one row per scenario and mode, in the order of
/// [`MODE_SCENARIOS`] and [`TractionMode::ALL`], from each run's figures.
pub fn mode_table(runs: &[(String, TractionMode, ModeFigures)]) -> Vec<ModeRow> {
    let mut rows = Vec::new();
    for scenario in MODE_SCENARIOS {
        for mode in TractionMode::ALL {
            let figures: Vec<&ModeFigures> = runs
                .iter()
                .filter(|(s, m, _)| s == scenario && *m == mode)
                .map(|(_, _, f)| f)
                .collect();
            if figures.is_empty() {
                continue;
            }
            let median = |pick: &dyn Fn(&ModeFigures) -> Option<f64>| {
                let values: Vec<f64> = figures.iter().filter_map(|f| pick(f)).collect();
                percentile(&values, 0.5)
            };
            rows.push(ModeRow {
                scenario: scenario.to_owned(),
                mode: mode.name().to_owned(),
                runs: figures.len(),
                path_deviation_m: median(&|f| Some(f.path_deviation_m)),
                heading_error_deg: median(&|f| Some(f.heading_error_deg)),
                mean_slip: [0, 1].map(|i| median(&|f| Some(f.mean_slip[i]))),
                peak_slip: [0, 1].map(|i| median(&|f| Some(f.peak_slip[i]))),
                near_optimum_share: median(&|f| f.near_optimum_share),
                time_to_speed_s: median(&|f| f.time_to_speed_s),
                stopping_distance_m: median(&|f| f.stopping_distance_m),
                limited_share: median(&|f| Some(f.limited_share)),
            });
        }
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin;

    #[test]
    fn the_commanded_path_of_a_curve_is_a_circle() {
        // 1 m/s at 0.6667 rad/s is a 1.5 m radius: after the ramp the path
        // keeps 1.5 m from the circle's centre at (0, r0) for some r0.
        let mut scenario = builtin("patch_turning").unwrap_or_else(|e| panic!("{e}"));
        scenario.script.truncate(1);
        scenario.script[0].ramp_s = 0.0;
        let path = commanded_path(&scenario, 4000, 0.001);
        // The circle through three points of the path after the start.
        let [a, b, c] = [path[1000], path[2000], path[3000]];
        let side = |p: [f64; 3], q: [f64; 3]| (p[0] - q[0]).hypot(p[1] - q[1]);
        let (ab, bc, ca) = (side(a, b), side(b, c), side(c, a));
        let area = ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs() / 2.0;
        let radius = ab * bc * ca / (4.0 * area);
        assert!((radius - 1.5).abs() < 0.01, "{radius}");
        // And it turns left.
        assert!(path[3000][1] > 0.0 && path[3000][2] > 0.0);
    }
}
