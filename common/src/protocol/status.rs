//! What any role publishes for whoever watches: heartbeats (membership details and rates) and the
//! learner's progress, which dashboards and `examples/python/follow_run.py` follow.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::codec::{MessageKind, WireMessage};

/// The roles of a run; also the `<role>` segment of `keys::heartbeat`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    Actor,
    Learner,
    Segmenter,
    Router,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Actor => "actor",
            Role::Learner => "learner",
            Role::Segmenter => "segmenter",
            Role::Router => "router",
        }
    }
}

/// Published every heartbeat period (default 1 s) on `keys::heartbeat(run, role, id)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heartbeat {
    pub run_id: String,
    pub role: Role,
    pub id: String,
    pub pid: u32,
    /// Counts heartbeats of this process from 0; a reset means the process restarted.
    pub seq: u64,
    pub uptime_seconds: f64,
    /// Actors: weights version acting now; learner: latest published version; others: 0.
    pub policy_version: u64,
    /// Actors: environments stepped; others: 0.
    pub num_envs: u32,
    /// Actors: env steps/s over the last period; learner: consumed env steps/s; segmenter: masks/s.
    pub rate_per_second: f64,
}

impl WireMessage for Heartbeat {
    const KIND: MessageKind = MessageKind::Heartbeat;
}

/// Which stage of the method the learner runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// PPO on privileged state.
    Teacher,
    /// DAgger distillation into the visual student.
    Student,
}

/// Published by the learner after every iteration on `keys::learner_status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerProgress {
    pub run_id: String,
    pub stage: Stage,
    pub iteration: u64,
    /// Weights version published at the end of this iteration.
    pub version: u64,
    /// Env steps consumed since the start of the run (resumed runs included).
    pub env_steps: u64,
    /// Env steps per second over this iteration (collection and update, wall clock).
    pub steps_per_second: f64,
    pub wall_seconds: f64,
    /// Episodes that ended during this iteration and the means over them (NaN when none ended).
    pub episodes: u64,
    pub mean_return: f64,
    pub mean_length: f64,
    pub lifted_rate: f64,
    pub goal_rate: f64,
    /// Mean per-episode sum of each reward term, by name.
    pub reward_terms: BTreeMap<String, f64>,
    /// Optimisation statistics by name: PPO `policy_loss`, `value_loss`, `entropy`, `approx_kl`,
    /// `learning_rate`, `clip_fraction`, `grad_norm`; DAgger `imitation_loss`, `grad_norm`, `beta`,
    /// `learning_rate`.
    pub losses: BTreeMap<String, f64>,
    pub live_actors: u32,
    /// Mean policy lag (learner version − chunk version) of the chunks used.
    pub mean_policy_lag: f64,
    /// Chunks dropped this iteration for exceeding the staleness bound.
    pub dropped_chunks: u64,
}

impl WireMessage for LearnerProgress {
    const KIND: MessageKind = MessageKind::LearnerProgress;
}
