//! The teacher's Gaussian actor-critic: observation normaliser → (LSTM) → actor MLP giving action
//! means, a learned state-independent log-std, and a critic MLP giving the value. `act*` run without
//! gradients (actors, rollout), `evaluate` runs with them (the PPO update).
use tch::{Device, Kind, Tensor};

use super::ModelError;
use super::config::{ModelConfig, NetKind};
use super::gaussian;
use super::layers::Mlp;
use super::lstm::Lstm;
use super::normalizer::RunningNorm;

/// Hidden state of the recurrent teacher, carried by the caller between steps: `h` and `c` are
/// `[2, B, H]`, index 0 the actor's LSTM and index 1 the critic's.
#[derive(Debug)]
pub struct RecurrentState {
    pub h: Tensor,
    pub c: Tensor,
}

impl RecurrentState {
    pub fn zeros(config: &ModelConfig, batch: i64, device: Device) -> Self {
        let dims = [config.num_memories(), batch, config.lstm_hidden];
        Self { h: Tensor::zeros(dims, (Kind::Float, device)), c: Tensor::zeros(dims, (Kind::Float, device)) }
    }

    /// Zeroes the state of every env whose entry in `done` (`[B]`, bool or 0/1) is set, as an actor
    /// must do when an episode ends.
    pub fn reset_where(&mut self, done: &Tensor) -> Result<(), ModelError> {
        let keep = done.f_to_kind(Kind::Float)?.f_neg()?.f_add_scalar(1.0)?.f_view([1, -1, 1])?;
        self.h = self.h.f_mul(&keep)?;
        self.c = self.c.f_mul(&keep)?;
        Ok(())
    }

    /// The states of the envs at `index` (`[K]` int64), e.g. the sequences of one minibatch.
    pub fn select(&self, index: &Tensor) -> Result<Self, ModelError> {
        Ok(Self { h: self.h.f_index_select(1, index)?, c: self.c.f_index_select(1, index)? })
    }

    pub fn shallow_clone(&self) -> Self {
        Self { h: self.h.shallow_clone(), c: self.c.shallow_clone() }
    }
}

/// What one rollout step needs from the policy.
#[derive(Debug)]
pub struct ActOutput {
    /// Sampled actions `[B, A]`.
    pub action: Tensor,
    /// `log π(action)` `[B]`.
    pub log_prob: Tensor,
    /// Value estimate in return units (denormalised) `[B]`.
    pub value: Tensor,
    /// Action means `[B, A]` (and the std is `exp(log_std)`, the same for every sample).
    pub mean: Tensor,
    /// The state after this step (recurrent net only).
    pub state: Option<RecurrentState>,
}

/// Sequence information for evaluating the recurrent net on `[L, B, …]` chunks.
#[derive(Debug)]
pub struct SequenceContext<'a> {
    /// Hidden state at the start of each sequence (`[2, B, H]`).
    pub start: &'a RecurrentState,
    /// `[L, B]`, 1 where a new episode begins at that step inside the sequence (state reset there).
    pub episode_starts: &'a Tensor,
}

/// Differentiable quantities of the PPO loss.
#[derive(Debug)]
pub struct EvalOutput {
    pub log_prob: Tensor,
    pub entropy: Tensor,
    /// Raw critic output, in *normalised* return units when `normalize_value` is on.
    pub value: Tensor,
    pub mean: Tensor,
    pub std: Tensor,
}

#[derive(Debug)]
pub struct ActorCritic {
    pub config: ModelConfig,
    pub actor: Mlp,
    pub critic: Mlp,
    pub log_std: Tensor,
    pub memory_a: Option<Lstm>,
    pub memory_c: Option<Lstm>,
    pub obs_norm: RunningNorm,
    pub value_norm: RunningNorm,
    /// Kind of the matrix products: f32, or bf16 with the f32 parameters cast on the fly.
    pub compute_kind: Kind,
    device: Device,
}

impl ActorCritic {
    /// A freshly initialised network; `seed` fixes the initial weights.
    pub fn new(config: &ModelConfig, device: Device, seed: i64) -> Result<Self, ModelError> {
        config.validate().map_err(ModelError::Config)?;
        super::seeded::with_seed(seed, || Self::initialised(config, device))
    }

