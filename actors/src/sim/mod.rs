//! The physics core of a simulation shard (issue 2): a kinematic UR5e with a compliant five-finger
//! hand on rapier3d, tabletop and bin scenes, SPEC §4 observations, SPEC §5 rewards and
//! terminations, vectorised shards with auto-reset, a scripted privileged grasp and a benchmark.
//! The model and its measured choices are described in `docs/simulation.md`.
// Joints, links and servos live in parallel fixed-size arrays; indexing them together reads
// clearer than zipped iterators.
#![allow(clippy::needless_range_loop)]

pub mod bench;
pub mod config;
mod config_validation;
pub mod contacts;
pub mod convert;
pub mod demos;
pub mod env;
pub mod hand;
pub mod hand_clearance;
pub mod head_start;
pub mod kinematics;
pub mod obs;
pub mod privileged;
pub mod rewards;
pub mod robot;
pub mod scene_geometry;
pub mod scripted;
pub mod shard;
pub mod world;

#[cfg(test)]
mod head_start_tests;
#[cfg(test)]
mod kinematic_hand_tests;
#[cfg(test)]
mod table_press_tests;
#[cfg(test)]
mod target_weights_tests;
#[cfg(test)]
mod test_objects;
#[cfg(test)]
mod tests;

/// Revision of what a policy evaluation measures: physics, scenes, observations, rewards,
/// terminations. Raise it with any change that can move an evaluated rate, so results cached
/// against the old simulator (`promptpick report`'s cells) are evaluated again.
/// 1: session 11's bin (walls' contacts never recycled).
pub const SIMULATOR_REVISION: u32 = 1;

pub use config::{HandConfig, HandModel, RewardWeights, SceneKind, SimConfig, SolverConfig};
pub use privileged::PrivilegedState;
pub use rewards::RewardTerms;
pub use shard::{EpisodeEnd, EpisodeSummary, Shard, StepOutput};

/// Action: 6 arm joint-velocity targets then 5 servo targets, each in [−1, 1].
pub const ACTION_DIM: usize = 11;
pub const TEACHER_OBS_DIM: usize = 205;
pub const STUDENT_PROPRIO_DIM: usize = 43;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(
        "object `{object}`, part {part}: shape cannot be built (degenerate hull, zero volume or non-positive mass)"
    )]
    BadShape { object: String, part: usize },
    #[error("object `{0}` named by object_filter is not in the object set")]
    UnknownObject(String),
    #[error("simulation config: {0}")]
    Config(String),
}
