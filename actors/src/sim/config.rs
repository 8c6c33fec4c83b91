//! Simulation configuration: scene choice, object sampling, rates, solver and hand settings, EMA
//! smoothing and the reward weights of SPEC §5. Every field has a default, so a config file only
//! names what it changes; unknown keys are refused so typos surface instead of being ignored.

use serde::{Deserialize, Serialize};

use crate::objects::Split;

/// Which scene an environment builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// Objects scattered on the open table.
    #[default]
    Tabletop,
    /// Objects heaped inside a container with four walls and a floor.
    Bin,
}

/// Weights and thresholds of the teacher reward (SPEC §5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardWeights {
    pub alive: f32,
    pub grab: f32,
    pub lift: f32,
    pub reach_goal: f32,
    pub goal_bonus: f32,
    /// `h_lifted`, metres: lift reward saturates and the `lifted` flag latches here.
    pub lift_height: f32,
    /// Rises of the target's lowest point up to this height pay no lift reward, metres. An object
    /// dropped slightly tilted rocks flat in the first control steps after the settle and stays
    /// 0.7–1.6 mm higher (cups, bottles, fruit): paid 40 × that every step, it earned 1–6 per
    /// episode untouched — as much as the whole grab term — and ending an episode forfeits it, a
    /// reason to keep the hand away from the target. 0 pays every rise, as runs before it did.
    pub lift_deadband: f32,
    /// `d̄_goal`, metres: the goal bonus pays and the `goal` flag latches below this distance.
    pub goal_radius: f32,
    /// Mean fingertip→target distance below which the grab term is exhausted, metres.
    pub grab_reached: f32,
    /// Arm-link contact force that ends the episode, newtons.
    pub arm_force_limit: f32,
    /// Table / bin contact force that ends the episode, newtons.
    pub table_force_limit: f32,
    /// Reach goal and goal bonus pay only from the step the target is first lifted on (the
    /// `lifted` latch). Before that the target rests on its support: pushing it across the table
    /// is not retrieving it, nudging it away from the goal would cost up to `reach_goal` × the
    /// push (a reason to keep the hand away from the target), and a tall object whose centre
    /// happens to lie within `goal_radius` of the goal would collect the bonus every step
    /// untouched. `false` pays both terms from the first step.
    pub goal_after_lift: bool,
}

impl Default for RewardWeights {
    fn default() -> Self {
        Self {
            alive: 0.01,
            grab: 10.0,
            lift: 40.0,
            reach_goal: 100.0,
            goal_bonus: 10.0,
            lift_height: 0.10,
            lift_deadband: 0.005,
            goal_radius: 0.05,
            grab_reached: 0.06,
            arm_force_limit: 5.0,
            table_force_limit: 25.0,
            goal_after_lift: true,
        }
    }
}

/// Rapier solver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverConfig {
    /// Solver substeps per physics step (rapier's `num_solver_iterations`).
    pub substeps: usize,
    /// Extra iterations for the finger bodies (rapier's `additional_solver_iterations`).
    pub finger_extra_iterations: usize,
    /// Physics steps used to let dropped objects come to rest at reset (upper bound).
    pub settle_steps: usize,
    /// Rapier's geometric slop (`normalized_allowed_linear_error`), metres.
    pub allowed_linear_error: f32,
    /// Distance below which rapier builds (speculative) contacts, metres. Rapier's default of
    /// 2 cm lets a finger descending past an object's edge a centimetre away push it down.
    pub prediction_distance: f32,
    /// Rapier may keep a contact pair's points unchanged while the pair moved less than 5 cm
    /// (`contact_recycling`); a closing finger then pushes on stale contact points.
    pub contact_recycling: bool,
    /// One Coulomb friction constraint per contact point instead of rapier's simplified
    /// one-per-manifold model; grasps hold by friction, so this is the accurate choice.
    pub coulomb_friction: bool,
    /// Natural frequency (Hz) of the contact constraint spring between dynamic bodies; higher is
    /// stiffer (less interpenetration under a squeeze).
    pub contact_frequency: f32,
    /// Warm-start the finger joints with last step's impulses (stiffer joints under load).
    pub warmstart_joints: bool,
    /// Exempt the bin walls' contact pairs from `contact_recycling`. A recycled pair keeps the
    /// contact point and normal of its last full update; a finger descending past a wall's top
    /// edge 1.2–1.4 cm inside it then met the edge's stale diagonal normal and took 17–22 N from a
    /// wall it never touched (the bin's support-contact limit is 25 N). Bin only: the tabletop has
    /// no walls, and recycling off everywhere lost tabletop grasps (docs/simulation.md).
    pub fresh_wall_contacts: bool,
}

