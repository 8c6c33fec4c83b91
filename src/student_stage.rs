//! The `[student]` section of a run config: which frozen teacher the student imitates, the
//! student network, the DAgger settings, and how much data goes into each update (SPEC §2, §6).
//! A run with `stage = "student"` starts the segmentation service, the DAgger learner and student
//! actors instead of the PPO roles.

use std::path::PathBuf;

use promptpick_common::models::StudentConfig;
use promptpick_learner::distill::DaggerConfig;
use serde::{Deserialize, Serialize};

/// Which training stage a run is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// PPO on privileged state (the default).
    #[default]
    Teacher,
    /// DAgger from a frozen teacher, with the segmenter in the loop.
    Student,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudentStageConfig {
    /// The frozen teacher's policy file (`policy.safetensors` of a teacher run).
    pub teacher: Option<PathBuf>,
    /// The teacher's run config, whose simulation settings (action scaling, rates, hand, solver,
    /// rewards) the student run takes; unset: the `config.toml` beside the teacher's file or one
    /// folder up.
    pub teacher_config: Option<PathBuf>,
    /// Let a teacher with no run config act under this run's own `[sim]` settings. Off, such a
    /// teacher is refused: under other action scaling its actions move the arm at the wrong speed.
    pub own_sim_settings: bool,
    pub net: StudentConfig,
    pub dagger: DaggerConfig,
    /// New env steps (all actors) between two DAgger updates.
    pub steps_per_update: usize,
    /// DAgger updates in total.
    pub max_updates: u64,
    /// Send the renderer's instance ids with each frame (needed by the `synthetic` segmenter).
    pub send_ground_truth: bool,
    /// Chunks each actor publishes per student version before it waits for the next (0: never
    /// waits). With `actors × chunks_per_version × envs_per_actor × rollout_steps ≈
    /// steps_per_update` collection and update take turns instead of competing for the cores.
    pub chunks_per_version: u32,
    /// The longest such wait (s); then the actor collects on with the version it has.
    pub version_wait_s: f64,
}

impl Default for StudentStageConfig {
    fn default() -> Self {
        Self {
            teacher: None,
            teacher_config: None,
            own_sim_settings: false,
            net: StudentConfig::default(),
            dagger: DaggerConfig::default(),
            steps_per_update: 2048,
            max_updates: 200,
            send_ground_truth: true,
            chunks_per_version: 0,
            version_wait_s: 30.0,
        }
    }
}

impl StudentStageConfig {
    /// Checks what a student run needs before any process starts.
    pub fn validate(&self, cloud_points: usize) -> anyhow::Result<()> {
        let teacher = self.teacher.as_ref().ok_or_else(|| {
            anyhow::anyhow!("stage = \"student\" needs student.teacher (a teacher's policy.safetensors)")
        })?;
        anyhow::ensure!(teacher.is_file(), "student.teacher: {} is not a file", teacher.display());
        anyhow::ensure!(
            self.net.num_points as usize == cloud_points,
            "student.net.num_points ({}) must equal camera.cloud_points ({cloud_points})",
            self.net.num_points
        );
        anyhow::ensure!(self.steps_per_update > 0, "student.steps_per_update must be at least 1");
        anyhow::ensure!(
            self.version_wait_s.is_finite() && self.version_wait_s >= 0.0,
            "student.version_wait_s must be a non-negative number of seconds, got {}",
            self.version_wait_s
        );
        self.net.validate().map_err(|e| anyhow::anyhow!("student.net: {e}"))?;
        self.dagger.validate().map_err(|e| anyhow::anyhow!("student.dagger: {e}"))?;
        Ok(())
    }
}
