//! The privileged simulator state of one environment in nalgebra types, for scripted controllers
//! and debugging (the teacher reads the same facts through its observation vector).

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

use super::convert::{iso_from_pose, vec_to_na};
use super::env::Env;
use super::hand::{self, NUM_SERVOS, NUM_TIPS};
use super::obs::corner_of;
use super::world;

#[derive(Clone, Debug)]
pub struct PrivilegedState {
    pub q: [f32; 6],
    pub qd: [f32; 6],
    pub vel_target: [f32; 6],
    pub servo_target: [f32; NUM_SERVOS],
    /// Flange (= hand frame) pose.
    pub flange: Isometry3<f32>,
    /// The hand's grasp point (see `hand::GRASP_POINT`) in the base frame.
    pub grasp_point: Vector3<f32>,
    pub target_center: Vector3<f32>,
    pub target_rotation: UnitQuaternion<f32>,
    pub target_half_extents: Vector3<f32>,
    pub target_corners: [Vector3<f32>; 8],
    /// Bounding-box corners of every other object of the scene (the clutter around the target).
    pub other_corners: Vec<[Vector3<f32>; 8]>,
    pub target_linvel: Vector3<f32>,
    pub goal: Vector3<f32>,
    pub fingertips: [Vector3<f32>; NUM_TIPS],
    /// Height of the surface the objects rest on.
    pub support_height: f32,
    /// The objects lie in the bin (walls around them).
    pub in_bin: bool,
    pub lifted: bool,
    pub goal_reached: bool,
    pub steps: u32,
}

/// The eight corners of object `k`'s oriented bounding box, world frame.
fn obb_corners(env: &Env, k: usize) -> [Vector3<f32>; 8] {
    let (c, axes) = env.object_obb(k);
    std::array::from_fn(|i| vec_to_na(corner_of(c, &axes, i)))
}

pub fn privileged(env: &Env) -> PrivilegedState {
    let bodies = &env.world.bodies;
    let flange = iso_from_pose(&env.robot.palm_pose(bodies));
    let grasp_point = (flange * Point3::from(vec_to_na(hand::GRASP_POINT))).coords;
    let (c, _) = env.target_obb();
    let pose = env.body_pose(env.target);
    let half = env.obb_local.get(env.target).map_or(Vector3::zeros(), |o| vec_to_na(o.1));
    let target_corners = obb_corners(env, env.target);
    let other_corners = (0..env.objects.len()).filter(|&k| k != env.target).map(|k| obb_corners(env, k)).collect();
    let mut fingertips = [Vector3::zeros(); NUM_TIPS];
    for (t, ft) in fingertips.iter_mut().enumerate() {
        *ft = vec_to_na(env.robot.tip_pose(bodies, t).translation);
    }
    let linvel = bodies.get(env.objects[env.target].body).map_or(Vector3::zeros(), |b| vec_to_na(b.linvel()));
    PrivilegedState {
        q: env.robot.q,
        qd: env.robot.qd,
        vel_target: env.robot.vel_target,
        servo_target: env.robot.servo_target,
        flange,
        grasp_point,
        target_center: vec_to_na(c),
        target_rotation: iso_from_pose(&pose).rotation,
        target_half_extents: half,
        target_corners,
        other_corners,
        target_linvel: linvel,
        goal: vec_to_na(env.goal),
        fingertips,
        support_height: world::support_height(env.scene),
        in_bin: env.scene == super::config::SceneKind::Bin,
        lifted: env.episode.lifted,
        goal_reached: env.episode.goal_reached,
        steps: env.episode.steps,
    }
}
