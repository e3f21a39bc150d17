//! Collision proxies against analytic objects: gaps, penetration depth, the table plane.

use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::collision::{shape_object_proximity, shape_table_gap};
use shapegrasp_hand::{Object, Scene, Shape};

const R: f32 = 0.05;

fn sphere_object() -> Object {
    Object::new(&primitives::icosphere(R, 5)).unwrap()
}

// The icosphere's faces lie inside the true sphere by at most its sagitta (~0.01 mm here).
const MESH_TOL: f32 = 5e-5;

#[test]
fn sphere_proxy_gap_and_penetration() {
    let obj = sphere_object();
    let scene = Scene::new(&obj);
    let s = Shape::Sphere { center: Vec3::ZERO, radius: 0.01 };
    for d in [0.08f32, 0.062, 0.0605, 0.055, 0.045, 0.02] {
        let pose = Pose::from_translation(Vec3::new(0.6, 0.8, 0.0) * d);
        let p = shape_object_proximity(&s, &pose, &scene, 1.0).unwrap();
        let expect = d - R - 0.01;
        assert!((p.gap - expect).abs() < MESH_TOL, "d {d}: {} vs {expect}", p.gap);
        assert!((p.on_object.length() - R).abs() < MESH_TOL);
        assert!(p.normal.dot(Vec3::new(0.6, 0.8, 0.0)) > 0.999, "{:?}", p.normal);
    }
    // Far away: rejected by max_dist.
    assert!(shape_object_proximity(&s, &Pose::from_translation(Vec3::X), &scene, 0.1).is_none());
    // The object pose moves the object.
    let moved = scene.with_object_pose(Pose::from_translation(Vec3::new(0.0, 0.0, 1.0)));
    let p =
        shape_object_proximity(&s, &Pose::from_translation(Vec3::new(0.0, 0.0, 1.08)), &moved, 1.0).unwrap();
    assert!((p.gap - 0.02).abs() < MESH_TOL);
}

/// parry3d 0.31's capsule-vs-trimesh distance reads 0 for a true 2 mm gap at metre scale with
/// centimetre shapes (shared/notes/rust-stack.md). Capsules are queried as segment distance
/// minus radius; this checks the 2 mm case and a range of gaps.
#[test]
fn parry_capsule_trimesh_metre_scale_bug() {
    let obj = sphere_object();
    let scene = Scene::new(&obj);
    let cap = Shape::Capsule { a: Vec3::new(-0.02, 0.0, 0.0), b: Vec3::new(0.02, 0.0, 0.0), radius: 0.01 };
    for gap in [0.002f32, 0.0005, 0.01, 0.03] {
        let pose = Pose::from_translation(Vec3::new(0.0, 0.0, R + 0.01 + gap));
        let p = shape_object_proximity(&cap, &pose, &scene, 1.0).unwrap();
        assert!((p.gap - gap).abs() < MESH_TOL, "gap {gap}: {}", p.gap);
        assert!((p.on_link - Vec3::new(0.0, 0.0, R + gap)).length() < 1e-3);
    }
    // Tilted and rotated: the segment end nearest the sphere decides.
    let pose = Pose::from_parts(Vec3::new(0.0, 0.0, 0.09), Quat::from_rotation_y(0.5));
    let p = shape_object_proximity(&cap, &pose, &scene, 1.0).unwrap();
    let nearest = [Vec3::new(-0.02, 0.0, 0.0), Vec3::new(0.02, 0.0, 0.0)]
        .map(|e| pose.transform_point(e).length())
        .into_iter()
        .fold(f32::INFINITY, f32::min);
    assert!((p.gap - (nearest - R - 0.01)).abs() < MESH_TOL, "{} vs {}", p.gap, nearest - R - 0.01);
    // Penetrating: the segment's middle 5 mm deep in the sphere -> depth 5 mm + radius.
    let pose = Pose::from_translation(Vec3::new(0.0, 0.0, R - 0.005));
    let p = shape_object_proximity(&cap, &pose, &scene, 1.0).unwrap();
    let true_depth = R - (0.02f32 * 0.02 + (R - 0.005) * (R - 0.005)).sqrt() + 0.01;
    assert!(p.gap < 0.0 && (-p.gap - (0.005 + 0.01)).abs() < 1e-3, "{} vs ~{true_depth}", p.gap);
    // Wholly inside, far from the surface: still a penetration.
    let small =
        Shape::Capsule { a: Vec3::new(-0.005, 0.0, 0.0), b: Vec3::new(0.005, 0.0, 0.0), radius: 0.002 };
    let p = shape_object_proximity(&small, &Pose::IDENTITY, &scene, 0.0).unwrap();
    assert!(p.gap < -0.04, "{}", p.gap);
}

