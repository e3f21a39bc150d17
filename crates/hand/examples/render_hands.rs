//! Renders each shipped hand in its open (pre-grasp) posture, with its contact points, to
//! `docs/images/<hand>_open.png`, and the DLR hand closed on a sphere to
//! `docs/images/dlr_hand2_sphere.png`.
//!
//! Run from the repository root: `cargo run --release -p shapegrasp-hand --example render_hands`.

use std::path::Path;

use shapegrasp_geometry::math::{Mat4, Pose, Vec3};
use shapegrasp_geometry::mesh::Mesh;
use shapegrasp_geometry::primitives;
use shapegrasp_hand::render::{Camera, render, write_png};
use shapegrasp_hand::{CloseParams, Hand, Object, Scene};

const COLORS: [[u8; 3]; 6] =
    [[90, 140, 220], [220, 120, 70], [110, 190, 110], [200, 170, 60], [170, 110, 200], [120, 200, 200]];

fn hand_parts(hand: &Hand, q: &[f32], palm: &Pose) -> Vec<(Mesh, [u8; 3])> {
    let poses = hand.forward(q, palm).unwrap();
    let mut parts = Vec::new();
    for (l, link) in hand.links.iter().enumerate() {
        let color = match link.finger {
            Some(f) => COLORS[f % COLORS.len()],
            None => [160, 160, 165],
        };
        let m = shapegrasp_hand::mesh::pose_matrix(&poses[l]);
        let mut mesh = Mesh::default();
        for s in &link.shapes {
            mesh.append(&shapegrasp_hand::mesh::shape_mesh(s).transformed(&m));
        }
        parts.push((mesh, color));
        let mut dots = Mesh::default();
        for cp in &link.contact_points {
            let mut d = primitives::icosphere(if cp.central { 0.004 } else { 0.0025 }, 1);
            d.transform(&Mat4::from_translation(poses[l].transform_point(cp.position)));
            dots.append(&d);
        }
        parts.push((dots, [220, 30, 30]));
    }
    parts
}

fn draw(parts: &[(Mesh, [u8; 3])], from: Vec3, up: Vec3, out: &Path) {
    let mut all = Mesh::default();
    for (m, _) in parts {
        all.append(m);
    }
    let b = all.aabb().unwrap();
    let cam = Camera::framing(b.min, b.max, from, up);
    let refs: Vec<(&Mesh, [u8; 3])> = parts.iter().map(|(m, c)| (m, *c)).collect();
    let (w, h) = (640, 480);
    let img = render(&refs, &cam, w, h).unwrap();
    write_png(out, &img, w, h).unwrap();
    println!("wrote {}", out.display());
}

fn main() {
    let out = Path::new("docs/images");
    std::fs::create_dir_all(out).unwrap();
    for name in ["dlr_hand2", "allegro_hand_right"] {
        let dir = Path::new("hands").join(name);
        if !dir.exists() {
            continue;
        }
        let hand = Hand::load(&dir).unwrap();
        let parts = hand_parts(&hand, &hand.pregrasp, &Pose::IDENTITY);
        // Look at the palm side (against the approach axis), from slightly aside.
        let a = hand.approach;
        let side = if a.cross(Vec3::Z).length() > 0.1 { Vec3::Z } else { Vec3::X };
        draw(
            &parts,
            -a + 0.6 * side + 0.3 * a.cross(side),
            side.cross(a).normalize(),
            &out.join(format!("{name}_open.png")),
        );
    }
    // The DLR hand closed on a 4 cm sphere, approached from above.
    let hand = Hand::load(Path::new("hands/dlr_hand2")).unwrap();
    let sphere = primitives::icosphere(0.04, 4);
    let object = Object::new(&sphere).unwrap();
    let scene = Scene::new(&object);
    let palm = hand.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.06);
    let g = hand.close_pregrasp(&scene, &palm, &CloseParams::default()).unwrap().unwrap();
    let mut parts = hand_parts(&hand, &g.q, &g.palm_pose);
    parts.push((sphere.clone(), [235, 235, 235]));
    for c in &g.contacts {
        let mut d = primitives::icosphere(0.003, 1);
        d.transform(&Mat4::from_translation(c.point));
        parts.push((d, if c.central { [250, 0, 0] } else { [0, 0, 0] }));
    }
    draw(&parts, Vec3::new(1.0, 0.8, 0.5), Vec3::Z, &out.join("dlr_hand2_sphere.png"));
    println!("contacts: {}", g.contacts.len());
}
