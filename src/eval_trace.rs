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

/// Column names, in order (documented in docs/eval.md).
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
