//! The shipped DLR-Hand-II-like hand: loading, kinematics facts from the spec, closing.

use std::path::{Path, PathBuf};

use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

fn hands_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands")
}

fn dlr() -> Hand {
    Hand::load(&hands_dir().join("dlr_hand2")).unwrap()
}

#[test]
fn dlr_loads_with_12_dofs_and_mimic() {
    let h = dlr();
    assert_eq!(h.dof(), 12);
    assert_eq!(h.fingers.len(), 4);
    assert_eq!(h.links.len(), 17);
    for f in &h.fingers {
        assert_eq!(f.links.len(), 4, "{}", f.name);
    }
    println!("{:#?}", h.fingers);
}

#[test]
fn dlr_straight_finger_is_187_mm() {
    let h = dlr();
    let q = vec![0.0; 12];
    let poses = h.forward(&q, &Pose::IDENTITY).unwrap();
    let base = poses[h.link_index("middle_base").unwrap()].translation;
    let distal = h.link_index("middle_distal").unwrap();
    // The fingertip: the far end of the distal capsule plus its radius.
    let tip = poses[distal].transform_point(Vec3::new(0.0, 0.0356 + 0.011, 0.0));
    assert!((base - Vec3::new(0.0, 0.1345, 0.0)).length() < 1e-6);
    assert!(((tip - base).length() - 0.18695).abs() < 1e-4, "{}", (tip - base).length());
    assert!((tip - base).normalize().dot(Vec3::Y) > 0.9999);
}

/// Closing on spheres between thumb and fingers: every finger touches, contacts lie on the
/// sphere within 1 mm, nothing penetrates more than 1 mm, and the thumb touches at a central
/// contact point.
#[test]
fn dlr_closes_on_sphere() {
    let h = dlr();
    let params = CloseParams::default();
    for (r, dir) in [(0.04f32, Vec3::NEG_Z), (0.06, Vec3::new(0.3, -0.2, -1.0))] {
        let sphere = shapegrasp_geometry::primitives::icosphere(r, 4);
        let obj = Object::new(&sphere).unwrap();
        let scene = Scene::new(&obj);
        let palm = h.pose_facing(Vec3::ZERO, dir, 0.3, 0.01);
        let g = h.close_pregrasp(&scene, &palm, &params).unwrap().unwrap();
        for c in &g.contacts {
            println!(
                "r {r}: {} |p|={:.5} central {} gap {:.5}",
                h.links[c.link].name,
                c.point.length(),
                c.central,
                c.gap
            );
            assert!((c.point.length() - r).abs() < 1e-3, "contact off the surface");
            assert!(c.gap <= params.contact_point_tolerance && c.gap > -1e-3);
            assert!(c.normal.dot(c.point.normalize()) > 0.95, "normal not outward");
        }
        assert!(g.finger_contact.iter().all(|&t| t), "r {r}: {:?}", g.finger_contact);
        let thumb = h.fingers.iter().position(|f| f.name == "thumb").unwrap();
        assert!(g.finger_touches_central(thumb));
        assert!(g.penetration.object < 1e-3, "{:?}", g.penetration);
        assert!(h.within_limits(&g.q, 1e-6));
        // Closing moved the fingers (flexion only): the abductions stay at the pre-grasp.
        let j0 = h.dof_index("index_j0").unwrap();
        assert_eq!(g.q[j0], h.pregrasp[j0]);
        let j1 = h.dof_index("index_j1").unwrap();
        assert!(g.q[j1] > h.pregrasp[j1]);
    }
}

