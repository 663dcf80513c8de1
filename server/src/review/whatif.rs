//! What-if thresholds: the core's pipeline (filter, observer, event
//! detectors) run again over every recorded snapshot, once with the set in
//! force when it was taken and once with the proposed set; the event starts
//! each finds are compared per robot and kind. Snapshots are the recording's
//! only 1 kHz signals; wheel state at 50 Hz is too coarse for the detectors.

use std::collections::BTreeMap;

use datcos_core::config::WheelConfig;
use datcos_core::events::{EventKind, Phase};
use datcos_core::pipeline::{WheelPipeline, WheelSample};
use datcos_core::telemetry::SnapshotMsg;
use datcos_core::thresholds::Thresholds;
use serde::Serialize;

use super::read::Recording;

/// Event starts found with each set, for one robot and kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, schemars::JsonSchema)]
pub struct Counts {
    /// With the set in force.
    pub recorded_set: u64,
    /// With the proposed set.
    pub proposed_set: u64,
    /// Found with the proposed set only (per snapshot).
    pub added: u64,
    /// Found with the set in force only (per snapshot).
    pub removed: u64,
}

/// The comparison over a match.
#[derive(Debug, Clone, PartialEq, Serialize, schemars::JsonSchema)]
pub struct WhatIf {
    /// The proposed set's version field.
    pub proposed_version: u32,
    /// Snapshots re-run.
    pub snapshots: usize,
    /// By robot, then kind.
    pub by_robot: BTreeMap<String, BTreeMap<EventKind, Counts>>,
}

/// Event starts by kind the pipeline finds in `snapshot` with `set`.
pub fn detect(
    wheel: &WheelConfig,
    set: &Thresholds,
    snapshot: &SnapshotMsg,
) -> BTreeMap<EventKind, u64> {
    let mut found = BTreeMap::new();
    let Ok(mut pipeline) = WheelPipeline::new(wheel, set) else {
        return found;
    };
    let dt_s = snapshot.dt_us as f32 / 1e6;
    let metres_per_tick = wheel.meters_per_tick();
    // The encoder counter the node would have read: travel integrated.
    let mut travel_m = 0.0_f64;
    let n = snapshot
        .current_a
        .len()
        .min(snapshot.speed_mps.len())
        .min(snapshot.ref_mps.len());
    for i in 0..n {
        travel_m += f64::from(snapshot.speed_mps[i]) * f64::from(dt_s);
        let sample = WheelSample {
            current_a: snapshot.current_a[i],
            encoder_ticks: (travel_m / f64::from(metres_per_tick)).round() as i32,
            ref_mps: snapshot.ref_mps[i],
            ground_speed_mps: None,
        };
        let out = pipeline.step(&sample, dt_s);
        for e in out.events.iter().filter(|e| e.phase == Phase::Start) {
            *found.entry(e.kind).or_default() += 1;
        }
    }
    found
}

/// The set in force at `t_ns` by the recording's attachments.
fn in_force(parts: &[Recording], t_ns: u64) -> Thresholds {
    parts
        .iter()
        .flat_map(|r| r.thresholds.iter())
        .filter(|(at, _)| *at <= t_ns)
        .max_by_key(|(at, _)| *at)
        .or_else(|| {
            parts
                .iter()
                .flat_map(|r| r.thresholds.iter())
                .min_by_key(|(at, _)| *at)
        })
        .map_or_else(Thresholds::default, |(_, set)| *set)
}

/// Compares `proposed` with the recorded sets over every snapshot of a match.
pub fn what_if(parts: &[Recording], wheel: &WheelConfig, proposed: &Thresholds) -> WhatIf {
    let mut by_robot: BTreeMap<String, BTreeMap<EventKind, Counts>> = BTreeMap::new();
    let mut snapshots = 0;
    for snapshot in parts.iter().flat_map(|r| r.snapshots.iter()) {
        snapshots += 1;
        let recorded = in_force(parts, (snapshot.t0_unix_us.max(0) as u64) * 1000);
        let before = detect(wheel, &recorded, snapshot);
        let after = detect(wheel, proposed, snapshot);
        let kinds = by_robot.entry(snapshot.robot.clone()).or_default();
        for kind in before.keys().chain(after.keys()) {
            kinds.entry(*kind).or_default();
        }
        for (kind, counts) in kinds.iter_mut() {
            let (b, a) = (
                before.get(kind).copied().unwrap_or(0),
                after.get(kind).copied().unwrap_or(0),
            );
            counts.recorded_set += b;
            counts.proposed_set += a;
            counts.added += a.saturating_sub(b);
            counts.removed += b.saturating_sub(a);
        }
    }
    WhatIf {
        proposed_version: proposed.version,
        snapshots,
        by_robot,
    }
}
