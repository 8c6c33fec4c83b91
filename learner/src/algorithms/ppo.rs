//! Proximal Policy Optimisation over a filled [`RolloutStorage`]: epochs × minibatches of the
//! clipped objective with the KL-adaptive learning rate, gradient-norm clipping and Adam.
//!
//! Normaliser timing: the value statistics absorb this rollout's returns *before* the epochs (so
//! the targets are in the units being trained), the observation statistics absorb its observations
//! *after* them. The observation normaliser the update trains through is therefore exactly the one
//! the actors used to produce the rollout, and the probability ratio starts at 1.
use tch::{Kind, Tensor};

use promptpick_common::models::{ActorCritic, SequenceContext, gaussian};

use super::adam::{Adam, clip_grad_norm, zero_grad};
use super::demo_term::DemoTerm;
use super::lr_schedule::adapt_learning_rate;
use super::ppo_config::{LrSchedule, PpoConfig, Precision, cpu_has_native_bf16};
use super::ppo_loss::{LossInputs, LossTerms, action_bounds_loss, ppo_loss};
use super::{Algorithm, AlgorithmError, UpdateStats};
use crate::storage::{MiniBatch, RolloutStorage, Shuffler};

#[derive(Debug)]
pub struct Ppo {
    pub config: PpoConfig,
    pub policy: ActorCritic,
    pub optimizer: Adam,
    /// Current learning rate (moved by the adaptive schedule, saved in checkpoints).
    pub learning_rate: f64,
    pub shuffler: Shuffler,
    /// Demo-augmented PPO's behaviour-cloning term, when configured (attached by the learner).
    pub demo: Option<DemoTerm>,
}

/// Loss terms of one minibatch plus the KL of the policy move so far.
#[derive(Debug)]
pub struct MiniBatchLoss {
    pub terms: LossTerms,
    pub kl: Tensor,
}

impl Ppo {
    pub fn new(mut policy: ActorCritic, config: PpoConfig) -> Result<Self, AlgorithmError> {
        config.validate().map_err(AlgorithmError::Config)?;
        apply_precision(&mut policy, config.precision);
        let optimizer = {
            let params = policy.parameters();
            let refs: Vec<&Tensor> = params.iter().map(|(_, t)| *t).collect();
            Adam::new(&refs, config.adam_beta1, config.adam_beta2, config.adam_eps)?
        };
        Ok(Self {
            learning_rate: config.learning_rate,
            shuffler: Shuffler::new(config.seed),
            config,
            policy,
            optimizer,
            demo: None,
        })
    }

    /// Replaces the settings of a built update (a resumed run re-tuned from its `config.toml`),
    /// with everything derived from them: the precision of the matrix products too, which the
    /// network holds. The optimiser's moments and the adaptive learning rate are state and stay.
    pub fn reconfigure(&mut self, config: PpoConfig) -> Result<(), AlgorithmError> {
        config.validate().map_err(AlgorithmError::Config)?;
        apply_precision(&mut self.policy, config.precision);
        self.config = config;
        Ok(())
    }

    /// The differentiable loss of one minibatch (advantage and value-target normalisation included).
    pub fn minibatch_loss(&self, mb: &MiniBatch) -> Result<MiniBatchLoss, AlgorithmError> {
        let cfg = &self.config;
        let seq = mb.sequence.as_ref().map(|(start, episode_starts)| SequenceContext { start, episode_starts });
        let eval = self.policy.evaluate(&mb.obs, &mb.actions, seq)?;
        let kl = tch::no_grad(|| -> Result<Tensor, AlgorithmError> {
            let kl = gaussian::kl_divergence(&mb.old_mean, &mb.old_std, &eval.mean.detach(), &eval.std.detach())?;
            Ok(kl.f_mean(Kind::Float)?)
        })?;
        let advantages = if cfg.normalize_advantage_per_minibatch {
            let std = mb.advantages.f_std(true)?.f_add_scalar(1e-8)?;
            mb.advantages.f_sub(&mb.advantages.f_mean(Kind::Float)?)?.f_div(&std)?
        } else {
            mb.advantages.shallow_clone()
        };
        // Decoupled PPO: w·min(r·A, clip(r)·A) = min(r·wA, clip(r)·wA) for w > 0, so weighting the
        // advantage leaves the clipped loss itself (and its PyTorch check) as it is.
        let advantages = match &mb.behaviour_weight {
            Some(w) => advantages.f_mul(w)?,
            None => advantages,
        };
        let (returns, old_values) = if self.policy.config.normalize_value {
            let norm = |t: &Tensor| -> Result<Tensor, AlgorithmError> {
                Ok(self.policy.value_norm.normalize(&t.f_unsqueeze(-1)?, None)?.f_squeeze_dim(-1)?)
            };
            (norm(&mb.returns)?, norm(&mb.old_values)?)
        } else {
            (mb.returns.shallow_clone(), mb.old_values.shallow_clone())
        };
        let inputs = LossInputs {
            log_prob: &eval.log_prob,
            old_log_prob: &mb.old_log_probs,
            advantages: &advantages,
            value: &eval.value,
            old_value: &old_values,
            returns: &returns,
            entropy: &eval.entropy,
        };
        let mut terms =
            ppo_loss(&inputs, cfg.clip_param, cfg.clipped_value_loss, cfg.value_loss_coef, cfg.entropy_coef)?;
        if cfg.bounds_loss_coef > 0.0 {
            let bounds = action_bounds_loss(&eval.mean, cfg.bounds_limit)?;
            terms.total = terms.total.f_add(&bounds.f_mul_scalar(cfg.bounds_loss_coef)?)?;
        }
        Ok(MiniBatchLoss { terms, kl })
    }

