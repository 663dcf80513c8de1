//! `datcos-server demo`: the server and N simulated robots, each a real
//! agent runtime with its own Zenoh session over loopback, playing the match
//! scenario in a loop with its own seeds. The last robot has a free
//! measuring wheel and runs the optimal-slip loop; the second drives its
//! wheels through simulated VESCs at 1 kHz, its pipelines on its main
//! computer.

use std::path::Path;
use std::time::Duration;

use datcos_agent::net::runtime::{self, RuntimeConfig};
use datcos_agent::realtime::rt_loop::LoopPace;
use datcos_agent::sources::sim_controller_robot::SimControllerRobot;
use datcos_agent::sources::sim_robot::SimRobot;
use datcos_core::can::bus_load::MotorController;
use datcos_core::telemetry::keys::RobotKeys;
use datcos_core::traction::TractionMode;
use datcos_net::clock::unix_now_us;
use datcos_net::session::SessionOptions;
use datcos_sim::controller_rig::ControllerOptions;
use datcos_sim::params::GroundSpeedSource;
use datcos_sim::scenario::builtin;
use tokio::task::JoinSet;
use tokio_util::sync::CancellationToken;
use tracing::warn;

use crate::state::AppState;
use crate::thresholds_book::BookError;

/// Robots when `--robots` is not given.
pub const DEFAULT_ROBOTS: usize = 5;

/// Where a robot on this machine reaches the router listening on `listen`.
pub fn loopback_endpoint(listen: &str) -> String {
    listen
        .replace("0.0.0.0", "127.0.0.1")
        .replace("[::]", "[::1]")
}

/// The demo robot that runs the optimal-slip loop, on a free measuring wheel:
/// the last one, when there are two or more (the others run datcos).
pub fn optimal_slip_robot(robots: usize) -> Option<String> {
    (robots >= 2).then(|| format!("r{robots}"))
}

/// The demo robot whose wheels are on simulated VESC controllers: the
/// second, when there are three or more.
pub fn vesc_robot(robots: usize) -> Option<String> {
    (robots >= 3).then(|| "r2".to_owned())
}

/// Gives the optimal-slip robot its own thresholds in the book (the team's
/// in mode `optimal_slip`), unless a coach already set it some.
pub fn prepare_book(state: &AppState, robots: usize) -> Result<(), BookError> {
    let Some(robot) = optimal_slip_robot(robots) else {
        return Ok(());
    };
    let mut book = crate::state::lock(&state.book);
    if book.has_override(&robot) {
        return Ok(());
    }
    let mut set = book.team();
    TractionMode::OptimalSlip.apply(&mut set.traction);
    book.set_robot(&robot, set).map(|_| ())
}

/// Starts `robots` simulated robots against `endpoint` until `shutdown`.
pub fn spawn_robots(
    team: &str,
    robots: usize,
    endpoint: &str,
    state_dir: &Path,
    shutdown: &CancellationToken,
) -> JoinSet<()> {
    let mut set = JoinSet::new();
    let Ok(mut scenario) = builtin("match") else {
        warn!("the match scenario is missing from this build");
        return set;
    };
    // The simulator's tracker stands in for a field camera.
    scenario.robot.sensors.pose_enabled = true;
    for i in 1..=robots {
        let config = RuntimeConfig {
            keys: RobotKeys::new(team, &format!("r{i}")),
            session: SessionOptions {
                connect: vec![endpoint.to_owned()],
                lease_ms: Some(1000),
                compression: true,
                ..SessionOptions::default()
            },
            state_batch: Duration::from_millis(200),
            event_buffer: 10_000,
            boot_timeout: Duration::from_secs(2),
            state_dir: state_dir.join("robots"),
            pace: LoopPace::Every(Duration::from_millis(1)),
            tracker_pose: true,
        };
        let mut scenario = scenario.clone();
        if optimal_slip_robot(robots) == Some(format!("r{i}")) {
            scenario.robot.sensors.ground_speed = GroundSpeedSource::FreeWheel;
        }
        let stop = shutdown.clone();
        // Each robot plays its own seeds: robot i starts at 1000 i.
        let seed = 1000 * i as u64;
        let on_vesc = vesc_robot(robots) == Some(format!("r{i}"));
        set.spawn(async move {
            // The robot's clock starts with its loop, after the boot.
            let ran = if on_vesc {
                let options = ControllerOptions::new(MotorController::Vesc, 1000.0);
                let build =
                    |t: &_| SimControllerRobot::new(&scenario, options, t, seed, unix_now_us());
                runtime::run(config, build, stop).await
            } else {
                let build = |t: &_| SimRobot::new(&scenario, t, seed, unix_now_us());
                runtime::run(config, build, stop).await
            };
            if let Err(e) = ran {
                warn!("simulated robot r{i}: {e}");
            }
        });
    }
    set
}
