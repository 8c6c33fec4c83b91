//! `promptpick eval` on a student: the segmentation service (synthetic backend, real Zenoh
//! loopback) marks the target in every frame, the student acts on the masked clouds, and the report
//! counts the same number of episodes per env as for a teacher. Also through the CLI binary.
use std::process::Command;
use std::sync::Arc;

use promptpick::eval::{EvalSpec, LoadedPolicy, evaluate, load_policy};
use promptpick::eval_student::{StudentEval, with_loopback_segmenter};
use promptpick_actors::camera::CameraConfig;
use promptpick_actors::sim::SimConfig;
use promptpick_common::models::{MemoryKind, StudentConfig, StudentPolicy};
use promptpick_segmenter::ServiceConfig;

type Res = Result<(), Box<dyn std::error::Error>>;

#[test]
fn a_student_is_evaluated_with_the_segmenter_in_the_loop() -> Res {
    let dir = tempfile::tempdir()?;
    // In a folder of its own: `eval` also looks for a run config one folder up, which is then the
    // (empty) temporary directory and not whatever the system's temp folder holds.
    std::fs::create_dir(dir.path().join("student"))?;
    let path = dir.path().join("student/student.safetensors");
    StudentPolicy::new(
        &StudentConfig { num_points: 64, ..StudentConfig::with_memory(MemoryKind::Lstm) },
        tch::Device::Cpu,
        1,
    )?
    .save_file(&path)?;
    let LoadedPolicy::Student(net) = load_policy(&path)? else {
        return Err("a student weights file loaded as a teacher".into());
    };
    let spec = EvalSpec {
        sim: SimConfig { episode_seconds: 1.0, ..SimConfig::default() },
        objects: Arc::new(promptpick_actors::objects::load_builtin()),
        episodes: 6,
        seeds: vec![3, 4],
        num_envs: 3,
        head_start_steps: 0,
    };
    let service = ServiceConfig { run: "eval-student-test".into(), ..ServiceConfig::default() };
    let report = with_loopback_segmenter(service, |segment| {
        evaluate(&mut StudentEval::new(&net, &CameraConfig::default(), segment), &spec)
    })?;
    assert_eq!(report.episodes, 12, "6 episodes per seed, 2 seeds");
    assert_eq!(report.per_object.iter().map(|o| o.episodes).sum::<u32>(), 12);
    assert!((0.0..=1.0).contains(&report.lifted) && report.mean_return.is_finite());

    // The same through the binary, with the JSON report on the last line.
    let out = Command::new(env!("CARGO_BIN_EXE_promptpick"))
        .args([
            "eval",
            "--policy",
            path.to_str().ok_or("path")?,
            "--episodes",
            "2",
            "--seeds",
            "1",
            "--envs",
            "2",
            "--miss-scale",
            "4",
            "--switch-scale",
            "2",
            // A bare weights file in a temp folder: no run config beside it.
            "--builtin-settings",
            "--json",
        ])
        .output()?;
    assert!(out.status.success(), "eval failed: {}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8(out.stdout)?;
    let last = stdout.lines().last().ok_or("no output")?;
    let json: serde_json::Value = serde_json::from_str(last)?;
    assert_eq!(json["episodes"], 2);
    assert_eq!(json["settings_from"], "built-in");
    let policy = path.to_str().ok_or("path")?;
    let bad = Command::new(env!("CARGO_BIN_EXE_promptpick"))
        .args(["eval", "--policy", policy, "--builtin-settings", "--miss-scale=-1"])
        .output()?;
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(stderr.contains("--miss-scale"), "{stderr}");
    Ok(())
}

/// Diagnostic (not run by default): the same student weights through the student-stage actor's
/// collection (β = 0, the student acts) and through `StudentEval`, on one seed, reporting both
/// lifted rates. `STUDENT=… TEACHER=… cargo test --release --test eval_student -- --ignored --nocapture`.
#[test]
#[ignore]
fn student_acts_alike_in_collection_and_in_eval() -> Res {
    use promptpick_actors::actor::distill_collect::{ActingStudent, DistillHeader, collect_distill_chunk};
    use promptpick_actors::actor::policy::ActingPolicy;
    use promptpick_actors::sim::Shard;
    use promptpick_actors::student_view::StudentViews;
    use promptpick_common::models::ActorCritic;
    let (Ok(student), Ok(teacher)) = (std::env::var("STUDENT"), std::env::var("TEACHER")) else {
        return Err("set STUDENT and TEACHER to weights files".into());
    };
    let LoadedPolicy::Student(net) = load_policy(std::path::Path::new(&student))? else {
        return Err("STUDENT is not a student".into());
    };
    let Some((teacher_run, _)) = promptpick::eval::trained_run_config(std::path::Path::new(&teacher), None)? else {
        return Err("TEACHER has no config.toml beside it (or one folder up)".into());
    };
    let sim = teacher_run.sim;
    let objects = Arc::new(promptpick_actors::objects::load_builtin());
    let (envs, steps, seed) = (16usize, 300usize, 1u64);
    let camera = CameraConfig { cloud_points: net.config.num_points as usize, ..CameraConfig::default() };
    let service = ServiceConfig { run: "paths-diagnostic".into(), ..ServiceConfig::default() };
    let (collected, evaluated) = with_loopback_segmenter(service, |mut segment| {
        let mut shard = Shard::new(&sim, objects.clone(), envs, seed)?;
        let mut views = StudentViews::new(&camera, envs, "diag-actor", true)?;
        let tnet = ActorCritic::load_file(std::path::Path::new(&teacher), tch::Device::Cpu)?;
        let mut acting_teacher = ActingPolicy { net: tnet, version: 0, state: None };
        let mut acting = ActingStudent::new(
            StudentPolicy::from_safetensors_bytes(&std::fs::read(&student)?, tch::Device::Cpu)?,
            1,
            envs,
        );
        let header =
            DistillHeader { run_id: "paths-diagnostic", actor_id: "diag-actor", chunk_seq: 0, beta: diag_beta(), seed };
        let chunk = collect_distill_chunk(
            &mut shard,
            &mut views,
            &mut acting_teacher,
            &mut acting,
            &mut segment,
            steps,
            &header,
        )?;
        let lifted = chunk.episodes.iter().filter(|e| e.lifted).count();
        let collected = (lifted, chunk.episodes.len());
        let spec = EvalSpec {
            sim: sim.clone(),
            objects: objects.clone(),
            episodes: 32,
            seeds: vec![seed],
            num_envs: envs,
            head_start_steps: 0,
        };
        let report = evaluate(&mut StudentEval::new(&net, &camera, Box::new(&mut segment)), &spec)?;
        anyhow::Ok((collected, report.lifted))
    })?;
    println!(
        "collection (β = {}): {} of {} episodes lifted; eval: lifted {:.3}",
        diag_beta(),
        collected.0,
        collected.1,
        evaluated
    );
    if diag_beta() == 0.0 {
        // Both paths then run the same student on the same seed: their rates may differ only by the
        // sampling noise of ~50–100 episodes.
        let collected_rate = collected.0 as f64 / collected.1.max(1) as f64;
        assert!(
            (collected_rate - evaluated).abs() <= 0.15,
            "collection lifts {collected_rate:.3}, eval {evaluated:.3}: the two paths disagree"
        );
    }
    Ok(())
}

/// β of the diagnostic's collection: `BETA` (default 0, the student acts).
fn diag_beta() -> f32 {
    std::env::var("BETA").ok().and_then(|b| b.parse().ok()).unwrap_or(0.0)
}