    /// One optimiser step on `mb`; returns (loss terms, KL, grad norm before clipping) and the
    /// behaviour-cloning loss when demo augmentation is on.
    pub fn train_step(&mut self, mb: &MiniBatch) -> Result<(MiniBatchLoss, f64, Option<f64>), AlgorithmError> {
        let mut loss = self.minibatch_loss(mb)?;
        let mut demo_loss = None;
        if let Some(demo) = self.demo.as_mut().filter(|d| d.weight() > 0.0) {
            let bc = demo.loss(&self.policy)?;
            demo_loss = Some(f64::try_from(&bc)?);
            loss.terms.total = loss.terms.total.f_add(&bc.f_mul_scalar(demo.weight())?)?;
        }
        if self.config.schedule == LrSchedule::Adaptive {
            let kl = f64::try_from(&loss.kl)?;
            let c = &self.config;
            self.learning_rate = adapt_learning_rate(self.learning_rate, kl, c.desired_kl, c.lr_min, c.lr_max);
        }
        let params = self.policy.parameters();
        let refs: Vec<&Tensor> = params.iter().map(|(_, t)| *t).collect();
        let critic_lr = self.config.critic_rate(self.learning_rate);
        let rates: Vec<f64> = params
            .iter()
            .map(|(name, _)| if is_value_parameter(name) { critic_lr } else { self.learning_rate })
            .collect();
        zero_grad(&refs);
        loss.terms.total.f_backward()?;
        let grad_norm = clip_grad_norm(&refs, self.config.max_grad_norm)?;
        if !grad_norm.is_finite() {
            return Err(AlgorithmError::NonFinite { what: "gradient norm", value: grad_norm });
        }
        self.optimizer.step_with_rates(&refs, &rates)?;
        Ok((loss, grad_norm, demo_loss))
    }

    fn minibatches(&mut self, storage: &RolloutStorage) -> Result<Vec<MiniBatch>, AlgorithmError> {
        let n = i64::from(self.config.num_minibatches);
        Ok(if self.policy.is_recurrent() {
            storage.sequence_minibatches(i64::from(self.config.seq_len), n, &mut self.shuffler)?
        } else {
            storage.flat_minibatches(n, &mut self.shuffler)?
        })
    }
}

/// Parameters of the value network (its MLP and, for the LSTM teacher, its own memory), which
/// `ppo.critic_learning_rate` drives; everything else belongs to the policy.
fn is_value_parameter(name: &str) -> bool {
    name.starts_with("critic.") || name.starts_with("memory_c.")
}

