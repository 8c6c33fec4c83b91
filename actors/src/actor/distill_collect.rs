//! Collecting one student-stage chunk (DAgger, SPEC §6): every step the frozen teacher labels the
//! privileged state, the camera frames go to the segmentation service, the student acts on its
//! proprioception and masked cloud, and with probability β (per env and step) the teacher's action
//! is executed instead — early in training this keeps the visited states near the teacher's.
//! Runs on a blocking thread; the mask requests go through `segment`, which the caller wires to
//! the async segmenter client (or, in tests, to anything that answers).

use std::time::Instant;

use anyhow::Context;
use promptpick_common::models::{StudentPolicy, StudentState};
use promptpick_common::protocol::{self, DistillChunk, FrameQuery, MaskReply};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

use super::collect::{copy_into, episode_to_wire};
use super::policy::ActingPolicy;
use crate::sim::{ACTION_DIM, STUDENT_PROPRIO_DIM, Shard, StepOutput, TEACHER_OBS_DIM};
use crate::student_view::StudentViews;

/// Mask requests that may fail one after another before the actor gives up: a segmenter that is
/// slow for a moment (a loaded machine, a restart) costs those steps' masks; one that never answers
/// is an error the operator has to see.
pub const MAX_LOST_IN_A_ROW: u32 = 30;

/// The student an actor acts with, and its per-env memory.
pub struct ActingStudent {
    pub net: StudentPolicy,
    pub version: u64,
    pub state: StudentState,
}

impl ActingStudent {
    pub fn new(net: StudentPolicy, version: u64, num_envs: usize) -> Self {
        let state = net.zero_state(num_envs as i64);
        Self { net, version, state }
    }
}

/// What identifies a chunk and how it mixes teacher and student.
pub struct DistillHeader<'a> {
    pub run_id: &'a str,
    pub actor_id: &'a str,
    pub chunk_seq: u64,
    /// Probability of executing the teacher's action at a step.
    pub beta: f32,
    /// Seeds the β draws of this chunk.
    pub seed: u64,
}

