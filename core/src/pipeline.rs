//! The per-wheel pipeline of an axis-control node: one `step` per 1 kHz
//! sample chains signal conditioning, the slip observer, the contact-force
//! observer and optimal-slip estimation, event detection and local traction
//! control. It allocates nothing per sample.

use crate::config::{WheelConfig, WheelConfigError};
use crate::events::{ActiveKinds, DetectorInput, EventBank, EventBatch};
use crate::math::Clamp as _;
use crate::observer::{ObserverInput, ObserverOutput, SlipObserver};
use crate::optimal_slip::{
    DisturbanceObserver, DisturbanceOutput, DisturbanceParams, FixedTraceRls, OptimalSlipEstimator,
    OptimalSlipParams, ProtectiveInput, RlsParams, mu_estimate, slip_ratio,
};
use crate::signal::{DERIVATIVE_WINDOW, FIR_TAPS, FilterDesignError, FirFilter, SlopeEstimator};
use crate::thresholds::{ThresholdError, Thresholds};
use crate::traction::{TractionController, TractionInput, TractionOutput};

/// Time constant of the reference-rate estimate, s.
const REF_RATE_TAU_S: f32 = 0.05;

/// One raw sample of a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSample {
    /// Motor current from the ADC, A.
    pub current_a: f32,
    /// Encoder counter; it may wrap.
    pub encoder_ticks: i32,
    /// Speed reference from motion control, m/s.
    pub ref_mps: f32,
    /// Ground speed at this wheel where a source exists (free wheel, external
    /// pose, chassis model), m/s.
    pub ground_speed_mps: Option<f32>,
}

/// Everything one sample produced, with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelOutput {
    /// Unfiltered speed from this sample's encoder ticks, m/s.
    pub raw_speed_mps: f32,
    /// Current derivative, A/s.
    pub di_a_per_s: f32,
    /// What the detectors saw this sample (filtered current and speed, the
    /// reference, the contact force, the observer...), the one copy of each
    /// in the output: the accessors below read it. The robot level combines
    /// both wheels'.
    pub detector_input: DetectorInput,
    /// Identified dmu/dlambda, where a ground speed was given.
    pub mu_gradient: Option<f32>,
    /// Whether this sample moved the slip enough to update the gradient
    /// (the identification's excitation gate was open).
    pub gradient_updated: bool,
    /// Estimated optimal slip, where a ground speed was given.
    pub optimal_slip: Option<f32>,
    /// What this wheel's protective torque (`T_pro`) is computed from, where a
    /// ground speed was given: the main computer's low select takes it.
    pub protective: Option<ProtectiveInput>,
    /// Events that started or ended this sample.
    pub events: EventBatch,
    /// Kinds active after this sample.
    pub active: ActiveKinds,
    /// What traction control commands.
    pub command: TractionOutput,
}

/// The measurements the detectors saw, read from [`WheelOutput::detector_input`],
/// their one copy in the output.
impl WheelOutput {
    /// The friction index of this sample.
    pub fn tcs_index(&self) -> f32 {
        self.detector_input.observer.tcs_index
    }

    /// Filtered current, A.
    pub fn current_a(&self) -> f32 {
        self.detector_input.current_a
    }

    /// Filtered wheel surface speed, m/s.
    pub fn speed_mps(&self) -> f32 {
        self.detector_input.speed_mps
    }

    /// Commanded reference, m/s.
    pub fn ref_mps(&self) -> f32 {
        self.detector_input.ref_mps
    }

    /// Speed derivative, m/s^2.
    pub fn dv_mps2(&self) -> f32 {
        self.detector_input.dv_mps2
    }

    /// The observer's verdict.
    pub fn observer(&self) -> ObserverOutput {
        self.detector_input.observer
    }

    /// Estimated contact force, N.
    pub fn contact_force_n(&self) -> f32 {
        self.detector_input.contact_force_n
    }

    /// Estimated contact friction coefficient.
    pub fn mu_est(&self) -> f32 {
        self.detector_input.mu_est
    }

    /// Disturbance force of paper eq. 4, N (see [`DetectorInput::disturbance_n`]).
    pub fn disturbance_n(&self) -> f32 {
        self.detector_input.disturbance_n
    }

    /// Slip ratio, where a ground speed was given.
    pub fn slip_ratio(&self) -> Option<f32> {
        self.detector_input.slip_ratio
    }
}

