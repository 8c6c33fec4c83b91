//! What becomes of each rollout chunk the learner receives: kept for the coming update, held over
//! for the one after (an actor's second chunk while the barrier still waits for the others), or
//! dropped and counted; and which chunk of each actor the learner has trained on, which the next
//! weights version acknowledges so that asynchronous actors pace themselves instead of running
//! ahead into chunks too stale to use.

use std::collections::BTreeMap;
use std::time::Instant;

use promptpick_common::protocol::RolloutChunk;

use super::barrier::{Barrier, Offer};
use super::metrics::LearnerMetrics;

#[derive(Debug)]
pub struct Intake {
    pub barrier: Barrier,
    accepted: Vec<RolloutChunk>,
    lags: Vec<u64>,
    /// At most one chunk per actor, offered again to the next update's barrier.
    held_over: BTreeMap<String, RolloutChunk>,
    /// Actor → `chunk_seq` of the newest of its chunks an update has taken.
    consumed: BTreeMap<String, u64>,
    dropped: u64,
}

impl Intake {
    pub fn new(barrier: Barrier) -> Self {
        Self {
            barrier,
            accepted: Vec::new(),
            lags: Vec::new(),
            held_over: BTreeMap::new(),
            consumed: BTreeMap::new(),
            dropped: 0,
        }
    }

    /// Offers a chunk to the current update. The caller keeps its episodes in the statistics
    /// whatever its fate: they happened.
    pub fn receive(&mut self, chunk: RolloutChunk, now: Instant, metrics: &LearnerMetrics) {
        let dropped_as = match self.barrier.offer(&chunk.actor_id, chunk.policy_version, now) {
            Offer::Accepted { lag } => {
                metrics.chunks.with_label_values(&["accepted"]).inc();
                metrics.policy_lag.observe(lag as f64);
                self.lags.push(lag);
                self.accepted.push(chunk);
                return;
            }
            Offer::Surplus if !self.held_over.contains_key(&chunk.actor_id) => {
                metrics.chunks.with_label_values(&["held_over"]).inc();
                self.held_over.insert(chunk.actor_id.clone(), chunk);
                return;
            }
            Offer::Surplus => "surplus",
            Offer::TooStale { .. } => "too_stale",
            Offer::FromTheFuture => "from_the_future",
        };
        metrics.chunks.with_label_values(&[dropped_as]).inc();
        self.dropped += 1;
    }

    pub fn accepted_count(&self) -> usize {
        self.accepted.len()
    }

    /// The chunks of the coming update in actor order (arrival order is a race; actor order keeps a
    /// synchronous run reproducible), noted as consumed.
    pub fn batch(&mut self) -> &[RolloutChunk] {
        self.accepted.sort_by(|a, b| a.actor_id.cmp(&b.actor_id));
        for c in &self.accepted {
            let seq = self.consumed.entry(c.actor_id.clone()).or_insert(c.chunk_seq);
            *seq = (*seq).max(c.chunk_seq);
        }
        &self.accepted
    }

    /// What the next weights version acknowledges (`WeightsPublished::consumed_chunks`).
    pub fn consumed(&self) -> &BTreeMap<String, u64> {
        &self.consumed
    }

    pub fn mean_lag(&self) -> f64 {
        self.lags.iter().sum::<u64>() as f64 / self.lags.len().max(1) as f64
    }

    /// Chunks dropped since the learner started (too stale, surplus beyond the one held, from the future).
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// After an update: opens the barrier of `version` and offers it the held-over chunks first.
    pub fn advance(&mut self, version: u64, now: Instant, metrics: &LearnerMetrics) {
        self.accepted.clear();
        self.lags.clear();
        self.barrier.advance(version, now);
        for (_, chunk) in std::mem::take(&mut self.held_over) {
            self.receive(chunk, now, metrics);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeSet;
    use std::time::Duration;

    use promptpick_common::protocol::Tensor;

    use super::*;

    fn chunk(actor: &str, seq: u64, version: u64) -> RolloutChunk {
        let t = || Tensor::from_f32(&[1, 1], &[0.0]).expect("tensor");
        let u = || Tensor::from_u8(&[1, 1], &[0]).expect("tensor");
        RolloutChunk {
            run_id: "r".into(),
            actor_id: actor.into(),
            chunk_seq: seq,
            policy_version: version,
            num_envs: 1,
            num_steps: 1,
            obs: t(),
            actions: t(),
            log_probs: t(),
            values: t(),
            rewards: t(),
            terminated: u(),
            truncated: u(),
            truncation_values: None,
            last_obs: t(),
            last_values: Tensor::from_f32(&[1], &[0.0]).expect("tensor"),
            initial_state: None,
            episodes: Vec::new(),
            collect_seconds: 0.0,
        }
    }

    fn intake(version: u64, max_lag: u64, actors: &[&str]) -> (Intake, LearnerMetrics) {
        let live: BTreeSet<String> = actors.iter().map(|a| a.to_string()).collect();
        let barrier = Barrier::new(version, max_lag, Duration::from_secs(30), live, Instant::now());
        let metrics = LearnerMetrics::register(&prometheus::Registry::new()).expect("metrics register");
        (Intake::new(barrier), metrics)
    }

    fn fate(m: &LearnerMetrics, label: &str) -> u64 {
        m.chunks.with_label_values(&[label]).get()
    }

    #[test]
    fn a_second_chunk_while_others_are_awaited_goes_into_the_next_update() {
        let (mut intake, m) = intake(4, 1, &["a", "b"]);
        let now = Instant::now();
        intake.receive(chunk("a", 0, 4), now, &m);
        intake.receive(chunk("a", 1, 4), now, &m);
        assert!(!intake.barrier.ready(now), "b has not delivered");
        intake.receive(chunk("b", 0, 4), now, &m);
        assert!(intake.barrier.ready(now));
        let seqs: Vec<(String, u64)> = intake.batch().iter().map(|c| (c.actor_id.clone(), c.chunk_seq)).collect();
        assert_eq!(seqs, vec![("a".into(), 0), ("b".into(), 0)]);
        assert_eq!(intake.consumed().get("a"), Some(&0));

        intake.advance(5, now, &m);
        assert_eq!(intake.accepted_count(), 1, "the held chunk of a is in the next update");
        assert_eq!((intake.mean_lag(), intake.dropped()), (1.0, 0));
        assert_eq!((fate(&m, "held_over"), fate(&m, "accepted")), (1, 3));
        intake.batch();
        assert_eq!(intake.consumed().get("a"), Some(&1));
        assert_eq!(intake.consumed().get("b"), Some(&0), "b's last consumed chunk is remembered");
    }

    #[test]
    fn only_one_chunk_per_actor_is_held_and_a_held_chunk_can_still_go_stale() {
        let (mut intake, m) = intake(4, 0, &["a", "b"]);
        let now = Instant::now();
        for seq in 0..3 {
            intake.receive(chunk("a", seq, 4), now, &m);
        }
        assert_eq!((fate(&m, "held_over"), fate(&m, "surplus"), intake.dropped()), (1, 1, 1));
        // The update runs without b (say b timed out); the held chunk of version 4 now lags by 1.
        intake.batch();
        intake.advance(5, now, &m);
        assert_eq!(intake.accepted_count(), 0);
        assert_eq!((fate(&m, "too_stale"), intake.dropped()), (1, 2));
    }
}
