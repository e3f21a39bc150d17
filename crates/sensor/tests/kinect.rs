//! Kinect simulation against its model: projector shadows, quantisation, error vs distance.

use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, dot_pattern, projector_visibility, simulate};
use shapegrasp_sensor::render::{LABEL_TABLE, RenderOptions, Scene, render};

/// A 10 x 10 x 50 cm column on the table, camera 1.5 m above looking straight down, camera +x =
/// world +x. Returns (scene, camera).
fn column_scene() -> (Scene, Camera) {
    let mut scene = Scene::new().with_table(0.0);
    scene
        .add_mesh(
            &primitives::cuboid(Vec3::new(0.1, 0.1, 0.5)),
            &Mat4::from_translation(Vec3::new(0.0, 0.0, 0.25)),
        )
        .unwrap();
    let cam = Camera::kinect_v1(look_at(Vec3::new(0.0, 0.0, 1.5), Vec3::ZERO, Vec3::Y).unwrap());
    assert!((cam.world_from_camera.x_axis.truncate() - Vec3::X).length() < 1e-6);
    (scene, cam)
}

/// Lengths of the runs of invalid table pixels directly left and right of the column in row `v`.
fn shadow_bands(valid: &dyn Fn(usize) -> bool, labels: &[u16], w: usize, v: usize) -> (usize, usize) {
    let row = |u: usize| v * w + u;
    let first = (0..w).find(|&u| labels[row(u)] == 2).unwrap();
    let last = (0..w).rev().find(|&u| labels[row(u)] == 2).unwrap();
    let left = (0..first).rev().take_while(|&u| labels[row(u)] == LABEL_TABLE && !valid(row(u))).count();
    let right = (last + 1..w).take_while(|&u| labels[row(u)] == LABEL_TABLE && !valid(row(u))).count();
    (left, right)
}

#[test]
fn projector_shadow_falls_left_of_the_column() {
    let (scene, cam) = column_scene();
    let r = render(&scene, &cam, &RenderOptions::default());
    let cfg = KinectConfig::default();
    let w = cam.width as usize;
    // Shadow width on the table: fx * b * (1/z_top - 1/z_table) = 525 * 0.075 * (1/1.0 - 1/1.5).
    let expect = 525.0 * 0.075 * (1.0 - 1.0 / 1.5);
    let lit = projector_visibility(&r, &scene, &cam, &cfg);
    let (left, right) = shadow_bands(&|i| lit[i], &r.labels, w, 240);
    assert!((left as f32 - expect).abs() <= 1.5, "shadow {left} px, expected {expect}");
    assert_eq!(right, 0);
    // Mirror the projector: the shadow moves to the other side.
    let mirrored = KinectConfig { projector_offset: Vec3::new(-0.075, 0.0, 0.0), ..cfg };
    let lit = projector_visibility(&r, &scene, &cam, &mirrored);
    let (left, right) = shadow_bands(&|i| lit[i], &r.labels, w, 240);
    assert_eq!(left, 0);
    assert!((right as f32 - expect).abs() <= 1.5);
    // Full Kinect model: the band survives the window filter on the left; on the right only the
    // window's edge erosion (at most half a window) removes pixels.
    let d = simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 5).unwrap();
    let mut lefts = Vec::new();
    for v in (220..262).step_by(5) {
        let (left, right) = shadow_bands(&|i| d.data[i] > 0.0, &r.labels, w, v);
        assert!(right <= 4, "row {v}: right band {right}");
        lefts.push(left);
    }
    assert!(lefts.iter().all(|&l| l as f32 >= expect - 1.0), "{lefts:?}");
}

/// A fronto-parallel wall at depth `z` seen by a small camera (160 x 120, fx = 525 px).
fn wall(z: f32) -> (Scene, Camera) {
    let mut scene = Scene::new();
    scene
        .add_mesh(
            &primitives::cuboid(Vec3::new(4.0, 4.0, 0.01)),
            &Mat4::from_translation(Vec3::new(0.0, 0.0, z + 0.005)),
        )
        .unwrap();
    let cam = Camera { width: 160, height: 120, cx: 79.5, cy: 59.5, ..Camera::kinect_v1(Mat4::IDENTITY) };
    (scene, cam)
}

