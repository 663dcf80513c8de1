//! Any numbers into the thresholds validator, as a node receives them over
//! CAN (a version and every field in the flat index): accepted exactly
//! when every field is within its range and every ordering rule holds, and
//! an accepted set survives JSON both ways; a refusal names a field.
#![no_main]

use datcos_core::thresholds::{FIELD_COUNT, FIELDS, ORDER_RULES, Thresholds};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if bytes.len() < 4 + 4 * FIELD_COUNT {
        return;
    }
    let word = |i: usize| [bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]];
    let version = u32::from_le_bytes(word(0));
    let values: [f32; FIELD_COUNT] = std::array::from_fn(|i| f32::from_le_bytes(word(4 + 4 * i)));
    let in_range = FIELDS
        .iter()
        .zip(&values)
        .all(|(f, v)| v.is_finite() && *v >= f.min && *v <= f.max);
    let value = |path: &str| {
        FIELDS
            .iter()
            .position(|f| f.path == path)
            .map(|i| values[i])
    };
    let ordered = ORDER_RULES.iter().all(|r| value(r.low) <= value(r.high));
    match Thresholds::from_values(version, &values) {
        Ok(set) => {
            assert!(in_range && ordered);
            let json = serde_json::to_string(&set).expect("serialises");
            assert_eq!(Thresholds::from_json(&json).expect("reads back"), set);
        }
        Err(e) => {
            assert!(!in_range || !ordered);
            assert!(FIELDS.iter().any(|f| f.path == e.field()), "{e:?}");
        }
    }
});
