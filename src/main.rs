//! The `promptpick` binary: parses the command line, sets up tracing, calls the chosen role.
mod cli;

use clap::Parser;
use cli::{Cli, Command};

fn main() -> std::process::ExitCode {
    // Dropped when `main` returns, before the statics' finalisers run: it shuts Zenoh's runtimes
    // (their rx/tx threads) down. A thread still tearing a transport down at that moment aborts
    // the process either way (a finished run seen as a failed exit status), so `train` closes its
    // embedded router before it stops any child still linked to it (`cluster::train`).
    let _zenoh_runtimes = zenoh_runtime::ZRuntimePoolGuard;
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn")),
        )
        .with_writer(std::io::stderr)
        // Child processes log to files: no colour codes there.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    // Zenoh needs a multi-thread runtime; simulation commands do not use it.
    let runtime = || tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build();
    match cli.command {
        Command::Train(c) => runtime()?.block_on(cli::roles::train_cmd(c)),
        Command::Learner(c) => runtime()?.block_on(cli::roles::learner_cmd(c)),
        Command::Actor(c) => runtime()?.block_on(cli::roles::actor_cmd(c)),
        Command::Router(c) => runtime()?.block_on(cli::roles::router_cmd(c)),
        Command::Sim(c) => cli::sim::sim_cmd(c),
        Command::Eval(c) => cli::sim::eval_cmd(c),
        Command::Bench(c) => cli::bench::bench_cmd(c),
        Command::Segmenter(c) => runtime()?.block_on(cli::segmenter::segmenter_cmd(c)),
        Command::Report(c) => cli::report::report_cmd(c),
        Command::Study(c) => cli::study::study_cmd(c),
        Command::Policy(c) => runtime()?.block_on(cli::policy::policy_cmd(c)),
        Command::Config { preset, overrides } => {
            print!("{}", promptpick::run_config::RunConfig::resolve(&preset, &overrides)?.to_toml()?);
            Ok(())
        }
    }
}