impl Default for SolverConfig {
    fn default() -> Self {
        Self {
            substeps: 4,
            finger_extra_iterations: 0,
            settle_steps: 45,
            allowed_linear_error: 0.005,
            prediction_distance: 0.02,
            contact_recycling: true,
            coulomb_friction: false,
            contact_frequency: 30.0,
            warmstart_joints: false,
            fresh_wall_contacts: true,
        }
    }
}

/// How the finger links are simulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandModel {
    /// Dynamic links on revolute joints with finite-torque position motors.
    Motors,
    /// Kinematic links posed from the realised servo positions; a closing servo slows near contact
    /// and stops once one of its links presses `squeeze_depth` into what it touches (a
    /// contact-stopped servo, like a current-limited real one).
    Kinematic,
}

/// Finger actuation: position servos with finite torque make grasps compliant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HandConfig {
    /// Finger simulation model (see `HandModel`).
    pub model: HandModel,
    /// Kinematic model: how deep a closing link presses into an object before its servo stops,
    /// metres. The grip force follows from the contact's stiffness at this depth.
    pub squeeze_depth: f32,
    /// Kinematic model: contact force on one link at which its servo stops closing, newtons (an
    /// object backed by the table cannot give way, so depth alone would crush it into the table).
    pub stop_force: f32,
    /// Kinematic model: below this gap between a link and anything it may touch, a closing servo
    /// moves at `creep_speed` so one physics step cannot overshoot `squeeze_depth`, metres.
    pub creep_distance: f32,
    /// Kinematic model: servo speed near contact, rad/s.
    pub creep_speed: f32,
    /// Servo stiffness, N·m per rad of joint error.
    pub stiffness: f32,
    /// Servo damping, N·m·s per rad.
    pub damping: f32,
    /// Torque limit of every finger joint, N·m.
    pub max_torque: f32,
    /// Friction coefficient of the finger and palm surfaces (combined with the object's by max).
    pub friction: f32,
    /// Mass of one finger link, kg.
    pub link_mass: f32,
    /// Motor model: rotor inertia reflected through the servo's gearbox, added to every finger
    /// link's rotational inertia, kg·m² (MuJoCo's `armature`).
    pub armature: f32,
    /// Torque multiplier of the thumb joints: one thumb opposes four fingers.
    pub thumb_torque_scale: f32,
    /// Stiffness (and damping) multiplier of the thumb servos.
    pub thumb_stiffness_scale: f32,
    /// Servo speed limit: how fast a joint's set point follows its target, rad/s.
    pub servo_speed: f32,
}

impl Default for HandConfig {
    fn default() -> Self {
        Self {
            model: HandModel::Motors,
            squeeze_depth: 0.002,
            stop_force: 10.0,
            creep_distance: 0.012,
            creep_speed: 0.4,
            stiffness: 4.0,
            damping: 0.05,
            max_torque: 0.5,
            friction: 1.5,
            link_mass: 0.03,
            armature: 1.0e-5,
            thumb_torque_scale: 2.0,
            thumb_stiffness_scale: 4.0,
            servo_speed: 4.0,
        }
    }
}

/// Everything that shapes one environment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    pub scene: SceneKind,
    /// Objects spawned per episode (1..).
    pub objects_per_env: usize,
    /// Which objects are sampled.
    pub split: Split,
    /// If set, the first object of every episode is this one, and it becomes the target.
    pub object_filter: Option<String>,
    /// Physics steps per second.
    pub physics_hz: f32,
    /// Policy steps per second (SPEC §3: 10).
    pub control_hz: f32,
    /// `T_max`: episodes are truncated after this many seconds.
    pub episode_seconds: f32,
    /// EMA factor α of `target ← α·a + (1−α)·target`.
    pub ema_alpha: f32,
    /// Joint-velocity target of an arm action of 1, rad/s.
    pub arm_speed: f32,
    pub rewards: RewardWeights,
    pub solver: SolverConfig,
    pub hand: HandConfig,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            scene: SceneKind::Tabletop,
            objects_per_env: 1,
            split: Split::Train,
            object_filter: None,
            physics_hz: 60.0,
            control_hz: 10.0,
            episode_seconds: 10.0,
            ema_alpha: 0.6,
            arm_speed: std::f32::consts::PI,
            rewards: RewardWeights::default(),
            solver: SolverConfig::default(),
            hand: HandConfig::default(),
        }
    }
}

impl SimConfig {
    /// Physics steps per control step (at least one).
    pub fn substeps_per_control(&self) -> usize {
        ((self.physics_hz / self.control_hz).round() as usize).max(1)
    }

    /// Control steps in one episode before truncation.
    pub fn max_steps(&self) -> u32 {
        ((self.episode_seconds * self.control_hz).round() as u32).max(1)
    }

    pub fn physics_dt(&self) -> f32 {
        1.0 / (self.control_hz * self.substeps_per_control() as f32)
    }
}
