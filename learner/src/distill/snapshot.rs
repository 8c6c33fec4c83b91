//! The aggregated dataset on disk, so a resumed student run (`--resume`, or `train` restarting a
//! learner that died) trains on the episodes it had instead of a few fresh ones: every stored
//! episode, concatenated along time, in one safetensors file next to the checkpoints. Clouds are
//! kept as f16 — the precision they crossed the wire in (`DistillChunk`) — so the file is about
//! half the dataset's memory (≈ 210 MB for 100,000 steps at N = 256).
use std::collections::HashMap;
use std::path::Path;

use tch::{Device, Kind, Tensor};

use promptpick_common::models::tensor_io::{decode_tensors, encode_tensors};

use super::DistillError;
use super::dataset::EpisodeDataset;
use super::episode::Episode;

/// File name of the snapshot inside a run's `checkpoints/`.
pub const DATASET_FILE: &str = "dataset.safetensors";
const FORMAT: &str = "promptpick-dagger-dataset-v1";

/// Safetensors bytes of every episode of `dataset` (oldest first).
pub fn encode_dataset(dataset: &EpisodeDataset) -> Result<Vec<u8>, DistillError> {
    let episodes: Vec<&Episode> = dataset.episodes().collect();
    if episodes.is_empty() {
        return Err(DistillError::Episode("an empty dataset is not worth a snapshot".into()));
    }
    let cat = |f: fn(&Episode) -> &Tensor| Tensor::f_cat(&episodes.iter().map(|e| f(e)).collect::<Vec<_>>(), 0);
    let lengths: Vec<i64> = episodes.iter().map(|e| e.len() as i64).collect();
    let tensors = [
        ("proprio", cat(|e| &e.proprio)?),
        ("cloud", cat(|e| &e.cloud)?.f_to_kind(Kind::Half)?),
        ("teacher_mean", cat(|e| &e.teacher_mean)?),
        ("student_action", cat(|e| &e.student_action)?),
        ("done", cat(|e| &e.done)?.f_to_kind(Kind::Uint8)?),
        ("lengths", Tensor::f_from_slice(&lengths)?),
    ];
    let metadata = HashMap::from([("format".to_owned(), FORMAT.to_owned())]);
    Ok(encode_tensors(tensors.iter().map(|(n, t)| (*n, t)), metadata)?)
}

/// The episodes of a snapshot, checked against the widths the student expects (`proprio_dim`,
/// `num_points`, `action_dim`), into a dataset bounded by `capacity_steps` (the oldest are dropped
/// if the bound is now smaller). Anything inconsistent is an error naming what was wrong.
pub fn decode_dataset(
    bytes: &[u8],
    capacity_steps: usize,
    widths: (i64, i64, i64),
) -> Result<EpisodeDataset, DistillError> {
    let (tensors, metadata) = decode_tensors(bytes, Device::Cpu)?;
    if metadata.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(DistillError::Episode(format!("format is {:?}, expected {FORMAT:?}", metadata.get("format"))));
    }
    let get = |name: &str| {
        tensors
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, t)| t.shallow_clone())
            .ok_or_else(|| DistillError::Episode(format!("the snapshot has no `{name}`")))
    };
    let (proprio, cloud, teacher, acted, done, lengths) =
        (get("proprio")?, get("cloud")?, get("teacher_mean")?, get("student_action")?, get("done")?, get("lengths")?);
    let (p, n, a) = widths;
    let steps = proprio.size().first().copied().unwrap_or(0);
    let lengths: Vec<i64> = Vec::<i64>::try_from(&lengths.f_to_kind(Kind::Int64)?)?;
    let shapes_ok = proprio.size() == [steps, p]
        && cloud.size() == [steps, n, 4]
        && teacher.size() == [steps, a]
        && acted.size() == [steps, a]
        && done.size() == [steps]
        && lengths.iter().all(|&l| l > 0)
        && lengths.iter().sum::<i64>() == steps;
    if !shapes_ok {
        return Err(DistillError::Episode(format!(
            "snapshot shapes proprio {:?}, cloud {:?}, teacher_mean {:?}, student_action {:?}, done {:?}, \
             {} episodes of {} steps in all; the student expects widths {p}, {n} points, {a}",
            proprio.size(),
            cloud.size(),
            teacher.size(),
            acted.size(),
            done.size(),
            lengths.len(),
            lengths.iter().sum::<i64>()
        )));
    }
    let mut dataset = EpisodeDataset::new(capacity_steps);
    let mut start = 0;
    for len in lengths {
        let part = |t: &Tensor| t.f_narrow(0, start, len);
        dataset.push(Episode::new(part(&proprio)?, part(&cloud)?, part(&teacher)?, part(&acted)?, part(&done)?)?);
        start += len;
    }
    Ok(dataset)
}

/// Reads the snapshot at `path`, if there is one: `Ok(None)` when the file does not exist.
pub fn load_dataset(
    path: &Path,
    capacity_steps: usize,
    widths: (i64, i64, i64),
) -> Result<Option<EpisodeDataset>, DistillError> {
    match std::fs::read(path) {
        Ok(bytes) => decode_dataset(&bytes, capacity_steps, widths).map(Some),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(DistillError::Episode(format!("reading {}: {e}", path.display()))),
    }
}
