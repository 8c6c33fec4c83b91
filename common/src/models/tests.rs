//! Behaviour of the actor-critic that actors and learner rely on: seeded sampling, agreement of the
//! rollout path (`act`) with the training path (`evaluate`), LSTM resets, and weight transport.
use tch::{Device, Kind, Tensor};

use super::*;

fn tiny(kind: NetKind) -> ModelConfig {
    ModelConfig { kind, obs_dim: 6, action_dim: 3, hidden: vec![16, 8], lstm_hidden: 12, ..ModelConfig::default() }
}

fn max_diff(a: &Tensor, b: &Tensor) -> Result<f64, ModelError> {
    Ok(f64::try_from((a - b).abs().max())?)
}

#[test]
fn same_seed_same_actions_other_seed_other_actions() -> Result<(), ModelError> {
    let net = ActorCritic::new(&tiny(NetKind::Mlp), Device::Cpu, 1)?;
    let obs = Tensor::randn([4, 6], (Kind::Float, Device::Cpu));
    let a = net.act(&obs, None, 42)?;
    let b = net.act(&obs, None, 42)?;
    let c = net.act(&obs, None, 43)?;
    assert_eq!(max_diff(&a.action, &b.action)?, 0.0);
    assert!(max_diff(&a.action, &c.action)? > 1e-3);
    Ok(())
}

#[test]
fn evaluate_reproduces_the_log_prob_and_value_of_act() -> Result<(), ModelError> {
    let mut net = ActorCritic::new(&tiny(NetKind::Mlp), Device::Cpu, 2)?;
    net.obs_norm.update(&(Tensor::randn([32, 6], (Kind::Float, Device::Cpu)) * 3.0))?;
    net.value_norm.update(&(Tensor::randn([32, 1], (Kind::Float, Device::Cpu)) * 5.0 + 2.0))?;
    let obs = Tensor::randn([5, 6], (Kind::Float, Device::Cpu));
    let out = net.act(&obs, None, 7)?;
    let eval = net.evaluate(&obs, &out.action, None)?;
    assert!(max_diff(&eval.log_prob, &out.log_prob)? < 1e-5);
    // act reports values in return units, evaluate in the critic's normalised units.
    let denorm = net.value_norm.denormalize(&eval.value.unsqueeze(-1))?.squeeze_dim(-1);
    assert!(max_diff(&denorm, &out.value)? < 1e-4);
    Ok(())
}

#[test]
fn lstm_sequence_with_resets_equals_stepping_with_actor_style_resets() -> Result<(), ModelError> {
    let cfg = tiny(NetKind::Lstm);
    let net = ActorCritic::new(&cfg, Device::Cpu, 3)?;
    let (steps, envs) = (5i64, 3i64);
    let obs = Tensor::randn([steps, envs, 6], (Kind::Float, Device::Cpu));
    // Env 1's episode ends after step 1, env 2's after step 3.
    let dones = Tensor::zeros([steps, envs], (Kind::Float, Device::Cpu));
    let _ = dones.get(1).get(1).fill_(1.0);
    let _ = dones.get(3).get(2).fill_(1.0);
    let mut state = RecurrentState::zeros(&cfg, envs, Device::Cpu);
    let start = state.shallow_clone();
    let (mut actions, mut log_probs) = (Vec::new(), Vec::new());
    for t in 0..steps {
        let out = net.act(&obs.get(t), Some(&state), t)?;
        actions.push(out.action);
        log_probs.push(out.log_prob);
        state = out.state.ok_or(ModelError::Config("recurrent act returned no state".into()))?;
        state.reset_where(&dones.get(t))?;
    }
    let starts = Tensor::cat(&[Tensor::zeros([1, envs], (Kind::Float, Device::Cpu)), dones.narrow(0, 0, steps - 1)], 0);
    let eval = net.evaluate(
        &obs,
        &Tensor::stack(&actions, 0),
        Some(SequenceContext { start: &start, episode_starts: &starts }),
    )?;
    assert!(max_diff(&eval.log_prob, &Tensor::stack(&log_probs, 0))? < 1e-5);
    Ok(())
}

