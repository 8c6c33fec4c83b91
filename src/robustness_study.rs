//! `study robustness`: a student's success as the segmenter gets worse — the `synthetic` backend's
//! miss rates and switch-to-a-neighbour rates scaled up from their calibrated values
//! (docs/segmenter.md), one fresh evaluation per point with the segmenter in the loop. Two
//! one-dimensional sweeps through the calibrated point (1, 1), plus a perfect segmenter (0, 0) as
//! the reference; writes robustness.{csv,md,png}.
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use promptpick_actors::camera::CameraConfig;
use promptpick_common::models::StudentPolicy;
use promptpick_learner::logging::plot::{Series, write_line_plot};
use promptpick_segmenter::ServiceConfig;

use crate::eval::{EvalReport, EvalSpec, evaluate};
use crate::eval_student::{StudentEval, scaled_synthetic, with_loopback_segmenter};

pub struct RobustnessSpec {
    /// Scene, objects, episodes, seeds and envs of every point.
    pub eval: EvalSpec,
    /// The student's camera and segmenter settings (its run's, as in training).
    pub camera: CameraConfig,
    pub service: ServiceConfig,
    pub miss_scales: Vec<f64>,
    pub switch_scales: Vec<f64>,
    /// Named in the table's caption.
    pub policy: PathBuf,
    pub out: PathBuf,
}

#[derive(Debug)]
pub struct RobustnessRow {
    pub miss_scale: f64,
    pub switch_scale: f64,
    /// The resulting per-frame rates while the target is fully visible.
    pub miss_base: f64,
    pub switch_base: f64,
    pub report: EvalReport,
}

/// (miss scale, switch scale) pairs: the perfect segmenter, every miss scale at switch 1, every
/// switch scale at miss 1 — each pair once, in that order.
pub fn sweep_points(miss_scales: &[f64], switch_scales: &[f64]) -> Vec<(f64, f64)> {
    let mut points = vec![(0.0, 0.0)];
    let candidates = miss_scales.iter().map(|&m| (m, 1.0)).chain(switch_scales.iter().map(|&s| (1.0, s)));
    for p in candidates {
        if !points.contains(&p) {
            points.push(p);
        }
    }
    points
}

/// Evaluates `net` at every sweep point and writes the outputs into `spec.out`.
pub fn run_robustness_study(net: &StudentPolicy, spec: &RobustnessSpec) -> anyhow::Result<Vec<RobustnessRow>> {
    let scales = spec.miss_scales.iter().chain(&spec.switch_scales);
    anyhow::ensure!(
        scales.clone().all(|x| x.is_finite() && *x >= 0.0),
        "robustness study: every scale must be finite and ≥ 0"
    );
    let mut rows = Vec::new();
    for (miss_scale, switch_scale) in sweep_points(&spec.miss_scales, &spec.switch_scales) {
        let service = scaled_synthetic(&spec.service, miss_scale, switch_scale);
        let (miss_base, switch_base) = (service.synthetic.miss_base, service.synthetic.switch_base);
        let report = with_loopback_segmenter(service, |segment| {
            evaluate(&mut StudentEval::new(net, &spec.camera, segment), &spec.eval)
        })
        .with_context(|| format!("evaluating at miss ×{miss_scale}, switch ×{switch_scale}"))?;
        eprintln!(
            "miss ×{miss_scale} switch ×{switch_scale}: lifted {:.3} ± {:.3}, goal {:.3} ± {:.3} ({} episodes)",
            report.lifted, report.lifted_std, report.goal, report.goal_std, report.episodes
        );
        rows.push(RobustnessRow { miss_scale, switch_scale, miss_base, switch_base, report });
    }
    write_outputs(spec, &rows)?;
    Ok(rows)
}

fn write_outputs(spec: &RobustnessSpec, rows: &[RobustnessRow]) -> anyhow::Result<()> {
    std::fs::create_dir_all(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;
    let sim = &spec.eval.sim;
    let mut csv = String::from(
        "miss_scale,switch_scale,miss_base,switch_base,episodes,lifted,lifted_std,goal,goal_std,mean_return\n",
    );
    let mut md = format!(
        "Robustness to the segmenter: student `{}`, {:?} with {} object(s), {:?} split, {} episodes per point \
         over seeds {:?} (deterministic actions). Scales multiply the `synthetic` backend's calibrated miss \
         (visible and occluded) and switch rates; (0, 0) is a perfect tracker.\n\n\
         | miss × | switch × | miss / frame (visible) | switch / frame (visible) | lifted | goal |\n\
         |---|---|---|---|---|---|\n",
        spec.policy.display(),
        sim.scene,
        sim.objects_per_env,
        sim.split,
        rows.first().map_or(0, |r| r.report.episodes),
        spec.eval.seeds,
    );
    for r in rows {
        let e = &r.report;
        writeln!(
            csv,
            "{},{},{:.5},{:.5},{},{:.4},{:.4},{:.4},{:.4},{:.3}",
            r.miss_scale,
            r.switch_scale,
            r.miss_base,
            r.switch_base,
            e.episodes,
            e.lifted,
            e.lifted_std,
            e.goal,
            e.goal_std,
            e.mean_return
        )?;
        writeln!(
            md,
            "| {} | {} | {:.4} | {:.4} | {:.3} ± {:.3} | {:.3} ± {:.3} |",
            r.miss_scale, r.switch_scale, r.miss_base, r.switch_base, e.lifted, e.lifted_std, e.goal, e.goal_std
        )?;
    }
    let write = |name: &str, text: &str| -> anyhow::Result<()> {
        let path = spec.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    };
    write("robustness.csv", &csv)?;
    write("robustness.md", &md)?;
    // Lifted rate against the scale, one line per swept rate (both pass through (1, 1)).
    let line = |keep: fn(&RobustnessRow) -> bool, x: fn(&RobustnessRow) -> f64| {
        rows.iter().filter(|r| keep(r)).map(|r| (x(r), r.report.lifted)).collect::<Vec<_>>()
    };
    let series = [
        Series { label: "lifted vs miss scale", points: line(|r| r.switch_scale == 1.0, |r| r.miss_scale) },
        Series { label: "lifted vs switch scale", points: line(|r| r.miss_scale == 1.0, |r| r.switch_scale) },
    ];
    let png: &Path = &spec.out.join("robustness.png");
    write_line_plot(png, "student success vs segmenter errors", "scale of the calibrated rate", &series)
        .with_context(|| format!("writing {}", png.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::sweep_points;

    #[test]
    fn the_sweep_starts_perfect_and_passes_the_calibrated_point_once() {
        let points = sweep_points(&[0.0, 1.0, 4.0], &[1.0, 2.0]);
        assert_eq!(points, vec![(0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (4.0, 1.0), (1.0, 2.0)]);
    }
}
