//! The self-contained HTML report: one page, inline styles and SVG plots,
//! nothing fetched when it is opened.

use std::fmt::Write as _;

use super::figures::MatchFigures;
use super::read::Recording;
use super::svg::{self, Series};
use super::{MatchReview, ReviewSummary};

/// Text made safe for HTML (names come from the recordings).
pub fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn clock(t_unix_us: i64) -> String {
    humantime::format_rfc3339_millis(
        std::time::UNIX_EPOCH + std::time::Duration::from_micros(t_unix_us.max(0) as u64),
    )
    .to_string()
}

fn kind_name<T: serde::Serialize>(kind: &T) -> String {
    serde_json::to_value(kind)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

const STYLE: &str = "body{font:15px/1.4 system-ui,sans-serif;color:#111;margin:24px;max-width:1100px}\
table{border-collapse:collapse;margin:8px 0}th,td{border-bottom:1px solid #999;padding:3px 8px;text-align:left}\
th{background:#eee}h2{border-top:2px solid #111;padding-top:12px}.problem{color:#b00020;font-weight:600}\
.grid{display:flex;flex-wrap:wrap;gap:12px}figure{margin:0}figcaption{font-size:13px;color:#444}";

fn robots_table(out: &mut String, m: &MatchFigures) {
    out.push_str("<h3>Robots and wheels (the server's health figures)</h3><table><tr><th>robot</th><th>score</th><th>wheel</th><th>slip share</th><th>friction index mean / max</th><th>blocked s</th><th>lifted</th><th>peak A</th><th>odometry degraded m</th><th>events</th></tr>");
    for r in &m.robots {
        let events: u64 = r.events_by_kind.values().sum();
        for (i, (wheel, w)) in r.wheels.iter().enumerate() {
            let head = if i == 0 {
                format!(
                    "<td rowspan=\"{}\">{}</td><td rowspan=\"{}\">{:.0}</td>",
                    r.wheels.len(),
                    escape(&r.robot),
                    r.wheels.len(),
                    r.health_score
                )
            } else {
                String::new()
            };
            let tail = if i == 0 {
                format!(
                    "<td rowspan=\"{n}\">{:.2}</td><td rowspan=\"{n}\">{events}</td>",
                    r.odometry_degraded_m,
                    n = r.wheels.len()
                )
            } else {
                String::new()
            };
            let _ = write!(
                out,
                "<tr>{head}<td>{}</td><td>{:.1} %</td><td>{:.3} / {:.3}</td><td>{:.1}</td><td>{}</td><td>{:.1}</td>{tail}</tr>",
                escape(wheel),
                w.slip_share * 100.0,
                w.tcs_index_mean,
                w.tcs_index_max,
                w.blocked_s,
                w.lifted_count,
                w.peak_current_a
            );
        }
    }
    out.push_str("</table>");
}

fn quadrant(parts: &[Recording], robot: &str) -> String {
    let mut series = Vec::new();
    for wheel in ["left", "right"] {
        let mut states: Vec<_> = parts
            .iter()
            .flat_map(|r| r.states.iter())
            .filter(|s| s.robot == robot && s.wheel == wheel)
            .collect();
        states.sort_by_key(|s| s.t_unix_us);
        let points: Vec<(f64, f64)> = states
            .windows(2)
            .filter_map(|p| {
                let dt = (p[1].t_unix_us - p[0].t_unix_us) as f64 / 1e6;
                (dt > 0.0 && dt < 0.5).then(|| {
                    (
                        f64::from(p[1].speed_mps - p[0].speed_mps) / dt,
                        f64::from(p[1].current_a - p[0].current_a) / dt,
                    )
                })
            })
            .step_by((states.len() / 3000).max(1))
            .collect();
        series.push(Series {
            name: wheel.to_owned(),
            points,
        });
    }
    svg::scatter(
        &format!("{robot}: dI/dt versus dV/dt"),
        "dV/dt m/s²",
        "dI/dt A/s",
        &series,
    )
}

fn worst_moments(out: &mut String, m: &MatchFigures, parts: &[Recording]) {
    out.push_str("<h3>Worst moments</h3><div class=\"grid\">");
    for w in &m.worst {
        let snapshot = parts
            .iter()
            .flat_map(|r| r.snapshots.iter())
            .find(|s| s.robot == w.robot && s.event_seq == w.seq);
        let caption = format!(
            "{} {} ({}) seq {} at {}, severity {:.2}",
            escape(&w.robot),
            kind_name(&w.kind),
            escape(&w.wheel),
            w.seq,
            clock(w.t_unix_us),
            w.severity
        );
        let Some(s) = snapshot else {
            let _ = write!(out, "<p>{caption} (no snapshot recorded)</p>");
            continue;
        };
        let at = |i: usize| {
            (s.t0_unix_us - w.t_unix_us) as f64 / 1000.0 + i as f64 * f64::from(s.dt_us) / 1000.0
        };
        let series = [
            Series {
                name: "current A".into(),
                points: s
                    .current_a
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (at(i), f64::from(*v)))
                    .collect(),
            },
            Series {
                name: "speed m/s x10".into(),
                points: s
                    .speed_mps
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (at(i), f64::from(*v) * 10.0))
                    .collect(),
            },
            Series {
                name: "reference m/s x10".into(),
                points: s
                    .ref_mps
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (at(i), f64::from(*v) * 10.0))
                    .collect(),
            },
        ];
        let _ = write!(
            out,
            "<figure>{}<figcaption>{caption}</figcaption></figure>",
            svg::lines(
                &format!("{} {}", w.robot, kind_name(&w.kind)),
                "ms from the event",
                "A, m/s x10",
                &series
            )
        );
    }
    out.push_str("</div>");
}