#[test]
fn weights_round_trip_through_safetensors_bytes() -> Result<(), ModelError> {
    for kind in [NetKind::Mlp, NetKind::Lstm] {
        let mut net = ActorCritic::new(&tiny(kind), Device::Cpu, 4)?;
        net.obs_norm.update(&Tensor::randn([10, 6], (Kind::Float, Device::Cpu)))?;
        let bytes = net.to_safetensors_bytes()?;
        let back = ActorCritic::from_safetensors_bytes(&bytes, Device::Cpu)?;
        assert_eq!(back.config, net.config);
        for ((name, a), (_, b)) in net.named_tensors().iter().zip(back.named_tensors()) {
            assert_eq!(max_diff(a, b)?, 0.0, "{name} changed in transit");
        }
    }
    Ok(())
}

#[test]
fn loading_weights_of_another_shape_is_refused_and_changes_nothing() -> Result<(), ModelError> {
    let mut small = ActorCritic::new(&tiny(NetKind::Mlp), Device::Cpu, 5)?;
    let before = small.to_safetensors_bytes()?;
    let snapshot: Vec<Tensor> = small.named_tensors().iter().map(|(_, t)| t.detach().copy()).collect();
    let other = ActorCritic::new(&ModelConfig { hidden: vec![16, 9], ..tiny(NetKind::Mlp) }, Device::Cpu, 6)?;
    let err = small.load_safetensors_bytes(&other.to_safetensors_bytes()?);
    assert!(matches!(err, Err(ModelError::ConfigMismatch { .. })), "{err:?}");
    // Same names, one wrong shape: assign must check everything before copying anything.
    let mut tensors: Vec<(String, Tensor)> =
        small.named_tensors().into_iter().map(|(n, t)| (n, t.detach().copy())).collect();
    let last = tensors.len() - 1;
    tensors[0].1 = tensors[0].1.zeros_like();
    tensors[last].1 = Tensor::zeros([7], (Kind::Double, Device::Cpu));
    let err = small.assign(&tensors);
    assert!(matches!(err, Err(ModelError::ShapeMismatch { .. })), "{err:?}");
    // (Compare tensors, not bytes: the metadata map's json order is not fixed.)
    for ((name, now), then) in small.named_tensors().iter().zip(&snapshot) {
        assert_eq!(max_diff(now, then)?, 0.0, "{name} was modified by a refused load");
    }
    assert!(matches!(
        ActorCritic::from_safetensors_bytes(&before[..before.len() - 8], Device::Cpu),
        Err(ModelError::Safetensors(_))
    ));
    Ok(())
}

#[test]
fn a_fresh_network_starts_from_another_runs_weights_file_of_the_same_architecture() -> Result<(), ModelError> {
    let dir = tempfile::tempdir().map_err(|e| ModelError::Io { path: "tempdir".into(), source: e })?;
    let path = dir.path().join("policy.safetensors");
    let mut trained = ActorCritic::new(&ModelConfig { init_log_std: -1.0, ..tiny(NetKind::Mlp) }, Device::Cpu, 7)?;
    trained.obs_norm.update(&Tensor::randn([10, 6], (Kind::Float, Device::Cpu)))?;
    trained.save_file(&path)?;
    // Another run's init settings (σ, mean offset) do not stand in the way: the file's values win.
    let own = ModelConfig { init_action_mean_per_dim: vec![0.0, 0.5, -0.5], ..tiny(NetKind::Mlp) };
    let mut fresh = ActorCritic::new(&own, Device::Cpu, 8)?;
    fresh.init_from_file(&path)?;
    assert_eq!(fresh.config, own, "the network keeps its own config");
    for ((name, a), (_, b)) in trained.named_tensors().iter().zip(fresh.named_tensors()) {
        assert_eq!(max_diff(a, b)?, 0.0, "{name} was not taken from the file");
    }

    let mut wider = ActorCritic::new(&ModelConfig { hidden: vec![16, 9], ..tiny(NetKind::Mlp) }, Device::Cpu, 9)?;
    let snapshot: Vec<Tensor> = wider.named_tensors().iter().map(|(_, t)| t.detach().copy()).collect();
    let err = wider.init_from_file(&path).expect_err("another hidden width must be refused");
    let message = err.to_string();
    assert!(matches!(err, ModelError::ArchitectureMismatch { .. }), "{err:?}");
    assert!(message.contains("in hidden:") && message.contains("policy.safetensors"), "{message}");
    for ((name, now), then) in wider.named_tensors().iter().zip(&snapshot) {
        assert_eq!(max_diff(now, then)?, 0.0, "{name} was modified by a refused start");
    }
    let missing = fresh.init_from_file(&dir.path().join("absent.safetensors")).expect_err("a missing file");
    assert!(missing.to_string().contains("absent.safetensors"), "{missing}");
    let truncated = dir.path().join("truncated.safetensors");
    let bytes = std::fs::read(&path).map_err(|e| ModelError::Io { path: "policy".into(), source: e })?;
    std::fs::write(&truncated, &bytes[..bytes.len() / 2])
        .map_err(|e| ModelError::Io { path: "copy".into(), source: e })?;
    let err = wider.init_from_file(&truncated).expect_err("a truncated file");
    assert!(matches!(err, ModelError::InFile { .. }) && err.to_string().contains("truncated.safetensors"), "{err}");
    Ok(())
}

