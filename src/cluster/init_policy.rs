//! `init_policy`: a fresh teacher run that starts from another run's weights (fine-tuning, e.g. the
//! one-object teacher continued on the clutter or the bin). Checked here, before any process
//! starts, so a wrong path or architecture is one clear error instead of a learner that dies.

use std::path::{Path, PathBuf};

use anyhow::Context;
use promptpick_common::models::ActorCritic;
use tch::Device;

use crate::run_config::RunConfig;

/// The absolute path of `config.init_policy` (every child reads it from the resolved config, whatever
/// its working directory) after checking that the file starts this run's `[model]`. Warns when
/// the run that trained it moved the arm or hand differently: its actions would mean other motions.
pub fn checked_init_policy(config: &RunConfig, path: &Path) -> anyhow::Result<PathBuf> {
    let absolute =
        std::fs::canonicalize(path).with_context(|| format!("init_policy = {:?}: cannot open it", path.display()))?;
    let mut network = ActorCritic::new(&config.model, Device::Cpu, 0)?;
    network.init_from_file(&absolute).context("init_policy")?;
    match crate::eval::trained_run_config(&absolute, None) {
        Ok(Some((trained, source))) => {
            if super::dynamics_on_this_scene(trained.sim, &config.sim) != config.sim {
                tracing::warn!(
                    from = %source.display(),
                    "init_policy was trained under other [sim] settings than this run's (beyond the scene, object \
                     count and split): its actions may move the arm and hand differently here"
                );
            }
        }
        Ok(None) => {
            tracing::info!(path = %absolute.display(), "no run config beside init_policy to compare [sim] with")
        }
        Err(e) => {
            tracing::warn!(path = %absolute.display(), error = %format!("{e:#}"), "could not read the run config beside init_policy")
        }
    }
    Ok(absolute)
}
