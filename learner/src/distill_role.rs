//! The learner of the student stage (DAgger across the cluster): it receives every actor's
//! [`DistillChunk`]s, cuts each env's steps into whole episodes for the aggregated dataset, runs a
//! DAgger update whenever enough new steps arrived, and publishes each new student version the
//! same way the teacher's weights travel (Block congestion control, a `weights/latest` queryable
//! for late joiners). DAgger is off-policy by construction (the dataset aggregates every version's
//! data), so actors never wait for a version: lag is measured, not bounded.
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use promptpick_common::keys::{self, RunId};
use promptpick_common::models::{StudentConfig, StudentPolicy};
use promptpick_common::protocol::{
    CodecLimits, ControlCommand, DistillChunk, LearnerProgress, RunControl, Stage, WeightsPublished, decode_with,
    encode,
};
use promptpick_common::session::{self, TransportConfig, open_session, publish_blocking};
use serde::{Deserialize, Serialize};
use tokio::sync::watch;

use crate::checkpoint::{latest_valid_student, save_student_checkpoint};
use crate::distill::{Dagger, DaggerConfig, DaggerStats, DistillError, EpisodeBuilder, EpisodeDataset, snapshot};
use crate::latest_weights::LatestWeights;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistillLearnerConfig {
    pub run_id: String,
    pub transport: TransportConfig,
    pub student: StudentConfig,
    pub dagger: DaggerConfig,
    /// New steps (over all actors) ingested between two updates.
    pub steps_per_update: usize,
    /// Updates in total; then the actors are told to stop.
    pub max_updates: u64,
    /// Where the student weights (`student.safetensors`), `distill.csv` (a row per update, written
    /// as it happens) and `checkpoints/student_*.safetensors` go.
    pub run_dir: Option<PathBuf>,
    /// Checkpoint every this many updates (0: only at the end), keeping the `keep_checkpoints`
    /// newest.
    pub checkpoint_every: u64,
    pub keep_checkpoints: usize,
    /// Continue from the newest valid checkpoint in `run_dir/checkpoints` (a fresh start if none).
    pub resume: bool,
    pub seed: i64,
    pub torch_threads: usize,
}

/// What one update reports (also a row of `distill.csv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DistillRecord {
    pub version: u64,
    pub stats: DaggerStats,
    pub steps_received: u64,
    pub episodes_received: u64,
    /// Lifted / goal rate of the episodes that ended since the previous update.
    pub lifted_rate: f64,
    pub goal_rate: f64,
    /// Mean (learner version − acting version) of the chunks since the previous update.
    pub mean_policy_lag: f64,
    /// Wall seconds since the previous update, and the update's own share of them.
    pub seconds: f64,
    pub update_seconds: f64,
    /// Summed over the chunks since the previous update (all actors): collecting, of which
    /// rendering + clouds and waiting for masks.
    pub collect_seconds: f64,
    pub render_seconds: f64,
    pub segmenter_seconds: f64,
}

fn unix_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// Splits a chunk into per-env steps and hands every completed episode to `ingest`.
pub fn absorb_chunk(
    chunk: &DistillChunk,
    builders: &mut BTreeMap<(String, u32), EpisodeBuilder>,
    student: &StudentConfig,
    mut ingest: impl FnMut(crate::distill::Episode) -> Result<(), DistillError>,
) -> anyhow::Result<()> {
    let (t, m) = (chunk.num_steps as usize, chunk.num_envs as usize);
    let p = chunk.proprio.shape()[2] as usize;
    let n = chunk.cloud.shape()[2] as usize;
    let a = chunk.teacher_mean.shape()[2] as usize;
    anyhow::ensure!(
        n as i64 == student.num_points,
        "chunk clouds have {n} points, the student takes {}",
        student.num_points
    );
    let proprio = chunk.proprio.to_f32()?;
    let cloud: Vec<f32> = chunk.cloud.to_f16()?.into_iter().map(half::f16::to_f32).collect();
    let teacher = chunk.teacher_mean.to_f32()?;
    let acted = chunk.student_action.to_f32()?;
    let done = chunk.done.as_u8()?;
    for e in 0..m {
        let builder =
            builders.entry((chunk.actor_id.clone(), e as u32)).or_insert_with(|| EpisodeBuilder::new(p, n, a));
        for s in 0..t {
            let i = s * m + e;
            let ended = done[i] != 0;
            builder.push(
                &proprio[i * p..(i + 1) * p],
                &cloud[i * n * 4..(i + 1) * n * 4],
                &teacher[i * a..(i + 1) * a],
                &acted[i * a..(i + 1) * a],
                ended,
            )?;
            if ended {
                ingest(builder.finish()?)?;
            }
        }
    }
    Ok(())
}