#[test]
fn quantisation_steps_at_one_and_two_metres() {
    // Without noise every output depth is fx * b / (k q) for an integer k: the disparity lattice.
    let cfg = KinectConfig { disparity_noise_px: 0.0, ..KinectConfig::default() };
    let fb = 525.0 * 0.075;
    for z in [1.0f32, 2.0] {
        let mut levels: Vec<f32> = Vec::new();
        // Walls at depths spread over three steps around z.
        for j in 0..24 {
            let zj = z + (j as f32 - 12.0) * cfg.depth_step(z, 525.0) / 8.0;
            let (scene, cam) = wall(zj);
            let r = render(&scene, &cam, &RenderOptions::default());
            let d = simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 1).unwrap();
            for &x in d.data.iter().filter(|&&x| x > 0.0) {
                let k = fb / (x * cfg.quantisation_px);
                assert!((k - k.round()).abs() < 2e-3, "depth {x} is off the disparity lattice");
                // The nearest lattice level to the true depth.
                assert!((x - zj).abs() <= 0.5 * cfg.depth_step(zj, 525.0) * 1.05, "{x} vs {zj}");
                levels.push(x);
            }
        }
        levels.sort_by(f32::total_cmp);
        levels.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        assert!(levels.len() >= 3, "{levels:?}");
        let step = levels[levels.len() / 2] - levels[levels.len() / 2 - 1];
        let expect = z * z * cfg.quantisation_px / fb;
        assert!((step / expect - 1.0).abs() < 0.05, "step at {z} m: {step} vs {expect}");
    }
    // 3.2 mm at 1 m, 12.7 mm at 2 m.
    assert!((cfg.depth_step(1.0, 525.0) - 0.003175).abs() < 1e-5);
    assert!((cfg.depth_step(2.0, 525.0) - 0.0127).abs() < 1e-4);
}

#[test]
fn depth_error_grows_with_the_square_of_distance() {
    // Model: disparity error = window-averaged Gaussian noise plus quantisation; with the true
    // disparity uniformly placed in a step, rms_d = sqrt(s_eff^2 + q^2 / 12) and the depth rms is
    // rms_d * z^2 / (fx b). s_eff follows from the dot pattern and the window weights.
    let cfg = KinectConfig::default();
    let fb = 525.0 * 0.075;
    let (_, cam) = wall(1.0);
    let dots = dot_pattern(cam.width, cam.height, &cfg);
    let (w, h) = (cam.width as i64, cam.height as i64);
    let mut ratio_sum = 0.0f64;
    let mut count = 0;
    for v in 10..h - 10 {
        for u in 10..w - 10 {
            let (mut sw, mut sw2) = (0.0f64, 0.0f64);
            for dy in -4i64..=4 {
                for dx in -4i64..=4 {
                    if dots[((v + dy) * w + u + dx) as usize] {
                        let wt = (-((dx * dx + dy * dy) as f64) / 8.0).exp();
                        sw += wt;
                        sw2 += wt * wt;
                    }
                }
            }
            ratio_sum += sw2.sqrt() / sw;
            count += 1;
        }
    }
    let s_eff = cfg.disparity_noise_px as f64 * ratio_sum / count as f64;
    let q = cfg.quantisation_px as f64;
    let rms_d_model = (s_eff * s_eff + q * q / 12.0).sqrt();
    let mut rms = Vec::new();
    for z in [1.0f32, 2.0, 3.0] {
        let (mut se, mut sum, mut n) = (0.0f64, 0.0f64, 0usize);
        for j in 0..8 {
            let zj = z + j as f32 * cfg.depth_step(z, 525.0) / 8.0;
            let (scene, cam) = wall(zj);
            let r = render(&scene, &cam, &RenderOptions::default());
            let d = simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 100 + j).unwrap();
            for v in 10..110 {
                for u in 10..150 {
                    let x = d.get(u, v);
                    if x > 0.0 {
                        let e = (x - zj) as f64;
                        se += e * e;
                        sum += e;
                        n += 1;
                    }
                }
            }
        }
        assert!(n > 8 * 140 * 100 * 9 / 10, "too many dropouts at {z} m: {n}");
        let r = (se / n as f64).sqrt();
        let model = rms_d_model * (z * z / fb) as f64;
        assert!((r / model - 1.0).abs() < 0.2, "rms at {z} m: {r} vs model {model}");
        assert!((sum / n as f64).abs() < 0.2 * cfg.depth_step(z, 525.0) as f64, "bias at {z} m");
        rms.push(r);
    }
    assert!((rms[1] / rms[0] - 4.0).abs() < 0.8, "{rms:?}");
    assert!((rms[2] / rms[0] - 9.0).abs() < 1.8, "{rms:?}");
    // Out of range: a wall at 4.5 m gives no reading at all, one at 0.4 m neither.
    for z in [0.4, 4.5] {
        let (scene, cam) = wall(z);
        let r = render(&scene, &cam, &RenderOptions::default());
        assert_eq!(simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 1).unwrap().valid_count(), 0);
    }
}

