//! One environment: its rapier world, robot, spawned objects, target and goal, and the episode
//! bookkeeping (reward terms, success flags, terminations). `reset` rebuilds the world from scratch,
//! which keeps episodes independent and reruns bit-identical.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::{Quat, Vec3};
use rapier3d::math::Pose;
use rapier3d::prelude::*;

use super::config::{HandModel, SceneKind, SimConfig};
use super::contacts::{self, ContactReport};
use super::rewards::{self, RewardInputs, RewardTerms};
use super::robot::Robot;
use super::world::{self, ObjectShapes};
use super::{ACTION_DIM, EpisodeEnd};
use crate::weighted_draw::weighted_index;

/// Speed above which a body counts as exploding, m/s.
const MAX_SPEED: f32 = 30.0;
/// Distance from the base beyond which a body counts as lost, metres.
const MAX_DISTANCE: f32 = 4.0;

/// One spawned object.
#[derive(Clone, Copy, Debug)]
pub struct Spawned {
    pub body: RigidBodyHandle,
    /// Index into the shard's object shapes.
    pub kind: usize,
}

/// Running state of the current episode.
#[derive(Clone, Debug, Default)]
pub struct Episode {
    pub steps: u32,
    pub terms: RewardTerms,
    pub lifted: bool,
    pub goal_reached: bool,
    pub prev: Option<RewardInputs>,
    /// Lowest OBB point of the target when the episode started.
    pub start_low_z: f32,
    /// Control steps of a scripted head start before the policy took over (0: a normal start).
    pub head_start_steps: u32,
}

/// What one control step produced.
#[derive(Clone, Copy, Debug)]
pub struct StepResult {
    pub reward: f32,
    pub end: Option<EpisodeEnd>,
}

pub struct Env {
    pub world: PhysicsWorld,
    pub robot: Robot,
    pub objects: Vec<Spawned>,
    pub target: usize,
    pub goal: Vec3,
    pub episode: Episode,
    pub rng: ChaCha8Rng,
    pub scene: SceneKind,
    pub last_contacts: ContactReport,
    /// Local OBB (centre, half extents) of each spawned object.
    pub obb_local: Vec<(Vec3, Vec3)>,
}

/// Object choice for a reset.
pub struct SpawnPlan<'a> {
    pub shapes: &'a [ObjectShapes],
    /// Indices of the objects that may be sampled.
    pub pool: &'a [usize],
    /// Forced first object (becomes the target).
    pub first: Option<usize>,
    /// Draw weights over `pool` for the first object, which then becomes the target (training's
    /// object curriculum); `None` draws uniformly. Ignored when `first` is set.
    pub weights: Option<&'a [f64]>,
}

impl SpawnPlan<'_> {
    /// Whether the first spawned object is the target (forced, or drawn by weight).
    fn first_is_target(&self) -> bool {
        self.first.is_some() || self.weights.is_some()
    }
}

fn new_world(cfg: &SimConfig) -> PhysicsWorld {
    let mut w = PhysicsWorld::new();
    w.gravity = Vec3::new(0.0, 0.0, -9.81);
    w.integration_parameters.dt = cfg.physics_dt();
    w.integration_parameters.num_solver_iterations = cfg.solver.substeps.max(1);
    w.integration_parameters.normalized_allowed_linear_error = cfg.solver.allowed_linear_error.max(0.0);
    w.integration_parameters.normalized_prediction_distance = cfg.solver.prediction_distance.max(1e-4);
    w.integration_parameters.contact_recycling = cfg.solver.contact_recycling;
    if cfg.solver.coulomb_friction {
        w.integration_parameters.friction_model = rapier3d::prelude::FrictionModel::Coulomb;
    }
    let base = w.integration_parameters.contact_softness.natural_frequency;
    let scale = cfg.solver.contact_frequency.max(1.0) / base;
    w.integration_parameters.contact_softness.natural_frequency *= scale;
    w.integration_parameters.static_contact_softness.natural_frequency *= scale;
    w.integration_parameters.warmstart_joints = cfg.solver.warmstart_joints;
    w
}