/// Runs the student-stage learner until `max_updates` or `shutdown`; returns one record per update.
pub async fn run(config: DistillLearnerConfig, shutdown: watch::Receiver<bool>) -> anyhow::Result<Vec<DistillRecord>> {
    tch::set_num_threads(config.torch_threads.max(1) as i32);
    let run_id = RunId::new(config.run_id.clone())?;
    let device = tch::Device::cuda_if_available();
    let config_json = serde_json::to_string(&config)?;
    let ckpt_dir = config.run_dir.as_ref().map(|d| d.join("checkpoints"));
    let resumed = match (&ckpt_dir, config.resume) {
        (Some(dir), true) => latest_valid_student(dir, device)?,
        _ => None,
    };
    let (mut dagger, mut version) = match resumed {
        Some((path, mut found)) => {
            tracing::info!(path = %path.display(), updates = found.dagger.updates, "resumed the student stage");
            // The run's config.toml governs a resumed run (that is how a run is extended or its
            // schedule changed); the checkpoint's copy only says what the updates so far used.
            if found.dagger.config != config.dagger {
                config.dagger.validate().map_err(|e| anyhow::anyhow!("resuming {}: {e}", path.display()))?;
                tracing::info!(
                    checkpoint = ?found.dagger.config,
                    now = ?config.dagger,
                    "the [dagger] settings differ from the checkpoint's: the run config's apply from here on"
                );
                found.dagger.config = config.dagger.clone();
            }
            (found.dagger, found.version + 1)
        }
        None => (Dagger::new(StudentPolicy::new(&config.student, device, config.seed)?, config.dagger.clone())?, 1),
    };
    // A resumed run gets its aggregated episodes back from the snapshot beside the checkpoints; a
    // missing or unreadable one costs only the data (the run refills it), never the resume.
    let snapshot_path = ckpt_dir.as_ref().map(|d| d.join(snapshot::DATASET_FILE));
    let widths = (config.student.proprio_dim, config.student.num_points, config.student.action_dim);
    let mut dataset = match (&snapshot_path, config.resume) {
        (Some(path), true) => match snapshot::load_dataset(path, config.dagger.capacity_steps, widths) {
            Ok(Some(d)) => {
                tracing::info!(path = %path.display(), steps = d.steps(), episodes = d.num_episodes(), "restored the aggregated dataset");
                d
            }
            Ok(None) => EpisodeDataset::new(config.dagger.capacity_steps),
            Err(e) => {
                tracing::warn!(path = %path.display(), error = %e, "refused the dataset snapshot; starting with none");
                EpisodeDataset::new(config.dagger.capacity_steps)
            }
        },
        _ => EpisodeDataset::new(config.dagger.capacity_steps),
    };
    let csv = match &config.run_dir {
        Some(dir) => Some(DistillCsv::open(dir, config.resume, version - 1)?),
        None => None,
    };
    let checkpoint = |dagger: &Dagger, version: u64, dataset: &EpisodeDataset| -> anyhow::Result<()> {
        let (Some(dir), Some(ckpt)) = (&config.run_dir, &ckpt_dir) else { return Ok(()) };
        save_student_checkpoint(ckpt, dagger, version, &config_json, config.keep_checkpoints)?;
        if let Some(path) = &snapshot_path
            && dataset.num_episodes() > 0
        {
            crate::checkpoint::write_atomic(path, &snapshot::encode_dataset(dataset)?)?;
        }
        // The plain weights beside them, for `promptpick eval` and deployment.
        crate::checkpoint::write_atomic(&dir.join("student.safetensors"), &dagger.policy.to_safetensors_bytes()?)?;
        Ok(())
    };

    let session = open_session(&config.transport).await?;
    let _alive = session::declare_token(&session, &keys::learner_alive(&run_id)).await?;
    let chunks = session
        .declare_subscriber(keys::distill_all(&run_id))
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to distill chunks: {e}"))?;
    let latest = LatestWeights::serve(&session, &run_id).await?;
    let net = serde_json::to_string(&config.student)?;
    let publish = |dagger: &Dagger, version: u64| -> anyhow::Result<Vec<u8>> {
        Ok(encode(&WeightsPublished {
            run_id: config.run_id.clone(),
            version,
            iteration: dagger.updates,
            net: net.clone(),
            safetensors: dagger.policy.to_safetensors_bytes()?,
            published_unix_ns: unix_ns(),
            // Student actors pace by `chunks_per_version`, not by acknowledgements.
            consumed_chunks: Default::default(),
        })?)
    };
    let bytes = publish(&dagger, version)?;
    latest.set(bytes.clone())?;
    publish_blocking(&session, &keys::weights(&run_id), bytes).await?;
    tracing::info!(version, "published the initial student");

    let limits = CodecLimits { max_message_bytes: 256 << 20 };
    let mut builders = BTreeMap::new();
    let mut records = Vec::new();
    let (mut new_steps, mut steps_total, mut episodes_total) = (0usize, 0u64, 0u64);
    let (mut ended, mut lifted, mut goal, mut lag_sum, mut lag_n) = (0u64, 0u64, 0u64, 0u64, 0u64);
    let (mut chunk_beta_sum, mut chunks_seen, mut teacher_steps) = (0f64, 0u64, 0u64);
    let (mut collect_s, mut render_s, mut segment_s) = (0.0f64, 0.0f64, 0.0f64);
    let (mut return_sum, mut length_sum) = (0.0f64, 0.0f64);
    let mut actors_seen = std::collections::BTreeSet::new();
    let started = Instant::now();
    let mut since = Instant::now();
    while dagger.updates < config.max_updates && !*shutdown.borrow() {
        let sample = match tokio::time::timeout(Duration::from_millis(200), chunks.recv_async()).await {
            Err(_) => continue,
            Ok(Err(_)) => anyhow::bail!("distill subscription closed"),
            Ok(Ok(s)) => s,
        };
        let chunk = match decode_with::<DistillChunk>(&sample.payload().to_bytes(), &limits) {
            Ok(c) => c,
            Err(e) => {
                tracing::warn!(error = %e, "refused a distill chunk");
                continue;
            }
        };
        let mut got = 0u64;
        if let Err(e) = absorb_chunk(&chunk, &mut builders, &config.student, |ep| {
            got += 1;
            dagger.ingest(&mut dataset, ep)
        }) {
            tracing::warn!(actor = %chunk.actor_id, error = %e, "refused a distill chunk");
            continue;
        }
        episodes_total += got;
        let steps = (chunk.num_steps * chunk.num_envs) as usize;
        new_steps += steps;
        steps_total += steps as u64;
        ended += chunk.episodes.len() as u64;
        return_sum += chunk.episodes.iter().map(|e| f64::from(e.episode_return)).sum::<f64>();
        length_sum += chunk.episodes.iter().map(|e| f64::from(e.length)).sum::<f64>();
        actors_seen.insert(chunk.actor_id.clone());
        lifted += chunk.episodes.iter().filter(|e| e.lifted).count() as u64;
        // What actually acted: the actors' β and the share of steps the teacher executed.
        chunk_beta_sum += f64::from(chunk.beta);
        chunks_seen += 1;
        teacher_steps += chunk.teacher_executed.as_u8().map_or(0, |t| t.iter().map(|&x| u64::from(x)).sum());
        goal += chunk.episodes.iter().filter(|e| e.goal).count() as u64;
        collect_s += f64::from(chunk.collect_seconds);
        render_s += f64::from(chunk.render_seconds);
        segment_s += f64::from(chunk.segmenter_seconds);
        lag_sum += version.saturating_sub(chunk.policy_version);
        lag_n += 1;
        // Take in every chunk already queued before updating: an update (≈ 10 s on 2 cores) is slower
        // than the actors' collection, and updating per `steps_per_update` let the queue grow without
        // bound — the learner trained on, and reported, chunks 60+ versions old (made with the β of
        // then). Draining keeps the data and the statistics current; the cap only guards against a
        // queue that never empties.
        let drained = chunks.is_empty() || new_steps >= 8 * config.steps_per_update;
        if new_steps < config.steps_per_update || !drained {
            continue;
        }
        let update_started = Instant::now();
        let learning_rate = dagger.learning_rate();
        let stats = match dagger.update(&dataset) {
            Ok(s) => s,
            Err(DistillError::NotEnoughData { .. }) => continue,
            Err(e) => return Err(e).context("DAgger update"),
        };
        version += 1;
        let bytes = publish(&dagger, version)?;
        latest.set(bytes.clone())?;
        publish_blocking(&session, &keys::weights(&run_id), bytes).await?;
        let rate = |k: u64| if ended > 0 { k as f64 / ended as f64 } else { 0.0 };
        let record = DistillRecord {
            version,
            stats,
            steps_received: steps_total,
            episodes_received: episodes_total,
            lifted_rate: rate(lifted),
            goal_rate: rate(goal),
            mean_policy_lag: if lag_n > 0 { lag_sum as f64 / lag_n as f64 } else { 0.0 },
            seconds: since.elapsed().as_secs_f64(),
            update_seconds: update_started.elapsed().as_secs_f64(),
            collect_seconds: collect_s,
            render_seconds: render_s,
            segmenter_seconds: segment_s,
        };
        tracing::info!(
            version,
            loss = record.stats.loss,
            beta = record.stats.beta,
            learning_rate,
            actors_beta = chunk_beta_sum / chunks_seen.max(1) as f64,
            teacher_share = teacher_steps as f64 / new_steps.max(1) as f64,
            episodes = ended,
            lifted = record.lifted_rate,
            "student update"
        );
        let per_episode = |sum: f64| if ended > 0 { sum / ended as f64 } else { f64::NAN };
        let progress = LearnerProgress {
            run_id: config.run_id.clone(),
            stage: Stage::Student,
            iteration: dagger.updates,
            version,
            env_steps: steps_total,
            steps_per_second: new_steps as f64 / record.seconds.max(1e-9),
            wall_seconds: started.elapsed().as_secs_f64(),
            episodes: ended,
            mean_return: per_episode(return_sum),
            mean_length: per_episode(length_sum),
            lifted_rate: record.lifted_rate,
            goal_rate: record.goal_rate,
            reward_terms: BTreeMap::new(),
            losses: BTreeMap::from([
                ("imitation_loss".to_owned(), record.stats.loss),
                ("grad_norm".to_owned(), record.stats.grad_norm),
                ("beta".to_owned(), record.stats.beta),
                ("learning_rate".to_owned(), learning_rate),
            ]),
            live_actors: actors_seen.len() as u32,
            mean_policy_lag: record.mean_policy_lag,
            dropped_chunks: 0,
        };
        let _ = session::publish_droppable(&session, &keys::learner_status(&run_id), encode(&progress)?).await;
        if let Some(csv) = &csv {
            csv.append(&record)?;
        }
        if config.checkpoint_every > 0 && dagger.updates % config.checkpoint_every == 0 {
            checkpoint(&dagger, version, &dataset)?;
        }
        records.push(record);
        (new_steps, ended, lifted, goal, lag_sum, lag_n) = (0, 0, 0, 0, 0, 0);
        (chunk_beta_sum, chunks_seen, teacher_steps) = (0.0, 0, 0);
        (return_sum, length_sum) = (0.0, 0.0);
        actors_seen.clear();
        (collect_s, render_s, segment_s) = (0.0, 0.0, 0.0);
        since = Instant::now();
    }
    let stop = RunControl {
        run_id: config.run_id.clone(),
        command: ControlCommand::Stop,
        reason: "DAgger budget spent".into(),
    };
    publish_blocking(&session, &keys::control(&run_id), encode(&stop)?).await?;
    checkpoint(&dagger, version, &dataset)?;
    let _ = session.close().await;
    Ok(records)
}

