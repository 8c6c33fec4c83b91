//! Building blocks of one environment's rapier world: collider roles (stored in `user_data` so
//! contact scans know what touched what), collision groups, the fixed scenery (table, bin) and the
//! per-object collider shapes prepared once from the object set.

use rapier3d::glamx::{Quat, Vec3};
use rapier3d::math::Pose;
use rapier3d::prelude::*;

use super::SimError;
use super::config::SceneKind;
use crate::objects::{ObjectSpec, Shape};

/// What a collider belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Table = 1,
    Bin = 2,
    ArmLink = 3,
    Palm = 4,
    Finger = 5,
    Object = 6,
    Floor = 7,
}

/// Height of the room floor, metres below the table top.
pub const FLOOR_Z: f32 = -0.75;

pub fn user_data(role: Role, index: usize) -> u128 {
    ((role as u128) << 32) | index as u128
}

/// Role and index of a collider's `user_data`.
pub fn role_of(data: u128) -> Option<(Role, usize)> {
    let index = (data & 0xffff_ffff) as usize;
    let role = match data >> 32 {
        1 => Role::Table,
        2 => Role::Bin,
        3 => Role::ArmLink,
        4 => Role::Palm,
        5 => Role::Finger,
        6 => Role::Object,
        7 => Role::Floor,
        _ => return None,
    };
    Some((role, index))
}

const SCENERY: Group = Group::GROUP_1;
const ROBOT: Group = Group::GROUP_2;
const OBJECT: Group = Group::GROUP_3;

/// Robot links never collide with each other (jointed neighbours would fight the joints).
pub fn groups_robot() -> InteractionGroups {
    InteractionGroups::new(ROBOT, SCENERY.union(OBJECT), InteractionTestMode::And)
}
pub fn groups_scenery() -> InteractionGroups {
    InteractionGroups::new(SCENERY, ROBOT.union(OBJECT), InteractionTestMode::And)
}
pub fn groups_object() -> InteractionGroups {
    InteractionGroups::new(OBJECT, SCENERY.union(ROBOT).union(OBJECT), InteractionTestMode::And)
}

/// Table top centre (x, y) and half extents; the top surface is z = 0.
pub const TABLE_CENTER: [f32; 2] = [0.45, 0.0];
pub const TABLE_HALF: [f32; 3] = [0.75, 0.75, 0.05];
pub const TABLE_COLOR: [u8; 3] = [150, 120, 90];
pub const TABLE_FRICTION: f32 = 0.7;
/// Bin: inner half extents (x, y), wall height and thickness, floor thickness, centre.
pub const BIN_CENTER: [f32; 2] = [0.52, 0.0];
pub const BIN_INNER_HALF: [f32; 2] = [0.16, 0.2];
pub const BIN_WALL_HEIGHT: f32 = 0.12;
pub const BIN_WALL: f32 = 0.01;
pub const BIN_FLOOR: f32 = 0.01;
pub const BIN_COLOR: [u8; 3] = [60, 90, 160];

/// Horizontal distance from the point (`x`, `y`) to the nearest inner wall of the bin; negative
/// over or beyond a wall.
pub fn bin_wall_gap(x: f32, y: f32) -> f32 {
    (BIN_INNER_HALF[0] - (x - BIN_CENTER[0]).abs()).min(BIN_INNER_HALF[1] - (y - BIN_CENTER[1]).abs())
}

/// Workspace in front of the robot where objects and goals are placed.
pub const WORK_X: [f32; 2] = [0.3, 0.75];
pub const WORK_Y: [f32; 2] = [-0.3, 0.3];

/// Height of the surface objects rest on in this scene.
pub fn support_height(scene: SceneKind) -> f32 {
    match scene {
        SceneKind::Tabletop => 0.0,
        SceneKind::Bin => BIN_FLOOR,
    }
}

/// Cuboids (centre, half extents) of the bin: floor then four walls.
pub fn bin_boxes() -> [(Vec3, Vec3); 5] {
    let [cx, cy] = BIN_CENTER;
    let [hx, hy] = BIN_INNER_HALF;
    let t = BIN_WALL * 0.5;
    let wz = BIN_FLOOR + BIN_WALL_HEIGHT * 0.5;
    let wh = BIN_WALL_HEIGHT * 0.5;
    [
        (Vec3::new(cx, cy, BIN_FLOOR * 0.5), Vec3::new(hx + BIN_WALL, hy + BIN_WALL, BIN_FLOOR * 0.5)),
        (Vec3::new(cx + hx + t, cy, wz), Vec3::new(t, hy + BIN_WALL, wh)),
        (Vec3::new(cx - hx - t, cy, wz), Vec3::new(t, hy + BIN_WALL, wh)),
        (Vec3::new(cx, cy + hy + t, wz), Vec3::new(hx, t, wh)),
        (Vec3::new(cx, cy - hy - t, wz), Vec3::new(hx, t, wh)),
    ]
}

