//! The server's ingest ceiling beside the raw `mcap` writer, and the delay
//! from an event's publication to a WebSocket client, in one run.
//!
//! 1. Raw: the `mcap` crate writes N wheel-state messages (zstd chunks) to a
//!    file as fast as it can.
//! 2. Pipeline: the same messages handed straight to a server's ingest
//!    queue (decode, health, live fan-out, recorder), without Zenoh.
//! 3. Server: publishers on their own Zenoh sessions offer wheel states at
//!    rising rates for a few seconds each; the figure is the highest rate
//!    the server received and recorded with nothing dropped.
//! 4. Latency: with five simulated robots playing, events stamped at
//!    publication are timed to their arrival on `/api/v1/live`.
//!
//! `cargo bench -p datcos-server --bench ingest [-- pipeline|latency]`
//! (`pipeline`: the first two parts only; `latency`: the last only)

#![allow(clippy::unwrap_used, clippy::print_stdout)]

use datcos_testkit::free_port;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use datcos_core::observer::WheelState;
use datcos_core::telemetry::keys::MessageKind;
use datcos_core::telemetry::{SchemaVersion, WheelStateMsg};
use datcos_server::ingest::ZenohOptions;
use datcos_server::settings::Settings;
use datcos_server::{demo, serve};
use futures_util::StreamExt as _;
use tokio_util::sync::CancellationToken;

fn now_us() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_micros() as i64
}

fn state_payload(robot: &str, seq: u64) -> Vec<u8> {
    serde_json::to_vec(&WheelStateMsg {
        v: SchemaVersion,
        team: "bench".into(),
        robot: robot.into(),
        wheel: "left".into(),
        seq,
        t_unix_us: now_us(),
        current_a: 3.21,
        speed_mps: 1.234,
        ref_mps: 1.5,
        state: WheelState::Adherence,
        tcs_index: 0.05,
        slip_ratio: None,
        mu_est: Some(0.61),
        optimal_slip: None,
        contact_force_n: Some(45.6),
        accel_limit_mps2: None,
        mu_gradient: None,
    })
    .unwrap()
}

fn raw_writer_rate(n: u64) -> f64 {
    let tmp = datcos_testkit::temp_dir("raw");
    let path = tmp.path().join("raw");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let payload = state_payload("r1", 1);
    let start = Instant::now();
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_level(datcos_server::recorder::ZSTD_LEVEL)
        .compression_threads(0)
        .create(file)
        .unwrap();
    let schema = writer
        .add_schema("datcos.WheelState", "jsonschema", b"{}")
        .unwrap();
    let channel = writer
        .add_channel(
            schema,
            "datcos/@v1/bench/r1/wheel/left/state",
            "json",
            &BTreeMap::new(),
        )
        .unwrap();
    for i in 0..n {
        writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: i as u32,
                    log_time: i,
                    publish_time: i,
                },
                &payload,
            )
            .unwrap();
    }
    writer.finish().unwrap();
    let rate = n as f64 / start.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(path);
    rate
}

