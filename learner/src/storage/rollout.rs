//! The rollout buffer: every per-step quantity PPO needs, as `[T, M, …]` tensors (T steps of M envs).
//! Actors' chunks are written into a time × env block; GAE then fills advantages and returns.
use tch::{Device, Kind, Tensor};
use thiserror::Error;

use promptpick_common::models::{ModelConfig, ModelError};

use super::gae::gae;

#[derive(Debug, Error)]
pub enum StorageError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("rollout block `{field}` has shape {found:?}, expected {expected:?}")]
    Shape { field: &'static str, expected: Vec<i64>, found: Vec<i64> },
    #[error("rollout block at step {step} env {env} of extent {steps}×{envs} exceeds the {t}×{m} storage")]
    OutOfRange { step: i64, env: i64, steps: i64, envs: i64, t: i64, m: i64 },
    #[error("{0}")]
    Config(String),
}

/// Sizes of a rollout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RolloutShape {
    pub steps: i64,
    pub envs: i64,
    pub obs_dim: i64,
    pub action_dim: i64,
    /// `(memories, hidden)` of the recurrent net, `None` for the MLP.
    pub recurrent: Option<(i64, i64)>,
}

impl RolloutShape {
    pub fn for_model(config: &ModelConfig, steps: i64, envs: i64) -> Self {
        let recurrent = (config.num_memories() > 0).then_some((config.num_memories(), config.lstm_hidden));
        Self { steps, envs, obs_dim: config.obs_dim, action_dim: config.action_dim, recurrent }
    }
}

/// A block of `t` steps × `m` envs (t = 1 for a single step): every tensor has leading dims `[t, m]`;
/// the hidden states are `[t, memories, m, H]` and are the states *fed into* the policy at each step.
#[derive(Debug)]
pub struct Transition {
    pub obs: Tensor,
    pub actions: Tensor,
    pub log_probs: Tensor,
    pub values: Tensor,
    pub rewards: Tensor,
    /// 1 where the episode ended after this step (terminated or truncated).
    pub dones: Tensor,
    /// 1 where it ended by time-out (a subset of `dones`).
    pub truncated: Tensor,
    pub action_mean: Tensor,
    pub action_std: Tensor,
    pub hidden_h: Option<Tensor>,
    pub hidden_c: Option<Tensor>,
}

#[derive(Debug)]
pub struct RolloutStorage {
    pub shape: RolloutShape,
    pub obs: Tensor,
    pub actions: Tensor,
    pub log_probs: Tensor,
    pub values: Tensor,
    pub rewards: Tensor,
    pub dones: Tensor,
    pub truncated: Tensor,
    pub action_mean: Tensor,
    pub action_std: Tensor,
    pub hidden_h: Option<Tensor>,
    pub hidden_c: Option<Tensor>,
    pub advantages: Tensor,
    pub returns: Tensor,
    /// Log-probabilities `[T, M]` of the taken actions under the learner's policy before this
    /// update (the *proximal* policy), set when some samples came from an older policy
    /// (asynchronous collection, lag > 0). Then the surrogate's ratio and clip are taken against
    /// this policy and each sample's advantage is weighted by π_prox / π_behaviour (decoupled
    /// PPO, Hilton et al. 2021): lagged data no longer starts the update half-clipped.
    pub proximal_log_probs: Option<Tensor>,
    /// Next step written by [`add`](Self::add).
    pub cursor: i64,
}

impl RolloutStorage {
    pub fn new(shape: RolloutShape, device: Device) -> Self {
        let RolloutShape { steps: t, envs: m, obs_dim, action_dim, recurrent } = shape;
        let f = (Kind::Float, device);
        let hidden = recurrent.map(|(s, h)| Tensor::zeros([t, s, m, h], f));
        Self {
            shape,
            obs: Tensor::zeros([t, m, obs_dim], f),
            actions: Tensor::zeros([t, m, action_dim], f),
            log_probs: Tensor::zeros([t, m], f),
            values: Tensor::zeros([t, m], f),
            rewards: Tensor::zeros([t, m], f),
            dones: Tensor::zeros([t, m], f),
            truncated: Tensor::zeros([t, m], f),
            action_mean: Tensor::zeros([t, m, action_dim], f),
            action_std: Tensor::ones([t, m, action_dim], f),
            hidden_c: hidden.as_ref().map(Tensor::zeros_like),
            hidden_h: hidden,
            advantages: Tensor::zeros([t, m], f),
            returns: Tensor::zeros([t, m], f),
            proximal_log_probs: None,
            cursor: 0,
        }
    }

