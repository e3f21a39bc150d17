//! Closing on real YCB test meshes (../shared, skipped when absent): contacts on the surface,
//! no penetration beyond 1 mm.

use std::path::Path;

use shapegrasp_geometry::math::Vec3;
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

/// Roll about the approach axis that keeps the palm's y (finger) axis horizontal.
const ROLL: f32 = std::f32::consts::FRAC_PI_2;

#[test]
fn dlr_closes_on_ycb_objects() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets/ycb_16k_ply");
    let root = if root.exists() { root } else { Path::new("/work/shared/assets/ycb_16k_ply").to_path_buf() };
    if !root.exists() {
        println!("skipped: {} not found", root.display());
        return;
    }
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    let params = CloseParams::default();
    for name in ["005_tomato_soup_can", "017_orange", "008_pudding_box"] {
        let mesh = shapegrasp_geometry::io::load_mesh(&root.join(format!("{name}.ply"))).unwrap();
        let obj = Object::new(&mesh).unwrap();
        let b = mesh.aabb().unwrap();
        let scene = Scene::new(&obj).with_table(b.min.z);
        // From the side at the object's centre height, fingers and thumb closing horizontally
        // (from above, the long straight pre-grasp thumb would stand on the table).
        let dir = Vec3::X;
        let target = b.center() - dir * (0.5 * b.extent().x);
        let palm = hand.pose_facing(target, dir, ROLL, 0.0);
        let t = std::time::Instant::now();
        let g = hand.close_pregrasp(&scene, &palm, &params).unwrap().unwrap();
        let n_fingers = g.finger_contact.iter().filter(|&&c| c).count();
        println!(
            "{name}: {} tris, {:?}, backoff {:.3}, {} contacts, fingers {:?}, steps {}, penetration {:?}",
            mesh.faces.len(),
            t.elapsed(),
            g.backoff,
            g.contacts.len(),
            g.finger_contact,
            g.steps,
            g.penetration
        );
        assert!(g.penetration.object < 1e-3, "{name}: {:?}", g.penetration);
        for c in &g.contacts {
            let (s, _, _) = obj.signed_distance(c.point);
            assert!(s.abs() < 1e-4, "{name}: contact {s} off the surface");
            assert!(c.gap < params.contact_point_tolerance + 1e-6);
        }
        assert!(n_fingers >= 1, "{name}: no finger touches");
    }
}
