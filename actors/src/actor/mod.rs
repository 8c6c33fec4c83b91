//! The actor role: one process stepping a simulation shard with the current policy and publishing
//! rollout chunks stamped with the weights version that produced them.
mod chunk_credit;
mod collect;
mod config;
pub mod distill_collect;
pub mod distill_run;
mod exploration_noise;
pub mod head_start;
pub mod head_start_frontier;
mod metrics;
pub mod object_curriculum;
pub mod policy;
mod run;

pub use collect::episode_to_wire;
pub use config::ActorConfig;
pub use run::run;
