//! The actor role's event loop: join the run, fetch the current weights, then collect chunks and
//! publish them, loading each new weights version as it arrives. Simulation and inference run on a
//! blocking thread; this task only moves bytes and waits.

use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use promptpick_common::keys::{self, NodeId, RunId};
use promptpick_common::metrics::{WireMetrics, serve_metrics};
use promptpick_common::protocol::{
    ActorJoined, CodecLimits, ControlCommand, Heartbeat, Role, RunControl, WeightsPublished,
};
use promptpick_common::session::{self, open_session, publish_blocking};
use tokio::sync::watch;

use super::chunk_credit::ChunkCredit;
use super::collect::{ChunkBuffers, ChunkHeader, collect_chunk};
use super::config::ActorConfig;
use super::head_start::HeadStartSampler;
use super::metrics::ActorMetrics;
use super::object_curriculum::ObjectCurriculum;
use super::policy::ActingPolicy;
use crate::objects;
use crate::sim::{ACTION_DIM, Shard, TEACHER_OBS_DIM};

/// Runs one actor until `shutdown` turns true, the learner sends `Stop`, or an error occurs.
pub async fn run(config: ActorConfig, mut shutdown: watch::Receiver<bool>) -> anyhow::Result<()> {
    tch::set_num_threads(config.torch_threads.max(1));
    config.head_start.validate().map_err(|e| anyhow::anyhow!("head_start: {e}"))?;
    let run_id = RunId::new(config.run_id.clone())?;
    let actor_id = NodeId::new(config.actor_id.clone())?;
    let objects = objects::load_or_builtin(config.objects_file.as_deref())?;
    let shard = Shard::new(&config.sim, Arc::new(objects), config.num_envs, config.seed)
        .context("building the simulation shard")?;

    let registry = prometheus::Registry::new();
    let wire = WireMetrics::register(&registry, CodecLimits::default())?;
    let metrics = ActorMetrics::register(&registry)?;
    if let Some(addr) = config.metrics_addr {
        let (bound, _task) = serve_metrics(addr, registry.clone()).await?;
        tracing::info!(%bound, "actor metrics on http://{bound}/metrics");
    }

    let session = open_session(&config.transport).await?;
    let _alive = session::declare_token(&session, &keys::actor_alive(&run_id, &actor_id)).await?;

    // Newest weights seen, from the broadcast or the late-joiner query; the loop reads it between chunks.
    let (weights_tx, mut weights_rx) = watch::channel::<Option<Arc<WeightsPublished>>>(None);
    let weights_tx = Arc::new(weights_tx);
    let _weights_sub = {
        let (tx, wire) = (weights_tx.clone(), wire.clone());
        session
            .declare_subscriber(keys::weights(&run_id))
            .callback(move |sample| match wire.decode::<WeightsPublished>(&sample.payload().to_bytes()) {
                Ok(w) => offer_weights(&tx, w),
                Err(e) => tracing::warn!(error = %e, "refused a weights message"),
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to weights: {e}"))?
    };
    let (stop_tx, mut stop_rx) = watch::channel(false);
    let _control_sub = {
        let wire = wire.clone();
        session
            .declare_subscriber(keys::control(&run_id))
            .callback(move |sample| match wire.decode::<RunControl>(&sample.payload().to_bytes()) {
                Ok(c) if c.command == ControlCommand::Stop => {
                    tracing::info!(reason = %c.reason, "stop requested by the learner");
                    let _ = stop_tx.send(true);
                }
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "refused a control message"),
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to control: {e}"))?
    };

    let joined = ActorJoined {
        run_id: config.run_id.clone(),
        actor_id: config.actor_id.clone(),
        pid: std::process::id(),
        hostname: hostname(),
        num_envs: config.num_envs as u32,
        obs_dim: TEACHER_OBS_DIM as u32,
        action_dim: ACTION_DIM as u32,
        policy_version: 0,
    };
    publish_blocking(&session, &keys::actor_joined(&run_id, &actor_id), wire.encode(&joined)?).await?;
    tracing::info!(envs = config.num_envs, "actor joined; waiting for weights");

    let first = tokio::select! {
        w = fetch_initial_weights(&session, &run_id, &wire, &weights_tx, &mut weights_rx) => w?,
        _ = shutdown.wait_for(|s| *s) => return Ok(()),
        _ = stop_rx.wait_for(|s| *s) => return Ok(()),
    };
    let mut policy = ActingPolicy::from_weights(&first.safetensors, first.version, config.num_envs)?;
    note_weights_loaded(&metrics, &first);
    tracing::info!(version = first.version, "acting with the learner's weights");

    let heartbeat = spawn_heartbeats(&config, session.clone(), &run_id, &actor_id, wire.clone(), metrics.clone())?;
    let curriculum =
        config.object_curriculum.enabled.then(|| ObjectCurriculum::new(config.object_curriculum, shard.pool_names()));
    let head_start = HeadStartSampler::new(config.head_start, config.seed);
    let mut state = Some((shard, ChunkBuffers::new(config.rollout_steps, config.num_envs, head_start, curriculum)));
    let rollout_key = keys::rollouts(&run_id, &actor_id);
    let mut chunk_seq = 0u64;
    let mut credit = ChunkCredit::new(config.max_chunks_ahead);
    let result: anyhow::Result<()> = async {
        loop {
            if *shutdown.borrow() || *stop_rx.borrow() {
                return Ok(());
            }
            let newest = weights_rx.borrow_and_update().clone();
            if let Some(w) = &newest {
                credit.acknowledge(w.consumed_chunks.get(&config.actor_id).copied());
            }
            if let Some(w) = newest.filter(|w| w.version != policy.version) {
                if w.version < policy.version {
                    tracing::warn!(
                        from = policy.version,
                        to = w.version,
                        "weights version went back: the learner resumed from a checkpoint"
                    );
                    credit.forget_before(chunk_seq);
                }
                policy.update(&w.safetensors, w.version, config.num_envs)?;
                note_weights_loaded(&metrics, &w);
            }
            let (mut shard, mut buf) = state.take().context("shard state lost")?;
            let header_seed = (config.seed as i64).wrapping_mul(7919).wrapping_add(chunk_seq as i64);
            let (run, actor, steps) = (config.run_id.clone(), config.actor_id.clone(), config.rollout_steps);
            let threads = config.torch_threads.max(1);
            let (shard_back, buf_back, policy_back, chunk) = tokio::task::spawn_blocking(move || {
                // Per thread: libtorch's matrix products run on MKL/OpenMP, whose thread count is
                // per calling thread; a blocking-pool thread would otherwise use every core and
                // take the learner's one in asynchronous collection.
                tch::set_num_threads(threads);
                let header = ChunkHeader { run_id: &run, actor_id: &actor, chunk_seq, sample_seed: header_seed };
                let chunk = collect_chunk(&mut shard, &mut policy, &mut buf, steps, &header);
                (shard, buf, policy, chunk)
            })
            .await
            .context("collector thread panicked")?;
            policy = policy_back;
            let chunk = chunk?;
            metrics.sim_unstable_resets.set(shard_back.nan_resets() as i64);
            metrics.record_head_start_frontier(buf_back.head_start_frontier());
            metrics.record_object_curriculum(buf_back.object_curriculum());
            state = Some((shard_back, buf_back));
            let env_steps = (chunk.num_steps * chunk.num_envs) as u64;
            metrics.env_steps.inc_by(env_steps);
            metrics.steps_per_second.set(env_steps as f64 / f64::from(chunk.collect_seconds.max(1e-6)));
            metrics.record_episodes(&chunk.episodes);
            let version = chunk.policy_version;
            publish_blocking(&session, &rollout_key, wire.encode(&chunk)?).await?;
            chunk_seq += 1;
            if config.sync {
                let waited = Instant::now();
                tokio::select! {
                    // "Different", not "newer": a learner resumed from a checkpoint counts again from there.
                    r = weights_rx.wait_for(|w| w.as_ref().is_some_and(|w| w.version != version)) => {
                        r.context("weights channel closed")?;
                    }
                    _ = shutdown.wait_for(|s| *s) => return Ok(()),
                    _ = stop_rx.wait_for(|s| *s) => return Ok(()),
                }
                metrics.sync_wait_seconds.inc_by(waited.elapsed().as_secs_f64());
            } else if credit.must_wait(chunk_seq) {
                let waited = Instant::now();
                let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(config.ack_wait_seconds.max(0.0));
                while credit.must_wait(chunk_seq) {
                    tokio::select! {
                        r = weights_rx.changed() => {
                            r.context("weights channel closed")?;
                            let newest = weights_rx.borrow().clone();
                            credit.acknowledge(newest.as_ref().and_then(|w| w.consumed_chunks.get(&config.actor_id).copied()));
                            if newest.is_some_and(|w| w.version < policy.version) {
                                break; // a restarted learner: the loop's top forgets what it lost
                            }
                        }
                        _ = tokio::time::sleep_until(deadline) => {
                            metrics.ack_wait_timeouts.inc();
                            tracing::warn!(
                                unacknowledged = credit.unacknowledged(chunk_seq),
                                "no acknowledgement from the learner in time; collecting anyway"
                            );
                            break;
                        }
                        _ = shutdown.wait_for(|s| *s) => return Ok(()),
                        _ = stop_rx.wait_for(|s| *s) => return Ok(()),
                    }
                }
                metrics.ack_wait_seconds.inc_by(waited.elapsed().as_secs_f64());
            }
        }
    }
    .await;
    heartbeat.abort();
    result
}

/// Offers a weights version other than the one already offered. One learner publishes versions in
/// order; a lower number means a learner restarted from a checkpoint, whose weights win.
fn offer_weights(tx: &watch::Sender<Option<Arc<WeightsPublished>>>, w: WeightsPublished) {
    tx.send_if_modified(|cur| {
        if cur.as_ref().is_none_or(|c| w.version != c.version) {
            *cur = Some(Arc::new(w));
            true
        } else {
            false
        }
    });
}

/// A late joiner asks the learner's queryable for the current version; it also listens to the
/// broadcast, and whichever answers first wins. Retries while the learner is absent.
async fn fetch_initial_weights(
    session: &zenoh::Session,
    run_id: &RunId,
    wire: &WireMetrics,
    tx: &watch::Sender<Option<Arc<WeightsPublished>>>,
    rx: &mut watch::Receiver<Option<Arc<WeightsPublished>>>,
) -> anyhow::Result<Arc<WeightsPublished>> {
    let key = keys::weights_latest(run_id);
    loop {
        if let Some(w) = rx.borrow_and_update().clone() {
            return Ok(w);
        }
        match session::query_first(session, &key, None, Duration::from_secs(2)).await {
            Ok(bytes) => match wire.decode::<WeightsPublished>(&bytes) {
                Ok(w) => offer_weights(tx, w),
                Err(e) => tracing::warn!(error = %e, "refused the latest-weights reply"),
            },
            Err(e) => tracing::debug!(error = %e, "no weights yet"),
        }
        if rx.borrow().is_none() {
            let _ = tokio::time::timeout(Duration::from_millis(500), rx.changed()).await;
        }
    }
}

fn note_weights_loaded(metrics: &ActorMetrics, w: &WeightsPublished) {
    metrics.weights_received.inc();
    metrics.policy_version.set(w.version as i64);
    let now_ns = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0);
    if now_ns >= w.published_unix_ns && w.published_unix_ns > 0 {
        metrics.weights_latency.observe((now_ns - w.published_unix_ns) as f64 / 1e9);
    }
}

fn spawn_heartbeats(
    config: &ActorConfig,
    session: zenoh::Session,
    run_id: &RunId,
    actor_id: &NodeId,
    wire: WireMetrics,
    metrics: ActorMetrics,
) -> anyhow::Result<tokio::task::JoinHandle<()>> {
    let key = keys::heartbeat(run_id, Role::Actor, actor_id);
    let period = Duration::from_secs_f64(config.heartbeat_seconds.max(0.1));
    let (run, id, envs) = (config.run_id.clone(), config.actor_id.clone(), config.num_envs as u32);
    let started = Instant::now();
    Ok(tokio::spawn(async move {
        let mut seq = 0;
        loop {
            tokio::time::sleep(period).await;
            let hb = Heartbeat {
                run_id: run.clone(),
                role: Role::Actor,
                id: id.clone(),
                pid: std::process::id(),
                seq,
                uptime_seconds: started.elapsed().as_secs_f64(),
                policy_version: metrics.policy_version.get() as u64,
                num_envs: envs,
                rate_per_second: metrics.steps_per_second.get(),
            };
            seq += 1;
            if let Ok(bytes) = wire.encode(&hb) {
                let _ = session::publish_droppable(&session, &key, bytes).await;
            }
        }
    }))
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map(|s| s.trim().to_string()).unwrap_or_default()
}
