//! The scripted grasp's bin replan (yaw, grasp point along the finger row, thumb) against the walls
//! and the clutter, and its approach height, on hand-built situations.
use std::sync::Arc;

use nalgebra::Vector3;

use super::*;
use crate::sim::config::SceneKind;
use crate::sim::hand_clearance::down_rotation;
use crate::sim::test_objects::box_corners;

/// A bin env's privileged state with its target replaced by an axis-aligned box of half extents
/// `half` centred at (`x`, `y`) on the bin floor.
fn bin_state_with_box(x: f32, y: f32, half: [f32; 3]) -> PrivilegedState {
    bin_state_after(0, x, y, half)
}

/// As `bin_state_with_box`, after `steps` scripted control steps (from `BIN_REPLAN_STEP` on, the
/// hand is open as the replan sees it).
fn bin_state_after(steps: usize, x: f32, y: f32, half: [f32; 3]) -> PrivilegedState {
    let cfg = SimConfig { scene: SceneKind::Bin, objects_per_env: 1, ..SimConfig::default() };
    let mut shard = match Shard::new(&cfg, Arc::new(crate::objects::load_builtin()), 1, 3) {
        Ok(s) => s,
        Err(e) => panic!("bin shard: {e}"),
    };
    let mut ctrl = ScriptedGrasp::default();
    let mut action = [0.0f32; ACTION_DIM];
    let mut out = StepOutput::default();
    for _ in 0..steps {
        ctrl.act(&shard.privileged(0), &cfg, &mut action);
        shard.step(&action, &mut out);
    }
    let mut s = shard.privileged(0);
    s.target_center = Vector3::new(x, y, s.support_height + half[2]);
    s.target_corners = box_corners(s.target_center, half, 0.0);
    s
}

#[test]
fn wall_clearance_measures_the_distance_to_the_nearest_inner_wall() {
    let [cx, cy] = world::BIN_CENTER;
    let [hx, hy] = world::BIN_INNER_HALF;
    let at_origin = [(Vector3::zeros(), 0.0)];
    // Hand point at the origin of the hand frame: the footprint point lands on the grasp itself.
    let centre = Vector3::new(cx, cy, 0.1);
    assert!((wall_clearance(&at_origin, &centre, &Vector3::zeros(), &down_rotation(0.3)) - hx.min(hy)).abs() < 1e-6);
    let beyond = Vector3::new(cx + hx + 0.01, cy, 0.1);
    assert!((wall_clearance(&at_origin, &beyond, &Vector3::zeros(), &down_rotation(0.0)) + 0.01).abs() < 1e-6);
    // A radius eats into the clearance.
    let fat = [(Vector3::zeros(), 0.02)];
    assert!((wall_clearance(&fat, &centre, &Vector3::zeros(), &down_rotation(0.0)) - (hx.min(hy) - 0.02)).abs() < 1e-6);
}

#[test]
fn near_a_wall_the_replanned_yaw_keeps_the_open_hand_inside_the_bin() {
    let [cx, cy] = world::BIN_CENTER;
    let [_, hy] = world::BIN_INNER_HALF;
    // A 6 cm cube whose centre is 4.5 cm from the +y wall (as the cans and fruit of the census were).
    let s = bin_state_with_box(cx + 0.03, cy + hy - 0.045, [0.03, 0.03, 0.03]);
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    let footprint = open_hand_footprint(&s);
    let before = wall_clearance(&footprint, &g.grasp, &g.hand_point, &g.hand_rotation());
    g.replan_for_clearance(&s);
    let after = wall_clearance(&footprint, &g.grasp, &g.hand_point, &g.hand_rotation());
    // The plan-time yaw (thumb towards the bin's middle) puts the finger jaw over the wall ...
    assert!(before < 0.0, "the situation no longer tests anything: plan-time clearance {before}");
    // ... the replanned one keeps every fingertip and the palm at least a centimetre inside.
    assert!(after > 0.01, "the open hand still reaches over a wall: clearance {after} (before {before})");
    // Still a narrow grasp of the cube: the chosen axis is within the slack of its 6 cm width.
    let width = span_along(&s.target_corners, g.yaw);
    assert!(width <= 0.06 + BIN_WIDTH_SLACK + 1e-4, "grasp width {width}");
}

#[test]
fn in_the_middle_of_the_bin_the_narrowest_grasp_wins() {
    let [cx, cy] = world::BIN_CENTER;
    // A 3 × 8 cm box: the narrow axis is world x, far from every wall.
    let s = bin_state_with_box(cx, cy, [0.015, 0.04, 0.03]);
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    g.replan_for_clearance(&s);
    let width = span_along(&s.target_corners, g.yaw);
    assert!((width - 0.03).abs() < 2e-3, "grasp width {width}, yaw {}", g.yaw);
}

