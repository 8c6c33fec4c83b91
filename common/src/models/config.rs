//! The serde description of a teacher network: which variant and which sizes. It is written into
//! every weights file's metadata so a loader can rebuild the network before filling it.
use serde::{Deserialize, Serialize};

/// Which body sits in front of the actor and critic heads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NetKind {
    /// Feed-forward MLPs on the (normalised) observation.
    Mlp,
    /// One LSTM layer before each MLP. The actor and the critic each own a separate LSTM (rsl_rl's
    /// `ActorCriticRecurrent` layout): value gradients then cannot disturb the policy's memory, at
    /// twice the recurrent cost.
    Lstm,
}

/// Architecture of the teacher actor-critic (SPEC §6). Defaults are the SPEC's MLP teacher.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelConfig {
    /// Network variant, `mlp` or `lstm`.
    pub kind: NetKind,
    /// Observation width; 205 for the privileged teacher vector (SPEC §4).
    pub obs_dim: i64,
    /// Action width; 6 arm + 5 hand targets (SPEC §3).
    pub action_dim: i64,
    /// Hidden widths of both the actor and the critic MLP (ELU between layers).
    pub hidden: Vec<i64>,
    /// Width of the LSTM layer (only used by `kind = "lstm"`).
    pub lstm_hidden: i64,
    /// Initial value of the state-independent log standard deviation of the actions; 0 means σ = 1,
    /// as rsl_rl's `init_noise_std = 1.0`.
    pub init_log_std: f64,
    /// Per action dimension initial log standard deviations (arm joints, then hand servos),
    /// overriding `init_log_std` when given; empty (the default) means `init_log_std` everywhere.
    pub init_log_std_per_dim: Vec<f64>,
    /// Per action dimension offset added to the actor's output bias at initialisation, so the
    /// untrained policy's mean action starts there instead of near 0 (e.g. −0.6 on the five hand
    /// servos: a servo target of 0.2, the hand nearly open, where 0 means half closed). Empty (the
    /// default): no offset. Only the initial weights change; training moves the bias freely.
    pub init_action_mean_per_dim: Vec<f64>,
    /// Step-to-step correlation ρ of the exploration noise while collecting rollouts: each env's
    /// noise follows ε_t = ρ ε_{t−1} + √(1−ρ²) ξ_t (unit variance at every step, restarted with
    /// each episode), so a sustained push — fingers kept closing, the arm kept rising — is drawn
    /// far more often than with independent steps. 0 is the usual white noise. PPO's ratio uses
    /// the per-step Gaussian density either way (colored-noise PPO, Hollenstein et al. 2024).
    pub action_noise_correlation: f64,
    /// Normalised observations are clipped to ±this many standard deviations.
    pub obs_clip: f64,
    /// Whether the running observation normaliser is applied (stats are saved either way).
    pub normalize_obs: bool,
    /// Whether the critic predicts values in units of the running return statistics.
    pub normalize_value: bool,
}

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            kind: NetKind::Mlp,
            obs_dim: 205,
            action_dim: 11,
            hidden: vec![768, 512, 256],
            lstm_hidden: 768,
            init_log_std: 0.0,
            init_log_std_per_dim: Vec::new(),
            init_action_mean_per_dim: Vec::new(),
            action_noise_correlation: 0.0,
            obs_clip: 5.0,
            normalize_obs: true,
            normalize_value: true,
        }
    }
}

impl ModelConfig {
    /// The SPEC's recurrent teacher: LSTM-768 followed by the 768-512-256 MLPs.
    pub fn teacher_lstm() -> Self {
        Self { kind: NetKind::Lstm, ..Self::default() }
    }

    /// Width of what the MLP heads see: the observation, or the LSTM output.
    pub fn head_input_dim(&self) -> i64 {
        match self.kind {
            NetKind::Mlp => self.obs_dim,
            NetKind::Lstm => self.lstm_hidden,
        }
    }

    /// Number of LSTM memories (0 for the MLP, 2 for the separate actor and critic LSTMs).
    pub fn num_memories(&self) -> i64 {
        match self.kind {
            NetKind::Mlp => 0,
            NetKind::Lstm => 2,
        }
    }

