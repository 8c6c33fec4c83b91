//! The teacher reward of SPEC §5 as pure arithmetic on distances and heights, so the formula can be
//! tested on hand-built numbers. Each term is weighted here and accumulated separately per episode.

use serde::{Deserialize, Serialize};

use super::config::RewardWeights;

/// Weighted reward terms (per step, or summed over an episode).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RewardTerms {
    pub alive: f32,
    pub grab: f32,
    pub lift: f32,
    pub reach_goal: f32,
    pub goal_bonus: f32,
}

impl RewardTerms {
    pub fn total(&self) -> f32 {
        self.alive + self.grab + self.lift + self.reach_goal + self.goal_bonus
    }

    pub fn add(&mut self, o: &RewardTerms) {
        self.alive += o.alive;
        self.grab += o.grab;
        self.lift += o.lift;
        self.reach_goal += o.reach_goal;
        self.goal_bonus += o.goal_bonus;
    }
}

/// The distances and height the reward reads, measured after a control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardInputs {
    /// Mean fingertip → target-centre distance, metres.
    pub grab_distance: f32,
    /// Rise of the target OBB's lowest point above where it rested at the episode start, metres.
    pub lift_height: f32,
    /// Target centre → goal distance, metres.
    pub goal_distance: f32,
}

/// Grab distance with the exhaustion floor: once the hand is within `grab_reached`, moving closer
/// pays nothing more (and cannot be farmed by moving back and forth).
pub fn grab_potential(w: &RewardWeights, d: f32) -> f32 {
    d.max(w.grab_reached)
}