/// The pipeline could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PipelineError {
    /// The wheel description is not physical.
    #[error(transparent)]
    Wheel(#[from] WheelConfigError),
    /// The filter could not be designed.
    #[error("filter design: {0}")]
    Filter(#[from] FilterDesignError),
    /// The thresholds are invalid.
    #[error(transparent)]
    Thresholds(#[from] ThresholdError),
}

/// One sample's conditioned signals.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Conditioned {
    raw_speed_mps: f32,
    current_a: f32,
    speed_mps: f32,
    di_a_per_s: f32,
    dv_mps2: f32,
}

/// The contact as the disturbance observer saw it in one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ContactReading {
    force_n: f32,
    accel_mps2: f32,
    mu_est: f32,
    force_rate_n_per_s: f32,
}

/// The wheel's derived constants a sample uses, worked out once from its
/// description.
#[derive(Debug, Clone, Copy)]
struct WheelScales {
    force_per_amp_n: f32,
    meters_per_tick: f32,
    back_emf_v_per_mps: f32,
    /// The driven mass with the rotating parts', kg.
    driven_mass_kg: f32,
}

impl WheelScales {
    fn of(wheel: &WheelConfig) -> Self {
        Self {
            force_per_amp_n: wheel.force_per_amp_n(),
            meters_per_tick: wheel.meters_per_tick(),
            back_emf_v_per_mps: wheel.back_emf_v_per_mps(),
            driven_mass_kg: wheel.driven_mass_kg + wheel.rotating_mass_kg(),
        }
    }
}

/// The whole per-wheel chain of one axis node.
#[derive(Debug, Clone)]
pub struct WheelPipeline {
    wheel: WheelConfig,
    scales: WheelScales,
    thresholds: Thresholds,
    /// The current's and the speed's low-pass, in that order.
    filters: FirFilter<2>,
    /// Slopes of the filtered current, the filtered speed and the contact
    /// force, in that order.
    slopes: SlopeEstimator<DERIVATIVE_WINDOW, 3>,
    last_ticks: Option<i32>,
    last_ref_mps: f32,
    last_voltage_v: f32,
    last_speed_mps: f32,
    ref_rate_mps2: f32,
    normal_force_n: f32,
    observer: SlipObserver,
    contact: DisturbanceObserver,
    gradient: FixedTraceRls,
    optimal: OptimalSlipEstimator,
    events: EventBank,
    traction: TractionController,
}

impl WheelPipeline {
    /// Designs the filter (Parks-McClellan, `std` only) and builds every stage.
    #[cfg(feature = "std")]
    pub fn new(wheel: &WheelConfig, thresholds: &Thresholds) -> Result<Self, PipelineError> {
        wheel.validate()?;
        let design = crate::signal::design_lowpass(&wheel.filter)?;
        Self::with_taps(wheel, thresholds, design.unit_dc_taps())
    }

    /// Builds every stage around a filter of `taps` designed beforehand (a
    /// node's build holds the taps its configuration designed).
    pub fn with_taps(
        wheel: &WheelConfig,
        thresholds: &Thresholds,
        taps: [f32; FIR_TAPS],
    ) -> Result<Self, PipelineError> {
        wheel.validate()?;
        thresholds.validate()?;
        Ok(Self {
            wheel: *wheel,
            scales: WheelScales::of(wheel),
            thresholds: *thresholds,
            filters: FirFilter::new(taps),
            slopes: SlopeEstimator::new(),
            last_ticks: None,
            last_ref_mps: 0.0,
            last_voltage_v: 0.0,
            last_speed_mps: 0.0,
            ref_rate_mps2: 0.0,
            normal_force_n: wheel.normal_force_n,
            observer: SlipObserver::new(),
            contact: DisturbanceObserver::new(DisturbanceParams {
                force_per_amp_n: wheel.force_per_amp_n(),
                // Only the rotating parts: the observer then estimates the
                // force at the contact patch, which vanishes when lifted.
                nominal_mass_kg: wheel.rotating_mass_kg(),
                cutoff_rad_s: wheel.dob_cutoff_rad_s,
            }),
            gradient: FixedTraceRls::new(RlsParams::default()),
            optimal: OptimalSlipEstimator::new(OptimalSlipParams::default()),
            events: EventBank::new(),
            traction: TractionController::new(&thresholds.traction),
        })
    }

    /// Thresholds in force.
    pub fn thresholds(&self) -> &Thresholds {
        &self.thresholds
    }

    /// The wheel this pipeline serves.
    pub fn wheel(&self) -> &WheelConfig {
        &self.wheel
    }

    /// Validates and applies a new set, all fields at once.
    pub fn set_thresholds(&mut self, thresholds: &Thresholds) -> Result<(), ThresholdError> {
        thresholds.validate()?;
        self.thresholds = *thresholds;
        Ok(())
    }

