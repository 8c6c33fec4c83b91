//! `promptpick train`: the single-machine mini-cluster. This process embeds the Zenoh router,
//! starts the learner and K actors as child processes of the same binary, restarts actors that
//! die, shows progress, and ends when the learner does. Multi-node deployments run the same roles
//! by hand or from `deploy/` scripts, pointed at one router.

mod children;
mod init_policy;
pub mod ports;

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Context;
use promptpick_common::keys::{self, RunId};
use promptpick_common::metrics::serve_metrics;
use promptpick_common::protocol::{self, LearnerProgress};
use promptpick_common::session::{SessionMode, TransportConfig, free_tcp_endpoint, open_session};
use tokio::sync::watch;

pub use children::ChildSpec;

use crate::run_config::RunConfig;
use crate::student_stage::Stage;

/// Arguments of `promptpick train`.
#[derive(Debug, Clone, Default)]
pub struct TrainArgs {
    pub preset: String,
    pub overrides: Vec<String>,
    /// Where the run goes; default `runs/<run-id>`.
    pub run_dir: Option<PathBuf>,
    /// Continue the run in this directory from its newest valid checkpoint.
    pub resume: Option<PathBuf>,
    /// This process's /metrics; children get the following ports (or free ones for port 0).
    pub metrics_addr: Option<SocketAddr>,
    /// Show a progress bar (interactive terminals).
    pub progress_bar: bool,
}

/// Outcome of a finished run.
#[derive(Debug)]
pub struct TrainOutcome {
    pub run_dir: PathBuf,
    pub last_progress: Option<LearnerProgress>,
    pub actor_restarts: u64,
    pub learner_restarts: u32,
}

/// Prepares the run directory and its resolved config; returns (dir, config, resuming).
pub fn prepare_run(args: &TrainArgs) -> anyhow::Result<(PathBuf, RunConfig, bool)> {
    if let Some(dir) = &args.resume {
        let path = dir.join("config.toml");
        let config = RunConfig::load_for_resume(&path, &args.overrides)
            .with_context(|| format!("--resume {}", dir.display()))?;
        if !args.overrides.is_empty() {
            // The learner child reads the run's config.toml: the new budget must be there.
            std::fs::write(&path, config.to_toml()?).with_context(|| format!("writing {}", path.display()))?;
        }
        return Ok((dir.clone(), config, true));
    }
    let mut config = RunConfig::resolve(&args.preset, &args.overrides)?;
    if config.run_id.is_empty() {
        config.run_id = format!("{}-{}", config.preset.replace(['/', '.'], "_"), utc_stamp());
    }
    RunId::new(config.run_id.clone()).context("run_id")?;
    // The segmentation service answers on the run's keys.
    config.segmenter.run = config.run_id.clone();
    if config.stage == Stage::Student {
        inherit_teacher_dynamics(&mut config)?;
    }
    if let Some(path) = config.init_policy.clone() {
        config.init_policy = Some(init_policy::checked_init_policy(&config, &path)?);
    }
    let dir = args.run_dir.clone().unwrap_or_else(|| PathBuf::from("runs").join(&config.run_id));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    if config.demos.episodes_per_object > 0 && config.ppo.demos.file.is_none() {
        config.ppo.demos.file = Some(record_demos(&config, &dir)?);
    }
    std::fs::write(dir.join("config.toml"), config.to_toml()?)?;
    Ok((dir, config, false))
}

/// Sends SIGTERM to a child (no unsafe code: through `kill(1)`); a child already gone is fine.
fn forward_sigterm(pid: Option<u32>) {
    let Some(pid) = pid else { return };
    match std::process::Command::new("kill").args(["-TERM", &pid.to_string()]).status() {
        Ok(s) if s.success() => {}
        Ok(s) => tracing::debug!(pid, status = %s, "kill -TERM: child already gone"),
        Err(e) => tracing::warn!(pid, error = %e, "could not signal a child; waiting for it anyway"),
    }
}

