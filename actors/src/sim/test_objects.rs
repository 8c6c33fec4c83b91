//! A handful of representative objects built in code for tests, so physics tests do not depend on
//! the data file: a cracker-box-sized box, a soup can, a tennis ball, a mug, a banana-like capsule
//! and a marker (YCB dimensions and masses).

use std::f32::consts::FRAC_PI_2;

use crate::objects::{ObjectSet, ObjectSpec, Part, Shape, Split};

fn part(shape: Shape, position: [f32; 3], rotation_rpy: [f32; 3]) -> Part {
    Part { shape, position, rotation_rpy }
}

fn obj(name: &str, category: &str, mass: f32, parts: Vec<Part>) -> ObjectSpec {
    ObjectSpec { name: name.into(), category: category.into(), color: [200, 50, 50], mass, split: Split::Train, parts }
}

pub fn representative() -> ObjectSet {
    let objects = vec![
        obj(
            "cracker_box",
            "box",
            0.411,
            vec![part(Shape::Box { half_extents: [0.03, 0.079, 0.105] }, [0.0; 3], [0.0; 3])],
        ),
        obj(
            "soup_can",
            "can",
            0.349,
            vec![part(Shape::Cylinder { radius: 0.033, half_height: 0.051 }, [0.0; 3], [0.0; 3])],
        ),
        obj("tennis_ball", "fruit", 0.058, vec![part(Shape::Sphere { radius: 0.0327 }, [0.0; 3], [0.0; 3])]),
        obj(
            "mug",
            "mug",
            0.118,
            vec![
                part(Shape::Cylinder { radius: 0.04, half_height: 0.041 }, [0.0; 3], [0.0; 3]),
                part(Shape::Box { half_extents: [0.015, 0.006, 0.03] }, [0.052, 0.0, 0.0], [0.0; 3]),
            ],
        ),
        obj(
            "banana",
            "fruit",
            0.066,
            vec![part(Shape::Capsule { radius: 0.018, half_height: 0.07 }, [0.0; 3], [FRAC_PI_2, 0.0, 0.0])],
        ),
        obj(
            "marker",
            "tool",
            0.016,
            vec![part(Shape::Cylinder { radius: 0.009, half_height: 0.06 }, [0.0; 3], [FRAC_PI_2, 0.0, 0.0])],
        ),
        obj(
            "mustard_bottle",
            "bottle",
            0.603,
            vec![part(Shape::Box { half_extents: [0.029, 0.048, 0.095] }, [0.0; 3], [0.0; 3])],
        ),
    ];
    ObjectSet { objects }
}

/// Corners of a box with half extents `half` centred at `c`, turned by `yaw` about z, in the order
/// of the privileged state's `target_corners` (bit 0: +x, bit 1: +y, bit 2: +z).
pub fn box_corners(c: nalgebra::Vector3<f32>, half: [f32; 3], yaw: f32) -> [nalgebra::Vector3<f32>; 8] {
    let (s, co) = yaw.sin_cos();
    std::array::from_fn(|i| {
        let sign = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
        let (x, y, z) = (sign(1) * half[0], sign(2) * half[1], sign(4) * half[2]);
        c + nalgebra::Vector3::new(co * x - s * y, s * x + co * y, z)
    })
}