#[test]
fn config_rejects_unknown_keys() {
    let parsed: Result<ModelConfig, _> = serde_json::from_str(r#"{"kind":"mlp","hiden":[4]}"#);
    assert!(parsed.is_err());
}

#[test]
fn per_dimension_initial_log_std_overrides_the_scalar_and_needs_one_value_per_action() -> Result<(), ModelError> {
    let config = ModelConfig { init_log_std: -1.0, init_log_std_per_dim: vec![-1.0, -0.5, 0.0], ..tiny(NetKind::Mlp) };
    config.validate().map_err(|e| ModelError::Input { what: "config", expected: "valid".into(), found: e })?;
    let net = ActorCritic::new(&config, Device::Cpu, 3)?;
    assert_eq!(Vec::<f32>::try_from(&net.log_std)?, vec![-1.0, -0.5, 0.0]);
    let scalar = ActorCritic::new(&ModelConfig { init_log_std: -1.0, ..tiny(NetKind::Mlp) }, Device::Cpu, 3)?;
    assert_eq!(Vec::<f32>::try_from(&scalar.log_std)?, vec![-1.0; 3]);
    let short = ModelConfig { init_log_std_per_dim: vec![0.0; 2], ..tiny(NetKind::Mlp) };
    let err = short.validate().expect_err("two values for three actions");
    assert!(err.contains("init_log_std_per_dim") && err.contains('3'), "{err}");
    Ok(())
}

#[test]
fn an_initial_action_mean_offsets_the_untrained_means_and_is_validated() -> Result<(), ModelError> {
    let plain = ActorCritic::new(&tiny(NetKind::Mlp), Device::Cpu, 3)?;
    let config = ModelConfig { init_action_mean_per_dim: vec![0.0, -0.6, 0.5], ..tiny(NetKind::Mlp) };
    let shifted = ActorCritic::new(&config, Device::Cpu, 3)?;
    let obs = Tensor::ones([2, config.obs_dim], (tch::Kind::Float, Device::Cpu));
    let (a, _) = plain.act_deterministic(&obs, None)?;
    let (b, _) = shifted.act_deterministic(&obs, None)?;
    let diff = Vec::<f32>::try_from(b.f_sub(&a)?.f_mean_dim(0, false, tch::Kind::Float)?)?;
    for (d, want) in diff.iter().zip([0.0f32, -0.6, 0.5]) {
        assert!((d - want).abs() < 1e-5, "offset {d} instead of {want}");
    }
    let outside = ModelConfig { init_action_mean_per_dim: vec![0.0, -1.5, 0.0], ..tiny(NetKind::Mlp) };
    let err = outside.validate().expect_err("beyond the action range");
    assert!(err.contains("init_action_mean_per_dim"), "{err}");
    let short = ModelConfig { init_action_mean_per_dim: vec![0.0; 2], ..tiny(NetKind::Mlp) };
    assert!(short.validate().expect_err("two values for three").contains('3'));
    Ok(())
}
