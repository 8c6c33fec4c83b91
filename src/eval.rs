//! `promptpick eval`: runs a policy's action means in fresh shards for several seeds and reports
//! the success rates (mean ± std over seeds) and a per-object table. Every env plays the same
//! number of episodes, so short (failed) episodes cannot crowd out long ones in the sample. The
//! loop is the same for every policy; [`EvalPolicy`] is what differs (the teacher reads
//! privileged state, the student its camera through the segmenter: `eval_student`).

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use promptpick_actors::objects::ObjectSet;
use promptpick_actors::sim::{Shard, SimConfig, StepOutput, TEACHER_OBS_DIM};
use promptpick_common::models::ActorCritic;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::eval_trace::EvalTrace;

#[derive(Debug, Clone)]
pub struct EvalSpec {
    pub sim: SimConfig,
    pub objects: Arc<ObjectSet>,
    /// Episodes per seed (rounded up to a multiple of `num_envs`).
    pub episodes: usize,
    pub seeds: Vec<u64>,
    pub num_envs: usize,
    /// Diagnostic: every episode begins after this many scripted control steps (a head start,
    /// `actors::sim::head_start`); 0, the task's evaluation, starts every episode at the reset.
    pub head_start_steps: u32,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectRow {
    pub name: String,
    pub episodes: u32,
    pub lifted: f64,
    pub goal: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub episodes: usize,
    pub seeds: Vec<u64>,
    /// Mean over seeds of the per-seed success rate, and its standard deviation over seeds.
    pub lifted: f64,
    pub lifted_std: f64,
    pub goal: f64,
    pub goal_std: f64,
    pub mean_return: f64,
    pub per_seed: Vec<(u64, f64, f64)>,
    pub per_object: Vec<ObjectRow>,
    /// The spec's `head_start_steps`: nonzero marks a diagnostic from scripted head starts, not
    /// the task's result.
    #[serde(default)]
    pub head_start_steps: u32,
    /// Where the simulation settings came from (a run config's path, or "built-in"); set by
    /// `promptpick eval`, which is what the figures of docs/runs and docs/results come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings_from: Option<String>,
}

/// A policy file's network: a teacher or a student.
pub enum LoadedPolicy {
    Teacher(ActorCritic),
    Student(promptpick_common::models::StudentPolicy),
}

/// The run config a policy file was trained under: `config.toml` in its folder (a run directory's
/// policy.safetensors) or one folder up (its checkpoints/).
pub fn run_config_beside(policy: &Path) -> Option<std::path::PathBuf> {
    let dir = policy.parent()?;
    std::iter::once(dir.join("config.toml")).chain(dir.parent().map(|up| up.join("config.toml"))).find(|p| p.is_file())
}

/// The run config `policy` was trained under: `explicit` if given, else the one beside the policy
/// (`run_config_beside`), else none. Returns it with the file it came from.
pub fn trained_run_config(
    policy: &Path,
    explicit: Option<&Path>,
) -> anyhow::Result<Option<(crate::run_config::RunConfig, std::path::PathBuf)>> {
    match explicit.map(Path::to_path_buf).or_else(|| run_config_beside(policy)) {
        Some(p) => Ok(Some((crate::run_config::RunConfig::load(&p)?, p))),
        None => Ok(None),
    }
}

/// Loads a teacher or student from a weights file (`policy.safetensors`, `student.safetensors`) or
/// a learner checkpoint of either stage; the error names why each reading failed.
pub fn load_policy(path: &Path) -> anyhow::Result<LoadedPolicy> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let teacher = match ActorCritic::from_safetensors_bytes(&bytes, Device::Cpu) {
        Ok(p) => return Ok(LoadedPolicy::Teacher(p)),
        Err(e) => e,
    };
    let student = match promptpick_common::models::StudentPolicy::from_safetensors_bytes(&bytes, Device::Cpu) {
        Ok(p) => return Ok(LoadedPolicy::Student(p)),
        Err(e) => e,
    };
    let teacher_ckpt = match promptpick_learner::checkpoint::decode_checkpoint(&bytes, path, Device::Cpu) {
        Ok(c) => return Ok(LoadedPolicy::Teacher(c.ppo.policy)),
        Err(e) => e,
    };
    match promptpick_learner::checkpoint::decode_student_checkpoint(&bytes, path, Device::Cpu) {
        Ok(c) => Ok(LoadedPolicy::Student(c.dagger.policy)),
        Err(student_ckpt) => anyhow::bail!(
            "{}: not a teacher weights file ({teacher}), student weights file ({student}), teacher checkpoint \
             ({teacher_ckpt}) or student checkpoint ({student_ckpt})",
            path.display()
        ),
    }
}

/// What the evaluation loop needs from a policy.
pub trait EvalPolicy {
    /// A fresh shard (a new seed) begins: forget every env's memory.
    fn begin(&mut self, shard: &Shard) -> anyhow::Result<()>;
    /// Fills `actions` ([M × 11], in [−1, 1]) for the shard's current state.
    fn act(&mut self, shard: &Shard, actions: &mut [f32]) -> anyhow::Result<()>;
    /// `done[e]` is 1 where env e's episode ended in the last step (and was reset).
    fn episodes_ended(&mut self, done: &[u8]) -> anyhow::Result<()>;
}

/// Copies a policy's `[M, 11]` output, clamped to the action range, into `actions`.
pub fn write_actions(output: &Tensor, actions: &mut [f32]) -> anyhow::Result<()> {
    let n = actions.len();
    output.f_clamp(-1.0, 1.0)?.f_contiguous()?.f_view([-1])?.f_copy_data(actions, n)?;
    Ok(())
}