/// Steps `shard` for `steps` steps and returns the chunk. `teacher` is frozen: only its action
/// mean is used (its recurrent state, if any, is carried and reset like the student's).
#[allow(clippy::too_many_arguments)] // one argument per collaborator of the step loop
pub fn collect_distill_chunk(
    shard: &mut Shard,
    views: &mut StudentViews,
    teacher: &mut ActingPolicy,
    student: &mut ActingStudent,
    segment: &mut dyn FnMut(Vec<FrameQuery>) -> anyhow::Result<MaskReply>,
    steps: usize,
    header: &DistillHeader,
) -> anyhow::Result<DistillChunk> {
    let _no_grad = tch::no_grad_guard();
    let started = Instant::now();
    let (m, a, p, n) = (shard.num_envs(), ACTION_DIM, STUDENT_PROPRIO_DIM, views.num_points());
    let mut rng = ChaCha8Rng::seed_from_u64(header.seed);
    let mut proprio = vec![0.0f32; steps * m * p];
    let mut cloud = Vec::with_capacity(steps * m * n * 4);
    let mut teacher_mean = vec![0.0f32; steps * m * a];
    let mut student_action = vec![0.0f32; steps * m * a];
    let mut teacher_executed = vec![0u8; steps * m];
    let mut done = vec![0u8; steps * m];
    let (mut step_teacher, mut step_proprio, mut step_cloud) =
        (vec![0.0f32; m * TEACHER_OBS_DIM], vec![0.0; m * p], Vec::new());
    let mut executed = vec![0.0f32; m * a];
    let mut ended = vec![0u8; m];
    let mut out = StepOutput::default();
    let mut episodes = Vec::new();
    let (mut render_s, mut segment_s) = (0.0f64, 0.0f64);
    let failed_before = views.failed_masks;
    for t in 0..steps {
        let clock = Instant::now();
        let queries = views.queries(shard).context("rendering the student's view")?;
        render_s += clock.elapsed().as_secs_f64();
        let clock = Instant::now();
        let masked = segment(queries).and_then(|reply| Ok(views.apply(&reply)?));
        segment_s += clock.elapsed().as_secs_f64();
        if let Err(e) = masked {
            views.lose_masks();
            tracing::warn!(error = %e, lost_in_a_row = views.consecutive_lost, "a step's masks were lost");
            if views.consecutive_lost >= MAX_LOST_IN_A_ROW {
                return Err(e.context(format!("segmenting the frames: {MAX_LOST_IN_A_ROW} steps in a row failed")));
            }
        }
        views.clouds(&mut step_cloud);
        shard.student_proprio(&mut step_proprio);
        shard.teacher_obs(&mut step_teacher);

        let obs = Tensor::from_slice(&step_teacher).view([m as i64, TEACHER_OBS_DIM as i64]);
        let label = teacher.net.act(&obs, teacher.state.as_ref(), 0).context("teacher act")?;
        teacher.state = label.state;
        copy_into(&label.mean, &mut teacher_mean[t * m * a..(t + 1) * m * a])?;

        let prop = Tensor::from_slice(&step_proprio).view([m as i64, p as i64]);
        let pts = Tensor::from_slice(&step_cloud).view([m as i64, n as i64, 4]);
        let (action, next) = student.net.step(&prop, &pts, &student.state).context("student step")?;
        student.state = next;
        copy_into(&action, &mut student_action[t * m * a..(t + 1) * m * a])?;

        for e in 0..m {
            let use_teacher = rng.random::<f32>() < header.beta;
            teacher_executed[t * m + e] = u8::from(use_teacher);
            let src = if use_teacher { &teacher_mean } else { &student_action };
            for k in 0..a {
                executed[e * a + k] = src[(t * m + e) * a + k].clamp(-1.0, 1.0);
            }
        }
        proprio[t * m * p..(t + 1) * m * p].copy_from_slice(&step_proprio);
        cloud.extend(step_cloud.iter().map(|&x| half::f16::from_f32(x)));

        shard.step(&executed, &mut out);
        for e in 0..m {
            ended[e] = u8::from(out.terminated[e] || out.truncated[e]);
            done[t * m + e] = ended[e];
        }
        let ended_t = Tensor::from_slice(&ended).to_kind(Kind::Float);
        student.state.reset_where(&ended_t).context("reset the student's memory")?;
        teacher.reset_done(&ended).context("reset the teacher's memory")?;
        for f in &out.finished {
            views.episode_finished(f.env);
        }
        episodes.extend(out.finished.iter().map(episode_to_wire));
    }
    let (t64, m64, p64, n64, a64) = (steps as u64, m as u64, p as u64, n as u64, a as u64);
    Ok(DistillChunk {
        run_id: header.run_id.to_string(),
        actor_id: header.actor_id.to_string(),
        chunk_seq: header.chunk_seq,
        policy_version: student.version,
        num_envs: m as u32,
        num_steps: steps as u32,
        proprio: protocol::Tensor::from_f32(&[t64, m64, p64], &proprio)?,
        cloud: protocol::Tensor::from_f16(&[t64, m64, n64, 4], &cloud)?,
        teacher_mean: protocol::Tensor::from_f32(&[t64, m64, a64], &teacher_mean)?,
        student_action: protocol::Tensor::from_f32(&[t64, m64, a64], &student_action)?,
        teacher_executed: protocol::Tensor::from_u8(&[t64, m64], &teacher_executed)?,
        done: protocol::Tensor::from_u8(&[t64, m64], &done)?,
        beta: header.beta,
        episodes,
        collect_seconds: started.elapsed().as_secs_f32(),
        render_seconds: render_s as f32,
        segmenter_seconds: segment_s as f32,
        failed_masks: (views.failed_masks - failed_before) as u32,
    })
}
