//! `study context`: the student's imitation loss against its context length; `study
//! robustness`: its success as the segmenter's errors grow (issue 5).
use std::path::PathBuf;

use clap::Subcommand;
use promptpick::context_study::{ContextStudySpec, run_context_study};
use promptpick::eval::{EvalSpec, LoadedPolicy, load_policy};
use promptpick::robustness_study::{RobustnessSpec, run_robustness_study};
use promptpick_common::models::MemoryKind;
use promptpick_segmenter::ServiceConfig;

use super::bench::parse_memory;
use super::sim::{EvalBudgetArgs, SceneArgs, TrainedSettings, TrainedSettingsArgs, trained_settings};

#[derive(Subcommand, Debug)]
pub enum StudyCmd {
    /// Train one student per context length on one teacher-collected data set and score each on
    /// the same held-out windows; writes context_study.{csv,md,png} into --out.
    Context {
        /// The frozen teacher's policy file; its run config (beside it, or --run-config) gives the
        /// simulation settings it acts under.
        #[arg(long)]
        teacher: PathBuf,
        #[command(flatten)]
        settings: TrainedSettingsArgs,
        #[arg(long, default_value = "transformer", value_parser = parse_memory)]
        memory: MemoryKind,
        /// Context lengths, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "1,2,4,8,16,32")]
        contexts: Vec<i64>,
        #[arg(long, default_value_t = 8)]
        envs: usize,
        /// Collection steps per env.
        #[arg(long, default_value_t = 300)]
        steps: usize,
        #[arg(long, default_value_t = 0.2)]
        held_out: f64,
        /// DAgger updates per student.
        #[arg(long, default_value_t = 20)]
        updates: usize,
        #[arg(long, default_value_t = 256)]
        points: i64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value = "docs/context_study")]
        out: PathBuf,
    },
    /// Evaluate a student as the synthetic segmenter's miss and switch rates are scaled up (a
    /// perfect segmenter, then each rate swept with the other at its calibrated value); writes
    /// robustness.{csv,md,png} into --out.
    Robustness {
        /// A student weights file or checkpoint; its run config (beside it, or --run-config) gives
        /// the simulation, camera and segmenter settings.
        #[arg(long)]
        policy: PathBuf,
        #[command(flatten)]
        settings: TrainedSettingsArgs,
        #[command(flatten)]
        scene: SceneArgs,
        #[command(flatten)]
        budget: EvalBudgetArgs,
        /// Multipliers of the miss rates, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2,4,8")]
        miss_scales: Vec<f64>,
        /// Multipliers of the switch rates, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0,1,2,4,8")]
        switch_scales: Vec<f64>,
        #[arg(long, default_value = "docs/robustness")]
        out: PathBuf,
    },
}

pub fn study_cmd(cmd: StudyCmd) -> anyhow::Result<()> {
    match cmd {
        StudyCmd::Context {
            teacher,
            settings,
            memory,
            contexts,
            envs,
            steps,
            held_out,
            updates,
            points,
            seed,
            out,
        } => {
            let teacher_sim = trained_settings(&teacher, &settings)?.sim;
            let spec =
                ContextStudySpec { teacher, memory, contexts, envs, steps, held_out, updates, points, seed, out };
            let rows = run_context_study(&spec, &teacher_sim)?;
            for r in &rows {
                println!(
                    "context {:>3}: training loss {:.4}, held-out loss {:.4} ({:.0} s)",
                    r.context, r.train_loss, r.held_out_loss, r.seconds
                );
            }
            println!("wrote {}/context_study.{{csv,md,png}}", spec.out.display());
            Ok(())
        }
        StudyCmd::Robustness { policy, settings, scene, budget, miss_scales, switch_scales, out } => {
            tch::set_num_threads(1);
            let LoadedPolicy::Student(net) = load_policy(&policy)? else {
                anyhow::bail!("{}: the robustness study needs a student (a teacher sees no masks)", policy.display());
            };
            let TrainedSettings { sim: base, camera, segmenter, .. } = trained_settings(&policy, &settings)?;
            let eval = EvalSpec {
                sim: scene.applied_to(base),
                objects: scene.object_set()?,
                episodes: budget.episodes,
                seeds: budget.seed_list(),
                num_envs: budget.envs,
                head_start_steps: 0,
            };
            let service = ServiceConfig { run: "robustness".into(), metrics_addr: None, ..segmenter };
            let spec = RobustnessSpec { eval, camera, service, miss_scales, switch_scales, policy, out };
            run_robustness_study(&net, &spec)?;
            println!("wrote {}/robustness.{{csv,md,png}}", spec.out.display());
            Ok(())
        }
    }
}
