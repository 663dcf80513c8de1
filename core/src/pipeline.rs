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
    OptimalSlipParams, ProtectiveInput, RlsParams, finite_mu_estimate, finite_slip_ratio,
};
use crate::signal::{DERIVATIVE_WINDOW, FIR_TAPS, FilterDesignError, FirFilter, SlopeEstimator};
use crate::thresholds::{ThresholdError, Thresholds};
use crate::traction::{TractionController, TractionInput, TractionOutput};

/// Time constant of the reference-rate estimate, s.
const REF_RATE_TAU_S: f32 = 0.05;

/// Bounds a sample's measurements are held within as they are admitted:
/// far beyond any wheeled robot's (a glitch, not a reading), there so that
/// nothing the stages compute from them can overflow, which lets the
/// stages take their inputs as finite.
const ADMITTED_CURRENT_A: f32 = 1e3;
/// Of the wheel's, the reference's and the ground's speed, m/s.
const ADMITTED_SPEED_MPS: f32 = 100.0;
/// Sample periods admitted, s: a shorter one would make any change a
/// huge rate, a longer one is a gap the filters cannot bridge anyway.
const ADMITTED_PERIOD_S: (f32, f32) = (1e-5, 1.0);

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

/// One sample's measurements as the stages take them: finite and within
/// the admitted bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Admitted {
    dt_s: f32,
    /// The winding's current with its sign, A.
    current_a: f32,
    encoder_ticks: i32,
    /// Unfiltered speed from the encoder's ticks, m/s.
    raw_speed_mps: f32,
    ref_mps: f32,
    ground_speed_mps: Option<f32>,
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

