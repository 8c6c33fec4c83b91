//! From the run's resolved config to each role's own config: the one place where the cluster
//! layout (which actor gets which seed, which endpoint) is decided.

use std::net::SocketAddr;
use std::path::Path;

use promptpick_actors::actor::ActorConfig;
use promptpick_actors::actor::distill_run::DistillActorConfig;
use promptpick_common::session::{SessionMode, TransportConfig};
use promptpick_learner::distill_role::DistillLearnerConfig;
use promptpick_learner::role::LearnerConfig;

use crate::run_config::RunConfig;

/// A client session to one router endpoint (how every role joins a cluster).
pub fn client_transport(connect: &str) -> TransportConfig {
    TransportConfig { mode: SessionMode::Client, connect: vec![connect.to_string()], ..TransportConfig::default() }
}

pub fn actor_config(
    run: &RunConfig,
    actor_id: &str,
    index: usize,
    transport: TransportConfig,
    metrics_addr: Option<SocketAddr>,
) -> ActorConfig {
    ActorConfig {
        run_id: run.run_id.clone(),
        actor_id: actor_id.to_string(),
        sim: run.sim.clone(),
        objects_file: run.objects_file.clone(),
        num_envs: run.cluster.envs_per_actor,
        rollout_steps: run.cluster.rollout_steps,
        seed: actor_seed(run, index),
        sync: run.cluster.sync,
        max_chunks_ahead: if run.cluster.sync { 0 } else { run.cluster.max_chunks_ahead },
        // As long as the learner tolerates a silent actor: past it, the learner stops waiting too.
        ack_wait_seconds: run.cluster.actor_timeout_seconds,
        transport,
        metrics_addr,
        torch_threads: run.cluster.actor_torch_threads,
        heartbeat_seconds: 2.0,
        head_start: run.head_start,
        object_curriculum: run.object_curriculum,
    }
}

pub fn learner_config(
    run: &RunConfig,
    run_dir: &Path,
    resume: bool,
    transport: TransportConfig,
    metrics_addr: Option<SocketAddr>,
) -> anyhow::Result<LearnerConfig> {
    let mut ppo = run.ppo.clone();
    ppo.seed = run.seed;
    Ok(LearnerConfig {
        run_id: run.run_id.clone(),
        run_dir: run_dir.to_path_buf(),
        model: run.model.clone(),
        ppo,
        rollout_steps: run.cluster.rollout_steps,
        max_policy_lag: if run.cluster.sync { 0 } else { run.cluster.max_policy_lag },
        actor_timeout_seconds: run.cluster.actor_timeout_seconds,
        min_actors: run.actor_count(),
        checkpoint_every: run.checkpoint.every,
        keep_checkpoints: run.checkpoint.keep,
        max_iterations: run.budget.max_iterations,
        max_env_steps: run.budget.max_env_steps,
        max_wall_seconds: run.budget.max_wall_seconds,
        resume,
        init_policy: run.init_policy.clone(),
        transport,
        metrics_addr,
        torch_threads: run.cluster.learner_torch_threads,
        seed: run.seed,
        run_config_toml: run.to_toml()?,
    })
}

fn actor_seed(run: &RunConfig, index: usize) -> u64 {
    // Distinct, reproducible streams per actor: the run seed spread by a large odd constant.
    run.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(index as u64 + 1)
}

/// A student-stage actor (`stage = "student"`).
pub fn distill_actor_config(
    run: &RunConfig,
    actor_id: &str,
    index: usize,
    transport: TransportConfig,
) -> anyhow::Result<DistillActorConfig> {
    let s = &run.student;
    let teacher = s.teacher.clone().ok_or_else(|| anyhow::anyhow!("student.teacher is not set"))?;
    Ok(DistillActorConfig {
        run_id: run.run_id.clone(),
        actor_id: actor_id.to_string(),
        sim: run.sim.clone(),
        camera: run.camera.clone(),
        objects_file: run.objects_file.clone(),
        num_envs: run.cluster.envs_per_actor,
        rollout_steps: run.cluster.rollout_steps,
        seed: actor_seed(run, index),
        teacher,
        beta_start: s.dagger.beta_start,
        beta_end: s.dagger.beta_end,
        beta_warmup_updates: s.dagger.beta_warmup_updates,
        send_ground_truth: s.send_ground_truth,
        chunks_per_version: s.chunks_per_version,
        version_wait_s: s.version_wait_s,
        segmenter: Default::default(),
        transport,
        torch_threads: run.cluster.actor_torch_threads,
    })
}

/// The student-stage learner.
pub fn distill_learner_config(
    run: &RunConfig,
    run_dir: &Path,
    resume: bool,
    transport: TransportConfig,
) -> DistillLearnerConfig {
    DistillLearnerConfig {
        run_id: run.run_id.clone(),
        transport,
        student: run.student.net.clone(),
        dagger: run.student.dagger.clone(),
        steps_per_update: run.student.steps_per_update,
        max_updates: run.student.max_updates,
        run_dir: Some(run_dir.to_path_buf()),
        checkpoint_every: run.checkpoint.every,
        keep_checkpoints: run.checkpoint.keep,
        resume,
        seed: run.seed as i64,
        torch_threads: run.cluster.learner_torch_threads.max(1) as usize,
    }
}
