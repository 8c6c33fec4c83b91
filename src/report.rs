//! `promptpick report`: the paper's Table I for a set of runs — lifted and goal rates (mean ± std
//! over seeds) on tabletop (1 object) and bin (3 objects), training and held-out objects — as
//! Markdown and CSV, and a PNG of each run's training curve. Every cell is an `eval` of the run's
//! final policy (`policy.safetensors` or `student.safetensors`) with the run's own simulation
//! settings; students run with the segmentation service in the loop. Cells are kept in
//! `<out>/cells/` and reused while the policy file and the budget are unchanged (`report_cache`).
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use promptpick_actors::objects::ObjectSet;
use promptpick_actors::objects::Split;
use promptpick_actors::sim::SceneKind;
use promptpick_learner::logging::plot::{Series, write_line_plot};
use promptpick_segmenter::ServiceConfig;

use crate::eval::{EvalReport, EvalSpec, LoadedPolicy, TeacherEval, evaluate, load_policy};
use crate::eval_student::{StudentEval, with_loopback_segmenter};
use crate::report_cache::{CellCache, CellKey};
use crate::run_config::RunConfig;

/// The four cells of a row: (scene, objects per scene, split).
pub const CELLS: [(SceneKind, usize, Split); 4] = [
    (SceneKind::Tabletop, 1, Split::Train),
    (SceneKind::Tabletop, 1, Split::Test),
    (SceneKind::Bin, 3, Split::Train),
    (SceneKind::Bin, 3, Split::Test),
];

#[derive(Debug, Clone)]
pub struct ReportSpec {
    pub runs: Vec<PathBuf>,
    /// Episodes per seed and cell.
    pub episodes: usize,
    pub seeds: Vec<u64>,
    pub envs: usize,
    pub out: PathBuf,
    /// The halves of the table to fill (the other cells show "–"): a tabletop-1 run needs no bin
    /// evaluation to be compared with its peers on the tabletop.
    pub scenes: Vec<SceneKind>,
}

#[derive(Debug)]
pub struct ReportRow {
    pub run: String,
    pub policy: PathBuf,
    /// One per entry of [`CELLS`]; `None` where the cell's scene was not asked for.
    pub cells: Vec<Option<EvalReport>>,
}

fn policy_file(run: &Path) -> anyhow::Result<PathBuf> {
    ["student.safetensors", "policy.safetensors"]
        .iter()
        .map(|f| run.join(f))
        .find(|p| p.exists())
        .with_context(|| format!("{}: no policy.safetensors or student.safetensors", run.display()))
}

fn run_name(run: &Path) -> String {
    run.file_name().map_or_else(|| run.display().to_string(), |n| n.to_string_lossy().into_owned())
}

fn evaluate_run(run: &Path, spec: &ReportSpec, objects: &Arc<ObjectSet>) -> anyhow::Result<ReportRow> {
    let config = RunConfig::load(&run.join("config.toml"))?;
    let path = policy_file(run)?;
    let name = run_name(run);
    let cache = CellCache::new(&spec.out);
    let key = CellKey::new(&path, spec.episodes, &spec.seeds, spec.envs)?;
    let mut cells: Vec<Option<EvalReport>> =
        CELLS.iter().map(|&c| if spec.scenes.contains(&c.0) { cache.get(&name, c, &key) } else { None }).collect();
    let wanted: Vec<usize> = (0..CELLS.len()).filter(|&i| spec.scenes.contains(&CELLS[i].0)).collect();
    let missing: Vec<usize> = wanted.iter().copied().filter(|&i| cells[i].is_none()).collect();
    if missing.is_empty() {
        return Ok(ReportRow { run: name, policy: path, cells });
    }
    tracing::info!(run = %name, cells = missing.len(), reused = wanted.len() - missing.len(), "evaluating");
    let spec_for = |(scene, count, split): (SceneKind, usize, Split)| {
        let mut sim = config.sim.clone();
        (sim.scene, sim.objects_per_env, sim.split, sim.object_filter) = (scene, count, split, None);
        EvalSpec {
            sim,
            objects: objects.clone(),
            episodes: spec.episodes,
            seeds: spec.seeds.clone(),
            num_envs: spec.envs,
            head_start_steps: 0,
        }
    };
    // Each cell is stored as soon as it is done, so an interrupted report loses at most one.
    let mut store = |i: usize, report: EvalReport| -> anyhow::Result<()> {
        cache.put(&name, CELLS[i], &key, &report)?;
        cells[i] = Some(report);
        Ok(())
    };
    match load_policy(&path)? {
        LoadedPolicy::Teacher(net) => {
            for &i in &missing {
                store(i, evaluate(&mut TeacherEval::new(&net), &spec_for(CELLS[i]))?)?;
            }
        }
        LoadedPolicy::Student(net) => {
            // A fresh service per cell, as `promptpick eval` has: the cell's masks are then those
            // of the `eval` command for the same cell (see `StudentEval`).
            let service = ServiceConfig {
                run: format!("report-{}", config.run_id),
                metrics_addr: None,
                ..config.segmenter.clone()
            };
            for &i in &missing {
                let report = with_loopback_segmenter(service.clone(), |segment| {
                    evaluate(&mut StudentEval::new(&net, &config.camera, segment), &spec_for(CELLS[i]))
                })?;
                store(i, report)?;
            }
        }
    }
    Ok(ReportRow { run: name, policy: path, cells })
}

