//! `ppo.critic_learning_rate` moves the value network at its own rate while the policy keeps the
//! (adaptive) policy rate; unset, both share the policy's rate.

mod support;

use promptpick_common::models::{ActorCritic, ModelConfig};
use promptpick_learner::algorithms::{LrSchedule, Ppo, PpoConfig};
use promptpick_learner::storage::Shuffler;
use tch::{Device, Tensor};

/// Largest absolute change of any parameter whose name starts with one of `prefixes`.
fn largest_move(before: &[(String, Tensor)], ppo: &Ppo, prefixes: &[&str]) -> f64 {
    let after = ppo.policy.parameters();
    before
        .iter()
        .zip(&after)
        .filter(|((name, _), _)| prefixes.iter().any(|p| name.starts_with(p)))
        .map(|((_, old), (_, new))| f64::try_from((*new - old).abs().max()).unwrap())
        .fold(0.0, f64::max)
}

/// Parameter moves (policy, critic) after one minibatch step at policy rate 1e-7.
fn moves_after_one_step(critic_learning_rate: f64) -> (f64, f64) {
    let config = ModelConfig { hidden: vec![32, 32], ..ModelConfig::default() };
    let policy = ActorCritic::new(&config, Device::Cpu, 5).unwrap();
    let storage = support::own_rollout(&policy, &config, 8, 4);
    let ppo_config =
        PpoConfig { learning_rate: 1e-7, schedule: LrSchedule::Fixed, critic_learning_rate, ..PpoConfig::default() };
    let mut ppo = Ppo::new(policy, ppo_config).unwrap();
    let before: Vec<(String, Tensor)> =
        ppo.policy.parameters().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    let mb = storage.flat_minibatches(1, &mut Shuffler::new(0)).unwrap();
    ppo.train_step(&mb[0]).unwrap();
    (largest_move(&before, &ppo, &["actor.", "log_std"]), largest_move(&before, &ppo, &["critic."]))
}

#[test]
fn the_critic_moves_at_its_own_rate_and_the_policy_at_the_policy_rate() {
    // Adam's first step moves each weight by ≈ its rate (sign of the gradient).
    let (policy, critic) = moves_after_one_step(1e-3);
    assert!(policy > 0.0 && policy <= 1.1e-7, "policy weights moved {policy}, want ≤ the policy rate 1e-7");
    assert!((0.9e-3..=1.1e-3).contains(&critic), "critic weights moved {critic}, want ≈ its rate 1e-3");
}

#[test]
fn unset_the_critic_shares_the_policy_rate() {
    let (policy, critic) = moves_after_one_step(0.0);
    assert!(policy > 0.0 && policy <= 1.1e-7, "policy weights moved {policy}");
    assert!(critic > 0.0 && critic <= 1.1e-7, "critic weights moved {critic}, want ≤ the shared rate 1e-7");
}