#[test]
fn the_thumb_follows_a_shift_along_the_finger_row() {
    // No shift: the thumb stays fully opposed and the footprint unchanged.
    let (servo, delta) = thumb_opposition_for(0.0);
    assert!((servo - 1.0).abs() < 1e-6 && delta.abs() < 1e-6, "servo {servo}, delta {delta}");
    // The fully opposed metacarpal's end, swung for a 1.8 cm shift, lands 1.8 cm along the row.
    let anchor = hand::JOINTS[0].anchor;
    let reach = hand::JOINTS[0].link_length;
    let end = [(Vector3::new(anchor.x, anchor.y + reach, 0.2), hand::FINGER_RADIUS)];
    let (servo, delta) = thumb_opposition_for(0.018);
    assert!(servo > 0.0 && servo < 1.0, "servo {servo}");
    let swung = with_thumb_swung(&end, delta);
    assert!((swung[0].0.x - (anchor.x + 0.018)).abs() < 1e-5, "thumb x {}", swung[0].0.x);
    assert!((swung[0].0.z - 0.2).abs() < 1e-6 && (swung[0].1 - hand::FINGER_RADIUS).abs() < 1e-6);
    // Other footprint points do not move.
    let two = [end[0], (Vector3::new(0.03, -0.01, 0.2), 0.0)];
    let swung = with_thumb_swung(&two, delta);
    assert_eq!(swung[1], two[1]);
}

#[test]
fn beside_a_tall_neighbour_the_replan_keeps_the_open_hand_off_it() {
    use crate::sim::hand_clearance::{Outline, clutter_clearance};
    let [cx, cy] = world::BIN_CENTER;
    // A 3 cm cube in the middle of the bin and a 12 cm high box 9 cm from it along +x, where the
    // plan-time yaw opens the thumb.
    let mut s = bin_state_after(BIN_REPLAN_STEP as usize, cx, cy, [0.015, 0.015, 0.015]);
    let neighbour = box_corners(Vector3::new(cx + 0.09, cy, s.support_height + 0.06), [0.03, 0.03, 0.06], 0.0);
    s.other_corners = vec![neighbour];
    let others = [Outline::of_box(&neighbour)];
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    let footprint = open_hand_footprint(&s);
    let before = clutter_clearance(&footprint, &g.grasp, &g.hand_point, &g.hand_rotation(), &others);
    assert!(before < 0.0, "the situation no longer tests anything: plan-time clearance {before}");
    g.replan_for_clearance(&s);
    let (_, swing) = thumb_opposition_for(g.hand_point.x - hand::GRASP_POINT.x);
    let after =
        clutter_clearance(&with_thumb_swung(&footprint, swing), &g.grasp, &g.hand_point, &g.hand_rotation(), &others);
    assert!(after > 0.0, "the open hand still comes down on the neighbour: {after} (before {before})");
}

#[test]
fn the_open_hand_reach_is_the_lowest_open_fingertip() {
    // Measured on the open hand after the approach's first steps: no fingertip hangs lower (hand z)
    // than the constant the bin approach height is built from, and the lowest is within a few mm.
    let s = bin_state_after(BIN_REPLAN_STEP as usize, world::BIN_CENTER[0], world::BIN_CENTER[1], [0.02; 3]);
    let lowest = open_hand_footprint(&s).iter().map(|(p, r)| p.z + r).fold(f32::NEG_INFINITY, f32::max);
    assert!(
        lowest <= OPEN_HAND_REACH + 1e-3 && lowest > OPEN_HAND_REACH - 0.005,
        "lowest {lowest}, reach {OPEN_HAND_REACH}"
    );
}

#[test]
fn a_target_left_behind_by_the_rising_hand_is_grasped_again() {
    let [cx, cy] = world::BIN_CENTER;
    // One step in, so that `act` takes the state as the episode's continuation.
    let s = bin_state_after(1, cx, cy, [0.03, 0.03, 0.03]);
    let cfg = SimConfig { scene: SceneKind::Bin, ..SimConfig::default() };
    let mut action = [0.0f32; ACTION_DIM];
    let hand_now = |g: &ScriptedGrasp| (s.flange * nalgebra::Point3::from(g.hand_point)).coords;
    // Lifting, the hand already LIFT_CHECK_RISE above the grasp point: a target whose top stayed
    // where it was planned was not held, so the script lets go and will approach afresh.
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    g.phase = Phase::Lift;
    g.grasp = hand_now(&g) - Vector3::new(0.0, 0.0, LIFT_CHECK_RISE + 0.01);
    g.act(&s, &cfg, &mut action);
    assert_eq!((g.phase_name(), g.retries()), ("release", 1));
    assert!(action[6 + 1..].iter().all(|&a| a == -1.0), "the fingers open on release: {:?}", &action[6..]);
    // The same rise with the target's top risen along: it is held, the lift goes on.
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    g.phase = Phase::Lift;
    g.grasp = hand_now(&g) - Vector3::new(0.0, 0.0, LIFT_CHECK_RISE + 0.01);
    g.top -= LIFT_FOLLOW + 0.01;
    g.act(&s, &cfg, &mut action);
    assert_eq!((g.phase_name(), g.retries()), ("lift", 0));
    // Out of retries, a failed lift is left to run out its time.
    let mut g = ScriptedGrasp::default();
    g.plan(&s);
    g.phase = Phase::Lift;
    g.retries = MAX_RETRIES;
    g.grasp = hand_now(&g) - Vector3::new(0.0, 0.0, LIFT_CHECK_RISE + 0.01);
    g.act(&s, &cfg, &mut action);
    assert_eq!(g.phase_name(), "lift");
}
