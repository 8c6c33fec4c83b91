//! Learning algorithms behind one trait, rsl_rl style: PPO for the teacher now, DAgger for the
//! student later as a sibling. A runner only needs [`Algorithm::update`].
pub mod adam;
pub mod demo_term;
pub mod lr_schedule;
pub mod ppo;
pub mod ppo_config;
pub mod ppo_loss;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use promptpick_common::models::ModelError;

use crate::storage::{RolloutStorage, StorageError};

pub use adam::Adam;
pub use demo_term::{DemoConfig, DemoTerm};
pub use ppo::Ppo;
pub use ppo_config::{LrSchedule, PpoConfig, Precision, cpu_has_native_bf16};
pub use ppo_loss::{LossTerms, ppo_loss};

#[derive(Debug, Error)]
pub enum AlgorithmError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Storage(#[from] StorageError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("invalid algorithm config: {0}")]
    Config(String),
    #[error("update produced a non-finite {what} ({value})")]
    NonFinite { what: &'static str, value: f64 },
}

/// What one update did, averaged over its minibatch steps (lr: the value after the update).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    pub policy_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    /// Mean KL(old ‖ new) of the action distribution, measured before each minibatch step.
    pub kl: f64,
    pub learning_rate: f64,
    /// Fraction of samples whose probability ratio left [1 − clip, 1 + clip].
    pub clip_fraction: f64,
    /// Global gradient L2 norm before clipping.
    pub grad_norm: f64,
    /// Behaviour-cloning loss of demo-augmented PPO and its weight (both 0 when it is off).
    pub demo_loss: f64,
    pub demo_weight: f64,
    pub minibatch_steps: u64,
    pub samples: u64,
}

impl UpdateStats {
    /// The per-update statistics by name, the one list that metrics, logs and the wire read.
    pub fn named(&self) -> [(&'static str, f64); 9] {
        [
            ("policy_loss", self.policy_loss),
            ("value_loss", self.value_loss),
            ("entropy", self.entropy),
            ("kl", self.kl),
            ("learning_rate", self.learning_rate),
            ("clip_fraction", self.clip_fraction),
            ("grad_norm", self.grad_norm),
            ("demo_loss", self.demo_loss),
            ("demo_weight", self.demo_weight),
        ]
    }
}

/// An on-policy learner that turns one filled rollout into a new policy version.
pub trait Algorithm {
    fn update(&mut self, storage: &RolloutStorage) -> Result<UpdateStats, AlgorithmError>;
}
