//! Which training episodes get a scripted head start (`sim::head_start`), and how long: the
//! `[head_start]` section of a run config. Off by default; evaluation never uses it.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::sim::Shard;

/// Longest head start accepted (the script approaches for ≤ 41 control steps, descends for ≤ 26
/// and closes for 8; on the tabletop it has closed the hand after ≈ 30).
pub const MAX_HEAD_START_STEPS: u32 = 200;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadStartConfig {
    /// Share of training episodes that begin with a head start (0 = off).
    pub probability: f64,
    /// A head start lasts a uniform 1..=max_steps control steps (or until the script has closed
    /// the hand, whichever comes first).
    pub max_steps: u32,
}

impl Default for HeadStartConfig {
    fn default() -> Self {
        Self { probability: 0.0, max_steps: 40 }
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
}

impl HeadStartSampler {
    pub fn new(config: HeadStartConfig, seed: u64) -> Self {
        Self { config, rng: ChaCha8Rng::seed_from_u64(seed ^ 0x4845_4144_5354_4152) }
    }

    /// Maybe give env `env` of `shard`, which has just been reset, a head start.
    pub fn after_reset(&mut self, shard: &mut Shard, env: usize) {
        if self.config.probability <= 0.0 || !self.rng.random_bool(self.config.probability) {
            return;
        }
        let steps = self.rng.random_range(1..=self.config.max_steps);
        shard.head_start(env, steps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
