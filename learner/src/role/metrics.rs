//! The learner's Prometheus metrics (glossary: docs/metrics.md).

use prometheus::{Gauge, GaugeVec, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge, Opts, Registry};

use std::collections::BTreeMap;

use super::episode_stats::WindowMeans;
use crate::algorithms::UpdateStats;
use crate::logging::ObjectCounts;

#[derive(Clone)]
pub struct LearnerMetrics {
    pub iteration: IntGauge,
    pub version: IntGauge,
    pub env_steps: IntCounter,
    pub steps_per_second: Gauge,
    pub ppo: GaugeVec,
    pub episode: GaugeVec,
    pub reward_terms: GaugeVec,
    pub object_lifted_rate: GaugeVec,
    pub object_episodes: IntCounterVec,
    pub policy_lag: Histogram,
    pub chunks: IntCounterVec,
    pub live_actors: IntGauge,
    pub actors_dropped: IntCounter,
    pub update_seconds: Histogram,
    pub publish_seconds: Histogram,
}

impl LearnerMetrics {
    pub fn register(registry: &Registry) -> Result<Self, prometheus::Error> {
        let seconds = |name: &str, help: &str| {
            Histogram::with_opts(
                HistogramOpts::new(name, help)
                    .buckets(vec![0.001, 0.005, 0.01, 0.05, 0.1, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0]),
            )
        };
        let m = Self {
            iteration: IntGauge::new("promptpick_learner_iteration", "PPO updates done (including resumed ones).")?,
            version: IntGauge::new("promptpick_learner_policy_version", "Newest weights version published.")?,
            env_steps: IntCounter::new(
                "promptpick_learner_env_steps_total",
                "Env steps consumed by updates in this process.",
            )?,
            steps_per_second: Gauge::new(
                "promptpick_learner_env_steps_per_second",
                "End-to-end env steps/s over the last iteration (collection + transfer + update).",
            )?,
            ppo: GaugeVec::new(
                Opts::new(
                    "promptpick_ppo",
                    "Last update's PPO statistics: policy_loss, value_loss, entropy, kl, learning_rate, clip_fraction, grad_norm, demo_loss, demo_weight.",
                ),
                &["stat"],
            )?,
            episode: GaugeVec::new(
                Opts::new(
                    "promptpick_episode",
                    "Means over the recent-episode window: return, length, lifted_rate, goal_rate (episodes from the reset), head_start_lifted_rate, head_start_share.",
                ),
                &["stat"],
            )?,
            reward_terms: GaugeVec::new(
                Opts::new(
                    "promptpick_episode_reward_term",
                    "Mean per-episode weighted sum of each reward term over the recent window.",
                ),
                &["term"],
            )?,
            object_lifted_rate: GaugeVec::new(
                Opts::new(
                    "promptpick_object_lifted_rate",
                    "Lifted rate of each target object over the last block with episodes of it (episodes from the reset between two checkpoints; objects.csv).",
                ),
                &["object"],
            )?,
            object_episodes: IntCounterVec::new(
                Opts::new(
                    "promptpick_object_episodes_total",
                    "Episodes from the reset per target object, counted when their block ends (this process).",
                ),
                &["object"],
            )?,
            policy_lag: Histogram::with_opts(
                HistogramOpts::new(
                    "promptpick_policy_lag",
                    "Learner version minus the version that collected each accepted chunk.",
                )
                .buckets(vec![0.0, 1.0, 2.0, 3.0, 4.0, 8.0]),
            )?,
            chunks: IntCounterVec::new(
                Opts::new(
                    "promptpick_rollout_chunks_total",
                    "Rollout chunks by fate: accepted, held_over, too_stale, surplus, from_the_future, malformed.",
                ),
                &["fate"],
            )?,
            live_actors: IntGauge::new("promptpick_live_actors", "Actors the learner currently waits for.")?,
            actors_dropped: IntCounter::new(
                "promptpick_actors_dropped_total",
                "Actors given up on after the barrier timeout.",
            )?,
            update_seconds: seconds("promptpick_update_seconds", "Wall time of one PPO update (assembly + epochs).")?,
            publish_seconds: seconds(
                "promptpick_weights_publish_seconds",
                "Wall time to encode and publish one weights version.",
            )?,
        };
        registry.register(Box::new(m.iteration.clone()))?;
        registry.register(Box::new(m.version.clone()))?;
        registry.register(Box::new(m.env_steps.clone()))?;
        registry.register(Box::new(m.steps_per_second.clone()))?;
        registry.register(Box::new(m.ppo.clone()))?;
        registry.register(Box::new(m.episode.clone()))?;
        registry.register(Box::new(m.reward_terms.clone()))?;
        registry.register(Box::new(m.object_lifted_rate.clone()))?;
        registry.register(Box::new(m.object_episodes.clone()))?;
        registry.register(Box::new(m.policy_lag.clone()))?;
        registry.register(Box::new(m.chunks.clone()))?;
        registry.register(Box::new(m.live_actors.clone()))?;
        registry.register(Box::new(m.actors_dropped.clone()))?;
        registry.register(Box::new(m.update_seconds.clone()))?;
        registry.register(Box::new(m.publish_seconds.clone()))?;
        Ok(m)
    }

    pub fn record_update(&self, s: &UpdateStats) {
        for (k, v) in s.named() {
            self.ppo.with_label_values(&[k]).set(v);
        }
    }

    pub fn record_episodes(&self, m: &WindowMeans) {
        for (k, v) in [
            ("return", m.mean_return),
            ("length", m.mean_length),
            ("lifted_rate", m.lifted_rate),
            ("goal_rate", m.goal_rate),
            ("head_start_lifted_rate", m.head_start_lifted_rate),
            ("head_start_share", m.head_start_share),
        ] {
            self.episode.with_label_values(&[k]).set(v);
        }
        for (term, v) in &m.terms {
            self.reward_terms.with_label_values(&[term.as_str()]).set(*v);
        }
    }

    pub fn record_object_block(&self, block: &BTreeMap<String, ObjectCounts>) {
        for (object, c) in block {
            self.object_lifted_rate.with_label_values(&[object.as_str()]).set(c.lifted_rate());
            self.object_episodes.with_label_values(&[object.as_str()]).inc_by(c.episodes);
        }
    }
}
