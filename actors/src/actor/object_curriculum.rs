//! Which training object a reset env gets as its target (`[object_curriculum]`): each object of
//! the split keeps a running lifted rate p of this actor's episodes that targeted it, and a reset
//! draws the target with weight (1 − p) + `floor`. Off by default; evaluation always draws
//! uniformly.
//!
//! Why: the evaluation is the mean lifted rate over the objects, but uniform sampling spends a
//! third of the episodes on objects the policy already lifts every time (docs/runs/README.md,
//! `t1-arm15-s21`: 15 of 48 objects at ≥ 0.95 while cans and boxes it could learn sit at
//! 0.1–0.3). The floor keeps every mastered object in the mix so it is not forgotten; an object
//! never seen yet has p = 0, so the draw starts uniform.

use serde::{Deserialize, Serialize};

use crate::sim::EpisodeSummary;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectCurriculumConfig {
    /// Draw targets by lifted rate instead of uniformly (teacher stage only).
    pub enabled: bool,
    /// Weight every object keeps on top of 1 − p: a mastered object is drawn `floor / (1 +
    /// floor)` as often as one never lifted.
    pub floor: f64,
    /// Step of an object's running lifted rate per finished episode that targeted it (1/step ≈
    /// the episodes it remembers).
    pub rate_step: f64,
}

impl Default for ObjectCurriculumConfig {
    fn default() -> Self {
        Self { enabled: false, floor: 0.25, rate_step: 0.05 }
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

    /// Draw weight per pool object: (1 − p) + floor, all positive.
    pub fn weights(&self) -> Vec<f64> {
        self.lifted_rate.iter().map(|p| (1.0 - p) + self.config.floor).collect()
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

    fn curriculum() -> ObjectCurriculum {
        let config = ObjectCurriculumConfig { enabled: true, floor: 0.25, rate_step: 0.5 };
        ObjectCurriculum::new(config, vec!["box".into(), "can".into(), "ball".into()])
    }

    #[test]
    fn untried_objects_are_drawn_uniformly() {
        let w = curriculum().weights();
        assert_eq!(w, vec![1.25, 1.25, 1.25]);
    }

    #[test]
    fn lifted_objects_lose_weight_and_failed_ones_keep_it() {
        let mut c = curriculum();
        c.episode_ended(&episode("ball", true));
        c.episode_ended(&episode("ball", true));
        c.episode_ended(&episode("can", true));
        c.episode_ended(&episode("can", false));
        let rates: Vec<f64> = c.lifted_rates().map(|(_, p)| p).collect();
        assert_eq!(rates, vec![0.0, 0.25, 0.75]);
        let w = c.weights();
        assert_eq!(w, vec![1.25, 1.0, 0.5]);
        assert!(w.iter().all(|x| *x >= 0.25), "the floor keeps every object: {w:?}");
    }

    #[test]
    fn episodes_of_objects_outside_the_pool_are_ignored() {
        let mut c = curriculum();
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
