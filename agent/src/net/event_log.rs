//! The events the agent keeps for the coach: a bounded store-and-forward
//! buffer in `seq` order. While the coach is unreachable events pile up
//! here; when it returns they are sent again, and the coach can ask for any
//! it missed (`.../event/history?since_seq=N` answers a JSON array). When full, the oldest go
//! first, counted.

use std::collections::VecDeque;
use std::time::Instant;

use datcos_core::telemetry::EventMsg;

/// Events kept by default: hours of a match's traffic.
pub const DEFAULT_CAPACITY: usize = 10_000;

/// One kept event and when it was put on the network.
#[derive(Debug, Clone)]
struct Kept {
    event: EventMsg,
    put_at: Instant,
}

/// The bounded buffer.
#[derive(Debug, Clone)]
pub struct EventLog {
    kept: VecDeque<Kept>,
    capacity: usize,
    evicted: u64,
}

impl EventLog {
    /// A buffer of at most `capacity` events (at least one).
    pub fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Self {
            kept: VecDeque::with_capacity(capacity.min(DEFAULT_CAPACITY)),
            capacity,
            evicted: 0,
        }
    }

    /// Keeps `event`, put on the network at `put_at`.
    pub fn push(&mut self, event: EventMsg, put_at: Instant) {
        if self.kept.len() == self.capacity {
            self.kept.pop_front();
            self.evicted += 1;
        }
        self.kept.push_back(Kept { event, put_at });
    }

    /// Events kept.
    pub fn len(&self) -> usize {
        self.kept.len()
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.kept.is_empty()
    }

    /// Events pushed out by newer ones: lost to anyone who had not got them.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }

    /// Kept events with `seq` above `seq`, oldest first.
    pub fn since_seq(&self, seq: u64) -> impl Iterator<Item = &EventMsg> {
        // Kept in seq order: skip the older ones without looking at each.
        let start = self.kept.partition_point(|k| k.event.seq <= seq);
        self.kept.range(start..).map(|k| &k.event)
    }

    /// Kept events put on the network at or after `t`, oldest first.
    pub fn put_since(&self, t: Instant) -> impl Iterator<Item = &EventMsg> {
        let start = self.kept.partition_point(|k| k.put_at < t);
        self.kept.range(start..).map(|k| &k.event)
    }
}

/// The `since_seq` of a history query's parameters (`since_seq=12`); 0 when
/// absent.
pub fn parse_since_seq(parameters: &str) -> Result<u64, String> {
    for pair in parameters.split(['&', ';']).filter(|p| !p.is_empty()) {
        let (name, value) = pair.split_once('=').unwrap_or((pair, ""));
        if name == "since_seq" {
            return value
                .parse()
                .map_err(|_| format!("since_seq: '{value}' is not a whole number"));
        }
    }
    Ok(0)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use std::time::Duration;

    fn event(seq: u64) -> EventMsg {
        crate::net::zenoh_io::tests::event(seq)
    }

    #[test]
    fn keeps_the_newest_and_counts_what_it_lets_go() {
        let mut log = EventLog::new(3);
        let t0 = Instant::now();
        for seq in 1..=5 {
            log.push(event(seq), t0 + Duration::from_millis(seq));
        }
        assert_eq!(log.len(), 3);
        assert_eq!(log.evicted(), 2);
        let since: Vec<u64> = log.since_seq(0).map(|e| e.seq).collect();
        assert_eq!(since, [3, 4, 5]);
        let since: Vec<u64> = log.since_seq(4).map(|e| e.seq).collect();
        assert_eq!(since, [5]);
        let put: Vec<u64> = log
            .put_since(t0 + Duration::from_millis(4))
            .map(|e| e.seq)
            .collect();
        assert_eq!(put, [4, 5]);
    }

    #[test]
    fn history_parameters_are_read_or_refused() {
        assert_eq!(parse_since_seq(""), Ok(0));
        assert_eq!(parse_since_seq("since_seq=12"), Ok(12));
        assert_eq!(parse_since_seq("x=1;since_seq=7"), Ok(7));
        let err = parse_since_seq("since_seq=-1").unwrap_err();
        assert!(err.contains("since_seq"), "{err}");
    }
}
