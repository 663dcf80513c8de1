//! datcos-agent's command line as a user runs it: `eval --json`, `plot`,
//! and the run's flags and errors.

use std::path::Path;
use std::process::Command;

use datcos_testkit::process::Running;
use datcos_testkit::{endpoint, free_port};

fn agent() -> Command {
    Command::new(env!("CARGO_BIN_EXE_datcos-agent"))
}

/// Runs an `eval --json` command line; its one JSON object.
fn eval_json(command: &mut Command) -> serde_json::Value {
    let out = command.output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

/// `eval --json` of built-in `scenarios` with seed 1 on carpet.
fn eval_on_carpet(scenarios: &[&str]) -> serde_json::Value {
    let mut command = agent();
    command.arg("eval");
    for scenario in scenarios {
        command.args(["--scenario", scenario]);
    }
    eval_json(command.args(["--seed", "1", "--surface", "carpet", "--json"]))
}

/// Runs a command line that must fail; what it said.
fn failure(command: &mut Command) -> String {
    let out = command.output().expect("runs");
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn eval_json_has_the_contract_shape() {
    let report = eval_on_carpet(&["braking"]);
    assert_eq!(report["scenarios"], serde_json::json!(["braking"]));
    assert_eq!(report["seeds"], serde_json::json!([1]));
    for (kind, figures) in report["kinds"].as_object().expect("kinds") {
        let exercised = figures["exercised"].as_bool().expect("exercised");
        // A kind that neither happened nor was called has no figures at all.
        for field in ["f1", "f1_min", "f1_max"] {
            assert_eq!(
                figures[field].is_f64(),
                exercised,
                "{kind}.{field}: {figures}"
            );
        }
    }
    assert!(
        report["kinds"]["braking_slip"]["exercised"]
            .as_bool()
            .expect("bool")
    );
    assert!(report["kinds"]["braking_slip"]["baseline"]["f1"].is_f64());
    assert!(report["kinds"]["pushed"]["baseline"]["f1"].is_null());
    assert!(report["false_alarms_per_min"].is_f64());
    let stop = &report["traction_control"]["stop_time_s"];
    assert!(
        stop["on"].as_f64().is_some_and(|s| s > 0.0 && s < 2.0),
        "{stop}"
    );
    assert!(
        stop["off"].as_f64().is_some_and(|s| s > 0.0 && s < 2.0),
        "{stop}"
    );
}

#[test]
fn eval_json_carries_the_traction_mode_table() {
    let report = eval_on_carpet(&["split_mu_start", "braking"]);
    let rows = report["traction_modes"].as_array().expect("traction_modes");
    // One row per mode of the one scenario built for them; braking has none.
    let modes: Vec<&str> = rows
        .iter()
        .map(|r| r["mode"].as_str().expect("mode"))
        .collect();
    assert_eq!(modes, ["off", "datcos", "optimal_slip", "both"]);
    for row in rows {
        assert_eq!(row["scenario"], "split_mu_start");
        assert_eq!(row["runs"], 1);
        for field in [
            "path_deviation_m",
            "heading_error_deg",
            "time_to_speed_s",
            "limited_share",
        ] {
            assert!(row[field].is_f64(), "{field}: {row}");
        }
        for field in ["mean_slip", "peak_slip"] {
            let pair = row[field].as_array().expect("per wheel");
            assert!(
                pair.len() == 2 && pair.iter().all(serde_json::Value::is_f64),
                "{row}"
            );
        }
        // The start has no stop to measure.
        assert!(row["stopping_distance_m"].is_null());
    }
    let limited = |i: usize| rows[i]["limited_share"].as_f64().expect("f64");
    assert_eq!(limited(0), 0.0, "off never limits");
    assert!(
        limited(2) > 0.0,
        "optimal_slip limits the wheel on the tape"
    );
}

#[test]
fn generated_scenarios_are_evaluated_and_written_out_to_replay() {
    let tmp = datcos_testkit::temp_dir("random-cli");
    let dir = tmp.path().join("random-cli");
    let report = eval_json(
        agent()
            .args([
                "eval", "--random", "4", "--split", "test", "--seed", "9", "--json", "--write",
            ])
            .arg(&dir),
    );
    assert_eq!(report["runs"], 4);
    let seeds = report["seeds"].as_array().expect("seeds");
    // The test split's seeds are odd: no run of it is a run of the train split.
    assert!(
        seeds.iter().all(|s| s.as_u64().expect("u64") % 2 == 1),
        "{seeds:?}"
    );
    assert!(report["optimal_slip"].is_array());
    let mut written: Vec<_> = std::fs::read_dir(&dir)
        .expect("written")
        .map(|e| e.expect("entry").path())
        .collect();
    written.sort();
    assert_eq!(written.len(), 4);
    // A written scenario replays on its own.
    let replay = agent()
        .args([
            "eval",
            "--json",
            "--surface",
            "carpet",
            "--seed",
            "1",
            "--scenario",
        ])
        .arg(&written[0])
        .output()
        .expect("runs");
    assert!(
        replay.status.success(),
        "{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    let replayed: serde_json::Value = serde_json::from_slice(&replay.stdout).expect("JSON");
    let name = written[0]
        .file_stem()
        .and_then(|n| n.to_str())
        .expect("name");
    assert_eq!(replayed["scenarios"], serde_json::json!([name]));

    let stderr = failure(agent().args(["eval", "--random", "4", "--split", "holdout"]));
    assert!(stderr.contains("unknown split 'holdout'"), "{stderr}");
    let stderr = failure(agent().args(["eval", "--random", "4"]));
    assert!(stderr.contains("--split"), "{stderr}");
}

#[test]
fn a_partial_thresholds_file_is_laid_over_each_scenario_and_a_bad_one_is_named() {
    let tmp = datcos_testkit::temp_dir("cli-thresholds");
    let dir = tmp.path().join("cli-thresholds");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let braking_f1 = |extra: &[&std::ffi::OsStr]| {
        let report = eval_json(
            agent()
                .args(["eval", "--scenario", "braking", "--seed", "1"])
                .args(["--surface", "carpet", "--json"])
                .args(extra),
        );
        report["kinds"]["braking_slip"]["f1"]
            .as_f64()
            .expect("exercised")
    };
    assert!(braking_f1(&[]) > 0.0);
    // Only two fields named: no slip is ever large enough, so no loss is
    // called, while every other field keeps its value.
    let deaf = dir.join("deaf.json");
    std::fs::write(
        &deaf,
        r#"{"robot": {"slip_ratio_min": 1.0, "slip_ratio_hard": 1.0}}"#,
    )
    .expect("write");
    let flag = std::ffi::OsStr::new("--thresholds");
    assert_eq!(braking_f1(&[flag, deaf.as_os_str()]), 0.0);

    let bad = dir.join("bad.json");
    std::fs::write(&bad, r#"{"robot": {"field_grip_mu": -1}}"#).expect("write");
    let stderr = failure(
        agent()
            .args(["eval", "--scenario", "braking", "--thresholds"])
            .arg(&bad),
    );
    assert!(
        stderr.contains("robot.field_grip_mu") && stderr.contains("bad.json"),
        "{stderr}"
    );
}

#[test]
fn bad_flags_and_files_say_what_is_wrong() {
    let stderr = failure(agent().args(["eval", "--surface", "ice_rink"]));
    assert!(stderr.contains("unknown surface 'ice_rink'"), "{stderr}");

    let tmp = datcos_testkit::temp_dir("cli-test");
    let dir = tmp.path().join("cli-test");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "name = \"bad\"\nduration_s = 2.0\n[[script]]\nat_s = 1.0\n",
    )
    .expect("write");
    let stderr = failure(agent().args(["eval", "--scenario"]).arg(&file));
    assert!(
        stderr.contains("script[0]") && stderr.contains("bad.toml"),
        "{stderr}"
    );
}

#[test]
fn plot_writes_both_pictures() {
    let tmp = datcos_testkit::temp_dir("plot-cli");
    let dir = tmp.path().join("plot-cli");
    let out = agent()
        .args(["plot", "--scenario", "reversal", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for name in ["reversal-signals.svg", "reversal-quadrant.svg"] {
        let svg = std::fs::read_to_string(dir.join(name)).expect("written");
        assert!(
            svg.starts_with("<svg") && svg.contains("reversal"),
            "{name}"
        );
    }
}

/// A run's flags with no router in reach, so nothing waits long for one,
/// keeping its thresholds in `state`.
fn robot_run(state: &Path, extra: &[&str]) -> Command {
    let mut cmd = agent();
    cmd.args(["--robot", "r1", "--boot-timeout-ms", "200"])
        .args(["--connect", &endpoint(free_port())])
        .arg("--state-dir")
        .arg(state)
        .args(extra)
        .env("RUST_LOG", "info");
    cmd
}

fn fixture(name: &str) -> String {
    format!("{}/../tests/data/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn bad_runs_say_what_is_wrong() {
    let failing = |cmd: &mut Command| {
        let out = cmd.output().unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let stderr = failing(agent().args(["--team", "t"]).env_remove("DATCOS_ROBOT"));
    assert!(stderr.contains("robot: required"), "{stderr}");
    let state = datcos_testkit::temp_dir("cli-state");
    let state = state.path();
    let stderr = failing(&mut robot_run(
        state,
        &["--source", "sim:/no/such/scenario.toml"],
    ));
    assert!(stderr.contains("/no/such/scenario.toml"), "{stderr}");
    let stderr = failing(&mut robot_run(state, &["--source", "can:datcos-none0"]));
    assert!(stderr.contains("CAN interface 'datcos-none0'"), "{stderr}");
    for source in ["vesc:datcos-none0", "odrive:datcos-none0"] {
        let stderr = failing(&mut robot_run(state, &["--source", source]));
        assert!(stderr.contains("CAN interface 'datcos-none0'"), "{stderr}");
    }
    let stderr = failing(&mut robot_run(
        state,
        &["--source", "vesc:can0", "--controller", "odrive"],
    ));
    assert!(
        stderr.contains("controller: 'odrive' against the source's 'vesc'"),
        "{stderr}"
    );
    let stderr = failing(&mut robot_run(state, &["--connect", "pigeon://loft"]));
    assert!(stderr.contains("connect: 'pigeon://loft'"), "{stderr}");
}

#[test]
fn a_candump_log_replays_to_its_end_and_damaged_lines_are_named() {
    let tmp = datcos_testkit::temp_dir("cli-candump");
    let dir = tmp.path().join("cli-candump");
    std::fs::create_dir_all(&dir).unwrap();
    let log = std::fs::read_to_string(fixture("braking.candump")).unwrap();
    let mut lines: Vec<&str> = log.lines().collect();
    lines.insert(3, "(1767225600.002000) vcan0 041#XYZ");
    let damaged = dir.join("damaged.candump");
    std::fs::write(&damaged, lines.join("\n")).unwrap();
    let source = format!("candump:{}", damaged.display());
    let out = robot_run(&dir, &["--source", &source, "--pace", "fastest"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("candump line 4:"), "{stderr}");
    assert!(stderr.contains("source ended"), "{stderr}");
    // The whole 2.5 s log went through, a tick per logged millisecond.
    let ticks: u64 = stderr
        .split("ticks=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert!((2490..=2501).contains(&ticks), "{ticks}");
    assert!(
        stderr.contains("events=8"),
        "the braking log's events: {stderr}"
    );
}

#[test]
fn a_controller_log_replays_through_the_main_computers_pipelines() {
    let state = datcos_testkit::temp_dir("cli-controllers");
    for controller in ["vesc", "odrive"] {
        let source = format!(
            "candump:{}",
            fixture(&format!("braking-{controller}.candump"))
        );
        let out = robot_run(
            state.path(),
            &[
                "--source",
                &source,
                "--controller",
                controller,
                "--status-rate-hz",
                "500",
                "--pace",
                "fastest",
            ],
        )
        .output()
        .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{stderr}");
        assert!(stderr.contains("source ended"), "{stderr}");
        assert!(!stderr.contains("counting such frames"), "{stderr}");
        let events: u64 = stderr
            .split("events=")
            .nth(1)
            .and_then(|rest| rest.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap();
        assert!(
            events >= 2,
            "{controller}: the stop's braking slip: {stderr}"
        );
    }
    // Read as DATCOS frames, the VESC log is all 29-bit: counted, not read.
    let source = format!("candump:{}", fixture("braking-vesc.candump"));
    let out = robot_run(state.path(), &["--source", &source, "--pace", "fastest"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("events=0"), "{stderr}");
}

#[test]
fn with_no_router_it_says_so_keeps_going_and_stops_cleanly_on_sigterm() {
    let state = datcos_testkit::temp_dir("cli-state");
    let robot = Running::spawn(
        robot_run(state.path(), &["--source", "sim:braking"]).stderr(std::process::Stdio::piped()),
    );
    std::thread::sleep(std::time::Duration::from_millis(3500));
    let out = robot.terminate();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("no router reachable at tcp/127.0.0.1:"),
        "{stderr}"
    );
    assert!(stderr.contains("retrying"), "{stderr}");
    assert!(stderr.contains("shutting down"), "{stderr}");
    // The loop ran all along: some 3 s of ticks.
    assert!(stderr.contains("stopped ticks="), "{stderr}");
    assert!(!stderr.contains("stopped ticks=0 "), "{stderr}");
}

#[test]
fn the_example_settings_file_is_valid_and_flags_override_it() {
    let example = format!(
        "{}/../deploy/agent.example.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let source = format!("candump:{}", fixture("braking.candump"));
    // The file names r1 and a sim source; the flags replay a log instead.
    let state = datcos_testkit::temp_dir("cli-state");
    let out = robot_run(
        state.path(),
        &[
            "--config", &example, "--source", &source, "--pace", "fastest",
        ],
    )
    .output()
    .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("robot datcos/r1 starts"), "{stderr}");
    assert!(stderr.contains("source ended"), "{stderr}");
}