/// One column of a training-curve CSV (`metrics.csv` or `distill.csv`) against another.
fn curve(csv: &str, x: &str, y: &str) -> Vec<(f64, f64)> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let (Some(xi), Some(yi)) = (header.iter().position(|h| *h == x), header.iter().position(|h| *h == y)) else {
        return Vec::new();
    };
    lines
        .filter_map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            Some((v.get(xi)?.parse::<f64>().ok()?, v.get(yi)?.parse::<f64>().ok()?))
        })
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .collect()
}

fn write_curves(run: &Path, name: &str, out: &Path) -> anyhow::Result<Option<PathBuf>> {
    let png = out.join(format!("{name}_curve.png"));
    if let Ok(csv) = std::fs::read_to_string(run.join("metrics.csv")) {
        let series = [
            Series { label: "lifted rate", points: curve(&csv, "env_steps", "lifted_rate") },
            Series { label: "goal rate", points: curve(&csv, "env_steps", "goal_rate") },
        ];
        write_line_plot(&png, &format!("{name}: success while training"), "env steps", &series)?;
        return Ok(Some(png));
    }
    if let Ok(csv) = std::fs::read_to_string(run.join("distill.csv")) {
        let series = [Series { label: "imitation loss", points: curve(&csv, "version", "loss") }];
        write_line_plot(&png, &format!("{name}: DAgger"), "weights version", &series)?;
        return Ok(Some(png));
    }
    Ok(None)
}

/// Evaluates every run and writes `report.md`, `report.csv` and the curves into `spec.out`.
pub fn run_report(spec: &ReportSpec) -> anyhow::Result<Vec<ReportRow>> {
    anyhow::ensure!(!spec.runs.is_empty(), "--runs names no run directory");
    anyhow::ensure!(
        !spec.seeds.is_empty() && spec.episodes > 0 && spec.envs > 0,
        "seeds, episodes and envs must be positive"
    );
    anyhow::ensure!(!spec.scenes.is_empty(), "--scenes names no scene");
    let objects = Arc::new(promptpick_actors::objects::load_builtin());
    std::fs::create_dir_all(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;
    let rows = spec.runs.iter().map(|r| evaluate_run(r, spec, &objects)).collect::<anyhow::Result<Vec<_>>>()?;
    let cell = |r: &Option<EvalReport>| match r {
        Some(r) => format!(
            "{:.1} ± {:.1} / {:.1} ± {:.1}",
            100.0 * r.lifted,
            100.0 * r.lifted_std,
            100.0 * r.goal,
            100.0 * r.goal_std
        ),
        None => "–".to_owned(),
    };
    let mut md = format!(
        "Lifted / goal rate in % (mean ± std over seeds {:?}, {} episodes per seed and cell).\n\n\
         | run | tabletop, train | tabletop, held-out | bin ×3, train | bin ×3, held-out |\n|---|---|---|---|---|\n",
        spec.seeds, spec.episodes
    );
    let mut csv = String::from("run,policy,scene,objects,split,episodes,lifted,lifted_std,goal,goal_std\n");
    for row in &rows {
        writeln!(md, "| {} | {} |", row.run, row.cells.iter().map(cell).collect::<Vec<_>>().join(" | "))?;
        for ((scene, count, split), r) in CELLS.iter().zip(&row.cells).filter_map(|(c, r)| Some((c, r.as_ref()?))) {
            writeln!(
                csv,
                "{},{},{scene:?},{count},{split:?},{},{},{},{},{}",
                row.run,
                row.policy.display(),
                r.episodes,
                r.lifted,
                r.lifted_std,
                r.goal,
                r.goal_std
            )?;
        }
    }
    for (run, row) in spec.runs.iter().zip(&rows) {
        if let Some(png) = write_curves(run, &row.run, &spec.out)? {
            writeln!(
                md,
                "\n![{}]({})",
                row.run,
                png.file_name().map_or_else(String::new, |f| f.to_string_lossy().into_owned())
            )?;
        }
    }
    std::fs::write(spec.out.join("report.md"), md).context("writing report.md")?;
    std::fs::write(spec.out.join("report.csv"), csv).context("writing report.csv")?;
    Ok(rows)
}
