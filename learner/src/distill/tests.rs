//! DAgger behaviour: the β schedule, FIFO eviction by whole episodes, windows that never run into
//! another episode without a reset, and learning — on a task that needs memory, the LSTM and the
//! Transformer students beat the best a memoryless student can do by a wide margin.
use tch::{Device, Kind, Tensor};

use promptpick_common::models::{MemoryKind, StudentConfig, StudentPolicy};

use super::*;
use crate::storage::Shuffler;

/// Uniform values in [-1, 1) from a seeded stream (independent of libtorch's global RNG, which
/// concurrently running tests reseed).
fn noise(rng: &mut Shuffler, dims: &[i64]) -> Tensor {
    let n: i64 = dims.iter().product();
    let v: Vec<f32> = (0..n).map(|_| (rng.next_u64() >> 40) as f32 / (1u64 << 23) as f32 - 1.0).collect();
    Tensor::from_slice(&v).reshape(dims)
}

/// An episode whose teacher labels encode (episode number, step offset) so windows can be audited.
fn labelled_episode(id: i64, len: i64) -> Result<Episode, DistillError> {
    let f = (Kind::Float, Device::Cpu);
    let offsets = Tensor::arange(len, f).unsqueeze(1);
    let ids = Tensor::full([len, 1], id as f64, f);
    let teacher = Tensor::cat(&[ids, offsets, Tensor::zeros([len, 1], f)], 1);
    Episode::new(
        Tensor::zeros([len, 2], f),
        Tensor::zeros([len, 3, 4], f),
        teacher.shallow_clone(),
        teacher,
        Tensor::zeros([len], f),
    )
}

#[test]
fn beta_falls_linearly_from_one_to_zero_over_the_warm_up_then_stays() {
    let cfg = DaggerConfig { beta_warmup_updates: 10, ..DaggerConfig::default() };
    assert_eq!(beta_schedule(&cfg, 0), 1.0);
    assert!((beta_schedule(&cfg, 5) - 0.5).abs() < 1e-12);
    assert_eq!(beta_schedule(&cfg, 10), 0.0);
    assert_eq!(beta_schedule(&cfg, 1000), 0.0);
    let none = DaggerConfig { beta_warmup_updates: 0, beta_end: 0.2, ..DaggerConfig::default() };
    assert_eq!(beta_schedule(&none, 0), 0.2);
}

#[test]
fn the_learning_rate_holds_then_falls_linearly_to_its_final_value_then_stays() {
    let constant = DaggerConfig::default();
    assert_eq!(learning_rate_schedule(&constant, 10_000), constant.learning_rate);
    let cfg = DaggerConfig {
        learning_rate: 1e-3,
        final_learning_rate: 1e-4,
        lr_decay_start: 100,
        lr_decay_updates: 50,
        ..DaggerConfig::default()
    };
    assert_eq!(learning_rate_schedule(&cfg, 0), 1e-3);
    assert_eq!(learning_rate_schedule(&cfg, 100), 1e-3);
    assert!((learning_rate_schedule(&cfg, 125) - 5.5e-4).abs() < 1e-12);
    assert!((learning_rate_schedule(&cfg, 150) - 1e-4).abs() < 1e-12);
    assert!((learning_rate_schedule(&cfg, 10_000) - 1e-4).abs() < 1e-12);
    let bad = DaggerConfig { final_learning_rate: 0.0, ..cfg };
    assert!(bad.validate().is_err_and(|e| e.contains("final_learning_rate")));
}

#[test]
fn the_dataset_drops_whole_oldest_episodes_past_its_step_capacity() -> Result<(), DistillError> {
    let mut data = EpisodeDataset::new(25);
    for (id, len) in [(0, 10), (1, 10), (2, 5)] {
        data.push(labelled_episode(id, len)?);
    }
    assert_eq!((data.steps(), data.num_episodes(), data.evicted), (25, 3, 0));
    data.push(labelled_episode(3, 7)?);
    // 32 > 25: episode 0 goes (22 left); nothing is cut in half.
    assert_eq!((data.steps(), data.num_episodes(), data.evicted), (22, 3, 1));
    let first = data.episodes().next().map(|e| f64::try_from(e.teacher_mean.get(0).get(0))).transpose()?;
    assert_eq!(first, Some(1.0));
    // An episode longer than the whole capacity evicts everything else but is itself kept.
    data.push(labelled_episode(4, 40)?);
    assert_eq!((data.steps(), data.num_episodes(), data.evicted), (40, 1, 4));
    Ok(())
}

