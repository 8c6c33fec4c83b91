//! Which training object a reset env gets as its target (`[object_curriculum]`): each object of
//! the split keeps a running lifted rate p of this actor's episodes that targeted it, and a reset
//! draws the target with weight p·(1 − p) + `floor` (`frontier`, the default) or (1 − p) + `floor`
//! (`failures`). Off by default; evaluation always draws uniformly.
//!
//! Why: the evaluation is the mean lifted rate over the objects, but uniform sampling spends a
//! third of the episodes on objects the policy already lifts every time (docs/runs/README.md,
//! `t1-arm15-s21`: 15 of 48 objects at ≥ 0.95 while cans and boxes it could learn sit at
//! 0.1–0.3). `failures` moves those episodes to the objects lifted least — behind uniform draws in
//! its one run (`t1-curr-s23`, one seed): early on it takes episodes from the few objects being
//! learned and gives them to ones not yet liftable. `frontier` draws most where the policy succeeds about half the
//! time, as the adaptive head starts do (`head_start_frontier`). The floor keeps every object in
//! the mix, so a mastered one is not forgotten and one not yet lifted is still tried; every p starts
//! at 0, so the draw starts uniform.

use serde::{Deserialize, Serialize};

use crate::sim::EpisodeSummary;

/// How an object's running lifted rate p becomes its draw weight (before the floor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CurriculumWeighting {
    /// p·(1 − p): most where the policy succeeds about half the time.
    #[default]
    Frontier,
    /// 1 − p: most where the policy fails most.
    Failures,
}

impl CurriculumWeighting {
    fn weight(self, p: f64) -> f64 {
        match self {
            Self::Frontier => p * (1.0 - p),
            Self::Failures => 1.0 - p,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectCurriculumConfig {
    /// Draw targets by lifted rate instead of uniformly (teacher stage only).
    pub enabled: bool,
    pub weighting: CurriculumWeighting,
    /// Weight every object keeps on top of the weighting's.
    pub floor: f64,
    /// Step of an object's running lifted rate per finished episode that targeted it (1/step ≈
    /// the episodes it remembers).
    pub rate_step: f64,
    /// First learner iteration whose rollouts draw by the weighting; before it targets are drawn
    /// uniformly while the rates are already kept, so the switch starts from current rates.
    /// Why: from the first iteration `failures` takes episodes from the few objects being learned
    /// (`t1-curr-s23`); switched on once a grasp exists it moves episodes to the objects that
    /// grasp does not reach yet (`t1-seed3-curr-s36`, docs/runs/README.md).
    pub start_iteration: u64,
}

impl Default for ObjectCurriculumConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            weighting: CurriculumWeighting::Frontier,
            floor: 0.1,
            rate_step: 0.05,
            start_iteration: 0,
        }
    }
}

impl ObjectCurriculumConfig {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.floor.is_finite() && self.floor > 0.0) {
            return Err(format!("floor must be a positive number, got {}", self.floor));
        }
        if !(self.rate_step > 0.0 && self.rate_step <= 1.0) {
            return Err(format!("rate_step must lie in (0, 1], got {}", self.rate_step));
        }
        Ok(())
    }
}

/// One actor's running lifted rate per object of its shard's pool, in pool order.
pub struct ObjectCurriculum {
    config: ObjectCurriculumConfig,
    names: Vec<String>,
    lifted_rate: Vec<f64>,
}

impl ObjectCurriculum {
    /// `pool_names`: the shard's sampling pool (`Shard::pool_names`), whose order the weights follow.
    pub fn new(config: ObjectCurriculumConfig, pool_names: Vec<String>) -> Self {
        let lifted_rate = vec![0.0; pool_names.len()];
        Self { config, names: pool_names, lifted_rate }
    }

    /// A finished episode moves its target's rate towards 1 (lifted) or 0. A name outside the
    /// pool (an object filter, a scene with several objects whose target was not the drawn one)
    /// is not counted.
    pub fn episode_ended(&mut self, episode: &EpisodeSummary) {
        if let Some(k) = self.names.iter().position(|n| *n == episode.object) {
            let target = if episode.lifted { 1.0 } else { 0.0 };
            self.lifted_rate[k] += self.config.rate_step * (target - self.lifted_rate[k]);
        }
    }

    /// Draw weight per pool object for rollouts of `policy_version` (the learner iteration that
    /// trains on them): the weighting's plus the floor, all positive; `None` (the shard's uniform
    /// draw) before `start_iteration`.
    /// Why `None` and not equal weights: a weighted draw consumes the shard's random numbers
    /// differently from the uniform one, so equal weights made a run diverge from the same seed's
    /// uniform run at its first reset; with `None` the two are identical up to the switch, and a
    /// difference after it is the curriculum's.
    pub fn weights(&self, policy_version: u64) -> Option<Vec<f64>> {
        if policy_version < self.config.start_iteration {
            return None;
        }
        Some(self.lifted_rate.iter().map(|p| self.config.weighting.weight(*p) + self.config.floor).collect())
    }

