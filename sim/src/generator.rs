//! Randomized scenarios from documented distributions, for judging the
//! detectors on situations nobody tuned them to. Two splits, `train` and
//! `test`, draw from the same distributions with disjoint seeds: a
//! scenario's seed is even in `train` and odd in `test`, so no run of one
//! split is ever a run of the other. Tune on `train`, report `test`.
//!
//! Every scenario draws its robot (mass, drive, field, plant mismatch,
//! current sensor, ground-speed source) and one [`Family`] of situations
//! with its share in [`FAMILIES`]; `sim/README.md` tabulates every
//! distribution (a test holds its family table to [`FAMILIES`]).

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::friction::{Burckhardt, Surface, SurfacePreset};
use crate::params::{GroundSpeedSource, RobotParams};
use crate::scenario::{BodyRef, PlantMismatch, Scenario, ScriptStep};
use crate::world::{Lift, Patch, Push, Side, SideHit, Span, StillRobot, Uneven, Wall, World};

/// Which half of the generated scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// For tuning.
    Train,
    /// For reporting.
    Test,
}

impl Split {
    /// The split's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Test => "test",
        }
    }

    /// The split of that name.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "train" => Some(Self::Train),
            "test" => Some(Self::Test),
            _ => None,
        }
    }
}

/// What a generated scenario is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Ordinary driving within the grip.
    Quiet,
    /// Speeding up.
    Acceleration,
    /// Slowing down.
    Braking,
    /// Changing direction.
    Reversal,
    /// Pushed by another robot.
    Push,
    /// Hit from the side.
    SideHit,
    /// Into a wall.
    Wall,
    /// Into a still robot.
    StillRobot,
    /// Pushed from behind into a wall.
    PushedIntoWall,
    /// A wheel or both off the ground.
    Lift,
    /// Field lines crossed.
    Lines,
    /// A low-grip patch that is no line.
    Patch,
    /// Bumps under one wheel.
    Uneven,
}

/// Each family with its share of the scenarios, in per cent.
pub const FAMILIES: [(Family, u32); 13] = [
    (Family::Quiet, 22),
    (Family::Acceleration, 9),
    (Family::Braking, 9),
    (Family::Reversal, 8),
    (Family::Push, 7),
    (Family::SideHit, 7),
    (Family::Wall, 6),
    (Family::StillRobot, 6),
    (Family::PushedIntoWall, 3),
    (Family::Lift, 7),
    (Family::Lines, 7),
    (Family::Patch, 4),
    (Family::Uneven, 5),
];

impl Family {
    /// The family's name, as in scenario names.
    pub fn name(self) -> &'static str {
        match self {
            Self::Quiet => "quiet",
            Self::Acceleration => "acceleration",
            Self::Braking => "braking",
            Self::Reversal => "reversal",
            Self::Push => "push",
            Self::SideHit => "side_hit",
            Self::Wall => "wall",
            Self::StillRobot => "still_robot",
            Self::PushedIntoWall => "pushed_into_wall",
            Self::Lift => "lift",
            Self::Lines => "lines",
            Self::Patch => "patch",
            Self::Uneven => "uneven",
        }
    }
}

/// The seed of the `index`-th scenario of a split: even for `train`, odd for
/// `test`, distinct for every base seed and index below 2^31.
pub fn scenario_seed(split: Split, base_seed: u64, index: u64) -> u64 {
    let stream = (base_seed << 32) | (index & 0xffff_ffff);
    stream.wrapping_mul(2) + u64::from(split == Split::Test)
}

/// `n` scenarios of a split.
pub fn scenarios(split: Split, base_seed: u64, n: usize) -> Vec<Scenario> {
    (0..n as u64)
        .map(|index| generate(split, base_seed, index))
        .collect()
}

