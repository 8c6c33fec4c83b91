//! Asynchronous collection against a learner much slower than its actors (the `smoke` preset with
//! 100 epochs per update): real processes over Zenoh on loopback. Acknowledged chunks pace the
//! actors, so nothing goes stale; with the pacing off, the same run drops chunks.

mod common;

use std::time::Duration;

use common::*;

const MEAN_POLICY_LAG: usize = 24;
const CHUNKS_DROPPED: usize = 25;

fn run_async(max_chunks_ahead: u32) -> (Vec<Vec<f64>>, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let ahead = format!("cluster.max_chunks_ahead={max_chunks_ahead}");
    let sets = [
        "cluster.sync=false",
        "cluster.max_policy_lag=1",
        ahead.as_str(),
        "ppo.num_epochs=100",
        "budget.max_iterations=6",
    ];
    let mut train = spawn_smoke(&run, &sets);
    let status = wait_with_deadline(&mut train, Duration::from_secs(150), "asynchronous smoke training");
    assert!(status.success(), "train failed:\n{}", read(&run.join("train.log")));
    let rows = metrics_rows(&run);
    assert_eq!(rows.len(), 6, "one metrics.csv row per iteration");
    (rows, dir)
}

#[test]
fn paced_actors_send_nothing_too_stale_to_a_slow_learner() {
    let (rows, dir) = run_async(2);
    let lags: Vec<f64> = rows.iter().map(|r| r[MEAN_POLICY_LAG]).collect();
    assert!(lags.iter().all(|&l| l <= 1.0), "two chunks ahead means a lag of at most one version: {lags:?}");
    assert!(lags.iter().sum::<f64>() > 0.0, "collection overlapped the updates (lagged chunks): {lags:?}");
    assert_eq!(rows[5][CHUNKS_DROPPED], 0.0, "no chunk dropped");
    for actor in ["actor-0", "actor-1"] {
        let log = read(&dir.path().join(format!("run/logs/{actor}.log")));
        assert!(!log.contains("no acknowledgement from the learner in time"), "{actor} timed out waiting:\n{log}");
    }

    // The same run with actors that never wait: their chunks pile up past the lag bound.
    let (unpaced, _dir) = run_async(0);
    assert!(unpaced[5][CHUNKS_DROPPED] > 0.0, "unpaced actors outran the learner: {:?}", unpaced[5]);
}
