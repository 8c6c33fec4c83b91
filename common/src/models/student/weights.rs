//! The student's weights as safetensors bytes and files, through the shared `tensor_io`. Metadata
//! `format` = [`STUDENT_WEIGHTS_FORMAT`] and `student_config` (json) let a loader rebuild the
//! network; loading checks every name and shape before it changes anything. Tensor names are listed
//! in `docs/student.md` (`encoder.*`, `memory.{conv,lstm,transformer}.*`, `head.*`, `proprio_norm.*`).
use std::collections::HashMap;
use std::path::Path;

use tch::{Device, Tensor};

use super::super::ModelError;
use super::super::tensor_io::{assign_named, decode_tensors, encode_tensors, read_weights_file, write_weights_file};
use super::config::StudentConfig;
use super::policy::StudentPolicy;

/// Value of the `format` metadata entry of a student weights file.
pub const STUDENT_WEIGHTS_FORMAT: &str = "promptpick-student-v1";

/// The `student_config` metadata entry, checked for the right `format` first.
pub fn student_config_from_metadata(metadata: &HashMap<String, String>) -> Result<StudentConfig, ModelError> {
    match metadata.get("format") {
        Some(f) if f == STUDENT_WEIGHTS_FORMAT => {}
        other => {
            return Err(ModelError::Metadata(format!("format is {other:?}, expected \"{STUDENT_WEIGHTS_FORMAT}\"")));
        }
    }
    let json =
        metadata.get("student_config").ok_or_else(|| ModelError::Metadata("no `student_config` entry".into()))?;
    let mut value: serde_json::Value =
        serde_json::from_str(json).map_err(|e| ModelError::Metadata(format!("student_config: {e}")))?;
    // Files written before the cloud normalisation existed were trained on raw coordinates: they
    // load with the identity, not with today's defaults.
    if let Some(fields) = value.as_object_mut() {
        fields.entry("cloud_center").or_insert_with(|| serde_json::json!([0.0, 0.0, 0.0]));
        fields.entry("cloud_scale").or_insert_with(|| serde_json::json!(1.0));
    }
    serde_json::from_value(value).map_err(|e| ModelError::Metadata(format!("student_config: {e}")))
}

impl StudentPolicy {
    pub fn weights_metadata(&self) -> Result<HashMap<String, String>, ModelError> {
        let config = serde_json::to_string(&self.config).map_err(|e| ModelError::Metadata(e.to_string()))?;
        Ok(HashMap::from([
            ("format".to_owned(), STUDENT_WEIGHTS_FORMAT.to_owned()),
            ("student_config".to_owned(), config),
        ]))
    }

    /// Every parameter and buffer as safetensors bytes (f32, on the host).
    pub fn to_safetensors_bytes(&self) -> Result<Vec<u8>, ModelError> {
        let named = self.named_tensors();
        encode_tensors(named.iter().map(|(n, t)| (n.as_str(), *t)), self.weights_metadata()?)
    }

    /// Builds a network on `device` from bytes made by [`to_safetensors_bytes`](Self::to_safetensors_bytes).
    pub fn from_safetensors_bytes(bytes: &[u8], device: Device) -> Result<Self, ModelError> {
        let (tensors, metadata) = decode_tensors(bytes, device)?;
        let config = student_config_from_metadata(&metadata)?;
        let mut net = Self::new(&config, device, 0)?;
        net.assign(&tensors)?;
        Ok(net)
    }

    /// Replaces this network's weights with `bytes`, which must describe the same config.
    pub fn load_safetensors_bytes(&mut self, bytes: &[u8]) -> Result<(), ModelError> {
        let (tensors, metadata) = decode_tensors(bytes, self.device())?;
        let config = student_config_from_metadata(&metadata)?;
        if config != self.config {
            return Err(ModelError::ConfigMismatch {
                expected: serde_json::to_string(&self.config).unwrap_or_default(),
                found: metadata.get("student_config").cloned().unwrap_or_default(),
            });
        }
        self.assign(&tensors)
    }

    /// Copies `tensors` into this network's tensors after checking the names and shapes of all.
    pub fn assign(&mut self, tensors: &[(String, Tensor)]) -> Result<(), ModelError> {
        assign_named(&self.named_tensors(), tensors)
    }

    /// Writes the weights to `path` (not atomically; checkpoints use the learner's atomic writer).
    pub fn save_file(&self, path: &Path) -> Result<(), ModelError> {
        write_weights_file(path, &self.to_safetensors_bytes()?)
    }

    /// Reads a network from a weights file.
    pub fn load_file(path: &Path, device: Device) -> Result<Self, ModelError> {
        Self::from_safetensors_bytes(&read_weights_file(path)?, device)
    }

    /// A copy of this network on `device` (e.g. the learner's weights to an actor's CPU copy).
    pub fn clone_to(&self, device: Device) -> Result<Self, ModelError> {
        let mut net = Self::new(&self.config, device, 0)?;
        let owned: Vec<(String, Tensor)> = self.named_tensors().iter().map(|(n, t)| (n.clone(), t.detach())).collect();
        net.assign(&owned)?;
        Ok(net)
    }
}
