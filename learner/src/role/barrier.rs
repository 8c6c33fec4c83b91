//! The collection barrier of one policy version: which live actors still owe a chunk for version
//! v, which chunks are too stale to use, and when to stop waiting for an actor that went silent.
//! Pure bookkeeping over actor ids and instants, so it is tested without a network.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

/// What happened to an offered chunk.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offer {
    /// Kept for the current update; `lag` = learner version − chunk version.
    Accepted { lag: u64 },
    /// Older than the staleness bound allows; counted and dropped.
    TooStale { lag: u64 },
    /// The actor already gave its chunk for this update (asynchronous actors run ahead); the
    /// learner's intake holds one such chunk per actor for the next update.
    Surplus,
    /// A version the learner has not published yet: a bug or a stale learner restart.
    FromTheFuture,
}

#[derive(Debug)]
pub struct Barrier {
    version: u64,
    max_lag: u64,
    timeout: Duration,
    live: BTreeSet<String>,
    /// Actor → the instant its chunk for this update arrived.
    received: BTreeMap<String, Instant>,
    opened_at: Instant,
    /// Actors dropped for silence during this update, reported once.
    dropped: Vec<String>,
}

impl Barrier {
    /// `max_lag` = 0 is synchronous PPO: only chunks of the current version count.
    pub fn new(version: u64, max_lag: u64, timeout: Duration, live: BTreeSet<String>, now: Instant) -> Self {
        Self { version, max_lag, timeout, live, received: BTreeMap::new(), opened_at: now, dropped: Vec::new() }
    }

    pub fn version(&self) -> u64 {
        self.version
    }

    pub fn joined(&mut self, actor: &str) {
        self.live.insert(actor.to_string());
    }

    /// The actor's liveliness token vanished: stop waiting for it.
    pub fn left(&mut self, actor: &str) {
        self.live.remove(actor);
    }

    pub fn offer(&mut self, actor: &str, chunk_version: u64, now: Instant) -> Offer {
        if chunk_version > self.version {
            return Offer::FromTheFuture;
        }
        let lag = self.version - chunk_version;
        if lag > self.max_lag {
            return Offer::TooStale { lag };
        }
        if self.received.contains_key(actor) {
            return Offer::Surplus;
        }
        // A chunk also proves the actor is alive (its token may not have reached us yet).
        self.live.insert(actor.to_string());
        self.received.insert(actor.to_string(), now);
        Offer::Accepted { lag }
    }

    /// Whether the update can run: every live actor delivered, or the silent ones were given up
    /// on after `timeout` (counted from the first chunk, so an idle cluster does not spin).
    pub fn ready(&mut self, now: Instant) -> bool {
        if self.received.is_empty() {
            return false;
        }
        let missing: Vec<String> = self.live.iter().filter(|a| !self.received.contains_key(*a)).cloned().collect();
        if missing.is_empty() {
            return true;
        }
        let first = self.received.values().min().copied().unwrap_or(self.opened_at);
        if now.duration_since(first) >= self.timeout {
            for a in missing {
                self.live.remove(&a);
                self.dropped.push(a);
            }
            return true;
        }
        false
    }

    /// Actors dropped for silence since the last call.
    pub fn take_dropped(&mut self) -> Vec<String> {
        std::mem::take(&mut self.dropped)
    }

    pub fn live(&self) -> &BTreeSet<String> {
        &self.live
    }

    /// Starts the barrier of the next version with the same members.
    pub fn advance(&mut self, version: u64, now: Instant) {
        self.version = version;
        self.received.clear();
        self.opened_at = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(ids: &[&str]) -> BTreeSet<String> {
        ids.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn synchronous_update_waits_for_every_live_actor() {
        let t0 = Instant::now();
        let mut b = Barrier::new(3, 0, Duration::from_secs(10), set(&["a", "b"]), t0);
        assert_eq!(b.offer("a", 3, t0), Offer::Accepted { lag: 0 });
        assert!(!b.ready(t0 + Duration::from_secs(1)));
        assert_eq!(b.offer("b", 3, t0), Offer::Accepted { lag: 0 });
        assert!(b.ready(t0 + Duration::from_secs(1)));
    }

    #[test]
    fn stale_chunks_beyond_the_bound_are_refused() {
        let t0 = Instant::now();
        let mut b = Barrier::new(5, 1, Duration::from_secs(10), set(&["a"]), t0);
        assert_eq!(b.offer("a", 3, t0), Offer::TooStale { lag: 2 });
        assert_eq!(b.offer("a", 4, t0), Offer::Accepted { lag: 1 });
        assert_eq!(b.offer("a", 5, t0), Offer::Surplus);
        assert_eq!(b.offer("a", 6, t0), Offer::FromTheFuture);
    }

    #[test]
    fn a_silent_actor_is_dropped_after_the_timeout() {
        let t0 = Instant::now();
        let mut b = Barrier::new(1, 0, Duration::from_secs(5), set(&["a", "dead"]), t0);
        b.offer("a", 1, t0);
        assert!(!b.ready(t0 + Duration::from_secs(4)));
        assert!(b.ready(t0 + Duration::from_secs(5)));
        assert_eq!(b.take_dropped(), vec!["dead".to_string()]);
        assert_eq!(b.live(), &set(&["a"]));
    }

    #[test]
    fn an_actor_that_left_is_not_waited_for() {
        let t0 = Instant::now();
        let mut b = Barrier::new(1, 0, Duration::from_secs(60), set(&["a", "b"]), t0);
        b.offer("a", 1, t0);
        b.left("b");
        assert!(b.ready(t0));
    }

    #[test]
    fn no_chunk_means_not_ready_even_after_the_timeout() {
        let t0 = Instant::now();
        let mut b = Barrier::new(1, 0, Duration::from_secs(1), set(&["a"]), t0);
        assert!(!b.ready(t0 + Duration::from_secs(100)));
    }
}
