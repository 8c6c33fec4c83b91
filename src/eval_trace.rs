//! `promptpick eval --trace FILE.csv`: what a policy does, step by step. One row per policy step of
//! the first seed's episodes: where the hand's grasp point is against the target, how far the
//! fingertips are, how high the target has risen, the hand's servo targets, the action chosen and,
//! on an episode's last row, why it ended. The success rates say *whether* a policy grasps; this
//! says *where it stops* (hovering above the target, closing too early, pressing on the table, …)
//! and is plotted or grouped with any CSV tool.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use anyhow::Context;
use promptpick_actors::sim::{EpisodeEnd, EpisodeSummary, Shard};

/// Column names, in order (documented in docs/metrics.md).
pub const TRACE_COLUMNS: &str = "seed,env,episode,step,object,grasp_x,grasp_y,grasp_h,target_x,target_y,target_h,\
grasp_target_xy,grasp_above_target,tip_distance,lift_height,lifted,\
servo_thumb_opp,servo_thumb_flex,servo_index,servo_middle,servo_ring,\
a0,a1,a2,a3,a4,a5,a6,a7,a8,a9,a10,end";

/// Writes the trace rows of one shard (one seed) as the evaluation loop steps it.
pub struct EvalTrace {
    out: BufWriter<File>,
    /// The row of each env for the step being taken, completed with the end reason after it.
    pending: Vec<Option<String>>,
    /// Episodes each env has finished so far (the `episode` column).
    episodes: Vec<u32>,
}

/// The names metrics.csv uses for the same ends (`end_*` columns).
fn end_name(end: EpisodeEnd) -> &'static str {
    match end {
        EpisodeEnd::TimeOut => "time_out",
        EpisodeEnd::ArmContact => "arm_contact",
        EpisodeEnd::TableContact => "support_contact",
        EpisodeEnd::Unstable => "simulation_fault",
    }
}

impl EvalTrace {
    /// Creates (or replaces) `path` and writes the header.
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        let file = File::create(path).with_context(|| format!("creating the trace file {}", path.display()))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "{TRACE_COLUMNS}").with_context(|| format!("writing {}", path.display()))?;
        Ok(Self { out, pending: Vec::new(), episodes: Vec::new() })
    }

    /// Records every env's state before a step and the actions (`[M × 11]`) about to be applied;
    /// `tracing[e]` false leaves env e out (its episodes beyond the evaluation's count).
    pub fn before_step(&mut self, seed: u64, shard: &Shard, actions: &[f32], tracing: &[bool]) {
        let m = shard.num_envs();
        self.pending.resize(m, None);
        self.episodes.resize(m, 0);
        for e in 0..m {
            if !tracing.get(e).copied().unwrap_or(false) {
                self.pending[e] = None;
                continue;
            }
            let p = shard.privileged(e);
            let lift = shard.env(e).reward_inputs();
            let object = shard.object_names(e).get(shard.target_object(e)).copied().unwrap_or("?").to_string();
            let g = p.grasp_point;
            let t = p.target_center;
            let s = p.support_height;
            let dxy = ((g.x - t.x).powi(2) + (g.y - t.y).powi(2)).sqrt();
            let mut row = format!(
                "{seed},{e},{},{},{object},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{dxy:.4},{:.4},{:.4},{:.4},{}",
                self.episodes[e],
                p.steps,
                g.x,
                g.y,
                g.z - s,
                t.x,
                t.y,
                t.z - s,
                g.z - t.z,
                lift.grab_distance,
                lift.lift_height,
                u8::from(p.lifted),
            );
            for v in p.servo_target {
                row.push_str(&format!(",{v:.3}"));
            }
            for v in actions.iter().skip(e * 11).take(11) {
                row.push_str(&format!(",{v:.3}"));
            }
            self.pending[e] = Some(row);
        }
    }

    /// Completes the rows of the step just taken: the end reason on the rows of the episodes that
    /// finished in it (empty otherwise).
    pub fn after_step(&mut self, finished: &[EpisodeSummary]) -> anyhow::Result<()> {
        for (e, slot) in self.pending.iter_mut().enumerate() {
            let Some(row) = slot.take() else { continue };
            let end = finished.iter().find(|f| f.env == e).map_or("", |f| end_name(f.end));
            writeln!(self.out, "{row},{end}").context("writing the trace")?;
        }
        for f in finished {
            if let Some(n) = self.episodes.get_mut(f.env) {
                *n += 1;
            }
        }
        Ok(())
    }

    pub fn finish(mut self) -> anyhow::Result<()> {
        self.out.flush().context("flushing the trace")
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use promptpick_actors::sim::SimConfig;

    use super::*;
    use crate::eval::{EvalPolicy, EvalSpec, evaluate_traced};

    /// Lowers the hand straight down (shoulder-lift joint) with the fingers closing, so that
    /// some episodes end by contact and others by time-out.
    struct Lower;

    impl EvalPolicy for Lower {
        fn begin(&mut self, _: &Shard) -> anyhow::Result<()> {
            Ok(())
        }
        fn act(&mut self, shard: &Shard, actions: &mut [f32]) -> anyhow::Result<()> {
            for e in 0..shard.num_envs() {
                let a = &mut actions[e * 11..(e + 1) * 11];
                a.fill(0.0);
                a[1] = if e % 2 == 0 { 0.6 } else { 0.0 };
                a[6..].fill(1.0);
            }
            Ok(())
        }
        fn episodes_ended(&mut self, _: &[u8]) -> anyhow::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn the_trace_has_a_row_per_step_of_every_counted_episode_and_ends_each_with_its_reason() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("trace.csv");
        let spec = EvalSpec {
            sim: SimConfig { episode_seconds: 2.0, ..SimConfig::default() },
            objects: Arc::new(promptpick_actors::objects::load_builtin()),
            episodes: 4,
            seeds: vec![5, 6],
            num_envs: 2,
            head_start_steps: 0,
        };
        let report = evaluate_traced(&mut Lower, &spec, Some(EvalTrace::create(&path)?))?;
        let text = std::fs::read_to_string(&path)?;
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some(TRACE_COLUMNS));
        let width = TRACE_COLUMNS.split(',').count();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert!(rows.iter().all(|r| r.len() == width), "every row has every column");
        assert!(rows.iter().all(|r| r[0] == "5"), "the first seed only");
        let ends: Vec<&Vec<&str>> = rows.iter().filter(|r| !r[width - 1].is_empty()).collect();
        assert_eq!(ends.len(), 4, "two counted episodes per env, each closed by its end reason");
        for env in ["0", "1"] {
            let steps: Vec<u32> =
                rows.iter().filter(|r| r[1] == env).map(|r| r[3].parse().unwrap_or(u32::MAX)).collect();
            assert_eq!(steps.first(), Some(&0), "env {env} starts at step 0");
            let restarts = steps.windows(2).filter(|w| w[1] != w[0] + 1).count();
            assert!(
                steps.windows(2).all(|w| w[1] == w[0] + 1 || w[1] == 0),
                "env {env}: steps count up within an episode"
            );
            assert_eq!(restarts, 1, "env {env}: two episodes");
        }
        let reasons: std::collections::BTreeSet<&str> = ends.iter().map(|r| r[width - 1]).collect();
        assert!(reasons.contains("time_out"), "the env that keeps still times out: {reasons:?}");
        assert!(reasons.len() >= 2, "the lowered hand ends otherwise: {reasons:?}");
        assert_eq!(report.episodes, 8);
        Ok(())
    }
}
