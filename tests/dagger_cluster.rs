//! DAgger across the runtime, over real Zenoh on loopback: a router, the segmentation service
//! (synthetic backend), the student-stage learner and two student actors with a frozen teacher.
//! The learner must aggregate whole episodes from both actors, publish new student versions that
//! the actors pick up, drive the imitation loss down, stop the actors when its budget is spent, and
//! leave a loadable student file behind.
use std::time::Duration;

use promptpick_actors::actor::distill_run::{self, DistillActorConfig};
use promptpick_actors::camera::CameraConfig;
use promptpick_actors::sim::SimConfig;
use promptpick_common::models::{ActorCritic, MemoryKind, ModelConfig, StudentConfig, StudentPolicy};
use promptpick_common::segmenter_client::ClientConfig;
use promptpick_learner::distill::DaggerConfig;
use promptpick_learner::distill_role::{self, DistillLearnerConfig};
use promptpick_segmenter::ServiceConfig;
use promptpick_segmenter::loopback::{Loopback, client_transport};
use promptpick_segmenter::service::make_backend;
use tokio::sync::watch;

type TestResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn student_learner_and_actors_run_dagger_over_zenoh() -> TestResult {
    let run = "dagger-loop";
    let dir = tempfile::tempdir()?;
    let service = ServiceConfig { run: run.into(), ..ServiceConfig::default() };
    let backend = make_backend(&service)?;
    let lo = tokio::time::timeout(Duration::from_secs(20), Loopback::start(service, backend)).await??;
    let transport = client_transport(&lo.endpoint);

    let teacher_path = dir.path().join("teacher.safetensors");
    let teacher =
        ActorCritic::new(&ModelConfig { hidden: vec![64, 64], ..ModelConfig::default() }, tch::Device::Cpu, 4)?;
    teacher.save_file(&teacher_path)?;

    let points = 64;
    let student = StudentConfig { num_points: points, ..StudentConfig::with_memory(MemoryKind::Cnn1d) };
    let dagger = DaggerConfig {
        window: 8,
        burn_in: 2,
        windows_per_batch: 8,
        minibatches_per_update: 4,
        learning_rate: 1e-3,
        beta_warmup_updates: 2,
        ..DaggerConfig::default()
    };
    let learner_config = DistillLearnerConfig {
        run_id: run.into(),
        transport: transport.clone(),
        student: student.clone(),
        dagger: dagger.clone(),
        steps_per_update: 120,
        max_updates: 6,
        run_dir: Some(dir.path().join("run")),
        checkpoint_every: 3,
        keep_checkpoints: 2,
        resume: false,
        seed: 3,
        torch_threads: 1,
    };
    // What `promptpick train` shows: the learner's progress, one message per update.
    let watcher = lo.client_session().await?;
    let status = watcher
        .declare_subscriber(promptpick_common::keys::learner_status(&promptpick_common::keys::RunId::new(run)?))
        .await
        .map_err(|e| format!("subscribing to learner status: {e}"))?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let learner = tokio::spawn(distill_role::run(learner_config.clone(), stop_rx.clone()));
    let spawn_actors = |stop_rx: watch::Receiver<bool>| {
        let mut actors = Vec::new();
        for k in 0..2u64 {
            let config = DistillActorConfig {
                run_id: run.into(),
                actor_id: format!("actor-{k}"),
                // One-second episodes so that whole episodes reach the dataset quickly.
                sim: SimConfig { objects_per_env: 2, episode_seconds: 1.0, ..SimConfig::default() },
                camera: CameraConfig { cloud_points: points as usize, ..CameraConfig::default() },
                objects_file: None,
                num_envs: 3,
                rollout_steps: 10,
                seed: 10 + k,
                teacher: teacher_path.clone(),
                beta_start: 1.0,
                beta_end: 0.0,
                beta_warmup_updates: 2,
                send_ground_truth: true,
                chunks_per_version: 0,
                version_wait_s: 30.0,
                segmenter: ClientConfig::default(),
                transport: transport.clone(),
                torch_threads: 1,
            };
            actors.push(tokio::spawn(distill_run::run(config, stop_rx.clone())));
        }
        actors
    };
    let actors = spawn_actors(stop_rx.clone());
    let records = match tokio::time::timeout(Duration::from_secs(240), learner).await {
        Ok(r) => r??,
        Err(_) => {
            let _ = stop_tx.send(true);
            return Err("the student learner did not finish 6 updates in 240 s".into());
        }
    };
    for a in actors {
        // The learner's Stop ends every actor.
        tokio::time::timeout(Duration::from_secs(30), a).await???;
    }
    assert_eq!(records.len(), 6);
    let versions: Vec<u64> = records.iter().map(|r| r.version).collect();
    assert_eq!(versions, vec![2, 3, 4, 5, 6, 7]);
    let last = &records[records.len() - 1];
    assert!(last.stats.dataset_episodes >= 4, "only {} episodes aggregated", last.stats.dataset_episodes);
    assert_eq!(last.stats.beta, 0.0, "β reaches its end value after the warm-up");
    let (first_loss, last_loss) = (records[0].stats.loss, last.stats.loss);
    println!("DAgger over Zenoh: loss {first_loss:.4} → {last_loss:.4}, {} episodes", last.stats.dataset_episodes);
    assert!(last_loss < 0.8 * first_loss, "imitation loss {first_loss} → {last_loss}");
    assert!(records.iter().any(|r| r.mean_policy_lag < 3.0));
    let saved = StudentPolicy::load_file(&dir.path().join("run/student.safetensors"), tch::Device::Cpu)?;
    assert_eq!(saved.config.num_points, points);
    assert!(std::fs::read_to_string(dir.path().join("run/distill.csv"))?.lines().count() == 7);
    // A checkpoint every 3 updates, the 2 newest kept; the last one resumes at update 6.
    let ckpts = dir.path().join("run/checkpoints");
    let mut names: Vec<String> = std::fs::read_dir(&ckpts)?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec!["dataset.safetensors", "student_00000003.safetensors", "student_00000006.safetensors"]);
    // The snapshot beside them holds the aggregated episodes of the last checkpoint (update 6).
    let widths = (student.proprio_dim, student.num_points, student.action_dim);
    let snapshot = promptpick_learner::distill::snapshot::load_dataset(
        &ckpts.join(promptpick_learner::distill::snapshot::DATASET_FILE),
        usize::MAX,
        widths,
    )?
    .ok_or("no dataset snapshot")?;
    assert_eq!(
        snapshot.num_episodes() as u64,
        records[5].stats.dataset_episodes,
        "the snapshot is the dataset of update 6"
    );
    let latest = promptpick_learner::checkpoint::latest_valid_student(&ckpts, tch::Device::Cpu)?;
    let (_, resumed) = latest.ok_or("no student checkpoint loads")?;
    assert_eq!((resumed.dagger.updates, resumed.version), (6, 7));
    let mut progress = Vec::new();
    while let Ok(Some(sample)) = status.try_recv() {
        progress.push(promptpick_common::protocol::decode::<promptpick_common::protocol::LearnerProgress>(
            &sample.payload().to_bytes(),
        )?);
    }
    assert!(!progress.is_empty(), "no learner progress received");
    for p in &progress {
        assert_eq!(p.stage, promptpick_common::protocol::Stage::Student);
        assert!(p.losses.get("imitation_loss").is_some_and(|l| l.is_finite()), "{:?}", p.losses);
    }
    // Progress is droppable under congestion, so only its order and range are certain.
    let iterations: Vec<u64> = progress.iter().map(|p| p.iteration).collect();
    assert!(
        iterations.windows(2).all(|w| w[0] < w[1]) && iterations.iter().all(|&i| (1..=6).contains(&i)),
        "{iterations:?}"
    );

    // Resumed with a changed schedule in the run config (how a run is extended): the learner
    // continues from update 6 with the new [dagger] settings, and its checkpoints carry them.
    let decaying = DaggerConfig { lr_decay_start: 6, lr_decay_updates: 2, final_learning_rate: 1e-4, ..dagger };
    let resumed_config =
        DistillLearnerConfig { dagger: decaying.clone(), max_updates: 9, resume: true, ..learner_config };
    let (_stop_tx2, stop_rx2) = watch::channel(false);
    let learner = tokio::spawn(distill_role::run(resumed_config, stop_rx2.clone()));
    let actors = spawn_actors(stop_rx2);
    let records =
        tokio::time::timeout(Duration::from_secs(240), learner).await.map_err(|_| "resumed learner hung")???;
    for a in actors {
        tokio::time::timeout(Duration::from_secs(30), a).await???;
    }
    let versions: Vec<u64> = records.iter().map(|r| r.version).collect();
    assert!(versions.len() == 3 && versions[0] > 7 && versions.windows(2).all(|w| w[1] == w[0] + 1), "{versions:?}");
    let (_, after) =
        promptpick_learner::checkpoint::latest_valid_student(&ckpts, tch::Device::Cpu)?.ok_or("no checkpoint")?;
    assert_eq!(after.dagger.updates, 9);
    assert_eq!(after.dagger.config, decaying, "the run config's [dagger] settings govern the resumed run");
    assert!((after.dagger.learning_rate() - 1e-4).abs() < 1e-12);
    let _ = watcher.close().await;
    lo.stop().await;
    Ok(())
}
