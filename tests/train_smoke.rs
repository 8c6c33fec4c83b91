//! The whole loop on the `smoke` preset: router, learner and two actor processes over real Zenoh
//! on loopback, real physics and libtorch; and what the run leaves behind.

mod common;

use std::time::Duration;

use common::*;

#[test]
fn smoke_preset_runs_the_whole_loop_and_leaves_a_complete_run_directory() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut train = spawn_train(&run, &["--preset", "smoke", "--run-dir", run.to_str().unwrap()]);
    let status = wait_with_deadline(&mut train, Duration::from_secs(120), "smoke training");
    assert!(status.success(), "train failed:\n{}", read(&run.join("train.log")));

    let rows = metrics_rows(&run);
    assert_eq!(rows.len(), 4, "one metrics.csv row per iteration");
    for (k, row) in rows.iter().enumerate() {
        assert_eq!(row[0], (k + 1) as f64, "iteration column");
        // 2 actors × 2 envs × 8 steps per update.
        assert_eq!(row[2], 32.0 * (k + 1) as f64, "env_steps column");
        assert!(row[15].is_finite() && row[16].is_finite(), "PPO losses are finite: {row:?}");
    }
    assert!(run.join("checkpoints/ckpt_00000004.safetensors").exists());
    assert!(run.join("plots/return.png").exists() && run.join("plots/success.png").exists());
    assert!(std::fs::read_dir(run.join("tb")).unwrap().count() >= 1);
    // objects.csv: per-object blocks at the checkpoints (every 2 iterations), covering every
    // episode metrics.csv counted (no head starts in this preset).
    let objects = read(&run.join("objects.csv"));
    let mut lines = objects.lines();
    assert_eq!(lines.next(), Some("iteration,env_steps,wall_seconds,object,episodes,lifted_rate,goal_rate"));
    let mut episodes = 0.0;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f.len(), 7, "{line}");
        assert!(f[0] == "2" || f[0] == "4", "a block ends at a checkpoint: {line}");
        assert!(!f[3].is_empty(), "{line}");
        let rate: f64 = f[5].parse().unwrap();
        assert!((0.0..=1.0).contains(&rate), "{line}");
        episodes += f[4].parse::<f64>().unwrap();
    }
    assert!(episodes > 0.0, "2 s episodes end within the 32 steps of each env:\n{objects}");
    assert_eq!(episodes, rows[3][5], "objects.csv counts the episodes of metrics.csv:\n{objects}");
    let learner_log = read(&run.join("logs/learner.log"));
    assert!(learner_log.contains("learner finished"), "{learner_log}");
    // The summary names the learner's last iteration, even when its exit overtakes its last status.
    let train_log = read(&run.join("train.log"));
    let summary = train_log.lines().find(|l| l.contains("run finished")).unwrap_or_default();
    assert!(summary.contains("iterations=4 "), "{train_log}");
    for actor in ["actor-0", "actor-1"] {
        let log = read(&run.join(format!("logs/{actor}.log")));
        assert!(log.contains("stop requested by the learner"), "{actor} did not stop cleanly:\n{log}");
    }

    // The checkpoint and the exported policy load with the Python reference loader.
    let script = "import sys\nfrom safetensors.torch import load_file\nfor p in sys.argv[1:]:\n    t = load_file(p)\n    print(len(t))";
    let out = std::process::Command::new(venv_python())
        .arg("-c")
        .arg(script)
        .arg(run.join("checkpoints/ckpt_00000004.safetensors"))
        .arg(run.join("policy.safetensors"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let counts: Vec<usize> = String::from_utf8_lossy(&out.stdout).lines().map(|l| l.parse().unwrap()).collect();
    assert!(counts[0] > counts[1] && counts[1] > 4, "checkpoint holds more than the policy: {counts:?}");
}

#[test]
fn eval_reports_rates_for_a_trained_policy_file() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut train = spawn_train(
        &run,
        &["--preset", "smoke", "--run-dir", run.to_str().unwrap(), "--set", "budget.max_iterations=1"],
    );
    assert!(wait_with_deadline(&mut train, Duration::from_secs(120), "training").success());
    let out = std::process::Command::new(exe())
        .args(["eval", "--policy"])
        .arg(run.join("policy.safetensors"))
        .args(["--episodes", "4", "--envs", "2", "--seeds", "2", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(report["episodes"], 8);
    let lifted = report["lifted"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&lifted));
    assert_eq!(report["per_seed"].as_array().unwrap().len(), 2);
    assert_eq!(report["settings_from"].as_str(), run.join("config.toml").to_str(), "{report}");

    // The same weights away from their run directory: refused, naming both ways out, since the
    // built-in settings (another arm speed) would score the policy wrongly without saying so.
    let alone = dir.path().join("copies/policy.safetensors");
    std::fs::create_dir_all(alone.parent().unwrap()).unwrap();
    std::fs::copy(run.join("policy.safetensors"), &alone).unwrap();
    let out = std::process::Command::new(exe())
        .args(["eval", "--policy"])
        .arg(&alone)
        .args(["--episodes", "2", "--envs", "2", "--seeds", "1", "--json"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "evaluated without its settings: {stderr}");
    assert!(stderr.contains("no run config beside") && stderr.contains("--run-config"), "{stderr}");
    assert!(stderr.contains("--builtin-settings"), "{stderr}");
    let out = std::process::Command::new(exe())
        .args(["eval", "--policy"])
        .arg(&alone)
        .arg("--run-config")
        .arg(run.join("config.toml"))
        .args(["--episodes", "2", "--envs", "2", "--seeds", "1", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Observations the normaliser of `policy` has seen (it travels with the weights).
fn normaliser_count(policy: &std::path::Path) -> f64 {
    let net = promptpick_common::models::ActorCritic::load_file(policy, tch::Device::Cpu).unwrap();
    net.obs_norm.count.double_value(&[0])
}

#[test]
fn a_fresh_run_starts_from_another_runs_weights_and_a_mismatched_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    let one_iteration = ["--preset", "smoke", "--set", "budget.max_iterations=1", "--run-dir"];
    let mut train = spawn_train(&first, &[&one_iteration[..], &[first.to_str().unwrap()]].concat());
    assert!(wait_with_deadline(&mut train, Duration::from_secs(120), "first run").success());
    let policy = first.join("policy.safetensors");
    let seen_by_first = normaliser_count(&policy);
    assert!(seen_by_first > 0.0);

    let second = dir.path().join("second");
    let init = format!("init_policy={}", policy.display());
    let mut train =
        spawn_train(&second, &[&one_iteration[..], &[second.to_str().unwrap(), "--set", init.as_str()]].concat());
    assert!(wait_with_deadline(&mut train, Duration::from_secs(120), "second run").success());
    // One more iteration of the same size on top of the first run's statistics: twice the count
    // (a freshly initialised network would have the first run's count, not twice it).
    assert_eq!(normaliser_count(&second.join("policy.safetensors")), 2.0 * seen_by_first);
    let learner_log = read(&second.join("logs/learner.log"));
    assert!(learner_log.contains("weights of another run"), "{learner_log}");
    let resolved = read(&second.join("config.toml"));
    assert!(resolved.contains("init_policy"), "the resolved config names the start: {resolved}");

    for (name, sets, says) in [
        ("wider", vec![init, "model.hidden=[48, 32]".to_string()], "hidden"),
        ("absent", vec![format!("init_policy={}", dir.path().join("absent.safetensors").display())], "cannot open"),
    ] {
        let run = dir.path().join(name);
        let mut args = vec!["--preset".to_string(), "smoke".into(), "--run-dir".into(), run.display().to_string()];
        for set in sets {
            args.extend(["--set".to_string(), set]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let mut train = spawn_train(&run, &args);
        let status = wait_with_deadline(&mut train, Duration::from_secs(60), name);
        let log = read(&run.join("train.log"));
        assert!(!status.success(), "{name}: started anyway:\n{log}");
        assert!(log.contains("init_policy") && log.contains(says), "{name}: {log}");
        assert!(!run.join("config.toml").exists(), "{name}: a refused start left a run behind");
    }
}

#[test]
fn reach_preset_return_rises() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let mut train = spawn_train(&run, &["--preset", "reach", "--run-dir", run.to_str().unwrap()]);
    let status = wait_with_deadline(&mut train, Duration::from_secs(600), "reach training");
    assert!(status.success(), "{}", read(&run.join("train.log")));
    let rows = metrics_rows(&run);
    assert_eq!(rows.len(), 30);
    let mean_return = |rows: &[Vec<f64>]| rows.iter().map(|r| r[6]).sum::<f64>() / rows.len() as f64;
    let (first, last) = (mean_return(&rows[..3]), mean_return(&rows[25..]));
    // Measured on the reference machine: about −0.95 at the start and +2.9 at the end (seed 1).
    assert!(last > first + 1.5, "return did not rise: first iterations {first:.2}, last {last:.2}");
}

#[test]
fn smoke_preset_trains_the_lstm_teacher_with_recurrent_state_from_the_actors() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("run");
    let args = [
        "--preset",
        "smoke",
        "--run-dir",
        run.to_str().unwrap(),
        "--set",
        "model.kind=lstm",
        "--set",
        "model.lstm_hidden=32",
    ];
    let mut train = spawn_train(&run, &args);
    let status = wait_with_deadline(&mut train, Duration::from_secs(120), "LSTM smoke training");
    assert!(status.success(), "{}", read(&run.join("train.log")));
    let rows = metrics_rows(&run);
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r[15].is_finite() && r[18].is_finite()), "finite losses and KL: {rows:?}");
}
