//! `review` over the recorded fixture `tests/data/review-match.mcap` (a
//! 2-robot demo, see `tests/data/make-review-fixture.sh`): figures checked
//! against an independent count of the same messages, what-if sets moving
//! counts the expected way, and each kind of bad input named.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use datcos_core::thresholds::Thresholds;
use datcos_server::review::{ReviewOptions, review};
use serde_json::Value;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/review-match.mcap")
}

fn run(inputs: Vec<PathBuf>, out: &Path, thresholds: Option<PathBuf>) -> Value {
    let outcome = review(&ReviewOptions {
        inputs,
        out_dir: out.to_owned(),
        thresholds,
        progress: false,
    })
    .unwrap();
    assert!(
        std::fs::read_to_string(&outcome.report)
            .unwrap()
            .contains("<svg")
    );
    serde_json::from_slice(&std::fs::read(outcome.summary_path).unwrap()).unwrap()
}

/// The fixture's messages by schema, read with the `mcap` crate alone.
fn messages_by_schema() -> BTreeMap<String, Vec<Value>> {
    let bytes = std::fs::read(fixture()).unwrap();
    let mut out: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message.channel.schema.as_ref().unwrap().name.clone();
        out.entry(schema)
            .or_default()
            .push(serde_json::from_slice(&message.data).unwrap());
    }
    out
}

#[test]
fn the_report_figures_equal_an_independent_count_of_the_same_messages() {
    let tmp = datcos_testkit::temp_dir("review-figures");
    let dir = tmp.path().to_owned();
    let summary = run(vec![fixture()], &dir, None);
    let m = &summary["matches"][0];
    let all = messages_by_schema();

    // Event starts by robot and kind, repeats counted once.
    let mut starts: BTreeMap<(String, String), u64> = BTreeMap::new();
    let mut seen = std::collections::BTreeSet::new();
    for e in &all["datcos.Event"] {
        let key = (
            e["robot"].as_str().unwrap().to_owned(),
            e["boot_unix_us"].as_i64(),
            e["seq"].as_u64().unwrap(),
        );
        if seen.insert(key) && e["phase"] == "start" {
            *starts
                .entry((
                    e["robot"].as_str().unwrap().to_owned(),
                    e["kind"].as_str().unwrap().to_owned(),
                ))
                .or_default() += 1;
        }
    }
    assert!(!starts.is_empty(), "the fixture has events");
    let robots = m["robots"].as_array().unwrap();
    assert_eq!(robots.len(), 2);
    for r in robots {
        let name = r["robot"].as_str().unwrap();
        for (kind, n) in r["events_by_kind"].as_object().unwrap() {
            assert_eq!(
                Some(&n.as_u64().unwrap()),
                starts.get(&(name.to_owned(), kind.clone())),
                "{name} {kind}"
            );
        }
        // Slip share per wheel: the share of its states in `slipping`.
        for (wheel, w) in r["wheels"].as_object().unwrap() {
            let states: Vec<_> = all["datcos.WheelState"]
                .iter()
                .filter(|s| s["robot"] == name && s["wheel"] == wheel.as_str())
                .collect();
            let slipping = states.iter().filter(|s| s["state"] == "slipping").count();
            let share = slipping as f64 / states.len() as f64;
            assert!(
                (w["slip_share"].as_f64().unwrap() - share).abs() < 1e-9,
                "{name} {wheel}"
            );
            let peak = states
                .iter()
                .map(|s| s["current_a"].as_f64().unwrap().abs())
                .fold(0.0, f64::max);
            assert!(
                (w["peak_current_a"].as_f64().unwrap() - peak).abs() < 1e-3,
                "{name} {wheel}"
            );
        }
    }
    let total: u64 = m["events_per_bin"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|b| b.as_array().unwrap().iter().map(|n| n.as_u64().unwrap()))
        .sum();
    assert_eq!(total, starts.values().sum::<u64>());
    assert_eq!(
        m["messages"]["state"].as_u64().unwrap() as usize,
        all["datcos.WheelState"].len()
    );
    // The thresholds change made half-way, from the audit channel.
    let changes = m["thresholds"].as_array().unwrap();
    assert!(changes.iter().any(|c| c["scope"] == "team"), "{changes:?}");
    assert!(
        changes
            .iter()
            .any(|c| c["scope"] == "attached" && c["version"] == 1)
    );
    // The worst moments have their snapshots.
    assert!(
        m["worst"]
            .as_array()
            .unwrap()
            .iter()
            .all(|w| w["has_snapshot"] == true)
    );
    // The tracker was recorded: its agreement is there.
    assert!(m["pose"]["r1"]["fixes"].as_u64().unwrap() > 100);
}

fn proposed(dir: &Path, name: &str, change: impl Fn(&mut Thresholds)) -> PathBuf {
    let mut set = Thresholds::default();
    change(&mut set);
    set.validate().unwrap();
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_vec(&set).unwrap()).unwrap();
    path
}