/// A palm placed inside the object backs off along the approach axis until it is free.
#[test]
fn dlr_backs_off_when_the_palm_collides() {
    let h = dlr();
    let sphere = shapegrasp_geometry::primitives::icosphere(0.05, 4);
    let obj = Object::new(&sphere).unwrap();
    let scene = Scene::new(&obj);
    // Grasp centre 3 cm *inside* the sphere: the palm face penetrates.
    let palm = h.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, -0.03);
    let poses = h.forward(&h.pregrasp, &palm).unwrap();
    assert!(h.penetration(&poses, &scene).object > 0.02);
    let g = h.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
    assert!(g.backoff > 0.03, "{}", g.backoff);
    let back = g.palm_pose.translation - palm.translation;
    assert!((back.normalize() - Vec3::Z).length() < 1e-4, "moved against the approach axis");
    assert!(g.penetration.object < 1e-3 && g.penetration.table < 1e-3, "{:?}", g.penetration);
    assert!(!g.contacts.is_empty());
    // With a table under the sphere, the straight thumb (along the approach axis, 18.7 cm) goes
    // (it closed against the sphere, so less deep) through it: reported as table penetration for the planner to reject.
    let poses = h.forward(&g.q, &g.palm_pose).unwrap();
    let pen = h.penetration(&poses, &scene.with_table(-0.05));
    assert!(pen.table > 0.02, "{pen:?}");
}

#[test]
fn dlr_hand_mesh_spans_the_hand() {
    let h = dlr();
    let (mesh, link_of_face) = h.mesh_at(&[0.0; 12], &Pose::IDENTITY).unwrap();
    assert_eq!(mesh.faces.len(), link_of_face.len());
    let b = mesh.aabb().unwrap();
    // Palm block from y = -0.026; straight middle finger tip at 0.1345 + 0.187.
    assert!((b.min.y + 0.026).abs() < 1e-4, "{:?}", b);
    assert!((b.max.y - (0.1345 + 0.18695)).abs() < 2e-3, "{:?}", b);
}

/// The sidecar's pinch posture: with its approach pointing down, the middle fingertip and the
/// thumb tip are level (within 1 cm) and about 24 cm apart, so that the pinch closes on objects
/// lying flat on the table (the open pre-grasp's thumb reaches 16 cm past the fingertips).
#[test]
fn dlr_pinch_posture_has_level_fingertips() {
    let h = dlr();
    assert_eq!(h.postures.len(), 3);
    let p = &h.postures[1];
    assert_eq!(p.name, "pinch");
    assert!(h.within_limits(&p.q, 1e-6));
    let poses = h.forward(&p.q, &Pose::IDENTITY).unwrap();
    let tip = |name: &str| poses[h.link_index(name).unwrap()].transform_point(Vec3::new(0.0, 0.0466, 0.0));
    let (finger, thumb) = (tip("middle_distal"), tip("thumb_distal"));
    let depth = |v: Vec3| v.dot(p.approach);
    assert!((depth(finger) - depth(thumb)).abs() < 0.01, "{} vs {}", depth(finger), depth(thumb));
    let across = (finger - thumb) - p.approach * (finger - thumb).dot(p.approach);
    assert!((0.20..0.27).contains(&across.length()), "aperture {}", across.length());
    // The grasp centre lies between the two tips.
    let c = p.grasp_center;
    assert!((c - finger).dot(across) < 0.0 && (c - thumb).dot(across) > 0.0);
}

/// Central contact points (what the pose-uncertainty check requires a finger to keep touching):
/// every phalanx has several along its palmar centre line (spec: "a few of them near the
/// phalanx centre line"), none off it, so a contact anywhere along the centre line of a
/// phalanx (within `central_radius` of one) is central.
#[test]
fn dlr_central_contact_points_lie_along_each_phalanx_centre_line() {
    let h = dlr();
    for l in h.links.iter().filter(|l| l.finger.is_some() && !l.contact_points.is_empty()) {
        let central: Vec<_> = l.contact_points.iter().filter(|c| c.central).collect();
        assert!(central.len() >= 2, "{}: {} central points", l.name, central.len());
        for c in &central {
            assert!(c.position.z.abs() < 1e-6 && c.position.x < 0.0, "{} {:?}", l.name, c.position);
        }
        let span = central.iter().map(|c| c.position.y).fold(f32::NEG_INFINITY, f32::max)
            - central.iter().map(|c| c.position.y).fold(f32::INFINITY, f32::min);
        assert!(span >= 0.014, "{}: central points span {span} m", l.name);
    }
}

