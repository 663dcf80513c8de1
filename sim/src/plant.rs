//! The plant: a planar differential chassis on two driven wheels and castors,
//! each wheel driven by a DC motor through a gearbox, with friction from the
//! surface under each wheel and normal loads that shift with acceleration,
//! the movable mass and side hits. Integrated at the physics rate.
//!
//! The chassis keeps to its wheels sideways (no lateral skid): a side hit acts
//! through the roll load transfer and its yaw moment. The wheel's contact is
//! stiff at low speed, so each wheel's speed is advanced semi-implicitly in
//! its friction force; motor current follows the exact solution of its RL
//! circuit over a step.

use crate::friction::{Burckhardt, Surface, contact_force_n, slip_ratio};
use crate::params::{GRAVITY, RobotParams};
use crate::world::{Side, SideForce, World};

/// Speed scale of the rolling-resistance regularisation, m/s.
const ROLLING_REGULARISATION_MPS: f64 = 0.02;
/// Time constant of the pitch response that drives weight transfer, s (suspension and tyre compliance).
const WEIGHT_TRANSFER_TAU_S: f64 = 0.02;
/// Friction coefficient of a bumper on a wall or another robot.
const FACE_FRICTION: f64 = 0.5;
/// Sliding speed scale of that friction's regularisation, m/s.
const FACE_SLIDE_MPS: f64 = 0.01;
/// Wheel speed step of the numerical friction derivative, m/s.
const FRICTION_DERIVATIVE_STEP_MPS: f64 = 1e-5;

/// One driven wheel's state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelState {
    /// Motor current, A.
    pub current_a: f64,
    /// Wheel angular speed, rad/s.
    pub omega_rad_s: f64,
    /// Wheel angle, rad (unbounded; the encoder counts it).
    pub angle_rad: f64,
    /// Voltage applied by the H-bridge, V.
    pub voltage_v: f64,
}

/// What one wheel's contact did over the last step: the ground truth.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactTruth {
    /// Normal force, N.
    pub normal_n: f64,
    /// Longitudinal force of the ground on the wheel, forward positive, N.
    pub force_n: f64,
    /// Wheel surface speed, m/s.
    pub wheel_mps: f64,
    /// Ground speed at the contact point, m/s.
    pub ground_mps: f64,
    /// Signed slip ratio (positive: the wheel overruns the ground).
    pub slip_ratio: f64,
    /// Peak slip ratio of the surface under the wheel.
    pub peak_slip: f64,
    /// Peak friction coefficient of the surface under the wheel.
    pub peak_mu: f64,
    /// The surface under the wheel.
    pub surface: Surface,
    /// Friction coefficient in use, |force| / normal.
    pub mu: f64,
    /// True gradient dmu/dlambda at the present slip.
    pub mu_gradient: f64,
    /// Whether the wheel is on a field line.
    pub on_line: bool,
    /// Whether the wheel is on uneven ground.
    pub on_uneven: bool,
    /// Field x of the contact point, m.
    pub x_m: f64,
}

/// External forces on the chassis over the last step, N.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExternalForces {
    /// Push along the robot's forward axis.
    pub push_n: f64,
    /// Wall contact force magnitude.
    pub wall_n: f64,
    /// Contact force magnitude with the still robot.
    pub robot_n: f64,
    /// Side hits and pushes together, towards the right.
    pub side_n: f64,
    /// Side hits alone.
    pub side_hit: SideForce,
    /// Pushes from the side alone.
    pub side_push: SideForce,
    /// Speed at which the bumper closes on the wall, m/s.
    pub wall_closing_mps: f64,
    /// Speed at which the bumper closes on the still robot, m/s.
    pub robot_closing_mps: f64,
    /// How far the still robot has been moved from where it stood, m.
    pub robot_moved_m: f64,
}

/// The chassis state in the field frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChassisState {
    /// Field x of the driven axle's centre, m.
    pub x_m: f64,
    /// Field y, m.
    pub y_m: f64,
    /// Heading from +x, rad.
    pub heading_rad: f64,
    /// Forward speed, m/s.
    pub speed_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
    /// Forward acceleration, low-passed for weight transfer, m/s^2.
    pub accel_mps2: f64,
}