/// Feeds `n` wheel states to a started server's ingest queue as fast as it
/// takes them; the rate is until the last is in a finished file (the
/// recorder counts what it flushed, once a second, so the server is stopped
/// once ingest has taken everything and timed until its file is closed).
async fn pipeline_rate(dir: &std::path::Path, n: u64) -> (f64, u64) {
    let (started, shutdown, finished) = start_server(dir, free_port()).await;
    let key = "datcos/@v1/bench/p1/wheel/left/state";
    let messages: Vec<_> = (1..=n)
        .map(|seq| datcos_server::ingest::Incoming::Sample {
            key: key.to_owned(),
            kind: MessageKind::State,
            payload: state_payload("p1", seq),
        })
        .collect();
    let state = std::sync::Arc::clone(&started.state);
    let taken = || {
        state.counters.keys[&MessageKind::State]
            .messages
            .load(Ordering::Relaxed)
    };
    let start = Instant::now();
    for message in messages {
        assert!(
            started.ingest.send(message).await,
            "the ingest task took it"
        );
    }
    while taken() < n {
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    shutdown.cancel();
    while datcos_server::state::lock(&state.recorder_status)
        .current
        .is_some()
    {
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let rate = n as f64 / start.elapsed().as_secs_f64();
    finished.cancelled().await;
    let recorded = datcos_server::state::lock(&state.recorder_status).messages;
    let lost = state.counters.record_dropped.load(Ordering::Relaxed);
    assert_eq!(
        recorded + lost,
        n,
        "every message recorded or counted dropped"
    );
    (rate, lost)
}

async fn start_server(
    dir: &std::path::Path,
    zenoh_port: u16,
) -> (serve::Started, CancellationToken, CancellationToken) {
    let settings = Settings {
        http: "127.0.0.1:0".parse().unwrap(),
        zenoh: ZenohOptions {
            listen: vec![format!("tcp/127.0.0.1:{zenoh_port}")],
            connect: Vec::new(),
            base_config: None,
        },
        team: "bench".into(),
        record_dir: dir.join("recordings"),
        rotation: datcos_server::settings::Rotation::default(),
        token_file: dir.join("state/token"),
        state_dir: dir.join("state"),
        limits: datcos_server::alerts::Limits::default(),
        foxglove: datcos_server::settings::FoxgloveSetting::Off,
        foxglove_writes: false,
    };
    let (shutdown, finished) = (CancellationToken::new(), CancellationToken::new());
    let started = serve::start(&settings, shutdown.clone(), finished.clone())
        .await
        .unwrap();
    (started, shutdown, finished)
}

/// Offers `rate` states per second for `seconds` from `sessions`; returns
/// (sent, received, recorded, dropped) over the step.
async fn step(
    state: &datcos_server::state::AppState,
    sessions: &[zenoh::Session],
    rate: u64,
    seconds: f64,
) -> (u64, u64, u64, u64) {
    let received0 = state.counters.keys[&MessageKind::State]
        .messages
        .load(Ordering::Relaxed);
    let recorded0 = datcos_server::state::lock(&state.recorder_status).messages;
    let dropped0 = state.counters.ingest_dropped.load(Ordering::Relaxed)
        + state.counters.record_dropped.load(Ordering::Relaxed);
    let per_session = rate / sessions.len() as u64;
    let mut tasks = Vec::new();
    for (i, session) in sessions.iter().enumerate() {
        let session = session.clone();
        tasks.push(tokio::spawn(async move {
            let robot = format!("b{i}");
            let publisher = session
                .declare_publisher(format!("datcos/@v1/bench/{robot}/wheel/left/state"))
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .await
                .unwrap();
            let start = Instant::now();
            let mut sent = 0_u64;
            while start.elapsed().as_secs_f64() < seconds {
                // In bursts of a millisecond's worth, paced to the rate.
                let due = (start.elapsed().as_secs_f64() * per_session as f64) as u64;
                while sent < due {
                    sent += 1;
                    publisher.put(state_payload(&robot, sent)).await.unwrap();
                }
                tokio::time::sleep(Duration::from_millis(1)).await;
            }
            sent
        }));
    }
    let mut sent = 0;
    for t in tasks {
        sent += t.await.unwrap();
    }
    // Let the queues drain.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let received = state.counters.keys[&MessageKind::State]
        .messages
        .load(Ordering::Relaxed)
        - received0;
    let recorded = datcos_server::state::lock(&state.recorder_status).messages - recorded0;
    let dropped = state.counters.ingest_dropped.load(Ordering::Relaxed)
        + state.counters.record_dropped.load(Ordering::Relaxed)
        - dropped0;
    (sent, received, recorded, dropped)
}

async fn event_latency(dir: &std::path::Path) -> Vec<f64> {
    let zenoh_port = free_port();
    let (started, shutdown, finished) = start_server(dir, zenoh_port).await;
    let stop = CancellationToken::new();
    let mut robots = demo::spawn_robots(
        "bench",
        std::env::var("DATCOS_BENCH_ROBOTS").map_or(5, |n| n.parse().unwrap()),
        &format!("tcp/127.0.0.1:{zenoh_port}"),
        &dir.join("state"),
        &stop,
    );
    // Beside the browser's path, a Zenoh subscriber of the same events: the
    // agent's and Zenoh's share of the delay.
    let zenoh_delays = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let watcher = datcos_testkit::client(zenoh_port).await;
    let sink = std::sync::Arc::clone(&zenoh_delays);
    let _events = watcher
        .declare_subscriber("datcos/@v1/bench/*/event")
        .callback(move |sample| {
            let arrived = now_us();
            let message: serde_json::Value =
                serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
            if let Some(t) = message["t_unix_us"].as_i64() {
                sink.lock().unwrap().push((arrived - t) as f64 / 1000.0);
            }
        })
        .await
        .unwrap();
    let url = format!("ws://{}/api/v1/live?types=event", started.http);
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let mut delays_ms = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while delays_ms.len() < 200 && Instant::now() < deadline {
        let Ok(Some(Ok(frame))) = tokio::time::timeout(Duration::from_secs(5), ws.next()).await
        else {
            break;
        };
        let arrived = now_us();
        let message: serde_json::Value = serde_json::from_str(frame.to_text().unwrap()).unwrap();
        if let Some(t) = message["data"]["t_unix_us"].as_i64() {
            delays_ms.push((arrived - t) as f64 / 1000.0);
        }
    }
    stop.cancel();
    let mut zenoh_delays = std::mem::take(&mut *zenoh_delays.lock().unwrap());
    zenoh_delays.sort_by(f64::total_cmp);
    println!(
        "event to a Zenoh subscriber, same run: {} events, median {:.2} ms, p99 {:.2} ms",
        zenoh_delays.len(),
        percentile(&zenoh_delays, 0.5),
        percentile(&zenoh_delays, 0.99)
    );
    while robots.join_next().await.is_some() {}
    shutdown.cancel();
    finished.cancelled().await;
    delays_ms
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    sorted
        .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
async fn main() {
    let tmp = datcos_testkit::temp_dir("ingest-bench");
    let dir = tmp.path().join("ingest-bench");
    let raw = raw_writer_rate(400_000);
    println!("raw mcap writer: {raw:.0} messages/s (zstd, one channel)");
    let (pipeline, lost) = pipeline_rate(&dir.join("pipeline"), 400_000).await;
    println!(
        "server pipeline without Zenoh: {pipeline:.0} messages/s, {lost} dropped; raw writer / pipeline = {:.2}x",
        raw / pipeline
    );
    if std::env::args().any(|a| a == "latency") {
        report_latency(&dir).await;
        return;
    }
    if std::env::args().any(|a| a == "pipeline") {
        return;
    }

    let zenoh_port = free_port();
    let (started, shutdown, finished) = start_server(&dir.join("ingest"), zenoh_port).await;
    let mut sessions = Vec::new();
    for _ in 0..4 {
        sessions.push(datcos_testkit::peer(zenoh_port).await);
    }
    tokio::time::sleep(Duration::from_secs(1)).await;
    println!("| offered msg/s | sent | received | recorded | dropped |");
    println!("|---|---|---|---|---|");
    let mut ceiling = 0;
    for rate in [50_000, 100_000, 200_000, 300_000, 400_000, 600_000, 800_000] {
        let (sent, received, recorded, dropped) = step(&started.state, &sessions, rate, 3.0).await;
        println!("| {rate} | {sent} | {received} | {recorded} | {dropped} |");
        let achieved = sent as f64 / 3.0;
        if dropped == 0 && received == sent && recorded >= received {
            ceiling = ceiling.max(achieved as u64);
        }
    }
    println!(
        "zero-loss ceiling: {ceiling} messages/s; raw writer / ceiling = {:.1}x",
        raw / ceiling.max(1) as f64
    );
    for s in sessions {
        s.close().await.unwrap();
    }
    shutdown.cancel();
    finished.cancelled().await;

    report_latency(&dir).await;
}

async fn report_latency(dir: &std::path::Path) {
    let mut delays = event_latency(&dir.join("latency")).await;
    delays.sort_by(f64::total_cmp);
    println!(
        "event to WebSocket under the 5-robot demo: {} events, median {:.2} ms, p99 {:.2} ms",
        delays.len(),
        percentile(&delays, 0.5),
        percentile(&delays, 0.99)
    );
}
