//! Agents to server to REST, and the recording read back.

use datcos_testkit::free_port;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use datcos_core::telemetry::EventMsg;
use datcos_core::thresholds::Thresholds;
use datcos_server::settings::Settings;
use datcos_server::{demo, ingest::ZenohOptions, serve};
use serde_json::{Value, json};
use tokio_util::sync::CancellationToken;

fn settings(dir: &std::path::Path, zenoh_port: u16) -> Settings {
    Settings {
        http: "127.0.0.1:0".parse().unwrap(),
        zenoh: ZenohOptions {
            listen: vec![format!("tcp/127.0.0.1:{zenoh_port}")],
            connect: Vec::new(),
            base_config: None,
        },
        team: "t".into(),
        record_dir: dir.join("recordings"),
        rotation: datcos_server::settings::Rotation::default(),
        token_file: dir.join("state/token"),
        state_dir: dir.join("state"),
        limits: datcos_server::alerts::Limits::default(),
        foxglove: datcos_server::settings::FoxgloveSetting::Off,
        foxglove_writes: false,
    }
}

/// A server under test, and how to stop it.
struct Running {
    started: serve::Started,
    shutdown: CancellationToken,
    finished: CancellationToken,
}

impl Running {
    /// Stops it and waits until it has wound down.
    async fn stop(self) {
        self.shutdown.cancel();
        self.finished.cancelled().await;
    }
}

async fn run_server(settings: &Settings) -> Running {
    let (shutdown, finished) = (CancellationToken::new(), CancellationToken::new());
    let started = serve::start(settings, shutdown.clone(), finished.clone())
        .await
        .unwrap();
    Running {
        started,
        shutdown,
        finished,
    }
}

/// A server joined, as a client, to the router on loopback `router_port`.
async fn run_joined_server(dir: &std::path::Path, router_port: u16) -> Running {
    let mut settings = settings(dir, free_port());
    settings.zenoh.listen.clear();
    settings.zenoh.connect = vec![format!("tcp/127.0.0.1:{router_port}")];
    run_server(&settings).await
}

