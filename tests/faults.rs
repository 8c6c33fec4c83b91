//! Crashed processes, as a user of a long run meets them: an actor killed mid-run, a learner killed
//! mid-run and resumed, a corrupted newest checkpoint. Real processes, real Zenoh on loopback.

mod common;

use std::time::{Duration, Instant};

use common::*;

/// "acting with the learner's weights" lines of an actor log, with their versions.
fn acting_versions(log: &str) -> Vec<u64> {
    log.lines()
        .filter(|l| l.contains("acting with the learner's weights"))
        .filter_map(|l| l.split("version=").nth(1)?.split_whitespace().next()?.parse().ok())
        .collect()
}

#[test]
fn a_killed_actor_is_restarted_and_acts_on_current_weights_within_5_s() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    let mut train = spawn_smoke(&run, &["budget.max_iterations=40", "cluster.actor_timeout_seconds=3"]);
    let before = wait_for_rows(&run, 3, Duration::from_secs(90));
    let pids = pids_with_args(&["--actor-id", "actor-0", run_s]);
    assert_eq!(pids.len(), 1, "exactly one actor-0 process: {pids:?}");
    let version_at_kill = before.last().unwrap()[1] as u64;
    kill9(pids[0]);
    let killed_at = Instant::now();
    let log_path = run.join("logs/actor-0.log");
    let rejoined = loop {
        let versions = acting_versions(&read(&log_path));
        if versions.len() >= 2 {
            break versions[1];
        }
        assert!(killed_at.elapsed() < Duration::from_secs(30), "actor-0 never rejoined:\n{}", read(&log_path));
        std::thread::sleep(Duration::from_millis(50));
    };
    let rejoin_time = killed_at.elapsed();
    assert!(rejoin_time <= Duration::from_secs(5), "rejoined after {rejoin_time:?}");
    assert!(rejoined >= version_at_kill, "restarted actor acts on version {rejoined}, older than {version_at_kill}");
    let status = wait_with_deadline(&mut train, Duration::from_secs(180), "training after an actor crash");
    assert!(status.success(), "{}", read(&run.join("train.log")));
    assert_eq!(metrics_rows(&run).len(), 40, "the learner went on to the end");
}

#[test]
fn a_killed_learner_resumes_from_its_last_valid_checkpoint_and_a_corrupt_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    let every = 2;
    let mut train = spawn_smoke(
        &run,
        &[
            "budget.max_iterations=14",
            &format!("checkpoint.every={every}"),
            "checkpoint.keep=3",
            "cluster.learner_restarts=0",
        ],
    );
    wait_for_rows(&run, 7, Duration::from_secs(90));
    let learner = pids_with_args(&["learner", "--run-dir", run_s]);
    assert_eq!(learner.len(), 1, "{learner:?}");
    kill9(learner[0]);
    let status = wait_with_deadline(&mut train, Duration::from_secs(60), "train after the learner died");
    assert!(!status.success(), "train must report the dead learner");
    let done_before = metrics_rows(&run).last().unwrap()[0] as u64;

    // Corrupt the newest checkpoint: the resume must refuse it and take the one before.
    let mut ckpts: Vec<_> = std::fs::read_dir(run.join("checkpoints")).unwrap().flatten().map(|e| e.path()).collect();
    ckpts.sort();
    let newest = ckpts.last().unwrap().clone();
    let bytes = std::fs::read(&newest).unwrap();
    std::fs::write(&newest, &bytes[..bytes.len() / 2]).unwrap();

    let mut resumed = spawn_train(&run.join("resume-log"), &["--resume", run_s]);
    let status = wait_with_deadline(&mut resumed, Duration::from_secs(120), "resumed training");
    assert!(status.success(), "{}", read(&run.join("resume-log/train.log")));
    let log = read(&run.join("logs/learner.log"));
    assert!(log.contains("refused a checkpoint"), "the corrupt checkpoint was not reported:\n{log}");
    let resumed_from: u64 = log
        .lines()
        .filter(|l| l.contains("resumed"))
        .filter_map(|l| l.split("iteration=").nth(1)?.split_whitespace().next()?.parse().ok())
        .next_back()
        .unwrap_or_else(|| panic!("no resume line in:\n{log}"));
    // One checkpoint interval is lost to the kill and one more to the corrupted file.
    assert!(done_before - resumed_from <= 2 * every, "resumed from {resumed_from} after {done_before} iterations");
    let rows = metrics_rows(&run);
    assert_eq!(rows.last().unwrap()[0], 14.0, "the resumed run reached the budget");
    // The rows the killed learner wrote after its checkpoint were rolled back, not doubled: one
    // row per iteration, and env_steps counts each iteration's samples once.
    let iterations: Vec<u64> = rows.iter().map(|r| r[0] as u64).collect();
    assert_eq!(iterations, (1..=14).collect::<Vec<_>>(), "one metrics.csv row per iteration");
    let steps: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    let per_iteration = steps[0];
    assert!(steps.iter().enumerate().all(|(i, s)| *s == per_iteration * (i + 1) as f64), "env_steps {steps:?}");
    let aside = read(&run.join("metrics.rolled_back.csv"));
    let aside_iterations: Vec<u64> =
        aside.lines().skip(1).filter_map(|l| l.split(',').next()?.parse::<f64>().ok()).map(|i| i as u64).collect();
    assert!(!aside_iterations.is_empty() && aside_iterations.iter().all(|i| *i > resumed_from), "{aside}");
    // objects.csv was rolled back with it: the blocks after the resumed checkpoint are the resumed
    // learner's own, covering exactly the episodes it counted (metrics.csv's `episodes` restarts
    // with each learner process).
    let objects = read(&run.join("objects.csv"));
    let blocks: Vec<(u64, f64)> = objects
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().unwrap(), f[4].parse().unwrap())
        })
        .collect();
    assert!(blocks.iter().all(|(i, _)| i % every == 0), "blocks end at checkpoints:\n{objects}");
    let after_resume: f64 = blocks.iter().filter(|(i, _)| *i > resumed_from).map(|(_, n)| n).sum();
    assert_eq!(after_resume, rows.last().unwrap()[5], "episodes after the resume, once each:\n{objects}");
}

#[test]
fn a_hung_actor_is_dropped_from_the_barrier_after_the_timeout_and_rejoins_when_it_wakes() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let run_s = run.to_str().unwrap();
    let mut train = spawn_smoke(&run, &["budget.max_iterations=30", "cluster.actor_timeout_seconds=2"]);
    let before = wait_for_rows(&run, 3, Duration::from_secs(90)).len();
    let pids = pids_with_args(&["--actor-id", "actor-1", run_s]);
    assert_eq!(pids.len(), 1, "{pids:?}");
    let signal = |sig: &str| {
        assert!(std::process::Command::new("kill").arg(sig).arg(pids[0].to_string()).status().unwrap().success())
    };
    signal("-STOP");
    // The learner must keep updating without the frozen actor (it waits at most 2 s per update).
    let rows = wait_for_rows(&run, before + 3, Duration::from_secs(60));
    signal("-CONT");
    assert!(rows.len() >= before + 3);
    let log = read(&run.join("logs/learner.log"));
    assert!(log.contains("silent past the timeout") || log.contains("actor left"), "no drop logged:\n{log}");
    let status = wait_with_deadline(&mut train, Duration::from_secs(180), "training after a hung actor");
    assert!(status.success(), "{}", read(&run.join("train.log")));
    assert_eq!(metrics_rows(&run).len(), 30);
}