impl Env {
    pub fn new(cfg: &SimConfig, plan: &SpawnPlan, rng: ChaCha8Rng) -> Self {
        let mut world = new_world(cfg);
        let robot = Robot::insert(&mut world, &cfg.hand, cfg.solver.finger_extra_iterations);
        let mut env = Self {
            world,
            robot,
            objects: Vec::new(),
            target: 0,
            goal: Vec3::ZERO,
            episode: Episode::default(),
            rng,
            scene: cfg.scene,
            last_contacts: ContactReport::default(),
            obb_local: Vec::new(),
        };
        env.reset(cfg, plan);
        env
    }

    pub fn reset(&mut self, cfg: &SimConfig, plan: &SpawnPlan) {
        self.world = new_world(cfg);
        self.scene = cfg.scene;
        world::insert_scenery(&mut self.world, cfg.scene, cfg.solver.fresh_wall_contacts);
        self.robot = Robot::insert(&mut self.world, &cfg.hand, cfg.solver.finger_extra_iterations);
        self.objects.clear();
        self.obb_local.clear();
        self.spawn(cfg, plan);
        self.settle(cfg);
        self.target = self.choose_target(plan.first_is_target());
        self.goal = self.sample_goal();
        self.episode = Episode { start_low_z: self.target_low_z(), ..Episode::default() };
        self.episode.prev = Some(self.reward_inputs());
    }

    /// Start the episode afresh from the current state, as if it had just been reset here: steps,
    /// reward terms and success latches from zero, the shaping potentials taken from now (so what
    /// brought the env here pays nothing), the support height kept from the reset.
    pub fn restart_episode_here(&mut self, head_start_steps: u32) {
        self.episode = Episode { start_low_z: self.episode.start_low_z, head_start_steps, ..Episode::default() };
        self.episode.prev = Some(self.reward_inputs());
    }

    fn spawn(&mut self, cfg: &SimConfig, plan: &SpawnPlan) {
        let n = cfg.objects_per_env.max(1);
        let support = world::support_height(cfg.scene);
        let (xr, yr) = match cfg.scene {
            SceneKind::Tabletop => ([0.4f32, 0.64f32], [-0.2f32, 0.2f32]),
            SceneKind::Bin => {
                let [cx, cy] = world::BIN_CENTER;
                let [hx, hy] = world::BIN_INNER_HALF;
                ([cx - hx, cx + hx], [cy - hy, cy + hy])
            }
        };
        let mut placed: Vec<(Vec3, f32)> = Vec::with_capacity(n);
        let mut stack_z = support;
        for k in 0..n {
            let kind = match (k, plan.first, plan.weights) {
                (0, Some(f), _) => f,
                (0, None, Some(w)) => plan.pool[weighted_index(&mut self.rng, w)],
                _ => plan.pool[self.rng.random_range(0..plan.pool.len())],
            };
            let shape = &plan.shapes[kind];
            let yaw: f32 = self.rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
            let tilt_x: f32 = self.rng.random_range(-0.08..0.08);
            let tilt_y: f32 = self.rng.random_range(-0.08..0.08);
            let rot = Quat::from_rotation_z(yaw) * Quat::from_rotation_x(tilt_x) * Quat::from_rotation_y(tilt_y);
            let r = shape.radius_xy();
            let margin = match cfg.scene {
                SceneKind::Tabletop => 0.0,
                SceneKind::Bin => r.min(0.12),
            };
            let mut xy = Vec3::ZERO;
            for _ in 0..20 {
                let lo_x = xr[0] + margin;
                let hi_x = (xr[1] - margin).max(lo_x + 1e-3);
                let lo_y = yr[0] + margin;
                let hi_y = (yr[1] - margin).max(lo_y + 1e-3);
                xy = Vec3::new(self.rng.random_range(lo_x..hi_x), self.rng.random_range(lo_y..hi_y), 0.0);
                let clear = placed.iter().all(|(p, pr)| (*p - xy).length() > (r + pr) * 0.9);
                if clear || cfg.scene == SceneKind::Bin {
                    break;
                }
            }
            // Lowest point of the rotated local bounds, so the object starts just above the support.
            let lo = rotated_low_z(&rot, shape);
            let base_z = match cfg.scene {
                SceneKind::Tabletop => support,
                SceneKind::Bin => stack_z,
            };
            let z = base_z + 0.01 - lo;
            let height = rotated_high_z(&rot, shape) - lo;
            stack_z += height + 0.005;
            placed.push((xy, r));
            let body = shape.insert(&mut self.world, Pose::from_parts(Vec3::new(xy.x, xy.y, z), rot), k);
            self.objects.push(Spawned { body, kind });
            self.obb_local.push((shape.local_center(), shape.half_extents()));
        }
    }

