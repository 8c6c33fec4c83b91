//! Behaviour the actors and the DAgger learner rely on: the step API and the sequence API compute
//! the same actions (resets included), the memories are causal and forget across episode starts,
//! the target pool sees only flagged points, and weights survive the safetensors round trip.
use tch::{Device, Kind, Tensor};

use super::*;
use crate::models::ModelError;

const CPU: (Kind, Device) = (Kind::Float, Device::Cpu);
const ALL: [MemoryKind; 3] = [MemoryKind::Cnn1d, MemoryKind::Lstm, MemoryKind::Transformer];

fn tiny(memory: MemoryKind) -> StudentConfig {
    StudentConfig {
        memory,
        proprio_dim: 5,
        action_dim: 3,
        num_points: 8,
        point_mlp: vec![8, 16],
        feature_dim: 16,
        cnn_channels: 12,
        cnn_kernel: 2,
        cnn_dilations: vec![1, 2, 1],
        lstm_hidden: 12,
        tf_dim: 16,
        tf_layers: 2,
        tf_heads: 4,
        tf_ff_dim: 32,
        context: 4,
        head_hidden: vec![16],
        ..StudentConfig::default()
    }
}

fn max_diff(a: &Tensor, b: &Tensor) -> Result<f64, ModelError> {
    Ok(f64::try_from((a - b).abs().max())?)
}

/// Random inputs `[T, B, …]`, with about a third of the points flagged as target.
fn inputs(cfg: &StudentConfig, steps: i64, envs: i64) -> (Tensor, Tensor) {
    let proprio = Tensor::randn([steps, envs, cfg.proprio_dim], CPU) * 2.0 + 1.0;
    let xyz = Tensor::randn([steps, envs, cfg.num_points, 3], CPU);
    let flag = Tensor::rand([steps, envs, cfg.num_points, 1], CPU).lt(0.3).to_kind(Kind::Float);
    (proprio, Tensor::cat(&[xyz, flag], -1))
}

fn net(cfg: &StudentConfig, seed: i64) -> Result<StudentPolicy, ModelError> {
    let mut net = StudentPolicy::new(cfg, Device::Cpu, seed)?;
    net.encoder.proprio_norm.update(&(Tensor::randn([64, cfg.proprio_dim], CPU) * 2.0 + 1.0))?;
    Ok(net)
}

#[test]
fn stepping_with_actor_resets_equals_the_sequence_with_episode_starts() -> Result<(), ModelError> {
    let learned = StudentConfig { positions: PositionKind::Learned, max_positions: 5, ..tiny(MemoryKind::Transformer) };
    for cfg in ALL.map(tiny).into_iter().chain([learned]) {
        let memory = cfg.memory;
        let net = net(&cfg, 1)?;
        let (steps, envs) = (11i64, 3i64);
        let (proprio, cloud) = inputs(&cfg, steps, envs);
        // Env 1's episode ends after step 2, env 2's after steps 5 and 6; env 0 runs past every window.
        let dones = Tensor::zeros([steps, envs], CPU);
        for (t, e) in [(2, 1), (5, 2), (6, 2)] {
            let _ = dones.get(t).get(e).fill_(1.0);
        }
        let mut state = net.zero_state(envs);
        let mut stepped = Vec::new();
        for t in 0..steps {
            let (action, next) = net.step(&proprio.get(t), &cloud.get(t), &state)?;
            stepped.push(action);
            state = next;
            state.reset_where(&dones.get(t))?;
        }
        let starts = Tensor::cat(&[Tensor::zeros([1, envs], CPU), dones.narrow(0, 0, steps - 1)], 0);
        let (seq, _) = tch::no_grad(|| net.forward_sequence(&proprio, &cloud, &starts, &net.zero_state(envs)))?;
        let diff = max_diff(&seq, &Tensor::stack(&stepped, 0))?;
        assert!(diff < 1e-6, "{memory:?}: step and sequence differ by {diff}");
    }
    Ok(())
}

#[test]
fn a_sequence_split_in_two_with_the_carried_state_equals_the_whole() -> Result<(), ModelError> {
    for memory in ALL {
        let cfg = tiny(memory);
        let net = net(&cfg, 2)?;
        let (proprio, cloud) = inputs(&cfg, 10, 2);
        let starts = Tensor::zeros([10, 2], CPU);
        let _ = starts.get(6).get(1).fill_(1.0);
        let zero = net.zero_state(2);
        let (whole, _) = tch::no_grad(|| net.forward_sequence(&proprio, &cloud, &starts, &zero))?;
        let (a, mid) = tch::no_grad(|| {
            net.forward_sequence(&proprio.narrow(0, 0, 4), &cloud.narrow(0, 0, 4), &starts.narrow(0, 0, 4), &zero)
        })?;
        let (b, _) = tch::no_grad(|| {
            net.forward_sequence(&proprio.narrow(0, 4, 6), &cloud.narrow(0, 4, 6), &starts.narrow(0, 4, 6), &mid)
        })?;
        let diff = max_diff(&whole, &Tensor::cat(&[a, b], 0))?;
        assert!(diff < 1e-6, "{memory:?}: split sequence differs by {diff}");
    }
    Ok(())
}

