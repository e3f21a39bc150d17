//! CPU time per 640x480 depth + normals rendering of a 20k-triangle icosphere on a table.
//!
//! On a machine shared with other jobs the wall time of a benchmark mostly measures the others;
//! the process CPU time (user + system, from /proc/self/stat, Linux only) says what a frame costs.
//! `cargo run --release -p shapegrasp-sensor --example render_cpu_time`

use std::time::Instant;

use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::resting_pose;

/// User + system CPU seconds of this process so far (clock ticks assumed 100 Hz).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let rest = stat.rsplit_once(')').map(|(_, r)| r).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn main() {
    let mesh = primitives::icosphere(0.05, 5);
    let mut scene = Scene::new().with_table(0.0);
    let id = scene.add_mesh(&mesh, &resting_pose(&mesh, 0.0).unwrap()).unwrap();
    let c = scene.object_aabb(id).center();
    let e = 45f32.to_radians();
    let cam = Camera::kinect_v1(
        look_at(c + 0.7 * Vec3::new(e.cos() * 0.6, e.cos() * 0.8, e.sin()), c, Vec3::Z).unwrap(),
    );
    let n = 40;
    let (t0, c0) = (Instant::now(), cpu_seconds());
    let mut r = render(&scene, &cam, &RenderOptions::default());
    for _ in 1..n {
        r = render(&scene, &cam, &RenderOptions::default());
    }
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    println!(
        "render: {:.1} ms wall, {:.1} ms CPU per frame ({} threads)",
        1e3 * wall / n as f64,
        1e3 * cpu / n as f64,
        rayon::current_num_threads()
    );
    let cfg = KinectConfig::default();
    let (t0, c0) = (Instant::now(), cpu_seconds());
    for s in 0..n {
        simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, s as u64).unwrap();
    }
    let (wall, cpu) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    println!("kinect: {:.1} ms wall, {:.1} ms CPU per frame", 1e3 * wall / n as f64, 1e3 * cpu / n as f64);
}
