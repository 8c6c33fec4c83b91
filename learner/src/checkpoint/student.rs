//! Student-stage checkpoints: safetensors with tensors `model.<name>` (every parameter and buffer
//! of the student), Adam's moments as in the teacher's format, and metadata `format`, `updates`,
//! `version` (the last published weights version), `adam_step`, `shuffler_state`,
//! `student_config`, `dagger_config`, `run_config` and `checksum`. The aggregated episode data set
//! is too large to go into every checkpoint: the learner keeps one snapshot of it beside them
//! (`distill::snapshot`, `checkpoints/dataset.safetensors`, rewritten at each checkpoint).
use std::path::{Path, PathBuf};

use tch::{Device, Tensor};

use promptpick_common::models::student::weights::{STUDENT_WEIGHTS_FORMAT, student_config_from_metadata};
use promptpick_common::models::{ModelError, StudentPolicy, decode_tensors};

use super::discovery::{candidates_with_prefix, prune};
use super::format::{encode_with_checksum, meta, parse, push_adam_moments, split_training_tensors, verify_checksum};
use super::{CheckpointError, write_atomic};
use crate::distill::{Dagger, DaggerConfig};
use crate::storage::Shuffler;

pub const STUDENT_CHECKPOINT_FORMAT: &str = "promptpick-student-checkpoint-v1";
const PREFIX: &str = "student_";

/// Everything a student checkpoint restores.
#[derive(Debug)]
pub struct LoadedStudentCheckpoint {
    pub dagger: Dagger,
    /// The weights version published last before the checkpoint.
    pub version: u64,
    pub run_config_json: String,
}

/// `dir/student_<updates, 8 digits>.safetensors`.
pub fn student_checkpoint_path(dir: &Path, updates: u64) -> PathBuf {
    dir.join(format!("{PREFIX}{updates:08}.safetensors"))
}

pub fn encode_student_checkpoint(dagger: &Dagger, version: u64, run_config_json: &str) -> Result<Vec<u8>, ModelError> {
    let mut named: Vec<(String, Tensor)> =
        dagger.policy.named_tensors().into_iter().map(|(n, t)| (format!("model.{n}"), t.shallow_clone())).collect();
    push_adam_moments(&mut named, &dagger.policy.parameters(), &dagger.optimizer);
    let mut metadata = dagger.policy.weights_metadata()?;
    let json = |e: serde_json::Error| ModelError::Metadata(e.to_string());
    metadata.insert("format".into(), STUDENT_CHECKPOINT_FORMAT.into());
    metadata.insert("updates".into(), dagger.updates.to_string());
    metadata.insert("version".into(), version.to_string());
    metadata.insert("adam_step".into(), dagger.optimizer.step.to_string());
    metadata.insert("shuffler_state".into(), dagger.rng.state.to_string());
    metadata.insert("dagger_config".into(), serde_json::to_string(&dagger.config).map_err(json)?);
    metadata.insert("run_config".into(), run_config_json.to_owned());
    encode_with_checksum(&named, metadata)
}

pub fn decode_student_checkpoint(
    bytes: &[u8],
    path: &Path,
    device: Device,
) -> Result<LoadedStudentCheckpoint, CheckpointError> {
    let model_err = |source| CheckpointError::Model { path: path.to_path_buf(), source };
    let (tensors, metadata) = decode_tensors(bytes, device).map_err(model_err)?;
    let format = meta(&metadata, "format", path)?;
    if format != STUDENT_CHECKPOINT_FORMAT {
        return Err(CheckpointError::Metadata {
            path: path.to_path_buf(),
            key: "format",
            problem: format!("`{format}`, expected `{STUDENT_CHECKPOINT_FORMAT}`"),
        });
    }
    verify_checksum(bytes, &metadata, path)?;
    let updates: u64 = parse(&metadata, "updates", path)?;
    let version: u64 = parse(&metadata, "version", path)?;
    let adam_step: i64 = parse(&metadata, "adam_step", path)?;
    let shuffler_state: u64 = parse(&metadata, "shuffler_state", path)?;
    let dagger_config: DaggerConfig = serde_json::from_str(meta(&metadata, "dagger_config", path)?).map_err(|e| {
        CheckpointError::Metadata { path: path.to_path_buf(), key: "dagger_config", problem: e.to_string() }
    })?;
    let run_config_json = meta(&metadata, "run_config", path)?.to_owned();
    // The model part of the metadata is the student weights format; reuse its config parser.
    let mut weights_metadata = metadata.clone();
    weights_metadata.insert("format".into(), STUDENT_WEIGHTS_FORMAT.into());
    let student_config = student_config_from_metadata(&weights_metadata).map_err(model_err)?;

    let mut policy = StudentPolicy::new(&student_config, device, 0).map_err(model_err)?;
    let parts = split_training_tensors(tensors, &policy.named_tensors(), &policy.parameters()).map_err(model_err)?;
    policy.assign(&parts.model).map_err(model_err)?;
    let (exp_avg, exp_avg_sq) = (parts.exp_avg, parts.exp_avg_sq);
    let mut dagger = Dagger::new(policy, dagger_config).map_err(|e| CheckpointError::Metadata {
        path: path.to_path_buf(),
        key: "dagger_config",
        problem: e.to_string(),
    })?;
    dagger.updates = updates;
    dagger.rng = Shuffler::new(shuffler_state);
    dagger.optimizer.step = adam_step;
    dagger.optimizer.exp_avg = exp_avg;
    dagger.optimizer.exp_avg_sq = exp_avg_sq;
    Ok(LoadedStudentCheckpoint { dagger, version, run_config_json })
}

/// Writes `student_<updates>.safetensors` in `dir` atomically, keeps the `keep` newest, and
/// returns the path.
pub fn save_student_checkpoint(
    dir: &Path,
    dagger: &Dagger,
    version: u64,
    run_config_json: &str,
    keep: usize,
) -> Result<PathBuf, CheckpointError> {
    let path = student_checkpoint_path(dir, dagger.updates);
    std::fs::create_dir_all(dir).map_err(|source| CheckpointError::Io { path: dir.to_path_buf(), source })?;
    let bytes = encode_student_checkpoint(dagger, version, run_config_json)
        .map_err(|source| CheckpointError::Model { path: path.clone(), source })?;
    write_atomic(&path, &bytes)?;
    prune(dir, PREFIX, keep.max(1))?;
    Ok(path)
}

/// The newest student checkpoint in `dir` that loads, skipping (and logging) newer broken ones;
/// `Ok(None)` when there is none.
pub fn latest_valid_student(
    dir: &Path,
    device: Device,
) -> Result<Option<(PathBuf, LoadedStudentCheckpoint)>, CheckpointError> {
    if !dir.exists() {
        return Ok(None);
    }
    for (_, path) in candidates_with_prefix(dir, PREFIX)? {
        let loaded = std::fs::read(&path)
            .map_err(|source| CheckpointError::Io { path: path.clone(), source })
            .and_then(|bytes| decode_student_checkpoint(&bytes, &path, device));
        match loaded {
            Ok(c) => return Ok(Some((path, c))),
            Err(e) => tracing::warn!(path = %path.display(), error = %e, "skipping unusable student checkpoint"),
        }
    }
    Ok(None)
}
