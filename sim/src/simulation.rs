//! One scenario in motion: the plant integrated at the physics rate between
//! 1 kHz sensor samples, the H-bridge voltages held in between (as the
//! node's PWM holds its duty), and the ground truth of each sample.

use datcos_core::config::WheelConfig;

use crate::params::RobotParams;
use crate::plant::{ChassisState, ContactTruth, ExternalForces, Plant};
use crate::scenario::{Scenario, ScenarioError};
use crate::sensors::{NodeReading, PoseReading, Sensors};
use crate::world::Side;

/// What the physics did up to a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhysicsTruth {
    /// Each wheel's contact.
    pub contacts: [ContactTruth; 2],
    /// External forces on the chassis.
    pub forces: ExternalForces,
    /// The chassis.
    pub chassis: ChassisState,
}

/// One 1 kHz sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// Milliseconds since the start.
    pub t_ms: u64,
    /// Both nodes' sensors.
    pub nodes: [NodeReading; 2],
    /// The external tracker's frame, when one is due.
    pub pose: Option<PoseReading>,
    /// The script's wheel references now, m/s.
    pub references_mps: [f32; 2],
    /// Ground truth.
    pub truth: PhysicsTruth,
}

/// A running scenario.
#[derive(Debug, Clone)]
pub struct Simulation {
    scenario: Scenario,
    plant: Plant,
    sensors: Sensors,
    voltages_v: [f64; 2],
    t_ms: u64,
    duration_ms: u64,
    dt_s: f64,
    substeps: u32,
}

impl Simulation {
    /// Starts `scenario` at rest with noise from `seed`.
    pub fn new(scenario: &Scenario, seed: u64) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        let params = scenario.plant_params();
        let substeps = params.substeps();
        Ok(Self {
            plant: Plant::new(&params, scenario.surface, &scenario.world),
            sensors: Sensors::new(&params, seed),
            scenario: scenario.clone(),
            voltages_v: [0.0; 2],
            t_ms: 0,
            duration_ms: (scenario.duration_s * 1000.0).round() as u64,
            dt_s: 1.0 / params.integration_hz,
            substeps,
        })
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The simulated robot's true parameters.
    pub fn params(&self) -> &RobotParams {
        self.plant.params()
    }

    /// The node description of each wheel: from the robot as described,
    /// not from the plant, which may differ from it.
    pub fn node_config(&self) -> WheelConfig {
        self.scenario.robot.wheel_config()
    }

    /// The plant, for inspection.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// Milliseconds simulated so far.
    pub fn t_ms(&self) -> u64 {
        self.t_ms
    }

    /// Length of the scenario, ms.
    pub fn duration_ms(&self) -> u64 {
        self.duration_ms
    }

    /// Whether the scenario's time is up.
    pub fn is_finished(&self) -> bool {
        self.t_ms >= self.duration_ms
    }

    /// Sets a wheel's H-bridge voltage from now until the next call, V.
    pub fn set_voltage(&mut self, side: Side, voltage_v: f32) {
        self.voltages_v[side.index()] = if voltage_v.is_finite() {
            f64::from(voltage_v)
        } else {
            0.0
        };
    }

    /// Sends the robot's arm toward `angle_rad` (positive toward the right
    /// wheel); without a movable mass nothing moves.
    pub fn command_arm(&mut self, angle_rad: f32) {
        if self.plant.params().chassis.movable_mass_kg > 0.0 {
            self.plant.command_arm(f64::from(angle_rad));
        }
    }

    /// Advances one sample period and samples the sensors.
    pub fn step(&mut self) -> Tick {
        if let Some(left_m) = self.scenario.movable_mass_left_m(self.plant.time_s()) {
            self.plant.set_movable_mass(left_m);
        }
        for _ in 0..self.substeps {
            self.plant
                .step(&self.scenario.world, self.voltages_v, self.dt_s);
        }
        self.t_ms += 1;
        let (nodes, pose) = self.sensors.sample(&self.plant);
        let refs = self.scenario.references(self.t_ms as f64 / 1000.0);
        Tick {
            t_ms: self.t_ms,
            nodes,
            pose,
            references_mps: [refs[0] as f32, refs[1] as f32],
            truth: PhysicsTruth {
                contacts: [
                    *self.plant.contact(Side::Left),
                    *self.plant.contact(Side::Right),
                ],
                forces: *self.plant.external_forces(),
                chassis: *self.plant.chassis(),
            },
        }
    }
}