fn proposed_total(summary: &Value, field: &str) -> u64 {
    summary["matches"][0]["what_if"]["by_robot"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|kinds| {
            kinds
                .as_object()
                .unwrap()
                .values()
                .map(|c| c[field].as_u64().unwrap())
        })
        .sum()
}

#[test]
fn a_stricter_set_adds_events_and_a_looser_one_removes_them() {
    let tmp = datcos_testkit::temp_dir("review-whatif");
    let dir = tmp.path().to_owned();
    let strict = proposed(&dir, "strict.json", |t| {
        t.events.braking_decel_mps2 /= 2.0;
        t.events.reversal_min_delta_mps /= 2.0;
        t.events.slip_index_on /= 2.0;
        t.events.slip_index_off /= 2.0;
    });
    let loose = proposed(&dir, "loose.json", |t| {
        t.events.braking_decel_mps2 *= 4.0;
        t.events.reversal_min_delta_mps = 5.0;
    });
    let same = proposed(&dir, "same.json", |_| {});
    let strict = run(vec![fixture()], &dir.join("strict"), Some(strict));
    let loose = run(vec![fixture()], &dir.join("loose"), Some(loose));
    let same = run(vec![fixture()], &dir.join("same"), Some(same));
    let recorded = proposed_total(&same, "recorded_set");
    assert!(recorded > 0, "the snapshots hold events");
    // The defaults again (the recording's sets differ only in slip_index_on).
    assert_eq!(proposed_total(&same, "proposed_set"), recorded);
    assert!(
        proposed_total(&strict, "proposed_set") > recorded,
        "stricter finds more"
    );
    assert!(proposed_total(&strict, "added") > 0);
    assert!(
        proposed_total(&loose, "proposed_set") < recorded,
        "looser finds fewer"
    );
    assert!(proposed_total(&loose, "removed") > 0);
    // A bad set is named with its field.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"v":1}"#).unwrap();
    let err = review(&ReviewOptions {
        inputs: vec![fixture()],
        out_dir: dir.join("bad"),
        thresholds: Some(bad),
        progress: false,
    })
    .unwrap_err();
    assert!(err.to_string().contains("bad.json"), "{err}");
}

#[test]
fn bad_recordings_are_named_and_a_cut_one_is_reviewed_up_to_its_damage() {
    let tmp = datcos_testkit::temp_dir("review-bad");
    let dir = tmp.path().to_owned();
    let options = |input: PathBuf| ReviewOptions {
        inputs: vec![input],
        out_dir: dir.join("out"),
        thresholds: None,
        progress: false,
    };

    let text = dir.join("notes.mcap");
    std::fs::write(&text, "not a recording").unwrap();
    assert!(
        review(&options(text))
            .unwrap_err()
            .to_string()
            .contains("not an MCAP file")
    );

    let empty = dir.join("empty.mcap");
    mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&empty).unwrap(),
    ))
    .unwrap()
    .finish()
    .unwrap();
    assert!(
        review(&options(empty))
            .unwrap_err()
            .to_string()
            .contains("no datcos messages")
    );

    // Cut in half, as a crash would leave it: a partial report that says so.
    let bytes = std::fs::read(fixture()).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let summary = run(vec![cut], &dir.join("cut-out"), None);
    let m = &summary["matches"][0];
    let problems = m["problems"].to_string();
    assert!(problems.contains("recover"), "{problems}");
    let states = m["messages"]["state"].as_u64().unwrap();
    assert!(states > 100 && states < 3936, "{states} states kept");

    // A message of a schema version this build does not know is left out, counted.
    let future = dir.join("future.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&future).unwrap(),
        ))
        .unwrap();
        let schema = w.add_schema("datcos.Event", "jsonschema", b"{}").unwrap();
        let channel = w
            .add_channel(schema, "datcos/@v1/t/r1/event", "json", &BTreeMap::new())
            .unwrap();
        let all = messages_by_schema();
        let mut event = all["datcos.Event"][0].clone();
        for (i, v) in [1, 2].into_iter().enumerate() {
            event["v"] = v.into();
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i as u32,
                log_time: i as u64,
                publish_time: i as u64,
            };
            w.write_to_known_channel(&header, &serde_json::to_vec(&event).unwrap())
                .unwrap();
        }
        w.finish().unwrap();
    }
    let summary = run(vec![future], &dir.join("future-out"), None);
    let m = &summary["matches"][0];
    assert_eq!(m["messages"]["event"], 1);
    assert!(
        m["problems"].to_string().contains("unknown schema version"),
        "{}",
        m["problems"]
    );
}