impl Algorithm for Ppo {
    fn update(&mut self, storage: &RolloutStorage) -> Result<UpdateStats, AlgorithmError> {
        if self.policy.config.normalize_value {
            self.policy.value_norm.update(&storage.returns.f_reshape([-1, 1])?)?;
        }
        // Diagnostics: PROMPTPICK_TRACE_KL=1 prints every minibatch step's KL and clip fraction.
        let trace_kl = std::env::var_os("PROMPTPICK_TRACE_KL").is_some();
        let mut sums = [0.0f64; 6];
        let (mut demo_sum, mut demo_steps) = (0.0f64, 0u64);
        let demo_weight = self.demo.as_ref().map_or(0.0, DemoTerm::weight);
        let mut steps = 0u64;
        let mut samples = 0u64;
        for _ in 0..self.config.num_epochs {
            for mb in self.minibatches(storage)? {
                let (loss, grad_norm, demo_loss) = self.train_step(&mb)?;
                if let Some(d) = demo_loss {
                    demo_sum += d;
                    demo_steps += 1;
                }
                let t = &loss.terms;
                if trace_kl {
                    eprintln!(
                        "ppo step {steps}: kl {:.3e} clip {:.3} lr {:.2e} grad_norm {grad_norm:.3}",
                        f64::try_from(&loss.kl)?,
                        f64::try_from(&t.clip_fraction)?,
                        self.learning_rate
                    );
                }
                let vals = [&t.policy, &t.value, &t.entropy, &loss.kl, &t.clip_fraction];
                for (s, v) in sums.iter_mut().zip(vals) {
                    *s += f64::try_from(v)?;
                }
                sums[5] += grad_norm;
                steps += 1;
                samples += mb.num_samples() as u64;
            }
        }
        self.policy.obs_norm.update(&storage.obs.f_reshape([-1, storage.shape.obs_dim])?)?;
        if let Some(demo) = self.demo.as_mut() {
            demo.updates += 1;
        }
        let mean = |i: usize| sums[i] / steps.max(1) as f64;
        let stats = UpdateStats {
            policy_loss: mean(0),
            value_loss: mean(1),
            entropy: mean(2),
            kl: mean(3),
            learning_rate: self.learning_rate,
            clip_fraction: mean(4),
            grad_norm: mean(5),
            demo_loss: if demo_steps > 0 { demo_sum / demo_steps as f64 } else { 0.0 },
            demo_weight,
            minibatch_steps: steps,
            samples,
        };
        if !(stats.policy_loss.is_finite() && stats.value_loss.is_finite()) {
            return Err(AlgorithmError::NonFinite { what: "loss", value: stats.policy_loss + stats.value_loss });
        }
        Ok(stats)
    }
}

/// Sets the network's matrix-product precision, warning where bf16 would be emulated.
fn apply_precision(policy: &mut ActorCritic, precision: Precision) {
    if precision == Precision::Bf16 && policy.device() == tch::Device::Cpu && !cpu_has_native_bf16() {
        tracing::warn!(
            "ppo.precision = bf16 on a CPU without native bf16 (no avx512_bf16): libtorch emulates it, \
             expect updates many times slower than fp32 (docs/benchmarks.md)"
        );
    }
    policy.set_compute_kind(precision.kind());
}

#[cfg(test)]
mod tests {
    use super::{Ppo, PpoConfig, Precision, is_value_parameter};
    use promptpick_common::models::{ActorCritic, ModelConfig, NetKind};

    #[test]
    fn reconfiguring_the_precision_reaches_the_network() {
        let config = ModelConfig { hidden: vec![8], ..ModelConfig::default() };
        let policy = ActorCritic::new(&config, tch::Device::Cpu, 0).expect("small actor-critic");
        let mut ppo = Ppo::new(policy, PpoConfig::default()).expect("default PPO");
        assert_eq!(ppo.policy.compute_kind, tch::Kind::Float);
        let bf16 = PpoConfig { precision: Precision::Bf16, ..PpoConfig::default() };
        ppo.reconfigure(bf16.clone()).expect("valid settings");
        assert_eq!(ppo.policy.compute_kind, tch::Kind::BFloat16, "a resumed run's ppo.precision must apply");
        assert_eq!(ppo.config, bf16);
        ppo.reconfigure(PpoConfig::default()).expect("valid settings");
        assert_eq!(ppo.policy.compute_kind, tch::Kind::Float);
        let bad = PpoConfig { num_epochs: 0, ..PpoConfig::default() };
        assert!(ppo.reconfigure(bad).is_err(), "invalid settings are refused");
        assert_eq!(ppo.config, PpoConfig::default(), "a refused config leaves the old one");
    }

    #[test]
    fn value_parameters_are_the_critic_and_its_memory_and_nothing_of_the_policy() {
        let config = ModelConfig { kind: NetKind::Lstm, lstm_hidden: 8, hidden: vec![8], ..ModelConfig::default() };
        let policy = ActorCritic::new(&config, tch::Device::Cpu, 0).expect("small LSTM actor-critic");
        let names: Vec<String> = policy.parameters().into_iter().map(|(n, _)| n).collect();
        let (value, rest): (Vec<&String>, Vec<&String>) = names.iter().partition(|n| is_value_parameter(n));
        assert!(value.iter().any(|n| n.starts_with("memory_c.")), "the critic's LSTM: {value:?}");
        assert!(value.iter().any(|n| n.starts_with("critic.")), "the critic's MLP: {value:?}");
        assert!(rest.iter().any(|n| n.as_str() == "log_std") && rest.iter().any(|n| n.starts_with("memory_a.")));
        assert!(rest.iter().all(|n| n.starts_with("actor.") || n.starts_with("memory_a.") || n.as_str() == "log_std"));
    }
}
