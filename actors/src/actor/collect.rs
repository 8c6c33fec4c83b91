//! Collecting one rollout chunk: T policy steps of every env of the shard with the current
//! weights, laid out `[T, M, …]` exactly as the learner's storage wants them. Runs on a blocking
//! thread (simulation and inference are CPU work); the async side only moves bytes.

use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::Context;
use promptpick_common::protocol::{self, EndReason, RolloutChunk};
use tch::Tensor;

use super::exploration_noise::ExplorationNoise;
use super::head_start::HeadStartSampler;
use super::object_curriculum::ObjectCurriculum;
use super::policy::ActingPolicy;
use crate::sim::{ACTION_DIM, EpisodeEnd, EpisodeSummary, Shard, StepOutput, TEACHER_OBS_DIM};

/// Reusable buffers of one chunk, so the hot loop does not allocate per step, the exploration
/// noise, whose episodes run on across chunks, the head starts given to reset envs and the object
/// curriculum that picks their targets.
pub struct ChunkBuffers {
    obs: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<u8>,
    truncated: Vec<u8>,
    step_obs: Vec<f32>,
    clipped: Vec<f32>,
    done: Vec<u8>,
    out: StepOutput,
    noise: ExplorationNoise,
    head_start: HeadStartSampler,
    curriculum: Option<ObjectCurriculum>,
}

impl ChunkBuffers {
    pub fn new(steps: usize, envs: usize, head_start: HeadStartSampler, curriculum: Option<ObjectCurriculum>) -> Self {
        let (d, a) = (TEACHER_OBS_DIM, ACTION_DIM);
        Self {
            obs: vec![0.0; steps * envs * d],
            actions: vec![0.0; steps * envs * a],
            log_probs: vec![0.0; steps * envs],
            values: vec![0.0; steps * envs],
            rewards: vec![0.0; steps * envs],
            terminated: vec![0; steps * envs],
            truncated: vec![0; steps * envs],
            step_obs: vec![0.0; envs * d],
            clipped: vec![0.0; envs * a],
            done: vec![0; envs],
            out: StepOutput::default(),
            noise: ExplorationNoise::new(envs, a),
            head_start,
            curriculum,
        }
    }

    /// The object curriculum, when `[object_curriculum]` is enabled.
    pub fn object_curriculum(&self) -> Option<&ObjectCurriculum> {
        self.curriculum.as_ref()
    }

    /// The adaptive head starts' frontier, when head-start lengths are adaptive.
    pub fn head_start_frontier(&self) -> Option<&super::head_start_frontier::Frontier> {
        self.head_start.frontier()
    }
}

/// What identifies a chunk on the wire.
pub struct ChunkHeader<'a> {
    pub run_id: &'a str,
    pub actor_id: &'a str,
    pub chunk_seq: u64,
    /// Seeds the action sampling of this chunk (derived from the actor seed and `chunk_seq`).
    pub sample_seed: i64,
}

