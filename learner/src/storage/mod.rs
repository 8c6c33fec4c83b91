//! Rollout storage for on-policy learning: typed `[T, M, …]` transitions, GAE returns and
//! advantages, and the minibatch generators (flat shuffled for the MLP, env sequences for the LSTM).
pub mod gae;
pub mod minibatch;
pub mod rollout;
pub mod shuffle;

pub use gae::{GaeOutput, gae};
pub use minibatch::{MAX_BEHAVIOUR_WEIGHT, MiniBatch};
pub use rollout::{RolloutShape, RolloutStorage, StorageError, Transition};
pub use shuffle::Shuffler;
