//! Why a tabletop grasp of a flat object fails: for a box `X Y Z` (cm) lying on the table, the
//! DLR tabletop posture (posture 2) from straight above at rolls 0..180 degrees, the hand's
//! lowest point 2 mm above the table; prints per roll the fingers in contact, contact heights
//! and normals' z, penetration and epsilon:
//! `cargo run --release -p shapegrasp-planner --example tabletop_debug -- X Y Z [POSTURE]`, or
//! `-- MESH DX DY` for a mesh standing on the table, the grasp centre over its bounding-box
//! centre offset by (DX, DY) cm (then `[POSTURE RAISE_MM]`: the hand's lowest point RAISE_MM higher).

use std::path::Path;

use shapegrasp_geometry::math::{Mat4, Pose, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::{Hand, Object, Scene};
use shapegrasp_planner::object::MassProperties;
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_planner::quality::{Contact, Friction, QualityEvaluator};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    // `MESH DX DY` (cm): a mesh file standing on its lowest point, the grasp centre over its
    // bounding-box centre offset by (DX, DY).
    let (mesh, v, offset, posture) = if args[1].ends_with(".ply") || args[1].ends_with(".obj") {
        let m = shapegrasp_geometry::io::load_mesh(Path::new(&args[1])).unwrap();
        let b = m.aabb().unwrap();
        let m = m.transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, -b.min.z)));
        let c = b.center();
        let d: Vec<f32> = args[2..4].iter().map(|s| s.parse::<f32>().unwrap() * 0.01).collect();
        let posture = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(2);
        (m, vec![0.0, 0.0, b.max.z - b.min.z], Vec3::new(c.x + d[0], c.y + d[1], 0.0), posture)
    } else {
        let v: Vec<f32> = args[1..4].iter().map(|s| s.parse::<f32>().unwrap() * 0.01).collect();
        let posture: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(2);
        let m = primitives::cuboid(Vec3::new(v[0], v[1], v[2]))
            .transformed(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.5 * v[2])));
        (m, v, Vec3::ZERO, posture)
    };
    let planner = Planner::new(&hand, &mesh, Some(0.0), PlanParams::default()).unwrap();
    let mass = MassProperties::of_mesh(&mesh, "box").unwrap();
    let object = Object::new(&mesh).unwrap();
    let scene = Scene::new(&object).with_table(0.0);
    let mut eval = QualityEvaluator::new(Friction::default());
    let p = &hand.postures[posture];
    // Optional: the hand's lowest point this many mm higher than 2 mm above the table.
    let raise: f32 = args.get(5).and_then(|s| s.parse::<f32>().ok()).unwrap_or(0.0) * 1e-3;
    for roll_deg in (0..180).step_by(15) {
        let roll = (roll_deg as f32).to_radians();
        let pose = hand.pose_facing_posture(
            p.grasp_center,
            p.approach,
            offset + Vec3::new(0.0, 0.0, v[2]),
            Vec3::NEG_Z,
            roll,
            0.0,
        );
        let poses = hand.forward(&p.q, &pose).unwrap();
        let low =
            (0..poses.len()).map(|l| hand.link_table_gap(l, &poses[l], &scene)).fold(f32::INFINITY, f32::min);
        let pose = Pose::from_parts(pose.translation + Vec3::Z * (0.002 + raise - low), pose.rotation);
        let Some(c) = planner.close_at_posture(&pose, posture).unwrap() else {
            println!("roll {roll_deg}: not freed");
            continue;
        };
        let contacts: Vec<Contact> =
            c.contacts.iter().map(|c| Contact { point: c.point, normal: c.normal }).collect();
        let q = eval.evaluate(&contacts, &mass).map(|q| q.epsilon).unwrap_or(-1.0);
        let desc: Vec<String> = c
            .contacts
            .iter()
            .map(|k| format!("{}@{:.1}mm nz{:.2}", hand.links[k.link].name, k.point.z * 1e3, k.normal.z))
            .collect();
        let j = |n: &str| hand.dof_index(n).unwrap();
        let qs = |v: &[f32]| {
            format!(
                "[{:.2} {:.2} | {:.2} {:.2}]",
                v[j("middle_j1")],
                v[j("middle_j2")],
                v[j("thumb_j1")],
                v[j("thumb_j2")]
            )
        };
        println!("  middle j1 j2 | thumb j1 j2: {} -> {}", qs(&c.q_start), qs(&c.q));
        println!(
            "roll {roll_deg:>3}: backoff {:.3} fingers {:?} eps {q:.4} pen obj {:.2} table {:.2} mm | {}",
            c.backoff,
            c.finger_contact,
            c.penetration.object * 1e3,
            c.penetration.table * 1e3,
            desc.join(", ")
        );
    }
}
