//! `datcos-server review FILE.mcap... [--out DIR] [--thresholds FILE.json]`:
//! the post-game report. Recordings are read (with a progress bar on
//! standard error), grouped into matches (same label, less than a minute
//! apart), and each match gets the server's health figures, event starts
//! over time, its worst moments with their snapshots, the dI/dt-dV/dt
//! plane, the thresholds in force and changed, a what-if comparison for a
//! proposed set, and the external tracker set against odometry. Out come
//! `report.html` (self-contained) and `summary.json`.

pub mod figures;
pub mod html;
pub mod pose;
pub mod read;
pub mod svg;
pub mod whatif;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datcos_core::thresholds::Thresholds;
use serde::Serialize;

use self::figures::MatchFigures;
use self::pose::PoseAgreement;
use self::read::{ReadError, Recording};
use self::whatif::WhatIf;

/// Files of one label this close together are one match, µs.
const SAME_MATCH_GAP_US: i64 = 60_000_000;

/// The review could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    /// A recording could not be read at all.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The proposed thresholds file.
    #[error("{path}: {reason}")]
    Thresholds {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the field.
        reason: String,
    },
    /// The report could not be written.
    #[error("{path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// No recording given.
    #[error("no recording to review")]
    Nothing,
}

/// What the review is asked.
#[derive(Debug, Clone)]
pub struct ReviewOptions {
    /// The recordings.
    pub inputs: Vec<PathBuf>,
    /// Where `report.html` and `summary.json` go.
    pub out_dir: PathBuf,
    /// A proposed thresholds file for the what-if comparison.
    pub thresholds: Option<PathBuf>,
    /// Draw a progress bar on standard error.
    pub progress: bool,
}

/// One match's review.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct MatchReview {
    /// Its figures.
    #[serde(flatten)]
    pub figures: MatchFigures,
    /// The what-if comparison, when a set was proposed.
    pub what_if: Option<WhatIf>,
    /// Tracker against odometry, per robot with tracker fixes.
    pub pose: BTreeMap<String, PoseAgreement>,
}

/// One line of the comparison between matches.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct MatchComparison {
    /// The match.
    pub name: String,
    /// Its length, minutes.
    pub minutes: f64,
    /// Robots heard.
    pub robots: usize,
    /// Mean of the robots' health scores.
    pub mean_health_score: f64,
    /// Event starts per minute, all robots and kinds.
    pub events_per_minute: f64,
    /// The robot with the lowest score.
    pub worst_robot: String,
}

/// `summary.json`.
#[derive(Debug, Clone, Serialize, schemars::JsonSchema)]
pub struct ReviewSummary {
    /// Format version.
    pub v: u8,
    /// Each match.
    pub matches: Vec<MatchReview>,
    /// The matches side by side.
    pub comparison: Vec<MatchComparison>,
}

/// Where the review wrote.
#[derive(Debug, Clone)]
pub struct ReviewOutcome {
    /// The HTML report.
    pub report: PathBuf,
    /// The JSON summary.
    pub summary_path: PathBuf,
    /// What it found.
    pub summary: ReviewSummary,
}

fn first_time(r: &Recording) -> i64 {
    r.span_unix_us().map_or(0, |(first, _)| first)
}

fn last_time(r: &Recording) -> i64 {
    r.span_unix_us().map_or(0, |(_, last)| last)
}

/// Groups recordings into matches: same label, in time order, gaps under a
/// minute. An event already in an earlier file of its match is dropped from
/// the later one: a restarted server records again what the agents kept.
pub fn group(mut recordings: Vec<Recording>) -> Vec<Vec<Recording>> {
    recordings.sort_by_key(first_time);
    let mut matches: Vec<Vec<Recording>> = Vec::new();
    for r in recordings {
        let label = r.metadata.get("label").cloned().unwrap_or_default();
        let joins = matches.last().and_then(|m| m.last()).is_some_and(|prev| {
            prev.metadata.get("label").cloned().unwrap_or_default() == label
                && first_time(&r) - last_time(prev) < SAME_MATCH_GAP_US
        });
        match matches.last_mut() {
            Some(m) if joins => m.push(r),
            _ => matches.push(vec![r]),
        }
    }
    for m in &mut matches {
        let mut seen = std::collections::BTreeSet::new();
        for r in m.iter_mut() {
            r.events
                .retain(|e| seen.insert((e.robot.clone(), e.boot_unix_us, e.seq)));
        }
    }
    matches
}

