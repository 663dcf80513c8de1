//! The agent's runtime against real Zenoh sessions on loopback: a router
//! standing in for the coach, explicit endpoints, multicast scouting off,
//! a multi-thread runtime.

use datcos_testkit::{endpoint, free_port};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use datcos_agent::net::runtime::{self, RunSummary, RuntimeConfig, RuntimeError};
use datcos_agent::realtime::controller_computer::{ControllerComputer, DEFAULT_SILENCE_MS};
use datcos_agent::realtime::rt_loop::LoopPace;
use datcos_agent::sources::replay_robot::ReplayRobot;
use datcos_agent::sources::sim_controller_robot::SimControllerRobot;
use datcos_agent::sources::sim_robot::SimRobot;
use datcos_core::can::bus_load::MotorController;
use datcos_core::can::controllers::ControllerSetup;
use datcos_core::telemetry::keys::{RobotKeys, TeamKeys};
use datcos_core::telemetry::{
    ConfigReply, ConfigResult, EventMsg, HealthMsg, SnapshotMsg, WheelStateMsg, decode, schemas,
};
use datcos_core::thresholds::Thresholds;
use datcos_net::session::SessionOptions;
use datcos_sim::controller_rig::ControllerOptions;
use datcos_sim::scenario::builtin;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use zenoh::Session;

type Subscriber =
    zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

async fn subscribe(session: &Session, key: &str) -> Subscriber {
    session.declare_subscriber(key.to_owned()).await.unwrap()
}

fn config(robot: &str, port: u16, dir: &std::path::Path) -> RuntimeConfig {
    RuntimeConfig {
        keys: RobotKeys::new("t", robot),
        session: SessionOptions {
            listen: Vec::new(),
            connect: vec![endpoint(port)],
            multicast_scouting: false,
            lease_ms: Some(1000),
            compression: true,
            base_config: None,
        },
        state_batch: Duration::from_millis(100),
        event_buffer: 10_000,
        boot_timeout: Duration::from_millis(500),
        state_dir: dir.to_owned(),
        pace: LoopPace::Every(Duration::from_millis(1)),
        tracker_pose: true,
    }
}

/// A simulated robot playing `scenario` until the token is cancelled.
fn start_robot(
    config: RuntimeConfig,
    scenario: &str,
) -> (
    CancellationToken,
    JoinHandle<Result<RunSummary, RuntimeError>>,
) {
    let mut scenario = builtin(scenario).expect("built-in scenario");
    scenario.robot.sensors.pose_enabled = config.tracker_pose;
    let token = CancellationToken::new();
    let task = tokio::spawn(runtime::run(
        config,
        move |t| SimRobot::new(&scenario, t, 1, 1_767_225_600_000_000),
        token.clone(),
    ));
    (token, task)
}

async fn stop(
    token: CancellationToken,
    task: JoinHandle<Result<RunSummary, RuntimeError>>,
) -> RunSummary {
    token.cancel();
    tokio::time::timeout(Duration::from_secs(10), task)
        .await
        .expect("shuts down in time")
        .expect("task")
        .expect("ran cleanly")
}

fn validator(name: &str) -> jsonschema::Validator {
    let (_, schema) = schemas()
        .into_iter()
        .find(|(n, _)| *n == name)
        .expect("schema");
    jsonschema::validator_for(&schema).expect("a valid schema")
}

fn conforms(validator: &jsonschema::Validator, payload: &[u8]) {
    let json: serde_json::Value = serde_json::from_slice(payload).expect("JSON");
    if let Err(e) = validator.validate(&json) {
        panic!("{e}: {json}");
    }
}

/// The thresholds `robot` runs, as its `config` answers.
async fn active_thresholds(session: &Session, robot: &str) -> Thresholds {
    serde_json::from_slice(&ask_config(session, robot, None).await).expect("thresholds")
}

