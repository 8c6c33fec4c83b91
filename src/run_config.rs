//! The resolved configuration of a run: a preset (TOML, `configs/<name>.toml`) plus `--set`
//! overrides, deserialised strictly (`deny_unknown_fields`, so a typo is an error naming the key).
//! `promptpick train` writes it to `<run-dir>/config.toml`; every child process reads that file, so
//! the learner and all actors agree on one configuration. Reference: docs/config.md.

use std::path::{Path, PathBuf};

use anyhow::Context;
use promptpick_actors::sim::SimConfig;
use promptpick_common::models::ModelConfig;
use promptpick_learner::algorithms::PpoConfig;
use promptpick_segmenter::ServiceConfig;
use serde::{Deserialize, Serialize};

use crate::overrides::apply_override;
use crate::student_stage::{Stage, StudentStageConfig};
use promptpick_actors::actor::head_start::HeadStartConfig;
use promptpick_actors::actor::object_curriculum::ObjectCurriculumConfig;
use promptpick_actors::camera::CameraConfig;

/// Presets shipped with the binary, so `--preset NAME` works from any directory.
const BUILTIN_PRESETS: &[(&str, &str)] = &[
    ("smoke", include_str!("../configs/smoke.toml")),
    ("reach", include_str!("../configs/reach.toml")),
    ("tabletop-1", include_str!("../configs/tabletop-1.toml")),
    ("tabletop-1-dapg", include_str!("../configs/tabletop-1-dapg.toml")),
    ("tabletop", include_str!("../configs/tabletop.toml")),
    ("bin", include_str!("../configs/bin.toml")),
    ("smoke-student", include_str!("../configs/smoke-student.toml")),
    ("tabletop-1-student", include_str!("../configs/tabletop-1-student.toml")),
    ("tabletop-student", include_str!("../configs/tabletop-student.toml")),
    ("bin-student", include_str!("../configs/bin-student.toml")),
];

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Names the run's Zenoh keys and its directory; `promptpick train` sets it to
    /// `<preset>-<UTC time>` when empty.
    #[serde(default)]
    pub run_id: String,
    /// Preset the run started from (informational).
    #[serde(default)]
    pub preset: String,
    /// Seeds the network initialisation, PPO shuffling and (offset per actor) the simulation.
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default)]
    pub sim: SimConfig,
    /// Objects file; empty = the built-in 60-object set.
    #[serde(default)]
    pub objects_file: Option<PathBuf>,
    #[serde(default)]
    pub model: ModelConfig,
    /// A teacher weights file (`policy.safetensors` of an earlier run or a `models/` folder) a
    /// fresh run starts its network from — actor, critic, σ and both normalisers — to fine-tune it
    /// on this run's scene; the optimiser, learning rate and iteration count start fresh. `[model]`
    /// must describe the same architecture. Unset (the default): a freshly initialised network.
    #[serde(default)]
    pub init_policy: Option<PathBuf>,
    #[serde(default)]
    pub ppo: PpoConfig,
    #[serde(default)]
    pub cluster: ClusterConfig,
    #[serde(default)]
    pub budget: BudgetConfig,
    #[serde(default)]
    pub checkpoint: CheckpointConfig,
    /// The segmentation service's settings (docs/segmenter.md §3); `promptpick segmenter serve
    /// --config <run-dir>/config.toml` reads this section.
    #[serde(default)]
    pub segmenter: ServiceConfig,
    /// `teacher` (PPO, the default) or `student` (DAgger with the segmenter in the loop).
    #[serde(default)]
    pub stage: Stage,
    #[serde(default)]
    pub student: StudentStageConfig,
    /// The student's fixed RGB-D camera (student stage only).
    #[serde(default)]
    pub camera: CameraConfig,
    /// Scripted-grasp demonstrations for demo-augmented PPO (off by default).
    #[serde(default)]
    pub demos: DemoRecordingConfig,
    /// Scripted head starts for a share of the training episodes (a start-state curriculum; off by
    /// default). Evaluation always starts from the reset.
    #[serde(default)]
    pub head_start: HeadStartConfig,
    /// Training targets drawn by each actor's running lifted rate per object (off by default).
    /// Evaluation always draws uniformly.
    #[serde(default)]
    pub object_curriculum: ObjectCurriculumConfig,
}

