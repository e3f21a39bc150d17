//! Benchmarks of the hot paths the planner calls: forward kinematics, collision, closing.
//!
//! Run: `cargo bench -p shapegrasp-hand --bench hand -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

fn benches(c: &mut Criterion) {
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    // 20,480 triangles: about the size of a 16k YCB mesh.
    let sphere = primitives::icosphere(0.04, 5);
    let object = Object::new(&sphere).unwrap();
    let scene = Scene::new(&object).with_table(-0.04);
    let palm = hand.pose_facing(Vec3::ZERO, Vec3::new(0.3, 0.1, -1.0), 0.4, 0.06);
    let mut poses = vec![Pose::IDENTITY; hand.links.len()];
    let q = hand.pregrasp.clone();
    c.bench_function("dlr forward_into", |b| b.iter(|| hand.forward_into(black_box(&q), &palm, &mut poses)));
    hand.forward_into(&q, &palm, &mut poses);
    c.bench_function("dlr penetration (all links, 20k-tri sphere)", |b| {
        b.iter(|| hand.penetration(black_box(&poses), &scene))
    });
    let params = CloseParams::default();
    c.bench_function("dlr close_pregrasp (20k-tri sphere)", |b| {
        b.iter(|| hand.close_pregrasp(&scene, black_box(&palm), &params).unwrap())
    });
}

criterion_group!(hand_benches, benches);
criterion_main!(hand_benches);
