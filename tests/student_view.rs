//! The student's view with the segmenter in the loop, over real Zenoh on loopback: a shard's
//! frames go to the running segmentation service (synthetic backend) in one request per step, the
//! masks come back into the clouds, the flagged points lie on the target, and a reset env starts a
//! new, prompted stream.
use std::sync::Arc;
use std::time::Duration;

use promptpick_actors::camera::CameraConfig;
use promptpick_actors::geometry::{SceneGeometry, instance_of_object};
use promptpick_actors::sim::{ACTION_DIM, Shard, SimConfig, StepOutput};
use promptpick_actors::student_view::StudentViews;
use promptpick_common::keys::RunId;
use promptpick_common::protocol::Prompt;
use promptpick_common::segmenter_client::{ClientConfig, SegmenterClient};
use promptpick_segmenter::ServiceConfig;
use promptpick_segmenter::loopback::Loopback;
use promptpick_segmenter::service::make_backend;

type TestResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

async fn bounded<F: std::future::IntoFuture>(what: &str, f: F) -> Result<F::Output, String> {
    tokio::time::timeout(Duration::from_secs(20), f).await.map_err(|_| format!("{what} took more than 20 s"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn masks_from_the_service_flag_target_points_and_a_reset_starts_a_new_stream() -> TestResult {
    let run = "student-view";
    let config = ServiceConfig { run: run.into(), ..ServiceConfig::default() };
    let backend = make_backend(&config)?;
    let lo = bounded("starting the service", Loopback::start(config, backend)).await??;
    let session = bounded("opening a client session", lo.client_session()).await??;
    let client = SegmenterClient::new(session, &RunId::new(run)?, ClientConfig::default());
    bounded("waiting for the service", client.wait_present(Duration::from_secs(10))).await??;

    let envs = 4;
    let sim = SimConfig { objects_per_env: 5, ..SimConfig::default() };
    let mut shard = Shard::new(&sim, Arc::new(promptpick_actors::objects::load_builtin()), envs, 7)?;
    let camera = CameraConfig::default();
    let mut views = StudentViews::new(&camera, envs, "actor-test", true)?;
    let mut scene = SceneGeometry::default();
    let mut renderer = promptpick_actors::camera::Renderer::new(&camera)?;
    let mut frame = renderer.new_frame();

    let (mut flagged, mut on_target) = (0usize, 0usize);
    let actions = vec![0.0f32; envs * ACTION_DIM];
    let mut out = StepOutput::default();
    let mut clouds = Vec::new();
    for step in 0..6 {
        let queries = views.queries(&shard)?;
        assert_eq!(queries.len(), envs);
        for q in &queries {
            assert_eq!(q.frame_index, step);
            assert_eq!(q.prompt.is_some(), step == 0, "only an episode's first frame is prompted");
            if let Some(Prompt::Box { x_min, x_max, .. }) = &q.prompt {
                assert!(x_min < x_max);
            }
        }
        let reply = bounded("a mask request", client.segment(queries)).await??;
        views.apply(&reply)?;
        views.clouds(&mut clouds);
        assert_eq!(clouds.len(), envs * camera.cloud_points * 4);
        // Check each flagged point against the renderer's instance id at the point's pixel: a
        // fresh render of the same state gives the same ids.
        for env in 0..envs {
            shard.scene_geometry(env, &mut scene);
            renderer.render(&scene, &mut frame);
            let target = instance_of_object(shard.target_object(env));
            let cloud = &clouds[env * camera.cloud_points * 4..(env + 1) * camera.cloud_points * 4];
            for (k, p) in cloud.chunks_exact(4).enumerate() {
                if p[3] > 0.5 {
                    flagged += 1;
                    let px = views.pixel_of(env, k);
                    on_target += usize::from(px.is_some_and(|i| frame.instance[i] == target));
                }
            }
        }
        shard.step(&actions, &mut out);
        for f in &out.finished {
            views.episode_finished(f.env);
        }
    }
    assert!(flagged > 20, "the segmenter flagged only {flagged} points in 24 frames");
    let precision = on_target as f64 / flagged as f64;
    println!("student view: {flagged} flagged points, {:.3} on the target", precision);
    // The synthetic backend misses, switches and erodes on purpose (docs/segmenter.md: mean IoU
    // 0.5–0.8 with the target mostly visible); most flagged points must still be the target's.
    assert!(precision > 0.6, "only {precision:.3} of the flagged points lie on the target");

    // A reset env starts a new stream: frame 0 again, prompted, with the next episode number.
    views.episode_finished(2);
    let queries = views.queries(&shard)?;
    assert_eq!(queries[2].frame_index, 0);
    assert!(queries[2].prompt.is_some());
    assert_eq!(queries[2].stream.episode, queries[1].stream.episode + 1);
    let reply = bounded("a mask request", client.segment(queries)).await??;
    views.apply(&reply)?;
    assert_eq!(views.failed_masks, 0, "every frame had a mask");
    lo.stop().await;
    Ok(())
}

/// One DAgger chunk with the segmenter in the loop: the frozen teacher labels every step, β = 1
/// executes only the teacher and β = 0 only the student, the chunk survives the wire, and the
/// clouds it carries have target flags.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_distill_chunk_carries_labels_masks_and_the_beta_mixture() -> TestResult {
    use promptpick_actors::actor::distill_collect::{ActingStudent, DistillHeader, collect_distill_chunk};
    use promptpick_actors::actor::policy::ActingPolicy;
    use promptpick_common::models::{ActorCritic, MemoryKind, ModelConfig, StudentConfig, StudentPolicy};
    use promptpick_common::protocol::{DistillChunk, decode, encode};

    let run = "distill-chunk";
    let config = ServiceConfig { run: run.into(), ..ServiceConfig::default() };
    let backend = make_backend(&config)?;
    let lo = bounded("starting the service", Loopback::start(config, backend)).await??;
    let session = bounded("opening a client session", lo.client_session()).await??;
    let client = Arc::new(SegmenterClient::new(session, &RunId::new(run)?, ClientConfig::default()));
    bounded("waiting for the service", client.wait_present(Duration::from_secs(10))).await??;

    let (envs, steps) = (3usize, 12usize);
    let camera = CameraConfig { cloud_points: 128, ..CameraConfig::default() };
    let teacher_config = ModelConfig { hidden: vec![64, 64], ..ModelConfig::default() };
    let student_config = StudentConfig { num_points: 128, ..StudentConfig::with_memory(MemoryKind::Transformer) };
    let handle = tokio::runtime::Handle::current();
    let chunks = tokio::task::spawn_blocking(move || -> Result<Vec<DistillChunk>, anyhow::Error> {
        let sim = SimConfig { objects_per_env: 3, ..SimConfig::default() };
        let mut shard = Shard::new(&sim, Arc::new(promptpick_actors::objects::load_builtin()), envs, 3)?;
        let mut views = StudentViews::new(&camera, envs, "actor-0", true)?;
        let net = ActorCritic::new(&teacher_config, tch::Device::Cpu, 1)?;
        let mut teacher = ActingPolicy { net, version: 0, state: None };
        let mut student = ActingStudent::new(StudentPolicy::new(&student_config, tch::Device::Cpu, 2)?, 0, envs);
        let mut segment = |q| Ok(handle.block_on(client.segment(q))?);
        let mut out = Vec::new();
        for (seq, beta) in [(0u64, 1.0f32), (1, 0.0)] {
            let header = DistillHeader { run_id: run, actor_id: "actor-0", chunk_seq: seq, beta, seed: 5 };
            out.push(collect_distill_chunk(
                &mut shard,
                &mut views,
                &mut teacher,
                &mut student,
                &mut segment,
                steps,
                &header,
            )?);
        }
        Ok(out)
    });
    let chunks = bounded("collecting two chunks", chunks).await???;
    for (chunk, beta) in chunks.iter().zip([1.0f32, 0.0]) {
        let again: DistillChunk = decode(&encode(chunk)?)?;
        assert_eq!(&again, chunk, "the chunk survives the wire");
        assert_eq!(chunk.cloud.shape(), &[steps as u64, envs as u64, 128, 4]);
        let executed = chunk.teacher_executed.as_u8()?;
        let want = u8::from(beta == 1.0);
        assert!(executed.iter().all(|&x| x == want), "β = {beta}: {executed:?}");
        let cloud = chunk.cloud.to_f16()?;
        let flagged = cloud.chunks_exact(4).filter(|p| p[3].to_f32() > 0.5).count();
        assert!(flagged > 0, "no target points in {} clouds", steps * envs);
        let labels = chunk.teacher_mean.to_f32()?;
        let acted = chunk.student_action.to_f32()?;
        assert!(labels.iter().all(|x| x.is_finite()) && acted.iter().all(|x| x.is_finite()));
        assert!(labels.iter().zip(&acted).any(|(l, s)| (l - s).abs() > 1e-3), "teacher and student differ");
        assert_eq!(chunk.failed_masks, 0);
        assert!(chunk.segmenter_seconds > 0.0 && chunk.render_seconds > 0.0);
    }
    lo.stop().await;
    Ok(())
}

/// A segmentation service that stops answering costs the actor masks, not its life: with the
/// service stopped, a chunk still completes with every frame counted as a failed mask and no target
/// flags; only `MAX_LOST_IN_A_ROW` failed requests in a row end the collection with an error.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn a_segmenter_that_stops_answering_costs_masks_until_too_many_fail_in_a_row() -> TestResult {
    use promptpick_actors::actor::distill_collect::{
        ActingStudent, DistillHeader, MAX_LOST_IN_A_ROW, collect_distill_chunk,
    };
    use promptpick_actors::actor::policy::ActingPolicy;
    use promptpick_common::models::{ActorCritic, MemoryKind, ModelConfig, StudentConfig, StudentPolicy};

    let run = "distill-lost-masks";
    let config = ServiceConfig { run: run.into(), ..ServiceConfig::default() };
    let backend = make_backend(&config)?;
    let lo = bounded("starting the service", Loopback::start(config, backend)).await??;
    let session = bounded("opening a client session", lo.client_session()).await??;
    // No retries, so each failed request costs one step; a timeout loose enough for a loaded CI
    // machine (a stopped service answers "no reply" at once, so the failing steps do not wait it out).
    let quick = ClientConfig { timeout_ms: 10_000, retries: 0, ..ClientConfig::default() };
    let client = Arc::new(SegmenterClient::new(session, &RunId::new(run)?, quick));
    bounded("waiting for the service", client.wait_present(Duration::from_secs(10))).await??;

    let (envs, steps) = (2usize, 4usize);
    let camera = CameraConfig { cloud_points: 64, ..CameraConfig::default() };
    let student_config = StudentConfig { num_points: 64, ..StudentConfig::with_memory(MemoryKind::Cnn1d) };
    let sim = SimConfig::default();
    let mut shard = Shard::new(&sim, Arc::new(promptpick_actors::objects::load_builtin()), envs, 4)?;
    let mut views = StudentViews::new(&camera, envs, "actor-0", true)?;
    let net = ActorCritic::new(&ModelConfig { hidden: vec![32], ..ModelConfig::default() }, tch::Device::Cpu, 1)?;
    let mut teacher = ActingPolicy { net, version: 0, state: None };
    let mut student = ActingStudent::new(StudentPolicy::new(&student_config, tch::Device::Cpu, 2)?, 0, envs);
    let handle = tokio::runtime::Handle::current();

    let mut collect = move |steps: usize, seq: u64| {
        let client = client.clone();
        let mut segment = |q| Ok(handle.block_on(client.segment(q))?);
        let header = DistillHeader { run_id: run, actor_id: "actor-0", chunk_seq: seq, beta: 1.0, seed: 5 };
        collect_distill_chunk(&mut shard, &mut views, &mut teacher, &mut student, &mut segment, steps, &header)
    };
    let up = tokio::task::block_in_place(|| collect(steps, 0))?;
    assert_eq!(up.failed_masks, 0, "the service answered every frame");
    lo.stop().await;

    let started = std::time::Instant::now();
    let (down, too_many) = tokio::task::block_in_place(|| (collect(steps, 1), collect(MAX_LOST_IN_A_ROW as usize, 2)));
    eprintln!("{} failing steps took {:.1} s", MAX_LOST_IN_A_ROW, started.elapsed().as_secs_f64());
    let down = down?;
    assert_eq!(down.failed_masks as usize, steps * envs, "every frame of the chunk lost its mask");
    let flagged = down.cloud.to_f16()?.chunks_exact(4).filter(|p| p[3].to_f32() > 0.5).count();
    assert_eq!(flagged, 0, "a lost mask flags no point");
    assert_eq!(down.num_steps as usize, steps, "the chunk is whole");
    let err = too_many.err().ok_or("30 more failed requests in a row must end the collection")?;
    assert!(format!("{err:#}").contains("in a row"), "the error says why: {err:#}");
    Ok(())
}