    /// Takes the wheel's normal force as the main computer estimates it
    /// (eq. 15-16 with the arm, plus the weight transfer of the robot's
    /// acceleration), N, for the friction estimate (eq. 17) from the next
    /// sample on; a value that is not a finite, non-negative force goes back
    /// to the wheel's static load.
    pub fn set_normal_force_n(&mut self, normal_n: f32) {
        self.normal_force_n = if normal_n.is_finite() && normal_n >= 0.0 {
            normal_n
        } else {
            self.wheel.normal_force_n
        };
    }

    /// Holds this sample's current command to `current_a`, as the main
    /// computer's low select limited it: the voltage follows, and the speed
    /// loop goes on from the limited command.
    pub fn limit_current(&mut self, output: &mut WheelOutput, current_a: f32) {
        output.command = self.traction.limit_current(
            &output.command,
            current_a,
            output.speed_mps(),
            &self.wheel,
        );
        self.last_voltage_v = output.command.voltage_cmd_v;
    }

    /// The winding's current with its sign: a magnitude-only sensor's
    /// reading takes the sign of the last drive, since at 1 kHz the current
    /// is quasi-static and flows the way the bridge's voltage exceeds the
    /// back-EMF.
    fn signed_current_a(&self, reading_a: f32) -> f32 {
        if !self.wheel.current_sensor_abs {
            return reading_a;
        }
        let drive_v = self.last_voltage_v - self.scales.back_emf_v_per_mps * self.last_speed_mps;
        reading_a.abs() * if drive_v < 0.0 { -1.0 } else { 1.0 }
    }

    /// Slip ratio, friction gradient, optimal slip and whether the gradient
    /// was updated, where a ground speed is known.
    fn road_condition(
        &mut self,
        ground_speed_mps: Option<f32>,
        speed_mps: f32,
        mu_est: f32,
        dt_s: f32,
    ) -> (Option<f32>, Option<f32>, Option<f32>, bool) {
        let Some(ground) = ground_speed_mps.filter(|v| v.is_finite()) else {
            return (None, None, None, false);
        };
        let slip = slip_ratio(speed_mps, ground, self.wheel.slip_min_speed_mps);
        let rls = self.gradient.step(slip, mu_est);
        // A slip that does not move says nothing of the curve: eq. 19 would
        // pull the estimate to the present slip (to zero at rest), so it holds.
        let optimal = if rls.updated {
            self.optimal.step(slip, rls.gradient, dt_s).optimal_slip
        } else {
            self.optimal.optimal_slip()
        };
        (Some(slip), Some(rls.gradient), Some(optimal), rls.updated)
    }

    /// Takes this sample's reference (the last one when it is not a number)
    /// and updates its smoothed rate of change.
    fn follow_reference(&mut self, ref_mps: f32, dt_s: f32) -> f32 {
        let ref_mps = if ref_mps.is_finite() {
            ref_mps
        } else {
            self.last_ref_mps
        };
        let alpha = dt_s / (REF_RATE_TAU_S + dt_s);
        self.ref_rate_mps2 += alpha * ((ref_mps - self.last_ref_mps) / dt_s - self.ref_rate_mps2);
        self.last_ref_mps = ref_mps;
        ref_mps
    }

    /// Processes one sample taken `dt_s` after the previous one.
    pub fn step(&mut self, sample: &WheelSample, dt_s: f32) -> WheelOutput {
        let mut output = WheelOutput::default();
        self.step_into(sample, dt_s, &mut output);
        output
    }

