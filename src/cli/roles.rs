//! `train`, `learner`, `actor`, `router`: the cluster roles.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use promptpick::cluster::{TrainArgs, config_path, train};
use promptpick::roles::{actor_config, client_transport, distill_actor_config, distill_learner_config, learner_config};
use promptpick::run_config::RunConfig;
use promptpick::student_stage::Stage;
use promptpick_common::session::{SessionMode, TransportConfig, open_session};
use tokio::sync::watch;
use tracing::Instrument;

#[derive(Args, Debug)]
pub struct TrainCmd {
    /// Built-in preset (smoke, reach, tabletop-1, tabletop, bin) or a TOML file.
    #[arg(long, default_value = "tabletop-1")]
    pub preset: String,
    /// Override a config key, e.g. `--set cluster.actors=4` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Run directory (default runs/<run-id>).
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue the run in this directory from its newest valid checkpoint; `--set` overrides
    /// are written into its config.toml first (e.g. a longer `budget.max_wall_seconds`).
    #[arg(long, conflicts_with_all = ["preset", "run_dir"])]
    pub resume: Option<PathBuf>,
    /// /metrics of this process; children get the next ports (port 0: free ones).
    #[arg(long)]
    pub metrics_addr: Option<SocketAddr>,
    /// No progress bar (logs instead).
    #[arg(long)]
    pub no_progress: bool,
}

#[derive(Args, Debug)]
pub struct LearnerCmd {
    /// Run directory holding config.toml (checkpoints and logs go there).
    #[arg(long)]
    pub run_dir: PathBuf,
    /// Router endpoint, e.g. tcp/10.0.0.1:7447.
    #[arg(long)]
    pub connect: String,
    #[arg(long)]
    pub metrics_addr: Option<SocketAddr>,
    #[arg(long)]
    pub resume: bool,
}

#[derive(Args, Debug)]
pub struct ActorCmd {
    /// Run directory (or any directory) holding the run's config.toml.
    #[arg(long, required_unless_present = "config")]
    pub run_dir: Option<PathBuf>,
    /// The run's resolved config file (multi-node: copy it to each host).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Unique actor id within the run.
    #[arg(long)]
    pub actor_id: String,
    /// Seeds this actor's simulation stream; distinct per actor.
    #[arg(long, default_value_t = 0)]
    pub index: usize,
    #[arg(long)]
    pub connect: String,
    #[arg(long)]
    pub metrics_addr: Option<SocketAddr>,
}

#[derive(Args, Debug)]
pub struct RouterCmd {
    /// Endpoint to listen on, e.g. tcp/0.0.0.0:7447.
    #[arg(long, default_value = "tcp/0.0.0.0:7447")]
    pub listen: String,
    /// /metrics of the router process (up-time and liveness for scrapers).
    #[arg(long)]
    pub metrics_addr: Option<SocketAddr>,
}

/// A shutdown signal that turns true on SIGINT or SIGTERM.
pub fn shutdown_on_signals() -> watch::Receiver<bool> {
    let (tx, rx) = watch::channel(false);
    tokio::spawn(async move {
        let ctrl_c = tokio::signal::ctrl_c();
        let mut term = match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(t) => t,
            Err(_) => {
                let _ = ctrl_c.await;
                let _ = tx.send(true);
                return;
            }
        };
        tokio::select! {
            _ = ctrl_c => {}
            _ = term.recv() => {}
        }
        let _ = tx.send(true);
    });
    rx
}

pub async fn train_cmd(cmd: TrainCmd) -> anyhow::Result<()> {
    let args = TrainArgs {
        preset: cmd.preset,
        overrides: cmd.overrides,
        run_dir: cmd.run_dir,
        resume: cmd.resume,
        metrics_addr: cmd.metrics_addr,
        progress_bar: !cmd.no_progress && std::io::IsTerminal::is_terminal(&std::io::stderr()),
    };
    let outcome = train(args, shutdown_on_signals()).await?;
    let p = outcome.last_progress;
    tracing::info!(
        dir = %outcome.run_dir.display(),
        iterations = p.as_ref().map(|p| p.iteration).unwrap_or(0),
        env_steps = p.as_ref().map(|p| p.env_steps).unwrap_or(0),
        actor_restarts = outcome.actor_restarts,
        learner_restarts = outcome.learner_restarts,
        "run finished"
    );
    println!("run directory: {}", outcome.run_dir.display());
    Ok(())
}

pub async fn learner_cmd(cmd: LearnerCmd) -> anyhow::Result<()> {
    let run = RunConfig::load(&config_path(&cmd.run_dir))?;
    if run.stage == Stage::Student {
        let config = distill_learner_config(&run, &cmd.run_dir, cmd.resume, client_transport(&cmd.connect));
        let span = tracing::info_span!("learner", run = %run.run_id, stage = "student");
        let records = promptpick_learner::distill_role::run(config, shutdown_on_signals()).instrument(span).await?;
        tracing::info!(updates = records.len(), loss = records.last().map(|r| r.stats.loss), "student stage finished");
        return Ok(());
    }
    let config = learner_config(&run, &cmd.run_dir, cmd.resume, client_transport(&cmd.connect), cmd.metrics_addr)?;
    let span = tracing::info_span!("learner", run = %run.run_id);
    promptpick_learner::role::run(config, shutdown_on_signals()).instrument(span).await
}

pub async fn actor_cmd(cmd: ActorCmd) -> anyhow::Result<()> {
    let path = match (&cmd.config, &cmd.run_dir) {
        (Some(c), _) => c.clone(),
        (None, Some(d)) => config_path(d),
        (None, None) => anyhow::bail!("give --run-dir or --config"),
    };
    let run = RunConfig::load(&path)?;
    if run.stage == Stage::Student {
        let config = distill_actor_config(&run, &cmd.actor_id, cmd.index, client_transport(&cmd.connect))?;
        let span = tracing::info_span!("actor", run = %run.run_id, actor = %cmd.actor_id, stage = "student");
        return promptpick_actors::actor::distill_run::run(config, shutdown_on_signals()).instrument(span).await;
    }
    let config = actor_config(&run, &cmd.actor_id, cmd.index, client_transport(&cmd.connect), cmd.metrics_addr);
    let span = tracing::info_span!("actor", run = %run.run_id, actor = %cmd.actor_id);
    promptpick_actors::actor::run(config, shutdown_on_signals()).instrument(span).await
}

pub async fn router_cmd(cmd: RouterCmd) -> anyhow::Result<()> {
    let transport = TransportConfig {
        mode: SessionMode::Router,
        connect: vec![],
        listen: vec![cmd.listen.clone()],
        ..TransportConfig::default()
    };
    let _session = open_session(&transport).await.context("starting the router")?;
    tracing::info!(listen = %cmd.listen, "router up; Ctrl-C to stop");
    if let Some(addr) = cmd.metrics_addr {
        let registry = prometheus::Registry::new();
        let up = prometheus::IntGauge::new("promptpick_router_up", "1 while the router runs.")?;
        registry.register(Box::new(up.clone()))?;
        up.set(1);
        let (bound, _task) = promptpick_common::metrics::serve_metrics(addr, registry).await?;
        tracing::info!(%bound, "router metrics");
    }
    let mut shutdown = shutdown_on_signals();
    let _ = shutdown.wait_for(|s| *s).await;
    Ok(())
}