#[test]
fn windows_change_episode_only_at_a_reset_and_take_the_loss_where_the_context_is_exact() -> Result<(), DistillError> {
    let mut data = EpisodeDataset::new(10_000);
    for id in 0..30 {
        data.push(labelled_episode(id, 1 + (id * 7) % 13)?);
    }
    let (window, burn_in) = (6, 4);
    let batch = sample_windows(&data, window, burn_in, 200, &mut Shuffler::new(3))?;
    let span = (window + burn_in) as usize;
    let ids = Vec::<f32>::try_from(batch.teacher_mean.select(-1, 0).transpose(0, 1).flatten(0, -1))?;
    let offs = Vec::<f32>::try_from(batch.teacher_mean.select(-1, 1).transpose(0, 1).flatten(0, -1))?;
    let starts = Vec::<f32>::try_from(batch.episode_starts.transpose(0, 1).flatten(0, -1))?;
    let mask = Vec::<f32>::try_from(batch.loss_mask.transpose(0, 1).flatten(0, -1))?;
    let mut crossings = 0;
    for w in 0..200 {
        let mut exact = false;
        for t in 0..span {
            let i = w * span + t;
            assert_eq!(starts[i] == 1.0, offs[i] == 0.0, "window {w} step {t}: start flag disagrees with the offset");
            if t > 0 && ids[i] != ids[i - 1] {
                crossings += 1;
                assert_eq!(starts[i], 1.0, "window {w} entered episode {} at step {t} without a reset", ids[i]);
                assert_eq!(ids[i], ids[i - 1] + 1.0, "window {w} skipped an episode");
            } else if t > 0 {
                assert_eq!(offs[i], offs[i - 1] + 1.0, "window {w} is not contiguous at step {t}");
            }
            exact |= starts[i] == 1.0;
            assert_eq!(mask[i] == 1.0, t >= burn_in as usize || exact, "window {w} step {t}: wrong loss mask");
        }
    }
    assert!(crossings > 50, "the audit saw only {crossings} episode boundaries");
    Ok(())
}

#[test]
fn the_episode_builder_checks_widths_and_keeps_step_order() -> Result<(), DistillError> {
    let mut b = EpisodeBuilder::new(2, 3, 1);
    b.push(&[1.0, 2.0], &[0.0; 12], &[0.5], &[0.4], false)?;
    b.push(&[3.0, 4.0], &[1.0; 12], &[0.6], &[0.7], true)?;
    assert!(matches!(b.push(&[1.0], &[0.0; 12], &[0.5], &[0.4], false), Err(DistillError::Episode(_))));
    let ep = b.finish()?;
    assert!(b.is_empty());
    assert_eq!((ep.len(), ep.cloud.size()), (2, vec![2, 3, 4]));
    assert_eq!(Vec::<f32>::try_from(ep.proprio.flatten(0, -1))?, vec![1.0, 2.0, 3.0, 4.0]);
    assert_eq!(Vec::<bool>::try_from(ep.done)?, vec![false, true]);
    Ok(())
}

/// The recall task: at an episode's first step every point is flagged and sits near x = y = z = c
/// (c = ±1, fixed per episode); afterwards nothing is flagged and the points are noise. The teacher's
/// action is c on every dimension at every step, so after step 0 only memory can know it.
fn recall_dataset(cfg: &StudentConfig, episodes: usize, rng: &mut Shuffler) -> Result<EpisodeDataset, DistillError> {
    let mut data = EpisodeDataset::new(usize::MAX);
    for _ in 0..episodes {
        let len = 5 + (rng.next_u64() % 4) as i64;
        let c = if rng.next_u64().is_multiple_of(2) { 1.0 } else { -1.0 };
        let n = cfg.num_points;
        let first =
            Tensor::cat(&[noise(rng, &[1, n, 3]) * 0.1 + c, Tensor::ones([1, n, 1], (Kind::Float, Device::Cpu))], -1);
        let rest = Tensor::cat(
            &[noise(rng, &[len - 1, n, 3]), Tensor::zeros([len - 1, n, 1], (Kind::Float, Device::Cpu))],
            -1,
        );
        let teacher = Tensor::full([len, cfg.action_dim], c, (Kind::Float, Device::Cpu));
        let proprio = noise(rng, &[len, cfg.proprio_dim]);
        let done = Tensor::zeros([len], (Kind::Float, Device::Cpu));
        data.push(Episode::new(
            proprio,
            Tensor::cat(&[first, rest], 0),
            teacher.shallow_clone(),
            teacher.zeros_like(),
            done,
        )?);
    }
    Ok(data)
}

/// Trains a small student on the recall task; returns its held-out loss.
fn recall_loss(memory: MemoryKind, context: i64) -> Result<f64, DistillError> {
    let cfg = StudentConfig {
        memory,
        num_points: 8,
        point_mlp: vec![16, 32],
        feature_dim: 32,
        lstm_hidden: 32,
        tf_dim: 32,
        tf_layers: 1,
        tf_heads: 4,
        tf_ff_dim: 64,
        context,
        head_hidden: vec![32],
        ..StudentConfig::default()
    };
    // Burn-in ≥ the longest episode: every loss step sees its whole episode.
    let dagger_cfg = DaggerConfig {
        window: 8,
        burn_in: 8,
        windows_per_batch: 32,
        minibatches_per_update: 1,
        learning_rate: 3e-3,
        ..DaggerConfig::default()
    };
    let mut rng = Shuffler::new(11);
    let train = recall_dataset(&cfg, 400, &mut rng)?;
    let held_out = recall_dataset(&cfg, 100, &mut rng)?;
    let mut dagger = Dagger::new(StudentPolicy::new(&cfg, Device::Cpu, 5)?, dagger_cfg)?;
    for ep in train.episodes() {
        dagger.policy.encoder.proprio_norm.update(&ep.proprio)?;
    }
    for _ in 0..120 {
        dagger.update(&train)?;
    }
    let batch = sample_windows(&held_out, 8, 8, 256, &mut Shuffler::new(99))?;
    dagger.evaluate(&batch)
}