/// `[demos]`: a fresh `promptpick train` run records the scripted grasp's lifted episodes on the
/// run's scene and split into `<run-dir>/demos.safetensors` and points `ppo.demos.file` at it.
/// Whether and how strongly PPO uses them is `ppo.demos` (coef, decay, pretrain_steps).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DemoRecordingConfig {
    /// Scripted episodes per object of the split (0 = record none).
    pub episodes_per_object: usize,
    /// σ of Gaussian noise on the executed scripted actions (labels stay clean; DART). Demos of a
    /// noisy script show recoveries a cloned stochastic policy needs.
    pub action_noise: f32,
}

fn default_seed() -> u64 {
    1
}

/// How collection is spread and synchronised.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClusterConfig {
    /// Actor processes `promptpick train` starts (0 = one per core, leaving the learner its share).
    pub actors: usize,
    pub envs_per_actor: usize,
    /// Policy steps per env in one chunk (T); the PPO batch is T × envs_per_actor × actors.
    pub rollout_steps: usize,
    /// Synchronous PPO: actors wait for version v+1 after sending a chunk of version v.
    pub sync: bool,
    /// Largest accepted policy lag; 0 with `sync` is on-policy PPO.
    pub max_policy_lag: u64,
    /// Without `sync`: chunks an actor may have sent that the learner has not trained on yet
    /// before it waits for the next version (0 = never wait; the surplus goes stale and is dropped).
    pub max_chunks_ahead: u64,
    /// Seconds the learner waits for a silent actor before dropping it from an update.
    pub actor_timeout_seconds: f64,
    pub actor_torch_threads: i32,
    pub learner_torch_threads: i32,
    /// Restart an actor process that exits unexpectedly (train only).
    pub restart_actors: bool,
    /// Restart a learner that dies (not a clean finish) with `--resume`, at most this many times.
    pub learner_restarts: u32,
}

impl Default for ClusterConfig {
    fn default() -> Self {
        Self {
            actors: 0,
            envs_per_actor: 16,
            rollout_steps: 32,
            sync: true,
            max_policy_lag: 0,
            max_chunks_ahead: 2,
            actor_timeout_seconds: 30.0,
            actor_torch_threads: 1,
            learner_torch_threads: 2,
            restart_actors: true,
            learner_restarts: 3,
        }
    }
}

/// When training stops (whichever limit is reached first; 0 = no limit).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BudgetConfig {
    pub max_iterations: u64,
    pub max_env_steps: u64,
    pub max_wall_seconds: f64,
}

