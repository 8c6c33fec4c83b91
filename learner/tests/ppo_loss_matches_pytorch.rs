//! The PPO minibatch loss and every parameter gradient agree with an independent PyTorch
//! implementation (`tests/py/ppo_loss_reference.py`) to 1e-5, for the MLP and the LSTM teacher.
use std::collections::HashMap;
use std::error::Error;
use std::path::{Path, PathBuf};
use std::process::Command;

use tch::{Device, Kind, Tensor};

use promptpick_common::models::{
    ActorCritic, ModelConfig, NetKind, RecurrentState, decode_tensors, encode_tensors, seeded,
};
use promptpick_learner::algorithms::{Ppo, PpoConfig};
use promptpick_learner::storage::MiniBatch;

type Res = Result<(), Box<dyn Error>>;

fn python() -> PathBuf {
    let py = Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    assert!(
        py.exists(),
        "{} is missing: this test compares against PyTorch and cannot pass without the project venv \
         (create it with the README's set-up command)",
        py.display()
    );
    py
}

fn max_abs_diff(a: &Tensor, b: &Tensor) -> Result<f64, tch::TchError> {
    f64::try_from((a - b).abs().max())
}

/// Every random tensor of one fixture, drawn in one seeded section.
struct Draws {
    obs_stats: Tensor,
    value_stats: Tensor,
    log_std: Tensor,
    state: Option<RecurrentState>,
    obs: Tensor,
    actions: Tensor,
    log_prob_offset: Tensor,
    old_values: Tensor,
    advantages: Tensor,
    returns: Tensor,
    old_mean: Tensor,
    old_std: Tensor,
}

/// The fixture's draws under `seeded::with_seed`, which holds the lock on libtorch's one global
/// generator: drawn unlocked, they interleaved with the other test's network initialisation and the
/// fixture changed from run to run (once a ratio landed on the clip boundary and the log-std
/// gradients differed by 1.3e-5).
fn draw_fixture(model: &ModelConfig, lead: &[i64], recurrent_envs: Option<i64>) -> Draws {
    let f = (Kind::Float, Device::Cpu);
    let with = |tail: &[i64]| [lead, tail].concat();
    seeded::with_seed(5, || Draws {
        obs_stats: Tensor::randn([64, model.obs_dim], f) * 2.0 + 0.5,
        value_stats: Tensor::randn([64, 1], f) * 3.0 - 1.0,
        log_std: Tensor::randn([model.action_dim], f) * 0.3,
        state: recurrent_envs.map(|k| RecurrentState {
            h: Tensor::randn([2, k, model.lstm_hidden], f) * 0.5,
            c: Tensor::randn([2, k, model.lstm_hidden], f) * 0.5,
        }),
        obs: Tensor::randn(with(&[model.obs_dim]).as_slice(), f) * 2.0,
        actions: Tensor::randn(with(&[model.action_dim]).as_slice(), f),
        log_prob_offset: Tensor::randn(lead, f) * 0.3,
        old_values: Tensor::randn(lead, f) * 2.0,
        advantages: Tensor::randn(lead, f) * 1.5 + 0.2,
        returns: Tensor::randn(lead, f) * 2.0,
        old_mean: Tensor::randn(with(&[model.action_dim]).as_slice(), f) * 0.2,
        old_std: Tensor::rand(with(&[model.action_dim]).as_slice(), f) + 0.5,
    })
}