/// `value` within `-bound..=bound` (clamped), or `if_nan` for a NaN: one
/// comparison for a value within, as nearly all are.
#[inline]
fn within_bound(value: f32, bound: f32, if_nan: f32) -> f32 {
    if value.abs() <= bound {
        value
    } else if value.is_nan() {
        if_nan
    } else {
        bound.copysign(value)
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
    /// The same low-pass for the ground speed the friction gradient is
    /// identified from, so that its slip compares two speeds smoothed and
    /// delayed alike.
    ground_filter: FirFilter<1>,
    /// Whether `ground_filter` holds the present run of ground speeds.
    ground_filtered: bool,
    /// Slopes of the filtered current, the filtered speed and the contact
    /// force, in that order.
    slopes: SlopeEstimator<DERIVATIVE_WINDOW, 3>,
    /// The sample period the stages were last timed for, s; NaN until the
    /// first sample and after new thresholds, so the next sample retimes.
    period_s: f32,
    last_ticks: Option<i32>,
    /// The last admitted current, taken again for one that is not a number.
    last_current_a: f32,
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
            ground_filter: FirFilter::new(taps),
            ground_filtered: false,
            slopes: SlopeEstimator::new(),
            period_s: f32::NAN,
            last_ticks: None,
            last_current_a: 0.0,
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
            events: EventBank::new(wheel.driven_mass_kg),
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
        // Time constants may have changed.
        self.period_s = f32::NAN;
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

    /// Where a ground speed is known, the slip ratio, and into `output` the
    /// friction gradient, whether it was updated, the optimal slip and what
    /// the protective torque is computed from.
    fn road_condition(
        &mut self,
        ground_speed_mps: Option<f32>,
        c: &Conditioned,
        contact: &ContactReading,
        output: &mut WheelOutput,
    ) -> Option<f32> {
        let Some(ground_speed_mps) = ground_speed_mps else {
            self.ground_filtered = false;
            output.mu_gradient = None;
            output.gradient_updated = false;
            output.optimal_slip = None;
            output.protective = None;
            return None;
        };
        let slip = finite_slip_ratio(c.speed_mps, ground_speed_mps, self.wheel.slip_min_speed_mps);
        if !self.ground_filtered {
            // Start from the first reading, not from zero history.
            self.ground_filter.reset_signal(0, ground_speed_mps);
            self.ground_filtered = true;
        }
        // The present slip (the detectors', the protective torque's) stays on
        // the raw ground speed: on the filtered one the training split's
        // losses were found no better and raised more false ones.
        let [filtered_ground_mps] = self.ground_filter.step_all_finite([ground_speed_mps]);
        let identified_slip = finite_slip_ratio(
            c.speed_mps,
            filtered_ground_mps,
            self.wheel.slip_min_speed_mps,
        );
        let rls = self.gradient.step_finite(identified_slip, contact.mu_est);
        // A slip that does not move says nothing of the curve: eq. 19 would
        // pull the estimate to the present slip (to zero at rest), so it holds.
        let optimal_slip = if rls.updated {
            self.optimal.step_finite(slip, rls.gradient).optimal_slip
        } else {
            self.optimal.optimal_slip()
        };
        output.mu_gradient = Some(rls.gradient);
        output.gradient_updated = rls.updated;
        output.optimal_slip = Some(optimal_slip);
        output.protective = Some(ProtectiveInput {
            wheel_speed_mps: c.speed_mps,
            ground_speed_mps,
            optimal_slip: optimal_slip.at_least(self.thresholds.traction.optimal_slip_floor),
            contact_force_n: contact.force_n,
            force_per_amp_n: self.scales.force_per_amp_n,
            gain_a_per_mps: self.thresholds.traction.speed_kp_a_per_mps,
            min_speed_mps: self.wheel.slip_min_speed_mps,
        });
        Some(slip)
    }

    /// Takes this sample's admitted reference and updates its smoothed rate
    /// of change.
    fn follow_reference(&mut self, ref_mps: f32, dt_s: f32) {
        let alpha = dt_s / (REF_RATE_TAU_S + dt_s);
        self.ref_rate_mps2 += alpha * ((ref_mps - self.last_ref_mps) / dt_s - self.ref_rate_mps2);
        self.last_ref_mps = ref_mps;
    }

    /// This sample's measurements held within the admitted bounds: a
    /// current or a reference that is not a number repeats the last one, a
    /// ground speed that is not one is none, a period that is not a
    /// positive number is the wheel's nominal one, and any other value out
    /// of bounds is clamped to them.
    fn admit(&self, sample: &WheelSample, dt_s: f32) -> Admitted {
        let (shortest_s, longest_s) = ADMITTED_PERIOD_S;
        let dt_s = if dt_s > 0.0 {
            dt_s.within(shortest_s, longest_s)
        } else {
            // Not positive, or not a number.
            self.wheel.sample_period_s()
        };
        let last_current_a = self.last_current_a;
        let last_ref_mps = self.last_ref_mps;
        Admitted {
            dt_s,
            current_a: within_bound(
                self.signed_current_a(sample.current_a),
                ADMITTED_CURRENT_A,
                last_current_a,
            ),
            encoder_ticks: sample.encoder_ticks,
            raw_speed_mps: within_bound(
                self.raw_speed_mps(sample.encoder_ticks, dt_s),
                ADMITTED_SPEED_MPS,
                0.0,
            ),
            ref_mps: within_bound(sample.ref_mps, ADMITTED_SPEED_MPS, last_ref_mps),
            ground_speed_mps: sample
                .ground_speed_mps
                .filter(|v| v.is_finite())
                .map(|v| within_bound(v, ADMITTED_SPEED_MPS, v)),
        }
    }

    /// The wheel's surface speed from the encoder's ticks since the last
    /// sample, m/s.
    fn raw_speed_mps(&self, encoder_ticks: i32, dt_s: f32) -> f32 {
        let ticks = self
            .last_ticks
            .map_or(0, |last| encoder_ticks.wrapping_sub(last));
        ticks as f32 * self.scales.meters_per_tick / dt_s
    }

    /// Processes one sample taken `dt_s` after the previous one. Any values
    /// are taken: the sample is admitted within physical bounds first (see
    /// the `ADMITTED_*` bounds), so every output stays finite.
    pub fn step(&mut self, sample: &WheelSample, dt_s: f32) -> WheelOutput {
        let mut output = WheelOutput::default();
        self.step_into(sample, dt_s, &mut output);
        output
    }

    /// [`Self::step`] into an output the caller keeps, every field
    /// overwritten: a node's loop writes each sample where its CAN encoder
    /// reads it, with no copy of the output between stages.
    pub fn step_into(&mut self, sample: &WheelSample, dt_s: f32, output: &mut WheelOutput) {
        let sample = self.admit(sample, dt_s);
        let dt_s = sample.dt_s;
        if dt_s.to_bits() != self.period_s.to_bits() {
            self.retime(dt_s);
        }
        let ref_mps = sample.ref_mps;
        let (c, contact) = self.condition(&sample);
        self.follow_reference(ref_mps, dt_s);
        let observer = self.observer.step_finite(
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
        output.raw_speed_mps = c.raw_speed_mps;
        output.di_a_per_s = c.di_a_per_s;
        let slip = self.road_condition(sample.ground_speed_mps, &c, &contact, output);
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
        output.active = self.events.active();
        output.command = self.control(&output.detector_input, &output.events, output.active, dt_s);
        self.last_voltage_v = output.command.voltage_cmd_v;
    }

    /// Times every stage for samples `dt_s` apart: what depends on the
    /// period (and the thresholds' time constants) only is worked out here,
    /// once, not every sample.
    #[cold]
    fn retime(&mut self, dt_s: f32) {
        self.period_s = dt_s;
        self.slopes.set_period(dt_s);
        self.contact.retime(dt_s);
        self.optimal.retime(dt_s);
        self.events.retime(dt_s, &self.thresholds.detectors);
    }

    /// Speed from the encoder, current with its sign, both filtered, the
    /// contact the disturbance observer sees in them, and the three's
    /// rates.
    fn condition(&mut self, sample: &Admitted) -> (Conditioned, ContactReading) {
        if self.last_ticks.is_none() {
            // Start from the first reading, not from zero history.
            self.filters.reset_signal(0, sample.current_a);
        }
        self.last_ticks = Some(sample.encoder_ticks);
        self.last_current_a = sample.current_a;
        let [current_a, speed_mps] = self
            .filters
            .step_all_finite([sample.current_a, sample.raw_speed_mps]);
        self.last_speed_mps = speed_mps;
        let contact = self.contact.step_finite(current_a, speed_mps);
        let [di_a_per_s, dv_mps2, force_rate_n_per_s] =
            self.slopes
                .step_all_finite([current_a, speed_mps, contact.force_n]);
        let conditioned = Conditioned {
            raw_speed_mps: sample.raw_speed_mps,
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
        let mu_est = finite_mu_estimate(force_n, self.normal_force_n);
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
