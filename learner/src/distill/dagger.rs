//! The DAgger update: minibatches of freshly sampled windows, the masked MSE between the student's
//! actions and the teacher's action means (clipped to the action bounds), gradient-norm clip and
//! Adam (the learner's own, so the moments checkpoint like the teacher's). The student's
//! proprioception statistics absorb each episode as it is ingested — before any update trains on
//! it, like rsl_rl's distillation.
use serde::{Deserialize, Serialize};
use tch::{Kind, Tensor};

use promptpick_common::models::StudentPolicy;

use super::DistillError;
use super::config::{DaggerConfig, beta_schedule, learning_rate_schedule};
use super::dataset::EpisodeDataset;
use super::episode::Episode;
use super::window::{WindowBatch, sample_windows};
use crate::algorithms::adam::{Adam, clip_grad_norm, zero_grad};
use crate::storage::Shuffler;

#[derive(Debug)]
pub struct Dagger {
    pub config: DaggerConfig,
    pub policy: StudentPolicy,
    pub optimizer: Adam,
    pub rng: Shuffler,
    /// Updates done so far (drives β; saved in checkpoints).
    pub updates: u64,
}

/// What one update did, averaged over its minibatch steps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DaggerStats {
    /// Masked MSE per action dimension.
    pub loss: f64,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f64,
    /// β for the actors after this update.
    pub beta: f64,
    pub minibatch_steps: u64,
    /// Steps that carried the loss.
    pub samples: u64,
    pub dataset_steps: u64,
    pub dataset_episodes: u64,
}

impl Dagger {
    pub fn new(policy: StudentPolicy, config: DaggerConfig) -> Result<Self, DistillError> {
        config.validate().map_err(DistillError::Config)?;
        let optimizer = {
            let params = policy.parameters();
            let refs: Vec<&Tensor> = params.iter().map(|(_, t)| *t).collect();
            Adam::new(&refs, config.adam_beta1, config.adam_beta2, config.adam_eps)?
        };
        Ok(Self { rng: Shuffler::new(config.seed), config, policy, optimizer, updates: 0 })
    }

    /// Probability that an actor executes the teacher's action now.
    pub fn beta(&self) -> f64 {
        beta_schedule(&self.config, self.updates)
    }

    /// Step size of the next gradient step.
    pub fn learning_rate(&self) -> f64 {
        learning_rate_schedule(&self.config, self.updates)
    }

    /// Folds the episode's proprioception into the normaliser, then stores the episode.
    pub fn ingest(&mut self, dataset: &mut EpisodeDataset, episode: Episode) -> Result<(), DistillError> {
        self.policy.encoder.proprio_norm.update(&episode.proprio)?;
        dataset.push(episode);
        Ok(())
    }

    /// Masked mean squared error of the student on `batch` (differentiable) and the loss-step count.
    pub fn loss(&self, batch: &WindowBatch) -> Result<(Tensor, f64), DistillError> {
        let k = batch.proprio.size()[1];
        let state = self.policy.zero_state(k);
        // The dataset lives on the host; a CUDA learner moves each minibatch over (no-op on the CPU).
        let dev = self.policy.device();
        let on = |t: &Tensor| t.f_to_device(dev);
        let (proprio, cloud, starts) = (on(&batch.proprio)?, on(&batch.cloud)?, on(&batch.episode_starts)?);
        let (teacher, mask) = (on(&batch.teacher_mean)?, on(&batch.loss_mask)?);
        let (actions, _) = self.policy.forward_sequence(&proprio, &cloud, &starts, &state)?;
        // The label is the action the teacher would execute: its mean clipped to the action bounds,
        // as the env clips it. A mean past ±1 (PPO's Gaussian mean is unbounded) acts exactly like
        // ±1, and asking the student for the excess spends capacity on what changes nothing.
        let teacher = teacher.f_clamp(-1.0, 1.0)?;
        let sq = actions.f_sub(&teacher)?.f_square()?.f_mean_dim(-1, false, Kind::Float)?;
        let count = f64::try_from(mask.f_sum(Kind::Float)?)?;
        let loss = sq.f_mul(&mask)?.f_sum(Kind::Float)?.f_div_scalar(count.max(1.0))?;
        Ok((loss, count))
    }

    /// One gradient step on `batch`; returns (loss, grad norm, loss steps).
    pub fn train_step(&mut self, batch: &WindowBatch) -> Result<(f64, f64, f64), DistillError> {
        let params = self.policy.parameters();
        let refs: Vec<&Tensor> = params.iter().map(|(_, t)| *t).collect();
        zero_grad(&refs);
        let (loss, count) = self.loss(batch)?;
        let value = f64::try_from(&loss)?;
        if !value.is_finite() {
            return Err(DistillError::NonFinite { what: "loss", value });
        }
        loss.f_backward()?;
        let grad_norm = clip_grad_norm(&refs, self.config.max_grad_norm)?;
        if !grad_norm.is_finite() {
            return Err(DistillError::NonFinite { what: "gradient norm", value: grad_norm });
        }
        self.optimizer.step(&refs, self.learning_rate())?;
        Ok((value, grad_norm, count))
    }

    /// `minibatches_per_update` gradient steps on windows drawn from `dataset`; advances β.
    pub fn update(&mut self, dataset: &EpisodeDataset) -> Result<DaggerStats, DistillError> {
        let cfg = self.config.clone();
        let mut stats = DaggerStats::default();
        for _ in 0..cfg.minibatches_per_update {
            let batch = sample_windows(dataset, cfg.window, cfg.burn_in, cfg.windows_per_batch, &mut self.rng)?;
            let (loss, grad_norm, count) = self.train_step(&batch)?;
            stats.loss += loss;
            stats.grad_norm += grad_norm;
            stats.samples += count as u64;
            stats.minibatch_steps += 1;
        }
        let n = stats.minibatch_steps.max(1) as f64;
        stats.loss /= n;
        stats.grad_norm /= n;
        self.updates += 1;
        stats.beta = self.beta();
        stats.dataset_steps = dataset.steps() as u64;
        stats.dataset_episodes = dataset.num_episodes() as u64;
        Ok(stats)
    }

    /// Loss on `batch` without gradients (held-out evaluation).
    pub fn evaluate(&self, batch: &WindowBatch) -> Result<f64, DistillError> {
        let _guard = tch::no_grad_guard();
        Ok(f64::try_from(&self.loss(batch)?.0)?)
    }
}