/// The `index`-th scenario of a split.
pub fn generate(split: Split, base_seed: u64, index: u64) -> Scenario {
    let seed = scenario_seed(split, base_seed, index);
    let mut draw = Draw::new(seed);
    let family = draw.family();
    let mut scenario = Scenario {
        name: format!(
            "random-{}-{base_seed}-{index}-{}",
            split.name(),
            family.name()
        ),
        description: String::new(),
        paper: String::new(),
        duration_s: 6.0,
        seed,
        surface: draw.field(),
        robot: draw.robot(),
        mismatch: draw.mismatch(),
        world: World::default(),
        script: Vec::new(),
        thresholds: None,
    };
    let mut plan = Plan::new(0.3);
    match family {
        Family::Quiet => quiet(&mut draw, &mut plan, &scenario),
        Family::Acceleration => acceleration(&mut draw, &mut plan, &mut scenario),
        Family::Braking => braking(&mut draw, &mut plan),
        Family::Reversal => reversal(&mut draw, &mut plan),
        Family::Push => push(&mut draw, &mut plan, &mut scenario.world),
        Family::SideHit => side_hit(&mut draw, &mut plan, &mut scenario.world),
        Family::Wall => wall(&mut draw, &mut plan, &mut scenario.world),
        Family::StillRobot => still_robot(&mut draw, &mut plan, &mut scenario.world),
        Family::PushedIntoWall => pushed_into_wall(&mut draw, &mut plan, &mut scenario.world),
        Family::Lift => lift(&mut draw, &mut plan, &mut scenario.world),
        Family::Lines => lines(&mut draw, &mut plan, &mut scenario.world),
        Family::Patch => patch(&mut draw, &mut plan, &mut scenario.world),
        Family::Uneven => uneven(&mut draw, &mut plan, &mut scenario.world),
    }
    plan.hold(draw.uniform(0.8, 1.5));
    scenario.duration_s = (plan.t_s * 1000.0).round() / 1000.0;
    scenario.description = format!("Generated: {}.", family.name());
    scenario.script = plan.steps;
    scenario
}

/// The random draws of one scenario.
struct Draw {
    rng: Xoshiro256PlusPlus,
}

impl Draw {
    fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        }
    }

    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        if high <= low {
            low
        } else {
            self.rng.random_range(low..high)
        }
    }

    fn chance(&mut self, p: f64) -> bool {
        self.rng.random_range(0.0..1.0) < p
    }

    fn sign(&mut self) -> f64 {
        if self.chance(0.5) { 1.0 } else { -1.0 }
    }

    fn side(&mut self) -> Side {
        if self.chance(0.5) {
            Side::Left
        } else {
            Side::Right
        }
    }

    fn family(&mut self) -> Family {
        let total: u32 = FAMILIES.iter().map(|(_, share)| share).sum();
        let mut pick = self.rng.random_range(0..total);
        for (family, share) in FAMILIES {
            if pick < share {
                return family;
            }
            pick -= share;
        }
        Family::Quiet
    }

    fn field(&mut self) -> Surface {
        let pick = self.uniform(0.0, 1.0);
        if pick < 0.35 {
            Surface::Preset(SurfacePreset::Carpet)
        } else if pick < 0.7 {
            Surface::Preset(SurfacePreset::ArtificialGrass)
        } else {
            Surface::Custom(Burckhardt {
                c1: round3(self.uniform(0.6, 1.2)),
                c2: round3(self.uniform(10.0, 30.0)),
                c3: round3(self.uniform(0.2, 0.5)),
            })
        }
    }

    fn robot(&mut self) -> RobotParams {
        let mut robot = RobotParams::default();
        let nominal_mass_kg = robot.chassis.mass_kg;
        robot.chassis.mass_kg = round3(self.uniform(18.0, 42.0));
        robot.chassis.yaw_inertia_kg_m2 =
            round3(robot.chassis.yaw_inertia_kg_m2 * robot.chassis.mass_kg / nominal_mass_kg);
        robot.drive.gear_ratio = round3(self.uniform(12.0, 18.0));
        robot.drive.wheel_radius_m = round3(self.uniform(0.045, 0.06) * 1000.0) / 1000.0;
        robot.sensors.current_abs = self.chance(0.3);
        if self.chance(0.2) {
            robot.sensors.ground_speed = GroundSpeedSource::FreeWheel;
        }
        robot
    }

    fn mismatch(&mut self) -> PlantMismatch {
        if !self.chance(0.6) {
            return PlantMismatch::default();
        }
        PlantMismatch {
            mass_factor: round3(self.uniform(0.9, 1.1)),
            torque_constant_factor: round3(self.uniform(0.9, 1.1)),
            wheel_radius_factor: round3(self.uniform(0.9, 1.1)),
        }
    }

    fn yaw(&mut self) -> f64 {
        if self.chance(0.4) {
            round3(self.sign() * self.uniform(0.2, 1.5))
        } else {
            0.0
        }
    }
}

