//! The PPO-update benchmark: repeated minibatch steps (forward of actor and critic, PPO loss,
//! backward, gradient-norm clip, Adam) of the SPEC §6 teacher on a fixed synthetic minibatch.
//! `samples_per_s` counts minibatch samples; `gflops` counts 3× the forward matrix-product FLOPs
//! (forward + two backward products per layer), so it is comparable with the CPU's FMA peak.
use std::time::Instant;

use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

use promptpick_common::models::{ActorCritic, ModelConfig, RecurrentState};

use crate::algorithms::{AlgorithmError, Ppo, PpoConfig, Precision, cpu_has_native_bf16};
use crate::storage::MiniBatch;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BenchNet {
    Mlp,
    Lstm,
}

impl std::str::FromStr for BenchNet {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "mlp" => Ok(BenchNet::Mlp),
            "lstm" => Ok(BenchNet::Lstm),
            other => Err(format!("net must be mlp or lstm, got `{other}`")),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoUpdateBenchSpec {
    pub net: BenchNet,
    /// Samples per minibatch step (LSTM: `batch / seq_len` sequences of `seq_len` steps).
    pub batch: i64,
    pub precision: Precision,
    /// Timed duration, after a short warm-up.
    pub seconds: f64,
    /// libtorch intra-op threads (`tch::set_num_threads`); `None` = all available cores.
    pub threads: Option<i32>,
    /// Sequence length of the LSTM minibatch.
    pub seq_len: i64,
    pub device: BenchDevice,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BenchDevice {
    Cpu,
    /// CUDA when available, else the CPU (the learner's choice).
    Auto,
}

impl Default for PpoUpdateBenchSpec {
    fn default() -> Self {
        Self {
            net: BenchNet::Mlp,
            batch: 4096,
            precision: Precision::Fp32,
            seconds: 10.0,
            threads: None,
            seq_len: 32,
            device: BenchDevice::Auto,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoUpdateBench {
    pub net: BenchNet,
    pub batch: i64,
    pub precision: Precision,
    pub device: String,
    pub threads: i32,
    pub steps: u64,
    pub seconds: f64,
    pub samples_per_s: f64,
    pub gflops: f64,
    pub forward_mflop_per_sample: f64,
    /// Whether the CPU has native bf16 dot products (AVX-512 BF16); without them a CPU bf16 result
    /// measures libtorch's software conversion, not bf16 arithmetic.
    #[serde(default)]
    pub cpu_native_bf16: bool,
}

fn synthetic_minibatch(ppo: &Ppo, spec: &PpoUpdateBenchSpec, device: Device) -> Result<MiniBatch, AlgorithmError> {
    let cfg = &ppo.policy.config;
    let f = (Kind::Float, device);
    let (lead, seq): (Vec<i64>, _) = match spec.net {
        BenchNet::Mlp => (vec![spec.batch], None),
        BenchNet::Lstm => {
            let k = spec.batch / spec.seq_len;
            let state = RecurrentState::zeros(cfg, k, device);
            // Roughly one episode start per 100 steps, as with 10 s episodes at 10 Hz.
            let starts = Tensor::f_rand([spec.seq_len, k], f)?.f_lt(0.01)?.f_to_kind(Kind::Float)?;
            (vec![spec.seq_len, k], Some((state, starts)))
        }
    };
    let with = |tail: &[i64]| [lead.as_slice(), tail].concat();
    let obs = Tensor::f_randn(with(&[cfg.obs_dim]).as_slice(), f)?;
    let actions = Tensor::f_randn(with(&[cfg.action_dim]).as_slice(), f)?;
    let mut mb = MiniBatch {
        obs,
        actions,
        old_log_probs: Tensor::f_zeros(lead.as_slice(), f)?,
        old_values: Tensor::f_randn(lead.as_slice(), f)?,
        advantages: Tensor::f_randn(lead.as_slice(), f)?,
        returns: Tensor::f_randn(lead.as_slice(), f)?,
        old_mean: Tensor::f_zeros(with(&[cfg.action_dim]).as_slice(), f)?,
        old_std: Tensor::f_ones(with(&[cfg.action_dim]).as_slice(), f)?,
        behaviour_weight: None,
        sequence: seq,
    };
    // Old log-probs and means from the initial policy keep the ratio near 1, as in a real update.
    let eval = tch::no_grad(|| {
        let seq = mb
            .sequence
            .as_ref()
            .map(|(start, episode_starts)| promptpick_common::models::SequenceContext { start, episode_starts });
        ppo.policy.evaluate(&mb.obs, &mb.actions, seq)
    })?;
    mb.old_log_probs = eval.log_prob;
    mb.old_mean = eval.mean;
    Ok(mb)
}

/// Runs the benchmark described by `spec`.
pub fn run_ppo_update_bench(spec: &PpoUpdateBenchSpec) -> Result<PpoUpdateBench, AlgorithmError> {
    if spec.batch <= 0 || (spec.net == BenchNet::Lstm && (spec.seq_len <= 0 || spec.batch % spec.seq_len != 0)) {
        return Err(AlgorithmError::Config(format!(
            "bench: batch {} must be positive (and a multiple of seq_len {} for the LSTM)",
            spec.batch, spec.seq_len
        )));
    }
    let threads = spec.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get() as i32));
    tch::set_num_threads(threads);
    let device = match spec.device {
        BenchDevice::Cpu => Device::Cpu,
        BenchDevice::Auto => Device::cuda_if_available(),
    };
    let model = match spec.net {
        BenchNet::Mlp => ModelConfig::default(),
        BenchNet::Lstm => ModelConfig::teacher_lstm(),
    };
    let config = PpoConfig { precision: spec.precision, ..PpoConfig::default() };
    let mut ppo = Ppo::new(ActorCritic::new(&model, device, 1)?, config)?;
    let mb = synthetic_minibatch(&ppo, spec, device)?;
    for _ in 0..3 {
        ppo.train_step(&mb)?;
    }
    let start = Instant::now();
    let mut steps = 0u64;
    while steps == 0 || start.elapsed().as_secs_f64() < spec.seconds {
        ppo.train_step(&mb)?;
        steps += 1;
    }
    if device.is_cuda() {
        tch::Cuda::synchronize(0);
    }
    let seconds = start.elapsed().as_secs_f64();
    let samples_per_s = (steps as f64 * spec.batch as f64) / seconds;
    let forward_flop = 2.0 * model.forward_macs_per_sample();
    Ok(PpoUpdateBench {
        net: spec.net,
        batch: spec.batch,
        precision: spec.precision,
        device: format!("{device:?}"),
        threads,
        steps,
        seconds,
        samples_per_s,
        gflops: samples_per_s * 3.0 * forward_flop / 1e9,
        forward_mflop_per_sample: forward_flop / 1e6,
        cpu_native_bf16: cpu_has_native_bf16(),
    })
}