    pub fn is_full(&self) -> bool {
        self.cursor >= self.shape.steps
    }

    pub fn clear(&mut self) {
        self.cursor = 0;
    }

    /// Appends one step for all M envs (tensors `[M, …]`, hidden `[memories, M, H]`).
    pub fn add(&mut self, step: &Transition) -> Result<(), StorageError> {
        let lift = |t: &Tensor| t.f_unsqueeze(0);
        let block = Transition {
            obs: lift(&step.obs)?,
            actions: lift(&step.actions)?,
            log_probs: lift(&step.log_probs)?,
            values: lift(&step.values)?,
            rewards: lift(&step.rewards)?,
            dones: lift(&step.dones)?,
            truncated: lift(&step.truncated)?,
            action_mean: lift(&step.action_mean)?,
            action_std: lift(&step.action_std)?.f_expand_as(&lift(&step.action_mean)?)?,
            hidden_h: step.hidden_h.as_ref().map(lift).transpose()?,
            hidden_c: step.hidden_c.as_ref().map(lift).transpose()?,
        };
        self.write(self.cursor, 0, &block)?;
        self.cursor += 1;
        Ok(())
    }

    /// Writes a `[t, m, …]` block at (`step`, `env`), e.g. one actor's chunk of its env slice.
    pub fn write(&mut self, step: i64, env: i64, block: &Transition) -> Result<(), StorageError> {
        let dims = block.obs.size();
        let (t, m) = (dims.first().copied().unwrap_or(0), dims.get(1).copied().unwrap_or(0));
        let s = self.shape;
        if step < 0 || env < 0 || step + t > s.steps || env + m > s.envs {
            return Err(StorageError::OutOfRange { step, env, steps: t, envs: m, t: s.steps, m: s.envs });
        }
        let _guard = tch::no_grad_guard();
        let put = |dst: &Tensor, src: &Tensor, field: &'static str, tail: &[i64]| -> Result<(), StorageError> {
            let mut expected = vec![t, m];
            expected.extend_from_slice(tail);
            if src.size() != expected {
                return Err(StorageError::Shape { field, expected, found: src.size() });
            }
            let mut view = dst.f_narrow(0, step, t)?.f_narrow(1, env, m)?;
            view.f_copy_(&src.f_to_kind(Kind::Float)?)?;
            Ok(())
        };
        put(&self.obs, &block.obs, "obs", &[s.obs_dim])?;
        put(&self.actions, &block.actions, "actions", &[s.action_dim])?;
        put(&self.log_probs, &block.log_probs, "log_probs", &[])?;
        put(&self.values, &block.values, "values", &[])?;
        put(&self.rewards, &block.rewards, "rewards", &[])?;
        put(&self.dones, &block.dones, "dones", &[])?;
        put(&self.truncated, &block.truncated, "truncated", &[])?;
        put(&self.action_mean, &block.action_mean, "action_mean", &[s.action_dim])?;
        put(&self.action_std, &block.action_std, "action_std", &[s.action_dim])?;
        if let (Some((mems, hid)), Some(hh), Some(hc)) = (s.recurrent, &self.hidden_h, &self.hidden_c) {
            let (Some(bh), Some(bc)) = (&block.hidden_h, &block.hidden_c) else {
                return Err(StorageError::Config("recurrent storage needs hidden_h and hidden_c".into()));
            };
            // Hidden states are [t, memories, m, H]: the env axis is 2.
            for (dst, src, field) in [(hh, bh, "hidden_h"), (hc, bc, "hidden_c")] {
                let expected = vec![t, mems, m, hid];
                if src.size() != expected {
                    return Err(StorageError::Shape { field, expected, found: src.size() });
                }
                dst.f_narrow(0, step, t)?.f_narrow(2, env, m)?.f_copy_(src)?;
            }
        }
        Ok(())
    }

    /// Fills `advantages` and `returns` by GAE(γ, λ), bootstrapping from `last_values` (`[M]`).
    pub fn compute_returns(&mut self, last_values: &Tensor, gamma: f64, lambda: f64) -> Result<(), StorageError> {
        let out = gae(&self.rewards, &self.values, &self.dones, &self.truncated, last_values, gamma, lambda)?;
        self.advantages = out.advantages;
        self.returns = out.returns;
        Ok(())
    }

    pub fn num_samples(&self) -> i64 {
        self.shape.steps * self.shape.envs
    }
}
