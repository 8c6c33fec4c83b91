//! The learner role: gathers rollout chunks from the live actors, runs PPO, publishes weights,
//! writes checkpoints, metrics.csv, TensorBoard events and plots.
mod assemble;
mod barrier;
mod config;
mod episode_stats;
mod intake;
mod metrics;
mod outputs;
mod run;

pub use barrier::{Barrier, Offer};
pub use config::LearnerConfig;
pub use outputs::COLUMNS as METRICS_COLUMNS;
pub use run::run;