/// A student acts in the teacher's world: the student run takes the teacher run's action scaling,
/// rates, hand, solver and rewards (the scene, object count and split stay the student's own), from
/// `student.teacher_config` or the config beside the teacher. A teacher with neither is refused
/// unless `student.own_sim_settings` says this run's `[sim]` is the teacher's.
fn inherit_teacher_dynamics(config: &mut RunConfig) -> anyhow::Result<()> {
    let Some(teacher) = config.student.teacher.clone() else { return Ok(()) };
    let explicit = config.student.teacher_config.clone();
    let found = crate::eval::trained_run_config(&teacher, explicit.as_deref()).with_context(|| {
        format!("reading the teacher's run config (student.teacher_config) for {}", teacher.display())
    })?;
    let Some((teacher_run, source)) = found else {
        anyhow::ensure!(
            config.student.own_sim_settings,
            "no run config beside the teacher {} (looked for config.toml in its folder and the one above): the \
             settings it was trained with (sim.arm_speed, sim.ema_alpha, …) decide how its actions move the arm; \
             set student.teacher_config=FILE, or student.own_sim_settings=true to let it act under this run's [sim]",
            teacher.display()
        );
        tracing::warn!(teacher = %teacher.display(), "no run config beside the teacher: it acts under this run's sim settings (student.own_sim_settings)");
        return Ok(());
    };
    let own = &config.sim;
    let kept = dynamics_on_this_scene(teacher_run.sim, own);
    if kept.arm_speed != own.arm_speed || kept.ema_alpha != own.ema_alpha || kept.control_hz != own.control_hz {
        tracing::info!(
            from = %source.display(),
            arm_speed = kept.arm_speed,
            ema_alpha = kept.ema_alpha,
            control_hz = kept.control_hz,
            "student takes the teacher run's sim settings"
        );
    }
    config.sim = kept;
    Ok(())
}

/// The `[sim]` of the run that trained a policy, on this run's scene, object count, split and
/// object filter: how that policy's actions move the arm and hand, in this run's world.
fn dynamics_on_this_scene(
    trained: promptpick_actors::sim::SimConfig,
    own: &promptpick_actors::sim::SimConfig,
) -> promptpick_actors::sim::SimConfig {
    promptpick_actors::sim::SimConfig {
        scene: own.scene,
        objects_per_env: own.objects_per_env,
        split: own.split,
        object_filter: own.object_filter.clone(),
        ..trained
    }
}

/// Records the scripted grasp's lifted episodes into `<dir>/demos.safetensors` (demo-augmented
/// PPO); returns the file's absolute path, which every child reads from the resolved config.
fn record_demos(config: &RunConfig, dir: &std::path::Path) -> anyhow::Result<PathBuf> {
    let objects = std::sync::Arc::new(promptpick_actors::objects::load_or_builtin(config.objects_file.as_deref())?);
    let started = std::time::Instant::now();
    let k = config.demos.episodes_per_object;
    tracing::info!(
        episodes_per_object = k,
        action_noise = config.demos.action_noise,
        "recording scripted-grasp demonstrations"
    );
    let set =
        promptpick_actors::sim::demos::record_demos(&config.sim, objects, k, config.demos.action_noise, config.seed)?;
    if set.is_empty() {
        anyhow::bail!(
            "demos: none of the {} scripted episodes lifted its target; nothing to learn from",
            set.episodes_run
        );
    }
    let path = std::path::absolute(dir.join("demos.safetensors"))?;
    std::fs::write(&path, set.to_safetensors_bytes()?).with_context(|| format!("writing {}", path.display()))?;
    tracing::info!(
        path = %path.display(),
        pairs = set.len(),
        kept = set.episodes_kept,
        run = set.episodes_run,
        seconds = format!("{:.1}", started.elapsed().as_secs_f64()),
        "demonstrations recorded"
    );
    Ok(path)
}

