//! datcos-agent's command line as a user runs it: `eval --json`, `plot`,
//! and the run's flags and errors.

use std::process::Command;

fn agent() -> Command {
    Command::new(env!("CARGO_BIN_EXE_datcos-agent"))
}

#[test]
fn eval_json_has_the_contract_shape() {
    let out = agent()
        .args([
            "eval",
            "--scenario",
            "braking",
            "--seed",
            "1",
            "--surface",
            "carpet",
            "--json",
        ])
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(report["scenarios"], serde_json::json!(["braking"]));
    assert_eq!(report["seeds"], serde_json::json!([1]));
    for kind in [
        "slip",
        "braking_slip",
        "pushed",
        "wheel_lifted",
        "uneven_ground",
    ] {
        let figures = &report["kinds"][kind];
        for field in ["precision", "recall", "f1"] {
            assert!(figures[field].is_f64(), "{kind}.{field}: {figures}");
        }
        assert!(figures["baseline"]["f1"].is_f64(), "{kind} baseline");
    }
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
fn bad_flags_and_files_say_what_is_wrong() {
    let out = agent()
        .args(["eval", "--surface", "ice_rink"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown surface 'ice_rink'"));

    let dir = std::env::temp_dir().join(format!("datcos-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "name = \"bad\"\nduration_s = 2.0\n[[script]]\nat_s = 1.0\n",
    )
    .expect("write");
    let out = agent()
        .args(["eval", "--scenario"])
        .arg(&file)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("script[0]") && stderr.contains("bad.toml"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn plot_writes_both_pictures() {
    let dir = std::env::temp_dir().join(format!("datcos-plot-cli-{}", std::process::id()));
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
    std::fs::remove_dir_all(&dir).expect("clean up");
}
