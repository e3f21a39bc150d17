//! Property tests (proptest) of the signed-distance grid on random boxes and on degenerate
//! meshes (NaN, huge, duplicated vertices). The bounds are proofs: they must bracket the exact
//! distance everywhere; no mesh may make the build panic. Fixed seed, small case counts.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use shapegrasp_geometry::math::{Mat4, Quat, Vec3};
use shapegrasp_geometry::{Mesh, primitives};
use shapegrasp_hand::{DistanceGrid, Object};

fn config(cases: u32) -> Config {
    // SHAPEGRASP_FUZZ_SCALE=K multiplies every case count (the long run outside CI in
    // docs/RESULTS.md); CI runs the counts as written.
    let scale =
        std::env::var("SHAPEGRASP_FUZZ_SCALE").ok().and_then(|v| v.parse::<u32>().ok()).unwrap_or(1).max(1);
    Config {
        cases: cases.saturating_mul(scale),
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(19),
        ..Config::default()
    }
}

/// The exact signed distance of an axis-aligned box of half extents `h` about the origin.
fn box_sdf(p: Vec3, h: Vec3) -> f32 {
    let q = p.abs() - h;
    q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
}

proptest! {
    #![proptest_config(config(24))]

    /// Boxes of 1 to 30 cm at random poses: every point's bounds bracket the exact distance.
    #[test]
    fn grid_bounds_bracket_the_box_distance(
        size in prop::array::uniform3(0.01f32..0.3),
        axis in prop::array::uniform3(-1.0f32..1.0),
        angle in 0.0f32..3.2,
        shift in prop::array::uniform3(-0.5f32..0.5),
        points in prop::collection::vec(prop::array::uniform3(-1.0f32..1.0), 50..150),
    ) {
        let h = 0.5 * Vec3::from_array(size);
        let axis = Vec3::from_array(axis).try_normalize().unwrap_or(Vec3::Z);
        let pose = Mat4::from_rotation_translation(Quat::from_axis_angle(axis, angle), Vec3::from_array(shift));
        let mesh = primitives::cuboid(2.0 * h).transformed(&pose);
        let o = Object::new(&mesh).unwrap();
        let g = o.grid().expect("a closed box gets a grid");
        let inv = pose.inverse();
        for p in &points {
            let p = pose.transform_point3(Vec3::from_array(*p) * 2.0 * h.max_element());
            let exact = box_sdf(inv.transform_point3(p), h);
            let (lo, hi) = g.point_bounds(p);
            // f32 round-off of the pose and of the grid's own exact queries.
            prop_assert!(lo <= exact + 1e-5 && exact <= hi + 1e-5, "{}: {} <= {} <= {}", p, lo, exact, hi);
        }
    }

    /// Degenerate meshes: NaN, infinite or huge corners, repeated vertices, soups. The build
    /// answers a grid or none, never panics; a grid's bounds are ordered.
    #[test]
    fn grid_build_never_panics_on_degenerate_meshes(
        verts in prop::collection::vec(prop::array::uniform3(prop_oneof![
            4 => -0.1f32..0.1, 1 => Just(f32::NAN), 1 => Just(1e30f32), 1 => Just(0.0f32)
        ]), 3..10),
        faces in prop::collection::vec(prop::array::uniform3(0u32..10), 1..10),
    ) {
        let n = verts.len() as u32;
        let mesh = Mesh {
            vertices: verts.iter().map(|v| Vec3::from_array(*v)).collect(),
            faces: faces.iter().map(|f| f.map(|i| i % n)).collect(),
        };
        if let Some(g) = DistanceGrid::build(&mesh, |_, _| None) {
            let (lo, hi) = g.point_bounds(Vec3::ZERO);
            prop_assert!(lo <= hi);
        }
        // The object's own constructor checks the mesh first.
        if let Ok(o) = Object::new(&mesh) {
            prop_assert!(mesh.vertices.iter().all(|v| v.is_finite()));
            let _ = o.grid();
        }
    }
}
