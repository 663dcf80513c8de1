//! Any bytes into every JSON decoder of the contract: none panics, and a
//! refusal names the field at fault.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../core/tests/common/every_decoder.rs"]
mod every_decoder;

fuzz_target!(|bytes: &[u8]| {
    if let Some(refusal) = every_decoder::unnamed_refusal(bytes) {
        panic!("a refusal names no field: {refusal}");
    }
});
