//! DAgger settings (the `[dagger]` keys, defaults sized for the 2-core CPU) and the β schedule:
//! the probability that an actor executes the teacher's action instead of the student's.
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaggerConfig {
    /// Bound of the aggregated dataset in steps; the oldest whole episodes are dropped past it.
    pub capacity_steps: usize,
    /// Length L of the truncated-BPTT window whose steps carry the loss.
    pub window: i64,
    /// Steps run before the window from a zero state to rebuild the memory (no loss on them unless
    /// their episode began inside the window, in which case their context is exact).
    pub burn_in: i64,
    /// Windows per minibatch.
    pub windows_per_batch: i64,
    /// Minibatch gradient steps per update (each on freshly sampled windows).
    pub minibatches_per_update: usize,
    pub learning_rate: f64,
    /// Update at which the learning rate starts to fall linearly towards `final_learning_rate`.
    pub lr_decay_start: u64,
    /// Updates the fall takes; 0 keeps `learning_rate` for the whole run.
    pub lr_decay_updates: u64,
    /// Learning rate once the decay is over.
    pub final_learning_rate: f64,
    pub max_grad_norm: f64,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    /// β at update 0.
    pub beta_start: f64,
    /// β after the warm-up.
    pub beta_end: f64,
    /// K: updates over which β moves linearly from `beta_start` to `beta_end`.
    pub beta_warmup_updates: u64,
    /// Seed of the window sampler.
    pub seed: u64,
}

impl Default for DaggerConfig {
    fn default() -> Self {
        Self {
            capacity_steps: 20_000,
            window: 32,
            burn_in: 16,
            windows_per_batch: 16,
            minibatches_per_update: 8,
            learning_rate: 5e-4,
            lr_decay_start: 0,
            lr_decay_updates: 0,
            final_learning_rate: 5e-5,
            max_grad_norm: 1.0,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            beta_start: 1.0,
            beta_end: 0.0,
            beta_warmup_updates: 50,
            seed: 1,
        }
    }
}

impl DaggerConfig {
    /// Rejects settings the update cannot run with, naming the offending key.
    pub fn validate(&self) -> Result<(), String> {
        if self.capacity_steps == 0 || self.window <= 0 || self.burn_in < 0 || self.windows_per_batch <= 0 {
            return Err(format!(
                "dagger: capacity_steps ({}), window ({}) and windows_per_batch ({}) must be positive, burn_in ({}) ≥ 0",
                self.capacity_steps, self.window, self.windows_per_batch, self.burn_in
            ));
        }
        if self.minibatches_per_update == 0 {
            return Err("dagger: minibatches_per_update must be at least 1".into());
        }
        let finite_pos = [
            ("learning_rate", self.learning_rate),
            ("final_learning_rate", self.final_learning_rate),
            ("max_grad_norm", self.max_grad_norm),
        ];
        if let Some((k, v)) = finite_pos.iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return Err(format!("dagger: {k} must be positive, got {v}"));
        }
        for (k, v) in [("beta_start", self.beta_start), ("beta_end", self.beta_end)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(format!("dagger: {k} is a probability, got {v}"));
            }
        }
        Ok(())
    }

    /// Steps one sampled window spans (burn-in plus the loss window).
    pub fn span(&self) -> i64 {
        self.burn_in + self.window
    }
}

/// Learning rate of the update that follows `updates` updates: `learning_rate` until
/// `lr_decay_start`, then linear to `final_learning_rate` over `lr_decay_updates`, then constant.
/// Why: with an aggregated dataset each minibatch is a small noisy sample, and a falling step size
/// lets the last updates average that noise out instead of following it.
pub fn learning_rate_schedule(cfg: &DaggerConfig, updates: u64) -> f64 {
    if cfg.lr_decay_updates == 0 || updates <= cfg.lr_decay_start {
        return cfg.learning_rate;
    }
    let done = ((updates - cfg.lr_decay_start) as f64 / cfg.lr_decay_updates as f64).min(1.0);
    cfg.learning_rate + (cfg.final_learning_rate - cfg.learning_rate) * done
}

/// β after `updates` updates: linear from `beta_start` to `beta_end` over `beta_warmup_updates`,
/// then constant (K = 0 gives `beta_end` from the start).
pub fn beta_schedule(cfg: &DaggerConfig, updates: u64) -> f64 {
    promptpick_common::models::student::beta_schedule(cfg.beta_start, cfg.beta_end, cfg.beta_warmup_updates, updates)
}
