//! The serde description of a student network (SPEC §6): cloud size, encoder widths, which memory
//! and its sizes. Written into every student weights file so a loader can rebuild the network.
use serde::{Deserialize, Serialize};

/// The temporal memory between the per-step encoder and the action head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MemoryKind {
    /// Three causal dilated temporal convolutions over the last `cnn_window()` step features.
    Cnn1d,
    /// One LSTM layer carrying `(h, c)` across the episode.
    Lstm,
    /// Pre-norm causal self-attention layers over a sliding context of `context` steps.
    Transformer,
}

/// How the Transformer learns the order of its context.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PositionKind {
    /// Fixed sine/cosine code of the step index within the episode (no parameters, any length).
    Sinusoidal,
    /// A learned embedding per step index within the episode, the last row reused past `max_positions`.
    Learned,
}

/// Centre of the workspace (the table area objects are dropped on, x 0.3–0.75 m, |y| ≤ 0.3 m, and
/// the hand above it), base frame, metres.
pub const WORKSPACE_CENTER: [f64; 3] = [0.5, 0.0, 0.1];
/// Half the workspace's extent, metres.
pub const WORKSPACE_SCALE: f64 = 0.25;

/// Architecture of the student policy. Defaults are the SPEC's sizes, scaled to the CPU budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StudentConfig {
    /// `cnn1d`, `lstm` or `transformer`.
    pub memory: MemoryKind,
    /// Proprioception width; 43 (SPEC §4).
    pub proprio_dim: i64,
    /// Action width; 11 (SPEC §3).
    pub action_dim: i64,
    /// Points per cloud N; each point is (x, y, z, mask flag).
    pub num_points: i64,
    /// Subtracted from every point's (x, y, z) before the per-point MLP (m, base frame): the
    /// workspace centre, so the network sees coordinates around zero.
    pub cloud_center: [f64; 3],
    /// Then divided by this (m): coordinates of the workspace land in about ±1, so a centimetre is
    /// a visible change for the first layer (raw metres vary by a few tenths across the scene).
    pub cloud_scale: f64,
    /// Widths of the shared per-point MLP (ELU after every layer, then max-pooling).
    pub point_mlp: Vec<i64>,
    /// Width of the per-step feature that enters the memory.
    pub feature_dim: i64,
    /// Channels of each temporal convolution.
    pub cnn_channels: i64,
    /// Kernel size of each temporal convolution.
    pub cnn_kernel: i64,
    /// Dilation of each temporal convolution, one entry per layer (three in the SPEC).
    pub cnn_dilations: Vec<i64>,
    /// Width of the LSTM layer.
    pub lstm_hidden: i64,
    /// Transformer model width.
    pub tf_dim: i64,
    pub tf_layers: i64,
    pub tf_heads: i64,
    /// Width of the feed-forward block inside each Transformer layer.
    pub tf_ff_dim: i64,
    /// Steps H each attention layer sees (the current one included); 1 makes the Transformer memoryless.
    pub context: i64,
    pub positions: PositionKind,
    /// Rows of the learned position table (only for `positions = "learned"`).
    pub max_positions: i64,
    /// Hidden widths of the action head MLP (ELU between layers).
    pub head_hidden: Vec<i64>,
    /// Normalised proprioception is clipped to ±this many standard deviations.
    pub obs_clip: f64,
}

impl Default for StudentConfig {
    fn default() -> Self {
        Self {
            memory: MemoryKind::Transformer,
            proprio_dim: 43,
            action_dim: 11,
            num_points: 256,
            cloud_center: WORKSPACE_CENTER,
            cloud_scale: WORKSPACE_SCALE,
            point_mlp: vec![32, 64, 128],
            feature_dim: 256,
            cnn_channels: 256,
            cnn_kernel: 3,
            cnn_dilations: vec![1, 2, 4],
            lstm_hidden: 768,
            tf_dim: 256,
            tf_layers: 3,
            tf_heads: 8,
            tf_ff_dim: 512,
            context: 16,
            positions: PositionKind::Sinusoidal,
            max_positions: 256,
            head_hidden: vec![256, 128],
            obs_clip: 5.0,
        }
    }
}

