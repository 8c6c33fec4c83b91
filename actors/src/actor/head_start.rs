//! Which training episodes get a scripted head start (`sim::head_start`), and how long: the
//! `[head_start]` section of a run config. Off by default; evaluation never uses it.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::head_start_frontier::Frontier;
use crate::sim::{EpisodeSummary, Shard};

/// Longest head start accepted (the script approaches for ≤ 41 control steps, descends for ≤ 26
/// and closes for 8; on the tabletop it has closed the hand after ≈ 30).
pub const MAX_HEAD_START_STEPS: u32 = 200;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadStartConfig {
    /// Share of training episodes that begin with a head start (0 = off).
    pub probability: f64,
    /// A head start lasts 1..=max_steps control steps (or until the script has closed the hand,
    /// whichever comes first), drawn uniformly unless `adaptive`.
    pub max_steps: u32,
    /// Draw the lengths where the policy's lifted rate from them is intermediate (buckets of 5
    /// steps, weight p·(1 − p)) instead of uniformly (`head_start_frontier`).
    pub adaptive: bool,
}

impl Default for HeadStartConfig {
    fn default() -> Self {
        Self { probability: 0.0, max_steps: 40, adaptive: false }
    }
}

impl HeadStartConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(0.0..=1.0).contains(&self.probability) {
            return Err(format!("probability must lie in [0, 1], got {}", self.probability));
        }
        if !(1..=MAX_HEAD_START_STEPS).contains(&self.max_steps) {
            return Err(format!("max_steps must lie in 1..={MAX_HEAD_START_STEPS}, got {}", self.max_steps));
        }
        Ok(())
    }
}

/// Draws head starts for the envs of one actor from its own RNG stream (reproducible per seed).
pub struct HeadStartSampler {
    config: HeadStartConfig,
    rng: ChaCha8Rng,
    /// The lifted rate per length bucket, when lengths are `adaptive`.
    frontier: Option<Frontier>,
    /// Length drawn for each env's current episode (0: none). The frontier is kept per drawn
    /// length: a start the script cut short by closing the hand still counts where it was drawn.
    drawn: Vec<u32>,
}

impl HeadStartSampler {
    pub fn new(config: HeadStartConfig, seed: u64) -> Self {
        let frontier = config.adaptive.then(|| Frontier::new(config.max_steps));
        let rng = ChaCha8Rng::seed_from_u64(seed ^ 0x4845_4144_5354_4152);
        Self { config, rng, frontier, drawn: Vec::new() }
    }

    /// The adaptive lengths' frontier (its running lifted rate per bucket), when lengths are adaptive.
    pub fn frontier(&self) -> Option<&Frontier> {
        self.frontier.as_ref()
    }

    /// An episode ended: an adaptive sampler learns from the head-started ones.
    pub fn episode_ended(&mut self, episode: &EpisodeSummary) {
        // Only head-started episodes have a drawn length (`after_reset` keeps it when one ran).
        let drawn = self.drawn.get_mut(episode.env).map_or(0, std::mem::take);
        if let Some(f) = self.frontier.as_mut().filter(|_| drawn > 0) {
            f.record(drawn, episode.lifted);
        }
    }

    /// Maybe give env `env` of `shard`, which has just been reset, a head start.
    pub fn after_reset(&mut self, shard: &mut Shard, env: usize) {
        if self.config.probability <= 0.0 || !self.rng.random_bool(self.config.probability) {
            return;
        }
        let steps = match &self.frontier {
            Some(f) => f.draw(&mut self.rng),
            None => self.rng.random_range(1..=self.config.max_steps),
        };
        if shard.head_start(env, steps) > 0 {
            if self.drawn.len() <= env {
                self.drawn.resize(env + 1, 0);
            }
            self.drawn[env] = steps;
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::sim::{EpisodeEnd, RewardTerms, SimConfig};

    #[test]
    fn an_adaptive_sampler_learns_at_the_length_it_drew_and_only_from_head_started_episodes() {
        let config = HeadStartConfig { probability: 1.0, max_steps: 20, adaptive: true };
        let mut sampler = HeadStartSampler::new(config, 9);
        let sim = SimConfig { objects_per_env: 1, ..SimConfig::default() };
        let mut shard = match Shard::new(&sim, Arc::new(crate::objects::load_builtin()), 2, 4) {
            Ok(s) => s,
            Err(e) => panic!("shard: {e}"),
        };
        sampler.after_reset(&mut shard, 1);
        let drawn = sampler.drawn[1];
        assert!((1..=20).contains(&drawn), "env 1 got a head start ({drawn})");
        assert!(shard.env(1).episode.head_start_steps <= drawn, "the script stops at the drawn length or earlier");
        let ended = |env, head_start_steps| EpisodeSummary {
            env,
            object: "x".into(),
            steps: 100,
            total_reward: 0.0,
            terms: RewardTerms::default(),
            lifted: true,
            goal: false,
            end: EpisodeEnd::TimeOut,
            head_start_steps,
        };
        sampler.episode_ended(&ended(0, 0));
        let before = sampler.frontier.as_ref().map(|f| f.lifted_rates().to_vec()).unwrap_or_default();
        sampler.episode_ended(&ended(1, 3));
        let after = sampler.frontier.as_ref().map(|f| f.lifted_rates().to_vec()).unwrap_or_default();
        let bucket = ((drawn - 1) / super::super::head_start_frontier::BUCKET_STEPS) as usize;
        for (b, (x, y)) in before.iter().zip(&after).enumerate() {
            assert_eq!(x < y, b == bucket, "bucket {b}: {x} → {y} (drawn {drawn})");
        }
        assert_eq!(sampler.drawn[1], 0, "the next episode of env 1 starts without a drawn length");
    }

    #[test]
    fn out_of_range_settings_are_refused_with_their_value() {
        assert!(HeadStartConfig::default().validate().is_ok());
        let e = HeadStartConfig { probability: 1.5, ..Default::default() }.validate().unwrap_err();
        assert!(e.contains("probability") && e.contains("1.5"), "{e}");
        let e = HeadStartConfig { max_steps: 0, ..Default::default() }.validate().unwrap_err();
        assert!(e.contains("max_steps"), "{e}");
        let e = HeadStartConfig { max_steps: 500, ..Default::default() }.validate().unwrap_err();
        assert!(e.contains("500"), "{e}");
    }
}
