//! Kinect v1 simulation speed on a 640x480 rendering of an object on a table.

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::resting_pose;

fn bench(c: &mut Criterion) {
    let mesh = primitives::icosphere(0.05, 5);
    let mut scene = Scene::new().with_table(0.0);
    let id = scene.add_mesh(&mesh, &resting_pose(&mesh, 0.0).unwrap()).unwrap();
    let centre = scene.object_aabb(id).center();
    let e = 45f32.to_radians();
    let eye = centre + 0.7 * Vec3::new(e.cos() * 0.6, e.cos() * 0.8, e.sin());
    let cam = Camera::kinect_v1(look_at(eye, centre, Vec3::Z).unwrap());
    let r = render(&scene, &cam, &RenderOptions::default());
    let cfg = KinectConfig::default();
    c.bench_function("kinect_640x480_icosphere_20k_on_table", |b| {
        b.iter(|| simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 1).unwrap())
    });
    c.bench_function("basic_640x480_icosphere_20k_on_table", |b| {
        b.iter(|| simulate(SensorMode::Basic, &r, &scene, &cam, &cfg, 1).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
