//! A student-stage learner killed mid-run: `promptpick train` restarts it with `--resume`, it
//! continues from its newest checkpoint (β schedule and versions carry on, `distill.csv` keeps its
//! rows), and the run still finishes its updates.

mod common;

use std::time::{Duration, Instant};

use common::*;
use promptpick_common::models::{ActorCritic, ModelConfig};

fn distill_rows(run: &std::path::Path) -> Vec<Vec<f64>> {
    read(&run.join("distill.csv"))
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect())
        .collect()
}

#[test]
fn a_killed_student_learner_is_resumed_from_its_checkpoint_and_the_run_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let teacher = dir.path().join("teacher.safetensors");
    ActorCritic::new(&ModelConfig { hidden: vec![32, 32], ..ModelConfig::default() }, tch::Device::Cpu, 1)
        .unwrap()
        .save_file(&teacher)
        .unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    let sets = [
        format!("student.teacher={}", teacher.display()),
        // The random teacher has no run of its own: it acts under this run's settings.
        "student.own_sim_settings=true".to_string(),
        "student.max_updates=8".to_string(),
        "checkpoint.every=2".to_string(),
    ];
    let mut args = vec!["--preset", "smoke-student", "--run-dir", run_s];
    for s in &sets {
        args.extend(["--set", s.as_str()]);
    }
    let mut train = spawn_train(&run, &args);
    let started = Instant::now();
    while distill_rows(&run).len() < 3 {
        assert!(
            started.elapsed() < Duration::from_secs(150),
            "no 3 updates in 150 s:\n{}",
            read(&run.join("train.log"))
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let learner = pids_with_args(&["learner", "--run-dir", run_s]);
    assert_eq!(learner.len(), 1, "{learner:?}");
    kill9(learner[0]);
    let status = wait_with_deadline(&mut train, Duration::from_secs(240), "student training after the kill");
    assert!(status.success(), "train failed after the learner was killed:\n{}", read(&run.join("train.log")));
    let log = read(&run.join("logs/learner.log"));
    assert!(log.contains("resumed the student stage"), "the restarted learner did not resume:\n{log}");
    let rows = distill_rows(&run);
    // Rows up to the checkpoint stay, those the killed learner wrote after it are rolled back (its
    // updates are done again): one row per update, 8 in all, versions rising; the last is past 9
    // (8 updates + the initial version, + 1 re-publication on resume).
    let versions: Vec<u64> = rows.iter().map(|r| r[0] as u64).collect();
    assert_eq!(versions.len(), 8, "one distill.csv row per update: {versions:?}");
    assert!(versions.windows(2).all(|w| w[0] < w[1]), "{versions:?}");
    assert!(*versions.last().unwrap() >= 10, "{versions:?}");
    assert!(run.join("student.safetensors").exists());
}