#[test]
fn changing_step_t_changes_no_earlier_output_and_nothing_after_the_next_episode_start() -> Result<(), ModelError> {
    for memory in ALL {
        let cfg = tiny(memory);
        let net = net(&cfg, 3)?;
        let (steps, t, restart) = (10i64, 4i64, 7i64);
        let (proprio, cloud) = inputs(&cfg, steps, 1);
        let starts = Tensor::zeros([steps, 1], CPU);
        let _ = starts.get(restart).fill_(1.0);
        let run = |p: &Tensor, c: &Tensor| tch::no_grad(|| net.forward_sequence(p, c, &starts, &net.zero_state(1)));
        let (base, _) = run(&proprio, &cloud)?;
        let (p2, c2) = (proprio.copy(), cloud.copy());
        let _ = p2.get(t).g_add_scalar_(3.0);
        let _ = c2.get(t).g_mul_scalar_(-1.0);
        let (moved, _) = run(&p2, &c2)?;
        let change = (&base - &moved).abs().amax([1i64, 2].as_slice(), false);
        let before = f64::try_from(change.narrow(0, 0, t).max())?;
        let at = f64::try_from(change.get(t))?;
        let after_restart = f64::try_from(change.narrow(0, restart, steps - restart).max())?;
        assert_eq!(before, 0.0, "{memory:?}: a later input changed an earlier output");
        assert!(at > 1e-4, "{memory:?}: the changed step's own output did not move ({at})");
        assert_eq!(after_restart, 0.0, "{memory:?}: an output after the episode start saw the old episode");
    }
    Ok(())
}

#[test]
fn the_cnn_and_transformer_forget_steps_older_than_their_window() -> Result<(), ModelError> {
    // One attention layer sees `context` steps; the CNN sees `cnn_window()` steps.
    for (memory, reach) in [(MemoryKind::Cnn1d, tiny(MemoryKind::Cnn1d).cnn_window()), (MemoryKind::Transformer, 4)] {
        let cfg = StudentConfig { tf_layers: 1, ..tiny(memory) };
        let net = net(&cfg, 4)?;
        let steps = reach + 3;
        let (proprio, cloud) = inputs(&cfg, steps, 1);
        let starts = Tensor::zeros([steps, 1], CPU);
        let run = |p: &Tensor| tch::no_grad(|| net.forward_sequence(p, &cloud, &starts, &net.zero_state(1)));
        let p2 = proprio.copy();
        let _ = p2.get(0).g_add_scalar_(3.0);
        let change = (run(&proprio)?.0 - run(&p2)?.0).abs().amax([1i64, 2].as_slice(), false);
        assert!(f64::try_from(change.get(reach - 1))? > 1e-4, "{memory:?}: window end did not see step 0");
        assert_eq!(f64::try_from(change.narrow(0, reach, 3).max())?, 0.0, "{memory:?}: saw past its window");
    }
    Ok(())
}

#[test]
fn the_target_pool_ignores_unflagged_points_and_is_zero_without_flags() -> Result<(), ModelError> {
    let cfg = tiny(MemoryKind::Lstm);
    let net = net(&cfg, 5)?;
    let (_, cloud) = inputs(&cfg, 1, 4);
    let cloud = cloud.get(0);
    let unflagged = cloud.select(-1, 3).lt(0.5).unsqueeze(-1).to_kind(Kind::Float);
    let shift = Tensor::cat(
        &[Tensor::randn([4, cfg.num_points, 3], CPU) * 5.0, Tensor::zeros([4, cfg.num_points, 1], CPU)],
        -1,
    );
    let moved = &cloud + shift * &unflagged;
    let (scene, target) = net.encoder.pools(&cloud)?;
    let (scene_moved, target_moved) = net.encoder.pools(&moved)?;
    assert_eq!(max_diff(&target, &target_moved)?, 0.0, "clutter moved the target pool");
    assert!(max_diff(&scene, &scene_moved)? > 1e-3, "the scene pool did not see the clutter move");
    let no_flags = Tensor::cat(&[cloud.narrow(-1, 0, 3), Tensor::zeros([4, cfg.num_points, 1], CPU)], -1);
    assert_eq!(f64::try_from(net.encoder.pools(&no_flags)?.1.abs().max())?, 0.0);
    let all_flags = Tensor::cat(&[cloud.narrow(-1, 0, 3), Tensor::ones([4, cfg.num_points, 1], CPU)], -1);
    let (scene_all, target_all) = net.encoder.pools(&all_flags)?;
    assert_eq!(max_diff(&scene_all, &target_all)?, 0.0);
    Ok(())
}

