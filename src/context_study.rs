//! The context-length study (issue 5, SPEC §7): how the imitation loss of a history-aware student
//! falls as its context grows. One fixed data set is collected with the frozen teacher acting
//! (β = 1) and the segmentation service (synthetic backend, real Zenoh loopback) marking the
//! target; a student per context length H is trained on the same training episodes with the same
//! seeds; each is scored on the same held-out windows. Writes `context_study.csv`, `.md`, `.png`.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use promptpick_actors::actor::distill_collect::{ActingStudent, DistillHeader, collect_distill_chunk};
use promptpick_actors::actor::policy::ActingPolicy;
use promptpick_actors::camera::CameraConfig;
use promptpick_actors::sim::{Shard, SimConfig};
use promptpick_actors::student_view::StudentViews;
use promptpick_common::models::{ActorCritic, MemoryKind, RecurrentState, StudentConfig, StudentPolicy};
use promptpick_learner::distill::{Dagger, DaggerConfig, Episode, EpisodeDataset, sample_windows};
use promptpick_learner::distill_role::absorb_chunk;
use promptpick_learner::logging::plot::{Series, write_line_plot};
use promptpick_learner::storage::Shuffler;
use promptpick_segmenter::ServiceConfig;
use tch::Device;

use crate::eval_student::with_loopback_segmenter;

/// What the study runs.
#[derive(Clone, Debug)]
pub struct ContextStudySpec {
    pub teacher: PathBuf,
    pub memory: MemoryKind,
    pub contexts: Vec<i64>,
    pub envs: usize,
    /// Collection steps per env.
    pub steps: usize,
    /// Share of the collected episodes held out for scoring.
    pub held_out: f64,
    /// DAgger updates per student (each `minibatches_per_update` gradient steps).
    pub updates: usize,
    pub points: i64,
    pub seed: u64,
    pub out: PathBuf,
}

/// One context length's result.
#[derive(Clone, Debug)]
pub struct ContextRow {
    pub context: i64,
    pub train_loss: f64,
    pub held_out_loss: f64,
    pub seconds: f64,
}

/// Collects `spec.steps` steps per env with the teacher acting in `teacher_sim` and returns the
/// finished episodes.
fn collect(spec: &ContextStudySpec, teacher_sim: &SimConfig, student: &StudentConfig) -> anyhow::Result<Vec<Episode>> {
    let run = "context-study";
    let service = ServiceConfig { run: run.into(), ..ServiceConfig::default() };
    let chunk = with_loopback_segmenter(service, |mut segment| {
        let objects = Arc::new(promptpick_actors::objects::load_builtin());
        let mut shard = Shard::new(teacher_sim, objects, spec.envs, spec.seed)?;
        let camera = CameraConfig { cloud_points: spec.points as usize, ..CameraConfig::default() };
        // Frames carry the true instance ids: the synthetic backend derives its imperfect masks from
        // them (as in training, `student.send_ground_truth`); without them every mask came back empty.
        let mut views = StudentViews::new(&camera, spec.envs, "study-actor", true)?;
        let net = ActorCritic::load_file(&spec.teacher, Device::Cpu)
            .with_context(|| format!("loading the teacher {}", spec.teacher.display()))?;
        let state = net.is_recurrent().then(|| RecurrentState::zeros(&net.config, spec.envs as i64, Device::Cpu));
        let mut teacher = ActingPolicy { net, version: 0, state };
        let mut acting = ActingStudent::new(StudentPolicy::new(student, Device::Cpu, 1)?, 0, spec.envs);
        let header = DistillHeader { run_id: run, actor_id: "study-actor", chunk_seq: 0, beta: 1.0, seed: spec.seed };
        collect_distill_chunk(&mut shard, &mut views, &mut teacher, &mut acting, &mut segment, spec.steps, &header)
    })?;
    let mut builders = BTreeMap::new();
    let mut episodes = Vec::new();
    absorb_chunk(&chunk, &mut builders, student, |e| {
        episodes.push(e);
        Ok(())
    })?;
    Ok(episodes)
}

fn dataset(episodes: Vec<Episode>) -> EpisodeDataset {
    let mut d = EpisodeDataset::new(usize::MAX);
    for e in episodes {
        d.push(e);
    }
    d
}

