//! What one agent costs on the wire and on its computer, measured over the
//! match scenario in real time: two `datcos-agent` processes side by side,
//! one offering link compression and one not, each reaching a router
//! through its own byte-counting TCP proxy on loopback. Reports wire and
//! payload kbit/s per robot, the worst 60 s window of the wire up (the
//! first minute, with its session start and burst of early events,
//! included), the loop's jitter from the agent's own health messages, and
//! each agent's CPU share and peak memory from `/proc`.
//!
//! `cargo bench -p datcos-agent --bench wire -- [SECONDS]` (default 120, one match).

#![allow(clippy::unwrap_used, clippy::print_stdout)]

use datcos_testkit::free_port;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use datcos_core::telemetry::{HealthMsg, decode};
use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
use tokio::net::{TcpListener, TcpStream};

/// Forwards every connection on `listen` to `upstream`, counting the bytes
/// the agent sends (`up`) and receives (`down`) as they pass.
async fn proxy(listen: u16, upstream: u16, up: Arc<AtomicU64>, down: Arc<AtomicU64>) {
    let listener = TcpListener::bind(("127.0.0.1", listen)).await.unwrap();
    loop {
        let Ok((agent, _)) = listener.accept().await else {
            return;
        };
        let (up, down) = (Arc::clone(&up), Arc::clone(&down));
        tokio::spawn(async move {
            let Ok(router) = TcpStream::connect(("127.0.0.1", upstream)).await else {
                return;
            };
            let (agent_rx, agent_tx) = agent.into_split();
            let (router_rx, router_tx) = router.into_split();
            tokio::join!(
                pump(agent_rx, router_tx, up),
                pump(router_rx, agent_tx, down)
            );
        });
    }
}

/// Copies `from` to `to` until either closes, adding each read to `count`.
async fn pump(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    count: Arc<AtomicU64>,
) {
    let mut buffer = vec![0_u8; 64 * 1024];
    loop {
        match from.read(&mut buffer).await {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                count.fetch_add(n as u64, Ordering::Relaxed);
                if to.write_all(&buffer[..n]).await.is_err() {
                    break;
                }
            }
        }
    }
    let _ = to.shutdown().await;
}

/// The most bytes in any `window` consecutive one-second steps of the
/// running totals `totals` (one a second from 0), as kbit/s.
fn worst_window_kbit(totals: &[u64], window: usize) -> f64 {
    let worst = totals
        .windows(window + 1)
        .map(|w| w[window] - w[0])
        .max()
        .or_else(|| totals.last().copied())
        .unwrap_or(0);
    worst as f64 * 8.0 / 1000.0 / window as f64
}

/// CPU seconds (user + system) of a process, from `/proc/<pid>/stat`.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    // Fields after the command's closing parenthesis; utime and stime are 14 and 15.
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks: f64 = fields.get(11..13).map_or(0.0, |f| {
        f.iter().filter_map(|v| v.parse::<f64>().ok()).sum()
    });
    // Linux's USER_HZ is 100 on every architecture it supports.
    ticks / 100.0
}

