//! Turning the accepted rollout chunks of one update into the learner's `[T, M, …]` storage: each
//! actor's envs become a block of columns. Chunks carry no action means, so the old policy's means
//! are recomputed here in one no-grad pass (exact for lag 0, which is the default; with a lag bound
//! the KL used for the adaptive learning rate is then measured against the learner's pre-update policy).
//! When some chunk lags, the same pass gives the pre-update (proximal) policy's log-probabilities
//! of the taken actions, and the update runs as decoupled PPO (see `RolloutStorage::proximal_log_probs`).

use anyhow::{Context, ensure};
use promptpick_common::models::{ActorCritic, RecurrentState, SequenceContext};
use promptpick_common::protocol::{self, RolloutChunk};
use tch::{Device, Kind, Tensor};

use crate::storage::{RolloutShape, RolloutStorage, Transition};

fn to_tensor(t: &protocol::Tensor, device: Device) -> anyhow::Result<Tensor> {
    let shape: Vec<i64> = t.shape().iter().map(|&d| d as i64).collect();
    let tensor = match t.dtype()? {
        protocol::DType::U8 => Tensor::from_slice(t.as_u8()?).to_kind(Kind::Float),
        _ => Tensor::from_slice(&t.to_f32()?),
    };
    Ok(tensor.reshape(shape.as_slice()).to_device(device))
}

/// Builds the storage (returns and advantages not yet computed) and the bootstrap values `[M]`.
/// `learner_version` is the version `policy` holds: chunks of an older one make it decoupled PPO.
pub fn assemble(
    chunks: &[RolloutChunk],
    policy: &ActorCritic,
    learner_version: u64,
    device: Device,
) -> anyhow::Result<(RolloutStorage, Tensor)> {
    ensure!(!chunks.is_empty(), "no chunks to assemble");
    let steps = i64::from(chunks[0].num_steps);
    let envs: i64 = chunks.iter().map(|c| i64::from(c.num_envs)).sum();
    let shape = RolloutShape::for_model(&policy.config, steps, envs);
    let mut storage = RolloutStorage::new(shape, device);
    let mut last_values = Vec::with_capacity(chunks.len());
    let mut proximal_log_probs = Vec::with_capacity(chunks.len());
    let mut col = 0i64;
    let _no_grad = tch::no_grad_guard();
    for chunk in chunks {
        ensure!(
            i64::from(chunk.num_steps) == steps,
            "chunk of {} has {} steps, expected {steps}",
            chunk.actor_id,
            chunk.num_steps
        );
        let m = i64::from(chunk.num_envs);
        let obs = to_tensor(&chunk.obs, device)?;
        let actions = to_tensor(&chunk.actions, device)?;
        let terminated = to_tensor(&chunk.terminated, device)?;
        let truncated = to_tensor(&chunk.truncated, device)?;
        let dones = terminated.maximum(&truncated);
        let start = match &chunk.initial_state {
            Some(s) => Some(RecurrentState { h: to_tensor(&s.h, device)?, c: to_tensor(&s.c, device)? }),
            None if policy.is_recurrent() => Some(RecurrentState::zeros(&policy.config, m, device)),
            None => None,
        };
        let (mean, proximal) = proximal_policy(policy, &obs, &actions, &dones, start.as_ref())?;
        proximal_log_probs.push(proximal);
        let std = policy.log_std.exp().expand_as(&mean);
        // Only the chunk's first step carries a real recurrent state; sequence minibatches read
        // states at sequence starts, so the runner sets seq_len = T for recurrent nets.
        let (hidden_h, hidden_c) = match (&start, shape.recurrent) {
            (Some(s), Some((mems, hid))) => {
                let h = Tensor::zeros([steps, mems, m, hid], (Kind::Float, device));
                let c = h.zeros_like();
                h.get(0).copy_(&s.h);
                c.get(0).copy_(&s.c);
                (Some(h), Some(c))
            }
            _ => (None, None),
        };
        let block = Transition {
            obs,
            actions,
            log_probs: to_tensor(&chunk.log_probs, device)?,
            values: to_tensor(&chunk.values, device)?,
            rewards: to_tensor(&chunk.rewards, device)?,
            dones,
            truncated,
            action_mean: mean,
            action_std: std,
            hidden_h,
            hidden_c,
        };
        storage.write(0, col, &block).with_context(|| format!("chunk of {}", chunk.actor_id))?;
        last_values.push(to_tensor(&chunk.last_values, device)?);
        col += m;
    }
    storage.cursor = steps;
    if chunks.iter().any(|c| c.policy_version < learner_version) {
        storage.proximal_log_probs = Some(Tensor::cat(&proximal_log_probs, 1));
    }
    Ok((storage, Tensor::cat(&last_values, 0)))
}

/// The learner's policy on a chunk: action means `[T, M, A]` and log-probabilities of the taken
/// actions `[T, M]`.
fn proximal_policy(
    policy: &ActorCritic,
    obs: &Tensor,
    actions: &Tensor,
    dones: &Tensor,
    start: Option<&RecurrentState>,
) -> anyhow::Result<(Tensor, Tensor)> {
    let size = obs.size();
    let (t, m) = (size[0], size[1]);
    match start {
        Some(start) => {
            // A new episode starts at step l if the env was done after step l − 1.
            let starts = Tensor::cat(&[dones.narrow(0, 0, 1).zeros_like(), dones.narrow(0, 0, t - 1)], 0);
            let seq = SequenceContext { start, episode_starts: &starts };
            let eval = policy.evaluate(obs, actions, Some(seq))?;
            Ok((eval.mean, eval.log_prob))
        }
        None => {
            let flat = policy.evaluate(&obs.reshape([t * m, -1]), &actions.reshape([t * m, -1]), None)?;
            Ok((flat.mean.reshape([t, m, -1]), flat.log_prob.reshape([t, m])))
        }
    }
}
