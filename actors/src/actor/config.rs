//! What one actor process needs to know: which run it serves, what it simulates, how it reaches
//! the cluster. Filled from the run's resolved config by the CLI (`promptpick actor`).

use std::net::SocketAddr;
use std::path::PathBuf;

use promptpick_common::session::TransportConfig;
use serde::{Deserialize, Serialize};

use crate::sim::SimConfig;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActorConfig {
    pub run_id: String,
    /// Unique within the run (`actor-0`, `host3-1`, ...): names its keys and its liveliness token.
    pub actor_id: String,
    pub sim: SimConfig,
    /// Objects file; `None` = the built-in 60-object set.
    pub objects_file: Option<PathBuf>,
    /// Environments stepped by this process (M).
    pub num_envs: usize,
    /// Policy steps per env in one rollout chunk (T).
    pub rollout_steps: usize,
    /// Seeds the shard and the action sampling; actors of one run get distinct seeds.
    pub seed: u64,
    /// Synchronous collection: after sending a chunk of version v, wait for v+1 before acting
    /// again, so that every sample of an update comes from the current policy.
    pub sync: bool,
    /// Asynchronous collection (`sync` off): chunks sent that the learner has not yet trained on
    /// (acknowledged in its weights messages) before this actor waits for the next version;
    /// 0 = never wait.
    #[serde(default)]
    pub max_chunks_ahead: u64,
    /// Longest wait for an acknowledgement before collecting anyway (a learner that lost chunks).
    #[serde(default = "default_ack_wait_seconds")]
    pub ack_wait_seconds: f64,
    pub transport: TransportConfig,
    pub metrics_addr: Option<SocketAddr>,
    /// libtorch intra-op threads for inference (1: actors own one core each).
    pub torch_threads: i32,
    /// Seconds between heartbeats.
    pub heartbeat_seconds: f64,
    /// Scripted head starts for a share of the episodes (training's start-state curriculum).
    #[serde(default)]
    pub head_start: super::head_start::HeadStartConfig,
    /// Targets drawn by this actor's running lifted rate per object (training's object curriculum).
    #[serde(default)]
    pub object_curriculum: super::object_curriculum::ObjectCurriculumConfig,
}

fn default_ack_wait_seconds() -> f64 {
    30.0
}
