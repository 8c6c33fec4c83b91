//! The actor-critic's weights as safetensors: bytes for Zenoh broadcasts, files for evaluation and
//! deployment. Metadata `format` and `model_config` (json) let a loader rebuild the network; loading
//! into an existing network checks every name and shape first and changes nothing on a mismatch.
use std::collections::HashMap;
use std::path::Path;

use tch::{Device, Tensor};

use super::tensor_io::{assign_named, decode_tensors, encode_tensors, read_weights_file, write_weights_file};
use super::{ActorCritic, ModelConfig, ModelError};

/// Value of the `format` metadata entry of an actor-critic weights file.
pub const WEIGHTS_FORMAT: &str = "promptpick-actor-critic-v1";

impl ActorCritic {
    /// Metadata written with the weights.
    pub fn weights_metadata(&self) -> Result<HashMap<String, String>, ModelError> {
        let config = serde_json::to_string(&self.config).map_err(|e| ModelError::Metadata(e.to_string()))?;
        Ok(HashMap::from([("format".to_owned(), WEIGHTS_FORMAT.to_owned()), ("model_config".to_owned(), config)]))
    }

    /// Every parameter and normaliser buffer as safetensors bytes (f32, on the host).
    pub fn to_safetensors_bytes(&self) -> Result<Vec<u8>, ModelError> {
        let named = self.named_tensors();
        encode_tensors(named.iter().map(|(n, t)| (n.as_str(), *t)), self.weights_metadata()?)
    }

    /// Builds a network on `device` from bytes made by [`to_safetensors_bytes`](Self::to_safetensors_bytes).
    pub fn from_safetensors_bytes(bytes: &[u8], device: Device) -> Result<Self, ModelError> {
        let (tensors, metadata) = decode_tensors(bytes, device)?;
        let config = config_from_metadata(&metadata)?;
        let mut net = Self::new(&config, device, 0)?;
        net.assign(&tensors)?;
        Ok(net)
    }

    /// Replaces this network's weights with `bytes`, which must describe the same config.
    pub fn load_safetensors_bytes(&mut self, bytes: &[u8]) -> Result<(), ModelError> {
        let (tensors, metadata) = decode_tensors(bytes, self.device())?;
        let config = config_from_metadata(&metadata)?;
        if config != self.config {
            return Err(ModelError::ConfigMismatch {
                expected: serde_json::to_string(&self.config).unwrap_or_default(),
                found: metadata.get("model_config").cloned().unwrap_or_default(),
            });
        }
        self.assign(&tensors)
    }

    /// Copies `tensors` into this network's tensors after checking names and shapes of all of them.
    pub fn assign(&mut self, tensors: &[(String, Tensor)]) -> Result<(), ModelError> {
        assign_named(&self.named_tensors(), tensors)
    }

    /// Starts this (fresh) network from a weights file of another run — fine-tuning: every
    /// parameter, σ and both normalisers are copied; this network keeps its own config. The file's
    /// network must have the same architecture ([`ModelConfig::architecture_differences`]); on
    /// any mismatch nothing changes and the error names the file and the differing fields.
    pub fn init_from_file(&mut self, path: &Path) -> Result<(), ModelError> {
        let in_file = |e: ModelError| ModelError::InFile { path: path.display().to_string(), source: Box::new(e) };
        let (tensors, metadata) = decode_tensors(&read_weights_file(path)?, self.device()).map_err(in_file)?;
        let found = config_from_metadata(&metadata).map_err(in_file)?;
        let differ = self.config.architecture_differences(&found);
        if !differ.is_empty() {
            return Err(ModelError::ArchitectureMismatch {
                path: path.display().to_string(),
                fields: differ.join(", "),
                comparison: format!(
                    "expected {}, the file has {}",
                    serde_json::to_string(&self.config).unwrap_or_default(),
                    metadata.get("model_config").map(String::as_str).unwrap_or_default()
                ),
            });
        }
        self.assign(&tensors).map_err(in_file)
    }

    /// Writes the weights to `path` (not atomically; checkpoints use the learner's atomic writer).
    pub fn save_file(&self, path: &Path) -> Result<(), ModelError> {
        write_weights_file(path, &self.to_safetensors_bytes()?)
    }

    /// Reads a network from a weights file.
    pub fn load_file(path: &Path, device: Device) -> Result<Self, ModelError> {
        Self::from_safetensors_bytes(&read_weights_file(path)?, device)
    }

    /// A copy of this network on `device` (e.g. the learner's CUDA weights to a CPU actor copy).
    pub fn clone_to(&self, device: Device) -> Result<Self, ModelError> {
        let mut net = Self::new(&self.config, device, 0)?;
        let named = self.named_tensors();
        let owned: Vec<(String, Tensor)> = named.iter().map(|(n, t)| (n.clone(), t.detach())).collect();
        net.assign(&owned)?;
        net.compute_kind = self.compute_kind;
        Ok(net)
    }
}

/// The `model_config` metadata entry, checked for the right `format` first.
pub fn config_from_metadata(metadata: &HashMap<String, String>) -> Result<ModelConfig, ModelError> {
    match metadata.get("format") {
        Some(f) if f == WEIGHTS_FORMAT => {}
        other => {
            return Err(ModelError::Metadata(format!("format is {other:?}, expected \"{WEIGHTS_FORMAT}\"")));
        }
    }
    let json = metadata.get("model_config").ok_or_else(|| ModelError::Metadata("no `model_config` entry".into()))?;
    serde_json::from_str(json).map_err(|e| ModelError::Metadata(format!("model_config: {e}")))
}
