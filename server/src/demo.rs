//! `datcos-server demo`: the server and N simulated robots, each a real
//! agent runtime with its own Zenoh session over loopback, playing a team:
//! a goalkeeper, two defenders and two strikers (roles repeat past five),
//! each in a loop of its role's match and the built-in scenarios of its
//! trade, started at different places in that loop and with its own seeds.
//! The robots differ too: the goalkeeper plays on artificial grass, the
//! second defender carries a movable mass, the first striker runs on a worn
//! left wheel, the last robot has a free measuring wheel and runs the
//! optimal-slip loop, and the second drives its wheels through simulated
//! VESCs at 1 kHz, its pipelines on its main computer.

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
use datcos_sim::friction::{Burckhardt, Surface, SurfacePreset};
use datcos_sim::params::{GroundSpeedSource, RobotParams};
use datcos_sim::playlist::Playlist;
use datcos_sim::scenario::{ScenarioError, builtin};
use datcos_sim::world::{Patch, Side, Span};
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

/// A demo robot's part in the team: what it plays.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Reversals in front of goal, on artificial grass.
    Goalkeeper,
    /// Blocking, pushes and collisions with robots.
    Defender,
    /// Hard acceleration, braking and line crossings.
    Striker,
}

/// The roles of a team of five, in robot order; a larger team repeats them.
pub const TEAM_ROLES: [Role; 5] = [
    Role::Goalkeeper,
    Role::Defender,
    Role::Defender,
    Role::Striker,
    Role::Striker,
];

/// The movable mass the second defender carries, kg.
const MOVABLE_MASS_KG: f64 = 4.0;

/// The first striker's worn left tyre: a lower, earlier friction peak than
/// the carpet's (Burckhardt c1, c2, c3).
const WORN_TYRE: Burckhardt = Burckhardt {
    c1: 0.7,
    c2: 14.0,
    c3: 0.4,
};

impl Role {
    /// The role of robot `r<index>` (from 1).
    pub fn of_robot(index: usize) -> Self {
        TEAM_ROLES[(index - 1) % TEAM_ROLES.len()]
    }

    /// Its name, as the robot's health and the README say it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Goalkeeper => "goalkeeper",
            Self::Defender => "defender",
            Self::Striker => "striker",
        }
    }

    /// Its own match, then the built-in scenarios of its trade.
    pub fn scenarios(self) -> &'static [&'static str] {
        match self {
            Self::Goalkeeper => &[
                "match_goalkeeper",
                "reversal",
                "pushed",
                "wheel_lifted",
                "lateral_collision",
            ],
            Self::Defender => &[
                "match_defender",
                "blocking",
                "collision_robot",
                "pushed",
                "lateral_collision",
                "match",
            ],
            Self::Striker => &[
                "match_striker",
                "acceleration",
                "braking",
                "line_crossing",
                "collision_landmark",
                "uneven_ground",
            ],
        }
    }
}

