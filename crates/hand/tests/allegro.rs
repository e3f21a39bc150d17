//! The Allegro hand (BSD-3, hands/allegro_hand_right): the code is hand-agnostic.

use std::path::Path;

use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

fn allegro() -> Hand {
    Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/allegro_hand_right")).unwrap()
}

#[test]
fn allegro_loads_with_16_dofs() {
    let h = allegro();
    assert_eq!(h.dof(), 16);
    assert_eq!(h.fingers.len(), 4);
    // The fingertip mesh is replaced by the sidecar's sphere.
    let tip = h.link_index("link_3.0_tip").unwrap();
    assert_eq!(h.links[tip].shapes.len(), 1);
    assert_eq!(h.links[tip].finger, Some(0));
    // Without the sidecar the URDF alone loads too (mesh collision then needs the mesh loader,
    // so only check the error names the file and element when it is missing).
    let urdf =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/allegro_hand_right/allegro_hand_right.urdf");
    match Hand::load(&urdf) {
        Ok(h) => assert_eq!(h.dof(), 16),
        Err(e) => {
            let m = e.to_string();
            assert!(m.contains("allegro_hand_right.urdf") && m.contains("link_3.0_tip"), "{m}");
        }
    }
}

#[test]
fn allegro_closes_on_sphere() {
    let h = allegro();
    let r = 0.035;
    let sphere = primitives::icosphere(r, 4);
    let obj = Object::new(&sphere).unwrap();
    let scene = Scene::new(&obj);
    let palm = h.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.0);
    let g = h.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
    for c in &g.contacts {
        println!("{} r={:.4} central {} gap {:.5}", h.links[c.link].name, c.point.length(), c.central, c.gap);
    }
    println!(
        "backoff {} fingers {:?} steps {} pen {:?}",
        g.backoff, g.finger_contact, g.steps, g.penetration
    );
    assert!(g.finger_contact.iter().filter(|&&t| t).count() >= 2, "{:?}", g.finger_contact);
    for c in &g.contacts {
        assert!((c.point.length() - r).abs() < 1e-3);
    }
    assert!(g.penetration.object < 1e-3);
}
