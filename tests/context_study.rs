//! The context-length study end to end on a tiny budget: a random teacher collects with the
//! segmentation service (synthetic backend, real Zenoh loopback) in the loop, one student per
//! context length trains on the same episodes, and the table, CSV and plot name every context.
use promptpick::context_study::{ContextStudySpec, run_context_study};
use promptpick_actors::sim::SimConfig;
use promptpick_common::models::{ActorCritic, MemoryKind, ModelConfig};

#[test]
fn a_tiny_study_scores_every_context_on_held_out_windows() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let teacher = dir.path().join("teacher.safetensors");
    ActorCritic::new(&ModelConfig { hidden: vec![32, 32], ..ModelConfig::default() }, tch::Device::Cpu, 3)?
        .save_file(&teacher)?;
    let out = dir.path().join("study");
    let spec = ContextStudySpec {
        teacher,
        memory: MemoryKind::Transformer,
        contexts: vec![1, 4],
        envs: 3,
        steps: 120,
        held_out: 0.25,
        updates: 1,
        points: 64,
        seed: 2,
        out: out.clone(),
    };
    let rows = run_context_study(&spec, &SimConfig::default())?;
    assert_eq!(rows.iter().map(|r| r.context).collect::<Vec<_>>(), vec![1, 4]);
    for r in &rows {
        assert!(r.train_loss.is_finite() && r.train_loss > 0.0, "training loss {}", r.train_loss);
        assert!(r.held_out_loss.is_finite() && r.held_out_loss > 0.0, "held-out loss {}", r.held_out_loss);
    }
    let csv = std::fs::read_to_string(out.join("context_study.csv"))?;
    assert_eq!(csv.lines().count(), 3, "header and one row per context:\n{csv}");
    assert!(std::fs::read_to_string(out.join("context_study.md"))?.contains("| 4 |"));
    assert!(std::fs::metadata(out.join("context_study.png"))?.len() > 1000);
    // Bad input is refused with the flag named.
    let bad = ContextStudySpec { contexts: vec![0], ..spec };
    let err = run_context_study(&bad, &SimConfig::default()).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(err.contains("at least 1"), "{err}");
    Ok(())
}
