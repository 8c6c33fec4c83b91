//! `promptpick report` on a run directory: every Table I cell is evaluated with the run's own
//! settings, and the Markdown, CSV and curve files name them; a second report reuses the stored
//! cells and can leave a scene out.
use promptpick::eval::EvalReport;
use promptpick::report::{CELLS, ReportSpec, run_report};
use promptpick::run_config::RunConfig;
use promptpick_actors::sim::SceneKind;
use promptpick_common::models::ActorCritic;

#[test]
fn a_report_evaluates_every_cell_of_a_run_and_writes_table_csv_and_curve() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let run = dir.path().join("my-run");
    std::fs::create_dir_all(&run)?;
    let mut config = RunConfig::resolve("smoke", &[])?;
    config.sim.episode_seconds = 1.0;
    std::fs::write(run.join("config.toml"), config.to_toml()?)?;
    ActorCritic::new(&config.model, tch::Device::Cpu, 2)?.save_file(&run.join("policy.safetensors"))?;
    std::fs::write(
        run.join("metrics.csv"),
        "iteration,env_steps,lifted_rate,goal_rate\n1,100,0.0,0.0\n2,200,0.25,0.1\n",
    )?;
    let out = dir.path().join("report");
    let spec = ReportSpec {
        runs: vec![run.clone()],
        episodes: 2,
        seeds: vec![1, 2],
        envs: 2,
        out: out.clone(),
        scenes: vec![SceneKind::Tabletop, SceneKind::Bin],
    };
    let rows = run_report(&spec)?;
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0].cells.len(), CELLS.len());
    assert!(rows[0].cells.iter().all(|c| c.as_ref().is_some_and(|c| c.episodes == 4)), "2 episodes × 2 seeds per cell");
    let cell_files = |dir: &std::path::Path| -> std::io::Result<Vec<(std::path::PathBuf, std::time::SystemTime)>> {
        let mut v = std::fs::read_dir(dir)?
            .map(|e| e.and_then(|e| Ok((e.path(), e.metadata()?.modified()?))))
            .collect::<Result<Vec<_>, _>>()?;
        v.sort();
        Ok(v)
    };
    let stored = cell_files(&out.join("cells"))?;
    assert_eq!(stored.len(), CELLS.len(), "{stored:?}");
    let md = std::fs::read_to_string(out.join("report.md"))?;
    assert!(md.contains("| my-run |") && md.contains("my-run_curve.png"), "{md}");
    let csv = std::fs::read_to_string(out.join("report.csv"))?;
    assert_eq!(csv.lines().count(), 1 + CELLS.len(), "{csv}");
    assert!(std::fs::metadata(out.join("my-run_curve.png"))?.len() > 1000);
    // The tabletop half alone: the stored cells come back unchanged and unrewritten, the bin
    // cells show a dash and leave the CSV.
    let tabletop = ReportSpec { scenes: vec![SceneKind::Tabletop], ..spec.clone() };
    let again = run_report(&tabletop)?;
    // JSON keeps the numbers to the last digit or so (serde_json's parser may differ by an ulp).
    let same = |a: &EvalReport, b: &EvalReport| {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(1.0);
        (a.episodes, &a.seeds, a.per_seed.len(), a.per_object.len())
            == (b.episodes, &b.seeds, b.per_seed.len(), b.per_object.len())
            && [(a.lifted, b.lifted), (a.lifted_std, b.lifted_std), (a.goal, b.goal), (a.mean_return, b.mean_return)]
                .iter()
                .all(|&(x, y)| close(x, y))
            && a.per_object.iter().zip(&b.per_object).all(|(x, y)| x.name == y.name && x.episodes == y.episodes)
    };
    for (i, (scene, _, _)) in CELLS.iter().enumerate() {
        match (&again[0].cells[i], &rows[0].cells[i]) {
            (Some(a), Some(b)) if *scene == SceneKind::Tabletop => assert!(same(a, b), "cell {i}: {a:?} vs {b:?}"),
            (None, _) if *scene == SceneKind::Bin => {}
            (a, _) => panic!("cell {i} ({scene:?}): {a:?}"),
        }
    }
    assert_eq!(cell_files(&out.join("cells"))?, stored, "no cell was evaluated again");
    let md = std::fs::read_to_string(out.join("report.md"))?;
    assert!(md.contains(" – | – |"), "{md}");
    assert_eq!(std::fs::read_to_string(out.join("report.csv"))?.lines().count(), 3);
    // A directory without a policy is named in the error.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty)?;
    std::fs::write(empty.join("config.toml"), config.to_toml()?)?;
    let err = run_report(&ReportSpec { runs: vec![empty], ..spec }).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err.contains("empty") && err.contains("policy.safetensors"), "{err}");
    Ok(())
}
