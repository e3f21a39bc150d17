//! Rendering speed: 640x480 depth + normals of a ~16k-triangle object on a table.
//!
//! Objects: an icosphere with 20,480 triangles (radius 5 cm), and a YCB mesh from assets/ycb/
//! (16k triangles) when the mesh loader can read it. Camera: Kinect v1 intrinsics, 0.7 m from
//! the object, 45 degrees elevation. Target: <= 30 ms on 2 cores.

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Mesh, primitives};
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::resting_pose;

fn scene_and_camera(mesh: &Mesh) -> (Scene, Camera) {
    let mut scene = Scene::new().with_table(0.0);
    let id = scene.add_mesh(mesh, &resting_pose(mesh, 0.0).unwrap()).unwrap();
    let c = scene.object_aabb(id).center();
    let e = 45f32.to_radians();
    let eye = c + 0.7 * Vec3::new(e.cos() * 0.6, e.cos() * 0.8, e.sin());
    (scene, Camera::kinect_v1(look_at(eye, c, Vec3::Z).unwrap()))
}

fn bench(c: &mut Criterion) {
    let mut meshes = vec![("icosphere_20k", primitives::icosphere(0.05, 5))];
    let ycb = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ycb");
    if let Ok(entries) = std::fs::read_dir(&ycb) {
        let mut paths: Vec<_> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "ply"))
            .collect();
        paths.sort();
        match paths.first().map(|p| shapegrasp_geometry::io::load_mesh(p)) {
            Some(Ok(m)) => meshes.push(("ycb", m)),
            Some(Err(e)) => eprintln!("skipping the YCB bench: {e}"),
            None => eprintln!("skipping the YCB bench: no PLY in {}", ycb.display()),
        }
    }
    for (name, mesh) in &meshes {
        let (scene, cam) = scene_and_camera(mesh);
        eprintln!("{name}: {} triangles, {} object pixels", mesh.faces.len(), {
            let r = render(&scene, &cam, &RenderOptions::default());
            r.labels.iter().filter(|&&l| l >= 2).count()
        });
        c.bench_function(&format!("render_640x480_{name}_on_table"), |b| {
            b.iter(|| render(&scene, &cam, &RenderOptions::default()))
        });
    }
    // Worst case for the box reject: the object fills most of the image.
    let mesh = primitives::icosphere(0.05, 5);
    let mut scene = Scene::new().with_table(-0.05);
    scene.add_mesh(&mesh, &Mat4::IDENTITY).unwrap();
    let cam = Camera::kinect_v1(look_at(Vec3::new(0.0, -0.12, 0.12), Vec3::ZERO, Vec3::Z).unwrap());
    c.bench_function("render_640x480_icosphere_20k_close_up", |b| {
        b.iter(|| render(&scene, &cam, &RenderOptions::default()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
