//! Messages the learner sends to every actor: new weights, and run control.
use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::codec::{MessageKind, WireMessage};
use super::error::ProtocolError;

/// A new policy version, published on `keys::weights` (Block congestion control) and kept as the
/// reply of the `keys::weights_latest` queryable for actors that join late.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsPublished {
    pub run_id: String,
    /// Strictly increasing from 1; actors stamp their rollouts with it.
    pub version: u64,
    /// Learner iteration that produced it.
    pub iteration: u64,
    /// JSON description of the network (kind `mlp`/`lstm`, layer sizes, obs/action sizes), enough
    /// to rebuild the module the safetensors tensors belong to.
    pub net: String,
    /// The whole policy (including the observation normaliser) as a safetensors file.
    #[serde(with = "serde_bytes")]
    pub safetensors: Vec<u8>,
    /// Sender's wall clock (ns since the Unix epoch) just before publishing, to measure broadcast
    /// latency on one host.
    pub published_unix_ns: u64,
    /// Actor id → `chunk_seq` of the newest chunk of that actor the learner has trained on (this
    /// learner process; empty before its first update). Asynchronous actors pace themselves by it.
    /// Absent on the wire = empty.
    #[serde(default)]
    pub consumed_chunks: BTreeMap<String, u64>,
}

impl WireMessage for WeightsPublished {
    const KIND: MessageKind = MessageKind::WeightsPublished;

    fn validate(&self) -> Result<(), ProtocolError> {
        if self.version == 0 {
            return Err(ProtocolError::invalid("version", "weights versions start at 1"));
        }
        Ok(())
    }
}

/// What the learner asks the actors to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlCommand {
    /// Finish the current step, close the session and exit with success.
    Stop,
    /// Stop stepping until `Resume` (e.g. while the learner checkpoints).
    Pause,
    Resume,
}

/// Published on `keys::control`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunControl {
    pub run_id: String,
    pub command: ControlCommand,
    /// Human-readable reason, for logs.
    pub reason: String,
}

impl WireMessage for RunControl {
    const KIND: MessageKind = MessageKind::RunControl;
}