fn check_against_pytorch(model: ModelConfig) -> Res {
    let mut policy = ActorCritic::new(&model, Device::Cpu, 11)?;
    let (lead, recurrent_envs) = match model.kind {
        NetKind::Mlp => (vec![48i64], None),
        NetKind::Lstm => (vec![4i64, 6], Some(6)),
    };
    let d = draw_fixture(&model, &lead, recurrent_envs);
    // Non-trivial normaliser statistics, so the normalisations are part of what is compared.
    policy.obs_norm.update(&d.obs_stats)?;
    policy.value_norm.update(&d.value_stats)?;
    tch::no_grad(|| {
        let mut ls = policy.log_std.shallow_clone();
        ls.copy_(&d.log_std);
    });
    let ppo_cfg = PpoConfig { entropy_coef: 0.01, value_loss_coef: 0.7, bounds_loss_coef: 0.5, ..PpoConfig::default() };
    let mut ppo = Ppo::new(policy, ppo_cfg)?;

    let seq = d.state.map(|state| {
        let starts = Tensor::from_slice(&[
            0.0f32, 0., 0., 0., 0., 0., 0., 1., 0., 0., 0., 0., 0., 0., 0., 0., 1., 0., 0., 1., 0., 0., 0., 0.,
        ])
        .view([4, 6]);
        (state, starts)
    });
    // Old log-probs near the current ones, so that some ratios are clipped and some are not.
    let old_log_probs = tch::no_grad(|| {
        let s = seq
            .as_ref()
            .map(|(start, episode_starts)| promptpick_common::models::SequenceContext { start, episode_starts });
        ppo.policy.evaluate(&d.obs, &d.actions, s).map(|e| (e.log_prob, e.mean))
    })?;
    // The bounds limit at the median |action mean|, so that half of the means lie beyond it and
    // the bounds loss and its gradient are part of what is compared.
    let mut magnitudes: Vec<f32> = Vec::<f32>::try_from(old_log_probs.1.abs().flatten(0, -1))?;
    magnitudes.sort_by(f32::total_cmp);
    ppo.config.bounds_limit = f64::from(magnitudes[magnitudes.len() / 2]);
    assert!(ppo.config.bounds_limit > 0.0, "a fixture with nonzero action means");
    let old_log_probs = old_log_probs.0 + d.log_prob_offset;
    let mb = MiniBatch {
        obs: d.obs,
        actions: d.actions,
        old_log_probs,
        old_values: d.old_values,
        advantages: d.advantages,
        returns: d.returns,
        old_mean: d.old_mean,
        old_std: d.old_std,
        behaviour_weight: None,
        sequence: seq,
    };

    let dir = tempfile::tempdir()?;
    std::fs::write(dir.path().join("weights.safetensors"), ppo.policy.to_safetensors_bytes()?)?;
    let mut batch: Vec<(&str, &Tensor)> = vec![
        ("obs", &mb.obs),
        ("actions", &mb.actions),
        ("old_log_probs", &mb.old_log_probs),
        ("old_values", &mb.old_values),
        ("advantages", &mb.advantages),
        ("returns", &mb.returns),
        ("old_mean", &mb.old_mean),
        ("old_std", &mb.old_std),
    ];
    if let Some((state, starts)) = &mb.sequence {
        batch.extend([("h0", &state.h), ("c0", &state.c), ("episode_starts", starts)]);
    }
    std::fs::write(dir.path().join("batch.safetensors"), encode_tensors(batch, HashMap::new())?)?;
    let config = serde_json::json!({ "model": model, "ppo": ppo.config });
    std::fs::write(dir.path().join("config.json"), config.to_string())?;

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/ppo_loss_reference.py");
    let out = Command::new(python()).arg(&script).arg(dir.path()).output()?;
    assert!(out.status.success(), "reference script failed: {}", String::from_utf8_lossy(&out.stderr));
    let (reference, _) = decode_tensors(&std::fs::read(dir.path().join("reference.safetensors"))?, Device::Cpu)?;
    let reference: HashMap<String, Tensor> = reference.into_iter().collect();
    let get = |k: &str| reference.get(k).ok_or_else(|| format!("reference lacks `{k}`"));

    let loss = ppo.minibatch_loss(&mb)?;
    let params = ppo.policy.parameters();
    for (_, p) in &params {
        let mut p = p.shallow_clone();
        p.zero_grad();
    }
    loss.terms.total.backward();
    let terms = [
        ("loss.total", &loss.terms.total),
        ("loss.policy", &loss.terms.policy),
        ("loss.value", &loss.terms.value),
        ("loss.entropy", &loss.terms.entropy),
        ("kl", &loss.kl),
    ];
    for (name, ours) in terms {
        let d = max_abs_diff(&ours.reshape([1]), get(name)?)?;
        assert!(d <= 1e-5, "{name}: |rust − pytorch| = {d:e}");
    }
    // The fixture must exercise the clip: not every ratio inside [1 − ε, 1 + ε], not all outside.
    let clip_fraction = f64::try_from(&loss.terms.clip_fraction)?;
    assert!(clip_fraction > 0.0 && clip_fraction < 1.0, "clip fraction {clip_fraction}");
    let mut worst = 0.0f64;
    for (name, p) in &params {
        let ours = p.grad();
        assert!(ours.defined(), "{name} got no gradient");
        let d = max_abs_diff(&ours, get(&format!("grad.{name}"))?)?;
        assert!(d <= 1e-5, "grad of {name}: max |rust − pytorch| = {d:e}");
        worst = worst.max(d);
        assert!(f64::try_from(ours.abs().max())? > 0.0, "grad of {name} is identically zero");
    }
    println!("{:?}: largest gradient difference {worst:e} over {} parameters", model.kind, params.len());
    Ok(())
}

#[test]
fn mlp_ppo_loss_and_gradients_match_pytorch_to_1e5() -> Res {
    check_against_pytorch(ModelConfig { obs_dim: 9, action_dim: 3, hidden: vec![16, 8], ..ModelConfig::default() })
}

#[test]
fn lstm_ppo_loss_and_gradients_match_pytorch_to_1e5() -> Res {
    check_against_pytorch(ModelConfig {
        kind: NetKind::Lstm,
        obs_dim: 7,
        action_dim: 2,
        hidden: vec![12],
        lstm_hidden: 10,
        ..ModelConfig::default()
    })
}
