//! The learner role's event loop: publish weights v, gather the chunks of version v from the live
//! actors (the barrier), update with PPO, publish v+1; checkpoint every K iterations; answer
//! late joiners' weight queries; stop when the budget is spent.

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use promptpick_common::keys::{self, RunId};
use promptpick_common::metrics::{WireMetrics, serve_metrics};
use promptpick_common::models::ActorCritic;
use promptpick_common::protocol::{
    CodecLimits, ControlCommand, LearnerProgress, RolloutChunk, RunControl, Stage, WeightsPublished,
};
use promptpick_common::session::{self, Membership, open_session, publish_blocking};
use tch::Device;
use tokio::sync::watch;

use super::assemble::assemble;
use super::barrier::Barrier;
use super::config::LearnerConfig;
use super::episode_stats::EpisodeWindow;
use super::intake::Intake;
use super::metrics::LearnerMetrics;
use super::outputs::RunOutputs;
use crate::algorithms::{Algorithm, Ppo};
use crate::checkpoint::{latest_valid, save_checkpoint};
use crate::latest_weights::LatestWeights;
use crate::logging::ObjectTally;

/// Runs the learner until its budget is spent or `shutdown` turns true.
pub async fn run(config: LearnerConfig, mut shutdown: watch::Receiver<bool>) -> anyhow::Result<()> {
    tch::set_num_threads(config.torch_threads.max(1));
    let device = Device::cuda_if_available();
    let run_id = RunId::new(config.run_id.clone())?;
    let ckpt_dir = config.run_dir.join("checkpoints");
    let mut ppo_config = config.ppo.clone();
    if config.model.kind == promptpick_common::models::NetKind::Lstm {
        // Chunks carry the recurrent state at their first step only: one sequence per chunk.
        ppo_config.seq_len = config.rollout_steps as u32;
    }
    let (mut ppo, mut iteration) = match config.resume.then(|| latest_valid(&ckpt_dir, device)).transpose()?.flatten() {
        Some(found) => {
            for (path, why) in &found.skipped {
                tracing::warn!(path = %path.display(), error = %why, "refused a checkpoint; using an older one");
            }
            tracing::info!(path = %found.path.display(), iteration = found.checkpoint.iteration, "resumed");
            let mut ppo = found.checkpoint.ppo;
            // The run's config.toml governs a resumed run (how a run is extended or re-tuned); the
            // checkpoint keeps the state the schedule moved (the adaptive learning rate).
            if ppo.config != ppo_config {
                tracing::info!(
                    checkpoint = ?ppo.config,
                    now = ?ppo_config,
                    "the [ppo] settings differ from the checkpoint's: the run config's apply from here on"
                );
                ppo.reconfigure(ppo_config.clone())?;
            }
            (ppo, found.checkpoint.iteration)
        }
        None => {
            let mut policy = ActorCritic::new(&config.model, device, config.seed as i64)?;
            if let Some(path) = &config.init_policy {
                policy.init_from_file(path).context("init_policy")?;
                tracing::info!(path = %path.display(), "network starts from the weights of another run (init_policy)");
            }
            (Ppo::new(policy, ppo_config.clone())?, 0)
        }
    };
    if ppo_config.demos.enabled() {
        attach_demos(&mut ppo, &ppo_config, config.seed, iteration, device)?;
    }
    let (mut env_steps, wall_offset) =
        if config.resume { RunOutputs::resume_offsets(&config.run_dir, iteration)? } else { (0, 0.0) };
    let mut outputs = RunOutputs::open(&config.run_dir)?;

    let registry = prometheus::Registry::new();
    let wire = WireMetrics::register(&registry, CodecLimits::default())?;
    let metrics = LearnerMetrics::register(&registry)?;
    if let Some(addr) = config.metrics_addr {
        let (bound, _task) = serve_metrics(addr, registry.clone()).await?;
        tracing::info!(%bound, "learner metrics on http://{bound}/metrics");
    }

    let session = open_session(&config.transport).await?;
    let _alive = session::declare_token(&session, &keys::learner_alive(&run_id)).await?;
    let members = session::watch_membership(&session, &keys::actors_alive_all(&run_id)).await?;
    let rollouts = session
        .declare_subscriber(keys::rollouts_all(&run_id))
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to rollouts: {e}"))?;
    let latest = LatestWeights::serve(&session, &run_id).await?;

    let mut version = iteration + 1;
    let publish =
        |ppo: &Ppo, version: u64, iteration: u64, consumed: &BTreeMap<String, u64>| -> anyhow::Result<Vec<u8>> {
            let msg = WeightsPublished {
                run_id: config.run_id.clone(),
                version,
                iteration,
                net: serde_json::to_string(&ppo.policy.config)?,
                safetensors: ppo.policy.to_safetensors_bytes()?,
                published_unix_ns: unix_ns(),
                consumed_chunks: consumed.clone(),
            };
            Ok(wire.encode(&msg)?)
        };
    let bytes = publish(&ppo, version, iteration, &BTreeMap::new())?;
    latest.set(bytes.clone())?;
    publish_blocking(&session, &keys::weights(&run_id), bytes).await?;
    metrics.version.set(version as i64);
    tracing::info!(version, iteration, "published initial weights");

    let timeout = Duration::from_secs_f64(config.actor_timeout_seconds);
    let mut intake =
        Intake::new(Barrier::new(version, config.max_policy_lag, timeout, BTreeSet::new(), Instant::now()));
    let mut window = EpisodeWindow::new(200);
    let mut objects = ObjectTally::default();
    let started = Instant::now();
    let mut iter_started = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(200));
    let start_iteration = iteration;
    loop {
        let budget_spent = iteration >= config.max_iterations
            || (config.max_env_steps > 0 && env_steps >= config.max_env_steps)
            || (config.max_wall_seconds > 0.0 && started.elapsed().as_secs_f64() >= config.max_wall_seconds);
        if budget_spent || *shutdown.borrow() {
            break;
        }
        tokio::select! {
            sample = rollouts.recv_async() => {
                let Ok(sample) = sample else { anyhow::bail!("rollout subscription closed") };
                let chunk = match wire.decode::<RolloutChunk>(&sample.payload().to_bytes()) {
                    Ok(c) => c,
                    Err(e) => {
                        metrics.chunks.with_label_values(&["malformed"]).inc();
                        tracing::warn!(error = %e, key = %sample.key_expr(), "refused a rollout chunk");
                        continue;
                    }
                };
                // Episodes count whatever the chunk's fate: they happened.
                window.arrive(&chunk.actor_id, chunk.chunk_seq, &chunk.episodes);
                objects.extend(&chunk.episodes);
                intake.receive(chunk, Instant::now(), &metrics);
            }
            m = members.next() => match m {
                Some(Membership::Joined(k)) => if let Some(a) = keys::actor_of(&run_id, &k) {
                    tracing::info!(actor = a.as_str(), "actor joined");
                    intake.barrier.joined(a.as_str());
                },
                Some(Membership::Left(k)) => if let Some(a) = keys::actor_of(&run_id, &k) {
                    tracing::warn!(actor = a.as_str(), "actor left");
                    intake.barrier.left(a.as_str());
                },
                None => anyhow::bail!("membership subscription closed"),
            },
            _ = tick.tick() => {}
            _ = shutdown.changed() => {}
        }
        metrics.live_actors.set(intake.barrier.live().len() as i64);
        let now = Instant::now();
        let enough = intake.accepted_count() >= config.min_actors.max(1) || iteration > start_iteration;
        if !(enough && intake.barrier.ready(now)) {
            continue;
        }
        for a in intake.barrier.take_dropped() {
            metrics.actors_dropped.inc();
            tracing::warn!(actor = %a, "actor silent past the timeout; continuing without it");
        }
        let update_started = Instant::now();
        let batch = intake.batch();
        let stats = tokio::task::block_in_place(|| -> anyhow::Result<_> {
            // The thread count of MKL/OpenMP is per calling thread, and this may be any runtime worker.
            tch::set_num_threads(config.torch_threads.max(1));
            let (mut storage, last_values) = assemble(batch, &ppo.policy, version, device)?;
            storage.compute_returns(&last_values, ppo.config.gamma, ppo.config.lambda)?;
            let stats = ppo.update(&storage).context("PPO update")?;
            Ok((stats, storage.num_samples() as u64))
        })?;
        let (stats, samples) = stats;
        let update_seconds = update_started.elapsed().as_secs_f64();
        iteration += 1;
        version += 1;
        env_steps += samples;
        metrics.env_steps.inc_by(samples);
        metrics.iteration.set(iteration as i64);
        metrics.record_update(&stats);
        metrics.update_seconds.observe(update_seconds);
        let publish_started = Instant::now();
        let bytes = publish(&ppo, version, iteration, intake.consumed())?;
        latest.set(bytes.clone())?;
        publish_blocking(&session, &keys::weights(&run_id), bytes).await?;
        metrics.publish_seconds.observe(publish_started.elapsed().as_secs_f64());
        metrics.version.set(version as i64);

        let iter_seconds = iter_started.elapsed().as_secs_f64();
        iter_started = Instant::now();
        let sps = samples as f64 / iter_seconds.max(1e-9);
        metrics.steps_per_second.set(sps);
        window.settle();
        let means = window.means();
        metrics.record_episodes(&means);
        let term = |k: &str| means.terms.get(k).copied().unwrap_or(f64::NAN);
        let nan_if_empty = |v: f64| if means.episodes == 0 { f64::NAN } else { v };
        let end = |k: &str| nan_if_empty(means.ends.get(k).copied().unwrap_or(0.0));
        let wall = wall_offset + started.elapsed().as_secs_f64();
        let mean_lag = intake.mean_lag();
        outputs.append(&[
            iteration as f64,
            version as f64,
            env_steps as f64,
            wall,
            sps,
            window.total as f64,
            nan_if_empty(means.mean_return),
            nan_if_empty(means.mean_length),
            nan_if_empty(means.lifted_rate),
            nan_if_empty(means.goal_rate),
            term("alive"),
            term("grab"),
            term("lift"),
            term("reach_goal"),
            term("goal_bonus"),
            stats.policy_loss,
            stats.value_loss,
            stats.entropy,
            stats.kl,
            stats.learning_rate,
            stats.clip_fraction,
            stats.grad_norm,
            update_seconds,
            intake.barrier.live().len() as f64,
            mean_lag,
            intake.dropped() as f64,
            end("time_out"),
            end("arm_contact"),
            end("support_contact"),
            end("simulation_fault"),
            stats.demo_loss,
            stats.demo_weight,
            means.head_start_share,
            means.head_start_lifted_rate,
        ])?;
        let progress = LearnerProgress {
            run_id: config.run_id.clone(),
            stage: Stage::Teacher,
            iteration,
            version,
            env_steps,
            steps_per_second: sps,
            wall_seconds: wall,
            episodes: window.total,
            mean_return: means.mean_return,
            mean_length: means.mean_length,
            lifted_rate: means.lifted_rate,
            goal_rate: means.goal_rate,
            reward_terms: means.terms.clone(),
            losses: loss_table(&stats),
            live_actors: intake.barrier.live().len() as u32,
            mean_policy_lag: mean_lag,
            dropped_chunks: intake.dropped(),
        };
        let _ = session::publish_droppable(&session, &keys::learner_status(&run_id), wire.encode(&progress)?).await;
        tracing::info!(
            iteration,
            env_steps,
            sps = format!("{sps:.0}"),
            ret = format!("{:.2}", means.mean_return),
            lifted = format!("{:.3}", means.lifted_rate),
            goal = format!("{:.3}", means.goal_rate),
            kl = format!("{:.4}", stats.kl),
            "update"
        );
        if config.checkpoint_every > 0 && iteration.is_multiple_of(config.checkpoint_every) {
            end_object_block(&mut outputs, &metrics, &mut objects, iteration, env_steps, wall)?;
            checkpoint(&config, &ckpt_dir, iteration, &ppo, &outputs)?;
        }
        intake.advance(version, Instant::now(), &metrics);
    }
    let already_saved = config.checkpoint_every > 0 && iteration.is_multiple_of(config.checkpoint_every);
    if iteration > start_iteration && !already_saved {
        let wall = wall_offset + started.elapsed().as_secs_f64();
        end_object_block(&mut outputs, &metrics, &mut objects, iteration, env_steps, wall)?;
        checkpoint(&config, &ckpt_dir, iteration, &ppo, &outputs)?;
    }
    let stop =
        RunControl { run_id: config.run_id.clone(), command: ControlCommand::Stop, reason: "budget spent".into() };
    publish_blocking(&session, &keys::control(&run_id), wire.encode(&stop)?).await?;
    tracing::info!(iteration, env_steps, "learner finished");
    // Closed before the process exits (see the train supervisor: Zenoh's shared-memory teardown).
    drop((rollouts, latest));
    let _ = session.close().await;
    Ok(())
}

