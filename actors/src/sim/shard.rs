//! A shard: M environments stepped together with auto-reset, each with its own deterministic RNG
//! stream derived from the shard seed, and the NaN / explosion guard that resets a broken env
//! before its state can reach an observation.

use std::sync::Arc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::config::SimConfig;
use super::env::{Env, SpawnPlan};
use super::privileged::{self, PrivilegedState};
use super::rewards::RewardTerms;
use super::world::ObjectShapes;
use super::{ACTION_DIM, STUDENT_PROPRIO_DIM, SimError, TEACHER_OBS_DIM, obs};
use crate::geometry::SceneGeometry;
use crate::objects::ObjectSet;

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum EpisodeEnd {
    /// `T_max` reached (reported as `truncated`: the learner bootstraps).
    TimeOut,
    /// Contact force on an arm link above the limit, or an arm link pushed into the scenery.
    ArmContact,
    /// Contact force on the table / bin above the limit, or the palm pushed into them.
    TableContact,
    /// Non-finite or exploding state; the env was reset (reported as `truncated`).
    Unstable,
}

/// One finished episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    pub env: usize,
    pub object: String,
    pub steps: u32,
    pub total_reward: f32,
    pub terms: RewardTerms,
    pub lifted: bool,
    pub goal: bool,
    pub end: EpisodeEnd,
    /// Scripted control steps before the policy took over (0: a normal start; see `head_start`).
    pub head_start_steps: u32,
}

/// Per-env results of one `Shard::step`.
#[derive(Clone, Debug, Default)]
pub struct StepOutput {
    pub rewards: Vec<f32>,
    pub terminated: Vec<bool>,
    pub truncated: Vec<bool>,
    pub finished: Vec<EpisodeSummary>,
}

pub struct Shard {
    config: SimConfig,
    shapes: Arc<Vec<ObjectShapes>>,
    pool: Vec<usize>,
    first: Option<usize>,
    /// Draw weights over `pool` for each reset's target (`set_target_weights`); `None`: uniform.
    target_weights: Option<Vec<f64>>,
    envs: Vec<Env>,
    nan_resets: u64,
}

impl Shard {
    pub fn new(config: &SimConfig, objects: Arc<ObjectSet>, num_envs: usize, seed: u64) -> Result<Self, SimError> {
        let shapes: Vec<ObjectShapes> = objects.all().iter().map(ObjectShapes::from_spec).collect::<Result<_, _>>()?;
        Self::with_shapes(config, Arc::new(shapes), objects.all().iter().map(|o| o.split).collect(), num_envs, seed)
    }

    /// Build from prepared shapes (shared between shards of one process).
    pub fn with_shapes(
        config: &SimConfig,
        shapes: Arc<Vec<ObjectShapes>>,
        splits: Vec<crate::objects::Split>,
        num_envs: usize,
        seed: u64,
    ) -> Result<Self, SimError> {
        if num_envs == 0 {
            return Err(SimError::Config("num_envs must be at least 1".into()));
        }
        config.validate().map_err(SimError::Config)?;
        let pool: Vec<usize> = (0..shapes.len()).filter(|&i| splits.get(i) == Some(&config.split)).collect();
        if pool.is_empty() {
            return Err(SimError::Config(format!("no objects in split {:?}", config.split)));
        }
        let first = match &config.object_filter {
            Some(name) => {
                Some(shapes.iter().position(|s| &s.name == name).ok_or_else(|| SimError::UnknownObject(name.clone()))?)
            }
            None => None,
        };
        let mut envs = Vec::with_capacity(num_envs);
        for i in 0..num_envs {
            let rng = ChaCha8Rng::seed_from_u64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let plan = SpawnPlan { shapes: &shapes, pool: &pool, first, weights: None };
            envs.push(Env::new(config, &plan, rng));
        }
        Ok(Self { config: config.clone(), shapes, pool, first, target_weights: None, envs, nan_resets: 0 })
    }

    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Teacher observations, `[num_envs × 205]` row-major.
    pub fn teacher_obs(&self, out: &mut [f32]) {
        for (env, row) in self.envs.iter().zip(out.chunks_exact_mut(TEACHER_OBS_DIM)) {
            obs::fill_teacher(env, row);
        }
    }

    /// Student proprioception, `[num_envs × 43]` row-major.
    pub fn student_proprio(&self, out: &mut [f32]) {
        for (env, row) in self.envs.iter().zip(out.chunks_exact_mut(STUDENT_PROPRIO_DIM)) {
            obs::fill_proprio(env, row);
        }
    }

