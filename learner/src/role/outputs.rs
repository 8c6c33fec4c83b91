//! The files a run leaves in its directory besides checkpoints: one metrics.csv row and one
//! TensorBoard event per iteration, objects.csv's per-object rates per checkpoint, and PNG plots
//! of return and success rates.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::logging::{
    EventWriter, MetricsCsv, ObjectCounts, ObjectCsv, Series, read_metrics_csv, roll_back, write_line_plot,
};

/// metrics.csv columns, in order. `term_*` are mean per-episode weighted reward terms.
pub const COLUMNS: &[&str] = &[
    "iteration",
    "version",
    "env_steps",
    "wall_seconds",
    "steps_per_second",
    "episodes",
    "mean_return",
    "mean_length",
    "lifted_rate",
    "goal_rate",
    "term_alive",
    "term_grab",
    "term_lift",
    "term_reach_goal",
    "term_goal_bonus",
    "policy_loss",
    "value_loss",
    "entropy",
    "kl",
    "learning_rate",
    "clip_fraction",
    "grad_norm",
    "update_seconds",
    "live_actors",
    "mean_policy_lag",
    "chunks_dropped",
    "end_time_out",
    "end_arm_contact",
    "end_support_contact",
    "end_simulation_fault",
    "demo_loss",
    "demo_weight",
    "head_start_share",
    "head_start_lifted_rate",
];

pub struct RunOutputs {
    dir: PathBuf,
    csv: MetricsCsv,
    objects: ObjectCsv,
    events: EventWriter,
}

impl RunOutputs {
    pub fn open(run_dir: &Path) -> anyhow::Result<Self> {
        std::fs::create_dir_all(run_dir)?;
        let csv = MetricsCsv::open(&run_dir.join("metrics.csv"), COLUMNS)?;
        let objects = ObjectCsv::open(&run_dir.join("objects.csv"))?;
        let events = EventWriter::create(&run_dir.join("tb"), "promptpick")?;
        Ok(Self { dir: run_dir.to_path_buf(), csv, objects, events })
    }

    /// `(env_steps, wall_seconds)` at `iteration`, the checkpoint a run resumes from, so its axes
    /// continue where that checkpoint left them: metrics.csv and objects.csv are first rolled back
    /// to it (`roll_back`: rows written after the checkpoint by a learner that was then killed
    /// describe updates the resumed run does again), then metrics.csv's last row gives the offsets.
    pub fn resume_offsets(run_dir: &Path, iteration: u64) -> anyhow::Result<(u64, f64)> {
        roll_back(&run_dir.join("objects.csv"), iteration)?;
        let path = run_dir.join("metrics.csv");
        roll_back(&path, iteration)?;
        let Ok((cols, rows)) = read_metrics_csv(&path) else { return Ok((0, 0.0)) };
        let col = |name: &str| cols.iter().position(|c| c == name);
        match (rows.last(), col("env_steps"), col("wall_seconds")) {
            (Some(r), Some(s), Some(w)) => {
                Ok((r.get(s).copied().unwrap_or(0.0) as u64, r.get(w).copied().unwrap_or(0.0)))
            }
            _ => Ok((0, 0.0)),
        }
    }

    pub fn append(&mut self, row: &[f64]) -> anyhow::Result<()> {
        self.csv.append(row)?;
        let step = row[2] as i64; // env_steps: TensorBoard's x axis
        let scalars: Vec<(&str, f64)> =
            COLUMNS.iter().zip(row).skip(3).filter(|(_, v)| v.is_finite()).map(|(k, v)| (*k, *v)).collect();
        self.events.add_scalars(step, &scalars)?;
        self.events.flush()?;
        Ok(())
    }

    /// Appends a block of per-object rates to objects.csv (`crate::logging::object_rates`).
    pub fn append_object_block(
        &mut self,
        iteration: u64,
        env_steps: u64,
        wall_seconds: f64,
        block: &BTreeMap<String, ObjectCounts>,
    ) -> anyhow::Result<()> {
        Ok(self.objects.append_block(iteration, env_steps, wall_seconds, block)?)
    }

    /// Writes plots/return.png and plots/success.png from metrics.csv.
    pub fn write_plots(&self) -> anyhow::Result<()> {
        let (cols, rows) = read_metrics_csv(&self.dir.join("metrics.csv"))?;
        let col = |name: &str| cols.iter().position(|c| c == name);
        let series = |label: &'static str, name: &str| -> Series<'static> {
            let (x, y) = (col("env_steps"), col(name));
            let points = match (x, y) {
                (Some(x), Some(y)) => rows.iter().map(|r| (r[x], r[y])).collect(),
                _ => Vec::new(),
            };
            Series { label, points }
        };
        let plots = self.dir.join("plots");
        std::fs::create_dir_all(&plots)?;
        write_line_plot(
            &plots.join("return.png"),
            "mean episode return",
            "env steps",
            &[series("return", "mean_return")],
        )?;
        let mut success = vec![series("lifted", "lifted_rate"), series("goal", "goal_rate")];
        // Runs with scripted head starts also show those episodes' lifted rate (docs/ppo.md).
        let head_started = series("lifted (head starts)", "head_start_lifted_rate");
        if head_started.points.iter().any(|(_, y)| y.is_finite()) {
            success.push(head_started);
        }
        write_line_plot(&plots.join("success.png"), "success rates", "env steps", &success)?;
        Ok(())
    }
}