/// Asks `config` with `body` and reads the one reply. A robot still
/// connecting has no queryable yet: a plain ask then ends with no reply and
/// is asked again, for 10 s at most.
async fn ask_config(session: &Session, robot: &str, body: Option<String>) -> Vec<u8> {
    let key = RobotKeys::new("t", robot).config();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    let reply = loop {
        let get = session.get(&key).timeout(Duration::from_secs(5));
        let replies = match &body {
            Some(body) => get.payload(body.clone()).await,
            None => get.await,
        }
        .expect("query");
        match replies.recv_async().await {
            Ok(reply) => break reply,
            // A set is never sent twice.
            Err(_) if body.is_none() && tokio::time::Instant::now() < deadline => {
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
            Err(e) => panic!("no reply from {robot} in 10 s: {e}"),
        }
    };
    reply
        .result()
        .expect("an answer, not an error")
        .payload()
        .to_bytes()
        .into_owned()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn every_key_carries_json_matching_its_schema() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let states = subscribe(&router, "datcos/@v1/t/*/wheel/*/state").await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let snapshots = subscribe(&router, "datcos/@v1/t/*/snapshot").await;
    let health = subscribe(&router, "datcos/@v1/t/*/health").await;
    let poses = subscribe(&router, "datcos/@v1/t/*/pose").await;
    let tmp = datcos_testkit::temp_dir("agent-it-schema");
    let dir = tmp.path().to_owned();
    let (token, task) = start_robot(config("r1", port, &dir), "braking");

    // Braking slides both wheels within the scenario's 2.5 s; it repeats.
    let deadline = Instant::now() + Duration::from_secs(20);
    let (mut wheels, mut n_states, mut n_events, mut n_snapshots, mut n_health) =
        (BTreeSet::new(), 0, 0, 0, 0);
    let mut n_poses = 0;
    let pose_v = validator("datcos.Pose");
    let (state_v, event_v, snapshot_v, health_v) = (
        validator("datcos.WheelState"),
        validator("datcos.Event"),
        validator("datcos.Snapshot"),
        validator("datcos.Health"),
    );
    while Instant::now() < deadline
        && (n_states < 50 || n_events < 2 || n_snapshots < 1 || n_health < 2 || n_poses < 10)
    {
        tokio::select! {
            Ok(s) = poses.recv_async() => {
                conforms(&pose_v, &s.payload().to_bytes());
                n_poses += 1;
            }
            Ok(s) = states.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&state_v, &payload);
                let m: WheelStateMsg = decode(&payload).unwrap();
                assert_eq!(s.key_expr().as_str(), format!("datcos/@v1/t/r1/wheel/{}/state", m.wheel));
                assert_eq!(s.encoding(), &zenoh::bytes::Encoding::APPLICATION_JSON);
                wheels.insert(m.wheel);
                n_states += 1;
            }
            Ok(s) = events.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&event_v, &payload);
                let m: EventMsg = decode(&payload).unwrap();
                assert_eq!((m.team.as_str(), m.robot.as_str()), ("t", "r1"));
                assert!(m.boot_unix_us.is_some());
                n_events += 1;
            }
            Ok(s) = snapshots.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&snapshot_v, &payload);
                let m: SnapshotMsg = decode(&payload).unwrap();
                assert_eq!(m.dt_us, 1000);
                assert!(m.current_a.len() > 400, "a 1 kHz window: {}", m.current_a.len());
                assert_eq!(m.current_a.len(), m.state.len());
                n_snapshots += 1;
            }
            Ok(s) = health.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&health_v, &payload);
                let m: HealthMsg = decode(&payload).unwrap();
                assert!(m.loop_hz > 900.0 || n_health == 0, "{}", m.loop_hz);
                n_health += 1;
            }
            () = tokio::time::sleep(Duration::from_millis(100)) => {}
        }
    }
    assert_eq!(
        wheels,
        BTreeSet::from(["left".to_owned(), "right".to_owned()])
    );
    assert!(
        n_states >= 50 && n_events >= 2 && n_snapshots >= 1 && n_health >= 2 && n_poses >= 10,
        "states {n_states}, events {n_events}, snapshots {n_snapshots}, health {n_health}, poses {n_poses}"
    );

    // The liveliness token is there while the agent runs, and gone after.
    let alive = router
        .liveliness()
        .get("datcos/@v1/t/*/@alive")
        .await
        .unwrap();
    let token_key = alive
        .recv_async()
        .await
        .unwrap()
        .result()
        .unwrap()
        .key_expr()
        .to_string();
    assert_eq!(token_key, "datcos/@v1/t/r1/@alive");
    let watch = router
        .liveliness()
        .declare_subscriber("datcos/@v1/t/*/@alive")
        .await
        .unwrap();
    let summary = stop(token, task).await;
    let gone = tokio::time::timeout(Duration::from_secs(3), watch.recv_async())
        .await
        .unwrap()
        .unwrap();
    assert_eq!(
        gone.kind(),
        zenoh::sample::SampleKind::Delete,
        "undeclared at shutdown"
    );
    assert!(summary.timing.loop_hz > 900.0, "{:?}", summary.timing);
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn thresholds_are_applied_or_rejected_through_the_queryable() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let health = subscribe(&router, "datcos/@v1/t/r2/health").await;
    let tmp = datcos_testkit::temp_dir("agent-it-config");
    let dir = tmp.path().to_owned();
    let (token, task) = start_robot(config("r2", port, &dir), "acceleration");
    tokio::time::sleep(Duration::from_millis(1500)).await;

    // No body: the active set.
    let active = active_thresholds(&router, "r2").await;
    assert_eq!(active, Thresholds::default());

    // A valid set reaches both nodes over the simulated bus and is acked.
    let mut set = Thresholds {
        version: 7,
        ..Thresholds::default()
    };
    set.events.slip_index_on = 0.35;
    let body = serde_json::to_string(&set).unwrap();
    let reply: ConfigReply = decode(&ask_config(&router, "r2", Some(body)).await).unwrap();
    assert_eq!(
        (reply.result, reply.version),
        (ConfigResult::Applied, 7),
        "{reply:?}"
    );
    let active = active_thresholds(&router, "r2").await;
    assert_eq!(active, set);
    // ... and shows in the robot's next health.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let s = tokio::time::timeout_at(deadline.into(), health.recv_async())
            .await
            .unwrap()
            .unwrap();
        let m: HealthMsg = decode(&s.payload().to_bytes()).unwrap();
        if m.thresholds_version == Some(7) {
            break;
        }
    }
    // ... and is kept for the next boot.
    let saved = std::fs::read_to_string(dir.join("thresholds-t-r2.json")).unwrap();
    assert_eq!(Thresholds::from_json(&saved).unwrap(), set);

    // Bad sets are refused with the field at fault; the running set stays.
    let mut json = serde_json::to_value(Thresholds::default()).unwrap();
    json["version"] = 8.into();
    json["events"]["slip_index_on"] = (-1.0).into();
    let reply: ConfigReply =
        decode(&ask_config(&router, "r2", Some(json.to_string())).await).unwrap();
    assert_eq!(reply.result, ConfigResult::Rejected);
    assert_eq!(reply.field.as_deref(), Some("events.slip_index_on"));
    assert_eq!(reply.version, 7);
    json["events"]["slip_index_on"] = 0.3.into();
    json["events"]["turbo"] = 1.into();
    let reply: ConfigReply =
        decode(&ask_config(&router, "r2", Some(json.to_string())).await).unwrap();
    assert_eq!(reply.field.as_deref(), Some("events.turbo"), "{reply:?}");
    let reply: ConfigReply =
        decode(&ask_config(&router, "r2", Some("{\"version\": NaN".into())).await).unwrap();
    assert_eq!(reply.result, ConfigResult::Rejected);
    let active = active_thresholds(&router, "r2").await;
    assert_eq!(active.version, 7);

    stop(token, task).await;
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_booting_agent_takes_the_servers_thresholds_even_late_and_else_its_saved_ones() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let tmp = datcos_testkit::temp_dir("agent-it-boot");
    let dir = tmp.path().to_owned();
    let served = Thresholds {
        version: 42,
        ..Thresholds::default()
    };
    let queryable = router
        .declare_queryable("datcos/@v1/t/server/thresholds/r3")
        .await
        .unwrap();
    let body = serde_json::to_string(&served).unwrap();
    let server = tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            query
                .reply(query.key_expr().clone(), body.clone())
                .await
                .unwrap();
        }
    });
    let mut cfg = config("r3", port, &dir);
    cfg.boot_timeout = Duration::from_secs(3);
    let (token, task) = start_robot(cfg.clone(), "acceleration");
    tokio::time::sleep(Duration::from_secs(1)).await;
    let active = active_thresholds(&router, "r3").await;
    assert_eq!(active.version, 42);
    stop(token, task).await;
    server.abort();
    router.close().await.unwrap();

    // No server now: the robot boots with what it last had.
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    cfg.session.connect = vec![endpoint(port)];
    cfg.boot_timeout = Duration::from_millis(300);
    let (token, task) = start_robot(cfg.clone(), "acceleration");
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let active = active_thresholds(&router, "r3").await;
    assert_eq!(active.version, 42, "from disk");
    stop(token, task).await;
    router.close().await.unwrap();

    // The server's queryable comes a moment after the robot connects: the
    // robot asks again within its boot timeout.
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    cfg.session.connect = vec![endpoint(port)];
    cfg.boot_timeout = Duration::from_secs(3);
    let (token, task) = start_robot(cfg, "acceleration");
    tokio::time::sleep(Duration::from_millis(500)).await;
    let queryable = router
        .declare_queryable("datcos/@v1/t/server/thresholds/r3")
        .await
        .unwrap();
    let late = serde_json::to_string(&Thresholds {
        version: 43,
        ..Thresholds::default()
    })
    .unwrap();
    let query = tokio::time::timeout(Duration::from_secs(3), queryable.recv_async())
        .await
        .expect("asked again")
        .unwrap();
    query.reply(query.key_expr().clone(), late).await.unwrap();
    // The query ends when it is dropped: only then is its reply taken.
    drop(query);
    tokio::time::sleep(Duration::from_secs(1)).await;
    let active = active_thresholds(&router, "r3").await;
    assert_eq!(active.version, 43, "from the server, late");
    stop(token, task).await;
    router.close().await.unwrap();
}

