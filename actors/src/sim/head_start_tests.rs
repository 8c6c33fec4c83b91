//! Scripted head starts on real tabletop envs: where the policy takes over, and that the episode
//! it takes over starts clean.
use std::sync::Arc;

use super::ACTION_DIM;
use super::config::SimConfig;
use super::shard::{Shard, StepOutput};
use super::test_objects::representative;

fn tabletop_shard(envs: usize, seed: u64) -> Shard {
    let cfg = SimConfig { objects_per_env: 1, ..SimConfig::default() };
    match Shard::new(&cfg, Arc::new(representative()), envs, seed) {
        Ok(s) => s,
        Err(e) => panic!("tabletop shard: {e}"),
    }
}

#[test]
fn a_long_head_start_hands_over_a_closed_hand_at_the_unlifted_target_with_a_fresh_episode() {
    let mut shard = tabletop_shard(4, 11);
    for e in 0..4 {
        let at_reset = shard.env(e).reward_inputs();
        let steps = shard.head_start(e, 200);
        assert!((1..200).contains(&steps), "env {e}: the script closes the hand well before 200 steps ({steps})");
        let env = shard.env(e);
        let now = env.reward_inputs();
        assert_eq!(env.episode.steps, 0, "env {e}: the policy's episode starts at the hand-over");
        assert_eq!(env.episode.head_start_steps, steps);
        assert_eq!(env.episode.terms.total(), 0.0, "env {e}: the script's steps pay nothing");
        assert!(!env.episode.lifted && !env.episode.goal_reached);
        assert_eq!(env.episode.prev.map(|p| p.grab_distance), Some(now.grab_distance), "potentials from now");
        assert!(
            now.grab_distance < 0.6 * at_reset.grab_distance && now.grab_distance < 0.12,
            "env {e}: fingertips brought to the target ({:.3} m from {:.3} m)",
            now.grab_distance,
            at_reset.grab_distance
        );
        // Closing can squeeze a round target up a little, never to the lifted height.
        let lifted_height = SimConfig::default().rewards.lift_height;
        assert!(
            now.lift_height < lifted_height / 2.0,
            "env {e}: handed over before lifting ({:.3} m)",
            now.lift_height
        );
    }
}

#[test]
fn a_short_head_start_stops_where_asked_and_the_episode_runs_on_from_there() {
    let mut shard = tabletop_shard(1, 5);
    assert_eq!(shard.head_start(0, 3), 3);
    let mut out = StepOutput::default();
    shard.step(&[0.0; ACTION_DIM], &mut out);
    let env = shard.env(0);
    assert_eq!(env.episode.steps, 1, "steps count from the hand-over");
    assert_eq!(env.episode.head_start_steps, 3, "the head start is remembered for the episode's summary");
    for _ in 0..300 {
        shard.step(&[0.0; ACTION_DIM], &mut out);
        if let Some(f) = out.finished.first() {
            assert_eq!(f.head_start_steps, 3, "the summary names the head start");
            let env = shard.env(0);
            assert_eq!(env.episode.head_start_steps, 0, "the next episode starts at the reset");
            return;
        }
    }
    panic!("the episode did not end within 300 steps");
}

#[test]
fn a_head_start_longer_than_the_episode_hands_over_at_the_time_limit() {
    let cfg = SimConfig { objects_per_env: 1, episode_seconds: 1.0, ..SimConfig::default() };
    let mut shard = match Shard::new(&cfg, Arc::new(representative()), 1, 5) {
        Ok(s) => s,
        Err(e) => panic!("tabletop shard: {e}"),
    };
    let steps = shard.head_start(0, 25);
    assert_eq!(steps, 10, "a 1 s episode at 10 Hz: the head start stops at its 10 steps");
    assert_eq!(shard.env(0).episode.steps, 0);
    assert_eq!(shard.env(0).episode.head_start_steps, 10);
}

#[test]
fn head_starts_are_reproducible() {
    let run = || {
        let mut shard = tabletop_shard(2, 21);
        let steps: Vec<u32> = (0..2).map(|e| shard.head_start(e, 40)).collect();
        (steps, shard.env(0).reward_inputs().grab_distance, shard.env(1).reward_inputs().lift_height)
    };
    assert_eq!(run(), run());
}
