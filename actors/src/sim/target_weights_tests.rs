//! The shard's weighted target draw (training's object curriculum) on real resets: the weights
//! decide which object is spawned as the target, an object filter still wins, bad weights are
//! refused and leave the draw as it was.

use std::sync::Arc;

use super::test_objects::representative;
use super::*;

fn shard(cfg: &SimConfig, envs: usize) -> Shard {
    match Shard::new(cfg, Arc::new(representative()), envs, 7) {
        Ok(s) => s,
        Err(e) => panic!("shard: {e}"),
    }
}

fn target_name(shard: &Shard, env: usize) -> String {
    shard.object_names(env)[shard.target_object(env)].to_string()
}

/// Target names of `resets` fresh episodes of env 0.
fn targets_after_resets(shard: &mut Shard, resets: usize) -> Vec<String> {
    (0..resets)
        .map(|_| {
            shard.reset_env(0);
            target_name(shard, 0)
        })
        .collect()
}

#[test]
fn all_weight_on_one_object_makes_it_every_target() {
    let mut s = shard(&SimConfig::default(), 1);
    let pool = s.pool_names();
    assert!(pool.len() >= 3, "the representative set has several training objects: {pool:?}");
    let mut weights = vec![0.0; pool.len()];
    weights[2] = 1.0;
    s.set_target_weights(Some(weights)).expect("valid weights");
    let targets = targets_after_resets(&mut s, 12);
    assert!(targets.iter().all(|t| *t == pool[2]), "{targets:?} should all be {}", pool[2]);
}

#[test]
fn heavier_objects_are_drawn_more_often_and_none_returns_to_uniform() {
    let mut s = shard(&SimConfig::default(), 1);
    let pool = s.pool_names();
    let mut weights = vec![0.0; pool.len()];
    weights[0] = 3.0;
    weights[1] = 1.0;
    s.set_target_weights(Some(weights)).expect("valid weights");
    let targets = targets_after_resets(&mut s, 80);
    let first = targets.iter().filter(|t| **t == pool[0]).count();
    let second = targets.iter().filter(|t| **t == pool[1]).count();
    assert_eq!(first + second, 80, "only the two weighted objects are drawn: {targets:?}");
    // Binomial(80, 0.75): mean 60, sd 3.9; 48 is three sd below.
    assert!(first >= 48, "weight 3 against 1 gave {first} of 80");
    s.set_target_weights(None).expect("uniform");
    let uniform = targets_after_resets(&mut s, 60);
    assert!(
        uniform.iter().any(|t| *t != pool[0] && *t != pool[1]),
        "uniform draws reach the other objects: {uniform:?}"
    );
}

#[test]
fn an_object_filter_wins_over_the_weights() {
    let cfg = SimConfig { object_filter: Some("tennis_ball".into()), ..SimConfig::default() };
    let mut s = shard(&cfg, 1);
    let pool = s.pool_names();
    let ball = pool.iter().position(|n| n == "tennis_ball").expect("tennis_ball in the pool");
    let mut weights = vec![1.0; pool.len()];
    weights[ball] = 0.0;
    s.set_target_weights(Some(weights)).expect("valid weights");
    assert!(targets_after_resets(&mut s, 5).iter().all(|t| t == "tennis_ball"));
}

#[test]
fn bad_weights_are_refused_with_the_reason_and_change_nothing() {
    let mut s = shard(&SimConfig::default(), 1);
    let n = s.pool_names().len();
    let short = s.set_target_weights(Some(vec![1.0; n - 1])).unwrap_err();
    assert!(short.to_string().contains(&format!("for a pool of {n} objects")), "{short}");
    let zero = s.set_target_weights(Some(vec![0.0; n])).unwrap_err();
    assert!(zero.to_string().contains("not all zero"), "{zero}");
    let mut nan = vec![1.0; n];
    nan[0] = f64::NAN;
    assert!(s.set_target_weights(Some(nan)).is_err());
    let mut negative = vec![1.0; n];
    negative[1] = -1.0;
    assert!(s.set_target_weights(Some(negative)).is_err());
    // Still uniform: more than one object appears.
    let targets = targets_after_resets(&mut s, 40);
    assert!(targets.iter().any(|t| *t != targets[0]), "{targets:?}");
}
