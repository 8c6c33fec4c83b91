//! Outlines of boxes seen from above and the open hand's clearance to them.
use nalgebra::Vector3;

use super::*;
use crate::sim::test_objects::box_corners;

#[test]
fn a_box_outline_is_its_footprint() {
    let o = Outline::of_box(&box_corners(Vector3::new(0.5, 0.0, 0.05), [0.03, 0.02, 0.05], 0.0));
    assert_eq!(o.points.len(), 4, "{:?}", o.points);
    assert!((o.top - 0.1).abs() < 1e-6);
    assert!((o.gap(0.5, 0.0) + 0.02).abs() < 1e-6, "centre: {}", o.gap(0.5, 0.0));
    assert!((o.gap(0.54, 0.0) - 0.01).abs() < 1e-6, "1 cm beyond the +x face: {}", o.gap(0.54, 0.0));
    // Beyond a corner the distance is to the corner.
    assert!((o.gap(0.53 + 0.03, 0.02 + 0.04) - 0.05).abs() < 1e-5);
}

#[test]
fn a_turned_box_outline_follows_the_turn() {
    // A 4 × 4 cm square turned by 45°: its corner lies on the x axis at 2√2 cm.
    let o = Outline::of_box(&box_corners(Vector3::zeros(), [0.02, 0.02, 0.02], std::f32::consts::FRAC_PI_4));
    let corner = 0.02 * std::f32::consts::SQRT_2;
    assert!(o.gap(corner - 0.002, 0.0) < 0.0, "just inside the corner");
    assert!((o.gap(corner + 0.01, 0.0) - 0.01).abs() < 1e-5, "1 cm beyond the corner");
    // An axis-aligned square would contain (0.019, 0.019); the turned one does not.
    assert!(o.gap(0.019, 0.019) > 0.0);
}

#[test]
fn clutter_clearance_counts_only_objects_that_reach_above_the_hand() {
    // One footprint point 3 cm below the hand point; the hand at yaw 0 with its point on `grasp`.
    let footprint = [(Vector3::new(0.0, 0.0, 0.03), 0.0)];
    let grasp = Vector3::new(0.5, 0.0, 0.1);
    let hand_point = Vector3::zeros();
    // The point lands at z = 0.07 (the hand's z axis points down), 1 cm inside the neighbour's
    // outline.
    let tall = Outline::of_box(&box_corners(Vector3::new(0.52, 0.0, 0.05), [0.03, 0.03, 0.05], 0.0));
    let c = clutter_clearance(&footprint, &grasp, &hand_point, &down_rotation(0.0), std::slice::from_ref(&tall));
    assert!((c + 0.01).abs() < 1e-5, "tall neighbour: {c}");
    // The same neighbour 4 cm high lies below the point: the hand passes over it.
    let low = Outline::of_box(&box_corners(Vector3::new(0.52, 0.0, 0.02), [0.03, 0.03, 0.02], 0.0));
    let c = clutter_clearance(&footprint, &grasp, &hand_point, &down_rotation(0.0), &[low]);
    assert!(c.is_infinite(), "low neighbour: {c}");
}