/// The sidecar's tabletop posture: with its approach pointing down, every distal phalanx points
/// down (within 20 degrees) and the middle and thumb tips are level (within 3 mm) and 17-22 cm
/// apart (19.5 cm). Its level closing, with nothing in reach, keeps every fingertip (the distal capsule's
/// end sphere centre) within 1 mm of its start height at every step while the tips travel at
/// least 4 cm towards each other; the fixed-ratio closing from the same start lifts them by
/// centimetres.
#[test]
fn dlr_tabletop_posture_closes_at_constant_fingertip_height() {
    use shapegrasp_hand::ClosingMode;
    let h = dlr();
    let p = &h.postures[2];
    assert_eq!(p.name, "tabletop");
    assert_eq!(p.closing, ClosingMode::Level { axis: p.approach });
    let pose =
        h.pose_facing_posture(p.grasp_center, p.approach, Vec3::new(0.0, 0.0, 0.05), Vec3::NEG_Z, 0.4, 0.0);
    let tips = |q: &[f32]| -> Vec<Vec3> {
        let poses = h.forward(q, &pose).unwrap();
        h.fingers
            .iter()
            .map(|f| {
                let (l, t) = f.tip.unwrap();
                poses[l].transform_point(t)
            })
            .collect()
    };
    let poses = h.forward(&p.q, &pose).unwrap();
    for f in &h.fingers {
        let (l, t) = f.tip.unwrap();
        let dir = (poses[l].transform_point(t) - poses[l].translation).normalize();
        assert!(dir.dot(Vec3::NEG_Z) > 20f32.to_radians().cos(), "{}: distal {dir:?}", f.name);
    }
    let start = tips(&p.q);
    assert!((start[1].z - start[3].z).abs() < 0.003, "middle {} thumb {}", start[1].z, start[3].z);
    let gap = |t: &[Vec3]| ((t[1] - t[3]) * Vec3::new(1.0, 1.0, 0.0)).length();
    assert!((0.17..0.22).contains(&gap(&start)), "aperture {}", gap(&start));
    // Nothing in reach: a small sphere far away, no table.
    let far = shapegrasp_geometry::primitives::icosphere(0.01, 2)
        .transformed(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::splat(3.0)));
    let object = Object::new(&far).unwrap();
    let scene = Scene::new(&object);
    let mut last = 0.0;
    for steps in [1, 3, 6, 10, 20, 400] {
        let params = CloseParams { max_steps: steps, ..CloseParams::default() };
        let g = h.close_mode(&scene, &pose, &p.q, p.closing, &params).unwrap().unwrap();
        let now = tips(&g.q);
        for (f, (a, b)) in start.iter().zip(&now).enumerate() {
            assert!((a.z - b.z).abs() < 1e-3, "{steps} steps, finger {f}: height {} -> {}", a.z, b.z);
        }
        last = gap(&now);
    }
    assert!(gap(&start) - last > 0.04, "tips closed from {} to {last}", gap(&start));
    let g = h.close(&scene, &pose, &p.q, &CloseParams::default()).unwrap().unwrap();
    let rise = tips(&g.q).iter().zip(&start).map(|(a, b)| (a.z - b.z).abs()).fold(0.0f32, f32::max);
    assert!(rise > 0.02, "fixed ratios: tips move {rise} m in height");
}

#[test]
fn dlr_finger_workspace_holds_every_posture_and_is_hand_sized() {
    let hand = dlr();
    let (lo, hi) = hand.finger_workspace().expect("the DLR hand has fingers");
    let size = hi - lo;
    // Four fingers of about 19 cm (index to thumb tip): a box of 15-45 cm per axis.
    assert!(size.min_element() > 0.1 && size.max_element() < 0.45, "{lo:?}..{hi:?}");
    for p in &hand.postures {
        let poses = hand.forward(&p.q, &Pose::IDENTITY).unwrap();
        for f in &hand.fingers {
            if let Some((l, t)) = f.tip {
                let w = poses[l].transform_point(t);
                assert!(w.cmpge(lo - 1e-5).all() && w.cmple(hi + 1e-5).all(), "{} tip {w:?}", p.name);
            }
        }
    }
}
