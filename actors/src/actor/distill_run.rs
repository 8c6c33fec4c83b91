//! The actor of the student stage: it steps its shard with the newest student weights, the frozen
//! teacher (from a file) labelling every step, and the segmentation service marking the target in
//! every frame; it publishes [`DistillChunk`]s and never waits for a version (DAgger aggregates).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use anyhow::Context;
use promptpick_common::keys::{self, NodeId, RunId};
use promptpick_common::models::{ActorCritic, RecurrentState, StudentPolicy};
use promptpick_common::protocol::{ControlCommand, LearnerProgress, RunControl, WeightsPublished, decode, encode};
use promptpick_common::segmenter_client::{ClientConfig, SegmenterClient};
use promptpick_common::session::{self, TransportConfig, open_session, publish_blocking};
use serde::{Deserialize, Serialize};
use tch::Device;
use tokio::sync::watch;

use super::distill_collect::{ActingStudent, DistillHeader, collect_distill_chunk};
use super::policy::ActingPolicy;
use crate::camera::CameraConfig;
use crate::objects;
use crate::sim::{Shard, SimConfig};
use crate::student_view::StudentViews;

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistillActorConfig {
    pub run_id: String,
    pub actor_id: String,
    pub sim: SimConfig,
    pub camera: CameraConfig,
    pub objects_file: Option<PathBuf>,
    pub num_envs: usize,
    pub rollout_steps: usize,
    pub seed: u64,
    /// The frozen teacher's policy file (a `policy.safetensors` or checkpoint weights).
    pub teacher: PathBuf,
    /// β (probability of executing the teacher's action) falls linearly from `beta_start` to
    /// `beta_end` over the first `beta_warmup_updates` student versions (the learner's schedule).
    pub beta_start: f64,
    pub beta_end: f64,
    pub beta_warmup_updates: u64,
    /// Send the renderer's instance ids with each frame (the `synthetic` segmenter needs them).
    pub send_ground_truth: bool,
    /// Chunks published with one student version before the actor waits for the next (0: never
    /// waits). Bounds how much data each update brings, so collection does not take the cores the
    /// update needs and each sample is trained on more often before the bounded dataset drops it.
    pub chunks_per_version: u32,
    /// The longest wait for a new version (s); then it collects on with the one it has, so a slow
    /// or restarting learner, or a missing actor's share, never stalls the run.
    pub version_wait_s: f64,
    pub segmenter: ClientConfig,
    pub transport: TransportConfig,
    pub torch_threads: i32,
}

/// β for a student that has had `updates` updates.
pub fn beta_for(config: &DistillActorConfig, updates: u64) -> f32 {
    let (start, end, warmup) = (config.beta_start, config.beta_end, config.beta_warmup_updates);
    promptpick_common::models::student::beta_schedule(start, end, warmup, updates) as f32
}

/// The learner's current weights by query (`None` if it does not answer within 2 s or the reply
/// does not decode; the actor then goes on with what it has).
async fn fetch_latest(session: &zenoh::Session, run_id: &RunId) -> Option<Arc<WeightsPublished>> {
    match session::query_first(session, &keys::weights_latest(run_id), None, Duration::from_secs(2)).await {
        Ok(bytes) => match decode::<WeightsPublished>(&bytes) {
            Ok(w) => Some(Arc::new(w)),
            Err(e) => {
                tracing::warn!(error = %e, "refused the latest-weights reply");
                None
            }
        },
        Err(e) => {
            tracing::debug!(error = %e, "no latest-weights reply");
            None
        }
    }
}

fn load_student(w: &WeightsPublished, num_envs: usize) -> anyhow::Result<ActingStudent> {
    let net = StudentPolicy::from_safetensors_bytes(&w.safetensors, Device::Cpu).context("student weights")?;
    Ok(ActingStudent::new(net, w.version, num_envs))
}

