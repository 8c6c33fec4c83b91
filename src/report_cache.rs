//! The cells of `promptpick report` kept on disk (`<out>/cells/<run>__<scene>-<objects>-<split>.json`)
//! so that a report can be extended — another run, the bin half later — without evaluating again
//! what it already has. A cell is reused only when the policy file's bytes, the evaluation
//! budget (episodes, seeds, envs) and the simulator's revision are exactly those it was made with;
//! evaluations are deterministic for a seed, so a reused cell is the number a fresh evaluation
//! would give.
use std::path::{Path, PathBuf};

use anyhow::Context;
use promptpick_actors::objects::Split;
use promptpick_actors::sim::SceneKind;
use serde::{Deserialize, Serialize};

use crate::eval::EvalReport;

/// What a cell was computed from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellKey {
    /// Length and 64-bit FNV-1a hash (hex) of the policy file.
    pub policy_bytes: u64,
    pub policy_fnv1a: String,
    pub episodes: usize,
    pub seeds: Vec<u64>,
    pub envs: usize,
    /// `promptpick_actors::sim::SIMULATOR_REVISION` when the cell was made (0 in cells written
    /// before the field existed, which therefore never match).
    #[serde(default)]
    pub simulator_revision: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct CachedCell {
    key: CellKey,
    report: EvalReport,
}

/// 64-bit FNV-1a: enough to tell two weights files apart (not a defence against forgery).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

impl CellKey {
    pub fn new(policy: &Path, episodes: usize, seeds: &[u64], envs: usize) -> anyhow::Result<Self> {
        let bytes = std::fs::read(policy).with_context(|| format!("reading {}", policy.display()))?;
        Ok(Self {
            policy_bytes: bytes.len() as u64,
            policy_fnv1a: format!("{:016x}", fnv1a(&bytes)),
            episodes,
            seeds: seeds.to_vec(),
            envs,
            simulator_revision: promptpick_actors::sim::SIMULATOR_REVISION,
        })
    }
}

/// The cell files of one report directory.
#[derive(Debug, Clone)]
pub struct CellCache {
    dir: PathBuf,
}

impl CellCache {
    pub fn new(out: &Path) -> Self {
        Self { dir: out.join("cells") }
    }

    fn path(&self, run: &str, (scene, count, split): (SceneKind, usize, Split)) -> PathBuf {
        let scene = match scene {
            SceneKind::Tabletop => "tabletop",
            SceneKind::Bin => "bin",
        };
        let split = match split {
            Split::Train => "train",
            Split::Test => "test",
        };
        self.dir.join(format!("{run}__{scene}-{count}-{split}.json"))
    }

    /// The stored report of this cell if it was made from `key`; a missing, unreadable or
    /// differently made cell is `None` (logged), and is evaluated again.
    pub fn get(&self, run: &str, cell: (SceneKind, usize, Split), key: &CellKey) -> Option<EvalReport> {
        let path = self.path(run, cell);
        let text = std::fs::read_to_string(&path).ok()?;
        match serde_json::from_str::<CachedCell>(&text) {
            Ok(c) if c.key == *key => Some(c.report),
            Ok(_) => {
                tracing::info!(path = %path.display(), "cached cell made from another policy, budget or simulator: evaluating again");
                None
            }
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "unreadable cached cell: evaluating again");
                None
            }
        }
    }

    /// Stores a cell (write to a temporary file, then rename: a crash leaves no half cell).
    pub fn put(
        &self,
        run: &str,
        cell: (SceneKind, usize, Split),
        key: &CellKey,
        report: &EvalReport,
    ) -> anyhow::Result<()> {
        std::fs::create_dir_all(&self.dir).with_context(|| format!("creating {}", self.dir.display()))?;
        let path = self.path(run, cell);
        let tmp = path.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(&CachedCell { key: key.clone(), report: report.clone() })?;
        std::fs::write(&tmp, text).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, &path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(lifted: f64) -> EvalReport {
        EvalReport {
            episodes: 10,
            seeds: vec![1, 2],
            lifted,
            lifted_std: 0.1,
            goal: 0.2,
            goal_std: 0.05,
            mean_return: 3.0,
            per_seed: vec![(1, 0.5, 0.2), (2, 0.3, 0.2)],
            per_object: Vec::new(),
            head_start_steps: 0,
            settings_from: None,
        }
    }

    #[test]
    fn a_cell_is_reused_only_for_the_same_policy_bytes_and_budget() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let policy = dir.path().join("policy.safetensors");
        std::fs::write(&policy, b"weights v1")?;
        let cache = CellCache::new(dir.path());
        let cell = (SceneKind::Tabletop, 1, Split::Test);
        let key = CellKey::new(&policy, 10, &[1, 2], 4)?;
        assert_eq!(cache.get("run", cell, &key), None);
        cache.put("run", cell, &key, &report(0.4))?;
        assert_eq!(cache.get("run", cell, &key), Some(report(0.4)));
        // Another cell, run, budget or policy content: not reused.
        assert_eq!(cache.get("run", (SceneKind::Bin, 3, Split::Test), &key), None);
        assert_eq!(cache.get("other", cell, &key), None);
        assert_eq!(cache.get("run", cell, &CellKey::new(&policy, 20, &[1, 2], 4)?), None);
        let older_simulator = CellKey { simulator_revision: key.simulator_revision - 1, ..key.clone() };
        assert_eq!(cache.get("run", cell, &older_simulator), None);
        std::fs::write(&policy, b"weights v2")?;
        assert_eq!(cache.get("run", cell, &CellKey::new(&policy, 10, &[1, 2], 4)?), None);
        // A damaged cell file is evaluated again rather than trusted.
        std::fs::write(cache.path("run", cell), "{ not json")?;
        assert_eq!(cache.get("run", cell, &key), None);
        Ok(())
    }

    #[test]
    fn fnv1a_matches_its_published_test_vectors() {
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
