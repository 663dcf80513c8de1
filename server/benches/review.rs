//! The cost of `review` for one hour of a 5-robot match: the recorded
//! fixture (a 2-robot demo, 20 s) tiled over an hour and five robots, with
//! its times shifted, then reviewed with a what-if set by a child process
//! that reports its wall time and peak memory (`VmHWM`).
//!
//! `cargo bench -p datcos-server --bench review [-- MINUTES]` (default 60)

#![allow(clippy::unwrap_used, clippy::print_stdout)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use datcos_core::thresholds::Thresholds;
use serde_json::Value;

const ROBOTS: usize = 5;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/review-match.mcap")
}

/// Rewrites the fixture `minutes` long for `ROBOTS` robots.
fn synthesise(out: &Path, minutes: u64) -> u64 {
    let bytes = std::fs::read(fixture()).unwrap();
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let first = messages.iter().map(|m| m.log_time).min().unwrap();
    let span_ns = messages.iter().map(|m| m.log_time).max().unwrap() - first + 100_000_000;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .create(std::io::BufWriter::new(std::fs::File::create(out).unwrap()))
        .unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: "datcos".into(),
        metadata: BTreeMap::from([
            ("team".into(), "datcos".into()),
            ("label".into(), "hour".into()),
        ]),
    })
    .unwrap();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
    let repeats = (minutes * 60_000_000_000).div_ceil(span_ns);
    let mut written = 0_u64;
    for repeat in 0..repeats {
        let shift_ns = repeat * span_ns;
        for copy in 0..ROBOTS.div_ceil(2) {
            for m in &messages {
                let mut doc: Value = serde_json::from_slice(&m.data).unwrap();
                let Some(robot) = doc["robot"].as_str().map(str::to_owned) else {
                    continue;
                };
                let n: usize = robot.trim_start_matches('r').parse().unwrap_or(1);
                let index = copy * 2 + n;
                if index > ROBOTS {
                    continue;
                }
                let name = format!("r{index}");
                doc["robot"] = name.clone().into();
                for field in ["t_unix_us", "t0_unix_us"] {
                    if let Some(t) = doc[field].as_i64() {
                        doc[field] = (t + (shift_ns / 1000) as i64).into();
                    }
                }
                if doc["seq"].is_u64() && m.channel.topic.ends_with("/event") {
                    doc["seq"] = (doc["seq"].as_u64().unwrap() + repeat * 1000).into();
                }
                if doc["event_seq"].is_u64() {
                    doc["event_seq"] = (doc["event_seq"].as_u64().unwrap() + repeat * 1000).into();
                }
                let topic = m
                    .channel
                    .topic
                    .replace(&format!("/{robot}/"), &format!("/{name}/"));
                let schema = m.channel.schema.as_ref().unwrap();
                let schema_id = *schemas.entry(schema.name.clone()).or_insert_with(|| {
                    w.add_schema(&schema.name, &schema.encoding, &schema.data)
                        .unwrap()
                });
                let channel = *channels.entry(topic.clone()).or_insert_with(|| {
                    w.add_channel(schema_id, &topic, "json", &BTreeMap::new())
                        .unwrap()
                });
                let header = mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: written as u32,
                    log_time: m.log_time + shift_ns,
                    publish_time: m.publish_time + shift_ns,
                };
                w.write_to_known_channel(&header, &serde_json::to_vec(&doc).unwrap())
                    .unwrap();
                written += 1;
            }
        }
    }
    w.finish().unwrap();
    written
}

fn peak_rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0.0);
    kib / 1024.0
}

fn child(file: &Path, out: &Path, thresholds: &Path) {
    let start = Instant::now();
    let outcome = datcos_server::review::review(&datcos_server::review::ReviewOptions {
        inputs: vec![file.to_owned()],
        out_dir: out.to_owned(),
        thresholds: Some(thresholds.to_owned()),
        progress: false,
    })
    .unwrap();
    let m = &outcome.summary.matches[0];
    println!(
        "{:.2} {:.1} {} {}",
        start.elapsed().as_secs_f64(),
        peak_rss_mib(),
        m.figures.messages.values().sum::<usize>(),
        m.what_if.as_ref().map_or(0, |w| w.snapshots)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--child") {
        child(
            Path::new(&args[i + 1]),
            Path::new(&args[i + 2]),
            Path::new(&args[i + 3]),
        );
        return;
    }
    let minutes: u64 = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(60);
    let tmp = datcos_testkit::temp_dir("review-bench");
    let dir = tmp.path().join("review-bench");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("hour.mcap");
    let made = Instant::now();
    let written = synthesise(&file, minutes);
    let size_mib = std::fs::metadata(&file).unwrap().len() as f64 / 1_048_576.0;
    println!(
        "synthesised {minutes} min of {ROBOTS} robots: {written} messages, {size_mib:.0} MiB, in {:.1} s",
        made.elapsed().as_secs_f64()
    );
    let mut stricter = Thresholds::default();
    stricter.events.braking_decel_mps2 /= 2.0;
    let set = dir.join("stricter.json");
    std::fs::write(&set, serde_json::to_vec(&stricter).unwrap()).unwrap();
    let output = std::process::Command::new(&args[0])
        .args([
            "--child",
            file.to_str().unwrap(),
            dir.join("out").to_str().unwrap(),
            set.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let line = String::from_utf8_lossy(&output.stdout);
    let fields: Vec<&str> = line.split_whitespace().collect();
    assert!(
        output.status.success() && fields.len() == 4,
        "{line} {}",
        String::from_utf8_lossy(&output.stderr)
    );
    println!("| recording | messages | snapshots re-run | review wall time | peak memory |");
    println!("|---|---|---|---|---|");
    println!(
        "| {minutes} min, {ROBOTS} robots, {size_mib:.0} MiB | {} | {} | {} s | {} MiB |",
        fields[2], fields[3], fields[0], fields[1]
    );
}
