//! The exact keys the server hears, each declared to its Zenoh session once.
//!
//! A sample on an undeclared key reaches the server as its name: the
//! session's runtime matches that name against every resource it knows and
//! then against every subscription (joined to a router, that was most of
//! the server's CPU a message; BENCHMARKS.md). On a declared key the
//! runtime finds the key's resource with its routes cached, and hands it to
//! the session by id, whose subscribers are cached too. So the first good
//! sample of each key declares it; a robot's keys are a handful (its
//! wheels' states, events, snapshots, health, pose), and a cap keeps a
//! sender of made-up keys from growing the set without bound: past it,
//! keys are routed by name as before.

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing::{debug, warn};
use zenoh::key_expr::KeyExpr;
use zenoh::{Session, Wait};

/// Most keys declared; enough for a league of robots.
pub const MAX_DECLARED_KEYS: usize = 4096;

/// Which keys have been declared, each with its declaration, which lasts
/// as long as it is kept (Zenoh undeclares a key expression it drops).
#[derive(Debug)]
pub struct DeclaredKeys {
    declared: HashMap<String, Option<KeyExpr<'static>>>,
    limit: usize,
}

impl DeclaredKeys {
    /// Keys declared up to `limit` (an ingest task's share of
    /// [`MAX_DECLARED_KEYS`]).
    pub fn with_limit(limit: usize) -> Self {
        Self {
            declared: HashMap::new(),
            limit,
        }
    }

    /// Whether `key` is heard for the first time and there is room for it:
    /// the caller then declares it. Counts it as seen from now on.
    pub fn first_sight(&mut self, key: &str) -> bool {
        if self.declared.len() >= self.limit || self.declared.contains_key(key) {
            return false;
        }
        self.declared.insert(key.to_owned(), None).is_none()
    }

    /// Declares `key` to `session` if it is heard for the first time, and
    /// counts it in `count`; a failure leaves it routed by name. The
    /// declaration takes the session's lock and queues a message, no wait.
    pub fn on_sample(&mut self, session: &Session, key: &str, count: &AtomicU64) {
        if !self.first_sight(key) {
            return;
        }
        match session.declare_keyexpr(key.to_owned()).wait() {
            Ok(declared) => {
                self.declared.insert(key.to_owned(), Some(declared));
                count.fetch_add(1, Ordering::Relaxed);
                debug!(key, "key declared");
            }
            Err(e) => warn!(key, "key not declared, routed by name: {e}"),
        }
    }

    /// Keys seen so far.
    pub fn len(&self) -> usize {
        self.declared.len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.declared.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_is_declared_on_its_first_sight_only() {
        let mut keys = DeclaredKeys::with_limit(MAX_DECLARED_KEYS);
        assert!(keys.first_sight("datcos/@v1/t/r1/wheel/left/state"));
        assert!(!keys.first_sight("datcos/@v1/t/r1/wheel/left/state"));
        assert!(keys.first_sight("datcos/@v1/t/r1/wheel/right/state"));
        assert_eq!(keys.len(), 2);
    }

    #[test]
    fn past_the_cap_no_key_is_declared() {
        let mut keys = DeclaredKeys::with_limit(MAX_DECLARED_KEYS);
        for i in 0..MAX_DECLARED_KEYS {
            assert!(keys.first_sight(&format!("datcos/@v1/t/r{i}/health")));
        }
        assert!(!keys.first_sight("datcos/@v1/t/one-more/health"));
        assert_eq!(keys.len(), MAX_DECLARED_KEYS);
    }
}
