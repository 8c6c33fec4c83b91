//! Head-start lengths that follow the policy's frontier (`head_start.adaptive`): the lengths are
//! grouped in buckets of `BUCKET_STEPS`, each bucket keeps a running lifted rate of the episodes
//! that started from it, and a bucket is drawn with weight p·(1 − p) + `FLOOR` — most often where
//! the policy succeeds about half the time, as reverse curricula and prioritised level replay do.
//! Why: with uniform lengths most starts are ones the policy already finishes or cannot finish yet
//! (docs/runs/README.md, `t1-hs-s13`), and the frontier moves back slowly.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::weighted_draw::weighted_index;

/// Head-start lengths per bucket.
pub const BUCKET_STEPS: u32 = 5;
/// Weight every bucket keeps, so a bucket whose estimate is stale at 0 or 1 is still revisited.
const FLOOR: f64 = 0.02;
/// Step of the running lifted rate per finished episode.
const RATE_STEP: f64 = 0.05;
/// A fresh bucket's estimate: unknown, so as likely as the most uncertain one.
const PRIOR: f64 = 0.5;

pub struct Frontier {
    max_steps: u32,
    lifted_rate: Vec<f64>,
}

impl Frontier {
    pub fn new(max_steps: u32) -> Self {
        let buckets = max_steps.max(1).div_ceil(BUCKET_STEPS) as usize;
        Self { max_steps: max_steps.max(1), lifted_rate: vec![PRIOR; buckets] }
    }

    fn bucket(&self, steps: u32) -> usize {
        ((steps.max(1) - 1) / BUCKET_STEPS).min(self.lifted_rate.len() as u32 - 1) as usize
    }

    /// An episode that began after `steps` scripted steps ended, lifted or not.
    pub fn record(&mut self, steps: u32, lifted: bool) {
        let b = self.bucket(steps);
        let target = if lifted { 1.0 } else { 0.0 };
        self.lifted_rate[b] += RATE_STEP * (target - self.lifted_rate[b]);
    }

    /// Running lifted rate per bucket (bucket b: the lengths of `lengths(b)`).
    pub fn lifted_rates(&self) -> &[f64] {
        &self.lifted_rate
    }

    /// The lengths of bucket `b`, first and last: `b·BUCKET_STEPS + 1 ..= (b+1)·BUCKET_STEPS`, the
    /// last bucket cut at `max_steps`.
    pub fn lengths(&self, b: usize) -> (u32, u32) {
        let lo = b as u32 * BUCKET_STEPS + 1;
        (lo, ((b as u32 + 1) * BUCKET_STEPS).min(self.max_steps).max(lo))
    }

    /// A head-start length: a bucket by weight p·(1 − p) + floor, then a length inside it.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> u32 {
        let weights: Vec<f64> = self.lifted_rate.iter().map(|p| p * (1.0 - p) + FLOOR).collect();
        let (lo, hi) = self.lengths(weighted_index(rng, &weights));
        rng.random_range(lo..=hi)
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;

    fn draws(f: &Frontier, n: usize) -> Vec<u32> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        (0..n).map(|_| f.draw(&mut rng)).collect()
    }

    #[test]
    fn draws_concentrate_where_the_policy_succeeds_about_half_the_time() {
        let mut f = Frontier::new(25);
        // Long starts always lift, short ones never, 11..=15 half of the time.
        for _ in 0..200 {
            for steps in [3, 8] {
                f.record(steps, false);
            }
            for steps in [18, 23] {
                f.record(steps, true);
            }
        }
        for i in 0..200 {
            f.record(13, i % 2 == 0);
        }
        let d = draws(&f, 10_000);
        assert!(d.iter().all(|&k| (1..=25).contains(&k)));
        let frontier = d.iter().filter(|&&k| (11..=15).contains(&k)).count() as f64 / d.len() as f64;
        // Weights ≈ 0.02, 0.02, 0.27, 0.02, 0.02: the frontier bucket gets ≈ 77 %.
        assert!((0.70..0.85).contains(&frontier), "share of the frontier bucket {frontier}");
        let settled = d.iter().filter(|&&k| k <= 10 || k > 15).count();
        assert!(settled > 1_000, "settled buckets are still revisited ({settled})");
    }

    #[test]
    fn a_fresh_frontier_draws_every_length_and_the_last_bucket_is_cut_at_the_maximum() {
        let f = Frontier::new(12);
        assert_eq!(f.lifted_rates().len(), 3);
        let d = draws(&f, 3_000);
        for k in 1..=12 {
            assert!(d.contains(&k), "length {k} never drawn");
        }
        assert!(d.iter().all(|&k| k <= 12));
    }

    #[test]
    fn records_move_only_their_own_bucket() {
        let mut f = Frontier::new(20);
        f.record(7, true);
        assert_eq!(f.lifted_rates()[0], PRIOR);
        assert!((f.lifted_rates()[1] - (PRIOR + RATE_STEP * (1.0 - PRIOR))).abs() < 1e-12);
        f.record(500, false);
        assert!(f.lifted_rates()[3] < PRIOR, "lengths past the maximum count in the last bucket");
    }
}