#[test]
fn lstm_and_transformer_students_recall_what_a_memoryless_student_cannot() -> Result<(), DistillError> {
    // Memoryless optimum: exact at step 0, the mean 0 afterwards — MSE ≈ 1 − 1/6.5 ≈ 0.85.
    let memoryless = recall_loss(MemoryKind::Transformer, 1)?;
    let lstm = recall_loss(MemoryKind::Lstm, 1)?;
    let transformer = recall_loss(MemoryKind::Transformer, 8)?;
    eprintln!("recall loss: memoryless {memoryless:.4}, lstm {lstm:.4}, transformer {transformer:.4}");
    assert!(memoryless > 0.6, "a memoryless student cannot go below ~0.85, got {memoryless}");
    assert!(lstm < 0.1 * memoryless, "lstm {lstm} vs memoryless {memoryless}");
    assert!(transformer < 0.1 * memoryless, "transformer {transformer} vs memoryless {memoryless}");
    Ok(())
}

#[test]
fn a_teacher_mean_past_the_action_bounds_is_learned_as_the_bound_it_executes() -> Result<(), DistillError> {
    let cfg = StudentConfig {
        memory: MemoryKind::Cnn1d,
        num_points: 8,
        point_mlp: vec![8],
        feature_dim: 8,
        cnn_channels: 8,
        head_hidden: vec![8],
        ..StudentConfig::default()
    };
    let mut rng = Shuffler::new(3);
    let data = recall_dataset(&cfg, 20, &mut rng)?; // labels are ±1 on every dimension
    let dagger = Dagger::new(StudentPolicy::new(&cfg, Device::Cpu, 1)?, DaggerConfig::default())?;
    let batch = sample_windows(&data, 4, 2, 8, &mut Shuffler::new(5))?;
    let at_bound = dagger.evaluate(&batch)?;
    // The same states with the teacher's mean at ±3: the env would execute ±1 all the same.
    let with_labels = |labels: Tensor| WindowBatch {
        teacher_mean: labels,
        proprio: batch.proprio.shallow_clone(),
        cloud: batch.cloud.shallow_clone(),
        episode_starts: batch.episode_starts.shallow_clone(),
        loss_mask: batch.loss_mask.shallow_clone(),
        episode_ids: batch.episode_ids.shallow_clone(),
    };
    let past = with_labels(&batch.teacher_mean * 3.0);
    assert_eq!(dagger.evaluate(&past)?, at_bound, "the excess past ±1 changed the loss");
    // Inside the bounds the label counts as it is.
    let inside = with_labels(&batch.teacher_mean * 0.5);
    assert!((dagger.evaluate(&inside)? - at_bound).abs() > 1e-4);
    Ok(())
}

#[test]
fn a_dataset_snapshot_restores_every_episode_and_refuses_other_widths() -> Result<(), DistillError> {
    let cfg = StudentConfig { num_points: 8, ..StudentConfig::default() };
    let mut rng = Shuffler::new(21);
    let data = recall_dataset(&cfg, 12, &mut rng)?;
    let widths = (cfg.proprio_dim, cfg.num_points, cfg.action_dim);
    let bytes = super::snapshot::encode_dataset(&data)?;
    let back = super::snapshot::decode_dataset(&bytes, usize::MAX, widths)?;
    assert_eq!((back.num_episodes(), back.steps()), (data.num_episodes(), data.steps()));
    for (a, b) in data.episodes().zip(back.episodes()) {
        assert_eq!(a.len(), b.len());
        for (x, y) in
            [(&a.proprio, &b.proprio), (&a.teacher_mean, &b.teacher_mean), (&a.student_action, &b.student_action)]
        {
            assert_eq!(f64::try_from((x - y).abs().max())?, 0.0);
        }
        // Clouds travel as f16, as they do on the wire.
        assert!(f64::try_from((&a.cloud - &b.cloud).abs().max())? < 1e-2);
        assert!(a.done.equal(&b.done));
    }
    // A smaller bound keeps the newest episodes.
    let bounded = super::snapshot::decode_dataset(&bytes, 20, widths)?;
    assert!(bounded.steps() <= 20 || bounded.num_episodes() == 1);
    // Another student's widths, and a truncated file, are refused with a reason.
    let err = super::snapshot::decode_dataset(&bytes, usize::MAX, (cfg.proprio_dim, 16, cfg.action_dim));
    assert!(matches!(err, Err(DistillError::Episode(m)) if m.contains("16 points")));
    assert!(super::snapshot::decode_dataset(&bytes[..bytes.len() / 2], usize::MAX, widths).is_err());
    Ok(())
}
