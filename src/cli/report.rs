//! `report`: Table I (Markdown + CSV) and training curves for a set of runs.
use std::path::PathBuf;

use clap::Args;
use promptpick::report::{ReportSpec, run_report};

use super::sim::{EvalBudgetArgs, SceneArg};

#[derive(Args, Debug)]
pub struct ReportCmd {
    /// Run directories (each with config.toml and policy.safetensors or student.safetensors).
    #[arg(long, num_args = 1.., required = true)]
    pub runs: Vec<PathBuf>,
    #[command(flatten)]
    pub budget: EvalBudgetArgs,
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// The halves of Table I to fill (comma-separated); the other cells show "–".
    #[arg(long, value_enum, value_delimiter = ',', default_values = ["tabletop", "bin"])]
    pub scenes: Vec<SceneArg>,
}

pub fn report_cmd(cmd: ReportCmd) -> anyhow::Result<()> {
    tch::set_num_threads(1);
    let spec = ReportSpec {
        runs: cmd.runs,
        episodes: cmd.budget.episodes,
        seeds: cmd.budget.seed_list(),
        envs: cmd.budget.envs,
        out: cmd.out,
        scenes: cmd.scenes.into_iter().map(Into::into).collect(),
    };
    run_report(&spec)?;
    print!("{}", std::fs::read_to_string(spec.out.join("report.md"))?);
    Ok(())
}