#[test]
fn box_proxy_gap_and_table() {
    let obj = sphere_object();
    let scene = Scene::new(&obj);
    let b = Shape::Box { pose: Pose::IDENTITY, half_extents: Vec3::new(0.02, 0.03, 0.01) };
    for gap in [0.002f32, 0.01] {
        let pose = Pose::from_translation(Vec3::new(0.0, 0.0, R + 0.01 + gap));
        let p = shape_object_proximity(&b, &pose, &scene, 1.0).unwrap();
        assert!((p.gap - gap).abs() < MESH_TOL, "gap {gap}: {}", p.gap);
    }
    let inside = shape_object_proximity(&b, &Pose::IDENTITY, &scene, 0.0).unwrap();
    assert!(inside.gap < -0.01, "{}", inside.gap);
    // Table z = -0.1: a box rotated 90 deg about x reaches down by its y half extent.
    let pose =
        Pose::from_parts(Vec3::new(0.0, 0.0, -0.05), Quat::from_rotation_x(std::f32::consts::FRAC_PI_2));
    assert!((shape_table_gap(&b, &pose, -0.1) - (0.05 - 0.03)).abs() < 1e-6);
    let cap = Shape::Capsule { a: Vec3::ZERO, b: Vec3::new(0.0, 0.0, -0.04), radius: 0.01 };
    assert!(
        (shape_table_gap(&cap, &Pose::from_translation(Vec3::new(0.0, 0.0, -0.02)), -0.1) - 0.03).abs()
            < 1e-6
    );
    let s = Shape::Sphere { center: Vec3::X, radius: 0.01 };
    assert!((shape_table_gap(&s, &Pose::IDENTITY, -0.1) - 0.09).abs() < 1e-6);
}

/// Regression: a fingertip capsule whose core crosses a box's side face near its bottom edge got
/// the *bottom* face's normal (the normal was taken at the surface point nearest the core's
/// midpoint, which lies deeper and nearer the bottom). The contact is on the side face.
#[test]
fn crossing_capsule_near_an_edge_gets_the_crossed_face_normal() {
    let mut mesh = primitives::cuboid(Vec3::new(0.06, 0.06, 0.12));
    mesh.transform(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::new(0.0, 0.0, 0.06)));
    // Core from outside the +x face (x = 0.03) at 4 mm height to inside at 2 mm height: its
    // midpoint (x = 0.025, z = 3 mm) is 3 mm from the bottom face and 5 mm from the side face.
    let capsule =
        Shape::Capsule { a: Vec3::new(0.035, 0.0, 0.004), b: Vec3::new(0.015, 0.0, 0.002), radius: 0.002 };
    for (name, obj) in [("grid", Object::new(&mesh).unwrap()), ("exact", Object::new_exact(&mesh).unwrap())] {
        let scene = Scene::new(&obj);
        let p = shape_object_proximity(&capsule, &Pose::IDENTITY, &scene, 0.01).unwrap();
        assert!(p.gap < 0.0, "{name}: crossing core penetrates: {p:?}");
        assert!(p.normal.dot(Vec3::X) > 0.99, "{name}: normal {:?} is not the side face's", p.normal);
        let (g, w) = shapegrasp_hand::collision::shape_object_gap(
            &capsule,
            &Pose::IDENTITY,
            &scene,
            0.01,
            0.01,
            false,
        );
        // A witness, when given, has the crossed face's normal.
        assert!(g < 0.0, "{name}: gap {g}");
        assert!(w.is_none_or(|w| w.normal.dot(Vec3::X) > 0.99), "{name}: {w:?}");
    }
}
