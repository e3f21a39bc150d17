//! Speed of the epsilon metric: hull of the contact wrenches of typical grasps.
//!
//! Besides the small symmetric grasps, `epsilon_{6,10,13}_contacts_sphere` and
//! `epsilon_10_contacts_box` use what verifying a predicted DLR-hand grasp sees: 6-13 contacts
//! (mu 0.5, 8 edges: 48-104 wrenches) spread over one side of the object and its opposite.

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_planner::object::MassProperties;
use shapegrasp_planner::quality::{Contact, Friction, QualityEvaluator};

fn contacts(dirs: &[Vec3]) -> Vec<Contact> {
    dirs.iter().map(|d| Contact { point: 0.05 * d.normalize(), normal: d.normalize() }).collect()
}

/// `n` deterministic pseudo-random directions (splitmix-like hash), alternating sides of x like
/// a thumb and fingers closing from opposite sides.
fn dirs(n: usize, seed: u64) -> Vec<Vec3> {
    let mut s = seed;
    let mut unit = || {
        s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    };
    (0..n)
        .map(|k| {
            let side = if k % 3 == 0 { -1.0 } else { 1.0 };
            Vec3::new(side * (0.5 + 0.5 * unit().abs()), unit(), unit()).normalize()
        })
        .collect()
}

/// `n` contacts on the faces of a 8 x 5 x 12 cm box (face normals, points spread on the faces).
fn box_contacts(n: usize) -> Vec<Contact> {
    let half = Vec3::new(0.04, 0.025, 0.06);
    let d = dirs(n, 99);
    d.iter()
        .map(|v| {
            let axis = if v.x.abs() > 0.7 {
                0
            } else if v.y.abs() > v.z.abs() {
                1
            } else {
                2
            };
            let mut normal = Vec3::ZERO;
            normal[axis] = v[axis].signum();
            let mut p = *v * half;
            p[axis] = normal[axis] * half[axis];
            Contact { point: p, normal }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let obj = MassProperties::of_mesh(&primitives::icosphere(0.05, 3), "sphere").unwrap();
    let mut eval = QualityEvaluator::new(Friction::default());
    let four = contacts(&[
        Vec3::new(1.0, 1.0, 1.0),
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::new(-1.0, -1.0, 1.0),
    ]);
    // A five-finger-like grasp: thumb opposite four fingers spread over the far side.
    let five = contacts(&[
        Vec3::new(-1.0, 0.1, 0.0),
        Vec3::new(1.0, 0.5, 0.4),
        Vec3::new(1.0, 0.2, 0.1),
        Vec3::new(1.0, -0.2, -0.1),
        Vec3::new(0.8, -0.5, -0.3),
    ]);
    c.bench_function("epsilon_4_contacts_32_wrenches", |b| b.iter(|| eval.evaluate(&four, &obj).unwrap()));
    c.bench_function("epsilon_5_contacts_40_wrenches", |b| b.iter(|| eval.evaluate(&five, &obj).unwrap()));
    for n in [6, 10, 13] {
        let cs = contacts(&dirs(n, n as u64));
        c.bench_function(&format!("epsilon_{n}_contacts_sphere"), |b| {
            b.iter(|| eval.evaluate(&cs, &obj).unwrap())
        });
    }
    let cube = MassProperties::of_mesh(&primitives::cuboid(Vec3::new(0.08, 0.05, 0.12)), "box").unwrap();
    let cs = box_contacts(10);
    c.bench_function("epsilon_10_contacts_box", |b| b.iter(|| eval.evaluate(&cs, &cube).unwrap()));
}

criterion_group!(benches, bench);
criterion_main!(benches);
