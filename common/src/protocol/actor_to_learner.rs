//! Messages an actor sends to the learner: that it joined, and the rollouts it collected.
//!
//! Shapes use T = `num_steps` (steps per env in the chunk), M = `num_envs` (envs of this actor),
//! D = observation size, A = action size, H = recurrent hidden size.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::codec::{MessageKind, WireMessage};
use super::error::ProtocolError;
use super::tensor::{DType, Tensor};

/// Sent once when an actor process starts (and again after it reconnects), on `keys::actor_joined`.
/// Liveliness tokens say who is alive; this says what the newcomer is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActorJoined {
    pub run_id: String,
    pub actor_id: String,
    /// OS process id, to match logs and `kill` in fault tests.
    pub pid: u32,
    pub hostname: String,
    /// Environments stepped by this actor (M of its rollout chunks).
    pub num_envs: u32,
    pub obs_dim: u32,
    pub action_dim: u32,
    /// Weights version it acts with now; 0 = none received yet.
    pub policy_version: u64,
}

impl WireMessage for ActorJoined {
    const KIND: MessageKind = MessageKind::ActorJoined;
}

/// Recurrent policy state (LSTM h and c) of every env at the first step of a chunk, so the learner
/// can replay the sequences from the state the actor had.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecurrentState {
    /// f32 [L, M, H]: L recurrent memories (the teacher has 2: actor and critic LSTM), M envs, H units.
    pub h: Tensor,
    /// f32 [L, M, H].
    pub c: Tensor,
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// Reached the episode time limit (a truncation: the value is bootstrapped).
    TimeOut,
    /// An arm link touched something harder than the arm-contact threshold.
    ArmContact,
    /// The hand or arm pressed on the table or bin harder than the support-contact threshold.
    SupportContact,
    /// The simulation produced a non-finite or exploded state and the env was reset.
    SimulationFault,
}

/// One finished episode, reported in the chunk in which it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Env index within the actor, in 0..M.
    pub env: u32,
    /// Undiscounted sum of weighted rewards.
    pub episode_return: f32,
    /// Policy steps.
    pub length: u32,
    /// Weighted sum of each reward term over the episode, by term name (`alive`, `grab`, `lift`, ...).
    pub reward_terms: BTreeMap<String, f32>,
    /// The target's lowest point rose `h_lifted` above its support at some step (latched).
    pub lifted: bool,
    /// The target's centre came within the goal radius at some step (latched).
    pub goal: bool,
    pub end_reason: EndReason,
    /// Name of the target object (as in the object table).
    pub object: String,
    /// Control steps a scripted head start drove before the policy took over (training's
    /// start-state curriculum, `[head_start]`); 0 or absent: the episode began at the reset.
    #[serde(default)]
    pub head_start_steps: u32,
}

/// T steps of M environments collected with one policy version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RolloutChunk {
    pub run_id: String,
    pub actor_id: String,
    /// Per-actor sequence number from 0; a gap means chunks were lost.
    pub chunk_seq: u64,
    /// Weights version that chose every action in the chunk (policy lag = learner version − this).
    pub policy_version: u64,
    pub num_envs: u32,
    pub num_steps: u32,
    /// f32 [T, M, D]: raw (un-normalised) observations before each action.
    pub obs: Tensor,
    /// f32 [T, M, A]: the sampled Gaussian actions, before any clipping to the actuator range.
    pub actions: Tensor,
    /// f32 [T, M]: log-probability of `actions` under the acting policy.
    pub log_probs: Tensor,
    /// f32 [T, M]: the value estimate (de-normalised) of `obs`.
    pub values: Tensor,
    /// f32 [T, M]: reward received after each action.
    pub rewards: Tensor,
    /// u8 [T, M]: 1 where the episode ended by a failure/terminal condition after this step.
    pub terminated: Tensor,
    /// u8 [T, M]: 1 where the episode was cut by the time limit after this step.
    pub truncated: Tensor,
    /// f32 [T, M], optional: value of the final observation where `truncated` = 1 (0 elsewhere),
    /// computed by the actor before the reset; absent ⇒ the learner bootstraps with `values`.
    pub truncation_values: Option<Tensor>,
    /// f32 [M, D]: observation after the last step, for the GAE bootstrap.
    pub last_obs: Tensor,
    /// f32 [M]: value of `last_obs`.
    pub last_values: Tensor,
    /// Recurrent state at the chunk's first step; present for recurrent policies only.
    pub initial_state: Option<RecurrentState>,
    /// Episodes that ended inside this chunk.
    pub episodes: Vec<EpisodeSummary>,
    /// Wall-clock seconds the actor spent collecting the chunk (stepping + inference).
    pub collect_seconds: f32,
}

impl RolloutChunk {
    /// Observation size D.
    pub fn obs_dim(&self) -> u64 {
        self.obs.shape().get(2).copied().unwrap_or(0)
    }

    /// Action size A.
    pub fn action_dim(&self) -> u64 {
        self.actions.shape().get(2).copied().unwrap_or(0)
    }
}

impl WireMessage for RolloutChunk {
    const KIND: MessageKind = MessageKind::RolloutChunk;

    fn validate(&self) -> Result<(), ProtocolError> {
        let t = u64::from(self.num_steps);
        let m = u64::from(self.num_envs);
        if self.obs.shape().len() != 3 || self.actions.shape().len() != 3 {
            return Err(ProtocolError::FieldMismatch {
                field: "obs/actions".into(),
                expected: "rank-3 [T, M, D] and [T, M, A]".into(),
                got: format!("{:?} and {:?}", self.obs.shape(), self.actions.shape()),
            });
        }
        let (d, a) = (self.obs_dim(), self.action_dim());
        let tm = [t, m];
        self.obs.expect("obs", DType::F32, &[t, m, d])?;
        self.actions.expect("actions", DType::F32, &[t, m, a])?;
        self.log_probs.expect("log_probs", DType::F32, &tm)?;
        self.values.expect("values", DType::F32, &tm)?;
        self.rewards.expect("rewards", DType::F32, &tm)?;
        self.terminated.expect("terminated", DType::U8, &tm)?;
        self.truncated.expect("truncated", DType::U8, &tm)?;
        if let Some(tv) = &self.truncation_values {
            tv.expect("truncation_values", DType::F32, &tm)?;
        }
        self.last_obs.expect("last_obs", DType::F32, &[m, d])?;
        self.last_values.expect("last_values", DType::F32, &[m])?;
        if let Some(state) = &self.initial_state {
            let layers = state.h.shape().first().copied().unwrap_or(0);
            let hidden = state.h.shape().get(2).copied().unwrap_or(0);
            state.h.expect("initial_state.h", DType::F32, &[layers, m, hidden])?;
            state.c.expect("initial_state.c", DType::F32, &[layers, m, hidden])?;
        }
        if let Some(ep) = self.episodes.iter().find(|e| u64::from(e.env) >= m) {
            return Err(ProtocolError::invalid("episodes.env", format!("env {} outside 0..{m}", ep.env)));
        }
        Ok(())
    }
}
