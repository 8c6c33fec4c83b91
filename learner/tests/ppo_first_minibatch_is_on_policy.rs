//! Before any gradient step, the PPO minibatch built from the acting policy's own samples must see
//! zero KL and a probability ratio of exactly one: otherwise the adaptive learning rate reacts to a
//! mismatch between acting and training paths rather than to learning.

mod support;

use promptpick_common::models::{ActorCritic, ModelConfig};
use promptpick_learner::algorithms::{Ppo, PpoConfig};
use promptpick_learner::storage::Shuffler;
use tch::Device;

#[test]
fn first_minibatch_has_zero_kl_and_unit_ratio() {
    let config = ModelConfig { hidden: vec![64, 64], ..ModelConfig::default() };
    let policy = ActorCritic::new(&config, Device::Cpu, 3).unwrap();
    let storage = support::own_rollout(&policy, &config, 8, 4);
    let ppo = Ppo::new(policy, PpoConfig::default()).unwrap();
    let mb = storage.flat_minibatches(4, &mut Shuffler::new(0)).unwrap();
    let loss = ppo.minibatch_loss(&mb[0]).unwrap();
    let kl = f64::try_from(&loss.kl).unwrap();
    let clip = f64::try_from(&loss.terms.clip_fraction).unwrap();
    assert!(kl.abs() < 1e-6, "KL before any step: {kl}");
    assert_eq!(clip, 0.0, "no sample may be clipped before any step");
}
