//! Robot-level motion control on the main computer (DATCOS sec. 3 and
//! 4.11): differential-drive kinematics, odometry from the wheels, and the
//! reactions to the events the nodes hand to the robot level: a lifted
//! wheel degrades odometry (its motor is already stopped by its node),
//! persistent blocking backs the robot off, and a push is yielded to.

use datcos_core::events::{EventKind, Level, Phase, WheelEvent};

/// How long the robot backs off from persistent blocking, s.
pub const BACK_OFF_S: f64 = 0.5;
/// Speed at which it backs off, m/s.
pub const BACK_OFF_MPS: f64 = 0.3;

/// A body motion command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyCommand {
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s (positive turns left).
    pub yaw_rate_rad_s: f64,
}

/// A teleop command that holds for its time, then gives way to the script.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TeleopHold {
    held: Option<(BodyCommand, u64)>,
}

impl TeleopHold {
    /// Drives by `command` from `now_ms` for `hold_ms`.
    pub fn hold(&mut self, command: BodyCommand, now_ms: u64, hold_ms: u32) {
        self.held = Some((command, now_ms + u64::from(hold_ms)));
    }

    /// What drives the robot at `now_ms`: the held command, or `script`
    /// once it ran out.
    pub fn command(&mut self, script: BodyCommand, now_ms: u64) -> BodyCommand {
        match self.held {
            Some((command, until_ms)) if now_ms < until_ms => command,
            _ => {
                self.held = None;
                script
            }
        }
    }

    /// Whether a teleop command holds now.
    pub fn active(&self) -> bool {
        self.held.is_some()
    }
}

/// The robot's pose from its wheels.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Field x, m.
    pub x_m: f64,
    /// Field y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub heading_rad: f64,
    /// Distance driven while odometry was degraded, m: an estimate of the
    /// error it may carry.
    pub degraded_m: f64,
}

/// Why the robot is not following its command as given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reaction {
    /// Following the command.
    None,
    /// Backing off from an obstacle.
    BackingOff,
    /// Yielding to a push: no drive against it.
    Yielding,
}

impl Reaction {
    /// Its name in health messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::BackingOff => "backing_off",
            Self::Yielding => "yielding",
        }
    }
}

/// Kinematics, odometry and the reactions to robot-level events.
#[derive(Debug, Clone)]
pub struct MotionControl {
    track_width_m: f64,
    odometry: Odometry,
    lifted: [bool; 2],
    pushed: [bool; 2],
    back_off_left_s: f64,
}

impl MotionControl {
    /// Motion control of a robot whose driven wheels are `track_width_m` apart.
    pub fn new(track_width_m: f64) -> Self {
        Self {
            track_width_m,
            odometry: Odometry::default(),
            lifted: [false; 2],
            pushed: [false; 2],
            back_off_left_s: 0.0,
        }
    }

    /// Wheel references (left, right) for a body command, m/s.
    pub fn wheel_refs(&self, command: BodyCommand) -> [f64; 2] {
        let turn = command.yaw_rate_rad_s * self.track_width_m / 2.0;
        [command.speed_mps - turn, command.speed_mps + turn]
    }

    /// Takes one node's event (`wheel` 0 left, 1 right).
    pub fn on_event(&mut self, wheel: usize, event: &WheelEvent) {
        if wheel > 1 {
            return;
        }
        let slot = wheel;
        let started = event.phase == Phase::Start;
        match event.kind {
            EventKind::WheelLifted => self.lifted[slot] = started,
            EventKind::Pushed => self.pushed[slot] = started,
            EventKind::Blocking if started && event.level == Level::Global => {
                self.back_off_left_s = BACK_OFF_S;
            }
            _ => {}
        }
    }

    /// What the robot is doing about its events now.
    pub fn reaction(&self) -> Reaction {
        if self.back_off_left_s > 0.0 {
            Reaction::BackingOff
        } else if self.pushed.iter().any(|p| *p) {
            Reaction::Yielding
        } else {
            Reaction::None
        }
    }

    /// Whether odometry is degraded now (a wheel off the ground).
    pub fn odometry_degraded(&self) -> bool {
        self.lifted.iter().any(|l| *l)
    }

    /// The pose so far.
    pub fn odometry(&self) -> &Odometry {
        &self.odometry
    }

