//! `sim bench`, `sim scripted`, `sim render` and `eval`.

use std::path::PathBuf;
use std::sync::Arc;

use clap::{Args, Subcommand, ValueEnum};
use promptpick::eval::{EvalSpec, LoadedPolicy, TeacherEval, evaluate_traced, load_policy};
use promptpick::eval_student::{StudentEval, scaled_synthetic, with_loopback_segmenter};
use promptpick::eval_trace::EvalTrace;
use promptpick_actors::actor::head_start::MAX_HEAD_START_STEPS;
use promptpick_actors::camera::{CameraConfig, Renderer};
use promptpick_actors::geometry::SceneGeometry;
use promptpick_actors::objects::{self, ObjectSet, Split};
use promptpick_actors::sim::bench::{BenchObs, run_bench};
use promptpick_actors::sim::scripted::run_scripted;
use promptpick_actors::sim::{SceneKind, Shard, SimConfig};
use promptpick_segmenter::ServiceConfig;
use serde::Serialize;

use super::print_json;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SceneArg {
    Tabletop,
    Bin,
}

impl From<SceneArg> for SceneKind {
    fn from(s: SceneArg) -> Self {
        match s {
            SceneArg::Tabletop => SceneKind::Tabletop,
            SceneArg::Bin => SceneKind::Bin,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SplitArg {
    Train,
    Test,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Train => Split::Train,
            SplitArg::Test => Split::Test,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObsArg {
    Teacher,
    Student,
}

/// Scene options shared by the simulation commands.
#[derive(Args, Debug, Clone)]
pub struct SceneArgs {
    #[arg(long, value_enum, default_value = "tabletop")]
    pub scene: SceneArg,
    /// Objects per scene.
    #[arg(long, default_value_t = 1)]
    pub objects: usize,
    #[arg(long, value_enum, default_value = "train")]
    pub split: SplitArg,
    /// An objects file instead of the built-in set.
    #[arg(long)]
    pub objects_file: Option<PathBuf>,
    /// Physics rate override (Hz).
    #[arg(long)]
    pub physics_hz: Option<f32>,
}

impl SceneArgs {
    fn sim_config(&self) -> SimConfig {
        self.applied_to(SimConfig::default())
    }

    /// `base` (e.g. a run's dynamics and action scaling) with this scene, object count and split.
    pub(super) fn applied_to(&self, mut c: SimConfig) -> SimConfig {
        (c.scene, c.objects_per_env, c.split, c.object_filter) =
            (self.scene.into(), self.objects, self.split.into(), None);
        if let Some(hz) = self.physics_hz {
            c.physics_hz = hz;
        }
        c
    }

    pub(super) fn object_set(&self) -> anyhow::Result<Arc<ObjectSet>> {
        Ok(Arc::new(objects::load_or_builtin(self.objects_file.as_deref())?))
    }
}

#[derive(Subcommand, Debug)]
pub enum SimCmd {
    /// Steps a shard with random actions on one core and reports throughput.
    Bench {
        #[command(flatten)]
        scene: SceneArgs,
        #[arg(long, default_value_t = 16)]
        envs: usize,
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
        #[arg(long, value_enum, default_value = "teacher")]
        obs: ObsArg,
        #[arg(long)]
        json: bool,
    },
    /// Runs the scripted privileged grasp on every object of a split (the physics feasibility check).
    Scripted {
        #[command(flatten)]
        scene: SceneArgs,
        #[arg(long, default_value_t = 4)]
        episodes_per_object: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        json: bool,
    },
    /// Writes colour, depth and instance ids of one scene side by side, with the prompt box.
    Render {
        #[command(flatten)]
        scene: SceneArgs,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
        /// Image width and height of the camera.
        #[arg(long, default_value_t = 160)]
        width: usize,
        #[arg(long, default_value_t = 120)]
        height: usize,
    },
}

/// How much an evaluation plays: `eval` and `report` share these flags.
#[derive(Args, Debug)]
pub struct EvalBudgetArgs {
    /// Episodes per seed (for `report`: per seed and cell).
    #[arg(long, default_value_t = 500)]
    pub episodes: usize,
    /// First seed; `--seeds N` seeds follow it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[arg(long, default_value_t = 3)]
    pub seeds: usize,
    #[arg(long, default_value_t = 25)]
    pub envs: usize,
}

impl EvalBudgetArgs {
    /// `seed, seed + 1, …` (`seeds` of them).
    pub fn seed_list(&self) -> Vec<u64> {
        (0..self.seeds as u64).map(|k| self.seed + k).collect()
    }
}

#[derive(Args, Debug)]
pub struct EvalCmd {
    /// A teacher or student weights file (policy.safetensors, student.safetensors) or a learner
    /// checkpoint of either stage. Students run with the segmentation service (synthetic backend)
    /// in the loop.
    #[arg(long)]
    pub policy: PathBuf,
    #[command(flatten)]
    pub scene: SceneArgs,
    #[command(flatten)]
    pub budget: EvalBudgetArgs,
    /// Students: multiply the synthetic segmenter's miss rates (visible and occluded) by this
    /// (the robustness sweep; 1 = the calibrated defaults of docs/segmenter.md).
    #[arg(long, default_value_t = 1.0)]
    pub miss_scale: f64,
    /// Students: multiply the synthetic segmenter's switch-to-a-neighbour rates by this.
    #[arg(long, default_value_t = 1.0)]
    pub switch_scale: f64,
    #[command(flatten)]
    pub settings: TrainedSettingsArgs,
    /// Diagnostic, not the task's result: begin every episode after this many control steps of
    /// the scripted grasp (stopping once it has closed the hand), as training's `[head_start]`
    /// does for some episodes. 0 (default) starts at the reset.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=i64::from(MAX_HEAD_START_STEPS)))]
    pub head_start_steps: u32,
    /// Writes every policy step of the first seed's episodes to this CSV: grasp point against
    /// the target, fingertip distance, lift, servo targets, action, end reason (docs/metrics.md).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn sim_cmd(cmd: SimCmd) -> anyhow::Result<()> {
    match cmd {
        SimCmd::Bench { scene, envs, seconds, obs, json } => {
            tch::set_num_threads(1);
            let obs = match obs {
                ObsArg::Teacher => BenchObs::Teacher,
                ObsArg::Student => BenchObs::Student,
            };
            let report = run_bench(&scene.sim_config(), scene.object_set()?, envs, seconds, obs)?;
            let render_ms = match obs {
                BenchObs::Student => Some(render_ms_per_frame(&scene, envs)?),
                BenchObs::Teacher => None,
            };
            #[derive(Serialize)]
            struct Out<'a> {
                #[serde(flatten)]
                report: &'a promptpick_actors::sim::bench::BenchReport,
                render_ms_per_frame: Option<f64>,
            }
            let out = Out { report: &report, render_ms_per_frame: render_ms };
            if !json {
                eprintln!(
                    "{:.0} control steps/s at {} Hz physics ({} envs)",
                    report.control_steps_per_s, report.physics_hz, envs
                );
            }
            print_json(&out)
        }
        SimCmd::Scripted { scene, episodes_per_object, seed, json } => {
            let report = run_scripted(&scene.sim_config(), scene.object_set()?, episodes_per_object, seed)?;
            if !json {
                for o in &report.per_object {
                    eprintln!("{:<28} lifted {}/{}  goal {}/{}", o.name, o.lifted, o.episodes, o.goal, o.episodes);
                }
                eprintln!("lifted_rate {:.3} goal_rate {:.3}", report.lifted_rate, report.goal_rate);
            }
            print_json(&report)
        }
        SimCmd::Render { scene, seed, out, width, height } => {
            let shard = Shard::new(&scene.sim_config(), scene.object_set()?, 1, seed)?;
            let camera = CameraConfig { width, height, ..CameraConfig::default() };
            let mut renderer = Renderer::new(&camera)?;
            let mut frame = renderer.new_frame();
            let mut geometry = SceneGeometry::default();
            let prompt = promptpick_actors::view::view_env(&shard, 0, &mut renderer, &mut geometry, &mut frame);
            promptpick_actors::camera::png::write_triptych(&out, &frame, prompt)?;
            eprintln!(
                "wrote {} (target: {})",
                out.display(),
                shard.object_names(0).get(shard.target_object(0)).unwrap_or(&"?")
            );
            Ok(())
        }
    }
}

/// Mean render time of the student camera over the envs of a fresh shard (default resolution).
fn render_ms_per_frame(scene: &SceneArgs, envs: usize) -> anyhow::Result<f64> {
    let shard = Shard::new(&scene.sim_config(), scene.object_set()?, envs.max(1), 7)?;
    let mut renderer = Renderer::new(&CameraConfig::default())?;
    let mut frame = renderer.new_frame();
    let mut geometry = SceneGeometry::default();
    let frames = 2000usize;
    let started = std::time::Instant::now();
    for i in 0..frames {
        shard.scene_geometry(i % shard.num_envs(), &mut geometry);
        renderer.render(&geometry, &mut frame);
    }
    Ok(started.elapsed().as_secs_f64() * 1e3 / frames as f64)
}

/// Where a policy's simulation settings come from when it is evaluated.
#[derive(Args, Debug)]
pub struct TrainedSettingsArgs {
    /// The run config whose simulation settings (action scaling, hand, solver, rewards), camera
    /// and segmenter the policy was trained with. Default: the `config.toml` beside the policy
    /// file or one folder up (a run directory).
    #[arg(long, conflicts_with = "builtin_settings")]
    pub run_config: Option<PathBuf>,
    /// Evaluate under the built-in default settings when no run config is beside the policy.
    /// Without this flag that is an error: a policy run at another arm speed than it was trained
    /// at moves wrongly and scores near zero, which reads like a bad policy.
    #[arg(long)]
    pub builtin_settings: bool,
}

/// The settings an evaluation ran under: the simulation, camera and segmenter settings, and where
/// they came from (a run config's path, or "built-in" where `--builtin-settings` allowed them).
pub(super) struct TrainedSettings {
    pub sim: SimConfig,
    pub camera: CameraConfig,
    pub segmenter: ServiceConfig,
    pub source: String,
}

/// The simulation, camera and segmenter settings `policy` was trained with: its run config's, or
/// the built-in defaults where the caller asked for them; saying on stderr where they came from.
pub(super) fn trained_settings(
    policy: &std::path::Path,
    args: &TrainedSettingsArgs,
) -> anyhow::Result<TrainedSettings> {
    match promptpick::eval::trained_run_config(policy, args.run_config.as_deref())? {
        Some((run, path)) => {
            eprintln!("simulation, camera and segmenter settings from {}", path.display());
            Ok(TrainedSettings {
                sim: run.sim,
                camera: run.camera,
                segmenter: run.segmenter,
                source: path.display().to_string(),
            })
        }
        None if args.builtin_settings => {
            eprintln!("no run config beside {}: built-in settings (--builtin-settings)", policy.display());
            Ok(TrainedSettings {
                sim: SimConfig::default(),
                camera: CameraConfig::default(),
                segmenter: ServiceConfig::default(),
                source: "built-in".into(),
            })
        }
        None => anyhow::bail!(
            "no run config beside {} (looked for config.toml in its folder and the one above): the settings it \
             was trained with (sim.arm_speed, sim.ema_alpha, …) decide how its actions move the arm; pass \
             --run-config FILE, or --builtin-settings to evaluate under the built-in defaults",
            policy.display()
        ),
    }
}

pub fn eval_cmd(cmd: EvalCmd) -> anyhow::Result<()> {
    tch::set_num_threads(1);
    let policy = load_policy(&cmd.policy)?;
    let TrainedSettings { sim, camera, segmenter, source } = trained_settings(&cmd.policy, &cmd.settings)?;
    let spec = EvalSpec {
        sim: cmd.scene.applied_to(sim),
        objects: cmd.scene.object_set()?,
        episodes: cmd.budget.episodes,
        seeds: cmd.budget.seed_list(),
        num_envs: cmd.budget.envs,
        head_start_steps: cmd.head_start_steps,
    };
    let trace = cmd.trace.as_deref().map(EvalTrace::create).transpose()?;
    let mut report = match &policy {
        LoadedPolicy::Teacher(net) => evaluate_traced(&mut TeacherEval::new(net), &spec, trace)?,
        LoadedPolicy::Student(net) => {
            anyhow::ensure!(
                [cmd.miss_scale, cmd.switch_scale].iter().all(|x| x.is_finite() && *x >= 0.0),
                "--miss-scale and --switch-scale must be finite and ≥ 0"
            );
            // The run's camera (resolution, pose) and segmenter settings, as the student was trained.
            let run_service = ServiceConfig { run: "eval-student".into(), metrics_addr: None, ..segmenter };
            let service = scaled_synthetic(&run_service, cmd.miss_scale, cmd.switch_scale);
            with_loopback_segmenter(service, |segment| {
                evaluate_traced(&mut StudentEval::new(net, &camera, segment), &spec, trace)
            })?
        }
    };
    if !cmd.json {
        for o in &report.per_object {
            eprintln!("{:<28} {:>4} episodes  lifted {:.2}  goal {:.2}", o.name, o.episodes, o.lifted, o.goal);
        }
        eprintln!(
            "lifted {:.3} ± {:.3}  goal {:.3} ± {:.3}  ({} episodes)",
            report.lifted, report.lifted_std, report.goal, report.goal_std, report.episodes
        );
    }
    report.settings_from = Some(source);
    print_json(&report)
}