/// Writes the per-object rates of the episodes since the last checkpoint (objects.csv and
/// /metrics) just before the checkpoint of `iteration`, so a resume from it rolls objects.csv back
/// to the same point as metrics.csv.
fn end_object_block(
    outputs: &mut RunOutputs,
    metrics: &LearnerMetrics,
    objects: &mut ObjectTally,
    iteration: u64,
    env_steps: u64,
    wall_seconds: f64,
) -> anyhow::Result<()> {
    let block = objects.take();
    metrics.record_object_block(&block);
    outputs.append_object_block(iteration, env_steps, wall_seconds, &block)
}

fn checkpoint(
    config: &LearnerConfig,
    dir: &std::path::Path,
    iteration: u64,
    ppo: &Ppo,
    outputs: &RunOutputs,
) -> anyhow::Result<()> {
    let path = save_checkpoint(dir, iteration, ppo, &serde_json::to_string(config)?)?;
    // The plain policy weights beside it, for `promptpick eval` and deployment.
    let weights = config.run_dir.join("policy.safetensors");
    crate::checkpoint::write_atomic(&weights, &ppo.policy.to_safetensors_bytes()?)?;
    tracing::info!(path = %path.display(), "checkpoint written");
    crate::checkpoint::discovery::prune_teacher(dir, config.keep_checkpoints.max(2))?;
    if let Err(e) = outputs.write_plots() {
        tracing::warn!(error = %e, "could not write plots");
    }
    Ok(())
}

