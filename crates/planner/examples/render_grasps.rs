//! Plans grasps on a mesh standing on the table and renders the 4 best (hand, object, table
//! patch, contacts: red = central) into one 2 x 2 PNG.
//! `cargo run --release -p shapegrasp-planner --example render_grasps -- MESH|box|can HAND OUT.png [SEED]`
//! (`box`: 6 x 6 x 12 cm, `can`: 6.6 cm x 10 cm). Prints the grasps' epsilon, quality and
//! robustness.

use std::path::Path;

use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::mesh::Mesh;
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_hand::render::{Camera, render, write_png};
use shapegrasp_planner::plan::{PlanParams, plan_object};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (what, hand_dir, out) = (&args[1], Path::new(&args[2]), Path::new(&args[3]));
    let seed: u64 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut mesh = match what.as_str() {
        "box" => primitives::cuboid(Vec3::new(0.06, 0.06, 0.12)),
        "can" => primitives::cylinder(0.033, 0.10, 48),
        p => load_mesh(Path::new(p)).unwrap(),
    };
    let b = mesh.aabb().unwrap();
    mesh.transform(&Mat4::from_translation(Vec3::new(-b.center().x, -b.center().y, -b.min.z)));
    let hand = Hand::load(hand_dir).unwrap();
    let t = std::time::Instant::now();
    let plan = plan_object(&mesh, Some(0.0), &hand, &PlanParams::default(), seed).unwrap();
    println!(
        "{}: {} grasps in {:.2} s, {:?}",
        what,
        plan.grasps.len(),
        t.elapsed().as_secs_f32(),
        plan.stats
    );
    let (w, h) = (400u32, 300u32);
    let mut tiled = vec![255u8; (4 * w * h * 3) as usize];
    for (i, g) in plan.grasps.iter().take(4).enumerate() {
        println!(
            "  grasp {i}: epsilon {:.3} quality {:.3} robust {:?} contacts {}",
            g.epsilon,
            g.quality,
            g.robust,
            g.closed.contacts.len()
        );
        let (hand_mesh, _) = hand.mesh_at(&g.closed.q, &g.closed.palm_pose).unwrap();
        let mut dots = Mesh::default();
        let mut central = Mesh::default();
        for c in &g.closed.contacts {
            let mut d = primitives::icosphere(0.003, 1);
            d.transform(&Mat4::from_translation(c.point));
            if c.central { central.append(&d) } else { dots.append(&d) }
        }
        let bb = mesh.aabb().unwrap();
        let r = bb.extent().max_element().max(0.1);
        let mut table = primitives::cuboid(Vec3::new(2.0 * r, 2.0 * r, 0.002));
        table.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, -0.001)));
        let mut all = hand_mesh.clone();
        all.append(&mesh);
        let ab = all.aabb().unwrap();
        let cam = Camera::framing(ab.min, ab.max, Vec3::new(1.0, -0.8, 0.6), Vec3::Z);
        let parts: Vec<(&Mesh, [u8; 3])> = vec![
            (&table, [200, 190, 170]),
            (&mesh, [235, 235, 235]),
            (&hand_mesh, [90, 140, 220]),
            (&dots, [20, 20, 20]),
            (&central, [230, 0, 0]),
        ];
        let img = render(&parts, &cam, w, h).unwrap();
        let (ox, oy) = ((i as u32 % 2) * w, (i as u32 / 2) * h);
        for y in 0..h {
            let src = (y * w * 3) as usize;
            let dst = (((oy + y) * 2 * w + ox) * 3) as usize;
            tiled[dst..dst + (w * 3) as usize].copy_from_slice(&img[src..src + (w * 3) as usize]);
        }
    }
    write_png(out, &tiled, 2 * w, 2 * h).unwrap();
    println!("wrote {}", out.display());
}