    fn settle(&mut self, cfg: &SimConfig) {
        for i in 0..cfg.solver.settle_steps {
            self.robot.advance_arm(&mut self.world.bodies, self.world.integration_parameters.dt);
            self.world.step();
            if i >= 8 && self.objects_at_rest() {
                break;
            }
        }
        self.robot.qd = [0.0; 6];
    }

    fn objects_at_rest(&self) -> bool {
        self.objects.iter().all(|o| match self.world.bodies.get(o.body) {
            Some(b) => b.is_sleeping() || (b.linvel().length() < 0.03 && b.angvel().length() < 0.3),
            None => true,
        })
    }

    fn in_workspace(&self, k: usize) -> bool {
        let p = self.object_center(k);
        let support = world::support_height(self.scene);
        p.x >= world::WORK_X[0]
            && p.x <= world::WORK_X[1]
            && p.y >= world::WORK_Y[0]
            && p.y <= world::WORK_Y[1]
            && p.z < support + 0.35
            && p.z > support - 0.05
    }

    fn choose_target(&mut self, forced_first: bool) -> usize {
        if forced_first && self.in_workspace(0) {
            return 0;
        }
        let n = self.objects.len();
        let count = (0..n).filter(|&k| self.in_workspace(k)).count();
        if count == 0 {
            return 0;
        }
        let pick = self.rng.random_range(0..count);
        (0..n).filter(|&k| self.in_workspace(k)).nth(pick).unwrap_or(0)
    }

    fn sample_goal(&mut self) -> Vec3 {
        let x = self.rng.random_range(0.35f32..0.7);
        let y = self.rng.random_range(-0.25f32..0.25);
        let z = world::support_height(self.scene) + self.rng.random_range(0.1f32..0.3);
        Vec3::new(x, y, z)
    }

    pub fn body_pose(&self, k: usize) -> Pose {
        self.world.bodies.get(self.objects[k].body).map_or(Pose::IDENTITY, |b| *b.position())
    }

    /// World centre of object `k`'s OBB.
    pub fn object_center(&self, k: usize) -> Vec3 {
        let lc = self.obb_local.get(k).map_or(Vec3::ZERO, |o| o.0);
        self.body_pose(k).transform_point(lc)
    }

    /// Lowest z of the target's OBB.
    pub fn target_low_z(&self) -> f32 {
        let (c, axes) = self.target_obb();
        c.z - axes.iter().map(|a| a.z.abs()).sum::<f32>()
    }

    /// Target OBB as centre and three half-axis vectors (world frame).
    pub fn target_obb(&self) -> (Vec3, [Vec3; 3]) {
        self.object_obb(self.target)
    }

    /// World centre and half-axis vectors of object `k`'s oriented bounding box.
    pub fn object_obb(&self, k: usize) -> (Vec3, [Vec3; 3]) {
        let pose = self.body_pose(k);
        let (lc, h) = self.obb_local.get(k).copied().unwrap_or((Vec3::ZERO, Vec3::splat(0.01)));
        let r = pose.rotation;
        (
            pose.transform_point(lc),
            [r * Vec3::new(h.x, 0.0, 0.0), r * Vec3::new(0.0, h.y, 0.0), r * Vec3::new(0.0, 0.0, h.z)],
        )
    }

    pub fn reward_inputs(&self) -> RewardInputs {
        let (c, _) = self.target_obb();
        let mut d = 0.0;
        for t in 0..super::hand::NUM_TIPS {
            d += (self.robot.tip_pose(&self.world.bodies, t).translation - c).length();
        }
        RewardInputs {
            grab_distance: d / super::hand::NUM_TIPS as f32,
            lift_height: self.target_low_z() - self.episode.start_low_z,
            goal_distance: (c - self.goal).length(),
        }
    }

