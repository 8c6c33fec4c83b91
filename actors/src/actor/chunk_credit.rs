//! Back-pressure for asynchronous collection. The learner acknowledges, with each weights version,
//! the newest chunk of every actor it has trained on; an actor with `limit` chunks not yet
//! acknowledged waits for the next version before it collects another. With a limit of 2 the
//! learner always finds the next chunk waiting when an update ends while the actor collects the
//! one after, so chunks lag by at most one version and none goes stale — where an actor that never
//! waits outruns a slower learner, and its chunks pile up until they pass the staleness bound.

#[derive(Debug, Clone)]
pub struct ChunkCredit {
    /// Unacknowledged chunks allowed; 0 = never wait.
    limit: u64,
    /// Chunks before this sequence number are no longer waited on (a restarted learner never saw them).
    baseline: u64,
    /// One past the newest acknowledged `chunk_seq`.
    acknowledged_next: u64,
}

impl ChunkCredit {
    pub fn new(limit: u64) -> Self {
        Self { limit, baseline: 0, acknowledged_next: 0 }
    }

    /// The newest weights message says the learner trained on chunk `seq` of this actor.
    pub fn acknowledge(&mut self, seq: Option<u64>) {
        if let Some(seq) = seq {
            self.acknowledged_next = self.acknowledged_next.max(seq.saturating_add(1));
        }
    }

    /// The learner restarted (its versions went back): what it lost will never be acknowledged.
    pub fn forget_before(&mut self, next_seq: u64) {
        self.baseline = next_seq;
    }

    /// Chunks sent (sequence numbers below `next_seq`) the learner has not acknowledged.
    pub fn unacknowledged(&self, next_seq: u64) -> u64 {
        next_seq.saturating_sub(self.acknowledged_next.max(self.baseline))
    }

    pub fn must_wait(&self, next_seq: u64) -> bool {
        self.limit > 0 && self.unacknowledged(next_seq) >= self.limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_once_the_limit_of_unacknowledged_chunks_is_out() {
        let mut credit = ChunkCredit::new(2);
        assert!(!credit.must_wait(1), "one chunk out");
        assert!(credit.must_wait(2), "two chunks out, none acknowledged");
        credit.acknowledge(Some(0));
        assert_eq!(credit.unacknowledged(2), 1);
        assert!(!credit.must_wait(2));
        assert!(credit.must_wait(3));
    }

    #[test]
    fn acknowledgements_are_cumulative_and_never_go_back() {
        let mut credit = ChunkCredit::new(2);
        credit.acknowledge(Some(5));
        credit.acknowledge(Some(3));
        credit.acknowledge(None);
        assert_eq!(credit.unacknowledged(8), 2);
    }

    #[test]
    fn a_restarted_learner_is_only_owed_the_chunks_sent_after_it_came_back() {
        let mut credit = ChunkCredit::new(2);
        credit.acknowledge(Some(9));
        assert!(credit.must_wait(12), "10 and 11 out");
        credit.forget_before(12);
        assert!(!credit.must_wait(13));
        assert!(credit.must_wait(14));
    }

    #[test]
    fn a_zero_limit_never_waits() {
        let credit = ChunkCredit::new(0);
        assert!(!credit.must_wait(1_000));
    }
}