pub async fn train(args: TrainArgs, mut shutdown: watch::Receiver<bool>) -> anyhow::Result<TrainOutcome> {
    let (run_dir, config, resuming) = prepare_run(&args)?;
    let run_dir = std::fs::canonicalize(&run_dir)?;
    let run_id = RunId::new(config.run_id.clone())?;
    let endpoint = free_tcp_endpoint([127, 0, 0, 1].into())?;
    let router = open_session(&TransportConfig {
        mode: SessionMode::Router,
        connect: vec![],
        listen: vec![endpoint.clone()],
        ..TransportConfig::default()
    })
    .await
    .context("starting the embedded router")?;
    tracing::info!(run = %config.run_id, dir = %run_dir.display(), router = %endpoint, "mini-cluster up");

    let actors = config.actor_count();
    let supervisor = SupervisorMetrics::register()?;
    if let Some(addr) = args.metrics_addr {
        let (bound, _task) = serve_metrics(addr, supervisor.registry.clone()).await?;
        tracing::info!(%bound, "train (router + supervisor) metrics on http://{bound}/metrics");
    }
    let metrics = ports::child_metrics_addrs(args.metrics_addr, actors + 1)?;
    let exe = children::current_exe()?;
    // The student stage needs the segmentation service before its actors can see anything.
    let mut segmenter = match config.stage {
        Stage::Student => {
            Some(ChildSpec::segmenter(&run_dir, &endpoint).spawn(&exe, &run_dir).context("starting the segmenter")?)
        }
        Stage::Teacher => None,
    };
    let learner_spec = ChildSpec::learner(&run_dir, &endpoint, metrics[0], resuming);
    tracing::info!(metrics = %metrics[0], "learner /metrics");
    let mut learner = learner_spec.spawn(&exe, &run_dir).context("starting the learner")?;
    let mut learner_restarts = 0u32;
    let specs: Vec<ChildSpec> = (0..actors).map(|i| ChildSpec::actor(i, &run_dir, &endpoint, metrics[i + 1])).collect();
    let mut actor_children = Vec::new();
    for (spec, addr) in specs.iter().zip(&metrics[1..]) {
        tracing::info!(actor = %spec.name, metrics = %addr, "actor /metrics");
        actor_children.push(Some(spec.spawn(&exe, &run_dir).with_context(|| format!("starting {}", spec.name))?));
    }

    let status = router
        .declare_subscriber(keys::learner_status(&run_id))
        .await
        .map_err(|e| anyhow::anyhow!("subscribing to learner status: {e}"))?;
    let bar_length =
        if config.stage == Stage::Student { config.student.max_updates } else { config.budget.max_iterations };
    let bar = args.progress_bar.then(|| progress_bar(bar_length));
    let mut last_progress = None;
    let mut restarts = 0u64;
    let mut poll = tokio::time::interval(Duration::from_millis(500));
    // An actor that keeps crashing (a bad config, a bug) must stop the run, not spin.
    const CRASH_WINDOW: Duration = Duration::from_secs(60);
    const MAX_CRASHES_IN_WINDOW: usize = 5;
    let mut crash_times: Vec<Vec<std::time::Instant>> = vec![Vec::new(); specs.len()];
    let learner_status = loop {
        tokio::select! {
            s = learner.wait() => {
                let s = s.context("waiting for the learner")?;
                if s.success() || learner_restarts >= config.cluster.learner_restarts || *shutdown.borrow() {
                    break s;
                }
                learner_restarts += 1;
                supervisor.learner_restarts.inc();
                tracing::warn!(status = %s, restart = learner_restarts, "learner died; resuming it from its newest checkpoint");
                let resume = ChildSpec::learner(&run_dir, &endpoint, metrics[0], true);
                learner = resume.spawn(&exe, &run_dir).context("restarting the learner")?;
            }
            sample = status.recv_async() => {
                let Ok(sample) = sample else { continue };
                note_status(&sample, bar.as_ref(), &supervisor.iteration, &mut last_progress);
            }
            _ = poll.tick() => {
                for (i, slot) in actor_children.iter_mut().enumerate() {
                    let exited = match slot.as_mut() {
                        Some(child) => child.try_wait()?,
                        None => None,
                    };
                    if let Some(code) = exited {
                        *slot = None;
                        if code.success() {
                            // An actor exits cleanly only when the learner ended the run (its Stop
                            // arrives while the learner still writes its last checkpoint).
                            tracing::info!(actor = %specs[i].name, "actor finished: the learner ended the run");
                            continue;
                        }
                        tracing::warn!(actor = %specs[i].name, %code, "actor exited");
                        crash_times[i].push(std::time::Instant::now());
                        crash_times[i].retain(|t| t.elapsed() < CRASH_WINDOW);
                        if crash_times[i].len() > MAX_CRASHES_IN_WINDOW {
                            anyhow::bail!(
                                "{} crashed {} times within {CRASH_WINDOW:?}: giving up; see {}",
                                specs[i].name,
                                crash_times[i].len(),
                                run_dir.join(format!("logs/{}.log", specs[i].name)).display()
                            );
                        }
                        if config.cluster.restart_actors {
                            restarts += 1;
                            supervisor.actor_restarts.inc();
                            *slot = Some(specs[i].spawn(&exe, &run_dir)?);
                            tracing::info!(actor = %specs[i].name, "actor restarted");
                        }
                    }
                }
            }
            _ = shutdown.changed() => {
                tracing::info!("interrupted: waiting for the learner's final checkpoint");
                // From a terminal the children got the same SIGINT (one process group); a signal
                // sent to this process alone (a scheduler, `kill`) must reach the learner too. Its
                // handler is one-shot, so a second signal changes nothing.
                forward_sigterm(learner.id());
                let s = tokio::time::timeout(Duration::from_secs(60), learner.wait()).await;
                break match s { Ok(s) => s?, Err(_) => { learner.start_kill()?; learner.wait().await? } };
            }
        }
    };
    // The learner's last status can be waiting in the subscriber when its exit wins the select:
    // take it, so the run's summary names the last iteration the learner wrote.
    while let Ok(Some(sample)) = status.try_recv() {
        note_status(&sample, bar.as_ref(), &supervisor.iteration, &mut last_progress);
    }
    if let Some(bar) = &bar {
        bar.finish();
    }
    // The learner told the actors to stop; give them a moment.
    let mut stragglers = Vec::new();
    for child in actor_children.iter_mut().flatten() {
        if tokio::time::timeout(Duration::from_secs(10), child.wait()).await.is_err() {
            stragglers.push(child);
        }
    }
    // Close the router before any child is stopped: one killed while the router still holds a
    // link to it leaves Zenoh's rx thread tearing that transport down as this process exits.
    drop(status);
    if let Err(e) = router.close().await {
        tracing::warn!(error = %e, "closing the embedded router");
    }
    for child in stragglers {
        let _ = child.start_kill();
        let _ = child.wait().await;
    }
    // Asked, not killed: the segmenter then closes its session and removes its shared-memory
    // segments itself.
    if let Some(child) = segmenter.as_mut() {
        forward_sigterm(child.id());
        if tokio::time::timeout(Duration::from_secs(10), child.wait()).await.is_err() {
            tracing::warn!("the segmenter ignored SIGTERM for 10 s: killing it");
            let _ = child.start_kill();
            let _ = child.wait().await;
        }
    }
    anyhow::ensure!(
        learner_status.success(),
        "learner exited with {learner_status}; see {}",
        run_dir.join("logs/learner.log").display()
    );
    Ok(TrainOutcome { run_dir, last_progress, actor_restarts: restarts, learner_restarts })
}

