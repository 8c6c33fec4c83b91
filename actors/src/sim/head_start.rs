//! Scripted head starts: a start-state curriculum for teacher training. A freshly reset env is
//! driven by the scripted grasp (SPEC §8) for a given number of control steps — stopping before
//! the script lifts — and then handed to the policy, whose episode starts there: steps, reward
//! terms and success latches from zero, shaping potentials from the hand-over state. The script's
//! actions never reach the learner, so PPO's loss is unchanged; only where some episodes begin is.
//! Why: a lift needs the hand closed around the target and then raised, which exploration from
//! the normal start did not find (docs/runs/README.md); from a hand already around the target,
//! closing and raising are a few steps apart. Evaluation never uses head starts.

use super::config::SimConfig;
use super::env::Env;
use super::privileged;
use super::scripted::ScriptedGrasp;
use super::{ACTION_DIM, EpisodeEnd};

/// How a head start ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HeadStart {
    /// The policy takes over after this many scripted control steps.
    HandedOver { steps: u32 },
    /// The scripted steps ended the episode (a contact termination); the env needs a reset.
    Ended,
}

/// Drives `env` (just reset) with the scripted grasp for at most `max_steps` control steps, fewer
/// if the script has closed the hand and would lift next, and restarts its episode there.
pub fn drive(env: &mut Env, cfg: &SimConfig, max_steps: u32) -> HeadStart {
    let mut script = ScriptedGrasp::default();
    let mut action = [0.0f32; ACTION_DIM];
    let mut steps = 0;
    while steps < max_steps && !script.has_closed() {
        script.act(&privileged::privileged(env), cfg, &mut action);
        let end = env.step(cfg, &action).end;
        steps += 1;
        match end {
            None => {}
            // Only the step counter ran out (a head start as long as the episode): the state is
            // sound, and the policy's episode restarts the counter below.
            Some(EpisodeEnd::TimeOut) => break,
            Some(_) => return HeadStart::Ended,
        }
    }
    env.restart_episode_here(steps);
    HeadStart::HandedOver { steps }
}