/// Terms of one step from the previous and current measurements; `lifted` is the episode's lifted
/// latch including this step (the goal terms wait for it when `w.goal_after_lift`).
pub fn step_terms(w: &RewardWeights, prev: &RewardInputs, now: &RewardInputs, lifted: bool) -> RewardTerms {
    let grab_delta = grab_potential(w, prev.grab_distance) - grab_potential(w, now.grab_distance);
    let goal_paid = lifted || !w.goal_after_lift;
    let terms = RewardTerms {
        alive: w.alive,
        grab: w.grab * grab_delta,
        // SPEC §5 pays the height above the support, never below zero: an object pushed into the
        // table, tipped from a tilted rest or knocked off the table must not cost reward (safety
        // and clumsiness are handled by termination, not penalties). Rises within the deadband are
        // the object settling, not a lift, and pay nothing.
        lift: if now.lift_height > w.lift_deadband { w.lift * now.lift_height.min(w.lift_height) } else { 0.0 },
        reach_goal: w.reach_goal * (prev.goal_distance - now.goal_distance),
        goal_bonus: if now.goal_distance < w.goal_radius { w.goal_bonus } else { 0.0 },
    };
    if goal_paid { terms } else { RewardTerms { reach_goal: 0.0, goal_bonus: 0.0, ..terms } }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(g: f32, h: f32, d: f32) -> RewardInputs {
        RewardInputs { grab_distance: g, lift_height: h, goal_distance: d }
    }

    #[test]
    fn lift_term_is_weight_times_height_capped_at_h_lifted() {
        let w = RewardWeights::default();
        let t = step_terms(&w, &inputs(0.3, 0.0, 0.4), &inputs(0.3, 0.04, 0.4), true);
        assert!((t.lift - 40.0 * 0.04).abs() < 1e-6);
        let t = step_terms(&w, &inputs(0.3, 0.0, 0.4), &inputs(0.3, 0.25, 0.4), true);
        assert!((t.lift - 40.0 * 0.10).abs() < 1e-6);
        let t = step_terms(&w, &inputs(0.3, 0.0, 0.4), &inputs(0.3, -0.3, 0.4), true);
        assert_eq!(t.lift, 0.0, "an object below where it rested (knocked off, tipped) pays nothing");
    }

    #[test]
    fn rises_within_the_deadband_are_settling_and_pay_nothing() {
        let w = RewardWeights::default();
        assert!(w.lift_deadband > 0.0016, "the default must cover the measured 1.6 mm settling rise");
        let t = step_terms(&w, &inputs(0.3, 0.0, 0.4), &inputs(0.3, 0.0016, 0.4), true);
        assert_eq!(t.lift, 0.0, "a cup rocking flat after the drop is not lifted");
        let just_above = w.lift_deadband + 0.001;
        let t = step_terms(&w, &inputs(0.3, 0.0, 0.4), &inputs(0.3, just_above, 0.4), true);
        assert!((t.lift - 40.0 * just_above).abs() < 1e-6, "past the deadband the whole height pays");
        let w0 = RewardWeights { lift_deadband: 0.0, ..RewardWeights::default() };
        let t = step_terms(&w0, &inputs(0.3, 0.0, 0.4), &inputs(0.3, 0.0016, 0.4), true);
        assert!((t.lift - 40.0 * 0.0016).abs() < 1e-6, "deadband 0 pays every rise, as older runs did");
    }

    #[test]
    fn grab_pays_the_distance_closed_and_is_exhausted_inside_the_reach_radius() {
        let w = RewardWeights::default();
        let t = step_terms(&w, &inputs(0.30, 0.0, 0.4), &inputs(0.20, 0.0, 0.4), true);
        assert!((t.grab - 10.0 * 0.10).abs() < 1e-5);
        let t = step_terms(&w, &inputs(0.05, 0.0, 0.4), &inputs(0.01, 0.0, 0.4), true);
        assert_eq!(t.grab, 0.0);
        let away = step_terms(&w, &inputs(0.20, 0.0, 0.4), &inputs(0.30, 0.0, 0.4), true);
        assert!(away.grab < 0.0, "moving away costs what approaching paid");
    }

    #[test]
    fn reach_goal_and_bonus_follow_goal_distance() {
        let w = RewardWeights::default();
        let t = step_terms(&w, &inputs(0.06, 0.1, 0.10), &inputs(0.06, 0.1, 0.04), true);
        assert!((t.reach_goal - 100.0 * 0.06).abs() < 1e-4);
        assert_eq!(t.goal_bonus, 10.0);
        assert_eq!(t.alive, 0.01);
        let far = step_terms(&w, &inputs(0.06, 0.1, 0.10), &inputs(0.06, 0.1, 0.06), true);
        assert_eq!(far.goal_bonus, 0.0);
    }

    #[test]
    fn the_goal_terms_wait_for_the_lift_unless_configured_otherwise() {
        let w = RewardWeights::default();
        // A tall object resting with its centre inside the goal radius, pushed towards the goal.
        let resting = step_terms(&w, &inputs(0.2, 0.0, 0.06), &inputs(0.2, 0.0, 0.04), false);
        assert_eq!((resting.reach_goal, resting.goal_bonus), (0.0, 0.0), "nothing before the lift");
        assert!((resting.grab - 0.0).abs() < 1e-6 && resting.alive == w.alive, "the other terms still pay");
        let pushed_away = step_terms(&w, &inputs(0.2, 0.0, 0.30), &inputs(0.2, 0.0, 0.35), false);
        assert_eq!(pushed_away.reach_goal, 0.0, "nudging a resting target costs nothing");
        let lifted = step_terms(&w, &inputs(0.06, 0.1, 0.06), &inputs(0.06, 0.1, 0.04), true);
        assert!((lifted.reach_goal - 2.0).abs() < 1e-4 && lifted.goal_bonus == 10.0);
        let ungated = RewardWeights { goal_after_lift: false, ..w };
        let t = step_terms(&ungated, &inputs(0.2, 0.0, 0.06), &inputs(0.2, 0.0, 0.04), false);
        assert!(
            (t.reach_goal - 2.0).abs() < 1e-4 && t.goal_bonus == 10.0,
            "goal_after_lift = false pays from the start"
        );
    }
}