impl StudentConfig {
    /// The default sizes with another memory.
    pub fn with_memory(memory: MemoryKind) -> Self {
        Self { memory, ..Self::default() }
    }

    /// Steps the CNN sees back from (and including) the current one: 1 + (k − 1)·Σ dilations.
    pub fn cnn_window(&self) -> i64 {
        1 + (self.cnn_kernel - 1) * self.cnn_dilations.iter().sum::<i64>()
    }

    /// Width of the memory's output (the head's input).
    pub fn memory_out_dim(&self) -> i64 {
        match self.memory {
            MemoryKind::Cnn1d => self.cnn_channels,
            MemoryKind::Lstm => self.lstm_hidden,
            MemoryKind::Transformer => self.tf_dim,
        }
    }

    /// Width of one pooled cloud descriptor (the last per-point layer).
    pub fn point_feature_dim(&self) -> i64 {
        self.point_mlp.last().copied().unwrap_or(4)
    }

    /// Rejects sizes that cannot build a network, naming the offending field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("proprio_dim", self.proprio_dim),
            ("action_dim", self.action_dim),
            ("num_points", self.num_points),
            ("feature_dim", self.feature_dim),
            ("cnn_channels", self.cnn_channels),
            ("cnn_kernel", self.cnn_kernel),
            ("lstm_hidden", self.lstm_hidden),
            ("tf_dim", self.tf_dim),
            ("tf_layers", self.tf_layers),
            ("tf_heads", self.tf_heads),
            ("tf_ff_dim", self.tf_ff_dim),
            ("context", self.context),
            ("max_positions", self.max_positions),
        ];
        if let Some((name, v)) = positive.iter().find(|(_, v)| *v <= 0) {
            return Err(format!("student: {name} must be positive, got {v}"));
        }
        let lists = [
            ("point_mlp", &self.point_mlp),
            ("cnn_dilations", &self.cnn_dilations),
            ("head_hidden", &self.head_hidden),
        ];
        if let Some((name, v)) = lists.iter().find(|(_, v)| v.iter().any(|&x| x <= 0)) {
            return Err(format!("student: every entry of {name} must be positive, got {v:?}"));
        }
        if self.point_mlp.is_empty() || self.cnn_dilations.is_empty() {
            return Err("student: point_mlp and cnn_dilations need at least one entry".into());
        }
        if self.tf_dim % self.tf_heads != 0 {
            return Err(format!(
                "student: tf_dim ({}) must be a multiple of tf_heads ({})",
                self.tf_dim, self.tf_heads
            ));
        }
        if self.positions == PositionKind::Sinusoidal && self.tf_dim % 2 != 0 {
            return Err(format!("student: sinusoidal positions need an even tf_dim, got {}", self.tf_dim));
        }
        if !(self.cloud_scale.is_finite() && self.cloud_scale > 0.0) || self.cloud_center.iter().any(|c| !c.is_finite())
        {
            return Err(format!(
                "student: cloud_scale must be positive and cloud_center finite, got {} and {:?}",
                self.cloud_scale, self.cloud_center
            ));
        }
        if self.obs_clip.is_nan() || self.obs_clip <= 0.0 {
            return Err(format!("student: obs_clip must be positive, got {}", self.obs_clip));
        }
        Ok(())
    }
}

/// β of DAgger after `updates` updates: the probability that an actor executes the teacher's action,
/// linear from `start` to `end` over the first `warmup` updates, then `end` (warmup 0: `end` from the
/// start). The learner's schedule and the actors' reading of it both call this.
pub fn beta_schedule(start: f64, end: f64, warmup: u64, updates: u64) -> f64 {
    if updates >= warmup {
        return end;
    }
    start + (end - start) * (updates as f64 / warmup as f64)
}
