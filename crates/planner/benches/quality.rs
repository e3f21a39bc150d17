//! Speed of the epsilon metric: hull of the contact wrenches of typical grasps.

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_planner::object::MassProperties;
use shapegrasp_planner::quality::{Contact, Friction, QualityEvaluator};

fn contacts(dirs: &[Vec3]) -> Vec<Contact> {
    dirs.iter().map(|d| Contact { point: 0.05 * d.normalize(), normal: d.normalize() }).collect()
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
}

criterion_group!(benches, bench);
criterion_main!(benches);
