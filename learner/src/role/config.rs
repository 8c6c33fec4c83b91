//! What the learner process needs: the run, the network and PPO settings, how collection is
//! synchronised, when to checkpoint and when to stop.

use std::net::SocketAddr;
use std::path::PathBuf;

use promptpick_common::models::ModelConfig;
use promptpick_common::session::TransportConfig;
use serde::{Deserialize, Serialize};

use crate::algorithms::PpoConfig;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    pub run_id: String,
    /// Where checkpoints/, metrics.csv, tb/ and plots/ go.
    pub run_dir: PathBuf,
    pub model: ModelConfig,
    pub ppo: PpoConfig,
    /// Policy steps per env in one chunk (T), as the actors are configured.
    pub rollout_steps: usize,
    /// Largest accepted policy lag (learner version − chunk version); 0 = synchronous PPO.
    pub max_policy_lag: u64,
    /// Seconds to wait, after the first chunk of an update, for the remaining live actors.
    pub actor_timeout_seconds: f64,
    /// Do not start updating before this many actors have delivered (start-up only).
    pub min_actors: usize,
    pub checkpoint_every: u64,
    /// Checkpoints kept on disk (older ones are deleted); at least 2 so a corrupt newest one has a fallback.
    pub keep_checkpoints: usize,
    pub max_iterations: u64,
    /// Stop after this many env steps (0 = no limit).
    pub max_env_steps: u64,
    /// Stop after this many seconds of training in this process (0 = no limit).
    pub max_wall_seconds: f64,
    /// Continue from the newest valid checkpoint in `run_dir/checkpoints`.
    pub resume: bool,
    /// A fresh run starts its network from this weights file (fine-tuning); unused on resume,
    /// where the checkpoint holds the weights.
    #[serde(default)]
    pub init_policy: Option<PathBuf>,
    pub transport: TransportConfig,
    pub metrics_addr: Option<SocketAddr>,
    pub torch_threads: i32,
    pub seed: u64,
    /// The resolved run configuration (TOML), saved inside every checkpoint.
    pub run_config_toml: String,
}
