//! Depth -> cloud: round trip onto the mesh surface, table segmentation of a rendered mug.

mod common;

use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Bvh, primitives};
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::cloud::{SegmentConfig, backproject, save_points, segment_object};
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::{Camera, DepthImage};

#[test]
fn cloud_round_trip_lies_on_the_mesh() {
    let mesh = primitives::icosphere(0.08, 4);
    let pose = Mat4::from_rotation_z(0.4) * Mat4::from_translation(Vec3::new(0.1, 0.05, 0.3));
    let world_mesh = mesh.transformed(&pose);
    let mut scene = Scene::new();
    scene.add_mesh(&mesh, &pose).unwrap();
    let target = pose.transform_point3(Vec3::ZERO);
    let cam = Camera::kinect_v1(look_at(target + Vec3::new(0.4, -0.5, 0.6), target, Vec3::Z).unwrap());
    let r = render(&scene, &cam, &RenderOptions::default());
    let dir = tempfile::tempdir().unwrap();
    let bvh = Bvh::new(&world_mesh).unwrap();
    // Through .npy (exact float32) and through a millimetre PNG (depth rounded to 0.5 mm).
    for (name, tol) in [("d.npy", 1e-4f32), ("d.png", 8e-4)] {
        let path = dir.path().join(name);
        r.depth.save(&path, cam.depth_scale).unwrap();
        let depth = DepthImage::load(&path, cam.depth_scale).unwrap();
        let mut cloud = backproject(&depth, &cam, name).unwrap();
        assert_eq!(cloud.len(), r.depth.valid_count());
        cloud.transform(&cam.world_from_camera);
        let worst = cloud.points.iter().map(|&p| bvh.distance(p)).fold(0f32, f32::max);
        assert!(worst < tol, "{name}: worst distance to the surface {worst}");
    }
    // Points come out in a file of the right size; an all-zero image is an error.
    let out = dir.path().join("c.npy");
    save_points(&out, &[Vec3::X, Vec3::Y]).unwrap();
    assert_eq!(std::fs::read(&out).unwrap().len(), 128 + 24);
    assert!(save_points(&dir.path().join("e.ply"), &[]).is_err());
    let empty = DepthImage::empty(cam.width, cam.height);
    assert!(backproject(&empty, &cam, "zero.png").unwrap_err().to_string().contains("no valid pixel"));
}

struct MugResult {
    kept: f64,
    table_fraction: f64,
    bottom_kept: f64,
    recovered: usize,
}

fn segment_mug(mode: SensorMode, elevation_deg: f32, azimuth_deg: f32, seed: u64) -> MugResult {
    let mut scene = Scene::new().with_table(0.0);
    scene.add_mesh(&common::mug(), &Mat4::IDENTITY).unwrap();
    let target = Vec3::new(0.01, 0.0, 0.05);
    let (e, a) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
    let eye = target + 0.7 * Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin());
    let cam = Camera::kinect_v1(look_at(eye, target, Vec3::Z).unwrap());
    let r = render(&scene, &cam, &RenderOptions::default());
    let depth = simulate(mode, &r, &scene, &cam, &KinectConfig::default(), seed).unwrap();
    let mut cloud = backproject(&depth, &cam, "mug").unwrap();
    cloud.transform(&cam.world_from_camera);
    let cfg = SegmentConfig::default();
    let seg = segment_object(&cloud, &cam, cam.position(), &cfg, seed).unwrap();
    let w = cam.width as usize;
    let mug_pixel = |i: usize| r.labels[i] == 2;
    let mug_total = (0..depth.data.len()).filter(|&i| mug_pixel(i) && depth.data[i] > 0.0).count();
    let mut in_object = vec![false; depth.data.len()];
    for &px in &seg.object.pixels {
        in_object[px as usize] = true;
    }
    let kept = (0..depth.data.len()).filter(|&i| mug_pixel(i) && in_object[i]).count();
    let table = seg.object.pixels.iter().filter(|&&px| !mug_pixel(px as usize)).count();
    // Bottom: mug points within the plane tolerance of the table.
    let bottom: Vec<usize> = (0..depth.data.len())
        .filter(|&i| {
            mug_pixel(i) && depth.data[i] > 0.0 && {
                let p = cam.world_from_camera.transform_point3(cam.backproject(
                    (i % w) as f32,
                    (i / w) as f32,
                    depth.data[i],
                ));
                p.z < cfg.plane_tolerance
            }
        })
        .collect();
    assert!(!bottom.is_empty());
    let bottom_kept = bottom.iter().filter(|&&i| in_object[i]).count() as f64 / bottom.len() as f64;
    MugResult {
        kept: kept as f64 / mug_total as f64,
        table_fraction: table as f64 / seg.object.len() as f64,
        bottom_kept,
        recovered: seg.recovered,
    }
}