    /// [`Self::step`] into an output the caller keeps, every field
    /// overwritten: a node's loop writes each sample where its CAN encoder
    /// reads it, with no copy of the output between stages.
    pub fn step_into(&mut self, sample: &WheelSample, dt_s: f32, output: &mut WheelOutput) {
        let dt_s = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            self.wheel.sample_period_s()
        };
        let (c, contact) = self.condition(sample, dt_s);
        let ref_mps = self.follow_reference(sample.ref_mps, dt_s);
        let observer = self.observer.step(
            &ObserverInput {
                di_a_per_s: c.di_a_per_s,
                dv_mps2: c.dv_mps2,
                speed_mps: c.speed_mps,
                ref_mps,
                ref_rate_mps2: self.ref_rate_mps2,
            },
            &self.thresholds.observer,
            &self.thresholds.detectors,
            dt_s,
        );
        let (slip, mu_gradient, optimal_slip, gradient_updated) =
            self.road_condition(sample.ground_speed_mps, c.speed_mps, contact.mu_est, dt_s);
        let protective =
            sample
                .ground_speed_mps
                .zip(optimal_slip)
                .map(|(ground_speed_mps, optimal_slip)| ProtectiveInput {
                    wheel_speed_mps: c.speed_mps,
                    ground_speed_mps,
                    optimal_slip: optimal_slip
                        .at_least(self.thresholds.traction.optimal_slip_floor),
                    contact_force_n: contact.force_n,
                    force_per_amp_n: self.scales.force_per_amp_n,
                    gain_a_per_mps: self.thresholds.traction.speed_kp_a_per_mps,
                    min_speed_mps: self.wheel.slip_min_speed_mps,
                });
        let disturbance_n = self.disturbance_n(c.current_a, c.dv_mps2);
        output.detector_input = DetectorInput {
            dt_s,
            speed_mps: c.speed_mps,
            ref_mps,
            current_a: c.current_a,
            dv_mps2: c.dv_mps2,
            accel_mps2: contact.accel_mps2,
            contact_force_n: contact.force_n,
            mu_est: contact.mu_est,
            contact_force_rate_n_per_s: contact.force_rate_n_per_s,
            slip_ratio: slip,
            disturbance_n,
            observer,
        };
        let t = &self.thresholds;
        self.events.step(
            &output.detector_input,
            &t.events,
            &t.detectors,
            &mut output.events,
        );
        let active = self.events.active();
        let command = self.control(&output.detector_input, &output.events, active, dt_s);
        self.last_voltage_v = command.voltage_cmd_v;
        output.raw_speed_mps = c.raw_speed_mps;
        output.di_a_per_s = c.di_a_per_s;
        output.mu_gradient = mu_gradient;
        output.gradient_updated = gradient_updated;
        output.optimal_slip = optimal_slip;
        output.protective = protective;
        output.active = active;
        output.command = command;
    }

    /// Speed from the encoder, current with its sign, both filtered, the
    /// contact the disturbance observer sees in them, and the three's
    /// rates.
    fn condition(&mut self, sample: &WheelSample, dt_s: f32) -> (Conditioned, ContactReading) {
        let ticks = self
            .last_ticks
            .map_or(0, |last| sample.encoder_ticks.wrapping_sub(last));
        let raw_speed_mps = ticks as f32 * self.scales.meters_per_tick / dt_s;
        let raw_current_a = self.signed_current_a(sample.current_a);
        if self.last_ticks.is_none() {
            // Start from the first reading, not from zero history.
            self.filters.reset_signal(0, raw_current_a);
        }
        self.last_ticks = Some(sample.encoder_ticks);
        let [current_a, speed_mps] = self.filters.step_all([raw_current_a, raw_speed_mps]);
        self.last_speed_mps = speed_mps;
        let contact = self.contact.step(current_a, speed_mps, dt_s);
        let [di_a_per_s, dv_mps2, force_rate_n_per_s] = self
            .slopes
            .step_all([current_a, speed_mps, contact.force_n], dt_s);
        let conditioned = Conditioned {
            raw_speed_mps,
            current_a,
            speed_mps,
            di_a_per_s,
            dv_mps2,
        };
        (conditioned, self.read_contact(contact, force_rate_n_per_s))
    }

    /// The contact force from the disturbance observer, with the wheel's
    /// acceleration filtered alike, the friction it means and its rate.
    fn read_contact(&self, contact: DisturbanceOutput, force_rate_n_per_s: f32) -> ContactReading {
        let force_n = contact.force_n;
        let rotating_mass_kg = self.contact.params().nominal_mass_kg;
        let accel_mps2 = contact.inertial_force_n / rotating_mass_kg.at_least(f32::EPSILON);
        let mu_est = mu_estimate(force_n, self.normal_force_n);
        ContactReading {
            force_n,
            accel_mps2,
            mu_est,
            force_rate_n_per_s,
        }
    }

    /// Disturbance force of paper eq. 4: the motor's force less what the
    /// whole driven mass takes to accelerate, N.
    fn disturbance_n(&self, current_a: f32, dv_mps2: f32) -> f32 {
        self.scales.force_per_amp_n * current_a - self.scales.driven_mass_kg * dv_mps2
    }

    /// Local traction control on what the detectors saw.
    fn control(
        &mut self,
        seen: &DetectorInput,
        events: &EventBatch,
        active: ActiveKinds,
        dt_s: f32,
    ) -> TractionOutput {
        let t = &self.thresholds;
        self.traction.step(
            &TractionInput {
                command_mps: seen.ref_mps,
                speed_mps: seen.speed_mps,
                current_a: seen.current_a,
                contact_force_n: seen.contact_force_n,
                adherent: seen.observer.tcs_index < t.events.slip_index_off
                    && !active.traction_lost(),
                active,
                events,
            },
            &t.traction,
            &self.wheel,
            dt_s,
        )
    }
}