/// Runs the whole study and writes its table, CSV and plot into `spec.out`. `teacher_sim` is the
/// simulation the teacher was trained under (its run config's; the CLI refuses a teacher without
/// one unless told to use the built-in defaults): its actions move the arm at the speed it learned.
pub fn run_context_study(spec: &ContextStudySpec, teacher_sim: &SimConfig) -> anyhow::Result<Vec<ContextRow>> {
    anyhow::ensure!(!spec.contexts.is_empty(), "--contexts names no context length");
    anyhow::ensure!(spec.contexts.iter().all(|&h| h >= 1), "context lengths must be at least 1: {:?}", spec.contexts);
    anyhow::ensure!((0.05..=0.5).contains(&spec.held_out), "--held-out must lie in [0.05, 0.5]");
    let base = StudentConfig { num_points: spec.points, ..StudentConfig::with_memory(spec.memory) };
    let started = Instant::now();
    let episodes = collect(spec, teacher_sim, &base)?;
    let collect_s = started.elapsed().as_secs_f64();
    // Contexts longer than the episodes cannot matter (attention stays inside an episode).
    let lengths: Vec<usize> = episodes.iter().map(|e| e.len()).collect();
    let longest = lengths.iter().copied().max().unwrap_or(0);
    let mean_length = lengths.iter().sum::<usize>() as f64 / lengths.len().max(1) as f64;
    tracing::info!(episodes = lengths.len(), mean_length, longest, "context study data set");
    let n_test = ((episodes.len() as f64 * spec.held_out).round() as usize).max(1);
    anyhow::ensure!(
        episodes.len() > n_test,
        "only {} episodes finished in {} steps × {} envs; collect more (--steps)",
        episodes.len(),
        spec.steps,
        spec.envs
    );
    // Episodes finish in env order over time; every k-th one is held out so both sets span the run.
    let stride = (episodes.len() / n_test).max(2);
    let (test, train): (Vec<_>, Vec<_>) = episodes.into_iter().enumerate().partition(|(i, _)| i % stride == 0);
    let train_set = dataset(train.into_iter().map(|(_, e)| e).collect());
    let test_set = dataset(test.into_iter().map(|(_, e)| e).collect());
    let dagger_cfg = DaggerConfig { beta_start: 1.0, beta_end: 1.0, seed: spec.seed, ..DaggerConfig::default() };
    let held_out_batch =
        sample_windows(&test_set, dagger_cfg.window, dagger_cfg.burn_in, 64, &mut Shuffler::new(spec.seed ^ 0x5eed))?;
    let data =
        DataSummary { train_steps: train_set.steps(), test_steps: test_set.steps(), collect_s, mean_length, longest };
    let mut rows = Vec::new();
    for &context in &spec.contexts {
        let clock = Instant::now();
        let student = StudentConfig { context, ..base.clone() };
        let policy = StudentPolicy::new(&student, Device::Cpu, spec.seed as i64)?;
        let mut dagger = Dagger::new(policy, dagger_cfg.clone())?;
        let mut train_loss = f64::NAN;
        for _ in 0..spec.updates {
            train_loss = dagger.update(&train_set)?.loss;
        }
        let held_out_loss = dagger.evaluate(&held_out_batch)?;
        let row = ContextRow { context, train_loss, held_out_loss, seconds: clock.elapsed().as_secs_f64() };
        tracing::info!(context, train_loss, held_out_loss, seconds = row.seconds, "context study");
        rows.push(row);
        // Written after every context: a study stopped part-way still leaves the rows it finished.
        write_outputs(spec, &rows, &data)?;
    }
    Ok(rows)
}

/// What the collected data set looked like.
struct DataSummary {
    train_steps: usize,
    test_steps: usize,
    collect_s: f64,
    mean_length: f64,
    longest: usize,
}

fn write_outputs(spec: &ContextStudySpec, rows: &[ContextRow], data: &DataSummary) -> anyhow::Result<()> {
    std::fs::create_dir_all(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;
    let mut csv = String::from("context,train_loss,held_out_loss,seconds\n");
    let mut md = format!(
        "Context-length study: {:?} student, teacher `{}`, {} envs × {} steps (β = 1, synthetic segmenter), \
         {} training / {} held-out steps, episodes {:.1} steps long on average (longest {}), {} updates per student, \
         seed {}, collection {:.0} s.\n\n\
         | context H | training loss (last update) | held-out loss |\n|---|---|---|\n",
        spec.memory,
        spec.teacher.display(),
        spec.envs,
        spec.steps,
        data.train_steps,
        data.test_steps,
        data.mean_length,
        data.longest,
        spec.updates,
        spec.seed,
        data.collect_s
    );
    for r in rows {
        writeln!(csv, "{},{:.6},{:.6},{:.1}", r.context, r.train_loss, r.held_out_loss, r.seconds)?;
        writeln!(md, "| {} | {:.4} | {:.4} |", r.context, r.train_loss, r.held_out_loss)?;
    }
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = spec.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("context_study.csv", &csv)?;
    write("context_study.md", &md)?;
    let points = |f: fn(&ContextRow) -> f64| rows.iter().map(|r| ((r.context as f64).log2(), f(r))).collect();
    let series = [
        Series { label: "held-out loss", points: points(|r| r.held_out_loss) },
        Series { label: "training loss", points: points(|r| r.train_loss) },
    ];
    let png: &Path = &spec.out.join("context_study.png");
    write_line_plot(png, "imitation loss vs context", "log2 context length", &series)
        .with_context(|| format!("writing {}", png.display()))?;
    Ok(())
}