/// A copy of the fixture's messages under another match label.
fn relabelled(dst: &Path, label: &str) {
    let bytes = std::fs::read(fixture()).unwrap();
    let mut w =
        mcap::Writer::new(std::io::BufWriter::new(std::fs::File::create(dst).unwrap())).unwrap();
    w.write_metadata(&mcap::records::Metadata {
        name: "datcos".into(),
        metadata: BTreeMap::from([
            ("team".into(), "datcos".into()),
            ("label".into(), label.into()),
        ]),
    })
    .unwrap();
    let mut channels = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let channel = channels.entry(message.channel.id).or_insert_with(|| {
            let schema = message.channel.schema.as_ref().unwrap();
            let id = w
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .unwrap();
            w.add_channel(id, &message.channel.topic, "json", &BTreeMap::new())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: *channel,
            sequence: message.sequence,
            log_time: message.log_time,
            publish_time: message.publish_time,
        };
        w.write_to_known_channel(&header, &message.data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn several_matches_are_compared() {
    let tmp = datcos_testkit::temp_dir("review-compare");
    let dir = tmp.path().to_owned();
    let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
    relabelled(&a, "vs-a");
    relabelled(&b, "vs-b");
    let summary = run(vec![a, b], &dir.join("out"), None);
    let names: Vec<_> = summary["comparison"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap().to_owned())
        .collect();
    assert_eq!(names, ["vs-a", "vs-b"]);
    let scores: Vec<_> = summary["comparison"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["mean_health_score"].as_f64().unwrap())
        .collect();
    assert_eq!(scores[0], scores[1], "the same messages score the same");
    assert!(scores[0] > 0.0);
    let report = std::fs::read_to_string(dir.join("out/report.html")).unwrap();
    assert!(report.contains("Matches compared"));
}

#[test]
fn a_match_over_several_files_counts_each_event_once() {
    // The same match in two files, as after a server restart when the
    // agents' kept events are recorded again in the new file.
    let tmp = datcos_testkit::temp_dir("review-repeats");
    let dir = tmp.path().to_owned();
    let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
    relabelled(&a, "one");
    relabelled(&b, "one");
    let once = run(vec![a.clone()], &dir.join("once"), None);
    let twice = run(vec![a, b], &dir.join("twice"), None);
    assert_eq!(twice["matches"].as_array().unwrap().len(), 1, "{twice}");
    let per_bin = |summary: &Value| summary["matches"][0]["events_per_bin"].clone();
    assert!(
        per_bin(&once).as_object().is_some_and(|k| !k.is_empty()),
        "{once}"
    );
    assert_eq!(per_bin(&twice), per_bin(&once));
}

#[test]
fn every_topic_of_the_foxglove_layouts_is_in_a_recording_of_the_demo() {
    // The live layout's topics are the live endpoint's channels, which are
    // the recording's (web/tests/foxglove.test.mjs compares them).
    for file in ["datcos-layout.json", "datcos-live-layout.json"] {
        check_layout(file);
    }
}

fn check_layout(file: &str) {
    let layout: Value = serde_json::from_slice(
        &std::fs::read(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../deploy/foxglove")
                .join(file),
        )
        .unwrap(),
    )
    .unwrap();
    // Message paths start with a quoted topic: "datcos/@v1/...".field
    let mut paths = Vec::new();
    for panel in layout["configById"].as_object().unwrap().values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            paths.push(p["value"].as_str().unwrap().to_owned());
        }
        if let Some(topic) = panel["topicPath"].as_str() {
            paths.push(topic.to_owned());
        }
    }
    assert!(paths.len() >= 8, "{paths:?}");
    let bytes = std::fs::read(fixture()).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: std::collections::BTreeSet<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    let all = messages_by_schema();
    for path in paths {
        let topic = path
            .split('"')
            .nth(1)
            .unwrap_or_else(|| panic!("{path}: topic not quoted"));
        assert!(
            topics.contains(topic),
            "{topic} not in the recording: {topics:?}"
        );
        // The field after the topic exists in the messages.
        if let Some(field) = path.rsplit_once("\".").map(|(_, f)| f) {
            let schema = if topic.ends_with("/state") {
                "datcos.WheelState"
            } else {
                "datcos.Health"
            };
            assert!(all[schema][0].get(field).is_some(), "{field} of {schema}");
        }
    }
    // The layout's panels are all placed.
    let placed = layout["layout"].to_string();
    for id in layout["configById"].as_object().unwrap().keys() {
        assert!(placed.contains(id.as_str()), "{id} not in the layout tree");
    }
}

#[test]
fn the_review_command_reports_and_names_bad_input() {
    let tmp = datcos_testkit::temp_dir("review-cli");
    let dir = tmp.path().to_owned();
    let bin = env!("CARGO_BIN_EXE_datcos-server");
    let out = std::process::Command::new(bin)
        .args([
            "review",
            fixture().to_str().unwrap(),
            "--out",
            dir.join("out").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("2 robots") && stdout.contains("report.html"),
        "{stdout}"
    );
    let text = dir.join("notes.mcap");
    std::fs::write(&text, "hello").unwrap();
    for (args, wanted) in [
        (vec!["review", text.to_str().unwrap()], "not an MCAP file"),
        (vec!["review", "/nonexistent/x.mcap"], "x.mcap"),
        (vec!["review"], "FILES"),
        (
            vec![
                "review",
                fixture().to_str().unwrap(),
                "--thresholds",
                text.to_str().unwrap(),
            ],
            "notes.mcap",
        ),
    ] {
        let out = std::process::Command::new(bin)
            .args(&args)
            .current_dir(&dir)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?}");
        assert!(stderr.contains(wanted), "{args:?}: {stderr}");
    }
}
