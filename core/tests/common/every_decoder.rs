//! Every JSON decoder of the contract on the same bytes: shared by the
//! proptest (`tests/integration/hostile_input.rs`) and the cargo-fuzz
//! target (`fuzz/fuzz_targets/json_messages.rs`).

use datcos_core::telemetry::{
    CommandMsg, ConfigReply, EventMsg, HealthMsg, PoseMsg, SnapshotMsg, WheelStateMsg, decode,
};
use datcos_core::thresholds::Thresholds;

/// Runs every decoder on `bytes` (none may panic); the first refusal that
/// names no field, if any.
pub fn unnamed_refusal(bytes: &[u8]) -> Option<String> {
    macro_rules! each {
        ($($t:ty),*) => {$(
            if let Err(e) = decode::<$t>(bytes)
                && e.field.is_empty()
            {
                return Some(format!("{}: {e:?}", stringify!($t)));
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
    None
}