/// Steps `shard` for `steps` policy steps with `policy` and returns the chunk.
pub fn collect_chunk(
    shard: &mut Shard,
    policy: &mut ActingPolicy,
    buf: &mut ChunkBuffers,
    steps: usize,
    header: &ChunkHeader,
) -> anyhow::Result<RolloutChunk> {
    let _no_grad = tch::no_grad_guard();
    let started = Instant::now();
    let m = shard.num_envs();
    let (d, a) = (TEACHER_OBS_DIM, ACTION_DIM);
    let mut episodes = Vec::new();
    let initial_state = policy.state.as_ref().map(recurrent_to_wire).transpose()?;
    for t in 0..steps {
        shard.teacher_obs(&mut buf.step_obs);
        buf.obs[t * m * d..(t + 1) * m * d].copy_from_slice(&buf.step_obs);
        let obs = Tensor::from_slice(&buf.step_obs).view([m as i64, d as i64]);
        let seed = header.sample_seed.wrapping_mul(1_000_003).wrapping_add(t as i64);
        let eps = buf.noise.next(policy.net.config.action_noise_correlation, seed as u64);
        let act = policy.net.act_with_noise(&obs, policy.state.as_ref(), eps).context("policy act")?;
        policy.state = act.state;
        copy_into(&act.action, &mut buf.actions[t * m * a..(t + 1) * m * a])?;
        copy_into(&act.log_prob, &mut buf.log_probs[t * m..(t + 1) * m])?;
        copy_into(&act.value, &mut buf.values[t * m..(t + 1) * m])?;
        // The sim clamps too; clipping here keeps the stored (unclipped) sample honest for PPO.
        for (c, &x) in buf.clipped.iter_mut().zip(&buf.actions[t * m * a..(t + 1) * m * a]) {
            *c = x.clamp(-1.0, 1.0);
        }
        shard.step(&buf.clipped, &mut buf.out);
        buf.rewards[t * m..(t + 1) * m].copy_from_slice(&buf.out.rewards);
        for (e, done) in buf.done.iter_mut().enumerate() {
            let (terminated, truncated) = (buf.out.terminated[e], buf.out.truncated[e]);
            buf.terminated[t * m + e] = terminated as u8;
            buf.truncated[t * m + e] = truncated as u8;
            *done = (terminated || truncated) as u8;
        }
        policy.reset_done(&buf.done).context("reset recurrent state")?;
        buf.noise.restart_where(&buf.done);
        // Before the next observation is taken, so the policy's first step sees the hand-over state.
        for f in &buf.out.finished {
            buf.head_start.episode_ended(f);
            buf.head_start.after_reset(shard, f.env);
        }
        // The envs reset inside this step drew with the previous weights; the next resets use these.
        if let Some(c) = buf.curriculum.as_mut().filter(|_| !buf.out.finished.is_empty()) {
            for f in &buf.out.finished {
                c.episode_ended(f);
            }
            shard.set_target_weights(c.weights(policy.version)).context("object curriculum weights")?;
        }
        episodes.extend(buf.out.finished.iter().map(episode_to_wire));
    }
    shard.teacher_obs(&mut buf.step_obs);
    let last = Tensor::from_slice(&buf.step_obs).view([m as i64, d as i64]);
    let last_values_t = policy.net.value(&last, policy.state.as_ref()).context("bootstrap value")?;
    let mut last_values = vec![0.0f32; m];
    copy_into(&last_values_t, &mut last_values)?;
    let (t64, m64, d64, a64) = (steps as u64, m as u64, d as u64, a as u64);
    Ok(RolloutChunk {
        run_id: header.run_id.to_string(),
        actor_id: header.actor_id.to_string(),
        chunk_seq: header.chunk_seq,
        policy_version: policy.version,
        num_envs: m as u32,
        num_steps: steps as u32,
        obs: protocol::Tensor::from_f32(&[t64, m64, d64], &buf.obs)?,
        actions: protocol::Tensor::from_f32(&[t64, m64, a64], &buf.actions)?,
        log_probs: protocol::Tensor::from_f32(&[t64, m64], &buf.log_probs)?,
        values: protocol::Tensor::from_f32(&[t64, m64], &buf.values)?,
        rewards: protocol::Tensor::from_f32(&[t64, m64], &buf.rewards)?,
        terminated: protocol::Tensor::from_u8(&[t64, m64], &buf.terminated)?,
        truncated: protocol::Tensor::from_u8(&[t64, m64], &buf.truncated)?,
        truncation_values: None,
        last_obs: protocol::Tensor::from_f32(&[m64, d64], &buf.step_obs)?,
        last_values: protocol::Tensor::from_f32(&[m64], &last_values)?,
        initial_state,
        episodes,
        collect_seconds: started.elapsed().as_secs_f32(),
    })
}

pub(super) fn copy_into(t: &Tensor, out: &mut [f32]) -> anyhow::Result<()> {
    let flat = t.to_kind(tch::Kind::Float).contiguous().view([-1]);
    anyhow::ensure!(flat.numel() == out.len(), "tensor has {} values, expected {}", flat.numel(), out.len());
    flat.f_copy_data(out, out.len()).context("copy tensor out")?;
    Ok(())
}

fn recurrent_to_wire(s: &promptpick_common::models::RecurrentState) -> anyhow::Result<protocol::RecurrentState> {
    let to_wire = |t: &Tensor| -> anyhow::Result<protocol::Tensor> {
        let shape: Vec<u64> = t.size().iter().map(|&x| x as u64).collect();
        let mut v = vec![0.0f32; t.numel()];
        copy_into(t, &mut v)?;
        Ok(protocol::Tensor::from_f32(&shape, &v)?)
    };
    Ok(protocol::RecurrentState { h: to_wire(&s.h)?, c: to_wire(&s.c)? })
}

pub fn episode_to_wire(e: &EpisodeSummary) -> protocol::EpisodeSummary {
    let terms = &e.terms;
    let reward_terms = BTreeMap::from([
        ("alive".to_string(), terms.alive),
        ("grab".to_string(), terms.grab),
        ("lift".to_string(), terms.lift),
        ("reach_goal".to_string(), terms.reach_goal),
        ("goal_bonus".to_string(), terms.goal_bonus),
    ]);
    protocol::EpisodeSummary {
        env: e.env as u32,
        episode_return: e.total_reward,
        length: e.steps,
        reward_terms,
        lifted: e.lifted,
        goal: e.goal,
        end_reason: match e.end {
            EpisodeEnd::TimeOut => EndReason::TimeOut,
            EpisodeEnd::ArmContact => EndReason::ArmContact,
            EpisodeEnd::TableContact => EndReason::SupportContact,
            EpisodeEnd::Unstable => EndReason::SimulationFault,
        },
        object: e.object.clone(),
        head_start_steps: e.head_start_steps,
    }
}