    /// (object name, running lifted rate), in pool order.
    pub fn lifted_rates(&self) -> impl Iterator<Item = (&str, f64)> {
        self.names.iter().map(String::as_str).zip(self.lifted_rate.iter().copied())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{EpisodeEnd, RewardTerms};

    fn episode(object: &str, lifted: bool) -> EpisodeSummary {
        EpisodeSummary {
            env: 0,
            object: object.into(),
            steps: 10,
            total_reward: 0.0,
            terms: RewardTerms::default(),
            lifted,
            goal: false,
            end: EpisodeEnd::TimeOut,
            head_start_steps: 0,
        }
    }

    fn curriculum(weighting: CurriculumWeighting) -> ObjectCurriculum {
        let config =
            ObjectCurriculumConfig { enabled: true, weighting, floor: 0.25, rate_step: 0.5, start_iteration: 0 };
        ObjectCurriculum::new(config, vec!["box".into(), "can".into(), "ball".into()])
    }

    /// Box never lifted (p = 0), can at p = 0.25, ball at p = 0.75.
    fn after_some_episodes(weighting: CurriculumWeighting) -> ObjectCurriculum {
        let mut c = curriculum(weighting);
        c.episode_ended(&episode("ball", true));
        c.episode_ended(&episode("ball", true));
        c.episode_ended(&episode("can", true));
        c.episode_ended(&episode("can", false));
        let rates: Vec<f64> = c.lifted_rates().map(|(_, p)| p).collect();
        assert_eq!(rates, vec![0.0, 0.25, 0.75]);
        c
    }

    #[test]
    fn untried_objects_are_drawn_uniformly() {
        assert_eq!(curriculum(CurriculumWeighting::Failures).weights(0), Some(vec![1.25, 1.25, 1.25]));
        assert_eq!(curriculum(CurriculumWeighting::Frontier).weights(0), Some(vec![0.25, 0.25, 0.25]));
    }

    #[test]
    fn failures_weighting_favours_the_objects_lifted_least() {
        let w = after_some_episodes(CurriculumWeighting::Failures).weights(0);
        assert_eq!(w, Some(vec![1.25, 1.0, 0.5]));
    }

    #[test]
    fn frontier_weighting_favours_objects_lifted_half_the_time_and_keeps_the_floor() {
        let w = after_some_episodes(CurriculumWeighting::Frontier).weights(0);
        // p(1 − p) is 0 for the box, 0.1875 for both the can (p = ¼) and the ball (p = ¾).
        assert_eq!(w, Some(vec![0.25, 0.4375, 0.4375]));
    }

    #[test]
    fn draws_stay_uniform_before_the_start_iteration_while_rates_are_kept() {
        let mut c = after_some_episodes(CurriculumWeighting::Failures);
        c.config.start_iteration = 100;
        assert_eq!(c.weights(99), None);
        assert_eq!(c.weights(100), Some(vec![1.25, 1.0, 0.5]));
    }

    #[test]
    fn the_weighting_is_named_in_snake_case_in_config_files() {
        let c: ObjectCurriculumConfig = toml::from_str("enabled = true\nweighting = \"failures\"").unwrap();
        assert_eq!(c.weighting, CurriculumWeighting::Failures);
        assert_eq!(c.floor, ObjectCurriculumConfig::default().floor);
        assert!(toml::from_str::<ObjectCurriculumConfig>("weighting = \"hardest\"").is_err());
    }

    #[test]
    fn episodes_of_objects_outside_the_pool_are_ignored() {
        let mut c = curriculum(CurriculumWeighting::Frontier);
        c.episode_ended(&episode("mug", true));
        assert!(c.lifted_rates().all(|(_, p)| p == 0.0));
    }

    #[test]
    fn invalid_settings_name_the_field() {
        let bad_floor = ObjectCurriculumConfig { floor: 0.0, ..ObjectCurriculumConfig::default() };
        assert!(bad_floor.validate().unwrap_err().contains("floor"));
        let bad_step = ObjectCurriculumConfig { rate_step: 1.5, ..ObjectCurriculumConfig::default() };
        assert!(bad_step.validate().unwrap_err().contains("rate_step"));
        let nan_floor = ObjectCurriculumConfig { floor: f64::NAN, ..ObjectCurriculumConfig::default() };
        assert!(nan_floor.validate().is_err());
        assert!(ObjectCurriculumConfig::default().validate().is_ok());
    }
}
