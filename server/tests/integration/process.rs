//! The server as a process: killed with SIGKILL mid-recording, then
//! `recover`, which keeps all but at most the last second; and the threads
//! Zenoh runs in it.

use datcos_testkit::process::Running;
use datcos_testkit::{endpoint, free_port};
use std::collections::BTreeMap;
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime};

use datcos_core::telemetry::EventMsg;

/// The server with `args`, recording into `dir/recordings`; and the base
/// address of its API, which its first line names.
pub fn spawn_server(args: &[&str], dir: &std::path::Path) -> (Running, String) {
    spawn_server_with_env(args, &[], dir)
}

/// [`spawn_server`] with `env` added to its environment (and no
/// `ZENOH_RUNTIME` but one `env` gives).
fn spawn_server_with_env(
    args: &[&str],
    env: &[(&str, &str)],
    dir: &std::path::Path,
) -> (Running, String) {
    let mut server = Running::spawn(
        Command::new(env!("CARGO_BIN_EXE_datcos-server"))
            .env_remove("ZENOH_RUNTIME")
            .envs(env.iter().copied())
            .args(args)
            .args(["--http", "127.0.0.1:0"])
            .args(["--zenoh-listen", &endpoint(free_port())])
            .arg("--record-dir")
            .arg(dir.join("recordings"))
            .arg("--state-dir")
            .arg(dir.join("state"))
            .stderr(Stdio::null()),
    );
    let first = server.line();
    let base = first.rsplit(' ').next().unwrap().trim_end_matches('/');
    (server, base.to_owned())
}

/// The threads of process `pid` that Zenoh's runtimes started, by name.
fn zenoh_threads(pid: u32) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/task"))
        .expect("the process's threads")
        .filter_map(|task| std::fs::read_to_string(task.ok()?.path().join("comm")).ok())
        .map(|name| name.trim().to_owned())
        .filter(|name| {
            ["app-", "acc-", "tx-", "rx-", "net-"]
                .iter()
                .any(|runtime| name.starts_with(runtime))
        })
        .collect();
    names.sort();
    names
}

#[test]
fn the_server_runs_zenoh_on_one_thread_unless_zenoh_runtime_says_otherwise() {
    let tmp = datcos_testkit::temp_dir("threads");
    let (server, _) = spawn_server_with_env(&[], &[], &tmp.path().join("ours"));
    assert_eq!(zenoh_threads(server.id()), ["rx-0"]);
    // Zenoh's acceptor, started before any link, on two threads of its own.
    let told = [("ZENOH_RUNTIME", "(acc: (worker_threads: 2))")];
    let (server, _) = spawn_server_with_env(&[], &told, &tmp.path().join("told"));
    let threads = zenoh_threads(server.id());
    for acceptor in ["acc-0", "acc-1"] {
        assert!(threads.iter().any(|t| t == acceptor), "{threads:?}");
    }
}

/// Waits up to 20 s for `robot`'s last health to report traction `mode`.
async fn wait_for_traction_mode(base: &str, robot: &str, mode: &str) {
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        let r: serde_json::Value = reqwest::get(format!("{base}/api/v1/robots/{robot}"))
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        let running = &r["last_health"]["traction_mode"];
        if running == mode {
            return;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "{robot} runs {running}"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigkill_mid_recording_then_recover_keeps_all_but_the_last_second() {
    let tmp = datcos_testkit::temp_dir("kill");
    let dir = tmp.path().join("kill");
    let records = dir.join("recordings");
    let (mut server, base) = spawn_server(&["demo", "--robots", "2"], &dir);
    // Record until both robots have had events, and a little more.
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    loop {
        let team: serde_json::Value = match reqwest::get(format!("{base}/api/v1/team")).await {
            Ok(response) => response.json().await.unwrap_or_default(),
            Err(_) => serde_json::Value::Null,
        };
        let robots = team["robots"].as_array().cloned().unwrap_or_default();
        if robots.len() == 2
            && robots
                .iter()
                .all(|r| r["events_received"].as_u64() >= Some(2))
        {
            break;
        }
        assert!(std::time::Instant::now() < deadline, "no events: {team}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    // The last demo robot runs the optimal-slip loop; its health says so.
    wait_for_traction_mode(&base, "r2", "optimal_slip").await;
    wait_for_traction_mode(&base, "r1", "datcos").await;
    tokio::time::sleep(Duration::from_millis(2500)).await;
    let killed_at_ns = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    server.kill();

    let file = std::fs::read_dir(&records)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .unwrap();
    let out = dir.join("recovered.mcap");
    let report = Command::new(env!("CARGO_BIN_EXE_datcos-server"))
        .arg("recover")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&report.stdout);
    assert!(
        report.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&report.stderr)
    );
    assert!(text.contains("reading stopped at the damage"), "{text}");

    let bytes = std::fs::read(&out).unwrap();
    let mut last_ns = 0;
    let mut seqs: BTreeMap<String, Vec<u64>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        last_ns = last_ns.max(message.log_time);
        if message
            .channel
            .schema
            .as_ref()
            .is_some_and(|s| s.name == "datcos.Event")
        {
            let event: EventMsg = serde_json::from_slice(&message.data).unwrap();
            seqs.entry(event.robot).or_default().push(event.seq);
        }
    }
    let lost_ms = (killed_at_ns - last_ns) / 1_000_000;
    assert!(
        lost_ms <= 1500,
        "the recovered file ends {lost_ms} ms before the kill"
    );
    assert!(text.contains("recovered "), "{text}");
    // What was kept has no hole: each robot's events from 1 on, in order.
    assert!(!seqs.is_empty(), "the robots had events");
    for (robot, got) in &mut seqs {
        // A gap filled from the agent is recorded when it is filled.
        got.sort_unstable();
        let want: Vec<u64> = (1..=got.len() as u64).collect();
        assert_eq!(got, &want, "{robot}");
    }

    // Started again on the same directory, the server recovers the cut
    // file by itself, keeps the original aside and lists the recovered one.
    let (_again, base) = spawn_server(&[], &dir);
    let listed: serde_json::Value = reqwest::get(format!("{base}/api/v1/recordings"))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let stem = file.file_stem().unwrap().to_string_lossy().into_owned();
    let recovered = listed
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == format!("{stem}-recovered.mcap"))
        .unwrap_or_else(|| panic!("{listed}"));
    let kept = mcap::MessageStream::new(&bytes).unwrap().count() as u64;
    assert_eq!(recovered["messages"].as_u64(), Some(kept));
    assert!(!file.exists());
    assert!(file.with_extension("mcap.cut").exists());
}
