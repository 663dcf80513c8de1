//! How much of the CAN bus the DATCOS traffic takes: bit times per frame and
//! the load of a set of message rates, against raw 1 kHz streaming.
//!
//! Frame sizes count a classic data frame with an 11-bit id: start bit, id,
//! RTR, IDE, r0, DLC, data, CRC and delimiter, ACK, end of frame and the
//! 3-bit intermission (8n + 47 bits), plus for the worst case one stuff bit
//! per four bits of the 34 + 8n stuffable bits after the first.

use super::{EventStatusFrame, Heartbeat, ReferenceCommand, WheelStateFrame};
use crate::thresholds::ReportingRates;

/// Bit rate of the DATCOS bus (paper sec. 4).
pub const DATCOS_BITRATE_BPS: f64 = 1_000_000.0;

/// Bit times of a standard data frame with `data_len` bytes (clamped to 8),
/// without stuff bits.
pub fn frame_bits_unstuffed(data_len: usize) -> u32 {
    data_bits(data_len) + 47
}

/// Bit times of a standard data frame with `data_len` bytes (clamped to 8)
/// and the most stuff bits its content can cause: 135 for 8 bytes.
pub fn frame_bits_worst_case(data_len: usize) -> u32 {
    let bits = data_bits(data_len);
    bits + 47 + (34 + bits - 1) / 4
}

/// Bit times of an extended (29-bit id) data frame with `data_len` bytes
/// (clamped to 8), without stuff bits: the SRR and IDE bits, 18 more id bits
/// and r1 make it 20 longer than a standard one (8n + 67).
pub fn extended_frame_bits_unstuffed(data_len: usize) -> u32 {
    data_bits(data_len) + 67
}

/// Bit times of an extended data frame with the most stuff bits its
/// 54 + 8n stuffable bits can cause: 160 for 8 bytes.
pub fn extended_frame_bits_worst_case(data_len: usize) -> u32 {
    let bits = data_bits(data_len);
    bits + 67 + (54 + bits - 1) / 4
}

/// Data bits of a frame of `data_len` bytes, clamped to 8.
fn data_bits(data_len: usize) -> u32 {
    8 * data_len.min(8) as u32
}

/// A motor controller whose CAN protocol the agent reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorController {
    /// VESC: 8-byte status frames and 4-byte `SET_CURRENT`, 29-bit ids.
    Vesc,
    /// `ODrive` `CANSimple`: 8-byte cyclic frames and 4-byte `Set_Input_Torque`, 11-bit ids.
    Odrive,
}

impl MotorController {
    /// Both, in the settings' order.
    pub const ALL: [Self; 2] = [Self::Vesc, Self::Odrive];

    /// Its name in settings and messages: `vesc` or `odrive`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Vesc => "vesc",
            Self::Odrive => "odrive",
        }
    }

    /// The controller of a name, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// The load of `controllers` motor controllers each sending
/// `status_frames` 8-byte status frames and taking one 4-byte command per
/// period of `rate_hz` (VESC: `STATUS`, and `STATUS_5` for the tachometer;
/// `ODrive`: `Get_Encoder_Estimates` and `Get_Iq`), on a bus of `bitrate_bps`.
pub fn controller_bus_load(
    controller: MotorController,
    controllers: u32,
    status_frames: u32,
    rate_hz: f64,
    bitrate_bps: f64,
) -> BusLoad {
    let width = match controller {
        MotorController::Vesc => IdWidth::Extended,
        MotorController::Odrive => IdWidth::Standard,
    };
    let n = f64::from(controllers) * rate_hz;
    load_of(
        &[(n * f64::from(status_frames), 8, width), (n, 4, width)],
        bitrate_bps,
    )
}

/// The identifier width of a frame class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum IdWidth {
    Standard,
    Extended,
}

/// Frame rates on one robot's bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusRates {
    /// Axis-control nodes on the bus, one per driven wheel.
    pub wheel_nodes: u32,
    /// Wheel-state frames per node per second.
    pub state_rate_hz: f64,
    /// Reference commands per node per second.
    pub reference_rate_hz: f64,
    /// Heartbeats per node per second.
    pub heartbeat_rate_hz: f64,
    /// Event-status frames per second, all nodes together.
    pub events_per_s: f64,
}

impl Default for BusRates {
    /// Two wheels; state and reference at 200 Hz and heartbeat at 10 Hz per
    /// node; a generous 20 events per second.
    fn default() -> Self {
        Self {
            wheel_nodes: 2,
            state_rate_hz: 200.0,
            reference_rate_hz: 200.0,
            heartbeat_rate_hz: 10.0,
            events_per_s: 20.0,
        }
    }
}