const CSV_HEADER: &str = "version,loss,grad_norm,beta,dataset_steps,dataset_episodes,steps_received,lifted_rate,goal_rate,mean_policy_lag,seconds,update_seconds,collect_seconds,render_seconds,segmenter_seconds\n";

/// `distill.csv`: a header, then one row appended per update, so a crash loses nothing written.
struct DistillCsv {
    path: PathBuf,
}

impl DistillCsv {
    /// Starts the file afresh, or (resuming) keeps an existing one and appends to it, rolled back
    /// to `last_version`, the checkpoint's: rows a killed learner wrote after it describe updates
    /// the resumed run does again (`logging::roll_back`; they are kept in distill.rolled_back.csv).
    fn open(dir: &std::path::Path, resume: bool, last_version: u64) -> anyhow::Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("distill.csv");
        if resume && path.exists() {
            crate::logging::roll_back(&path, last_version)?;
        } else {
            crate::checkpoint::write_atomic(&path, CSV_HEADER.as_bytes())?;
        }
        Ok(Self { path })
    }

    fn append(&self, r: &DistillRecord) -> anyhow::Result<()> {
        use std::io::Write as _;
        let row = format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.version,
            r.stats.loss,
            r.stats.grad_norm,
            r.stats.beta,
            r.stats.dataset_steps,
            r.stats.dataset_episodes,
            r.steps_received,
            r.lifted_rate,
            r.goal_rate,
            r.mean_policy_lag,
            r.seconds,
            r.update_seconds,
            r.collect_seconds,
            r.render_seconds,
            r.segmenter_seconds
        );
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&self.path)
            .with_context(|| format!("opening {}", self.path.display()))?;
        f.write_all(row.as_bytes()).with_context(|| format!("appending to {}", self.path.display()))
    }
}
