//! Any bytes into every JSON decoder of the contract: none panics, and a
//! refusal names the field at fault.
#![no_main]

use datcos_core::telemetry::{
    CommandMsg, ConfigReply, EventMsg, HealthMsg, PoseMsg, SnapshotMsg, WheelStateMsg, decode,
};
use datcos_core::thresholds::Thresholds;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    macro_rules! each {
        ($($t:ty),*) => {$(
            if let Err(e) = decode::<$t>(bytes) {
                assert!(!e.field.is_empty(), "{}: {e:?}", stringify!($t));
            }
        )*};
    }
    each!(
        WheelStateMsg,
        EventMsg,
        SnapshotMsg,
        HealthMsg,
        PoseMsg,
        CommandMsg,
        ConfigReply,
        Thresholds
    );
});