fn compare(m: &MatchFigures) -> MatchComparison {
    let minutes = (m.span_unix_us.1 - m.span_unix_us.0) as f64 / 60e6;
    let starts: u64 = m.events_per_bin.values().flatten().sum();
    MatchComparison {
        name: m.name.clone(),
        minutes,
        robots: m.robots.len(),
        mean_health_score: m.robots.iter().map(|r| r.health_score).sum::<f64>()
            / m.robots.len().max(1) as f64,
        events_per_minute: starts as f64 / minutes.max(1.0 / 60.0),
        worst_robot: m.robots.last().map(|r| r.robot.clone()).unwrap_or_default(),
    }
}

fn read_proposed(path: &Path) -> Result<Thresholds, ReviewError> {
    let fail = |reason: String| ReviewError::Thresholds {
        path: path.to_owned(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| fail(e.to_string()))?;
    Thresholds::from_json(&text).map_err(|e| fail(e.to_string()))
}

/// The review of `matches` (see [`group`]), with a what-if comparison for
/// `proposed`.
pub fn analyse(matches: &[Vec<Recording>], proposed: Option<&Thresholds>) -> ReviewSummary {
    // The demo's robot; a team's own robot file would go here.
    let wheel = datcos_sim::params::RobotParams::default().wheel_config();
    let reviews: Vec<MatchReview> = matches
        .iter()
        .map(|parts| MatchReview {
            figures: figures::match_figures(parts),
            what_if: proposed.map(|set| whatif::what_if(parts, &wheel, set)),
            pose: pose::pose_agreement(parts),
        })
        .collect();
    ReviewSummary {
        v: 1,
        comparison: reviews.iter().map(|r| compare(&r.figures)).collect(),
        matches: reviews,
    }
}

/// Reads, reviews and writes.
pub fn review(options: &ReviewOptions) -> Result<ReviewOutcome, ReviewError> {
    if options.inputs.is_empty() {
        return Err(ReviewError::Nothing);
    }
    let proposed = options
        .thresholds
        .as_deref()
        .map(read_proposed)
        .transpose()?;
    let bar = if options.progress {
        indicatif::ProgressBar::new(options.inputs.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} reading {msg} [{bar:30}] {pos}/{len} files, {prefix} messages",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut recordings = Vec::new();
    let mut messages = 0_u64;
    for path in &options.inputs {
        bar.set_message(
            path.file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        );
        let recording = read::read(path, &mut || {
            messages += 1;
            if messages.is_multiple_of(4096) {
                bar.set_prefix(messages.to_string());
                bar.tick();
            }
        })?;
        recordings.push(recording);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let matches = group(recordings);
    let summary = analyse(&matches, proposed.as_ref());
    let write_fail = |path: &Path, e: &dyn std::fmt::Display| ReviewError::Write {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(&options.out_dir).map_err(|e| write_fail(&options.out_dir, &e))?;
    let report = options.out_dir.join("report.html");
    std::fs::write(&report, html::report(&summary, &matches))
        .map_err(|e| write_fail(&report, &e))?;
    let summary_path = options.out_dir.join("summary.json");
    let json = serde_json::to_vec_pretty(&summary).map_err(|e| write_fail(&summary_path, &e))?;
    std::fs::write(&summary_path, json).map_err(|e| write_fail(&summary_path, &e))?;
    Ok(ReviewOutcome {
        report,
        summary_path,
        summary,
    })
}