    /// Multiply–accumulate operations of one forward pass of actor + critic for one sample
    /// (matrix products only; activations and element-wise terms are negligible next to them).
    pub fn forward_macs_per_sample(&self) -> f64 {
        let mlp = |out: i64| {
            let mut macs = 0.0;
            let mut width = self.head_input_dim();
            for &h in &self.hidden {
                macs += (width * h) as f64;
                width = h;
            }
            macs + (width * out) as f64
        };
        let lstm = match self.kind {
            NetKind::Mlp => 0.0,
            NetKind::Lstm => 2.0 * (4 * self.lstm_hidden * (self.obs_dim + self.lstm_hidden)) as f64,
        };
        mlp(self.action_dim) + mlp(1) + lstm
    }

    /// The fields that make `other` a different network from this one (which tensors exist and
    /// their shapes, and how the inputs and the value are scaled), by name; empty when a weights
    /// file saved for `other` can start this network. The `init_*` settings and the exploration
    /// noise's correlation only shape a fresh network or the sampling, so they may differ.
    pub fn architecture_differences(&self, other: &ModelConfig) -> Vec<&'static str> {
        let mut differ = Vec::new();
        let mut check = |name: &'static str, same: bool| {
            if !same {
                differ.push(name);
            }
        };
        check("kind", self.kind == other.kind);
        check("obs_dim", self.obs_dim == other.obs_dim);
        check("action_dim", self.action_dim == other.action_dim);
        check("hidden", self.hidden == other.hidden);
        check("lstm_hidden", self.kind == NetKind::Mlp || self.lstm_hidden == other.lstm_hidden);
        check("obs_clip", self.obs_clip == other.obs_clip);
        check("normalize_obs", self.normalize_obs == other.normalize_obs);
        check("normalize_value", self.normalize_value == other.normalize_value);
        differ
    }

    /// Rejects sizes that cannot build a network, naming the offending field.
    pub fn validate(&self) -> Result<(), String> {
        if self.obs_dim <= 0 || self.action_dim <= 0 {
            return Err(format!(
                "model: obs_dim ({}) and action_dim ({}) must be positive",
                self.obs_dim, self.action_dim
            ));
        }
        if self.hidden.iter().any(|&h| h <= 0) {
            return Err(format!("model: every hidden width must be positive, got {:?}", self.hidden));
        }
        if self.kind == NetKind::Lstm && self.lstm_hidden <= 0 {
            return Err(format!("model: lstm_hidden must be positive, got {}", self.lstm_hidden));
        }
        if !self.init_log_std_per_dim.is_empty() && self.init_log_std_per_dim.len() as i64 != self.action_dim {
            return Err(format!(
                "model: init_log_std_per_dim has {} values, expected none or action_dim = {}",
                self.init_log_std_per_dim.len(),
                self.action_dim
            ));
        }
        if !self.init_action_mean_per_dim.is_empty() && self.init_action_mean_per_dim.len() as i64 != self.action_dim {
            return Err(format!(
                "model: init_action_mean_per_dim has {} values, expected none or action_dim = {}",
                self.init_action_mean_per_dim.len(),
                self.action_dim
            ));
        }
        if self.init_action_mean_per_dim.iter().any(|v| !(v.is_finite() && v.abs() <= 1.0)) {
            return Err(format!(
                "model: init_action_mean_per_dim must lie in [−1, 1] (the executed action range), got {:?}",
                self.init_action_mean_per_dim
            ));
        }
        if self.init_log_std_per_dim.iter().any(|v| !v.is_finite()) {
            return Err(format!("model: init_log_std_per_dim must be finite, got {:?}", self.init_log_std_per_dim));
        }
        if !(0.0..1.0).contains(&self.action_noise_correlation) {
            return Err(format!(
                "model: action_noise_correlation must lie in [0, 1), got {}",
                self.action_noise_correlation
            ));
        }
        if self.obs_clip.is_nan() || self.obs_clip <= 0.0 {
            return Err(format!("model: obs_clip must be positive, got {}", self.obs_clip));
        }
        Ok(())
    }
}
