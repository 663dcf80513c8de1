//! `deploy/grafana/datcos-server.json` against a running demo: every
//! expression names metrics, and labels of them, that the server's
//! `/metrics` exports, and the file keeps the rules of the classic
//! dashboard model at the `schemaVersion` it declares.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use serde_json::Value;

use super::process::spawn_server;

const DASHBOARD: &str = include_str!("../../../deploy/grafana/datcos-server.json");

/// Metric name -> the label names its samples carry, from a scrape.
fn exported(scrape: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut metrics: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in scrape.lines() {
        if let Some(rest) = line.strip_prefix("# TYPE ") {
            let name = rest.split(' ').next().unwrap_or_default();
            metrics.entry(name.to_owned()).or_default();
        } else if !line.starts_with('#') && !line.is_empty() {
            let name_end = line.find(['{', ' ']).unwrap_or(line.len());
            let (name, rest) = line.split_at(name_end);
            let labels = rest
                .strip_prefix('{')
                .and_then(|r| r.split_once('}'))
                .map(|(inside, _)| inside)
                .unwrap_or_default();
            let entry = metrics.entry(name.to_owned()).or_default();
            for pair in labels.split(',').filter(|p| !p.is_empty()) {
                entry.insert(pair.split('=').next().unwrap_or_default().to_owned());
            }
        }
    }
    metrics
}

/// Every query expression of the dashboard (panels and variables).
fn expressions(dashboard: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for panel in dashboard["panels"].as_array().unwrap() {
        for target in panel["targets"].as_array().unwrap() {
            out.push(target["expr"].as_str().unwrap().to_owned());
        }
    }
    for variable in dashboard["templating"]["list"].as_array().unwrap() {
        if let Some(query) = variable["query"]["query"].as_str() {
            out.push(query.to_owned());
        }
    }
    out
}

/// The `datcos_*` metric names an expression reads.
fn metric_names(expr: &str) -> Vec<&str> {
    expr.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .filter(|word| word.starts_with("datcos_"))
        .collect()
}

/// Label names an expression groups by, selects on or prints.
fn label_names(expr: &str) -> Vec<String> {
    let mut labels = Vec::new();
    for (open, close) in [("by (", ")"), ("{", "}")] {
        for part in expr.split(open).skip(1) {
            let inside = part.split(close).next().unwrap_or_default();
            for item in inside.split(',') {
                let name = item
                    .split(['=', '!', '~'])
                    .next()
                    .unwrap_or_default()
                    .trim();
                if !name.is_empty() && name != "job" {
                    labels.push(name.to_owned());
                }
            }
        }
    }
    labels
}

/// The rules of the classic model at schemaVersion 36 and later: panels on
/// a 24-column grid without overlaps, unique ids and refIds, datasources as
/// `{type, uid}` objects (strings were the model before 36).
fn check_model(dashboard: &Value) {
    let version = dashboard["schemaVersion"].as_u64().unwrap();
    assert!((36..=41).contains(&version), "schemaVersion {version}");
    for field in ["uid", "title"] {
        assert!(
            dashboard[field].as_str().is_some_and(|s| !s.is_empty()),
            "{field}"
        );
    }
    assert!(dashboard["editable"].is_boolean() && dashboard["graphTooltip"].is_u64());
    assert!(dashboard["time"]["from"].is_string() && dashboard["time"]["to"].is_string());
    let variables: BTreeSet<&str> = dashboard["templating"]["list"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v["name"].as_str().unwrap())
        .collect();
    let mut ids = BTreeSet::new();
    let mut cells = BTreeSet::new();
    for panel in dashboard["panels"].as_array().unwrap() {
        let title = panel["title"].as_str().unwrap();
        assert!(
            ids.insert(panel["id"].as_u64().unwrap()),
            "{title}: id repeated"
        );
        assert!(
            ["stat", "timeseries", "bargauge", "gauge", "table"]
                .contains(&panel["type"].as_str().unwrap()),
            "{title}: type"
        );
        let grid = &panel["gridPos"];
        let [x, y, w, h] = ["x", "y", "w", "h"].map(|k| grid[k].as_u64().unwrap());
        assert!(w > 0 && h > 0 && x + w <= 24, "{title}: gridPos {grid}");
        for cx in x..x + w {
            for cy in y..y + h {
                assert!(cells.insert((cx, cy)), "{title} overlaps another panel");
            }
        }
        let mut ref_ids = BTreeSet::new();
        for source in std::iter::once(&panel["datasource"]).chain(
            panel["targets"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| &t["datasource"]),
        ) {
            assert_eq!(source["type"], "prometheus", "{title}");
            let uid = source["uid"].as_str().unwrap();
            let variable = uid.trim_start_matches("${").trim_end_matches('}');
            assert!(variables.contains(variable), "{title}: datasource {uid}");
        }
        for target in panel["targets"].as_array().unwrap() {
            assert!(
                ref_ids.insert(target["refId"].as_str().unwrap()),
                "{title}: refId"
            );
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_grafana_dashboard_reads_only_what_a_running_server_exports() {
    let dashboard: Value = serde_json::from_str(DASHBOARD).unwrap();
    check_model(&dashboard);

    let tmp = datcos_testkit::temp_dir("grafana");
    let (_server, base) = spawn_server(&["demo", "--robots", "2"], tmp.path());
    // Scrape once both robots are online and have sent state.
    let deadline = Instant::now() + Duration::from_secs(60);
    let scrape = loop {
        let text = reqwest::get(format!("{base}/metrics"))
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        if text.contains("datcos_robots_online 2") && text.contains("key=\"state\"") {
            break text;
        }
        assert!(Instant::now() < deadline, "robots never online: {text}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    let metrics = exported(&scrape);
    let exprs = expressions(&dashboard);
    assert!(exprs.len() >= 10, "{exprs:?}");
    let mut charted = BTreeSet::new();
    for expr in &exprs {
        let names = metric_names(expr);
        assert!(!names.is_empty(), "{expr} reads no datcos metric");
        for name in names {
            let labels = metrics
                .get(name)
                .unwrap_or_else(|| panic!("{expr}: {name} is not exported"));
            for label in label_names(expr) {
                assert!(
                    labels.contains(&label),
                    "{expr}: {name} has no label {label}"
                );
            }
            charted.insert(name);
        }
    }
    // And every metric the server exports has a chart.
    let unshown: Vec<&String> = metrics
        .keys()
        .filter(|m| !charted.contains(m.as_str()))
        .collect();
    assert!(unshown.is_empty(), "not charted: {unshown:?}");
}