#[test]
fn mug_on_table_is_segmented() {
    for (elev, azim) in [(35.0, 20.0), (60.0, 200.0), (20.0, 90.0)] {
        let m = segment_mug(SensorMode::Clean, elev, azim, 1);
        eprintln!(
            "clean view ({elev}, {azim}): kept {:.4}, table {:.4}, bottom kept {:.3}, recovered {}",
            m.kept, m.table_fraction, m.bottom_kept, m.recovered
        );
        assert!(m.kept >= 0.99, "kept {}", m.kept);
        assert!(m.table_fraction < 0.01, "table fraction {}", m.table_fraction);
        assert!(m.recovered > 0 && m.bottom_kept > 0.9, "bottom kept {}", m.bottom_kept);
    }
}

#[test]
fn mug_in_kinect_depth_is_segmented() {
    // Views around the mug, the handle in front, beside and behind it.
    for (elev, azim) in [(40.0, -30.0), (45.0, 0.0), (30.0, 150.0), (60.0, 90.0)] {
        let m = segment_mug(SensorMode::Kinect, elev, azim, 7);
        eprintln!(
            "kinect view ({elev}, {azim}): kept {:.4}, table {:.4}, bottom kept {:.3}, recovered {}",
            m.kept, m.table_fraction, m.bottom_kept, m.recovered
        );
        assert!(m.kept >= 0.98, "kept {}", m.kept);
        assert!(m.table_fraction < 0.01, "table fraction {}", m.table_fraction);
        assert!(m.recovered > 0 && m.bottom_kept > 0.75, "bottom kept {}", m.bottom_kept);
    }
}

#[test]
fn empty_scenes_are_errors() {
    // Only a table: nothing above it.
    let scene = Scene::new().with_table(0.0);
    let cam = Camera::kinect_v1(look_at(Vec3::new(0.5, 0.0, 0.5), Vec3::ZERO, Vec3::Z).unwrap());
    let r = render(&scene, &cam, &RenderOptions::default());
    let mut cloud = backproject(&r.depth, &cam, "t").unwrap();
    cloud.transform(&cam.world_from_camera);
    let err = segment_object(&cloud, &cam, cam.position(), &SegmentConfig::default(), 1).unwrap_err();
    assert!(err.to_string().contains("above the table"), "{err}");
}

/// Issue 19, item 8: an all-65535 millimetre PNG gave 307,200 "object" points at 65.5 m and
/// pixels at 1e30 m were kept; readings outside the camera's depth range are now no reading,
/// and an image with none in range is an error that says so.
#[test]
fn depth_outside_the_camera_range_is_no_reading() {
    let cam = Camera::kinect_v1(Mat4::IDENTITY);
    let dir = tempfile::tempdir().unwrap();
    let n = cam.pixel_count();
    let saturated = DepthImage::from_values(cam.width, cam.height, vec![65.535; n], "t").unwrap();
    let png = dir.path().join("sat.png");
    saturated.save_png(&png, cam.depth_scale).unwrap();
    let loaded = DepthImage::load(&png, cam.depth_scale).unwrap();
    assert_eq!(loaded.valid_count(), n);
    let e = backproject(&loaded, &cam, "sat.png").unwrap_err().to_string();
    assert_eq!(
        e,
        "sat.png: depth image has no reading within the camera's range 0..10 m (307200 readings outside it; \
         set min_depth/max_depth in the camera file if they are real)"
    );
    // A few real pixels among values at 1e30 m: only the real ones are points.
    let mut values = vec![1e30f32; n];
    for (k, v) in values.iter_mut().enumerate().take(50) {
        *v = 1.0 + k as f32 * 1e-3;
    }
    let mixed = DepthImage::from_values(cam.width, cam.height, values, "t").unwrap();
    let cloud = backproject(&mixed, &cam, "mixed.npy").unwrap();
    assert_eq!(cloud.len(), 50);
    assert!(cloud.points.iter().all(|p| (1.0..1.05).contains(&p.z)));
    // The camera's own range applies: 0.5..4 m keeps none of 0.3 m and all of 1 m.
    let near = Camera { min_depth: 0.5, max_depth: 4.0, ..cam };
    let close = DepthImage::from_values(cam.width, cam.height, vec![0.3; n], "t").unwrap();
    assert!(backproject(&close, &near, "close.png").is_err());
    assert_eq!(backproject(&close, &cam, "close.png").unwrap().len(), n);
}