/// What `promptpick train` itself exports: the supervisor's view of its children.
struct SupervisorMetrics {
    registry: prometheus::Registry,
    actor_restarts: prometheus::IntCounter,
    learner_restarts: prometheus::IntCounter,
    iteration: prometheus::IntGauge,
}

impl SupervisorMetrics {
    fn register() -> Result<Self, prometheus::Error> {
        let registry = prometheus::Registry::new();
        let m = Self {
            actor_restarts: prometheus::IntCounter::new(
                "promptpick_actor_restarts_total",
                "Actor processes restarted after they exited.",
            )?,
            learner_restarts: prometheus::IntCounter::new(
                "promptpick_learner_restarts_total",
                "Learner processes resumed after they died.",
            )?,
            iteration: prometheus::IntGauge::new(
                "promptpick_train_iteration",
                "Learner iteration last reported to the supervisor.",
            )?,
            registry,
        };
        m.registry.register(Box::new(m.actor_restarts.clone()))?;
        m.registry.register(Box::new(m.learner_restarts.clone()))?;
        m.registry.register(Box::new(m.iteration.clone()))?;
        Ok(m)
    }
}

fn progress_bar(iterations: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(iterations);
    let style = indicatif::ProgressStyle::with_template("{elapsed_precise} [{bar:30}] it {pos}/{len} {msg}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

/// One learner status sample: the progress bar, the supervisor's iteration gauge and the run's
/// last progress follow it (a malformed sample is skipped).
fn note_status(
    sample: &zenoh::sample::Sample,
    bar: Option<&indicatif::ProgressBar>,
    iteration: &prometheus::IntGauge,
    last_progress: &mut Option<LearnerProgress>,
) {
    if let Ok(p) = protocol::decode::<LearnerProgress>(&sample.payload().to_bytes()) {
        show_progress(bar, &p);
        iteration.set(p.iteration as i64);
        *last_progress = Some(p);
    }
}

fn show_progress(bar: Option<&indicatif::ProgressBar>, p: &LearnerProgress) {
    let msg = match p.stage {
        promptpick_common::protocol::Stage::Student => format!(
            "{:.0} steps/s · imitation loss {:.4} · β {:.2} · lifted {:.1}%",
            p.steps_per_second,
            p.losses.get("imitation_loss").copied().unwrap_or(f64::NAN),
            p.losses.get("beta").copied().unwrap_or(f64::NAN),
            100.0 * p.lifted_rate
        ),
        promptpick_common::protocol::Stage::Teacher => format!(
            "{:.0} steps/s · return {:.2} · lifted {:.1}% · goal {:.1}%",
            p.steps_per_second,
            p.mean_return,
            100.0 * p.lifted_rate,
            100.0 * p.goal_rate
        ),
    };
    match bar {
        Some(bar) => {
            bar.set_position(p.iteration);
            bar.set_message(msg);
        }
        None if p.iteration.is_multiple_of(10) => {
            tracing::info!(iteration = p.iteration, env_steps = p.env_steps, "{msg}")
        }
        None => {}
    }
}

/// `YYYYMMDD-HHMMSS` in UTC, from the civil-from-days algorithm (no time-zone database needed).
fn utc_stamp() -> String {
    let secs = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}{m:02}{d:02}-{:02}{:02}{:02}", rem / 3600, (rem % 3600) / 60, rem % 60)
}

/// The run directory's resolved config path.
pub fn config_path(run_dir: &Path) -> PathBuf {
    run_dir.join("config.toml")
}
