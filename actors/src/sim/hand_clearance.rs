//! Where the open hand will be once its grasp point sits on the target, and how far that is from
//! what it must not land on: the bin's walls and the other objects. The scripted grasp chooses its
//! yaw and its grasp point along the finger row by these clearances in the bin.

use nalgebra::{Matrix3, Rotation3, Vector3};

use super::hand;
use super::privileged::PrivilegedState;
use super::world;

/// A point of the open hand in the hand frame and the radius around it.
pub type FootprintPoint = (Vector3<f32>, f32);

/// Hand orientation with tool axis down and the grasp axis (hand y) along yaw `psi`.
pub fn down_rotation(psi: f32) -> Rotation3<f32> {
    let (s, c) = psi.sin_cos();
    let m = Matrix3::new(-s, c, 0.0, c, s, 0.0, 0.0, 0.0, -1.0);
    Rotation3::from_matrix_unchecked(m)
}

/// Hand orientation `down_rotation(psi)` tilted by `tilt` about the hand's y axis (the grasp axis):
/// a positive tilt swings the palm towards hand −x (the little finger's side) about a point below
/// it, the fingertips less so the other way.
pub fn tilted_down_rotation(psi: f32, tilt: f32) -> Rotation3<f32> {
    down_rotation(psi) * Rotation3::from_axis_angle(&Vector3::y_axis(), tilt)
}

/// Thumb opposition servo value that puts the opposed thumb `shift` further along the finger row
/// (hand +x) than the fully opposed thumb, and the opposition angle's change that brings.
pub fn thumb_opposition_for(shift: f32) -> (f32, f32) {
    let opposition = &hand::JOINTS[0];
    let reach = opposition.link_length;
    let angle = (shift / reach).clamp(-1.0, 1.0).acos();
    let servo = (angle - opposition.open) / (opposition.closed - opposition.open);
    (servo.clamp(0.0, 1.0), angle - opposition.closed)
}

/// `footprint` (see `open_hand_footprint`) with the thumb's tip swung by `delta` about the
/// opposition joint's axis (hand z through its anchor).
pub fn with_thumb_swung(footprint: &[FootprintPoint], delta: f32) -> Vec<FootprintPoint> {
    let anchor = hand::JOINTS[0].anchor;
    let (s, c) = delta.sin_cos();
    let mut out = footprint.to_vec();
    if let Some((tip, _)) = out.first_mut() {
        let (dx, dy) = (tip.x - anchor.x, tip.y - anchor.y);
        tip.x = anchor.x + c * dx - s * dy;
        tip.y = anchor.y + s * dx + c * dy;
    }
    out
}

/// Points of the open hand in the hand frame with their radii: the fingertips where they are now
/// and the palm's bottom corners.
pub fn open_hand_footprint(s: &PrivilegedState) -> Vec<FootprintPoint> {
    let to_hand = s.flange.inverse();
    let mut footprint: Vec<FootprintPoint> =
        s.fingertips.iter().map(|t| ((to_hand * nalgebra::Point3::from(*t)).coords, hand::FINGER_RADIUS)).collect();
    let palm_bottom = hand::PALM_CENTER.z + hand::PALM_HALF.z;
    for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
        footprint.push((Vector3::new(sx * hand::PALM_HALF.x, sy * hand::PALM_HALF.y, palm_bottom), 0.0));
    }
    footprint
}

/// Smallest horizontal distance from the `footprint` to the bin's inner walls (negative: over or
/// beyond a wall) with the hand turned by `rot` and its `hand_point` on `grasp`.
pub fn wall_clearance(
    footprint: &[FootprintPoint],
    grasp: &Vector3<f32>,
    hand_point: &Vector3<f32>,
    rot: &Rotation3<f32>,
) -> f32 {
    let origin = grasp - rot * hand_point;
    footprint
        .iter()
        .map(|(p, r)| {
            let w = origin + rot * p;
            world::bin_wall_gap(w.x, w.y) - r
        })
        .fold(f32::INFINITY, f32::min)
}

/// Another object seen from above: its bounding box's outline (convex, counter-clockwise) and the
/// height of its top.
#[derive(Clone, Debug)]
pub struct Outline {
    pub points: Vec<[f32; 2]>,
    pub top: f32,
}

impl Outline {
    /// The outline of the box with these `corners` (monotone-chain convex hull of their x, y).
    pub fn of_box(corners: &[Vector3<f32>; 8]) -> Self {
        let mut pts: Vec<[f32; 2]> = corners.iter().map(|c| [c.x, c.y]).collect();
        pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let cross =
            |o: [f32; 2], a: [f32; 2], b: [f32; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
        let mut hull: Vec<[f32; 2]> = Vec::with_capacity(9);
        for &p in &pts {
            while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        let lower = hull.len() + 1;
        for &p in pts.iter().rev().skip(1) {
            while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
        let top = corners.iter().map(|c| c.z).fold(f32::NEG_INFINITY, f32::max);
        Self { points: hull, top }
    }

    /// Signed horizontal distance from (`x`, `y`) to the outline: negative inside.
    pub fn gap(&self, x: f32, y: f32) -> f32 {
        let n = self.points.len();
        if n == 0 {
            return f32::INFINITY;
        }
        let (mut nearest, mut inside) = (f32::INFINITY, true);
        for i in 0..n {
            let a = self.points[i];
            let b = self.points[(i + 1) % n];
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let (px, py) = (x - a[0], y - a[1]);
            let len2 = (ex * ex + ey * ey).max(1e-12);
            let t = ((px * ex + py * ey) / len2).clamp(0.0, 1.0);
            let (dx, dy) = (px - t * ex, py - t * ey);
            nearest = nearest.min((dx * dx + dy * dy).sqrt());
            inside &= ex * py - ey * px >= 0.0;
        }
        if inside { -nearest } else { nearest }
    }
}

/// Smallest horizontal distance from the `footprint` to the outlines of the `others` whose top
/// reaches above that footprint point (a point above an object's top passes over it), with the hand
/// turned by `rot` and its `hand_point` on `grasp`; negative: the hand would come down on an object.
pub fn clutter_clearance(
    footprint: &[FootprintPoint],
    grasp: &Vector3<f32>,
    hand_point: &Vector3<f32>,
    rot: &Rotation3<f32>,
    others: &[Outline],
) -> f32 {
    let origin = grasp - rot * hand_point;
    let mut clearance = f32::INFINITY;
    for (p, r) in footprint {
        let w = origin + rot * p;
        for o in others.iter().filter(|o| o.top > w.z - r) {
            clearance = clearance.min(o.gap(w.x, w.y) - r);
        }
    }
    clearance
}

#[cfg(test)]
#[path = "hand_clearance_tests.rs"]
mod tests;
