//! A rollout built from a policy's own actions, for tests that need a real PPO minibatch.
use promptpick_common::models::{ActorCritic, ModelConfig};
use promptpick_learner::storage::{RolloutShape, RolloutStorage, Transition};
use tch::{Device, Kind, Tensor};

/// Seed of the sampled actions.
const ACT_SEED: i64 = 11;

/// `t` steps of `m` envs with observations of realistic spread (metres, radians, a few large
/// values), the policy's sampled actions, unit rewards and no episode ends; returns computed.
pub fn own_rollout(policy: &ActorCritic, config: &ModelConfig, t: i64, m: i64) -> RolloutStorage {
    let _ = tch::no_grad_guard();
    let (obs_dim, act_dim) = (config.obs_dim, config.action_dim);
    let obs = Tensor::randn([t, m, obs_dim], (Kind::Float, Device::Cpu)) * 2.0;
    let act = tch::no_grad(|| policy.act(&obs.reshape([t * m, obs_dim]), None, ACT_SEED)).unwrap();
    let block = Transition {
        obs: obs.shallow_clone(),
        actions: act.action.reshape([t, m, act_dim]),
        log_probs: act.log_prob.reshape([t, m]),
        values: act.value.reshape([t, m]),
        rewards: Tensor::ones([t, m], (Kind::Float, Device::Cpu)),
        dones: Tensor::zeros([t, m], (Kind::Float, Device::Cpu)),
        truncated: Tensor::zeros([t, m], (Kind::Float, Device::Cpu)),
        action_mean: act.mean.reshape([t, m, act_dim]),
        action_std: policy.log_std.exp().detach().expand([t, m, act_dim], false),
        hidden_h: None,
        hidden_c: None,
    };
    let mut storage = RolloutStorage::new(RolloutShape::for_model(config, t, m), Device::Cpu);
    storage.write(0, 0, &block).unwrap();
    storage.cursor = t;
    storage.compute_returns(&Tensor::zeros([m], (Kind::Float, Device::Cpu)), 0.99, 0.95).unwrap();
    storage
}