    fn initialised(config: &ModelConfig, device: Device) -> Result<Self, ModelError> {
        let head_in = config.head_input_dim();
        let (memory_a, memory_c) = match config.kind {
            NetKind::Mlp => (None, None),
            NetKind::Lstm => (
                Some(Lstm::new(config.obs_dim, config.lstm_hidden, device)?),
                Some(Lstm::new(config.obs_dim, config.lstm_hidden, device)?),
            ),
        };
        let init: Vec<f32> = (0..config.action_dim as usize)
            .map(|i| config.init_log_std_per_dim.get(i).copied().unwrap_or(config.init_log_std) as f32)
            .collect();
        let log_std = Tensor::from_slice(&init).f_to_device(device)?.set_requires_grad(true);
        let actor = Mlp::new(head_in, &config.hidden, config.action_dim, device)?;
        if let (Some(last), false) = (actor.layers.last(), config.init_action_mean_per_dim.is_empty()) {
            let offset: Vec<f32> = config.init_action_mean_per_dim.iter().map(|&v| v as f32).collect();
            let offset = Tensor::from_slice(&offset).f_to_device(device)?;
            // In place on the parameter itself (a shallow clone shares its storage).
            let _shifted = tch::no_grad(|| last.bias.shallow_clone().f_add_(&offset))?;
        }
        Ok(Self {
            actor,
            critic: Mlp::new(head_in, &config.hidden, 1, device)?,
            log_std,
            memory_a,
            memory_c,
            obs_norm: RunningNorm::new(config.obs_dim, device),
            value_norm: RunningNorm::new(1, device),
            compute_kind: Kind::Float,
            config: config.clone(),
            device,
        })
    }

    pub fn device(&self) -> Device {
        self.device
    }

    pub fn is_recurrent(&self) -> bool {
        self.config.kind == NetKind::Lstm
    }

    /// Trainable parameters with their stable names (the optimiser's and the checkpoint's order).
    pub fn parameters(&self) -> Vec<(String, &Tensor)> {
        let mut out = Vec::new();
        if let Some(m) = &self.memory_a {
            m.named("memory_a", &mut out);
        }
        if let Some(m) = &self.memory_c {
            m.named("memory_c", &mut out);
        }
        self.actor.named("actor", &mut out);
        self.critic.named("critic", &mut out);
        out.push(("log_std".to_owned(), &self.log_std));
        out
    }

    /// Non-trainable state that travels with the weights (normaliser statistics).
    pub fn buffers(&self) -> Vec<(String, &Tensor)> {
        let mut out = self.obs_norm.named("obs_norm");
        out.extend(self.value_norm.named("value_norm"));
        out
    }

    /// Parameters followed by buffers: everything a weights file holds.
    pub fn named_tensors(&self) -> Vec<(String, &Tensor)> {
        let mut out = self.parameters();
        out.extend(self.buffers());
        out
    }

    fn check_obs(&self, obs: &Tensor) -> Result<(), ModelError> {
        let last = obs.size().last().copied().unwrap_or(0);
        if last != self.config.obs_dim {
            return Err(ModelError::Input {
                what: "observation width",
                expected: self.config.obs_dim.to_string(),
                found: format!("shape {:?}", obs.size()),
            });
        }
        Ok(())
    }

    /// Normalised observations through the LSTMs (if any): inputs of the actor and critic heads.
    fn features(
        &self,
        obs: &Tensor,
        seq: Option<(&RecurrentState, Option<&Tensor>)>,
    ) -> Result<(Tensor, Tensor, Option<RecurrentState>), ModelError> {
        self.check_obs(obs)?;
        let x = if self.config.normalize_obs {
            self.obs_norm.normalize(obs, Some(self.config.obs_clip))?
        } else {
            obs.shallow_clone()
        };
        let (Some(mem_a), Some(mem_c)) = (&self.memory_a, &self.memory_c) else {
            return Ok((x.shallow_clone(), x, None));
        };
        let Some((state, reset)) = seq else {
            return Err(ModelError::Input {
                what: "recurrent state",
                expected: "an LSTM (h, c) state".into(),
                found: "none".into(),
            });
        };
        let (out_a, h_a, c_a) = mem_a.forward(&x, &state.h.f_get(0)?, &state.c.f_get(0)?, reset, self.compute_kind)?;
        let (out_c, h_c, c_c) = mem_c.forward(&x, &state.h.f_get(1)?, &state.c.f_get(1)?, reset, self.compute_kind)?;
        let next = RecurrentState { h: Tensor::f_stack(&[h_a, h_c], 0)?, c: Tensor::f_stack(&[c_a, c_c], 0)? };
        Ok((out_a, out_c, Some(next)))
    }

    fn heads(&self, feat_a: &Tensor, feat_c: &Tensor) -> Result<(Tensor, Tensor), ModelError> {
        let mean = self.actor.forward(feat_a, self.compute_kind)?.f_to_kind(Kind::Float)?;
        let value = self.critic.forward(feat_c, self.compute_kind)?.f_to_kind(Kind::Float)?.f_squeeze_dim(-1)?;
        Ok((mean, value))
    }

    fn denormalized(&self, value: &Tensor) -> Result<Tensor, ModelError> {
        if !self.config.normalize_value {
            return Ok(value.shallow_clone());
        }
        Ok(self.value_norm.denormalize(&value.f_unsqueeze(-1)?)?.f_squeeze_dim(-1)?)
    }