fn what_if_and_pose(out: &mut String, review: &MatchReview) {
    if let Some(w) = &review.what_if {
        let _ = write!(
            out,
            "<h3>What if: proposed set (version {}) over {} snapshots</h3><table><tr><th>robot</th><th>kind</th><th>with the set in force</th><th>with the proposed set</th><th>added</th><th>removed</th></tr>",
            w.proposed_version, w.snapshots
        );
        for (robot, kinds) in &w.by_robot {
            for (kind, c) in kinds {
                let _ = write!(
                    out,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    escape(robot),
                    kind_name(kind),
                    c.recorded_set,
                    c.proposed_set,
                    c.added,
                    c.removed
                );
            }
        }
        out.push_str("</table>");
    }
    if !review.pose.is_empty() {
        out.push_str("<h3>External tracker against wheel odometry</h3><table><tr><th>robot</th><th>fixes</th><th>tracker slips</th><th>with an onboard event</th><th>onboard starts (in a tracker slip) by kind</th></tr>");
        for (robot, a) in &review.pose {
            let kinds: Vec<String> = a
                .onboard
                .iter()
                .map(|(k, (n, hit))| format!("{} {n} ({hit})", kind_name(k)))
                .collect();
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                escape(robot),
                a.fixes,
                a.tracker_slips,
                a.tracker_slips_with_event,
                kinds.join(", ")
            );
        }
        out.push_str("</table>");
    }
}

fn one_match(out: &mut String, review: &MatchReview, parts: &[Recording]) {
    let m = &review.figures;
    let _ = write!(
        out,
        "<h2>{}</h2><p>Team {} · {} to {} · files: {}</p>",
        escape(&m.name),
        escape(&m.team),
        clock(m.span_unix_us.0),
        clock(m.span_unix_us.1),
        escape(&m.files.join(", "))
    );
    for p in &m.problems {
        let _ = write!(out, "<p class=\"problem\">{}</p>", escape(p));
    }
    let counts: Vec<String> = m.messages.iter().map(|(k, v)| format!("{v} {k}")).collect();
    let _ = write!(out, "<p>Messages: {}</p>", counts.join(", "));
    robots_table(out, m);

    // The bin width is said once, in the heading; the plot counts per bin.
    let (bin, unit, axis) = if m.event_bin_s >= 60 {
        (
            f64::from(m.event_bin_s) / 60.0,
            "min",
            "minutes into the recording",
        )
    } else {
        (f64::from(m.event_bin_s), "s", "seconds into the recording")
    };
    let _ = write!(out, "<h3>Event starts per {bin} {unit}, by kind</h3>");
    let series: Vec<Series> = m
        .events_per_bin
        .iter()
        .map(|(kind, bins)| Series {
            name: kind_name(kind),
            points: bins
                .iter()
                .enumerate()
                .map(|(i, n)| (i as f64, *n as f64))
                .collect(),
        })
        .collect();
    out.push_str(&svg::stacked_bars(axis, "event starts", bin, &series));

    worst_moments(out, m, parts);
    out.push_str("<h3>dI/dt versus dV/dt</h3><div class=\"grid\">");
    for r in &m.robots {
        out.push_str(&quadrant(parts, &r.robot));
    }
    out.push_str("</div><h3>Thresholds in force and changed</h3><table><tr><th>when</th><th>scope</th><th>version</th></tr>");
    for c in &m.thresholds {
        let _ = write!(
            out,
            "<tr><td>{}</td><td>{}</td><td>{}</td></tr>",
            clock(c.t_unix_us),
            escape(&c.scope),
            c.version
        );
    }
    out.push_str("</table>");

    what_if_and_pose(out, review);
}

/// The whole report.
pub fn report(summary: &ReviewSummary, matches: &[Vec<Recording>]) -> String {
    let mut out = format!(
        "<!doctype html><html lang=\"en\"><meta charset=\"utf-8\"><title>datcos review</title><style>{STYLE}</style><h1>datcos review</h1>"
    );
    if summary.matches.len() > 1 {
        out.push_str("<h2>Matches compared</h2><table><tr><th>match</th><th>minutes</th><th>robots</th><th>mean health score</th><th>event starts per minute</th><th>worst robot</th></tr>");
        for c in &summary.comparison {
            let _ = write!(
                out,
                "<tr><td>{}</td><td>{:.1}</td><td>{}</td><td>{:.1}</td><td>{:.1}</td><td>{}</td></tr>",
                escape(&c.name),
                c.minutes,
                c.robots,
                c.mean_health_score,
                c.events_per_minute,
                escape(&c.worst_robot)
            );
        }
        out.push_str("</table>");
    }
    for (review, parts) in summary.matches.iter().zip(matches) {
        one_match(&mut out, review, parts);
    }
    out.push_str("</html>\n");
    out
}