/// The arm that carries the movable mass: where it is and where it goes.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct ArmState {
    /// Angle from centre, rad (positive toward the right wheel).
    angle_rad: f64,
    /// Angle it turns to, rad.
    target_rad: f64,
}

/// The still robot's motion along x.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyState {
    /// Field x of its face, m.
    pub x_m: f64,
    /// Speed along x, m/s.
    pub speed_mps: f64,
}

/// The simulated robot and the bodies it touches.
#[derive(Debug, Clone)]
pub struct Plant {
    params: RobotParams,
    base_surface: Surface,
    chassis: ChassisState,
    wheels: [WheelState; 2],
    contacts: [ContactTruth; 2],
    forces: ExternalForces,
    other: Option<BodyState>,
    arm: ArmState,
    t_s: f64,
}

impl Plant {
    /// A robot at rest at the field origin on `base_surface`.
    pub fn new(params: &RobotParams, base_surface: Surface, world: &World) -> Self {
        Self {
            params: *params,
            base_surface,
            chassis: ChassisState::default(),
            wheels: [WheelState::default(); 2],
            contacts: [ContactTruth::default(); 2],
            forces: ExternalForces::default(),
            other: world.still_robot.map(|o| BodyState {
                x_m: o.x_m,
                speed_mps: 0.0,
            }),
            arm: ArmState::default(),
            t_s: 0.0,
        }
    }

