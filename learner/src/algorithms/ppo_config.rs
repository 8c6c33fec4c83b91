//! PPO hyper-parameters. Defaults are SPEC §6's (the predecessor's rsl_rl settings); every field
//! is documented where it is declared, and unknown keys are rejected so a typo cannot silently
//! fall back to a default.
use serde::{Deserialize, Serialize};

use super::demo_term::DemoConfig;

/// Precision of the forward/backward matrix products. Master weights and Adam state stay f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    Fp32,
    /// bf16 products (the weights are cast per step), f32 loss, gradients and optimiser.
    Bf16,
}

impl Precision {
    pub fn kind(self) -> tch::Kind {
        match self {
            Precision::Fp32 => tch::Kind::Float,
            Precision::Bf16 => tch::Kind::BFloat16,
        }
    }
}

/// Whether this CPU multiplies bf16 in hardware (AVX-512 BF16 dot products; every AMX CPU has
/// them). Without it libtorch converts bf16 in software: on a 2-core AVX2-only EPYC a bf16 PPO
/// update of the MLP ran 17× slower than fp32 (docs/benchmarks.md), so a run should hear of it.
pub fn cpu_has_native_bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        // aarch64 and others: no cheap check here; assume the hardware is meant for it.
        true
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fp32" => Ok(Precision::Fp32),
            "bf16" => Ok(Precision::Bf16),
            other => Err(format!("precision must be fp32 or bf16, got `{other}`")),
        }
    }
}

/// How the learning rate evolves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    Fixed,
    /// rsl_rl's KL-adaptive rule, applied before every minibatch step.
    Adaptive,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PpoConfig {
    /// Discount factor γ.
    pub gamma: f64,
    /// GAE λ.
    pub lambda: f64,
    /// Surrogate clip ε: the probability ratio is clipped to [1 − ε, 1 + ε].
    pub clip_param: f64,
    /// Clip the value prediction to old ± clip_param and take the worse of both squared errors.
    pub clipped_value_loss: bool,
    /// Weight of the value loss in the total loss.
    pub value_loss_coef: f64,
    /// Weight of the entropy bonus (subtracted from the loss).
    pub entropy_coef: f64,
    /// Weight of the action-bounds loss: Σ over action dims of the squared excess of the
    /// Gaussian's mean beyond ±`bounds_limit`, averaged over samples (0: off). The env clips
    /// actions to [−1, 1], so a mean beyond that acts the same as ±1: the surrogate's gradient
    /// on it is noise and it random-walks outwards, where exploration noise no longer changes
    /// the executed action (the policy turns bang-bang). rl_games' `bounds_loss_coef`.
    pub bounds_loss_coef: f64,
    /// Where the bounds loss begins, in action units (just outside the executed range).
    pub bounds_limit: f64,
    /// Passes over the rollout per update.
    pub num_epochs: u32,
    /// Minibatches per epoch (flat samples for the MLP, env sequences for the LSTM).
    pub num_minibatches: u32,
    /// Sequence length of recurrent minibatches; must divide the rollout length.
    pub seq_len: u32,
    /// Initial Adam learning rate.
    pub learning_rate: f64,
    /// `fixed` or `adaptive` (KL-targeted).
    pub schedule: LrSchedule,
    /// KL the adaptive schedule aims at: lr ÷ 1.5 above 2×, × 1.5 below ½×.
    pub desired_kl: f64,
    /// Lower bound of the adaptive learning rate.
    pub lr_min: f64,
    /// Upper bound of the adaptive learning rate.
    pub lr_max: f64,
    /// Fixed learning rate of the value network (`critic.*` and `memory_c.*` parameters); 0 = the
    /// policy's rate. The KL-adaptive rate exists to bound how far the *policy* moves; with a
    /// small action σ it sits near 10⁻⁶, which also starves the critic of updates (and with it
    /// the advantages), though the critic's move does not enter the KL at all.
    pub critic_learning_rate: f64,
    /// Global gradient-norm clip.
    pub max_grad_norm: f64,
    /// Normalise advantages to zero mean and unit std within each minibatch.
    pub normalize_advantage_per_minibatch: bool,
    /// Adam β₁.
    pub adam_beta1: f64,
    /// Adam β₂.
    pub adam_beta2: f64,
    /// Adam ε.
    pub adam_eps: f64,
    /// Matrix-product precision of the update (`fp32` or `bf16`).
    pub precision: Precision,
    /// Seed of the minibatch shuffler.
    pub seed: u64,
    /// Optional demo-augmented PPO (off unless `demos.coef` or `demos.pretrain_steps` is set).
    pub demos: DemoConfig,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            lambda: 0.95,
            clip_param: 0.2,
            clipped_value_loss: true,
            value_loss_coef: 1.0,
            entropy_coef: 0.005,
            bounds_loss_coef: 0.0,
            bounds_limit: 1.1,
            num_epochs: 5,
            num_minibatches: 4,
            seq_len: 32,
            learning_rate: 3e-4,
            schedule: LrSchedule::Adaptive,
            desired_kl: 0.016,
            lr_min: 1e-5,
            lr_max: 1e-2,
            critic_learning_rate: 0.0,
            max_grad_norm: 1.0,
            normalize_advantage_per_minibatch: true,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            precision: Precision::Fp32,
            seed: 0,
            demos: DemoConfig::default(),
        }
    }
}