    /// Whether every body is finite and within bounds.
    pub fn is_stable(&self) -> bool {
        if !self.world.quarantine().is_empty() {
            return false;
        }
        self.world.bodies.iter().all(|(_, b)| {
            let p = b.translation();
            let v = b.linvel();
            p.is_finite()
                && v.is_finite()
                && b.angvel().is_finite()
                && p.length() < MAX_DISTANCE
                && v.length() < MAX_SPEED
        })
    }

    /// One control step: EMA update, `substeps` physics steps, reward and termination.
    pub fn step(&mut self, cfg: &SimConfig, action: &[f32]) -> StepResult {
        let a = cfg.ema_alpha;
        for i in 0..ACTION_DIM {
            let v = action.get(i).copied().unwrap_or(0.0);
            self.robot.last_action[i] = executed_action(v);
        }
        for i in 0..6 {
            self.robot.vel_target[i] =
                a * self.robot.last_action[i] * cfg.arm_speed + (1.0 - a) * self.robot.vel_target[i];
        }
        for s in 0..super::hand::NUM_SERVOS {
            let target = 0.5 * (self.robot.last_action[6 + s] + 1.0);
            self.robot.servo_target[s] = a * target + (1.0 - a) * self.robot.servo_target[s];
        }
        self.robot.update_joint_targets();
        let dt = self.world.integration_parameters.dt;
        let mut report = ContactReport::default();
        let mut quarantined = false;
        for _ in 0..cfg.substeps_per_control() {
            self.robot.advance_arm(&mut self.world.bodies, dt);
            self.robot.advance_servos(&mut self.world, &cfg.hand, dt);
            self.world.step();
            if self.robot.model == HandModel::Kinematic {
                let robot = &mut self.robot;
                contacts::finger_contacts(&self.world, dt, &mut robot.finger_gaps, &mut robot.finger_forces);
            }
            // Rapier disables bodies whose state went non-finite; that alone means the env is broken.
            quarantined |= !self.world.quarantine().is_empty();
            report.merge(&contacts::scan(&self.world, dt));
        }
        self.last_contacts = report;
        self.episode.steps += 1;
        if quarantined || !self.is_stable() {
            return StepResult { reward: 0.0, end: Some(EpisodeEnd::Unstable) };
        }
        let now = self.reward_inputs();
        let prev = self.episode.prev.unwrap_or(now);
        if now.lift_height >= cfg.rewards.lift_height {
            self.episode.lifted = true;
        }
        let terms = rewards::step_terms(&cfg.rewards, &prev, &now, self.episode.lifted);
        self.episode.prev = Some(now);
        self.episode.terms.add(&terms);
        if now.goal_distance < cfg.rewards.goal_radius {
            self.episode.goal_reached = true;
        }
        let end = if report.arm_penetrates || report.arm_force > cfg.rewards.arm_force_limit {
            Some(EpisodeEnd::ArmContact)
        } else if report.palm_penetrates || report.table_force > cfg.rewards.table_force_limit {
            Some(EpisodeEnd::TableContact)
        } else if self.episode.steps >= cfg.max_steps() {
            Some(EpisodeEnd::TimeOut)
        } else {
            None
        };
        StepResult { reward: terms.total(), end }
    }
}

fn rotated_low_z(rot: &Quat, s: &ObjectShapes) -> f32 {
    corner_z(rot, s).0
}

fn rotated_high_z(rot: &Quat, s: &ObjectShapes) -> f32 {
    corner_z(rot, s).1
}

fn corner_z(rot: &Quat, s: &ObjectShapes) -> (f32, f32) {
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for i in 0..8 {
        let c = Vec3::new(
            if i & 1 == 0 { s.local_min.x } else { s.local_max.x },
            if i & 2 == 0 { s.local_min.y } else { s.local_max.y },
            if i & 4 == 0 { s.local_min.z } else { s.local_max.z },
        );
        let z = (*rot * c).z;
        lo = lo.min(z);
        hi = hi.max(z);
    }
    (lo, hi)
}

/// The value an action component takes effect as: clamped to [-1, 1], non-finite values as 0
/// (a policy's NaN must not reach the physics). Demonstrations record actions through this too.
pub fn executed_action(v: f32) -> f32 {
    if v.is_finite() { v.clamp(-1.0, 1.0) } else { 0.0 }
}