    /// Parameters in use.
    pub fn params(&self) -> &RobotParams {
        &self.params
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Chassis state.
    pub fn chassis(&self) -> &ChassisState {
        &self.chassis
    }

    /// A wheel's state.
    pub fn wheel(&self, side: Side) -> &WheelState {
        &self.wheels[side.index()]
    }

    /// A wheel's contact over the last step.
    pub fn contact(&self, side: Side) -> &ContactTruth {
        &self.contacts[side.index()]
    }

    /// External forces over the last step.
    pub fn external_forces(&self) -> &ExternalForces {
        &self.forces
    }

    /// The still robot, if the world has one.
    pub fn other_robot(&self) -> Option<&BodyState> {
        self.other.as_ref()
    }

    /// Sends the arm toward putting the movable mass `left_m` left of the
    /// centre line (as far as its length and angle limit reach).
    pub fn set_movable_mass(&mut self, left_m: f64) {
        let length = self.params.chassis.arm_length_m;
        if length > 0.0 {
            self.command_arm(-(left_m / length).clamp(-1.0, 1.0).asin());
        }
    }

    /// Sends the arm toward `angle_rad` (positive toward the right wheel);
    /// it gets there at its actuator's rate, within its angle limit.
    pub fn command_arm(&mut self, angle_rad: f64) {
        let limit = self.params.chassis.arm_max_angle_rad;
        if angle_rad.is_finite() {
            self.arm.target_rad = angle_rad.clamp(-limit, limit);
        }
    }

    /// How far the movable mass sits left of the centre line, m.
    fn movable_left_m(&self) -> f64 {
        -self.params.chassis.arm_length_m * self.arm.angle_rad.sin()
    }

    /// Total kinetic energy of chassis, wheels and rotors, J.
    pub fn kinetic_energy_j(&self) -> f64 {
        let c = &self.params.chassis;
        let chassis = 0.5 * c.mass_kg * self.chassis.speed_mps.powi(2)
            + 0.5 * c.yaw_inertia_kg_m2 * self.chassis.yaw_rate_rad_s.powi(2);
        let j = self.params.axle_inertia_kg_m2();
        let wheels: f64 = self
            .wheels
            .iter()
            .map(|w| 0.5 * j * w.omega_rad_s.powi(2))
            .sum();
        chassis + wheels
    }

    /// Normal loads on the driven wheels, N, before lifts and bumps.
    fn axle_loads(&self, side_force_n: f64) -> [f64; 2] {
        let c = &self.params.chassis;
        let axle = c.mass_kg
            * (GRAVITY * (c.castor_offset_m - c.cg_forward_m)
                + self.chassis.accel_mps2 * c.cg_height_m)
            / c.castor_offset_m;
        let cg_left = c.cg_left_m + c.movable_mass_kg * self.movable_left_m() / c.mass_kg;
        let lateral = axle * cg_left / c.track_width_m;
        let roll = side_force_n * c.side_hit_height_m / c.track_width_m;
        let left = (axle / 2.0 + lateral - roll).max(0.0);
        let right = (axle / 2.0 - lateral + roll).max(0.0);
        [left, right]
    }

    /// Advances the plant by `dt_s` with the H-bridges applying `voltages_v`.
    pub fn step(&mut self, world: &World, voltages_v: [f64; 2], dt_s: f64) {
        let c = self.params.chassis;
        let max_step = c.arm_rate_rad_s * dt_s;
        self.arm.angle_rad += (self.arm.target_rad - self.arm.angle_rad).clamp(-max_step, max_step);
        let t_s = self.t_s;
        let side_hit = world.side_hits(t_s);
        let side_push = world.side_push(t_s);
        let side_n = side_hit.force_n + side_push.force_n;
        let side_moment_nm = side_hit.moment_nm + side_push.moment_nm;
        let loads = self.axle_loads(side_n);
        let half_track = c.track_width_m / 2.0;
        let heading = self.chassis.heading_rad.sin_cos();

        let mut ground_n = [0.0; 2];
        for side in Side::BOTH {
            let i = side.index();
            let (wheel_n, bump_n) =
                self.advance_wheel(world, side, (loads[i], voltages_v[i]), heading, dt_s);
            ground_n[i] = wheel_n + bump_n;
        }

        let push_n = world.push_force_n(t_s, self.chassis.speed_mps);
        let (wall_n, wall_fx, wall_moment) = self.wall_contact(world);
        let robot_closing_mps = self.robot_closing_mps();
        let wall_closing_mps = self.bumper_point(0.0).1[0];
        let (robot_n, robot_fx, robot_moment) = self.robot_contact(world, dt_s);
        let rolling = c.rolling_resistance
            * c.mass_kg
            * GRAVITY
            * (self.chassis.speed_mps / ROLLING_REGULARISATION_MPS).tanh();
        let forward_n = ground_n[0] + ground_n[1] + push_n + wall_fx + robot_fx - rolling;
        let yaw_nm =
            (ground_n[1] - ground_n[0]) * half_track + side_moment_nm + wall_moment + robot_moment;
        self.advance_chassis(forward_n, yaw_nm, heading, dt_s);
        self.forces = ExternalForces {
            push_n,
            wall_n,
            robot_n,
            side_n,
            side_hit,
            side_push,
            wall_closing_mps,
            robot_closing_mps,
            robot_moved_m: match (world.still_robot, self.other) {
                (Some(spec), Some(body)) => body.x_m - spec.x_m,
                _ => 0.0,
            },
        };
        self.t_s += dt_s;
    }

    /// Advances one wheel on its contact with `load_n` on its axle and the
    /// H-bridge applying `voltage_v`, the chassis heading at `(sin, cos)`;
    /// records the contact's truth and returns the ground's force on the
    /// wheel and the slope's push on the axle, N.
    fn advance_wheel(
        &mut self,
        world: &World,
        side: Side,
        (load_n, voltage_v): (f64, f64),
        (sin, cos): (f64, f64),
        dt_s: f64,
    ) -> (f64, f64) {
        let p = self.params;
        let r = p.drive.wheel_radius_m;
        let t_s = self.t_s;
        let i = side.index();
        let half_track = p.chassis.track_width_m / 2.0;
        let lateral = if side == Side::Left {
            half_track
        } else {
            -half_track
        };
        let contact_x = self.chassis.x_m - sin * lateral;
        let ground_mps = self.chassis.speed_mps - self.chassis.yaw_rate_rad_s * lateral;
        let (bump, slope, on_uneven) = world.unevenness(side, contact_x);
        let normal_n = load_n * world.load_share(side, t_s) * bump;
        // The tilted normal force of a slope acts on the axle along the path.
        let bump_n = -normal_n * slope * cos;
        let (surface, on_line) = world.surface_at(&self.base_surface, side, contact_x, t_s);
        let curve = surface.curve();

        let wheel = &mut self.wheels[i];
        wheel.voltage_v = voltage_v.clamp(-p.motor.supply_voltage_v, p.motor.supply_voltage_v);
        let wheel_mps = wheel.omega_rad_s * r;
        let force_n = advance_axle(wheel, &p, (&curve, normal_n, ground_mps), dt_s);

        let lambda = slip_ratio(wheel_mps, ground_mps);
        self.contacts[i] = ContactTruth {
            normal_n,
            force_n,
            wheel_mps,
            ground_mps,
            slip_ratio: lambda,
            peak_slip: curve.peak_slip(),
            peak_mu: curve.peak_mu(),
            surface,
            mu: if normal_n > 0.0 {
                force_n.abs() / normal_n
            } else {
                0.0
            },
            mu_gradient: curve.gradient(lambda.abs()),
            on_line,
            on_uneven,
            x_m: contact_x,
        };
        (force_n, bump_n)
    }

    /// Moves the chassis on under `forward_n` and `yaw_nm`, heading at
    /// `(sin, cos)` over the step.
    fn advance_chassis(&mut self, forward_n: f64, yaw_nm: f64, (sin, cos): (f64, f64), dt_s: f64) {
        let c = self.params.chassis;
        let accel = forward_n / c.mass_kg;
        let ch = &mut self.chassis;
        ch.speed_mps += accel * dt_s;
        ch.yaw_rate_rad_s += yaw_nm / c.yaw_inertia_kg_m2 * dt_s;
        ch.x_m += ch.speed_mps * cos * dt_s;
        ch.y_m += ch.speed_mps * sin * dt_s;
        ch.heading_rad += ch.yaw_rate_rad_s * dt_s;
        ch.accel_mps2 += (accel - ch.accel_mps2) * dt_s / (WEIGHT_TRANSFER_TAU_S + dt_s);
    }

    /// Contact point of the bumper `left_m` left of the centre line: its
    /// field x, its field velocity, and its lever arm in the field frame.
    fn bumper_point(&self, left_m: f64) -> (f64, [f64; 2], [f64; 2]) {
        let ch = &self.chassis;
        let (sin, cos) = ch.heading_rad.sin_cos();
        let forward = self.params.chassis.bumper_forward_m;
        let arm = [cos * forward - sin * left_m, sin * forward + cos * left_m];
        let velocity = [
            ch.speed_mps * cos - ch.yaw_rate_rad_s * arm[1],
            ch.speed_mps * sin + ch.yaw_rate_rad_s * arm[0],
        ];
        (ch.x_m + arm[0], velocity, arm)
    }

    /// Force of a spring-damper contact on the bumper against a face at
    /// `face_x` moving at `face_vx`, pushing back along -x, with friction
    /// along the face: normal magnitude, forward component and yaw moment.
    fn face_contact(
        &self,
        left_m: f64,
        face_x: f64,
        face_vx: f64,
        stiffness: f64,
        damping: f64,
    ) -> (f64, f64, f64) {
        let (x, velocity, arm) = self.bumper_point(left_m);
        let penetration = x - face_x;
        if penetration <= 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let magnitude = (stiffness * penetration + damping * (velocity[0] - face_vx)).max(0.0);
        let fx = -magnitude;
        // Bumper friction resists sliding along the face.
        let fy = -FACE_FRICTION * magnitude * (velocity[1] / FACE_SLIDE_MPS).tanh();
        let (sin, cos) = self.chassis.heading_rad.sin_cos();
        let forward = fx * cos + fy * sin;
        let moment = arm[0] * fy - arm[1] * fx;
        (magnitude, forward, moment)
    }

    fn wall_contact(&self, world: &World) -> (f64, f64, f64) {
        world.wall.map_or((0.0, 0.0, 0.0), |wall| {
            self.face_contact(
                wall.contact_left_m,
                wall.x_m,
                0.0,
                wall.stiffness_n_per_m,
                wall.damping_n_s_per_m,
            )
        })
    }

    fn robot_closing_mps(&self) -> f64 {
        self.other
            .map_or(0.0, |body| self.bumper_point(0.0).1[0] - body.speed_mps)
    }

    fn robot_contact(&mut self, world: &World, dt_s: f64) -> (f64, f64, f64) {
        let (Some(spec), Some(body)) = (world.still_robot, self.other) else {
            return (0.0, 0.0, 0.0);
        };
        let contact = self.face_contact(
            spec.contact_left_m,
            body.x_m,
            body.speed_mps,
            spec.stiffness_n_per_m,
            spec.damping_n_s_per_m,
        );
        let resistance = spec.resistance
            * spec.mass_kg
            * GRAVITY
            * (body.speed_mps / ROLLING_REGULARISATION_MPS).tanh();
        let mut next = body;
        next.speed_mps += (contact.0 - resistance) / spec.mass_kg * dt_s;
        next.x_m += next.speed_mps * dt_s;
        self.other = Some(next);
        contact
    }
}

/// Advances one wheel's current and axle by `dt_s` on its contact (the
/// surface's curve, the normal force and the ground speed under it);
/// returns the contact force the step used, so the chassis gets the same
/// and momentum is kept.
fn advance_axle(
    wheel: &mut WheelState,
    p: &RobotParams,
    (curve, normal_n, ground_mps): (&Burckhardt, f64, f64),
    dt_s: f64,
) -> f64 {
    let r = p.drive.wheel_radius_m;
    let g = p.drive.gear_ratio;
    let j_axle = p.axle_inertia_kg_m2();
    advance_current(wheel, p, dt_s);
    let wheel_mps = wheel.omega_rad_s * r;
    let force_n = contact_force_n(curve, normal_n, wheel_mps, ground_mps);
    let stiffness = friction_stiffness(curve, normal_n, wheel_mps, ground_mps);
    let motor_torque =
        p.drive.gear_efficiency * g * p.motor.torque_constant_nm_per_a * wheel.current_a;
    let drag = p.motor.viscous_friction_nm_s * g * g * wheel.omega_rad_s;
    let net = motor_torque - force_n * r - drag;
    // Semi-implicit in the friction force: stable however stiff the contact.
    let damping = (stiffness * r * r).max(0.0);
    let d_omega = dt_s * net / j_axle / (1.0 + dt_s * damping / j_axle);
    wheel.omega_rad_s += d_omega;
    wheel.angle_rad += wheel.omega_rad_s * dt_s;
    force_n + stiffness.max(0.0) * d_omega * r
}

/// Exact RL response over `dt_s` with the back-EMF held.
fn advance_current(wheel: &mut WheelState, p: &RobotParams, dt_s: f64) {
    let back_emf = p.motor.torque_constant_nm_per_a * p.drive.gear_ratio * wheel.omega_rad_s;
    let steady_a = (wheel.voltage_v - back_emf) / p.motor.resistance_ohm;
    let decay = (-dt_s * p.motor.resistance_ohm / p.motor.inductance_h).exp();
    wheel.current_a = steady_a + (wheel.current_a - steady_a) * decay;
}

/// d(force)/d(wheel speed) of the contact, N s/m.
fn friction_stiffness(curve: &Burckhardt, normal_n: f64, wheel_mps: f64, ground_mps: f64) -> f64 {
    let h = FRICTION_DERIVATIVE_STEP_MPS;
    (contact_force_n(curve, normal_n, wheel_mps + h, ground_mps)
        - contact_force_n(curve, normal_n, wheel_mps - h, ground_mps))
        / (2.0 * h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Push, Span, Wall};

    fn run(plant: &mut Plant, world: &World, volts: [f64; 2], seconds: f64) {
        let dt = 1.0 / plant.params().integration_hz;
        for _ in 0..(seconds / dt).round() as usize {
            plant.step(world, volts, dt);
        }
    }

    fn params() -> RobotParams {
        RobotParams::default()
    }

    #[test]
    fn at_rest_it_stays_at_rest() {
        let world = World::default();
        let mut plant = Plant::new(&params(), Surface::default(), &world);
        run(&mut plant, &world, [0.0, 0.0], 1.0);
        assert!(plant.chassis().speed_mps.abs() < 1e-9);
        assert!(plant.kinetic_energy_j() < 1e-12);
        let load = plant.contact(Side::Left).normal_n;
        assert!((load - params().static_wheel_load_n()).abs() < 1e-6);
    }

    #[test]
    fn coasting_loses_energy_and_never_gains_it() {
        let world = World::default();
        let mut plant = Plant::new(&params(), Surface::default(), &world);
        run(&mut plant, &world, [12.0, 12.0], 1.0);
        let speed = plant.chassis().speed_mps;
        assert!(speed > 0.8, "drove to {speed}");
        // Open the bridges: no voltage source, current decays through the
        // diodes; model as no drive by applying the back-EMF.
        let dt = 1.0 / plant.params().integration_hz;
        let mut energy = plant.kinetic_energy_j();
        for _ in 0..20_000 {
            let back_emf: Vec<f64> = Side::BOTH
                .iter()
                .map(|s| {
                    plant.wheel(*s).omega_rad_s
                        * plant.params().drive.gear_ratio
                        * plant.params().motor.torque_constant_nm_per_a
                })
                .collect();
            plant.step(&world, [back_emf[0], back_emf[1]], dt);
            let now = plant.kinetic_energy_j();
            assert!(now <= energy + 1e-9, "energy rose from {energy} to {now}");
            energy = now;
        }
        // Rolling resistance of 2 % brings 1 m/s to rest in about 5 s.
        assert!(plant.chassis().speed_mps < speed);
        assert!(plant.chassis().speed_mps >= -1e-6);
    }

    #[test]
    fn a_constant_push_accelerates_the_free_robot_by_f_over_m() {
        let mut p = params();
        p.chassis.rolling_resistance = 0.0;
        let world = World {
            push: vec![Push {
                span: Span {
                    from_s: 0.0,
                    to_s: 10.0,
                },
                force_n: 90.0,
                rise_s: 0.0,
                side: None,
                forward_m: 0.0,
                pusher_speed_mps: None,
            }],
            ..World::default()
        };
        let mut plant = Plant::new(&p, Surface::default(), &world);
        let back_emf_run = |plant: &mut Plant| {
            let dt = 1.0 / plant.params().integration_hz;
            for _ in 0..10_000 {
                let k =
                    plant.params().drive.gear_ratio * plant.params().motor.torque_constant_nm_per_a;
                let v = [
                    plant.wheel(Side::Left).omega_rad_s * k,
                    plant.wheel(Side::Right).omega_rad_s * k,
                ];
                plant.step(&world, v, dt);
            }
        };
        back_emf_run(&mut plant);
        // Momentum: the push's impulse over 0.5 s goes into chassis and wheels.
        let j = p.axle_inertia_kg_m2();
        let r = p.drive.wheel_radius_m;
        let effective_mass = p.chassis.mass_kg + 2.0 * j / (r * r);
        let expected = 90.0 * 0.5 / effective_mass;
        let speed = plant.chassis().speed_mps;
        assert!(
            (speed - expected).abs() < 0.02 * expected,
            "{speed} vs {expected}"
        );
        // The wheels roll with the ground: no slip under a gentle push.
        assert!(plant.contact(Side::Left).slip_ratio.abs() < 0.02);
    }

    #[test]
    fn a_wall_stops_the_robot_and_pushes_back() {
        let world = World {
            wall: Some(Wall {
                x_m: 0.6,
                contact_left_m: 0.0,
                stiffness_n_per_m: 1.0e5,
                damping_n_s_per_m: 1000.0,
            }),
            ..World::default()
        };
        let mut plant = Plant::new(&params(), Surface::default(), &world);
        let mut peak_force: f64 = 0.0;
        let dt = 1.0 / plant.params().integration_hz;
        for _ in 0..40_000 {
            plant.step(&world, [8.0, 8.0], dt);
            peak_force = peak_force.max(plant.external_forces().wall_n);
        }
        let bumper = plant.chassis().x_m + plant.params().chassis.bumper_forward_m;
        assert!(bumper > 0.6 && bumper < 0.61, "bumper at {bumper}");
        assert!(plant.chassis().speed_mps.abs() < 0.01);
        assert!(peak_force > 100.0);
        // Held against the wall, the wheels still drive: the wall pushes back.
        assert!(plant.external_forces().wall_n > 50.0);
    }

    #[test]
    fn a_hard_start_spins_the_wheels_past_the_peak() {
        let world = World::default();
        let mut plant = Plant::new(&params(), Surface::default(), &world);
        run(&mut plant, &world, [24.0, 24.0], 0.05);
        let contact = plant.contact(Side::Left);
        assert!(
            contact.slip_ratio > contact.peak_slip,
            "slip {} peak {}",
            contact.slip_ratio,
            contact.peak_slip
        );
    }
}
