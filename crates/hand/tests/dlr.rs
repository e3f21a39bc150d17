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

#[test]
fn dlr_closes_on_sphere() {
    let h = dlr();
    let sphere = shapegrasp_geometry::primitives::icosphere(0.04, 4);
    let obj = Object::new(&sphere).unwrap();
    let scene = Scene::new(&obj);
    let palm = h.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.045);
    let g = h.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
    println!("backoff {} q {:?}", g.backoff, g.q);
    for c in &g.contacts {
        println!(
            "{} {:?} r={} central {} gap {}",
            h.links[c.link].name,
            c.point,
            c.point.length(),
            c.central,
            c.gap
        );
    }
    println!("{:?}", g.penetration);
}
