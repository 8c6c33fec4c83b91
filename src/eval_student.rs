//! Evaluating a student the way it will run on a robot: each step the shard's camera frames go to
//! the segmentation service (prompted with the target's box on an episode's first frame, tracked
//! after), the masked clouds and the proprioception go to the student, and its actions drive the
//! shard. `with_loopback_segmenter` starts the service (its `synthetic` backend unless the config
//! says otherwise) on a real Zenoh loopback for the CLI.
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use promptpick_actors::camera::CameraConfig;
use promptpick_actors::sim::{STUDENT_PROPRIO_DIM, Shard};
use promptpick_actors::student_view::StudentViews;
use promptpick_common::keys::RunId;
use promptpick_common::models::{StudentPolicy, StudentState};
use promptpick_common::protocol::{FrameQuery, MaskReply};
use promptpick_common::segmenter_client::{ClientConfig, SegmenterClient};
use promptpick_segmenter::ServiceConfig;
use promptpick_segmenter::loopback::Loopback;
use promptpick_segmenter::service::make_backend;
use tch::{Kind, Tensor};

use crate::eval::{EvalPolicy, write_actions};

/// Where a frame's masks come from.
pub type Segment<'a> = Box<dyn FnMut(Vec<FrameQuery>) -> anyhow::Result<MaskReply> + 'a>;

/// Runs a student in the evaluation loop. Its segmentation service must not have seen another
/// `StudentEval`'s streams: stream ids are counted per instance (`eval-0`, `eval-1`, … one per
/// shard), which makes an evaluation's masks depend only on the command, not on what the process
/// evaluated before — so a `report` cell equals the `eval` of the same cell.
pub struct StudentEval<'a> {
    pub net: &'a StudentPolicy,
    camera: CameraConfig,
    segment: Segment<'a>,
    /// Shards begun so far (names the next shard's streams).
    shards_begun: u64,
    views: Option<StudentViews>,
    state: Option<StudentState>,
    cloud: Vec<f32>,
    proprio: Vec<f32>,
}

impl<'a> StudentEval<'a> {
    /// `camera.cloud_points` is set to the student's `num_points`.
    pub fn new(net: &'a StudentPolicy, camera: &CameraConfig, segment: Segment<'a>) -> Self {
        let camera = CameraConfig { cloud_points: net.config.num_points as usize, ..camera.clone() };
        Self { net, camera, segment, shards_begun: 0, views: None, state: None, cloud: Vec::new(), proprio: Vec::new() }
    }
}

impl EvalPolicy for StudentEval<'_> {
    fn begin(&mut self, shard: &Shard) -> anyhow::Result<()> {
        let m = shard.num_envs();
        // New stream ids per shard (seed): the service must not track across shards. The synthetic
        // backend seeds each stream from its id, so the ids must not come from the clock.
        let client = format!("eval-{}", self.shards_begun);
        self.shards_begun += 1;
        // Frames carry the true instance ids: the synthetic backend derives its imperfect masks from
        // them (as in training, `student.send_ground_truth`); without them every mask came back empty.
        self.views = Some(StudentViews::new(&self.camera, m, &client, true)?);
        self.state = Some(self.net.zero_state(m as i64));
        Ok(())
    }

    fn act(&mut self, shard: &Shard, actions: &mut [f32]) -> anyhow::Result<()> {
        let (Some(views), Some(state)) = (self.views.as_mut(), self.state.as_ref()) else {
            anyhow::bail!("StudentEval::act before begin");
        };
        let m = shard.num_envs() as i64;
        let queries = views.queries(shard).context("rendering the student's view")?;
        let reply = (self.segment)(queries).context("segmenting the frames")?;
        views.apply(&reply).context("applying the masks")?;
        views.clouds(&mut self.cloud);
        self.proprio.resize(shard.num_envs() * STUDENT_PROPRIO_DIM, 0.0);
        shard.student_proprio(&mut self.proprio);
        let prop = Tensor::from_slice(&self.proprio).view([m, STUDENT_PROPRIO_DIM as i64]);
        let pts = Tensor::from_slice(&self.cloud).view([m, views.num_points() as i64, 4]);
        let (action, next) = self.net.step(&prop, &pts, state)?;
        self.state = Some(next);
        write_actions(&action, actions)
    }

    fn episodes_ended(&mut self, done: &[u8]) -> anyhow::Result<()> {
        if let Some(state) = self.state.as_mut() {
            state.reset_where(&Tensor::from_slice(done).to_kind(Kind::Float))?;
        }
        if let Some(views) = self.views.as_mut() {
            for (env, _) in done.iter().enumerate().filter(|(_, d)| **d != 0) {
                views.episode_finished(env);
            }
        }
        Ok(())
    }
}

/// `base` with the synthetic backend's miss rates (visible and occluded) multiplied by
/// `miss_scale` and its switch-to-a-neighbour rates by `switch_scale`, each clamped to [0, 1]
/// (1 and 1 keep the calibrated defaults of docs/segmenter.md).
pub fn scaled_synthetic(base: &ServiceConfig, miss_scale: f64, switch_scale: f64) -> ServiceConfig {
    let mut service = base.clone();
    let syn = &mut service.synthetic;
    let scaled = |p: f64, k: f64| (p * k).clamp(0.0, 1.0);
    (syn.miss_base, syn.miss_occluded) = (scaled(syn.miss_base, miss_scale), scaled(syn.miss_occluded, miss_scale));
    (syn.switch_base, syn.switch_occluded) =
        (scaled(syn.switch_base, switch_scale), scaled(syn.switch_occluded, switch_scale));
    service
}

/// Starts the segmentation service described by `service` on a loopback Zenoh session, waits for
/// it, runs `body` with a blocking mask function, and stops the service.
pub fn with_loopback_segmenter<T>(
    service: ServiceConfig,
    body: impl FnOnce(Segment<'_>) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let run = RunId::new(service.run.clone())?;
    let (loopback, client) = runtime.block_on(async {
        let backend = make_backend(&service)?;
        let loopback = Loopback::start(service, backend).await?;
        let session = loopback.client_session().await?;
        let client = Arc::new(SegmenterClient::new(session, &run, ClientConfig::default()));
        client.wait_present(Duration::from_secs(20)).await?;
        anyhow::Ok((loopback, client))
    })?;
    let handle = runtime.handle().clone();
    let segment: Segment<'_> = Box::new(move |q| Ok(handle.block_on(client.segment(q))?));
    let out = body(segment);
    runtime.block_on(loopback.stop());
    out
}
