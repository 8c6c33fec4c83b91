//! Contact forces for the safety terminations, read from the solver's contact impulses after each
//! physics step. Kinematic robot links against the fixed scenery produce no solver impulses, so
//! that pair type is enabled for the narrow phase only and any penetration deeper than
//! `PENETRATION_TOLERANCE` counts as a violation (an immovable arm pushed into a table has, in
//! effect, unbounded force).

use rapier3d::prelude::*;

use super::hand::NUM_FINGER_JOINTS;
use super::world::{Role, role_of};

/// Penetration of a kinematic robot collider into scenery that counts as pushing into it, metres.
pub const PENETRATION_TOLERANCE: f32 = 0.002;

/// The largest forces seen in one physics step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Largest contact force between an arm link and anything, newtons.
    pub arm_force: f32,
    /// Largest contact force between table/bin and anything, newtons.
    pub table_force: f32,
    /// An arm link penetrates the scenery.
    pub arm_penetrates: bool,
    /// The palm (or a kinematic finger link) penetrates the scenery.
    pub palm_penetrates: bool,
    /// What presses on the table/bin with `table_force`: the role and index of the other collider
    /// of that pair (for diagnosing support-contact terminations).
    pub table_partner: Option<(Role, usize)>,
}

impl ContactReport {
    pub fn merge(&mut self, o: &ContactReport) {
        self.arm_force = self.arm_force.max(o.arm_force);
        if o.table_force > self.table_force {
            self.table_force = o.table_force;
            self.table_partner = o.table_partner;
        }
        self.arm_penetrates |= o.arm_penetrates;
        self.palm_penetrates |= o.palm_penetrates;
    }
}

fn penetrates(pair: &ContactPair) -> bool {
    pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist < -PENETRATION_TOLERANCE))
}

fn is_kinematic(world: &PhysicsWorld, c: &Collider) -> bool {
    c.parent().and_then(|b| world.bodies.get(b)).is_some_and(|b| b.is_kinematic())
}

/// For each finger link (index into `hand::JOINTS`), the signed distance to the nearest thing it
/// may touch (objects and scenery) within rapier's prediction distance: negative = penetration,
/// `f32::INFINITY` = nothing near; and the contact force on each link, newtons. Read after a
/// physics step; the kinematic hand's servos use both.
pub fn finger_contacts(
    world: &PhysicsWorld,
    dt: f32,
    gaps: &mut [f32; NUM_FINGER_JOINTS],
    forces: &mut [f32; NUM_FINGER_JOINTS],
) {
    gaps.fill(f32::INFINITY);
    forces.fill(0.0);
    for pair in world.narrow_phase.contact_pairs() {
        let (Some(c1), Some(c2)) = (world.colliders.get(pair.collider1), world.colliders.get(pair.collider2)) else {
            continue;
        };
        let (Some((r1, i1)), Some((r2, i2))) = (role_of(c1.user_data), role_of(c2.user_data)) else {
            continue;
        };
        let link = match (r1, r2) {
            (Role::Finger, _) => i1,
            (_, Role::Finger) => i2,
            _ => continue,
        };
        let (Some(gap), Some(force)) = (gaps.get_mut(link), forces.get_mut(link)) else {
            continue;
        };
        *force += pair.total_impulse_magnitude() / dt;
        for m in pair.manifolds() {
            for p in &m.points {
                *gap = gap.min(p.dist);
            }
        }
    }
}

/// Scan every contact pair of the world; `dt` converts impulses to forces.
pub fn scan(world: &PhysicsWorld, dt: f32) -> ContactReport {
    let mut r = ContactReport::default();
    for pair in world.narrow_phase.contact_pairs() {
        if !pair.has_any_active_contact() {
            continue;
        }
        let (Some(c1), Some(c2)) = (world.colliders.get(pair.collider1), world.colliders.get(pair.collider2)) else {
            continue;
        };
        let (Some((r1, i1)), Some((r2, i2))) = (role_of(c1.user_data), role_of(c2.user_data)) else {
            continue;
        };
        let scenery = |r: Role| matches!(r, Role::Table | Role::Bin);
        let has = |r: Role| r1 == r || r2 == r;
        let touches_scenery = scenery(r1) || scenery(r2);
        let kinematic_finger = has(Role::Finger) && (is_kinematic(world, c1) || is_kinematic(world, c2));
        if touches_scenery && (has(Role::ArmLink) || has(Role::Palm) || kinematic_finger) {
            if penetrates(pair) {
                if has(Role::ArmLink) {
                    r.arm_penetrates = true;
                } else {
                    r.palm_penetrates = true;
                }
            }
            continue;
        }
        let force = pair.total_impulse_magnitude() / dt;
        if has(Role::ArmLink) {
            r.arm_force = r.arm_force.max(force);
        }
        if touches_scenery && force > r.table_force {
            r.table_force = force;
            r.table_partner = Some(if scenery(r1) { (r2, i2) } else { (r1, i1) });
        }
    }
    r
}