impl Default for BudgetConfig {
    fn default() -> Self {
        Self { max_iterations: 1000, max_env_steps: 0, max_wall_seconds: 0.0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CheckpointConfig {
    /// Write a checkpoint every this many iterations (and at the end).
    pub every: u64,
    /// Checkpoints kept on disk (at least 2, so a corrupt newest one has a fallback).
    pub keep: usize,
}

impl Default for CheckpointConfig {
    fn default() -> Self {
        Self { every: 10, keep: 3 }
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            run_id: String::new(),
            preset: String::new(),
            seed: default_seed(),
            sim: SimConfig::default(),
            objects_file: None,
            model: ModelConfig::default(),
            init_policy: None,
            ppo: PpoConfig::default(),
            cluster: ClusterConfig::default(),
            budget: BudgetConfig::default(),
            checkpoint: CheckpointConfig::default(),
            segmenter: ServiceConfig::default(),
            stage: Stage::Teacher,
            student: StudentStageConfig::default(),
            camera: CameraConfig::default(),
            demos: DemoRecordingConfig::default(),
            head_start: HeadStartConfig::default(),
            object_curriculum: ObjectCurriculumConfig::default(),
        }
    }
}

/// The reward fields every resolved config has carried since the first runs: a `[sim.rewards]`
/// table with all of them was written by `train`, not by hand, so a key missing from it was added
/// to the project after the run.
const REWARD_FIELDS_OF_EVERY_RESOLVED_CONFIG: [&str; 10] = [
    "alive",
    "grab",
    "lift",
    "reach_goal",
    "goal_bonus",
    "lift_height",
    "goal_radius",
    "grab_reached",
    "arm_force_limit",
    "table_force_limit",
];

/// Reward settings added after runs had been recorded: key, the value that reproduces how those
/// runs were trained (their default would change the reward), and what that value means.
fn reward_settings_older_runs_lack() -> [(&'static str, toml::Value, &'static str); 2] {
    [
        ("goal_after_lift", toml::Value::Boolean(false), "goal terms paid from the first step"),
        ("lift_deadband", toml::Value::Float(0.0), "every rise of the target pays lift"),
    ]
}

/// A run's resolved config from before a reward setting existed keeps the reward it was trained
/// with when it is resumed or evaluated, instead of switching to the newer default.
fn keep_rewards_of_older_runs(doc: &mut toml::Table, path: &Path) {
    let Some(rewards) = doc.get_mut("sim").and_then(|s| s.get_mut("rewards")).and_then(|r| r.as_table_mut()) else {
        return;
    };
    if !REWARD_FIELDS_OF_EVERY_RESOLVED_CONFIG.iter().all(|k| rewards.contains_key(*k)) {
        return;
    }
    for (key, trained_with, meaning) in reward_settings_older_runs_lack() {
        if !rewards.contains_key(key) {
            tracing::info!(config = %path.display(), "a run from before sim.rewards.{key}: {meaning}, as it was trained");
            rewards.insert(key.into(), trained_with);
        }
    }
}

impl RunConfig {
    /// A preset by built-in name or by path to a TOML file, with `--set` overrides applied.
    pub fn resolve(preset: &str, overrides: &[String]) -> anyhow::Result<Self> {
        let (source, text) = match BUILTIN_PRESETS.iter().find(|(n, _)| *n == preset) {
            Some((name, text)) => (format!("preset {name}"), text.to_string()),
            None => {
                let path = Path::new(preset);
                let text = std::fs::read_to_string(path).with_context(|| {
                    let names: Vec<_> = BUILTIN_PRESETS.iter().map(|(n, _)| *n).collect();
                    format!("preset {preset:?} is neither a built-in ({}) nor a readable file", names.join(", "))
                })?;
                (path.display().to_string(), text)
            }
        };
        let mut config = Self::parse_with_overrides(&text, &source, overrides)?;
        if config.preset.is_empty() {
            config.preset = preset.to_string();
        }
        Ok(config)
    }

    /// `text` (from `source`, for messages) with `--set` overrides applied, deserialised and validated.
    fn parse_with_overrides(text: &str, source: &str, overrides: &[String]) -> anyhow::Result<Self> {
        let mut doc: toml::Table = text.parse().with_context(|| format!("{source}: not valid TOML"))?;
        for o in overrides {
            apply_override(&mut doc, o)?;
        }
        let config: RunConfig =
            toml::Value::Table(doc).try_into().with_context(|| format!("{source} (with --set overrides)"))?;
        config.validate()?;
        Ok(config)
    }

    /// Reads a resolved config written by `promptpick train` (or by hand, for multi-node runs).
    pub fn load(path: &Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut doc: toml::Table = text.parse().with_context(|| format!("{}: not valid TOML", path.display()))?;
        keep_rewards_of_older_runs(&mut doc, path);
        let config: RunConfig = toml::Value::Table(doc).try_into().with_context(|| format!("{}", path.display()))?;
        config.validate()?;
        Ok(config)
    }

    /// The config of a run being resumed, with `--set` overrides applied on top — the same as
    /// editing its `config.toml` by hand (the learner logs what differs from the checkpoint).
    pub fn load_for_resume(path: &Path, overrides: &[String]) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let mut doc: toml::Table = text.parse().with_context(|| format!("{}: not valid TOML", path.display()))?;
        keep_rewards_of_older_runs(&mut doc, path);
        let text = toml::to_string(&doc)?;
        Self::parse_with_overrides(&text, &path.display().to_string(), overrides)
    }

    pub fn to_toml(&self) -> anyhow::Result<String> {
        Ok(toml::to_string_pretty(self)?)
    }

    pub fn validate(&self) -> anyhow::Result<()> {
        let c = &self.cluster;
        anyhow::ensure!(c.envs_per_actor > 0, "cluster.envs_per_actor must be at least 1");
        anyhow::ensure!(c.rollout_steps > 0, "cluster.rollout_steps must be at least 1");
        anyhow::ensure!(c.actor_timeout_seconds > 0.0, "cluster.actor_timeout_seconds must be positive");
        // An actor k chunks ahead sends chunks that lag by up to k − 1 versions when they are used.
        anyhow::ensure!(
            c.sync || c.max_chunks_ahead == 0 || c.max_chunks_ahead <= c.max_policy_lag + 1,
            "cluster.max_chunks_ahead = {} lets chunks lag by {} versions, beyond cluster.max_policy_lag = {}: \
             raise max_policy_lag or lower max_chunks_ahead (0 = actors never wait)",
            c.max_chunks_ahead,
            c.max_chunks_ahead - 1,
            c.max_policy_lag
        );
        anyhow::ensure!(self.checkpoint.keep >= 2, "checkpoint.keep must be at least 2");
        self.sim.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        self.ppo.validate().map_err(|e| anyhow::anyhow!("ppo: {e}"))?;
        self.model.validate().map_err(|e| anyhow::anyhow!("model: {e}"))?;
        self.camera.validate().map_err(|e| anyhow::anyhow!("camera: {e}"))?;
        self.head_start.validate().map_err(|e| anyhow::anyhow!("head_start: {e}"))?;
        anyhow::ensure!(
            self.head_start.probability == 0.0 || self.stage == Stage::Teacher,
            "head_start is for teacher training (stage = \"teacher\"); the student stage starts every episode at the reset"
        );
        self.object_curriculum.validate().map_err(|e| anyhow::anyhow!("object_curriculum: {e}"))?;
        anyhow::ensure!(
            self.init_policy.is_none() || self.stage == Stage::Teacher,
            "init_policy starts a teacher (stage = \"teacher\"); a student stage names its teacher in student.teacher"
        );
        anyhow::ensure!(
            !self.object_curriculum.enabled || self.stage == Stage::Teacher,
            "object_curriculum is for teacher training (stage = \"teacher\"); the student stage draws its targets uniformly"
        );
        if self.stage == Stage::Student {
            self.student.validate(self.camera.cloud_points)?;
            let per_version = self.student.chunks_per_version as usize * c.envs_per_actor * c.rollout_steps;
            // A throttle that holds back more than an update needs would make every update wait out
            // `version_wait_s` (an actor of another machine can still join and add its share).
            anyhow::ensure!(
                self.student.chunks_per_version == 0
                    || per_version * self.actor_count() >= self.student.steps_per_update,
                "student.chunks_per_version ({}) × cluster.actors ({}) × envs_per_actor ({}) × rollout_steps ({}) is \
                 below student.steps_per_update ({}): every update would wait for data the actors hold back",
                self.student.chunks_per_version,
                self.actor_count(),
                c.envs_per_actor,
                c.rollout_steps,
                self.student.steps_per_update
            );
        }
        let d = &self.ppo.demos;
        if d.enabled() {
            anyhow::ensure!(
                d.file.is_some() || self.demos.episodes_per_object > 0,
                "ppo.demos.coef / pretrain_steps need demonstrations: set demos.episodes_per_object (recorded by \
                 train) or ppo.demos.file"
            );
            anyhow::ensure!(
                self.model.kind == promptpick_common::models::NetKind::Mlp,
                "demo-augmented PPO needs the feed-forward teacher (model.kind = \"mlp\")"
            );
        }
        anyhow::ensure!(
            self.demos.action_noise >= 0.0 && self.demos.action_noise.is_finite(),
            "demos.action_noise must be a finite σ ≥ 0, got {}",
            self.demos.action_noise
        );
        Ok(())
    }

    /// Actor processes to start: `cluster.actors`, or one per core minus one for the learner.
    pub fn actor_count(&self) -> usize {
        if self.cluster.actors > 0 {
            return self.cluster.actors;
        }
        let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(2);
        cores.saturating_sub(1).max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_preset_resolves() {
        // Student presets name their teacher on the command line; any existing file passes the check.
        let teacher = tempfile::NamedTempFile::new().unwrap();
        let set_teacher = format!("student.teacher={}", teacher.path().display());
        for (name, _) in BUILTIN_PRESETS {
            let sets = if name.ends_with("-student") { vec![set_teacher.clone()] } else { Vec::new() };
            RunConfig::resolve(name, &sets).unwrap_or_else(|e| panic!("{name}: {e:#}"));
        }
        let without = RunConfig::resolve("smoke-student", &[]).unwrap_err();
        assert!(format!("{without:#}").contains("student.teacher"), "{without:#}");
    }

    #[test]
    fn simulation_settings_out_of_range_are_refused_naming_the_key() {
        for (set, names) in [
            ("sim.physics_hz=0", "sim.physics_hz"),
            ("sim.rewards.table_force_limit=-5", "sim.rewards.table_force_limit"),
            ("sim.ema_alpha=1.5", "sim.ema_alpha"),
            ("sim.hand.max_torque=-1", "sim.hand.max_torque"),
            ("sim.arm_speed=nan", "sim.arm_speed"),
        ] {
            let err = RunConfig::resolve("tabletop-1", &[set.to_string()]).unwrap_err();
            assert!(format!("{err:#}").contains(names), "{set}: {err:#}");
        }
    }

    #[test]
    fn demo_augmentation_without_demonstrations_is_refused() {
        let err = RunConfig::resolve("tabletop-1", &["ppo.demos.coef=1.0".into()]).unwrap_err();
        assert!(format!("{err:#}").contains("demos.episodes_per_object"), "{err:#}");
        let ok = RunConfig::resolve("tabletop-1-dapg", &[]).unwrap();
        assert!(ok.ppo.demos.enabled() && ok.demos.episodes_per_object > 0);
    }

    #[test]
    fn head_starts_are_validated_and_kept_to_the_teacher_stage() {
        let c = RunConfig::resolve("tabletop-1", &["head_start.probability=0.5".into()]).unwrap();
        assert_eq!(c.head_start.probability, 0.5);
        assert_refused("tabletop-1", "head_start.probability=2.0", "head_start: probability");
        assert_refused("smoke", "head_start.max_steps=0", "max_steps");
        let err = student_stage_error("head_start.probability=0.5");
        assert!(err.contains("head_start is for teacher training"), "{err}");
    }

    /// `preset` with the override `set` must be refused with a message that contains `expected`.
    fn assert_refused(preset: &str, set: &str, expected: &str) {
        let err = format!("{:#}", RunConfig::resolve(preset, &[set.to_string()]).unwrap_err());
        assert!(err.contains(expected), "{set}: {err}");
    }

    /// The error of the `smoke-student` preset (with a teacher file) resolved with `set`.
    fn student_stage_error(set: &str) -> String {
        let teacher = tempfile::NamedTempFile::new().unwrap();
        let sets = [set.to_string(), format!("student.teacher={}", teacher.path().display())];
        format!("{:#}", RunConfig::resolve("smoke-student", &sets).unwrap_err())
    }

    #[test]
    fn init_policy_starts_a_teacher_and_is_refused_for_the_student_stage() {
        let c = RunConfig::resolve("bin", &["init_policy=models/teacher/policy.safetensors".into()]).unwrap();
        assert_eq!(c.init_policy.as_deref(), Some(Path::new("models/teacher/policy.safetensors")));
        assert!(RunConfig::resolve("bin", &[]).unwrap().init_policy.is_none(), "off by default");
        let err = student_stage_error("init_policy=models/teacher/policy.safetensors");
        assert!(err.contains("init_policy starts a teacher"), "{err}");
    }

    #[test]
    fn the_object_curriculum_is_validated_and_kept_to_the_teacher_stage() {
        let c = RunConfig::resolve("tabletop-1", &["object_curriculum.enabled=true".into()]).unwrap();
        assert!(c.object_curriculum.enabled);
        assert_refused("tabletop-1", "object_curriculum.floor=-1", "object_curriculum: floor");
        assert_refused("tabletop-1", "object_curriculum.rate_step=0", "object_curriculum: rate_step");
        let err = student_stage_error("object_curriculum.enabled=true");
        assert!(err.contains("object_curriculum is for teacher training"), "{err}");
    }

    #[test]
    fn asynchronous_actors_may_not_run_further_ahead_than_the_lag_bound_allows() {
        let set = |v: &[&str]| RunConfig::resolve("tabletop-1", &v.iter().map(|s| s.to_string()).collect::<Vec<_>>());
        let ok = set(&["cluster.sync=false", "cluster.max_policy_lag=1"]).unwrap();
        assert_eq!(ok.cluster.max_chunks_ahead, 2, "the default keeps one chunk queued while the next is collected");
        let err = set(&["cluster.sync=false", "cluster.max_policy_lag=1", "cluster.max_chunks_ahead=3"]).unwrap_err();
        assert!(format!("{err:#}").contains("cluster.max_chunks_ahead = 3 lets chunks lag by 2"), "{err:#}");
        set(&["cluster.sync=false", "cluster.max_policy_lag=0", "cluster.max_chunks_ahead=0"]).unwrap();
        set(&["cluster.max_chunks_ahead=9"]).expect("ignored by synchronous collection");
    }

    #[test]
    fn an_unknown_key_is_an_error_that_names_it() {
        let err = RunConfig::resolve("smoke", &["cluster.actorz=3".into()]).unwrap_err();
        assert!(format!("{err:#}").contains("actorz"), "{err:#}");
    }

    #[test]
    fn overrides_reach_nested_tables() {
        let c = RunConfig::resolve("smoke", &["cluster.envs_per_actor=3".into(), "sim.scene=bin".into()]).unwrap();
        assert_eq!(c.cluster.envs_per_actor, 3);
        assert_eq!(c.sim.scene, promptpick_actors::sim::SceneKind::Bin);
    }

    #[test]
    fn a_resume_takes_overrides_on_top_of_the_runs_config() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let started = RunConfig::resolve("smoke", &["ppo.learning_rate=1e-4".into()]).unwrap();
        std::fs::write(&path, started.to_toml().unwrap()).unwrap();
        let longer = RunConfig::load_for_resume(&path, &["budget.max_wall_seconds=5000".into()]).unwrap();
        assert_eq!(longer.budget.max_wall_seconds, 5000.0);
        assert_eq!(longer.ppo.learning_rate, 1e-4, "what the run started with stays");
        let typo = RunConfig::load_for_resume(&path, &["budget.max_wall_secs=5".into()]).unwrap_err();
        assert!(format!("{typo:#}").contains("max_wall_secs"), "{typo:#}");
    }

    #[test]
    fn a_run_from_before_the_goal_gate_keeps_its_reward_and_new_runs_get_the_gate() {
        let fresh = RunConfig::resolve("tabletop-1", &[]).unwrap();
        assert!(fresh.sim.rewards.goal_after_lift, "presets get the gate");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let older = fresh
            .to_toml()
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("goal_after_lift"))
            .collect::<Vec<_>>()
            .join("\n");
        assert!(!older.contains("goal_after_lift"));
        std::fs::write(&path, &older).unwrap();
        assert!(!RunConfig::load(&path).unwrap().sim.rewards.goal_after_lift, "eval of an older run");
        assert!(!RunConfig::load_for_resume(&path, &[]).unwrap().sim.rewards.goal_after_lift, "resume of an older run");
        let changed = RunConfig::load_for_resume(&path, &["sim.rewards.goal_after_lift=true".into()]).unwrap();
        assert!(changed.sim.rewards.goal_after_lift, "an explicit override still wins");
        std::fs::write(&path, fresh.to_toml().unwrap()).unwrap();
        assert!(
            RunConfig::load_for_resume(&path, &[]).unwrap().sim.rewards.goal_after_lift,
            "a newer run keeps the gate"
        );
    }

