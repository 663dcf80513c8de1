//! The wall clock, as the contract's timestamps count it.

use std::time::{SystemTime, UNIX_EPOCH};

/// µs since the Unix epoch now: the unit of every `t_unix_us`.
pub fn unix_now_us() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

/// ns since the Unix epoch now: the unit of MCAP's log and publish times.
pub fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_units_tell_the_same_time() {
        let us = unix_now_us();
        let ns = unix_now_ns();
        // After 2020 and within a second of each other.
        assert!(us > 1_577_836_800_000_000, "{us}");
        assert!((ns / 1000).abs_diff(us as u64) < 1_000_000, "{us} {ns}");
    }
}