/// Collects event seqs from `subscriber` for `span`.
async fn collect_seqs(subscriber: &Subscriber, span: Duration, into: &mut Vec<u64>) {
    let deadline = tokio::time::Instant::now() + span;
    while let Ok(Ok(sample)) = tokio::time::timeout_at(deadline, subscriber.recv_async()).await {
        let event: EventMsg = decode(&sample.payload().to_bytes()).unwrap();
        into.push(event.seq);
    }
}

/// First occurrences of `seqs`, which must come in rising order.
fn first_seen(seqs: &[u64]) -> Vec<u64> {
    let mut seen = BTreeSet::new();
    let firsts: Vec<u64> = seqs.iter().copied().filter(|s| seen.insert(*s)).collect();
    assert!(
        firsts.windows(2).all(|w| w[0] < w[1]),
        "in order: {firsts:?}"
    );
    firsts
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_coach_out_of_reach_for_ten_seconds_misses_no_event() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let tmp = datcos_testkit::temp_dir("agent-it-outage");
    let dir = tmp.path().to_owned();
    let (token, task) = start_robot(config("r4", port, &dir), "match");
    let mut before = Vec::new();
    collect_seqs(&events, Duration::from_secs(5), &mut before).await;
    drop(events);
    router.close().await.unwrap();

    // Ten seconds with nobody in reach; the robot plays on.
    tokio::time::sleep(Duration::from_secs(10)).await;
    let router = datcos_testkit::router(port).await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let mut after = Vec::new();
    collect_seqs(&events, Duration::from_secs(6), &mut after).await;
    // What else the coach may lack, it can ask for.
    let last_after = after.iter().max().copied().unwrap_or(0);
    let summary = stop(token, task).await;
    collect_seqs(&events, Duration::from_millis(500), &mut after).await;

    let before = first_seen(&before);
    let after = first_seen(&after);
    let got: BTreeSet<u64> = before.iter().chain(&after).copied().collect();
    let sent = summary.events_sent;
    assert!(sent >= 10, "the match makes events: {sent}");
    assert!(
        after.first().copied().unwrap_or(u64::MAX) <= before.last().copied().unwrap_or(0) + 1,
        "nothing of the outage skipped: before ends {:?}, after starts {:?}",
        before.last(),
        after.first()
    );
    assert_eq!(
        got,
        (1..=sent).collect(),
        "every event, no seq gap (last seen live {last_after})"
    );
    assert_eq!(
        summary.publishers_declared_again, 0,
        "no coach token, nothing declared again"
    );
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_robot_the_coach_sees_but_nobody_matches_declares_its_publishers_again() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    // The coach is there (its token), but nothing subscribes to the events:
    // what a robot sees when its publishers stayed unmatched.
    let coach = router
        .liveliness()
        .declare_token(TeamKeys::new("t").server_alive())
        .await
        .unwrap();
    let tmp = datcos_testkit::temp_dir("agent-it-rematch");
    let (token, task) = start_robot(config("r6", port, tmp.path()), "match");
    tokio::time::sleep(Duration::from_secs(8)).await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let mut seqs = Vec::new();
    collect_seqs(&events, Duration::from_secs(4), &mut seqs).await;
    let summary = stop(token, task).await;
    collect_seqs(&events, Duration::from_millis(500), &mut seqs).await;
    assert!(
        summary.publishers_declared_again >= 1,
        "declared again once 5 s passed unmatched: {summary:?}"
    );
    assert!(summary.events_sent >= 5, "{summary:?}");
    assert_eq!(
        first_seen(&seqs),
        (1..=summary.events_sent).collect::<Vec<_>>(),
        "the events of the unmatched time come once the coach subscribes"
    );
    coach.undeclare().await.unwrap();
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn an_agent_started_before_the_router_delivers_everything_once_it_is_up() {
    let port = free_port();
    let tmp = datcos_testkit::temp_dir("agent-it-early");
    let dir = tmp.path().to_owned();
    let (token, task) = start_robot(config("r5", port, &dir), "match");
    tokio::time::sleep(Duration::from_secs(4)).await;
    let router = datcos_testkit::router(port).await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let mut seqs = Vec::new();
    collect_seqs(&events, Duration::from_secs(4), &mut seqs).await;
    // The history queryable has every kept event too.
    let replies = router
        .get("datcos/@v1/t/r5/event/history?since_seq=0")
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let reply = replies.recv_async().await.unwrap();
    let kept: Vec<EventMsg> = decode(&reply.result().unwrap().payload().to_bytes()).unwrap();
    let history: Vec<u64> = kept.iter().map(|e| e.seq).collect();
    let summary = stop(token, task).await;
    collect_seqs(&events, Duration::from_millis(500), &mut seqs).await;
    let firsts = first_seen(&seqs);
    assert!(summary.events_sent >= 3, "{summary:?}");
    assert_eq!(firsts, (1..=summary.events_sent).collect::<Vec<_>>());
    assert!(!history.is_empty());
    assert_eq!(history, (1..=history.len() as u64).collect::<Vec<_>>());
    router.close().await.unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn teleop_drives_the_robot_and_bad_commands_are_ignored() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let states = subscribe(&router, "datcos/@v1/t/r6/wheel/left/state").await;
    let tmp = datcos_testkit::temp_dir("agent-it-teleop");
    let dir = tmp.path().to_owned();
    // `braking` holds still after its stop: teleop is all that moves it then.
    let (token, task) = start_robot(config("r6", port, &dir), "braking");
    tokio::time::sleep(Duration::from_millis(2500)).await;
    let cmd = router
        .declare_publisher("datcos/@v1/t/r6/cmd")
        .await
        .unwrap();
    cmd.put("{\"v\":1,\"speed_mps\":1e9}").await.unwrap();
    cmd.put("not json").await.unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    let mut seen = false;
    while Instant::now() < deadline && !seen {
        cmd.put("{\"v\":1,\"speed_mps\":0.8,\"hold_ms\":300}")
            .await
            .unwrap();
        let s = tokio::time::timeout(Duration::from_secs(1), states.recv_async())
            .await
            .unwrap()
            .unwrap();
        let m: WheelStateMsg = decode(&s.payload().to_bytes()).unwrap();
        seen = (m.ref_mps - 0.8).abs() < 0.05;
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(seen, "the wheel's reference followed the teleop command");
    stop(token, task).await;
    router.close().await.unwrap();
}

/// `datcos-agent load` of `robots` named PREFIX1.. at 50 Hz, team `t`.
fn load_args(port: u16, robots: usize, seconds: f64, prefix: &str) -> datcos_agent::load::LoadArgs {
    datcos_agent::load::LoadArgs {
        robots,
        rate: 50.0,
        seconds,
        connect: vec![endpoint(port)],
        team: "t".into(),
        prefix: prefix.into(),
        scenario: "match".into(),
        json: false,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn the_load_generator_sends_every_robots_traffic() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let states = subscribe(&router, "datcos/@v1/t/*/wheel/*/state").await;
    let health = subscribe(&router, "datcos/@v1/t/*/health").await;
    let args = load_args(port, 3, 3.0, "v");
    // Read while it runs: a full subscriber queue would hold the router up.
    let reader = tokio::spawn(async move {
        let mut robots = BTreeSet::new();
        let mut received = 0_u64;
        while let Ok(Ok(s)) =
            tokio::time::timeout(Duration::from_secs(2), states.recv_async()).await
        {
            let m: WheelStateMsg = decode(&s.payload().to_bytes()).unwrap();
            robots.insert(m.robot);
            received += 1;
        }
        (robots, received)
    });
    let report = datcos_agent::load::run(&args, CancellationToken::new())
        .await
        .unwrap();
    let (robots, received) = reader.await.unwrap();
    assert_eq!(
        robots,
        BTreeSet::from(["v1".into(), "v2".into(), "v3".into()])
    );
    // 3 robots x 2 wheels x 50 Hz x 3 s, give or take the session start.
    assert!((700..=950).contains(&report.states), "{report:?}");
    assert_eq!(received, report.states, "none lost on loopback");
    assert!(health.try_recv().unwrap().is_some());
    assert!(report.kbit_per_s_per_robot > 10.0, "{report:?}");
    router.close().await.unwrap();
}

/// Stopped early (Ctrl-C), the load ends within its flush time with a
/// report of what it did, its rates over the time it played.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_load_stopped_early_ends_soon_and_reports_what_it_did() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let states = subscribe(&router, "datcos/@v1/t/*/wheel/*/state").await;
    let args = load_args(port, 4, 60.0, "s");
    let stop = CancellationToken::new();
    let cancel = stop.clone();
    let drain = tokio::spawn(async move { while states.recv_async().await.is_ok() {} });
    tokio::spawn(async move {
        tokio::time::sleep(Duration::from_secs(3)).await;
        cancel.cancel();
    });
    // 3 s of play, then at most the flush time and the sessions' closing.
    let bound = Duration::from_secs_f64(3.0 + 2.0 * datcos_agent::load::FLUSH_S + 20.0);
    let report = tokio::time::timeout(bound, datcos_agent::load::run(&args, stop))
        .await
        .expect("the load ends after its stop")
        .unwrap();
    assert!(report.stopped_early, "{report:?}");
    assert_eq!(report.robots, 4);
    assert!(report.seconds > 0.5 && report.seconds < 30.0, "{report:?}");
    // About 4 robots x 100 states/s over the seconds played, not 1e10.
    let per_s = report.states as f64 / report.robot_seconds * 4.0;
    assert!((200.0..=600.0).contains(&per_s), "{report:?}");
    assert!(report.messages_per_s < 2000.0, "{report:?}");
    router.close().await.unwrap();
    drain.abort();
}

/// A robot on simulated VESCs at 1 kHz, and a replayed log of `ODrive`s at
/// 500 Hz: both publish the whole contract from the main computer's
/// pipelines, and say what drives their wheels.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn robots_on_motor_controllers_publish_the_whole_contract() {
    let port = free_port();
    let router = datcos_testkit::router(port).await;
    let states = subscribe(&router, "datcos/@v1/t/*/wheel/*/state").await;
    let events = subscribe(&router, "datcos/@v1/t/*/event").await;
    let snapshots = subscribe(&router, "datcos/@v1/t/*/snapshot").await;
    let health = subscribe(&router, "datcos/@v1/t/*/health").await;
    let tmp = datcos_testkit::temp_dir("agent-it-controllers");
    let scenario = builtin("braking").unwrap();
    let vesc_token = CancellationToken::new();
    let vesc = tokio::spawn(runtime::run(
        config("vesc1", port, tmp.path()),
        move |t| {
            let options = ControllerOptions::new(MotorController::Vesc, 1000.0);
            SimControllerRobot::new(&scenario, options, t, 1, 1_767_225_600_000_000)
        },
        vesc_token.clone(),
    ));
    let log = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/data/braking-odrive.candump");
    let log = std::fs::read(log).unwrap();
    let odrive_token = CancellationToken::new();
    let odrive = tokio::spawn(runtime::run(
        config("odrive1", port, tmp.path()),
        move |t| {
            let main = odrive_computer(t);
            Ok::<_, std::io::Error>(ReplayRobot::with_controllers(
                std::io::Cursor::new(log),
                main,
            ))
        },
        odrive_token.clone(),
    ));

    let (state_v, event_v, snapshot_v, health_v) = (
        validator("datcos.WheelState"),
        validator("datcos.Event"),
        validator("datcos.Snapshot"),
        validator("datcos.Health"),
    );
    let mut seen: BTreeSet<(String, &str)> = BTreeSet::new();
    let mut snapshot_dt = BTreeSet::new();
    let mut controllers = BTreeSet::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    while Instant::now() < deadline && seen.len() < 8 {
        tokio::select! {
            Ok(s) = states.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&state_v, &payload);
                let m: WheelStateMsg = decode(&payload).unwrap();
                assert!(m.mu_est.is_some(), "the pipeline runs here: {m:?}");
                seen.insert((m.robot, "state"));
            }
            Ok(s) = events.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&event_v, &payload);
                let m: EventMsg = decode(&payload).unwrap();
                seen.insert((m.robot, "event"));
            }
            Ok(s) = snapshots.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&snapshot_v, &payload);
                let m: SnapshotMsg = decode(&payload).unwrap();
                snapshot_dt.insert((m.robot.clone(), m.dt_us));
                seen.insert((m.robot, "snapshot"));
            }
            Ok(s) = health.recv_async() => {
                let payload = s.payload().to_bytes();
                conforms(&health_v, &payload);
                let m: HealthMsg = decode(&payload).unwrap();
                assert!(m.silent_wheels.is_empty(), "{m:?}");
                controllers.insert((m.robot.clone(), m.wheel_controller.clone()));
                seen.insert((m.robot, "health"));
            }
            () = tokio::time::sleep(Duration::from_millis(100)) => {}
        }
    }
    assert_eq!(seen.len(), 8, "{seen:?}");
    assert!(
        snapshot_dt.contains(&("vesc1".to_owned(), 1000)),
        "{snapshot_dt:?}"
    );
    assert!(
        snapshot_dt.contains(&("odrive1".to_owned(), 2000)),
        "{snapshot_dt:?}"
    );
    assert!(controllers.contains(&("vesc1".to_owned(), Some("vesc".to_owned()))));
    assert!(controllers.contains(&("odrive1".to_owned(), Some("odrive".to_owned()))));
    stop(vesc_token, vesc).await;
    odrive_token.cancel();
    let _ = tokio::time::timeout(Duration::from_secs(10), odrive).await;
    router.close().await.unwrap();
}

/// The main computer of the `ODrive` fixture's robot.
fn odrive_computer(thresholds: &Thresholds) -> ControllerComputer {
    let wheel = datcos_core::config::WheelConfig::default();
    let setup = ControllerSetup::for_wheel(MotorController::Odrive, [1, 2], 7.0, &wheel);
    ControllerComputer::new(
        setup,
        &wheel,
        datcos_core::config::RobotConfig::default(),
        0.4,
        thresholds,
        (500.0, DEFAULT_SILENCE_MS),
    )
    .unwrap()
}