impl PpoConfig {
    /// Rejects values outside their meaningful range, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        let in_unit = |v: f64| (0.0..=1.0).contains(&v);
        if !in_unit(self.gamma) || !in_unit(self.lambda) {
            return Err(format!("ppo: gamma ({}) and lambda ({}) must lie in [0, 1]", self.gamma, self.lambda));
        }
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(self.clip_param) || !positive(self.learning_rate) || !positive(self.max_grad_norm) {
            return Err("ppo: clip_param, learning_rate and max_grad_norm must be positive".into());
        }
        if self.num_epochs == 0 || self.num_minibatches == 0 || self.seq_len == 0 {
            return Err("ppo: num_epochs, num_minibatches and seq_len must be at least 1".into());
        }
        let coef_ok = self.bounds_loss_coef.is_finite() && self.bounds_loss_coef >= 0.0;
        if !(coef_ok && positive(self.bounds_limit)) {
            return Err(format!(
                "ppo: bounds_loss_coef ({}) must be finite and ≥ 0 and bounds_limit ({}) positive",
                self.bounds_loss_coef, self.bounds_limit
            ));
        }
        if !positive(self.lr_min) || self.lr_min > self.lr_max {
            return Err(format!("ppo: need 0 < lr_min ({}) <= lr_max ({})", self.lr_min, self.lr_max));
        }
        if !(self.critic_learning_rate.is_finite() && self.critic_learning_rate >= 0.0) {
            return Err(format!(
                "ppo: critic_learning_rate ({}) must be finite and ≥ 0 (0 = the policy's rate)",
                self.critic_learning_rate
            ));
        }
        self.demos.validate()
    }

    /// The value network's learning rate when the policy's is `policy_lr`.
    pub fn critic_rate(&self, policy_lr: f64) -> f64 {
        if self.critic_learning_rate > 0.0 { self.critic_learning_rate } else { policy_lr }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_settings_out_of_range_are_refused_with_their_values() {
        assert!(PpoConfig::default().validate().is_ok());
        assert!(PpoConfig { bounds_loss_coef: 0.1, ..PpoConfig::default() }.validate().is_ok());
        for (coef, limit) in [(-0.1, 1.1), (f64::NAN, 1.1), (f64::INFINITY, 1.1), (0.1, 0.0), (0.1, -1.0)] {
            let err = PpoConfig { bounds_loss_coef: coef, bounds_limit: limit, ..PpoConfig::default() }
                .validate()
                .expect_err("out of range");
            assert!(err.contains("bounds_loss_coef") && err.contains(&format!("{limit}")), "{err}");
        }
    }

    #[test]
    fn critic_rate_follows_the_policy_unless_set_and_bad_values_are_refused() {
        let shared = PpoConfig::default();
        assert_eq!(shared.critic_rate(2e-6), 2e-6);
        let own = PpoConfig { critic_learning_rate: 1e-4, ..PpoConfig::default() };
        assert!(own.validate().is_ok());
        assert_eq!(own.critic_rate(2e-6), 1e-4);
        for bad in [-1e-4, f64::NAN, f64::INFINITY] {
            let err =
                PpoConfig { critic_learning_rate: bad, ..PpoConfig::default() }.validate().expect_err("out of range");
            assert!(err.contains("critic_learning_rate") && err.contains(&format!("{bad}")), "{err}");
        }
    }
}