    /// One control period: integrates odometry from the measured wheel
    /// speeds and returns the wheel references for `command` after the
    /// reactions.
    pub fn step(
        &mut self,
        command: BodyCommand,
        wheel_speeds_mps: [f64; 2],
        dt_s: f64,
    ) -> [f64; 2] {
        let [left, right] = wheel_speeds_mps;
        let speed = 0.5 * (left + right);
        let yaw_rate = (right - left) / self.track_width_m;
        let o = &mut self.odometry;
        let mid_heading = o.heading_rad + 0.5 * yaw_rate * dt_s;
        o.x_m += speed * mid_heading.cos() * dt_s;
        o.y_m += speed * mid_heading.sin() * dt_s;
        o.heading_rad += yaw_rate * dt_s;
        if self.lifted.iter().any(|l| *l) {
            o.degraded_m += speed.abs() * dt_s;
        }
        let reaction = self.reaction();
        self.back_off_left_s = (self.back_off_left_s - dt_s).max(0.0);
        match reaction {
            Reaction::BackingOff => {
                let away = -command.speed_mps.signum() * BACK_OFF_MPS;
                self.wheel_refs(BodyCommand {
                    speed_mps: away,
                    yaw_rate_rad_s: 0.0,
                })
            }
            // Yield: do not drive against the push, hold no speed of our own.
            Reaction::Yielding => [0.0, 0.0],
            Reaction::None => self.wheel_refs(command),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use datcos_core::events::Action;

    fn event(kind: EventKind, phase: Phase, level: Level) -> WheelEvent {
        WheelEvent {
            kind,
            phase,
            level,
            action: Action::None,
            severity: 0.5,
            duration_ms: 0.0,
        }
    }

    #[test]
    fn kinematics_split_a_turn() {
        let motion = MotionControl::new(0.4);
        let [l, r] = motion.wheel_refs(BodyCommand {
            speed_mps: 1.0,
            yaw_rate_rad_s: 1.0,
        });
        assert!((l - 0.8).abs() < 1e-12 && (r - 1.2).abs() < 1e-12);
    }

    #[test]
    fn odometry_drives_a_quarter_circle() {
        let mut motion = MotionControl::new(0.4);
        // 1 m/s at 1 rad/s for pi/2 s: a quarter circle of radius 1 m.
        let steps = 15_708;
        for _ in 0..steps {
            motion.step(BodyCommand::default(), [0.8, 1.2], 1e-4);
        }
        let o = motion.odometry();
        assert!(
            (o.x_m - 1.0).abs() < 1e-3 && (o.y_m - 1.0).abs() < 1e-3,
            "{o:?}"
        );
        assert!((o.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-3);
        assert_eq!(o.degraded_m, 0.0);
    }

    #[test]
    fn a_lifted_wheel_degrades_odometry_until_it_lands() {
        let mut motion = MotionControl::new(0.4);
        motion.on_event(
            0,
            &event(EventKind::WheelLifted, Phase::Start, Level::Global),
        );
        assert!(motion.odometry_degraded());
        for _ in 0..100 {
            motion.step(BodyCommand::default(), [1.0, 1.0], 0.01);
        }
        assert!((motion.odometry().degraded_m - 1.0).abs() < 1e-9);
        motion.on_event(0, &event(EventKind::WheelLifted, Phase::End, Level::Global));
        assert!(!motion.odometry_degraded());
    }

    #[test]
    fn persistent_blocking_backs_off_then_the_command_resumes() {
        let mut motion = MotionControl::new(0.4);
        let forward = BodyCommand {
            speed_mps: 1.0,
            yaw_rate_rad_s: 0.0,
        };
        // Local blocking is the node's business.
        motion.on_event(1, &event(EventKind::Blocking, Phase::Start, Level::Local));
        assert_eq!(motion.step(forward, [0.0, 0.0], 0.01), [1.0, 1.0]);
        motion.on_event(1, &event(EventKind::Blocking, Phase::Start, Level::Global));
        assert_eq!(motion.reaction(), Reaction::BackingOff);
        assert_eq!(
            motion.step(forward, [0.0, 0.0], 0.01),
            [-BACK_OFF_MPS, -BACK_OFF_MPS]
        );
        for _ in 0..60 {
            motion.step(forward, [0.0, 0.0], 0.01);
        }
        assert_eq!(motion.reaction(), Reaction::None);
        assert_eq!(motion.step(forward, [0.0, 0.0], 0.01), [1.0, 1.0]);
    }

    #[test]
    fn a_push_is_yielded_to_while_it_lasts() {
        let mut motion = MotionControl::new(0.4);
        let forward = BodyCommand {
            speed_mps: 0.6,
            yaw_rate_rad_s: 0.0,
        };
        motion.on_event(0, &event(EventKind::Pushed, Phase::Start, Level::Global));
        assert_eq!(motion.step(forward, [0.6, 0.6], 0.01), [0.0, 0.0]);
        motion.on_event(0, &event(EventKind::Pushed, Phase::End, Level::Global));
        assert_eq!(motion.step(forward, [0.6, 0.6], 0.01), [0.6, 0.6]);
    }
}