/// The teacher: action means from the privileged observation.
pub struct TeacherEval<'a> {
    pub policy: &'a ActorCritic,
    state: Option<promptpick_common::models::RecurrentState>,
    obs: Vec<f32>,
}

impl<'a> TeacherEval<'a> {
    pub fn new(policy: &'a ActorCritic) -> Self {
        Self { policy, state: None, obs: Vec::new() }
    }
}

impl EvalPolicy for TeacherEval<'_> {
    fn begin(&mut self, shard: &Shard) -> anyhow::Result<()> {
        let m = shard.num_envs() as i64;
        self.state = self
            .policy
            .is_recurrent()
            .then(|| promptpick_common::models::RecurrentState::zeros(&self.policy.config, m, Device::Cpu));
        Ok(())
    }

    fn act(&mut self, shard: &Shard, actions: &mut [f32]) -> anyhow::Result<()> {
        let m = shard.num_envs();
        self.obs.resize(m * TEACHER_OBS_DIM, 0.0);
        shard.teacher_obs(&mut self.obs);
        let t = Tensor::from_slice(&self.obs).view([m as i64, TEACHER_OBS_DIM as i64]);
        let (mean, next) = self.policy.act_deterministic(&t, self.state.as_ref())?;
        self.state = next;
        write_actions(&mean, actions)
    }

    fn episodes_ended(&mut self, done: &[u8]) -> anyhow::Result<()> {
        if let Some(s) = self.state.as_mut() {
            s.reset_where(&Tensor::from_slice(done))?;
        }
        Ok(())
    }
}

pub fn evaluate(policy: &mut dyn EvalPolicy, spec: &EvalSpec) -> anyhow::Result<EvalReport> {
    evaluate_traced(policy, spec, None)
}

/// [`evaluate`], writing the first seed's episodes step by step into `trace` when given.
pub fn evaluate_traced(
    policy: &mut dyn EvalPolicy,
    spec: &EvalSpec,
    mut trace: Option<EvalTrace>,
) -> anyhow::Result<EvalReport> {
    anyhow::ensure!(!spec.seeds.is_empty(), "at least one seed");
    anyhow::ensure!(spec.num_envs > 0 && spec.episodes > 0, "episodes and envs must be positive");
    let _no_grad = tch::no_grad_guard();
    let per_env = spec.episodes.div_ceil(spec.num_envs);
    let mut per_seed = Vec::new();
    let mut objects: BTreeMap<String, (u32, u32, u32)> = BTreeMap::new();
    let mut returns = Vec::new();
    for &seed in &spec.seeds {
        let mut shard = Shard::new(&spec.sim, spec.objects.clone(), spec.num_envs, seed)?;
        let m = spec.num_envs;
        if spec.head_start_steps > 0 {
            for e in 0..m {
                shard.head_start(e, spec.head_start_steps);
            }
        }
        let mut actions = vec![0.0f32; m * 11];
        let mut out = StepOutput::default();
        let mut done_per_env = vec![0usize; m];
        policy.begin(&shard)?;
        let (mut lifted, mut goal, mut count) = (0usize, 0usize, 0usize);
        while done_per_env.iter().any(|&d| d < per_env) {
            policy.act(&shard, &mut actions)?;
            if let Some(t) = trace.as_mut() {
                let counting: Vec<bool> = done_per_env.iter().map(|&d| d < per_env).collect();
                t.before_step(seed, &shard, &actions, &counting);
            }
            shard.step(&actions, &mut out);
            if let Some(t) = trace.as_mut() {
                t.after_step(&out.finished)?;
            }
            let mut done = vec![0u8; m];
            for e in &out.finished {
                done[e.env] = 1;
                if spec.head_start_steps > 0 {
                    shard.head_start(e.env, spec.head_start_steps);
                }
                if done_per_env[e.env] >= per_env {
                    continue;
                }
                done_per_env[e.env] += 1;
                count += 1;
                lifted += e.lifted as usize;
                goal += e.goal as usize;
                returns.push(f64::from(e.total_reward));
                let row = objects.entry(e.object.clone()).or_default();
                row.0 += 1;
                row.1 += e.lifted as u32;
                row.2 += e.goal as u32;
            }
            policy.episodes_ended(&done)?;
        }
        per_seed.push((seed, lifted as f64 / count as f64, goal as f64 / count as f64));
        if let Some(t) = trace.take() {
            t.finish()?;
        }
    }
    let stats = |f: &dyn Fn(&(u64, f64, f64)) -> f64| {
        let v: Vec<f64> = per_seed.iter().map(f).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
        (mean, var.sqrt())
    };
    let (lifted, lifted_std) = stats(&|s| s.1);
    let (goal, goal_std) = stats(&|s| s.2);
    Ok(EvalReport {
        episodes: per_env * spec.num_envs * spec.seeds.len(),
        seeds: spec.seeds.clone(),
        lifted,
        lifted_std,
        goal,
        goal_std,
        mean_return: returns.iter().sum::<f64>() / returns.len().max(1) as f64,
        per_seed,
        head_start_steps: spec.head_start_steps,
        settings_from: None,
        per_object: objects
            .into_iter()
            .map(|(name, (n, l, g))| ObjectRow {
                name,
                episodes: n,
                lifted: f64::from(l) / f64::from(n),
                goal: f64::from(g) / f64::from(n),
            })
            .collect(),
    })
}
