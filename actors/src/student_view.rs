//! What the student sees of a shard (SPEC §2, §4): for every env, the fixed camera's frame turned
//! into an N-point cloud whose 4th channel says which points the segmenter assigns to the target.
//! The segmenter is prompted with the target's projected box on an episode's first frame and
//! tracks it after, exactly as at deployment; one request per shard step carries every env's frame
//! so that the service can batch across envs and actors.
//!
//! Use: [`StudentViews::queries`] after a step (renders and builds the request), send it with
//! `common::segmenter_client`, [`StudentViews::apply`] the reply, read [`StudentViews::clouds`];
//! call [`StudentViews::episode_finished`] for every env the shard auto-reset.

use promptpick_common::protocol::{self, FrameQuery, GroundTruth, MaskReply, Prompt, StreamId};

use crate::camera::{CameraConfig, CameraConfigError, Frame, PointCloud, Renderer};
use crate::geometry::{SceneGeometry, instance_of_object};
use crate::sim::Shard;
use crate::view;

/// Why a view could not be built or a reply not applied.
#[derive(Debug, thiserror::Error)]
pub enum StudentViewError {
    #[error("camera: {0}")]
    Camera(#[from] CameraConfigError),
    #[error("building the mask request: {0}")]
    Protocol(#[from] protocol::ProtocolError),
    #[error("the segmenter refused the whole request: {0}")]
    Refused(String),
    #[error("the reply has {got} outcomes for {want} frames")]
    OutcomeCount { got: usize, want: usize },
    #[error("outcome {index} is for stream {got:?}, expected env {env} episode {episode}")]
    WrongStream { index: usize, got: StreamId, env: usize, episode: u64 },
}

/// Per-env camera state of one shard.
pub struct StudentViews {
    renderer: Renderer,
    scene: SceneGeometry,
    frames: Vec<Frame>,
    clouds: Vec<PointCloud>,
    /// Episode counter per env: the stream id's episode, so a new episode is a new stream.
    episode: Vec<u64>,
    /// Frames already sent in the current episode (the next frame's index).
    frame_index: Vec<u32>,
    client: String,
    /// Send the renderer's instance ids (only the `synthetic` backend needs them).
    ground_truth: bool,
    /// Frames whose segmentation failed this step and were left with an empty mask.
    pub failed_masks: u64,
    /// Steps in a row, up to now, whose whole mask request failed (timed out, refused, malformed
    /// reply); 0 after any step that got its masks.
    pub consecutive_lost: u32,
}

impl StudentViews {
    /// Views for `num_envs` envs; `client` names this actor in stream ids.
    pub fn new(
        camera: &CameraConfig,
        num_envs: usize,
        client: &str,
        ground_truth: bool,
    ) -> Result<Self, StudentViewError> {
        let renderer = Renderer::new(camera)?;
        let frames = (0..num_envs).map(|_| renderer.new_frame()).collect();
        Ok(StudentViews {
            frames,
            clouds: (0..num_envs).map(|_| PointCloud::new(camera.cloud_points)).collect(),
            renderer,
            scene: SceneGeometry::default(),
            episode: vec![0; num_envs],
            frame_index: vec![0; num_envs],
            client: client.to_owned(),
            ground_truth,
            failed_masks: 0,
            consecutive_lost: 0,
        })
    }

    pub fn num_points(&self) -> usize {
        self.renderer.config().cloud_points
    }

    fn stream(&self, env: usize) -> StreamId {
        StreamId { client: self.client.clone(), env: env as u32, episode: self.episode[env] }
    }

    /// Renders every env of `shard`, refills its cloud (mask channel cleared) and returns one query
    /// per env, prompted with the target's box on an episode's first frame.
    pub fn queries(&mut self, shard: &Shard) -> Result<Vec<FrameQuery>, StudentViewError> {
        let min_z = self.renderer.config().cloud_min_z;
        let mut out = Vec::with_capacity(self.frames.len());
        for env in 0..self.frames.len() {
            let prompt_box = view::view_env(shard, env, &mut self.renderer, &mut self.scene, &mut self.frames[env]);
            let frame = &self.frames[env];
            self.clouds[env].fill_from_depth(self.renderer.pinhole(), frame, min_z);
            let first = self.frame_index[env] == 0;
            // A target hidden from the camera on the first frame has no box: prompt with the whole
            // image's centre box would be a lie, so send an empty-area prompt the service refuses
            // for that frame only (its cloud then carries no mask until the next episode).
            let prompt = first.then(|| match prompt_box {
                Some(b) => Prompt::Box { x_min: b.x0, y_min: b.y0, x_max: b.x1, y_max: b.y1 },
                None => Prompt::Points { points: Vec::new() },
            });
            let target = instance_of_object(shard.target_object(env));
            out.push(FrameQuery {
                stream: self.stream(env),
                frame_index: self.frame_index[env],
                frame: wire_frame(frame, self.ground_truth.then_some(target))?,
                prompt,
            });
            self.frame_index[env] += 1;
        }
        Ok(out)
    }

    /// Writes each outcome's mask into its env's cloud. A per-frame error leaves that cloud
    /// unmasked (all zeros, as a segmenter that sees nothing) and is counted, not fatal: one bad
    /// frame must not stop an actor.
    pub fn apply(&mut self, reply: &MaskReply) -> Result<(), StudentViewError> {
        if let Some(e) = &reply.error {
            return Err(StudentViewError::Refused(format!("{:?}: {}", e.code, e.message)));
        }
        if reply.outcomes.len() != self.clouds.len() {
            return Err(StudentViewError::OutcomeCount { got: reply.outcomes.len(), want: self.clouds.len() });
        }
        for (env, outcome) in reply.outcomes.iter().enumerate() {
            if outcome.stream.env as usize != env || outcome.stream.episode != self.episode[env] {
                return Err(StudentViewError::WrongStream {
                    index: env,
                    got: outcome.stream.clone(),
                    env,
                    episode: self.episode[env],
                });
            }
            self.consecutive_lost = 0;
            match outcome.mask.as_ref().map(|m| m.unpack()) {
                Some(Ok(pixels)) => self.clouds[env].apply_mask(&pixels),
                _ => {
                    self.clouds[env].apply_mask(&[]);
                    self.failed_masks += 1;
                }
            }
        }
        Ok(())
    }

    /// The step's mask request failed as a whole: every cloud goes unmasked (as a segmenter that
    /// sees nothing), and the loss is counted. A service that is slow for a moment costs the masks
    /// of the frames it missed, not the actor; its tracker re-prompts at the next episode.
    pub fn lose_masks(&mut self) {
        for cloud in &mut self.clouds {
            cloud.apply_mask(&[]);
        }
        self.failed_masks += self.clouds.len() as u64;
        self.consecutive_lost += 1;
    }

    /// Every env's cloud, `[M, N, 4]` flattened.
    pub fn clouds(&self, out: &mut Vec<f32>) {
        out.clear();
        for c in &self.clouds {
            out.extend_from_slice(c.as_flat());
        }
    }

    /// The env's episode ended (the shard reset it): its next frame starts a new, prompted stream.
    pub fn episode_finished(&mut self, env: usize) {
        self.episode[env] += 1;
        self.frame_index[env] = 0;
    }

    /// The pixel (row-major index) point `k` of `env`'s cloud was taken from, if any.
    pub fn pixel_of(&self, env: usize, k: usize) -> Option<usize> {
        let px = *self.clouds.get(env)?.pixels.get(k)?;
        (px != crate::camera::NO_PIXEL).then_some(px as usize)
    }

    /// The last rendered frame of `env` (for pictures and debugging).
    pub fn frame(&self, env: usize) -> &Frame {
        &self.frames[env]
    }
}

/// The protocol form of a rendered frame: colour, depth (0 where nothing was hit), and the instance
/// ids only when `target` is given.
pub fn wire_frame(frame: &Frame, target: Option<u16>) -> Result<protocol::Frame, protocol::ProtocolError> {
    let (w, h) = (frame.width as u64, frame.height as u64);
    let colour: Vec<u8> = frame.color.iter().flatten().copied().collect();
    let depth: Vec<f32> = frame.depth.iter().map(|&d| if d.is_finite() { d } else { 0.0 }).collect();
    let ground_truth = match target {
        Some(target_id) => {
            Some(GroundTruth { instance_ids: protocol::Tensor::from_u16(&[h, w], &frame.instance)?, target_id })
        }
        None => None,
    };
    Ok(protocol::Frame {
        width: frame.width as u32,
        height: frame.height as u32,
        colour: protocol::Tensor::from_u8(&[h, w, 3], &colour)?,
        depth: Some(protocol::Tensor::from_f32(&[h, w], &depth)?),
        ground_truth,
    })
}