/// Insert the table (and the bin) as one fixed body; `fresh_wall_contacts`: the bin walls' contact
/// pairs are recomputed every physics step instead of recycled.
pub fn insert_scenery(world: &mut PhysicsWorld, scene: SceneKind, fresh_wall_contacts: bool) {
    let fixed = world.insert_body(RigidBodyBuilder::fixed());
    let table = ColliderBuilder::cuboid(TABLE_HALF[0], TABLE_HALF[1], TABLE_HALF[2])
        .translation(Vec3::new(TABLE_CENTER[0], TABLE_CENTER[1], -TABLE_HALF[2]))
        .friction(TABLE_FRICTION)
        .collision_groups(groups_scenery())
        .user_data(user_data(Role::Table, 0));
    world.insert_collider(table, Some(fixed));
    // A floor below the table catches whatever falls off, so a dropped object lies still
    // instead of falling until the explosion guard fires.
    let floor = ColliderBuilder::cuboid(3.0, 3.0, 0.05)
        .translation(Vec3::new(0.0, 0.0, FLOOR_Z - 0.05))
        .collision_groups(groups_scenery())
        .user_data(user_data(Role::Floor, 0));
    world.insert_collider(floor, Some(fixed));
    if scene == SceneKind::Bin {
        for (i, (c, h)) in bin_boxes().into_iter().enumerate() {
            // Rapier never recycles the contacts of a collider with active hooks (the hook itself
            // does nothing here: `PhysicsWorld::step` runs with no hooks). See `SolverConfig`.
            let fresh = fresh_wall_contacts && i > 0;
            let col = ColliderBuilder::cuboid(h.x, h.y, h.z)
                .translation(c)
                .friction(TABLE_FRICTION)
                .collision_groups(groups_scenery())
                .active_hooks(if fresh { ActiveHooks::MODIFY_SOLVER_CONTACTS } else { ActiveHooks::empty() })
                .user_data(user_data(Role::Bin, i));
            world.insert_collider(col, Some(fixed));
        }
    }
}

/// An object's colliders, ready to insert many times.
#[derive(Clone)]
pub struct ObjectShapes {
    pub name: String,
    pub color: [u8; 3],
    pub parts: Vec<(SharedShape, Pose)>,
    /// The same parts in the object-file convention (cylinders along z), for the camera.
    pub visual: Vec<(Shape, Pose)>,
    pub density: f32,
    /// Bounds of the object in its own frame (the OBB of observations and rewards).
    pub local_min: Vec3,
    pub local_max: Vec3,
}

/// Rotation of roll, pitch, yaw applied about x, then y, then z.
pub fn rpy(r: [f32; 3]) -> Quat {
    Quat::from_rotation_z(r[2]) * Quat::from_rotation_y(r[1]) * Quat::from_rotation_x(r[0])
}

impl ObjectShapes {
    pub fn from_spec(spec: &ObjectSpec) -> Result<Self, SimError> {
        let mut parts = Vec::with_capacity(spec.parts.len());
        let mut visual = Vec::with_capacity(spec.parts.len());
        let mut volume = 0.0;
        let mut local_min = Vec3::splat(f32::INFINITY);
        let mut local_max = Vec3::splat(f32::NEG_INFINITY);
        for (i, part) in spec.parts.iter().enumerate() {
            let [x, y, z] = part.position;
            let pose = Pose::from_parts(Vec3::new(x, y, z), rpy(part.rotation_rpy));
            // Rapier's cylinders run along y; ours along z.
            visual.push((part.shape.clone(), pose));
            let to_z = Quat::from_rotation_x(std::f32::consts::FRAC_PI_2);
            let (shape, pose) = match &part.shape {
                Shape::Box { half_extents: h } => (SharedShape::cuboid(h[0], h[1], h[2]), pose),
                Shape::Sphere { radius } => (SharedShape::ball(*radius), pose),
                Shape::Cylinder { radius, half_height } => {
                    (SharedShape::cylinder(*half_height, *radius), pose * Pose::from_rotation(to_z))
                }
                Shape::Capsule { radius, half_height } => (SharedShape::capsule_z(*half_height, *radius), pose),
                Shape::ConvexHull { points } => {
                    let pts: Vec<Vec3> = points.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect();
                    let hull = SharedShape::convex_hull(&pts)
                        .ok_or_else(|| SimError::BadShape { object: spec.name.clone(), part: i })?;
                    (hull, pose)
                }
            };
            volume += shape.mass_properties(1.0).mass();
            let aabb = shape.compute_aabb(&pose);
            local_min = local_min.min(aabb.mins);
            local_max = local_max.max(aabb.maxs);
            parts.push((shape, pose));
        }
        let positive = volume > 0.0 && spec.mass > 0.0;
        if parts.is_empty() || !positive {
            return Err(SimError::BadShape { object: spec.name.clone(), part: 0 });
        }
        Ok(Self {
            name: spec.name.clone(),
            color: spec.color,
            parts,
            visual,
            density: spec.mass / volume,
            local_min,
            local_max,
        })
    }

    pub fn half_extents(&self) -> Vec3 {
        (self.local_max - self.local_min) * 0.5
    }

    pub fn local_center(&self) -> Vec3 {
        (self.local_max + self.local_min) * 0.5
    }

    /// Radius of the object's footprint around its frame origin (used to space spawns).
    pub fn radius_xy(&self) -> f32 {
        let a = self.local_min.truncate().abs().max(self.local_max.truncate().abs());
        a.length()
    }

    /// Insert as a dynamic body at `pose`; `index` is the spawn index (instance id source).
    pub fn insert(&self, world: &mut PhysicsWorld, pose: Pose, index: usize) -> RigidBodyHandle {
        let body = world.insert_body(RigidBodyBuilder::dynamic().pose(pose));
        for (shape, p) in &self.parts {
            let col = ColliderBuilder::new(shape.clone())
                .position(*p)
                .density(self.density)
                .friction(0.8)
                .collision_groups(groups_object())
                .user_data(user_data(Role::Object, index));
            world.insert_collider(col, Some(body));
        }
        body
    }
}
