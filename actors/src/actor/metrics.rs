//! The actor's Prometheus metrics (glossary: docs/metrics.md).

use prometheus::{Gauge, Histogram, HistogramOpts, IntCounter, IntCounterVec, IntGauge, Opts, Registry};

use promptpick_common::protocol::EpisodeSummary;

#[derive(Clone)]
pub struct ActorMetrics {
    pub env_steps: IntCounter,
    pub episodes: IntCounterVec,
    pub lifted: IntCounter,
    pub goal: IntCounter,
    pub episode_return: Histogram,
    pub reward_terms: prometheus::GaugeVec,
    pub policy_version: IntGauge,
    pub steps_per_second: Gauge,
    pub weights_received: IntCounter,
    pub weights_latency: Histogram,
    pub sync_wait_seconds: prometheus::Counter,
    pub ack_wait_seconds: prometheus::Counter,
    pub ack_wait_timeouts: IntCounter,
    pub sim_unstable_resets: IntGauge,
    pub head_start_lifted_rate: prometheus::GaugeVec,
    pub curriculum_lifted_rate: prometheus::GaugeVec,
}

impl ActorMetrics {
    pub fn register(registry: &Registry) -> Result<Self, prometheus::Error> {
        let m = Self {
            env_steps: IntCounter::new("promptpick_env_steps_total", "Environment (policy) steps simulated.")?,
            episodes: IntCounterVec::new(
                Opts::new("promptpick_episodes_total", "Episodes finished, by how they ended."),
                &["end"],
            )?,
            lifted: IntCounter::new("promptpick_episodes_lifted_total", "Finished episodes whose target was lifted.")?,
            goal: IntCounter::new(
                "promptpick_episodes_goal_total",
                "Finished episodes whose target reached the goal.",
            )?,
            episode_return: Histogram::with_opts(
                HistogramOpts::new("promptpick_episode_return", "Undiscounted return of finished episodes.")
                    .buckets(vec![0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0, 500.0]),
            )?,
            // A gauge, not a counter: shaping terms (grab, reach_goal) can sum to negative values.
            reward_terms: prometheus::GaugeVec::new(
                Opts::new(
                    "promptpick_reward_term_sum",
                    "Sum over finished episodes of each weighted reward term (divide by episodes for the mean).",
                ),
                &["term"],
            )?,
            policy_version: IntGauge::new("promptpick_actor_policy_version", "Weights version the actor acts with.")?,
            steps_per_second: Gauge::new(
                "promptpick_actor_env_steps_per_second",
                "Env steps/s of the last chunk (collection only).",
            )?,
            weights_received: IntCounter::new(
                "promptpick_weights_received_total",
                "Weights versions received and loaded.",
            )?,
            weights_latency: Histogram::with_opts(
                HistogramOpts::new(
                    "promptpick_weight_broadcast_latency_seconds",
                    "From the learner's publish timestamp to the weights being loaded here.",
                )
                .buckets(vec![0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 5.0]),
            )?,
            sync_wait_seconds: prometheus::Counter::new(
                "promptpick_actor_sync_wait_seconds_total",
                "Time spent waiting for the next weights version in synchronous mode.",
            )?,
            ack_wait_seconds: prometheus::Counter::new(
                "promptpick_actor_ack_wait_seconds_total",
                "Asynchronous collection: time spent waiting for the learner to train on this actor's chunks (cluster.max_chunks_ahead).",
            )?,
            ack_wait_timeouts: IntCounter::new(
                "promptpick_actor_ack_wait_timeouts_total",
                "Waits for an acknowledgement given up after the timeout (the learner lost or dropped the chunks).",
            )?,
            sim_unstable_resets: IntGauge::new(
                "promptpick_sim_unstable_resets",
                "Envs reset by the simulation's NaN / explosion guard since the actor started.",
            )?,
            head_start_lifted_rate: prometheus::GaugeVec::new(
                Opts::new(
                    "promptpick_actor_head_start_lifted_rate",
                    "Adaptive head starts: running lifted rate of the episodes started after each bucket of scripted steps.",
                ),
                &["steps"],
            )?,
            curriculum_lifted_rate: prometheus::GaugeVec::new(
                Opts::new(
                    "promptpick_actor_curriculum_lifted_rate",
                    "Object curriculum: running lifted rate of this actor's episodes per target object (the draw weights follow from it).",
                ),
                &["object"],
            )?,
        };
        registry.register(Box::new(m.env_steps.clone()))?;
        registry.register(Box::new(m.episodes.clone()))?;
        registry.register(Box::new(m.lifted.clone()))?;
        registry.register(Box::new(m.goal.clone()))?;
        registry.register(Box::new(m.episode_return.clone()))?;
        registry.register(Box::new(m.reward_terms.clone()))?;
        registry.register(Box::new(m.policy_version.clone()))?;
        registry.register(Box::new(m.steps_per_second.clone()))?;
        registry.register(Box::new(m.weights_received.clone()))?;
        registry.register(Box::new(m.weights_latency.clone()))?;
        registry.register(Box::new(m.sync_wait_seconds.clone()))?;
        registry.register(Box::new(m.ack_wait_seconds.clone()))?;
        registry.register(Box::new(m.ack_wait_timeouts.clone()))?;
        registry.register(Box::new(m.sim_unstable_resets.clone()))?;
        registry.register(Box::new(m.head_start_lifted_rate.clone()))?;
        registry.register(Box::new(m.curriculum_lifted_rate.clone()))?;
        Ok(m)
    }

    /// The adaptive head starts' running lifted rate per bucket of lengths (`steps` = "1-5", …).
    pub fn record_head_start_frontier(&self, frontier: Option<&super::head_start_frontier::Frontier>) {
        let Some(frontier) = frontier else { return };
        for (b, rate) in frontier.lifted_rates().iter().enumerate() {
            let (lo, hi) = frontier.lengths(b);
            self.head_start_lifted_rate.with_label_values(&[format!("{lo}-{hi}").as_str()]).set(*rate);
        }
    }

    /// The object curriculum's running lifted rate per object.
    pub fn record_object_curriculum(&self, curriculum: Option<&super::object_curriculum::ObjectCurriculum>) {
        let Some(curriculum) = curriculum else { return };
        for (object, rate) in curriculum.lifted_rates() {
            self.curriculum_lifted_rate.with_label_values(&[object]).set(rate);
        }
    }

    pub fn record_episodes(&self, episodes: &[EpisodeSummary]) {
        for e in episodes {
            let end = serde_json::to_value(e.end_reason)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_else(|| "unknown".into());
            self.episodes.with_label_values(&[end.as_str()]).inc();
            self.lifted.inc_by(e.lifted as u64);
            self.goal.inc_by(e.goal as u64);
            self.episode_return.observe(e.episode_return as f64);
            for (term, v) in &e.reward_terms {
                self.reward_terms.with_label_values(&[term.as_str()]).add(*v as f64);
            }
        }
    }
}