fn span(from_s: f64, length_s: f64) -> Span {
    Span {
        from_s: round3(from_s),
        to_s: round3(from_s + length_s),
    }
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The script under construction, with the reference's planar path so
/// that obstacles can be placed where the robot will be.
struct Plan {
    steps: Vec<ScriptStep>,
    t_s: f64,
    speed_mps: f64,
    yaw_rad_s: f64,
    /// Position and heading of the reference path at `t_s`.
    x_m: f64,
    heading_rad: f64,
}

impl Plan {
    fn new(start_s: f64) -> Self {
        Self {
            steps: Vec::new(),
            t_s: start_s,
            speed_mps: 0.0,
            yaw_rad_s: 0.0,
            x_m: 0.0,
            heading_rad: 0.0,
        }
    }

    /// Ramps to `speed_mps` and `yaw_rad_s` over `ramp_s` from now.
    fn go(&mut self, speed_mps: f64, yaw_rad_s: f64, ramp_s: f64) {
        let ramp_s = round3(ramp_s.max(0.0));
        self.steps.push(ScriptStep {
            at_s: round3(self.t_s),
            body: Some(BodyRef {
                speed_mps: round3(speed_mps),
                yaw_rate_rad_s: round3(yaw_rad_s),
            }),
            wheels: None,
            ramp_s,
            movable_mass_left_m: None,
        });
        let (v0, w0) = (self.speed_mps, self.yaw_rad_s);
        let steps = (ramp_s * 1000.0).round() as usize;
        for k in 0..steps {
            let share = (k as f64 + 0.5) / steps as f64;
            self.advance(
                v0 + (speed_mps - v0) * share,
                w0 + (yaw_rad_s - w0) * share,
                0.001,
            );
        }
        self.speed_mps = speed_mps;
        self.yaw_rad_s = yaw_rad_s;
    }

    /// Keeps the present command for `seconds`.
    fn hold(&mut self, seconds: f64) {
        let steps = (seconds * 1000.0).round() as usize;
        for _ in 0..steps {
            self.advance(self.speed_mps, self.yaw_rad_s, 0.001);
        }
    }

    fn advance(&mut self, speed_mps: f64, yaw_rad_s: f64, dt_s: f64) {
        self.x_m += speed_mps * self.heading_rad.cos() * dt_s;
        self.heading_rad += yaw_rad_s * dt_s;
        self.t_s += dt_s;
    }

    /// Where the bumper is on the reference path, field x.
    fn bumper_x_m(&self, robot: &RobotParams) -> f64 {
        self.x_m + robot.chassis.bumper_forward_m * self.heading_rad.cos()
    }
}

/// A ramp time for a speed change at `accel_mps2`.
fn ramp_for(dv_mps: f64, accel_mps2: f64) -> f64 {
    dv_mps.abs() / accel_mps2.max(0.1)
}

/// The field's grip as an acceleration the robot can take without slipping, m/s^2.
fn grip_mps2(scenario: &Scenario) -> f64 {
    let robot = &scenario.robot;
    let driven = 2.0 * robot.static_wheel_load_n() / robot.chassis.mass_kg;
    scenario.surface.curve().peak_mu() * driven
}

fn quiet(draw: &mut Draw, plan: &mut Plan, scenario: &Scenario) {
    let gentle = grip_mps2(scenario) / 3.0;
    let end_s = plan.t_s + draw.uniform(20.0, 40.0);
    let mut direction = 1.0;
    while plan.t_s < end_s {
        let target = draw.uniform(0.3, 2.0);
        let yaw = if draw.chance(0.5) {
            round3(draw.sign() * draw.uniform(0.1, 1.0))
        } else {
            0.0
        };
        let accel = draw.uniform(0.3, 1.0) * gentle;
        plan.go(
            direction * target,
            yaw,
            ramp_for(target - plan.speed_mps.abs(), accel),
        );
        plan.hold(draw.uniform(1.0, 4.0));
        if draw.chance(0.25) {
            // Stop and wait before driving the other way: no reversal.
            let accel = draw.uniform(0.3, 1.0) * gentle;
            plan.go(0.0, 0.0, ramp_for(plan.speed_mps, accel));
            plan.hold(draw.uniform(0.6, 1.5));
            direction = -direction;
        }
    }
    plan.go(0.0, 0.0, ramp_for(plan.speed_mps, gentle));
}

fn acceleration(draw: &mut Draw, plan: &mut Plan, scenario: &mut Scenario) {
    if draw.chance(0.5) {
        let limit = round3(draw.uniform(9.0, 20.0));
        let mut traction = toml::Table::new();
        traction.insert("accel_limit_max_mps2".into(), toml::Value::Float(limit));
        let mut table = toml::Table::new();
        table.insert("traction".into(), toml::Value::Table(traction));
        scenario.thresholds = Some(table);
    }
    let direction = if draw.chance(0.8) { 1.0 } else { -1.0 };
    if draw.chance(0.4) {
        let cruise = draw.uniform(0.3, 1.0);
        plan.go(direction * cruise, 0.0, ramp_for(cruise, 2.0));
        plan.hold(draw.uniform(0.5, 1.0));
    }
    let target = draw.uniform(0.3, 2.5).max(plan.speed_mps.abs() + 0.3);
    let ramp = if draw.chance(0.5) {
        0.0
    } else {
        draw.uniform(0.0, 0.5)
    };
    plan.go(direction * target, draw.yaw(), ramp);
    plan.hold(draw.uniform(1.0, 2.0));
    plan.go(0.0, 0.0, ramp_for(target, 2.0));
}

fn braking(draw: &mut Draw, plan: &mut Plan) {
    let direction = if draw.chance(0.8) { 1.0 } else { -1.0 };
    let start = draw.uniform(0.8, 2.5);
    plan.go(direction * start, 0.0, ramp_for(start, 2.5));
    plan.hold(draw.uniform(0.6, 1.2));
    let end = if draw.chance(0.6) {
        0.0
    } else {
        start * draw.uniform(0.0, 0.5)
    };
    let ramp = if draw.chance(0.4) {
        0.0
    } else {
        draw.uniform(0.0, 0.8)
    };
    plan.go(direction * end, draw.yaw(), ramp);
    plan.hold(draw.uniform(1.0, 1.5));
    plan.go(0.0, 0.0, ramp_for(end, 2.0));
}

fn reversal(draw: &mut Draw, plan: &mut Plan) {
    let direction = draw.sign();
    let from = draw.uniform(0.5, 2.0);
    plan.go(direction * from, 0.0, ramp_for(from, 2.5));
    plan.hold(draw.uniform(0.6, 1.2));
    let to = draw.uniform(0.5, 2.0);
    let ramp = if draw.chance(0.5) {
        0.0
    } else {
        draw.uniform(0.1, 0.6)
    };
    plan.go(-direction * to, draw.yaw(), ramp);
    plan.hold(draw.uniform(1.2, 2.0));
    plan.go(0.0, 0.0, ramp_for(to, 2.0));
}

/// At rest, cruising or accelerating when something happens: returns when
/// it should start.
fn motion_before(draw: &mut Draw, plan: &mut Plan) -> f64 {
    match draw.rng.random_range(0..3) {
        0 => {
            plan.hold(draw.uniform(0.3, 0.8));
            plan.t_s
        }
        1 => {
            let cruise = draw.uniform(0.3, 1.8);
            plan.go(cruise, draw.yaw(), ramp_for(cruise, 2.5));
            plan.hold(draw.uniform(0.5, 1.0));
            plan.t_s
        }
        _ => {
            let cruise = draw.uniform(0.3, 0.8);
            plan.go(cruise, 0.0, ramp_for(cruise, 2.5));
            plan.hold(0.5);
            let at = plan.t_s + 0.1;
            let target = draw.uniform(1.2, 2.2);
            plan.go(
                target,
                draw.yaw(),
                ramp_for(target - cruise, draw.uniform(1.5, 4.0)),
            );
            at
        }
    }
}

/// A pushing robot's top speed: it pushes no robot faster than it drives.
fn pusher_speed(draw: &mut Draw) -> f64 {
    round3(draw.uniform(0.5, 2.0))
}

fn push(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let at = motion_before(draw, plan);
    let length = draw.uniform(0.4, 2.0);
    let force = draw.uniform(60.0, 350.0);
    let (force_n, side, forward_m) = match draw.rng.random_range(0..3) {
        0 => (force, None, 0.0),
        1 => (-force, None, 0.0),
        _ => (force, Some(draw.side()), round3(draw.uniform(-0.15, 0.25))),
    };
    world.push.push(Push {
        span: span(at, length),
        force_n: round3(force_n),
        rise_s: round3(draw.uniform(0.03, 0.2)),
        side,
        forward_m,
        pusher_speed_mps: Some(pusher_speed(draw)),
    });
    let left = (at + length - plan.t_s).max(0.0);
    plan.hold(left + draw.uniform(0.3, 0.8));
    plan.go(0.0, 0.0, ramp_for(plan.speed_mps, 2.0));
}

fn side_hit(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let at = motion_before(draw, plan);
    let length = draw.uniform(0.08, 0.25);
    world.side_hit.push(SideHit {
        span: span(at, length),
        side: draw.side(),
        force_n: round3(draw.uniform(60.0, 400.0)),
        forward_m: round3(draw.uniform(-0.15, 0.25)),
        rise_s: round3(draw.uniform(0.005, 0.03)),
    });
    let left = (at + length - plan.t_s).max(0.0);
    plan.hold(left + draw.uniform(0.5, 1.0));
    plan.go(0.0, 0.0, ramp_for(plan.speed_mps, 2.0));
}

/// Drives at `speed_mps` towards an obstacle placed after a cruise; returns
/// the obstacle's field x.
fn approach(draw: &mut Draw, plan: &mut Plan, speed_mps: f64, robot: &RobotParams) -> f64 {
    plan.go(speed_mps, 0.0, ramp_for(speed_mps, draw.uniform(2.0, 4.0)));
    plan.hold(draw.uniform(0.3, 0.8));
    plan.bumper_x_m(robot)
}

fn wall(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let robot = RobotParams::default();
    let speed = draw.uniform(0.3, 2.5);
    let x_m = approach(draw, plan, speed, &robot);
    let contact_left_m = if draw.chance(0.5) {
        0.0
    } else {
        round3(draw.sign() * draw.uniform(0.03, 0.18))
    };
    world.wall = Some(Wall {
        x_m: round3(x_m),
        contact_left_m,
        stiffness_n_per_m: 1.0e5,
        damping_n_s_per_m: 2500.0,
    });
    plan.hold(draw.uniform(0.5, 2.0));
    plan.go(if draw.chance(0.5) { 0.0 } else { -0.5 }, 0.0, 0.3);
    plan.hold(0.6);
    plan.go(0.0, 0.0, 0.3);
}

fn still_robot(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let robot = RobotParams::default();
    let speed = draw.uniform(0.2, 2.5);
    let x_m = approach(draw, plan, speed, &robot);
    world.still_robot = Some(StillRobot {
        x_m: round3(x_m),
        mass_kg: round3(draw.uniform(15.0, 80.0)),
        resistance: round3(draw.uniform(0.05, 0.5)),
        contact_left_m: if draw.chance(0.5) {
            0.0
        } else {
            round3(draw.sign() * draw.uniform(0.03, 0.15))
        },
        stiffness_n_per_m: 1.0e5,
        damping_n_s_per_m: 2500.0,
    });
    plan.hold(draw.uniform(1.0, 2.0));
    plan.go(0.0, 0.0, 0.4);
}

fn pushed_into_wall(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let robot = RobotParams::default();
    let crawl = if draw.chance(0.5) {
        0.0
    } else {
        draw.uniform(0.1, 0.3)
    };
    plan.go(crawl, 0.0, 0.2);
    plan.hold(0.3);
    world.wall = Some(Wall {
        x_m: round3(plan.bumper_x_m(&robot) + draw.uniform(0.3, 1.0)),
        contact_left_m: 0.0,
        stiffness_n_per_m: 1.0e5,
        damping_n_s_per_m: 2500.0,
    });
    let length = draw.uniform(1.5, 2.5);
    world.push.push(Push {
        span: span(plan.t_s, length),
        force_n: round3(draw.uniform(100.0, 350.0)),
        rise_s: round3(draw.uniform(0.05, 0.2)),
        side: None,
        forward_m: 0.0,
        pusher_speed_mps: Some(pusher_speed(draw)),
    });
    plan.hold(length + 0.5);
    plan.go(0.0, 0.0, 0.2);
}

fn lift(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let cruise = draw.uniform(0.4, 1.5);
    plan.go(cruise, draw.yaw() * 0.5, ramp_for(cruise, 2.5));
    plan.hold(draw.uniform(0.5, 1.0));
    let mut at = plan.t_s;
    let length = draw.uniform(0.15, 1.0);
    match draw.rng.random_range(0..4) {
        // Cruising.
        0 => {}
        // Accelerating.
        1 => {
            at += 0.05;
            let target = draw.uniform(1.6, 2.4);
            plan.go(
                target,
                0.0,
                ramp_for(target - cruise, draw.uniform(2.0, 5.0)),
            );
        }
        // Braking.
        2 => {
            at += 0.05;
            plan.go(0.0, 0.0, ramp_for(cruise, draw.uniform(2.0, 5.0)));
        }
        // Pushed.
        _ => {
            world.push.push(Push {
                span: span(at - 0.3, length + 0.6),
                force_n: round3(draw.sign() * draw.uniform(100.0, 250.0)),
                rise_s: 0.1,
                side: None,
                forward_m: 0.0,
                pusher_speed_mps: Some(pusher_speed(draw)),
            });
        }
    }
    let wheels: Vec<Side> = if draw.chance(0.25) {
        Side::BOTH.to_vec()
    } else {
        vec![draw.side()]
    };
    for wheel in wheels {
        world.lift.push(Lift {
            span: span(at, length),
            wheel,
            rise_s: round3(draw.uniform(0.005, 0.03)),
        });
    }
    let left = (at + length - plan.t_s).max(0.0);
    plan.hold(left + draw.uniform(0.5, 1.0));
    plan.go(0.0, 0.0, ramp_for(plan.speed_mps, 2.0));
}

fn line_at(draw: &mut Draw, x_m: f64) -> Patch {
    let width = draw.uniform(0.08, 0.125);
    Patch {
        surface: Surface::Preset(SurfacePreset::LineMarking),
        x_m: Some([round3(x_m), round3(x_m + width)]),
        time_s: None,
        wheel: None,
        line: true,
    }
}

fn lines(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let count = draw.rng.random_range(1..=3);
    for _ in 0..count {
        let robot_x = |plan: &Plan| plan.x_m;
        match draw.rng.random_range(0..3) {
            // Accelerating onto the line.
            0 => {
                let from = plan.speed_mps;
                let target = draw.uniform(from + 0.5, 2.5);
                let accel = draw.uniform(3.0, 9.0);
                let ramp = ramp_for(target - from, accel);
                let x0 = robot_x(plan);
                plan.go(target, 0.0, ramp);
                let share = draw.uniform(0.2, 0.8);
                let line_x = x0 + (robot_x(plan) - x0) * share;
                world.patch.push(line_at(draw, line_x));
                plan.hold(draw.uniform(0.5, 1.0));
            }
            // Cruising over it.
            1 => {
                let cruise = draw.uniform(0.5, 2.0);
                plan.go(cruise, 0.0, ramp_for(cruise - plan.speed_mps, 2.5));
                let x0 = robot_x(plan);
                plan.hold(draw.uniform(0.6, 1.2));
                let line_x = x0 + (robot_x(plan) - x0) * draw.uniform(0.3, 0.7);
                world.patch.push(line_at(draw, line_x));
            }
            // Braking on it.
            _ => {
                let cruise = draw.uniform(1.0, 2.2);
                plan.go(cruise, 0.0, ramp_for(cruise - plan.speed_mps, 2.5));
                plan.hold(0.4);
                let x0 = robot_x(plan);
                let decel = draw.uniform(3.0, 9.0);
                plan.go(0.0, 0.0, ramp_for(cruise, decel));
                let line_x = x0 + (robot_x(plan) - x0) * draw.uniform(0.1, 0.6);
                world.patch.push(line_at(draw, line_x));
                plan.hold(0.6);
            }
        }
    }
    plan.go(0.0, 0.0, ramp_for(plan.speed_mps, 2.0));
}

fn patch(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let surface = if draw.chance(0.5) {
        Surface::Preset(SurfacePreset::VinylTape)
    } else {
        Surface::Custom(Burckhardt {
            c1: round3(draw.uniform(0.3, 0.6)),
            c2: round3(draw.uniform(20.0, 60.0)),
            c3: round3(draw.uniform(0.1, 0.2)),
        })
    };
    let cruise = draw.uniform(0.3, 1.0);
    plan.go(cruise, 0.0, ramp_for(cruise, 2.5));
    plan.hold(0.4);
    let x0 = plan.x_m;
    let target = draw.uniform(1.5, 2.5);
    plan.go(
        target,
        0.0,
        ramp_for(target - cruise, draw.uniform(3.0, 8.0)),
    );
    let start = x0 + (plan.x_m - x0) * draw.uniform(0.1, 0.6);
    let length = draw.uniform(0.2, 1.5);
    world.patch.push(Patch {
        surface,
        x_m: Some([round3(start), round3(start + length)]),
        time_s: None,
        wheel: Some(draw.side()),
        line: false,
    });
    plan.hold(draw.uniform(0.8, 1.5));
    plan.go(0.0, 0.0, ramp_for(target, draw.uniform(2.0, 6.0)));
}

fn uneven(draw: &mut Draw, plan: &mut Plan, world: &mut World) {
    let cruise = draw.uniform(0.3, 2.0);
    plan.go(cruise, 0.0, ramp_for(cruise, 2.5));
    plan.hold(0.5);
    let start = plan.x_m + cruise * draw.uniform(0.2, 0.6);
    let length = draw.uniform(0.5, 2.5);
    world.uneven.push(Uneven {
        wheel: draw.side(),
        x_m: [round3(start), round3(start + length)],
        amplitude: round3(draw.uniform(0.15, 0.6)),
        height_m: 0.003,
        wavelength_m: 0.07,
    });
    plan.hold((start + length - plan.x_m).max(0.0) / cruise + draw.uniform(0.3, 0.8));
    plan.go(0.0, 0.0, ramp_for(cruise, 2.0));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_splits_never_share_a_seed() {
        for base in [1, 2, 7] {
            for index in 0..1000 {
                assert_eq!(scenario_seed(Split::Train, base, index) % 2, 0);
                assert_eq!(scenario_seed(Split::Test, base, index) % 2, 1);
            }
        }
        assert_ne!(
            scenario_seed(Split::Test, 1, 0),
            scenario_seed(Split::Test, 2, 0)
        );
    }

    #[test]
    fn generated_scenarios_are_valid_reproducible_and_read_back_from_toml() {
        let a = scenarios(Split::Train, 3, 60);
        assert_eq!(a, scenarios(Split::Train, 3, 60));
        for scenario in &a {
            scenario.validate().expect("valid");
            let text = scenario.to_toml().expect("writes");
            let back = Scenario::from_toml(&text).expect("reads back");
            assert_eq!(&back, scenario, "{text}");
        }
        assert_ne!(a, scenarios(Split::Test, 3, 60));
    }

    #[test]
    fn the_readme_gives_every_familys_share() {
        let readme = include_str!("../README.md");
        for (family, share) in FAMILIES {
            let row = format!("| `{}` | {share} % |", family.name());
            assert!(readme.contains(&row), "sim/README.md lacks {row}");
        }
    }

    #[test]
    fn every_family_comes_up_in_its_share() {
        let all = scenarios(Split::Train, 1, 2000);
        for (family, share) in FAMILIES {
            let n = all
                .iter()
                .filter(|s| s.name.ends_with(&format!("-{}", family.name())))
                .count();
            let expected = 20.0 * f64::from(share);
            assert!(
                (n as f64 - expected).abs() < 4.0 * expected.sqrt() + 5.0,
                "{} came {n} times, expected about {expected}",
                family.name()
            );
        }
    }
}