    #[test]
    fn a_run_from_before_the_lift_deadband_keeps_paying_every_rise() {
        let fresh = RunConfig::resolve("tabletop-1", &[]).unwrap();
        assert!(fresh.sim.rewards.lift_deadband > 0.0, "presets get the deadband");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        let older: Vec<_> =
            fresh.to_toml().unwrap().lines().filter(|l| !l.starts_with("lift_deadband")).map(String::from).collect();
        std::fs::write(&path, older.join("\n")).unwrap();
        assert_eq!(RunConfig::load(&path).unwrap().sim.rewards.lift_deadband, 0.0, "eval of an older run");
        assert_eq!(
            RunConfig::load_for_resume(&path, &[]).unwrap().sim.rewards.lift_deadband,
            0.0,
            "resume of an older run"
        );
        std::fs::write(&path, fresh.to_toml().unwrap()).unwrap();
        assert_eq!(RunConfig::load(&path).unwrap().sim.rewards.lift_deadband, fresh.sim.rewards.lift_deadband);
        let bad = RunConfig::resolve("tabletop-1", &["sim.rewards.lift_deadband=0.2".into()]).unwrap_err();
        assert!(format!("{bad:#}").contains("sim.rewards.lift_deadband (0.2) must be below"), "{bad:#}");
    }

    /// docs/config.md must name every key a run config has (dotted path in backticks).
    #[test]
    fn config_reference_documents_every_key() {
        let doc = include_str!("../docs/config.md");
        let value = toml::Value::try_from(RunConfig::default()).unwrap();
        let mut missing = Vec::new();
        fn walk(prefix: &str, v: &toml::Value, doc: &str, missing: &mut Vec<String>) {
            if let toml::Value::Table(t) = v {
                for (k, v) in t {
                    let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                    match v {
                        toml::Value::Table(_) => walk(&key, v, doc, missing),
                        _ if !doc.contains(&format!("`{key}`")) => missing.push(key),
                        _ => {}
                    }
                }
            }
        }
        walk("", &value, doc, &mut missing);
        assert!(missing.is_empty(), "docs/config.md lacks: {missing:?}");
    }

    #[test]
    fn resolved_config_round_trips_through_toml() {
        let c = RunConfig::resolve("tabletop-1", &[]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        std::fs::write(&path, c.to_toml().unwrap()).unwrap();
        let back = RunConfig::load(&path).unwrap();
        assert_eq!(back.to_toml().unwrap(), c.to_toml().unwrap());
    }
}
