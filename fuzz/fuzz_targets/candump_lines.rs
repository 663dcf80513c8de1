//! Any line of a candump log: read or refused with a reason, never a
//! panic; what is read writes back to a line that reads the same. The
//! parser depends on nothing but datcos-core, so it is compiled here
//! alone, without the agent's network stack.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[allow(dead_code)]
#[path = "../../agent/src/sources/candump.rs"]
mod candump;

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    for line in text.lines() {
        match candump::parse_line(line) {
            Ok(Some(record)) => {
                let again = candump::parse_line(&record.to_string())
                    .expect("a written line reads")
                    .expect("and is a record");
                assert_eq!(again, record);
            }
            Ok(None) => {}
            Err(reason) => assert!(!reason.is_empty()),
        }
    }
});
