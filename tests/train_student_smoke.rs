//! The student stage end to end through `promptpick train`: the embedded router, the segmentation
//! service, the DAgger learner and two student actors as child processes, a frozen teacher from a
//! file; the run stops by itself after its updates and leaves the student behind.

mod common;

use std::time::Duration;

use common::*;
use promptpick_common::models::{ActorCritic, ModelConfig, StudentPolicy};

#[test]
fn smoke_student_preset_runs_dagger_with_the_segmenter_in_the_loop() {
    let dir = tempfile::tempdir().unwrap();
    // In a folder of its own: the run-config lookup also tries the folder above, which is then the
    // (empty) temporary directory and not whatever the system's temp folder holds.
    std::fs::create_dir(dir.path().join("teacher")).unwrap();
    let teacher = dir.path().join("teacher/teacher.safetensors");
    let net =
        ActorCritic::new(&ModelConfig { hidden: vec![32, 32], ..ModelConfig::default() }, tch::Device::Cpu, 1).unwrap();
    net.save_file(&teacher).unwrap();
    let run = dir.path().join("run");
    let set_teacher = format!("student.teacher={}", teacher.display());
    // A teacher with no run config beside it is refused (its action scaling is unknown) before any
    // process starts or any run folder is made, naming both ways out.
    let refused = std::process::Command::new(exe())
        .args(["train", "--preset", "smoke-student", "--run-dir", run.to_str().unwrap(), "--set", &set_teacher])
        .arg("--no-progress")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success(), "a teacher without settings was accepted:\n{stderr}");
    assert!(
        stderr.contains("no run config beside the teacher")
            && stderr.contains("student.teacher_config")
            && stderr.contains("student.own_sim_settings"),
        "{stderr}"
    );
    assert!(!run.exists(), "a refused run left {}", run.display());

    let mut train = spawn_train(
        &run,
        &[
            "--preset",
            "smoke-student",
            "--run-dir",
            run.to_str().unwrap(),
            "--set",
            &set_teacher,
            "--set",
            "student.own_sim_settings=true",
        ],
    );
    let status = wait_with_deadline(&mut train, Duration::from_secs(180), "student smoke training");
    assert!(status.success(), "train failed:\n{}", read(&run.join("train.log")));

    let csv = read(&run.join("distill.csv"));
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "one distill.csv row per update:\n{csv}");
    let header_columns = csv.lines().next().map_or(0, |h| h.split(',').count());
    assert!(rows.iter().all(|r| r.split(',').count() == header_columns), "every row has the header's columns:\n{csv}");
    let loss: Vec<f64> = rows.iter().map(|r| r.split(',').nth(1).unwrap().parse().unwrap()).collect();
    assert!(loss.iter().all(|l| l.is_finite()), "{loss:?}");
    let student = StudentPolicy::load_file(&run.join("student.safetensors"), tch::Device::Cpu).unwrap();
    assert_eq!(student.config.num_points, 64);
    for name in ["actor-0", "actor-1", "segmenter"] {
        assert!(run.join(format!("logs/{name}.log")).exists(), "no log of {name}");
    }
    let learner_log = read(&run.join("logs/learner.log"));
    assert!(learner_log.contains("student stage finished"), "{learner_log}");
}
