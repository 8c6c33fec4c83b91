//! Samples from an older policy (asynchronous collection): with the learner's pre-update
//! (proximal) log-probabilities set, the surrogate's ratio starts at 1 against that policy and each
//! advantage carries the capped weight π_prox / π_behaviour; without them, the same lagged batch
//! starts clipped.

mod support;

use promptpick_common::models::{ActorCritic, ModelConfig};
use promptpick_learner::algorithms::{Ppo, PpoConfig};
use promptpick_learner::storage::{MAX_BEHAVIOUR_WEIGHT, RolloutStorage, Shuffler};
use tch::{Device, Tensor};

/// A rollout of `behaviour` re-read by `proximal` as the learner's assembly does: its action means
/// and, when `decoupled`, its log-probabilities of the taken actions.
fn lagged_rollout(
    behaviour: &ActorCritic,
    proximal: &ActorCritic,
    config: &ModelConfig,
    decoupled: bool,
) -> RolloutStorage {
    let (t, m) = (8, 4);
    let mut storage = support::own_rollout(behaviour, config, t, m);
    let eval = tch::no_grad(|| {
        proximal.evaluate(
            &storage.obs.reshape([t * m, config.obs_dim]),
            &storage.actions.reshape([t * m, config.action_dim]),
            None,
        )
    })
    .unwrap();
    storage.action_mean = eval.mean.reshape([t, m, config.action_dim]);
    storage.action_std = eval.std.reshape([t, m, config.action_dim]);
    if decoupled {
        storage.proximal_log_probs = Some(eval.log_prob.reshape([t, m]));
    }
    storage
}

fn first_minibatch_clip_fraction(storage: &RolloutStorage, proximal: ActorCritic) -> (f64, f64) {
    let ppo = Ppo::new(proximal, PpoConfig::default()).unwrap();
    let mb = storage.flat_minibatches(4, &mut Shuffler::new(0)).unwrap();
    let loss = ppo.minibatch_loss(&mb[0]).unwrap();
    (f64::try_from(&loss.terms.clip_fraction).unwrap(), f64::try_from(&loss.kl).unwrap())
}

#[test]
fn lagged_samples_start_unclipped_against_the_proximal_policy_with_capped_weights() {
    let config = ModelConfig { hidden: vec![32, 32], ..ModelConfig::default() };
    let behaviour = ActorCritic::new(&config, Device::Cpu, 3).unwrap();
    let proximal = || ActorCritic::new(&config, Device::Cpu, 4).unwrap();

    let plain = lagged_rollout(&behaviour, &proximal(), &config, false);
    let (clip, kl) = first_minibatch_clip_fraction(&plain, proximal());
    assert!(clip > 0.1, "against the behaviour policy a lagged batch starts clipped: {clip}");
    assert!(kl.abs() < 1e-6, "the KL is measured against the learner's own policy: {kl}");

    let decoupled = lagged_rollout(&behaviour, &proximal(), &config, true);
    let (clip, kl) = first_minibatch_clip_fraction(&decoupled, proximal());
    assert_eq!(clip, 0.0, "against the proximal policy the ratio starts at 1");
    assert!(kl.abs() < 1e-6, "{kl}");

    let mb = decoupled.flat_minibatches(1, &mut Shuffler::new(0)).unwrap().remove(0);
    let weight = mb.behaviour_weight.expect("decoupled minibatches carry behaviour weights");
    let prox = decoupled.proximal_log_probs.as_ref().unwrap().reshape([-1]);
    let perm = Tensor::from_slice(&Shuffler::new(0).permutation(32));
    let want = (prox.index_select(0, &perm) - decoupled.log_probs.reshape([-1]).index_select(0, &perm))
        .exp()
        .clamp_max(MAX_BEHAVIOUR_WEIGHT);
    assert!(f64::try_from((&weight - &want).abs().max()).unwrap() < 1e-6);
    let (lo, hi) = (f64::try_from(weight.min()).unwrap(), f64::try_from(weight.max()).unwrap());
    assert!(lo < 1.0 && hi <= MAX_BEHAVIOUR_WEIGHT, "some weights below 1, none above the cap: {lo} … {hi}");
    assert!(plain.flat_minibatches(1, &mut Shuffler::new(0)).unwrap()[0].behaviour_weight.is_none());
}
