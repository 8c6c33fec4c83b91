//! Range checks of a `SimConfig`, so that a bad value in a config file or a `--set` is refused up
//! front with its dotted key, instead of surfacing as a crashed actor (a zero physics rate), an
//! episode that ends on its first step (a negative force limit) or NaN rewards. Runs in
//! `RunConfig::validate` and again when a shard is built, for callers that bypass the run config.

use super::config::{HandConfig, RewardWeights, SimConfig, SolverConfig};

/// How a number may range.
#[derive(Clone, Copy)]
enum Range {
    /// Finite and > 0.
    Positive,
    /// Finite and ≥ 0.
    NonNegative,
    /// Finite, any sign (reward weights: a negative alive term is a time penalty).
    Finite,
    /// > 0, +∞ allowed (a force limit of ∞ never terminates).
    PositiveOrInfinite,
    /// In (0, 1].
    UnitOpenClosed,
}

fn check(errors: &mut Vec<String>, key: &str, v: f32, range: Range) {
    let (ok, what) = match range {
        Range::Positive => (v.is_finite() && v > 0.0, "a finite number > 0"),
        Range::NonNegative => (v.is_finite() && v >= 0.0, "a finite number ≥ 0"),
        Range::Finite => (v.is_finite(), "a finite number"),
        Range::PositiveOrInfinite => (v > 0.0, "a number > 0 (inf allowed)"),
        Range::UnitOpenClosed => (v > 0.0 && v <= 1.0, "in (0, 1]"),
    };
    if !ok {
        errors.push(format!("sim.{key} must be {what}, got {v}"));
    }
}

impl SimConfig {
    /// Every out-of-range value, each named by its key; `Err` lists them all at once.
    pub fn validate(&self) -> Result<(), String> {
        use Range::*;
        let mut e = Vec::new();
        if self.objects_per_env == 0 {
            e.push("sim.objects_per_env must be at least 1, got 0".to_string());
        }
        check_all(
            &mut e,
            &[
                ("physics_hz", self.physics_hz, Positive),
                ("control_hz", self.control_hz, Positive),
                ("episode_seconds", self.episode_seconds, Positive),
                ("ema_alpha", self.ema_alpha, UnitOpenClosed),
                ("arm_speed", self.arm_speed, Positive),
            ],
        );
        // Only between two valid rates: a zero or NaN rate has its own message above.
        if self.physics_hz > 0.0 && self.control_hz > 0.0 && self.physics_hz < self.control_hz {
            e.push(format!(
                "sim.physics_hz ({}) must be at least sim.control_hz ({}): one physics step per control step at least",
                self.physics_hz, self.control_hz
            ));
        }
        rewards(&mut e, &self.rewards);
        solver(&mut e, &self.solver);
        hand(&mut e, &self.hand);
        if e.is_empty() { Ok(()) } else { Err(e.join("; ")) }
    }
}

/// Each `(key, value, range)` of one section.
fn check_all(e: &mut Vec<String>, table: &[(&str, f32, Range)]) {
    for &(key, v, range) in table {
        check(e, key, v, range);
    }
}

fn rewards(e: &mut Vec<String>, r: &RewardWeights) {
    use Range::*;
    check_all(
        e,
        &[
            ("rewards.alive", r.alive, Finite),
            ("rewards.grab", r.grab, Finite),
            ("rewards.lift", r.lift, Finite),
            ("rewards.reach_goal", r.reach_goal, Finite),
            ("rewards.goal_bonus", r.goal_bonus, Finite),
            ("rewards.lift_height", r.lift_height, Positive),
            ("rewards.lift_deadband", r.lift_deadband, NonNegative),
            ("rewards.goal_radius", r.goal_radius, Positive),
            ("rewards.grab_reached", r.grab_reached, NonNegative),
            ("rewards.arm_force_limit", r.arm_force_limit, PositiveOrInfinite),
            ("rewards.table_force_limit", r.table_force_limit, PositiveOrInfinite),
        ],
    );
    if r.lift_deadband >= r.lift_height {
        e.push(format!(
            "sim.rewards.lift_deadband ({}) must be below sim.rewards.lift_height ({}): no lift would ever pay",
            r.lift_deadband, r.lift_height
        ));
    }
}

fn solver(e: &mut Vec<String>, s: &SolverConfig) {
    use Range::*;
    if s.substeps == 0 {
        e.push("sim.solver.substeps must be at least 1, got 0".to_string());
    }
    check_all(
        e,
        &[
            ("solver.allowed_linear_error", s.allowed_linear_error, Positive),
            ("solver.prediction_distance", s.prediction_distance, NonNegative),
            ("solver.contact_frequency", s.contact_frequency, Positive),
        ],
    );
}

fn hand(e: &mut Vec<String>, h: &HandConfig) {
    use Range::*;
    check_all(
        e,
        &[
            ("hand.squeeze_depth", h.squeeze_depth, Positive),
            ("hand.stop_force", h.stop_force, Positive),
            ("hand.creep_distance", h.creep_distance, NonNegative),
            ("hand.creep_speed", h.creep_speed, Positive),
            ("hand.stiffness", h.stiffness, NonNegative),
            ("hand.damping", h.damping, NonNegative),
            ("hand.max_torque", h.max_torque, Positive),
            ("hand.friction", h.friction, NonNegative),
            ("hand.link_mass", h.link_mass, Positive),
            ("hand.armature", h.armature, NonNegative),
            ("hand.thumb_torque_scale", h.thumb_torque_scale, Positive),
            ("hand.thumb_stiffness_scale", h.thumb_stiffness_scale, Positive),
            ("hand.servo_speed", h.servo_speed, Positive),
        ],
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass() {
        assert_eq!(SimConfig::default().validate(), Ok(()));
    }

    #[test]
    fn each_bad_value_is_named_by_its_key_with_its_value() {
        let mut c = SimConfig { physics_hz: 0.0, ema_alpha: 1.5, arm_speed: f32::NAN, ..SimConfig::default() };
        c.rewards.table_force_limit = -5.0;
        c.hand.max_torque = -1.0;
        c.solver.substeps = 0;
        let err = c.validate().unwrap_err();
        for part in [
            "sim.physics_hz must be a finite number > 0, got 0",
            "sim.ema_alpha must be in (0, 1], got 1.5",
            "sim.arm_speed must be a finite number > 0, got NaN",
            "sim.rewards.table_force_limit must be a number > 0 (inf allowed), got -5",
            "sim.hand.max_torque must be a finite number > 0, got -1",
            "sim.solver.substeps must be at least 1",
        ] {
            assert!(err.contains(part), "missing `{part}` in: {err}");
        }
        assert!(!err.contains("at least sim.control_hz"), "a zero rate gets one message, not two: {err}");
    }

    #[test]
    fn a_physics_rate_below_the_control_rate_is_refused() {
        let c = SimConfig { physics_hz: 5.0, control_hz: 10.0, ..SimConfig::default() };
        assert!(c.validate().is_err_and(|e| e.contains("at least sim.control_hz")));
    }

    #[test]
    fn an_infinite_force_limit_means_never_terminate_and_is_accepted() {
        let mut c = SimConfig::default();
        c.rewards.table_force_limit = f32::INFINITY;
        c.rewards.arm_force_limit = f32::INFINITY;
        assert_eq!(c.validate(), Ok(()));
    }
}