    /// Step every env with its row of `actions` (`[num_envs × 11]`); finished envs are reset and
    /// their new episode's observations are what the next `teacher_obs` returns.
    pub fn step(&mut self, actions: &[f32], out: &mut StepOutput) {
        let n = self.envs.len();
        out.rewards.resize(n, 0.0);
        out.terminated.resize(n, false);
        out.truncated.resize(n, false);
        out.finished.clear();
        for i in 0..n {
            let a = actions.get(i * ACTION_DIM..(i + 1) * ACTION_DIM).unwrap_or(&[]);
            let r = self.envs[i].step(&self.config, a);
            out.rewards[i] = r.reward;
            out.terminated[i] = matches!(r.end, Some(super::EpisodeEnd::ArmContact | super::EpisodeEnd::TableContact));
            out.truncated[i] = matches!(r.end, Some(super::EpisodeEnd::TimeOut | super::EpisodeEnd::Unstable));
            if let Some(end) = r.end {
                let env = &self.envs[i];
                let ep = &env.episode;
                if end == EpisodeEnd::Unstable {
                    self.nan_resets += 1;
                }
                out.finished.push(EpisodeSummary {
                    env: i,
                    object: self.shapes[env.objects[env.target].kind].name.clone(),
                    steps: ep.steps,
                    total_reward: ep.terms.total(),
                    terms: ep.terms,
                    lifted: ep.lifted,
                    goal: ep.goal_reached,
                    end,
                    head_start_steps: ep.head_start_steps,
                });
                self.reset_env(i);
            }
        }
    }

    /// Start a new episode in env `i`.
    pub fn reset_env(&mut self, i: usize) {
        let plan = SpawnPlan {
            shapes: &self.shapes,
            pool: &self.pool,
            first: self.first,
            weights: self.target_weights.as_deref(),
        };
        self.envs[i].reset(&self.config, &plan);
    }

    /// Names of the objects a reset draws from (the config's split), in the order of
    /// `set_target_weights`.
    pub fn pool_names(&self) -> Vec<String> {
        self.pool.iter().map(|&k| self.shapes[k].name.clone()).collect()
    }

    /// From now on each reset draws its target from the pool with these weights (one per
    /// `pool_names` entry) instead of uniformly; `None` returns to uniform. An object filter
    /// (`sim.object_filter`) still wins. Weights must be finite, non-negative and not all zero.
    pub fn set_target_weights(&mut self, weights: Option<Vec<f64>>) -> Result<(), SimError> {
        if let Some(w) = &weights {
            if w.len() != self.pool.len() {
                return Err(SimError::Config(format!(
                    "{} target weights for a pool of {} objects",
                    w.len(),
                    self.pool.len()
                )));
            }
            if w.iter().any(|x| !x.is_finite() || *x < 0.0) || w.iter().sum::<f64>() <= 0.0 {
                return Err(SimError::Config(format!(
                    "target weights must be finite, non-negative and not all zero: {w:?}"
                )));
            }
        }
        self.target_weights = weights;
        Ok(())
    }

    /// Give env `i`, just reset, a scripted head start of at most `max_steps` control steps
    /// (training only, see `head_start`); returns the steps taken. An env the script ended is
    /// reset again and starts normally (0).
    pub fn head_start(&mut self, i: usize, max_steps: u32) -> u32 {
        match super::head_start::drive(&mut self.envs[i], &self.config, max_steps) {
            super::head_start::HeadStart::HandedOver { steps } => steps,
            super::head_start::HeadStart::Ended => {
                self.reset_env(i);
                0
            }
        }
    }

    /// Fill the camera's view of env `env`.
    pub fn scene_geometry(&self, env: usize, out: &mut SceneGeometry) {
        super::scene_geometry::fill(&self.envs[env], &self.shapes, out);
    }

    /// Index (spawn order) of env `env`'s target object.
    pub fn target_object(&self, env: usize) -> usize {
        self.envs[env].target
    }

    /// Names of env `env`'s spawned objects, in spawn order.
    pub fn object_names(&self, env: usize) -> Vec<&str> {
        self.envs[env].objects.iter().map(|o| self.shapes[o.kind].name.as_str()).collect()
    }

    pub fn privileged(&self, env: usize) -> PrivilegedState {
        privileged::privileged(&self.envs[env])
    }

    /// Episodes reset because their state went non-finite or exploded.
    pub fn nan_resets(&self) -> u64 {
        self.nan_resets
    }

    /// Mutable access for tests and hand-built situations.
    pub fn env_mut(&mut self, i: usize) -> &mut Env {
        &mut self.envs[i]
    }

    pub fn env(&self, i: usize) -> &Env {
        &self.envs[i]
    }
}