/// Loads the demonstrations of demo-augmented PPO; on a fresh run (iteration 0) first seeds the
/// observation normaliser with them and pre-trains the actor on them, so the very first rollout
/// already acts like the demonstrations.
fn attach_demos(
    ppo: &mut Ppo,
    ppo_config: &crate::algorithms::PpoConfig,
    seed: u64,
    iteration: u64,
    device: Device,
) -> anyhow::Result<()> {
    let mut term = crate::algorithms::DemoTerm::load(&ppo_config.demos, &ppo.policy, seed, iteration, device)?;
    tracing::info!(pairs = term.len(), weight = term.weight(), "demo-augmented PPO: demonstrations loaded");
    if iteration == 0 && ppo_config.demos.pretrain_steps > 0 {
        if ppo.policy.config.normalize_obs {
            ppo.policy.obs_norm.update(term.observations())?;
        }
        let loss = term.pretrain(&ppo.policy, ppo_config.max_grad_norm)?;
        tracing::info!(steps = ppo_config.demos.pretrain_steps, loss, "behaviour-cloning pre-training done");
    }
    ppo.demo = Some(term);
    Ok(())
}

fn loss_table(stats: &crate::algorithms::UpdateStats) -> std::collections::BTreeMap<String, f64> {
    // docs/protocol.md names the KL `approx_kl` on the wire; everything else keeps its name.
    stats.named().into_iter().map(|(k, v)| (if k == "kl" { "approx_kl" } else { k }.to_string(), v)).collect()
}

fn unix_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}