/// What robot `r<index>` of a demo team of `robots` plays, in order, with
/// the robot it is.
///
/// # Errors
/// A built-in scenario is missing or invalid (a broken build).
pub fn playlist(index: usize, robots: usize, seed: u64) -> Result<Playlist, ScenarioError> {
    let role = Role::of_robot(index);
    let name = format!("r{index}");
    let mut robot = RobotParams::default();
    // The simulator's tracker stands in for a field camera.
    robot.sensors.pose_enabled = true;
    if optimal_slip_robot(robots).as_deref() == Some(name.as_str()) {
        robot.sensors.ground_speed = GroundSpeedSource::FreeWheel;
    }
    if index == 3 {
        robot.chassis.movable_mass_kg = MOVABLE_MASS_KG;
    }
    let mut plays = Vec::new();
    for play in role.scenarios() {
        let mut scenario = builtin(play)?;
        scenario.robot = robot;
        if role == Role::Goalkeeper {
            scenario = scenario.on_surface(Surface::Preset(SurfacePreset::ArtificialGrass));
        }
        if index == 4 {
            // Under everything else, so lines and tape still lie on top.
            scenario.world.patch.insert(
                0,
                Patch {
                    surface: Surface::Custom(WORN_TYRE),
                    x_m: None,
                    time_s: Some(Span {
                        from_s: 0.0,
                        to_s: scenario.duration_s,
                    }),
                    wheel: Some(Side::Left),
                    line: false,
                },
            );
        }
        plays.push(scenario);
    }
    // Robots of one role start at different places in its loop.
    let same_role_before = (1..index).filter(|&i| Role::of_robot(i) == role).count();
    let start = same_role_before % plays.len();
    plays.rotate_left(start);
    Playlist::new(plays, seed)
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
    for i in 1..=robots {
        // Each robot plays its own seeds: robot i starts at 1000 i.
        let playlist = match playlist(i, robots, 1000 * i as u64) {
            Ok(playlist) => playlist,
            Err(e) => {
                warn!("simulated robot r{i}: {e}");
                continue;
            }
        };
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
        let stop = shutdown.clone();
        let on_vesc = vesc_robot(robots) == Some(format!("r{i}"));
        set.spawn(async move {
            // The robot's clock starts with its loop, after the boot.
            let ran = if on_vesc {
                let options = ControllerOptions::new(MotorController::Vesc, 1000.0);
                let build = |t: &_| {
                    SimControllerRobot::playing(playlist.clone(), options, t, unix_now_us())
                };
                runtime::run(config, build, stop).await
            } else {
                let build = |t: &_| SimRobot::playing(playlist.clone(), t, unix_now_us());
                runtime::run(config, build, stop).await
            };
            if let Err(e) = ran {
                warn!("simulated robot r{i}: {e}");
            }
        });
    }
    set
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn plays(index: usize, robots: usize) -> Vec<String> {
        let mut list = playlist(index, robots, 1).unwrap();
        let first = list.current().name.clone();
        let mut names = vec![first.clone()];
        loop {
            list.advance();
            if list.current().name == first {
                return names;
            }
            names.push(list.current().name.clone());
        }
    }

    #[test]
    fn a_team_of_five_plays_five_different_loops() {
        let loops: Vec<Vec<String>> = (1..=5).map(|i| plays(i, 5)).collect();
        assert_eq!(loops[0][0], "match_goalkeeper");
        assert_eq!(loops[1][0], "match_defender");
        assert_eq!(loops[3][0], "match_striker");
        for (i, a) in loops.iter().enumerate() {
            for b in &loops[i + 1..] {
                assert_ne!(a, b, "two robots play the same loop");
            }
        }
        // Roles repeat past five: r6 keeps goal like r1, from another play.
        assert_eq!(Role::of_robot(6), Role::Goalkeeper);
        assert_ne!(plays(6, 7)[0], loops[0][0]);
    }

    #[test]
    fn the_robots_differ_as_the_module_says() {
        let robot = |i: usize| playlist(i, 5, 1).unwrap().current().clone();
        assert_eq!(robot(1).surface.name(), "artificial_grass");
        assert!(robot(3).robot.chassis.movable_mass_kg > 0.0);
        assert_eq!(robot(2).robot.chassis.movable_mass_kg, 0.0);
        let worn = robot(4);
        assert_eq!(worn.world.patch[0].surface, Surface::Custom(WORN_TYRE));
        assert_eq!(worn.world.patch[0].wheel, Some(Side::Left));
        assert_eq!(
            robot(5).robot.sensors.ground_speed,
            GroundSpeedSource::FreeWheel
        );
        assert_ne!(
            robot(4).robot.sensors.ground_speed,
            GroundSpeedSource::FreeWheel
        );
        assert!((1..=5).all(|i| robot(i).robot.sensors.pose_enabled));
    }
}