/// Peak resident memory of a process, MiB, from `/proc/<pid>/status`.
fn peak_rss_mib(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

struct Agent {
    name: &'static str,
    child: Child,
    up: Arc<AtomicU64>,
    down: Arc<AtomicU64>,
}

fn spawn_agent(name: &'static str, port: u16, compression: bool, dir: &std::path::Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_datcos-agent"))
        .args(["--robot", name, "--team", "bench", "--source", "sim:match"])
        .args(["--connect", &format!("tcp/127.0.0.1:{port}")])
        .args(["--compression", if compression { "true" } else { "false" }])
        .arg("--state-dir")
        .arg(dir)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

fn median(values: &mut [f32]) -> f32 {
    values.sort_by(f32::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(0.0)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let seconds: u64 = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(120);
    let router_port = free_port();
    let router = datcos_testkit::router(router_port).await;
    // A coach listening to everything, so that everything is sent.
    let all = router
        .declare_subscriber("datcos/@v1/bench/**")
        .await
        .unwrap();
    let health = router
        .declare_subscriber("datcos/@v1/bench/*/health")
        .await
        .unwrap();
    let drain = tokio::spawn(async move { while all.recv_async().await.is_ok() {} });
    let tmp = datcos_testkit::temp_dir("wire-bench");
    let dir = tmp.path().join("wire-bench");
    let mut agents = Vec::new();
    for (name, compression) in [("compressed", true), ("plain", false)] {
        let (up, down) = (Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0)));
        let port = free_port();
        tokio::spawn(proxy(port, router_port, Arc::clone(&up), Arc::clone(&down)));
        agents.push(Agent {
            name,
            child: spawn_agent(name, port, compression, &dir),
            up,
            down,
        });
    }
    println!("measuring {seconds} s of the match scenario in real time ...");
    let start = Instant::now();
    let mut healths: Vec<HealthMsg> = Vec::new();
    // Each agent's bytes up, once a second from the start.
    let mut totals: Vec<Vec<u64>> = vec![vec![0]; agents.len()];
    let mut next_second = Duration::from_secs(1);
    while start.elapsed() < Duration::from_secs(seconds) {
        if start.elapsed() >= next_second {
            next_second += Duration::from_secs(1);
            for (agent, totals) in agents.iter().zip(&mut totals) {
                totals.push(agent.up.load(Ordering::Relaxed));
            }
        }
        if let Ok(Ok(sample)) =
            tokio::time::timeout(Duration::from_millis(200), health.recv_async()).await
            && let Ok(h) = decode::<HealthMsg>(&sample.payload().to_bytes())
        {
            healths.push(h);
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    println!(
        "| agent | wire up kbit/s | worst 60 s window up kbit/s | first 60 s up kbit/s | wire down kbit/s | payload kbit/s | loop Hz | jitter p50 / p99 µs (median of 1 s windows) | jitter max µs | CPU % of one core | peak RSS MiB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (agent, totals) in agents.iter_mut().zip(&totals) {
        let window = 60.min(totals.len().saturating_sub(1)).max(1);
        let worst = worst_window_kbit(totals, window);
        let first = worst_window_kbit(&totals[..totals.len().min(window + 1)], window);
        let pid = agent.child.id();
        let cpu = cpu_s(pid) / wall_s * 100.0;
        let rss = peak_rss_mib(pid);
        Command::new("kill")
            .args(["-TERM", &pid.to_string()])
            .status()
            .unwrap();
        agent.child.wait().unwrap();
        let mine: Vec<&HealthMsg> = healths
            .iter()
            .filter(|h| h.robot == agent.name)
            .skip(2)
            .collect();
        let last = mine.last().copied().cloned().unwrap_or_default();
        let mut p50: Vec<f32> = mine.iter().map(|h| h.loop_jitter_p50_us).collect();
        let mut p99: Vec<f32> = mine.iter().map(|h| h.loop_jitter_p99_us).collect();
        let mut hz: Vec<f32> = mine.iter().map(|h| h.loop_hz).collect();
        let max = mine
            .iter()
            .map(|h| h.loop_jitter_max_us)
            .fold(0.0_f32, f32::max);
        let kbit = |bytes: u64| bytes as f64 * 8.0 / 1000.0 / wall_s;
        println!(
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} / {:.0} | {:.0} | {:.1} | {:.1} |",
            agent.name,
            kbit(agent.up.load(Ordering::Relaxed)),
            worst,
            first,
            kbit(agent.down.load(Ordering::Relaxed)),
            kbit(last.bytes_sent),
            median(&mut hz),
            median(&mut p50),
            median(&mut p99),
            max,
            cpu,
            rss,
        );
    }
    drain.abort();
    router.close().await.unwrap();
}
