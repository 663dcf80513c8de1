//! Hostile input, generated (proptest): every JSON message decoder and the
//! thresholds validator take arbitrary bytes, mutated valid messages and
//! arbitrary numbers without panicking; whatever they accept is valid, and
//! whatever they refuse is refused with a field. Inputs per property:
//! `PROPTEST_CASES` (proptest's 256 when unset). The coverage-guided
//! counterparts are the cargo-fuzz targets in `fuzz/`.

#![allow(clippy::unwrap_used)]

use datcos_core::thresholds::{FIELDS, ORDER_RULES, Thresholds};
use proptest::prelude::*;

const STATE: &str = r#"{"v":1,"team":"t","robot":"r1","wheel":"left","seq":7,"t_unix_us":1700000000000000,"current_a":3.2,"speed_mps":1.5,"ref_mps":1.6,"state":"slipping","tcs_index":0.4,"slip_ratio":null,"mu_est":0.5,"optimal_slip":null,"contact_force_n":40.0,"accel_limit_mps2":null}"#;
const EVENT: &str = r#"{"v":1,"team":"t","robot":"r1","wheel":"left","seq":3,"t_unix_us":1700000000000000,"kind":"slip","phase":"start","level":"local","action":"reduce_reference","severity":0.5,"duration_ms":null,"boot_unix_us":7}"#;

#[path = "../common/every_decoder.rs"]
mod every_decoder;

/// Every decoder on `bytes`: none panics; a refusal names a field.
fn decode_all(bytes: &[u8]) -> Result<(), TestCaseError> {
    let refusal = every_decoder::unnamed_refusal(bytes);
    prop_assert!(refusal.is_none(), "{refusal:?}");
    Ok(())
}

fn mutated(base: &'static str) -> impl Strategy<Value = Vec<u8>> {
    (0..base.len(), any::<u8>(), 0..3_u8).prop_map(move |(at, byte, how)| {
        let mut bytes = base.as_bytes().to_vec();
        match how {
            0 => bytes[at] = byte,
            1 => {
                bytes.remove(at);
            }
            _ => bytes.insert(at, byte),
        }
        bytes
    })
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic_a_decoder(bytes in prop::collection::vec(any::<u8>(), 0..256)) {
        decode_all(&bytes)?;
    }

    #[test]
    fn mutated_messages_never_panic_a_decoder(state in mutated(STATE), event in mutated(EVENT)) {
        decode_all(&state)?;
        decode_all(&event)?;
    }

    #[test]
    fn thresholds_are_accepted_exactly_when_every_range_and_rule_holds(
        values in prop::collection::vec(prop_oneof![
            4 => -10.0_f32..2000.0,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
            1 => any::<f32>(),
        ], FIELDS.len()),
        version in any::<u32>(),
    ) {
        let array: [f32; datcos_core::thresholds::FIELD_COUNT] = values.clone().try_into().unwrap();
        let in_range = FIELDS.iter().zip(&values).all(|(f, v)| v.is_finite() && *v >= f.min && *v <= f.max);
        let value = |path: &str| FIELDS.iter().position(|f| f.path == path).map(|i| values[i]);
        let ordered = ORDER_RULES.iter().all(|r| value(r.low) <= value(r.high));
        match Thresholds::from_values(version, &array) {
            Ok(set) => {
                prop_assert!(in_range && ordered);
                prop_assert_eq!(set.version, version);
                // And it survives JSON both ways, as the REST API and the agent see it.
                let json = serde_json::to_string(&set).unwrap();
                prop_assert_eq!(Thresholds::from_json(&json).unwrap(), set);
            }
            Err(e) => {
                prop_assert!(!in_range || !ordered);
                prop_assert!(FIELDS.iter().any(|f| f.path == e.field()), "{e:?}");
            }
        }
    }
}