#[test]
fn weights_round_trip_through_safetensors_bytes_for_every_memory() -> Result<(), ModelError> {
    for memory in ALL {
        for positions in [PositionKind::Sinusoidal, PositionKind::Learned] {
            let cfg = StudentConfig { positions, ..tiny(memory) };
            let net = net(&cfg, 6)?;
            let back = StudentPolicy::from_safetensors_bytes(&net.to_safetensors_bytes()?, Device::Cpu)?;
            assert_eq!(back.config, net.config);
            let names: Vec<String> = net.named_tensors().into_iter().map(|(n, _)| n).collect();
            let back_names: Vec<String> = back.named_tensors().into_iter().map(|(n, _)| n).collect();
            assert_eq!(names, back_names);
            for ((name, a), (_, b)) in net.named_tensors().iter().zip(back.named_tensors()) {
                assert_eq!(max_diff(a, b)?, 0.0, "{name} changed in transit");
            }
            let (proprio, cloud) = inputs(&cfg, 3, 2);
            let starts = Tensor::zeros([3, 2], CPU);
            let (a, _) = tch::no_grad(|| net.forward_sequence(&proprio, &cloud, &starts, &net.zero_state(2)))?;
            let (b, _) = tch::no_grad(|| back.forward_sequence(&proprio, &cloud, &starts, &back.zero_state(2)))?;
            assert_eq!(max_diff(&a, &b)?, 0.0, "{memory:?}: the loaded network acts differently");
        }
    }
    Ok(())
}

#[test]
fn loading_another_memory_or_a_teacher_file_is_refused() -> Result<(), ModelError> {
    let mut lstm = StudentPolicy::new(&tiny(MemoryKind::Lstm), Device::Cpu, 7)?;
    let tf = StudentPolicy::new(&tiny(MemoryKind::Transformer), Device::Cpu, 8)?;
    let err = lstm.load_safetensors_bytes(&tf.to_safetensors_bytes()?);
    assert!(matches!(err, Err(ModelError::ConfigMismatch { .. })), "{err:?}");
    let teacher = crate::models::ActorCritic::new(&crate::models::ModelConfig::default(), Device::Cpu, 9)?;
    let err = StudentPolicy::from_safetensors_bytes(&teacher.to_safetensors_bytes()?, Device::Cpu);
    assert!(matches!(err, Err(ModelError::Metadata(_))), "{err:?}");
    Ok(())
}

#[test]
fn a_state_of_the_wrong_memory_is_an_error_not_a_panic() -> Result<(), ModelError> {
    let cfg = tiny(MemoryKind::Cnn1d);
    let net = net(&cfg, 10)?;
    let (proprio, cloud) = inputs(&cfg, 1, 2);
    let wrong = StudentState::zeros(&tiny(MemoryKind::Lstm), 2, Device::Cpu);
    assert!(matches!(net.step(&proprio.get(0), &cloud.get(0), &wrong), Err(ModelError::Input { .. })));
    let short_cloud = cloud.get(0).narrow(1, 0, 5);
    assert!(matches!(net.step(&proprio.get(0), &short_cloud, &net.zero_state(2)), Err(ModelError::Input { .. })));
    Ok(())
}

#[test]
fn the_cloud_is_centred_and_scaled_before_the_point_mlp_and_the_flag_passes() -> Result<(), ModelError> {
    let cfg = StudentConfig { cloud_center: [0.5, 0.0, 0.1], cloud_scale: 0.25, ..tiny(MemoryKind::Lstm) };
    let net = net(&cfg, 3)?;
    let point = Tensor::from_slice(&[0.75f32, 0.25, 0.35, 1.0, 0.5, 0.0, 0.1, 0.0]).view([1, 2, 4]);
    let got = net.encoder.normalize_points(&point)?;
    let want = Tensor::from_slice(&[1.0f32, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0]).view([1, 2, 4]);
    assert!(max_diff(&got, &want)? < 1e-6, "{got:?}");
    // The same network with the identity sees the raw cloud: its features differ.
    let raw =
        StudentPolicy::new(&StudentConfig { cloud_center: [0.0; 3], cloud_scale: 1.0, ..cfg.clone() }, Device::Cpu, 3)?;
    let (proprio, cloud) = inputs(&cfg, 1, 2);
    let diff = max_diff(&net.encoder.forward(&proprio, &cloud)?, &raw.encoder.forward(&proprio, &cloud)?)?;
    assert!(diff > 1e-4, "the normalisation changed nothing ({diff})");
    Ok(())
}

#[test]
fn a_weights_file_from_before_the_cloud_normalisation_loads_with_the_identity() -> Result<(), ModelError> {
    let net = net(&tiny(MemoryKind::Transformer), 4)?;
    let mut metadata = net.weights_metadata()?;
    let mut fields: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&metadata["student_config"]).map_err(|e| ModelError::Metadata(e.to_string()))?;
    assert!(fields.remove("cloud_center").is_some() && fields.remove("cloud_scale").is_some());
    metadata.insert("student_config".into(), serde_json::Value::Object(fields).to_string());
    let old = weights::student_config_from_metadata(&metadata)?;
    assert_eq!((old.cloud_center, old.cloud_scale), ([0.0; 3], 1.0));
    let current = weights::student_config_from_metadata(&net.weights_metadata()?)?;
    assert_eq!(current, net.config, "a current file keeps its own normalisation");
    Ok(())
}