#[test]
fn oblique_surfaces_drop_out_and_modes_are_seeded() {
    // A table seen from 1 m height at a shallow angle: beyond ~80 degrees incidence nothing.
    let eye = Vec3::new(0.0, 0.0, 0.5);
    let cam = Camera::kinect_v1(look_at(eye, Vec3::new(2.0, 0.0, 0.0), Vec3::Z).unwrap());
    let scene = Scene::new().with_table(0.0);
    let r = render(&scene, &cam, &RenderOptions::default());
    let cfg = KinectConfig::default();
    let d = simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 3).unwrap();
    let w = cam.width as usize;
    for (i, &x) in d.data.iter().enumerate() {
        if x > 0.0 {
            let ray = cam.pixel_ray((i % w) as f32, (i / w) as f32).normalize();
            let inc = r.normals[i].dot(-ray).acos().to_degrees();
            assert!(inc < cfg.oblique_end_deg + 1.0, "valid pixel at incidence {inc}");
        }
    }
    assert_eq!(d, simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 3).unwrap());
    assert_ne!(d, simulate(SensorMode::Kinect, &r, &scene, &cam, &cfg, 4).unwrap());
    // Basic mode: Gaussian noise of the configured sigma away from edges.
    let (scene, cam) = wall(1.0);
    let r = render(&scene, &cam, &RenderOptions::default());
    let b = simulate(SensorMode::Basic, &r, &scene, &cam, &cfg, 9).unwrap();
    let errs: Vec<f64> = b.data.iter().zip(&r.depth.data).map(|(a, c)| (a - c) as f64).collect();
    let sd = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    assert!((sd / cfg.basic_sigma as f64 - 1.0).abs() < 0.05, "{sd}");
    assert_eq!(simulate(SensorMode::Clean, &r, &scene, &cam, &cfg, 9).unwrap(), r.depth);
}

#[test]
fn basic_mode_removes_part_of_the_edges() {
    let (scene, cam) = column_scene();
    let r = render(&scene, &cam, &RenderOptions::default());
    let cfg = KinectConfig::default();
    let b = simulate(SensorMode::Basic, &r, &scene, &cam, &cfg, 2).unwrap();
    let w = cam.width as usize;
    let (mut edges, mut dropped) = (0, 0);
    for v in 1..cam.height as usize - 1 {
        for u in 1..w - 1 {
            let i = v * w + u;
            let z = r.depth.data[i];
            let edge = [i - 1, i + 1, i - w, i + w].iter().any(|&j| (r.depth.data[j] - z).abs() > 0.02);
            if edge {
                edges += 1;
                dropped += (b.data[i] == 0.0) as usize;
            } else {
                assert!(b.data[i] > 0.0);
            }
        }
    }
    let frac = dropped as f64 / edges as f64;
    assert!(edges > 400 && (frac - 0.5).abs() < 0.1, "{edges} edges, {frac} dropped");
}