async fn get(url: &str) -> (u16, Value) {
    let response = reqwest::get(url).await.unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

async fn send(method: reqwest::Method, url: &str, token: &str, body: String) -> (u16, Value) {
    let response = reqwest::Client::new()
        .request(method, url)
        .bearer_auth(token)
        .header("content-type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    (status, response.json().await.unwrap_or(Value::Null))
}

/// Waits until `check` holds of the team view, or panics after `within`.
async fn metrics_text(base: &str) -> String {
    reqwest::get(format!("{base}/metrics"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap()
}

async fn until(base: &str, within: Duration, check: impl Fn(&Value) -> bool) -> Value {
    until_at(&format!("{base}/api/v1/team"), within, check).await
}

/// Waits until `check` holds of what `url` answers, or panics after `within`.
async fn until_at(url: &str, within: Duration, check: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + within;
    loop {
        let (_, view) = get(url).await;
        if check(&view) {
            return view;
        }
        assert!(Instant::now() < deadline, "never came true: {view}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn agents_reach_the_team_view_thresholds_reach_the_agents_and_everything_is_recorded() {
    let tmp = datcos_testkit::temp_dir("server-it-loop");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let server = run_server(&settings(&dir, zenoh_port)).await;
    let started = &server.started;
    assert!(started.token_is_new);
    let base = format!("http://{}", started.http);
    let robots_stop = CancellationToken::new();
    let mut robots = demo::spawn_robots(
        "t",
        2,
        &format!("tcp/127.0.0.1:{zenoh_port}"),
        &dir.join("state"),
        &robots_stop,
    );

    // Both robots appear, online, with wheels and a score.
    let team = until(&base, Duration::from_secs(20), |t| {
        t["robots"].as_array().is_some_and(|r| {
            r.len() == 2
                && r.iter()
                    .all(|r| r["online"] == true && r["wheels"]["left"].is_object())
        })
    })
    .await;
    assert_eq!(team["team"], "t");
    for robot in team["robots"].as_array().unwrap() {
        let score = robot["health_score"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&score), "{robot}");
    }

    thresholds_reach_the_agents(&base, &started.token).await;
    let audit = std::fs::read_to_string(dir.join("state/audit.jsonl")).unwrap();
    let entry: Value = serde_json::from_str(audit.lines().next().unwrap()).unwrap();
    assert_eq!(entry["scope"], "team");
    assert_eq!(entry["thresholds"]["events"]["slip_index_on"], 0.35);
    let metrics = metrics_text(&base).await;
    assert!(
        metrics.contains("datcos_messages_received_total{robot=\"r1\",key=\"state\"}"),
        "{metrics}"
    );
    assert!(metrics.contains("datcos_robots_online 2"), "{metrics}");
    bad_input_is_refused(&base, &started.token).await;

    // A new match: a labelled file, and the team's match figures start again.
    let history_before = |t: &Value| {
        t["robots"].as_array().unwrap().iter().all(|r| {
            r["health_history"]
                .as_array()
                .is_some_and(|h| !h.is_empty())
        })
    };
    let before = until(&base, Duration::from_secs(20), history_before).await;
    assert!(before["match_started_unix_us"].is_null(), "{before}");
    let (status, created) = send(
        reqwest::Method::POST,
        &format!("{base}/api/v1/recordings"),
        &started.token,
        "{\"label\":\"vs-team-x\"}".into(),
    )
    .await;
    assert_eq!(status, 201, "{created}");
    assert!(
        created["name"]
            .as_str()
            .unwrap()
            .ends_with("-vs-team-x.mcap")
    );
    let (_, team) = get(&format!("{base}/api/v1/team")).await;
    let started_us = team["match_started_unix_us"]
        .as_i64()
        .expect("a match start");
    for robot in team["robots"].as_array().unwrap() {
        let history = robot["health_history"].as_array().unwrap();
        assert!(
            history
                .iter()
                .all(|p| p[0].as_i64().unwrap() >= started_us - 1_000_000),
            "the score's history starts with the match: {robot}"
        );
    }
    // The match goes on until both robots have had a few events.
    until(&base, Duration::from_secs(60), |t| {
        t["robots"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["events_received"].as_u64() >= Some(3))
    })
    .await;

    snapshots_are_served_by_event(&base).await;
    team_view_keeps_the_match_in_sparklines(&base).await;

    // Stop the robots, then the server; what the agents sent is all recorded.
    robots_stop.cancel();
    while robots.join_next().await.is_some() {}
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (_, team) = get(&format!("{base}/api/v1/team")).await;
    let mut highest = BTreeMap::new();
    for robot in team["robots"].as_array().unwrap() {
        let name = robot["robot"].as_str().unwrap().to_owned();
        assert_eq!(robot["missing_seqs"], 0, "{robot}");
        // One agent run each: the seqs received are 1 to their count.
        highest.insert(name, robot["events_received"].as_u64().unwrap());
    }
    tokio::time::timeout(Duration::from_secs(10), server.stop())
        .await
        .unwrap();
    recording_holds_every_event(&dir, &highest);
}

/// An event's snapshots, a wheel each, come from the server's kept ones.
async fn snapshots_are_served_by_event(base: &str) {
    let deadline = Instant::now() + Duration::from_secs(30);
    let served = loop {
        let (_, events) = get(&format!("{base}/api/v1/robots/r1/events?limit=5000")).await;
        let mut found = None;
        for event in events.as_array().unwrap() {
            let seq = event["seq"].as_u64().unwrap();
            let (status, body) = get(&format!("{base}/api/v1/robots/r1/snapshots/{seq}")).await;
            if status == 200 {
                found = Some((seq, body));
                break;
            }
            assert_eq!(
                (status, body["field"].as_str()),
                (404, Some("seq")),
                "{body}"
            );
        }
        if let Some(found) = found {
            break found;
        }
        assert!(
            Instant::now() < deadline,
            "no event of r1 has a snapshot: {events}"
        );
        tokio::time::sleep(Duration::from_millis(500)).await;
    };
    let (seq, snapshots) = served;
    for snapshot in snapshots.as_array().unwrap() {
        assert_eq!(snapshot["event_seq"].as_u64(), Some(seq));
        assert_eq!(snapshot["robot"], "r1");
        let samples = snapshot["current_a"].as_array().unwrap().len();
        assert!(samples > 10, "{snapshot}");
        assert_eq!(snapshot["speed_mps"].as_array().unwrap().len(), samples);
    }
    let (status, body) = get(&format!("{base}/api/v1/robots/r1/snapshots/99999999")).await;
    assert_eq!(
        (status, body["field"].as_str()),
        (404, Some("seq")),
        "{body}"
    );
    let (status, body) = get(&format!("{base}/api/v1/robots/r1/snapshots/first")).await;
    assert_eq!(
        (status, body["field"].as_str()),
        (400, Some("seq")),
        "{body}"
    );
}

/// The team view carries each robot's score over the match and its slip
/// over the last minute, for the cards' sparklines.
async fn team_view_keeps_the_match_in_sparklines(base: &str) {
    let team = until(base, Duration::from_secs(30), |t| {
        t["robots"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["health_history"].as_array().is_some_and(|h| h.len() >= 2))
    })
    .await;
    for robot in team["robots"].as_array().unwrap() {
        let history = robot["health_history"].as_array().unwrap();
        let times: Vec<i64> = history.iter().map(|p| p[0].as_i64().unwrap()).collect();
        assert!(times.windows(2).all(|w| w[1] > w[0]), "{robot}");
        assert!(
            history
                .iter()
                .all(|p| (0.0..=100.0).contains(&p[1].as_f64().unwrap()))
        );
        let bins = robot["slip_share_last_minute"].as_array().unwrap();
        assert_eq!(bins.len(), 60);
        let last = bins.last().unwrap().as_f64().unwrap();
        assert!((0.0..=1.0).contains(&last), "{robot}");
    }
}

/// A PUT of team thresholds reaches both live agents, which apply it.
async fn thresholds_reach_the_agents(base: &str, token: &str) {
    // Thresholds: a PUT reaches both live agents, which apply it.
    let mut set = Thresholds::default();
    set.events.slip_index_on = 0.35;
    let (status, answer) = send(
        reqwest::Method::PUT,
        &format!("{base}/api/v1/thresholds"),
        token,
        serde_json::to_string(&set).unwrap(),
    )
    .await;
    assert_eq!(status, 200, "{answer}");
    let version = answer["version"].as_u64().unwrap();
    for robot in ["r1", "r2"] {
        assert_eq!(answer["robots"][robot]["result"], "applied", "{answer}");
        assert_eq!(answer["robots"][robot]["version"], version);
    }
    let (_, back) = get(&format!("{base}/api/v1/thresholds")).await;
    assert_eq!(back["events"]["slip_index_on"], 0.35);
    assert_eq!(back["version"], version);
    // ... and the robots' next health carries the version.
    until(base, Duration::from_secs(5), |t| {
        t["robots"]
            .as_array()
            .unwrap()
            .iter()
            .all(|r| r["last_health"]["thresholds_version"].as_u64() == Some(version))
    })
    .await;
}

/// Bad input is refused with the field at fault.
async fn bad_input_is_refused(base: &str, token: &str) {
    let set = Thresholds::default();
    let put = |body: String, token: &str| {
        let (url, token) = (format!("{base}/api/v1/thresholds"), token.to_owned());
        async move { send(reqwest::Method::PUT, &url, &token, body).await }
    };
    let mut json = serde_json::to_value(Thresholds::default()).unwrap();
    json["events"]["slip_index_on"] = json!(-1.0);
    let (status, e) = put(json.to_string(), token).await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("events.slip_index_on")),
        "{e}"
    );
    json["events"]["slip_index_on"] = json!(0.3);
    json["events"]["turbo"] = json!(1);
    let (status, e) = put(json.to_string(), token).await;
    assert_eq!(
        (status, e["field"].as_str()),
        (400, Some("events.turbo")),
        "{e}"
    );
    let (status, _) = put("{\"version\": NaN}".into(), token).await;
    assert_eq!(status, 400);
    let (status, e) = put(serde_json::to_string(&set).unwrap(), "wrong").await;
    assert_eq!((status, e["field"].as_str()), (401, Some("authorization")));
    let (status, _) = put("x".repeat(200_000), token).await;
    assert_eq!(status, 413);
    let (status, e) = get(&format!("{base}/api/v1/recordings/..%2F..%2Fetc%2Fpasswd")).await;
    assert_eq!(status, 400, "{e}");
    let (status, _) = get(&format!("{base}/api/v1/robots/nobody")).await;
    assert_eq!(status, 404);
    // The live stream asked for without a WebSocket upgrade: a JSON error.
    let (status, e) = get(&format!("{base}/api/v1/live")).await;
    assert_eq!(status, 400);
    assert!(
        e["error"]
            .as_str()
            .unwrap()
            .starts_with("not a WebSocket request"),
        "{e}"
    );
    let (status, e) = get(&format!("{base}/api/v1/robots/r1/events?kind=skidding")).await;
    assert_eq!((status, e["field"].as_str()), (400, Some("kind")));
}

/// Both files read back with the `mcap` crate: valid schemas, and every
/// event the agents sent (by `seq`).
fn recording_holds_every_event(dir: &std::path::Path, highest: &BTreeMap<String, u64>) {
    let (_, recordings) = (
        0,
        datcos_server::recorder::list(
            &dir.join("recordings"),
            None,
            &datcos_server::recorder::SummaryCache::default(),
        ),
    );
    assert_eq!(recordings.len(), 2, "{recordings:?}");
    let mut seqs: BTreeMap<String, BTreeSet<u64>> = BTreeMap::new();
    for file in &recordings {
        let bytes = std::fs::read(dir.join("recordings").join(&file.name)).unwrap();
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            let schema = message.channel.schema.as_ref().unwrap();
            assert_eq!(schema.encoding, "jsonschema");
            if schema.name == "datcos.Event" {
                let event: EventMsg = serde_json::from_slice(&message.data).unwrap();
                seqs.entry(event.robot).or_default().insert(event.seq);
            }
        }
    }
    for (robot, top) in highest {
        assert!(*top > 0, "{robot} had events");
        let got = seqs.get(robot).cloned().unwrap_or_default();
        let want: BTreeSet<u64> = (1..=*top).collect();
        assert!(
            want.is_subset(&got),
            "{robot}: recorded {got:?}, sent 1..={top}"
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_live_stream_filters_downsamples_and_keeps_up() {
    use futures_util::{SinkExt as _, StreamExt as _};
    let tmp = datcos_testkit::temp_dir("server-it-live");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let server = run_server(&settings(&dir, zenoh_port)).await;
    let started = &server.started;
    let robots_stop = CancellationToken::new();
    let mut robots = demo::spawn_robots(
        "t",
        2,
        &format!("tcp/127.0.0.1:{zenoh_port}"),
        &dir.join("state"),
        &robots_stop,
    );
    let url = format!(
        "ws://{}/api/v1/live?types=state,health,presence&robots=r1&state_hz=5",
        started.http
    );
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    let (mut kinds, mut states) = (BTreeMap::<String, usize>::new(), 0);
    let deadline = Instant::now() + Duration::from_secs(4);
    while let Ok(Some(Ok(frame))) = tokio::time::timeout_at(deadline.into(), ws.next()).await {
        let message: Value = serde_json::from_str(frame.to_text().unwrap()).unwrap();
        assert_eq!(message["robot"], "r1", "{message}");
        let kind = message["type"].as_str().unwrap().to_owned();
        if kind == "state" {
            assert_eq!(message["data"]["v"], 1);
            states += 1;
        }
        *kinds.entry(kind).or_default() += 1;
    }
    assert!(
        kinds
            .keys()
            .all(|k| ["state", "health", "presence"].contains(&k.as_str())),
        "{kinds:?}"
    );
    assert!(kinds.contains_key("health"), "{kinds:?}");
    // 5 Hz asked per wheel, two wheels, some 3 s of robot: far below the 50 Hz sent.
    assert!((10..=45).contains(&states), "{states} states");

    // A new filter from the client, and a bad one refused with its field.
    ws.send(tokio_tungstenite::tungstenite::Message::text(
        "{\"types\":[\"gossip\"]}",
    ))
    .await
    .unwrap();
    ws.send(tokio_tungstenite::tungstenite::Message::text(
        "{\"types\":[\"event\"],\"robots\":[\"r2\"]}",
    ))
    .await
    .unwrap();
    let mut answers = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut event = None;
    while event.is_none() {
        let frame = tokio::time::timeout_at(deadline.into(), ws.next())
            .await
            .unwrap()
            .unwrap()
            .unwrap();
        let message: Value = serde_json::from_str(frame.to_text().unwrap()).unwrap();
        match message["type"].as_str() {
            Some("filter") => answers.push(message),
            Some("event") => event = Some(message),
            // Frames already on their way under the old filter.
            _ => {}
        }
    }
    assert_eq!(answers[0]["ok"], false);
    assert_eq!(answers[0]["field"], "types");
    assert_eq!(answers[1]["ok"], true);
    assert_eq!(event.unwrap()["robot"], "r2");

    let (status, _) = get(&format!("http://{}/api/v1/live?types=gossip", started.http)).await;
    assert_eq!(status, 400);
    robots_stop.cancel();
    while robots.join_next().await.is_some() {}
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn malformed_payloads_on_every_key_are_counted_and_ignored() {
    let tmp = datcos_testkit::temp_dir("server-it-malformed");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let server = run_server(&settings(&dir, zenoh_port)).await;
    let started = &server.started;
    let base = format!("http://{}", started.http);
    let rogue = datcos_testkit::peer(zenoh_port).await;
    tokio::time::sleep(Duration::from_millis(500)).await;
    for (key, payload) in [
        ("datcos/@v1/t/rx/wheel/left/state", "not json"),
        ("datcos/@v1/t/rx/event", "{\"v\":2}"),
        ("datcos/@v1/t/rx/snapshot", "{}"),
        ("datcos/@v1/t/rx/health", "[]"),
        ("datcos/@v1/t/rx/pose", "{\"v\":1,\"x_m\":\"far\"}"),
    ] {
        rogue.put(key, payload).await.unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(5);
    let metrics = loop {
        let text = reqwest::get(format!("{base}/metrics"))
            .await
            .unwrap()
            .text()
            .await
            .unwrap();
        if text.contains("datcos_decode_errors_total{key=\"state\"} 1")
            && text.contains("datcos_decode_errors_total{key=\"pose\"} 1")
            || Instant::now() > deadline
        {
            break text;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    for key in ["state", "event", "snapshot", "health", "pose"] {
        assert!(
            metrics.contains(&format!("datcos_decode_errors_total{{key=\"{key}\"}} 1")),
            "{key}: {metrics}"
        );
    }
    assert!(
        metrics.contains("datcos_recorded_messages_total 0"),
        "{metrics}"
    );
    // The server goes on serving.
    let (status, team) = get(&format!("{base}/api/v1/team")).await;
    assert_eq!(status, 200, "{team}");

    // The OpenAPI document lists every route the server has, and no other.
    let (status, doc) = get(&format!("{base}/api/v1/openapi.json")).await;
    assert_eq!((status, doc["openapi"].as_str()), (200, Some("3.1.0")));
    let listed = datcos_server::openapi::operation_list();
    assert_eq!(
        doc["paths"].as_object().unwrap().len(),
        listed.iter().map(|o| o.1).collect::<BTreeSet<_>>().len()
    );
    let client = reqwest::Client::new();
    for (method, path) in listed {
        if path == "/api/v1/live" {
            continue;
        }
        let url = format!(
            "{base}{}",
            path.replace("{robot}", "rx").replace("{name}", "none.mcap")
        );
        let method = reqwest::Method::from_bytes(method.to_uppercase().as_bytes()).unwrap();
        let response = client.request(method.clone(), &url).send().await.unwrap();
        let status = response.status().as_u16();
        let body = response.text().await.unwrap();
        // A route that is not there answers 404 or 405 with no JSON error.
        assert!(
            status != 405 && (status != 404 || body.contains("\"error\"")),
            "{method} {path}: {status} {body}"
        );
    }
    rogue.close().await.unwrap();
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_robot_offline_gets_its_thresholds_when_it_comes_back() {
    let tmp = datcos_testkit::temp_dir("server-it-offline");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let server = run_server(&settings(&dir, zenoh_port)).await;
    let started = &server.started;
    let base = format!("http://{}", started.http);
    let endpoint = format!("tcp/127.0.0.1:{zenoh_port}");
    let stop = CancellationToken::new();
    let mut robots = demo::spawn_robots("t", 1, &endpoint, &dir.join("state"), &stop);
    until(&base, Duration::from_secs(20), |t| t["online"] == 1).await;
    stop.cancel();
    while robots.join_next().await.is_some() {}
    let gone = Instant::now();
    until(&base, Duration::from_secs(3), |t| {
        t["online"] == 0 && t["offline"] == 1
    })
    .await;
    assert!(
        gone.elapsed() < Duration::from_secs(2),
        "offline within 2 s: {:?}",
        gone.elapsed()
    );

    // A set made while it is away waits for it.
    let mut set = Thresholds::default();
    set.events.slip_index_on = 0.4;
    let body = json!({ "thresholds": set }).to_string();
    let url = format!("{base}/api/v1/robots/r1/thresholds");
    let (status, answer) = send(reqwest::Method::PUT, &url, &started.token, body).await;
    assert_eq!(status, 200, "{answer}");
    assert_eq!(answer["robots"]["r1"]["result"], "pending", "{answer}");
    let version = answer["version"].as_u64().unwrap();

    // Back: it is online again and runs the set.
    let stop = CancellationToken::new();
    let mut robots = demo::spawn_robots("t", 1, &endpoint, &dir.join("state"), &stop);
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let (_, shown) = get(&url).await;
        if shown["status"]["result"] == "applied" {
            assert_eq!(shown["status"]["version"], version);
            assert_eq!(shown["thresholds"]["events"]["slip_index_on"], 0.4);
            assert_eq!(shown["is_override"], true);
            break;
        }
        assert!(Instant::now() < deadline, "never applied: {shown}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    until(&base, Duration::from_secs(5), |t| {
        t["robots"][0]["last_health"]["thresholds_version"].as_u64() == Some(version)
    })
    .await;
    stop.cancel();
    while robots.join_next().await.is_some() {}
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_robot_over_the_coachs_limits_raises_an_alert() {
    let tmp = datcos_testkit::temp_dir("server-it-alerts");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let mut settings = settings(&dir, zenoh_port);
    // A limit no robot in a match stays within.
    settings.limits.health_score = 100.0;
    let server = run_server(&settings).await;
    let started = &server.started;
    let base = format!("http://{}", started.http);
    let stop = CancellationToken::new();
    let mut robots = demo::spawn_robots(
        "t",
        1,
        &format!("tcp/127.0.0.1:{zenoh_port}"),
        &dir.join("state"),
        &stop,
    );
    let team = until(&base, Duration::from_secs(30), |t| {
        t["alerts"].as_array().is_some_and(|a| !a.is_empty())
    })
    .await;
    let alert = &team["alerts"][0];
    assert_eq!(
        (alert["robot"].as_str(), alert["kind"].as_str()),
        (Some("r1"), Some("health_score")),
        "{alert}"
    );
    assert_eq!(alert["active"], true);
    assert!(alert["value"].as_f64().unwrap() < 100.0);
    let (_, robot) = get(&format!("{base}/api/v1/robots/r1")).await;
    assert_eq!(robot["alerts"][0]["kind"], "health_score");
    stop.cancel();
    while robots.join_next().await.is_some() {}
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_seq_gap_is_filled_from_the_agents_kept_events() {
    let tmp = datcos_testkit::temp_dir("server-it-gap");
    let dir = tmp.path().to_owned();
    let zenoh_port = free_port();
    let server = run_server(&settings(&dir, zenoh_port)).await;
    let started = &server.started;
    let base = format!("http://{}", started.http);
    // A robot whose event 2 got lost on the way, then its last one, 4: no
    // later event tells of that one, its health does.
    let robot = datcos_testkit::peer(zenoh_port).await;
    let event = |seq: u64| {
        json!({"v": 1, "team": "t", "robot": "rz", "wheel": "left", "seq": seq, "t_unix_us": 1_000 * seq,
               "kind": "slip", "phase": "start", "level": "local", "action": "reduce_reference",
               "severity": 0.5, "boot_unix_us": 7})
    };
    let health = |t_s: i64, last_event_seq: u64| {
        json!({"v": 1, "team": "t", "robot": "rz", "t_unix_us": t_s * 1_000_000, "loop_hz": 1000.0,
               "loop_jitter_p99_us": 5.0, "events_by_kind": {}, "bytes_sent": 0, "dropped_samples": 0,
               "boot_unix_us": 7, "last_event_seq": last_event_seq})
        .to_string()
    };
    let history = robot
        .declare_queryable("datcos/@v1/t/rz/event/history")
        .await
        .unwrap();
    let (asked_tx, mut asked) = tokio::sync::mpsc::unbounded_channel();
    let answers = [json!([event(2), event(3)]), json!([event(4)])];
    tokio::spawn(async move {
        for kept in answers {
            let query = history.recv_async().await.unwrap();
            asked_tx.send(query.parameters().to_string()).unwrap();
            query
                .reply(query.key_expr().clone(), kept.to_string())
                .await
                .unwrap();
        }
    });
    tokio::time::sleep(Duration::from_millis(500)).await;
    for seq in [1, 3] {
        robot
            .put("datcos/@v1/t/rz/event", event(seq).to_string())
            .await
            .unwrap();
    }
    let next_ask = async |asked: &mut tokio::sync::mpsc::UnboundedReceiver<String>| {
        tokio::time::timeout(Duration::from_secs(5), asked.recv())
            .await
            .unwrap()
            .unwrap()
    };
    assert_eq!(next_ask(&mut asked).await, "since_seq=1");
    let rz = format!("{base}/api/v1/robots/rz");
    let view = until_at(&rz, Duration::from_secs(5), |v| v["events_received"] == 3).await;
    assert_eq!(view["missing_seqs"], 0);
    // Event 3 came again from the buffer: counted as a repeat, never as new.
    assert_eq!(view["events_repeated"], 1, "{view}");
    for t_s in [10, 11] {
        robot
            .put("datcos/@v1/t/rz/health", health(t_s, 4))
            .await
            .unwrap();
    }
    assert_eq!(next_ask(&mut asked).await, "since_seq=3");
    let view = until_at(&rz, Duration::from_secs(5), |v| v["events_received"] == 4).await;
    assert_eq!(view["missing_seqs"], 0, "{view}");
    let metrics = metrics_text(&base).await;
    assert!(
        metrics.contains("datcos_events_recovered_total 2"),
        "{metrics}"
    );
    robot.close().await.unwrap();
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_server_that_loses_its_zenoh_router_says_so_until_it_is_back() {
    let tmp = datcos_testkit::temp_dir("server-it-no-router");
    let router_port = free_port();
    let router = datcos_testkit::router(router_port).await;
    let server = run_joined_server(tmp.path(), router_port).await;
    let base = format!("http://{}", server.started.http);
    let router_alert = |team: &Value| {
        team["alerts"]
            .as_array()
            .and_then(|a| a.iter().find(|a| a["kind"] == "zenoh_router").cloned())
    };
    tokio::time::sleep(Duration::from_secs(2)).await;
    let (_, team) = get(&format!("{base}/api/v1/team")).await;
    assert_eq!(router_alert(&team), None, "{team}");
    router.close().await.unwrap();
    let team = until(&base, Duration::from_secs(10), |t| {
        router_alert(t).is_some()
    })
    .await;
    let alert = router_alert(&team).unwrap();
    assert_eq!(alert["robot"], "server");
    assert!(alert["value"].as_f64().unwrap() >= 3.0, "{alert}");
    assert!(
        alert["reason"]
            .as_str()
            .unwrap()
            .contains("no Zenoh router"),
        "{alert}"
    );
    // The router back on its port: the server joins it again and says so.
    let router = datcos_testkit::router(router_port).await;
    until(&base, Duration::from_secs(15), |t| {
        router_alert(t).is_none()
    })
    .await;
    server.stop().await;
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reviews_run_one_at_a_time_and_need_no_token() {
    let tmp = datcos_testkit::temp_dir("server-it-review-slot");
    let dir = tmp.path().to_owned();
    let settings = settings(&dir, free_port());
    std::fs::create_dir_all(&settings.record_dir).unwrap();
    std::fs::copy(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tests/data/review-match.mcap"),
        settings.record_dir.join("fixture.mcap"),
    )
    .unwrap();
    let server = run_server(&settings).await;
    let url = format!(
        "http://{}/api/v1/recordings/fixture.mcap/review",
        server.started.http
    );
    let post = || async { send(reqwest::Method::POST, &url, "", String::new()).await };
    let (status, summary) = post().await;
    assert_eq!(status, 200, "{summary}");
    assert!(
        summary["matches"].as_array().is_some_and(|m| !m.is_empty()),
        "{summary}"
    );
    // While one runs, another is turned away rather than queued.
    let held = server.started.state.review_slot.try_acquire().unwrap();
    let (status, e) = post().await;
    assert_eq!(status, 429, "{e}");
    assert!(
        e["error"].as_str().unwrap().contains("already running"),
        "{e}"
    );
    drop(held);
    assert_eq!(post().await.0, 200);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_restarted_server_asks_only_for_the_events_it_has_not_recorded() {
    let tmp = datcos_testkit::temp_dir("server-it-restart");
    let dir = tmp.path().to_owned();
    let settings = settings(&dir, free_port());
    let endpoint = settings.zenoh.listen[0].clone();
    let first = run_server(&settings).await;
    let base = format!("http://{}", first.started.http);
    let robots_stop = CancellationToken::new();
    let mut robots = demo::spawn_robots("t", 1, &endpoint, &dir.join("state"), &robots_stop);
    let received = |t: &Value| t["robots"][0]["events_received"].as_u64().unwrap_or(0);
    let before = received(&until(&base, Duration::from_secs(60), |t| received(t) >= 8).await);
    first.stop().await;

    let second = run_server(&settings).await;
    let base = format!("http://{}", second.started.http);
    // Known at once from the recordings, before it is heard again.
    let (_, team) = get(&format!("{base}/api/v1/team")).await;
    assert_eq!(team["robots"][0]["robot"], "r1", "{team}");
    until(&base, Duration::from_secs(60), |t| {
        t["robots"][0]["online"] == true && received(t) >= 4
    })
    .await;
    let metrics = metrics_text(&base).await;
    let recovered: u64 = metrics
        .lines()
        .find_map(|l| l.strip_prefix("datcos_events_recovered_total "))
        .and_then(|n| n.trim().parse().ok())
        .unwrap();
    assert!(
        recovered < before,
        "asked again for what was recorded: {recovered} recovered, {before} recorded before"
    );
    robots_stop.cancel();
    while robots.join_next().await.is_some() {}
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (_, team) = get(&format!("{base}/api/v1/team")).await;
    assert_eq!(team["robots"][0]["missing_seqs"], 0, "{team}");
    second.stop().await;

    // Every event is in the recordings once, none of them twice.
    let mut copies: BTreeMap<(Option<i64>, u64), u32> = BTreeMap::new();
    for entry in std::fs::read_dir(dir.join("recordings")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "mcap") {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        for message in mcap::MessageStream::new(&bytes).unwrap() {
            let message = message.unwrap();
            if message.channel.schema.as_ref().unwrap().name == "datcos.Event" {
                let event: EventMsg = serde_json::from_slice(&message.data).unwrap();
                *copies.entry((event.boot_unix_us, event.seq)).or_default() += 1;
            }
        }
    }
    let twice: Vec<_> = copies.iter().filter(|(_, n)| **n > 1).collect();
    assert!(twice.is_empty(), "recorded more than once: {twice:?}");
    let highest = copies.keys().map(|k| k.1).max().unwrap();
    assert_eq!(copies.len() as u64, highest, "every seq from 1 is recorded");
}

/// `datcos_messages_received_total` of `robot`'s states, or 0.
fn states_received(metrics: &str, robot: &str) -> u64 {
    let line = format!("datcos_messages_received_total{{robot=\"{robot}\",key=\"state\"}} ");
    metrics
        .lines()
        .find_map(|l| l.strip_prefix(&line))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or(0)
}

/// Puts `count` states of `robot`, alternating its two wheels.
async fn put_states(publisher: &zenoh::Session, robot: &str, count: u64) {
    use datcos_core::observer::WheelState;
    use datcos_core::telemetry::{SchemaVersion, WheelStateMsg};
    for seq in 0..count {
        let wheel = if seq % 2 == 0 { "left" } else { "right" };
        let message = WheelStateMsg {
            v: SchemaVersion,
            team: "t".into(),
            robot: robot.into(),
            wheel: wheel.into(),
            seq,
            t_unix_us: 1_700_000_000_000_000 + seq as i64,
            current_a: 3.0,
            speed_mps: 1.0,
            ref_mps: 1.0,
            state: WheelState::Adherence,
            tcs_index: 0.5,
            slip_ratio: None,
            mu_est: None,
            optimal_slip: None,
            contact_force_n: None,
            accel_limit_mps2: None,
            mu_gradient: None,
        };
        let key = format!("datcos/@v1/t/{robot}/wheel/{wheel}/state");
        publisher
            .put(key, serde_json::to_vec(&message).unwrap())
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}

/// Waits until the server has counted `expected` states of `robot`, then a
/// while longer to see that no more come: each sample arrives once.
async fn states_arrive_once(base: &str, robot: &str, expected: u64) -> String {
    let deadline = Instant::now() + Duration::from_secs(20);
    while states_received(&metrics_text(base).await, robot) < expected && Instant::now() < deadline
    {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let metrics = metrics_text(base).await;
    assert_eq!(states_received(&metrics, robot), expected, "{metrics}");
    metrics
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_joined_server_declares_each_key_it_hears_once_and_hears_each_sample_once() {
    let tmp = datcos_testkit::temp_dir("server-it-declared-keys");
    let router_port = free_port();
    let router = datcos_testkit::router(router_port).await;
    let server = run_joined_server(tmp.path(), router_port).await;
    let base = format!("http://{}", server.started.http);
    let publisher = datcos_testkit::client(router_port).await;
    tokio::time::sleep(Duration::from_secs(1)).await;

    // The first samples of each wheel are routed by name, the rest by the
    // key the server declared meanwhile: each one counted once.
    put_states(&publisher, "rk", 200).await;
    let metrics = states_arrive_once(&base, "rk", 200).await;
    assert!(
        metrics.contains("datcos_zenoh_declared_keys 2\n"),
        "{metrics}"
    );

    // The router restarted: the declared keys still route every sample once.
    router.close().await.unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    let router = datcos_testkit::router(router_port).await;
    let key = "datcos/@v1/t/rk/wheel/left/state";
    let matching = publisher.declare_publisher(key).await.unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    while !matching.matching_status().await.unwrap().matching() {
        assert!(
            Instant::now() < deadline,
            "the server never subscribed again"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    matching.undeclare().await.unwrap();
    put_states(&publisher, "rk", 100).await;
    let metrics = states_arrive_once(&base, "rk", 300).await;
    assert!(
        metrics.contains("datcos_zenoh_declared_keys 2\n"),
        "{metrics}"
    );
    publisher.close().await.unwrap();
    server.stop().await;
    router.close().await.unwrap();
}

/// What a live client read of an event burst: events in order, lost ones.
#[derive(Debug, Default, PartialEq)]
struct BurstRead {
    events: u64,
    dropped: u64,
    last_seq: Option<u64>,
}

/// Reads `ws` until `total` events are either read or reported lost; each
/// event's `seq` must be above the last one read.
async fn read_burst(
    ws: &mut tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
    seen: &mut BurstRead,
    total: u64,
) {
    use futures_util::StreamExt as _;
    while seen.events + seen.dropped < total {
        let frame = tokio::time::timeout(Duration::from_secs(10), ws.next())
            .await
            .expect("a frame")
            .unwrap()
            .unwrap();
        let message: Value = serde_json::from_str(frame.to_text().unwrap()).unwrap();
        match message["type"].as_str() {
            Some("event") => {
                let seq = message["data"]["seq"].as_u64().unwrap();
                assert!(
                    seen.last_seq.is_none_or(|last| seq > last),
                    "seq {seq} after {:?}",
                    seen.last_seq
                );
                seen.last_seq = Some(seq);
                seen.events += 1;
            }
            Some("dropped") => seen.dropped += message["count"].as_u64().unwrap(),
            other => panic!("unexpected frame {other:?}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_live_client_gets_every_frame_of_a_burst_in_order_and_is_told_what_it_lost() {
    let tmp = datcos_testkit::temp_dir("server-it-live-burst");
    let server = run_server(&settings(tmp.path(), free_port())).await;
    let started = &server.started;
    let url = format!("ws://{}/api/v1/live?types=event", started.http);
    let (mut ws, _) = tokio_tungstenite::connect_async(url).await.unwrap();
    while !started.state.live.has_clients() {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    let pad = "x".repeat(1000);
    let publish = |from: u64, to: u64| {
        for seq in from..to {
            let data = format!("{{\"seq\":{seq},\"pad\":\"{pad}\"}}");
            started.state.live.publish("event", "r1", "", &data);
        }
    };
    // A burst the client keeps up with: every frame, in order.
    let mut seen = BurstRead::default();
    publish(0, 50);
    read_burst(&mut ws, &mut seen, 50).await;
    assert_eq!((seen.events, seen.dropped), (50, 0));
    // The client reads nothing while some 64 MB are sent, far more than
    // its backlog and the sockets' buffers: it loses the oldest, is told
    // how many, and gets every other frame in order.
    let total = 50 + 16 * datcos_server::live::CLIENT_BACKLOG as u64;
    publish(50, total);
    read_burst(&mut ws, &mut seen, total).await;
    assert!(
        seen.dropped > 0,
        "nothing lost from a client that did not read"
    );
    assert_eq!(started.state.live.dropped(), seen.dropped);
    assert_eq!(seen.last_seq, Some(total - 1), "the newest frame arrives");
    server.stop().await;
}