/// Runs until `shutdown`, a `Stop` from the learner, or an error.
pub async fn run(config: DistillActorConfig, shutdown: watch::Receiver<bool>) -> anyhow::Result<()> {
    tch::set_num_threads(config.torch_threads.max(1));
    let run_id = RunId::new(config.run_id.clone())?;
    let actor_id = NodeId::new(config.actor_id.clone())?;
    let objects = objects::load_or_builtin(config.objects_file.as_deref())?;
    let shard =
        Shard::new(&config.sim, Arc::new(objects), config.num_envs, config.seed).context("building the shard")?;
    let views = StudentViews::new(&config.camera, config.num_envs, &config.actor_id, config.send_ground_truth)?;
    let net = ActorCritic::load_file(&config.teacher, Device::Cpu)
        .with_context(|| format!("loading the teacher {}", config.teacher.display()))?;
    let state = net.is_recurrent().then(|| RecurrentState::zeros(&net.config, config.num_envs as i64, Device::Cpu));
    let teacher = ActingPolicy { net, version: 0, state };

    let session = open_session(&config.transport).await?;
    let _alive = session::declare_token(&session, &keys::actor_alive(&run_id, &actor_id)).await?;
    let (weights_tx, mut weights_rx) = watch::channel::<Option<Arc<WeightsPublished>>>(None);
    let _weights_sub = session
        .declare_subscriber(keys::weights(&run_id))
        .callback(move |sample| match decode::<WeightsPublished>(&sample.payload().to_bytes()) {
            Ok(w) => {
                let _ = weights_tx.send(Some(Arc::new(w)));
            }
            Err(e) => tracing::warn!(error = %e, "refused a weights message"),
        })
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to weights: {e}"))?;
    // The learner announces each version in its (small) status message; an actor that hears of a
    // newer version than it holds (a 7 MB weights broadcast it missed, e.g. while reconnecting)
    // fetches it by query instead of acting with, and taking β from, an old student. (The growing lag
    // once seen in distill.csv was the learner's own backlog, fixed in distill_role.)
    let announced = Arc::new(AtomicU64::new(0));
    let _status_sub = {
        let announced = announced.clone();
        session
            .declare_subscriber(keys::learner_status(&run_id))
            .callback(move |sample| {
                if let Ok(p) = decode::<LearnerProgress>(&sample.payload().to_bytes()) {
                    announced.fetch_max(p.version, Ordering::Relaxed);
                }
            })
            .await
            .map_err(|e| anyhow::anyhow!("subscribing to the learner's status: {e}"))?
    };
    let (stop_tx, stop_rx) = watch::channel(false);
    let _control_sub = session
        .declare_subscriber(keys::control(&run_id))
        .callback(move |sample| {
            if let Ok(c) = decode::<RunControl>(&sample.payload().to_bytes())
                && c.command == ControlCommand::Stop
            {
                let _ = stop_tx.send(true);
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to control: {e}"))?;
    let client = Arc::new(SegmenterClient::new(session.clone(), &run_id, config.segmenter.clone()));
    client.wait_present(Duration::from_secs(30)).await.context("the segmentation service")?;

    // The first student: whatever the broadcast or the latest-weights query delivers first.
    let first = loop {
        if *shutdown.borrow() || *stop_rx.borrow() {
            return Ok(());
        }
        if let Some(w) = weights_rx.borrow_and_update().clone() {
            break w;
        }
        if let Ok(bytes) =
            session::query_first(&session, &keys::weights_latest(&run_id), None, Duration::from_secs(2)).await
            && let Ok(w) = decode::<WeightsPublished>(&bytes)
        {
            break Arc::new(w);
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    let mut student = load_student(&first, config.num_envs)?;
    let mut updates = first.iteration;
    let mut state = Some((shard, views, teacher));
    let key = keys::distill(&run_id, &actor_id);
    let handle = tokio::runtime::Handle::current();
    let mut chunks_with_version = 0u32;
    'chunks: for chunk_seq in 0u64.. {
        if *shutdown.borrow() || *stop_rx.borrow() {
            break;
        }
        if config.chunks_per_version > 0 && chunks_with_version >= config.chunks_per_version {
            let deadline = tokio::time::Instant::now() + Duration::from_secs_f64(config.version_wait_s.max(0.0));
            let newer = |rx: &watch::Receiver<_>| {
                rx.has_changed().unwrap_or(false) || announced.load(Ordering::Relaxed) > student.version
            };
            while !newer(&weights_rx) && tokio::time::Instant::now() < deadline {
                if *shutdown.borrow() || *stop_rx.borrow() {
                    break 'chunks;
                }
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            chunks_with_version = 0;
        }
        let mut newest = weights_rx.borrow_and_update().clone().filter(|w| w.version != student.version);
        if newest.is_none() && announced.load(Ordering::Relaxed) > student.version {
            newest = fetch_latest(&session, &run_id).await.filter(|w| w.version != student.version);
            if let Some(w) = &newest {
                tracing::info!(
                    from = student.version,
                    to = w.version,
                    "missed a weights broadcast; fetched the latest"
                );
            }
        }
        if let Some(w) = newest {
            // Same architecture: keep each env's memory, only the weights change.
            student.net.load_safetensors_bytes(&w.safetensors).context("student weights")?;
            student.version = w.version;
            updates = w.iteration;
            chunks_with_version = 0;
        }
        let (mut shard, mut views, mut teacher) = state.take().context("actor state lost")?;
        let beta = beta_for(&config, updates);
        let (run, actor, steps, seed) =
            (config.run_id.clone(), config.actor_id.clone(), config.rollout_steps, config.seed);
        let (client, handle) = (client.clone(), handle.clone());
        let threads = config.torch_threads.max(1);
        let (back, student_back, chunk) = tokio::task::spawn_blocking(move || {
            tch::set_num_threads(threads); // per thread, as in the teacher actor's collector
            let mut segment = |q| Ok(handle.block_on(client.segment(q))?);
            let header =
                DistillHeader { run_id: &run, actor_id: &actor, chunk_seq, beta, seed: seed ^ (chunk_seq << 20) };
            let chunk =
                collect_distill_chunk(&mut shard, &mut views, &mut teacher, &mut student, &mut segment, steps, &header);
            ((shard, views, teacher), student, chunk)
        })
        .await
        .context("collector thread panicked")?;
        state = Some(back);
        student = student_back;
        publish_blocking(&session, &key, encode(&chunk?)?).await?;
        chunks_with_version += 1;
    }
    let _ = session.close().await;
    Ok(())
}
