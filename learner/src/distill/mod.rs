//! DAgger for the student (SPEC §2, §6; rsl_rl's "distillation"): the student acts (mixed with the
//! teacher by the β schedule), the frozen teacher labels every step with its action mean, the
//! learner aggregates whole episodes in a bounded dataset and regresses the student onto the labels
//! with MSE over truncated-BPTT windows.
//!
//! Read in this order: [`config`] (keys and the β schedule), [`episode`] (what an actor delivers),
//! [`dataset`] (aggregation and eviction; [`snapshot`] keeps it across a resume), [`window`]
//! (what one minibatch is), [`dagger`] (the update),
//! [`bench`] (throughput).
pub mod bench;
pub mod config;
pub mod dagger;
pub mod dataset;
pub mod episode;
pub mod snapshot;
pub mod window;

use thiserror::Error;

use promptpick_common::models::ModelError;

pub use bench::{StudentBench, StudentBenchSpec, run_student_bench};
pub use config::{DaggerConfig, beta_schedule, learning_rate_schedule};
pub use dagger::{Dagger, DaggerStats};
pub use dataset::EpisodeDataset;
pub use episode::{Episode, EpisodeBuilder};
pub use window::{WindowBatch, sample_windows};

#[derive(Debug, Error)]
pub enum DistillError {
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("libtorch: {0}")]
    Torch(#[from] tch::TchError),
    #[error("invalid dagger config: {0}")]
    Config(String),
    #[error("episode data: {0}")]
    Episode(String),
    #[error("dataset holds {have} steps, a window needs {need}")]
    NotEnoughData { have: usize, need: usize },
    #[error("update produced a non-finite {what} ({value})")]
    NonFinite { what: &'static str, value: f64 },
}

#[cfg(test)]
mod tests;