impl BusRates {
    /// The default rates with `wheel_nodes` nodes and the state rate from the
    /// thresholds' `reporting.can_state_rate_hz`.
    pub fn from_reporting(reporting: &ReportingRates, wheel_nodes: u32) -> Self {
        Self {
            wheel_nodes,
            state_rate_hz: f64::from(reporting.can_state_rate_hz),
            ..Self::default()
        }
    }
}

/// Bus traffic and the share of the bus it takes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusLoad {
    /// Frames per second.
    pub frames_per_s: f64,
    /// Bit times per second with worst-case stuffing.
    pub bits_per_s: f64,
    /// Share of the bus, worst-case stuffing (1 is a full bus).
    pub utilisation: f64,
    /// Bit times per second with no stuff bits (the best case).
    pub unstuffed_bits_per_s: f64,
    /// Share of the bus with no stuff bits.
    pub unstuffed_utilisation: f64,
}

/// Sums frames of `(frames per second, data length, id width)` classes on a
/// bus of `bitrate_bps`; a bit rate that is not positive gives infinite
/// utilisation.
fn load_of(classes: &[(f64, u8, IdWidth)], bitrate_bps: f64) -> BusLoad {
    let mut load = BusLoad {
        frames_per_s: 0.0,
        bits_per_s: 0.0,
        utilisation: 0.0,
        unstuffed_bits_per_s: 0.0,
        unstuffed_utilisation: 0.0,
    };
    for &(rate_hz, len, width) in classes {
        let len = usize::from(len);
        let (worst, unstuffed) = match width {
            IdWidth::Standard => (frame_bits_worst_case(len), frame_bits_unstuffed(len)),
            IdWidth::Extended => (
                extended_frame_bits_worst_case(len),
                extended_frame_bits_unstuffed(len),
            ),
        };
        load.frames_per_s += rate_hz;
        load.bits_per_s += rate_hz * f64::from(worst);
        load.unstuffed_bits_per_s += rate_hz * f64::from(unstuffed);
    }
    let share = |bits: f64| {
        if bitrate_bps > 0.0 {
            bits / bitrate_bps
        } else {
            f64::INFINITY
        }
    };
    load.utilisation = share(load.bits_per_s);
    load.unstuffed_utilisation = share(load.unstuffed_bits_per_s);
    load
}

/// The load of the DATCOS messages at `rates` on a bus of `bitrate_bps`
/// (threshold transfers and mode commands are rare and left out).
pub fn bus_load(rates: &BusRates, bitrate_bps: f64) -> BusLoad {
    let nodes = f64::from(rates.wheel_nodes);
    load_of(
        &[
            (
                nodes * rates.state_rate_hz,
                WheelStateFrame::LEN,
                IdWidth::Standard,
            ),
            (
                nodes * rates.reference_rate_hz,
                ReferenceCommand::LEN,
                IdWidth::Standard,
            ),
            (
                nodes * rates.heartbeat_rate_hz,
                Heartbeat::LEN,
                IdWidth::Standard,
            ),
            (rates.events_per_s, EventStatusFrame::LEN, IdWidth::Standard),
        ],
        bitrate_bps,
    )
}