    /// One step for `B` envs (`obs` `[B, D]`); `state` is required for the recurrent net.
    fn step(
        &self,
        obs: &Tensor,
        state: Option<&RecurrentState>,
    ) -> Result<(Tensor, Tensor, Option<RecurrentState>), ModelError> {
        let _guard = tch::no_grad_guard();
        if self.is_recurrent() {
            let seq = state.map(|s| (s, None));
            let (a, c, next) = self.features(&obs.f_unsqueeze(0)?, seq)?;
            let (mean, value) = self.heads(&a.f_squeeze_dim(0)?, &c.f_squeeze_dim(0)?)?;
            Ok((mean, self.denormalized(&value)?, next))
        } else {
            let (a, c, _) = self.features(obs, None)?;
            let (mean, value) = self.heads(&a, &c)?;
            Ok((mean, self.denormalized(&value)?, None))
        }
    }

    /// Samples actions for a rollout step; the same `seed`, inputs and weights give the same actions.
    pub fn act(&self, obs: &Tensor, state: Option<&RecurrentState>, seed: i64) -> Result<ActOutput, ModelError> {
        let count = obs.size().first().copied().unwrap_or(0).max(0) * self.config.action_dim;
        self.act_with_noise(obs, state, &gaussian::standard_normal(seed as u64, count as usize))
    }

    /// Actions `μ + σ ε` for the caller's unit-variance noise `eps` (`[B, A]` row-major), e.g.
    /// temporally correlated noise; `log_prob` is the per-step Gaussian density either way.
    pub fn act_with_noise(
        &self,
        obs: &Tensor,
        state: Option<&RecurrentState>,
        eps: &[f32],
    ) -> Result<ActOutput, ModelError> {
        let (mean, value, state) = self.step(obs, state)?;
        let _guard = tch::no_grad_guard();
        let log_std = self.log_std.f_detach()?;
        let action = gaussian::sample_with_noise(&mean, &log_std, eps)?;
        let log_prob = gaussian::log_prob(&action, &mean, &log_std)?;
        Ok(ActOutput { action, log_prob, value, mean, state })
    }

    /// The action means (evaluation and deployment) and the next recurrent state.
    pub fn act_deterministic(
        &self,
        obs: &Tensor,
        state: Option<&RecurrentState>,
    ) -> Result<(Tensor, Option<RecurrentState>), ModelError> {
        let (mean, _, state) = self.step(obs, state)?;
        Ok((mean, state))
    }

    /// Differentiable action means of a feed-forward net for `obs` `[B, D]` (the behaviour-cloning
    /// term of demo-augmented PPO). Recurrent nets are refused: single demo steps carry no state.
    pub fn action_mean(&self, obs: &Tensor) -> Result<Tensor, ModelError> {
        if self.is_recurrent() {
            return Err(ModelError::Input {
                what: "demonstration steps",
                expected: "a feed-forward (mlp) teacher".into(),
                found: "an LSTM teacher".into(),
            });
        }
        let (a, _, _) = self.features(obs, None)?;
        Ok(self.actor.forward(&a, self.compute_kind)?.f_to_kind(Kind::Float)?)
    }

    /// Value estimates in return units, e.g. to bootstrap from the observation after a rollout.
    pub fn value(&self, obs: &Tensor, state: Option<&RecurrentState>) -> Result<Tensor, ModelError> {
        Ok(self.step(obs, state)?.1)
    }

    /// Log-probabilities, entropies and values with gradients. MLP: `obs` `[B, D]`, `actions`
    /// `[B, A]`. LSTM: `[L, B, D]` and `[L, B, A]` with the sequence context, outputs `[L, B]`.
    pub fn evaluate(
        &self,
        obs: &Tensor,
        actions: &Tensor,
        seq: Option<SequenceContext<'_>>,
    ) -> Result<EvalOutput, ModelError> {
        let (a, c, _) = self.features(obs, seq.map(|s| (s.start, Some(s.episode_starts))))?;
        let (mean, value) = self.heads(&a, &c)?;
        let log_prob = gaussian::log_prob(actions, &mean, &self.log_std)?;
        let entropy = gaussian::entropy(&mean, &self.log_std)?;
        let std = self.log_std.f_exp()?.f_expand_as(&mean)?;
        Ok(EvalOutput { log_prob, entropy, value, mean, std })
    }

    /// Total element count of the trainable parameters.
    pub fn num_parameters(&self) -> i64 {
        self.parameters().iter().map(|(_, t)| t.numel() as i64).sum()
    }

    /// Sets the matrix-product kind (`Kind::Float` or `Kind::BFloat16`).
    pub fn set_compute_kind(&mut self, kind: Kind) {
        self.compute_kind = kind;
    }
}