/// The load if each of `nodes` sent every raw sample at `sample_rate_hz` in
/// its own 8-byte frame: what DATCOS avoids by sending events and decimated
/// state.
pub fn raw_streaming_load(nodes: u32, sample_rate_hz: f64, bitrate_bps: f64) -> BusLoad {
    load_of(
        &[(f64::from(nodes) * sample_rate_hz, 8, IdWidth::Standard)],
        bitrate_bps,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_extended_frame_is_twenty_bits_longer() {
        // 8 bytes: 64 + 67 = 131 bits, and (54 + 64 - 1) / 4 = 29 stuff bits.
        assert_eq!(extended_frame_bits_unstuffed(8), 131);
        assert_eq!(extended_frame_bits_worst_case(8), 160);
        // 4 bytes: 99, and (54 + 32 - 1) / 4 = 21 more.
        assert_eq!(extended_frame_bits_worst_case(4), 120);
        assert_eq!(
            extended_frame_bits_unstuffed(0),
            frame_bits_unstuffed(0) + 20
        );
    }

    #[test]
    fn motor_controllers_at_one_kilohertz() {
        // Two VESCs, STATUS alone and SET_CURRENT, 1 kHz: 2 x (160 + 120)
        // = 560 kbit/s at worst, 2 x (131 + 99) = 460 unstuffed.
        let vesc = controller_bus_load(MotorController::Vesc, 2, 1, 1000.0, DATCOS_BITRATE_BPS);
        assert!((vesc.utilisation - 0.56).abs() < 1e-9);
        assert!((vesc.unstuffed_utilisation - 0.46).abs() < 1e-9);
        assert!((vesc.frames_per_s - 4000.0).abs() < 1e-9);
        // Four ODrives with encoder estimates, Iq and a torque command:
        // 4 x (2 x 135 + 95) = 1460 kbit/s, more than the bus.
        let odrive = controller_bus_load(MotorController::Odrive, 4, 2, 1000.0, DATCOS_BITRATE_BPS);
        assert!((odrive.utilisation - 1.46).abs() < 1e-9);
    }

    #[test]
    fn eight_byte_frame_takes_111_to_135_bits() {
        assert_eq!(frame_bits_worst_case(8), 135);
        assert_eq!(frame_bits_unstuffed(8), 111);
    }

    #[test]
    fn frame_bits_for_every_length() {
        let worst: Vec<u32> = (0..=8).map(frame_bits_worst_case).collect();
        assert_eq!(worst, [55, 65, 75, 85, 95, 105, 115, 125, 135]);
        let plain: Vec<u32> = (0..=8).map(frame_bits_unstuffed).collect();
        assert_eq!(plain, [47, 55, 63, 71, 79, 87, 95, 103, 111]);
        // Classic CAN carries at most 8 bytes: longer lengths are clamped.
        assert_eq!(frame_bits_worst_case(64), 135);
        assert_eq!(frame_bits_unstuffed(usize::MAX), 111);
    }

    #[test]
    fn default_load_with_two_wheels_is_about_a_tenth_of_the_bus() {
        let load = bus_load(&BusRates::default(), DATCOS_BITRATE_BPS);
        // 400 state x 135 + 400 reference x 105 + 20 heartbeat x 135 + 20 events x 135.
        assert_eq!(load.frames_per_s, 840.0);
        assert_eq!(load.bits_per_s, 101_400.0);
        assert!((load.utilisation - 0.1014).abs() < 1e-12, "{load:?}");
        assert_eq!(load.unstuffed_bits_per_s, 83_640.0);
        assert!(load.utilisation < 0.5);
        assert!(load.utilisation < 0.15, "well below half: {load:?}");
    }

    #[test]
    fn raw_streaming_of_four_nodes_takes_about_half_the_bus() {
        let load = raw_streaming_load(4, 1000.0, DATCOS_BITRATE_BPS);
        assert_eq!(load.frames_per_s, 4000.0);
        assert_eq!(load.bits_per_s, 540_000.0);
        assert!((0.44..=0.54).contains(&load.utilisation), "{load:?}");
        assert!(
            (0.44..=0.54).contains(&load.unstuffed_utilisation),
            "{load:?}"
        );
        assert!((load.unstuffed_utilisation - 0.444).abs() < 1e-12);
        let datcos = bus_load(
            &BusRates {
                wheel_nodes: 4,
                ..BusRates::default()
            },
            DATCOS_BITRATE_BPS,
        );
        assert!(datcos.utilisation < load.utilisation / 2.0, "{datcos:?}");
    }

    #[test]
    fn from_reporting_reads_the_can_state_rate() {
        let mut reporting = ReportingRates::default();
        assert_eq!(BusRates::from_reporting(&reporting, 2), BusRates::default());
        reporting.can_state_rate_hz = 1000.0;
        let rates = BusRates::from_reporting(&reporting, 4);
        assert_eq!(rates.wheel_nodes, 4);
        assert_eq!(rates.state_rate_hz, 1000.0);
        assert_eq!(rates.reference_rate_hz, 200.0);
        let load = bus_load(&rates, DATCOS_BITRATE_BPS);
        assert_eq!(
            load.bits_per_s,
            4000.0 * 135.0 + 800.0 * 105.0 + 40.0 * 135.0 + 20.0 * 135.0
        );
    }

    #[test]
    fn zero_bitrate_gives_infinite_utilisation() {
        let load = bus_load(&BusRates::default(), 0.0);
        assert!(load.utilisation.is_infinite());
        assert_eq!(load.bits_per_s, 101_400.0);
    }
}
