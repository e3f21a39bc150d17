//! A close-up picture of grasps on their mesh: for each of the first grasps of a grasp file, the
//! object on the table with the hand at `joints` (and, beside it, at `pregrasp`), looked at from
//! four sides round the object. A development tool to see where the fingers touch.
//!
//! ```sh
//! cargo run --release -p shapegrasp --example grasp_picture -- MESH GRASPS.json OUT.png [n]
//! ```

use shapegrasp::assets::load_hand;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::render::{Camera, render, write_png};
use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::verify::record_pose;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: grasp_picture MESH GRASPS.json OUT.png [n]".into());
    }
    let mesh = load_mesh(std::path::Path::new(&args[1]))?;
    let file: GraspFile = serde_json::from_str(&std::fs::read_to_string(&args[2])?)?;
    let n: usize = args.get(4).map_or(Ok(2), |s| s.parse())?;
    let hand = load_hand(None)?;
    let b = mesh.aabb().ok_or("empty mesh")?;
    let mut table = primitives::cuboid(Vec3::new(0.3, 0.3, 0.02));
    table.transform(&Mat4::from_translation(Vec3::new(b.center().x, b.center().y, b.min.z - 0.01)));
    // Close up: the object and 3 cm round it, so that fingertips at the surface are visible.
    // MARGIN (m, default 0.03) round the object's box.
    let margin: f32 = std::env::var("MARGIN").map_or(Ok(0.03), |s| s.parse())?;
    let (lo, hi) = (b.min - Vec3::splat(margin), b.max + Vec3::splat(margin));
    let (w, h) = (320u32, 320u32);
    let sides = [
        Vec3::new(1.0, 0.0, 0.05),
        Vec3::new(0.0, 1.0, 0.05),
        Vec3::new(-1.0, 0.0, 0.05),
        Vec3::new(0.0, 0.0, 1.0),
    ];
    let rows = n.min(file.grasps.len()) * 2;
    let mut image = vec![0u8; (w * h * 3) as usize * sides.len() * rows];
    let row_bytes = (w * 3) as usize;
    let stride = row_bytes * sides.len();
    for (gi, g) in file.grasps.iter().take(n).enumerate() {
        for (k, joints) in [&g.joints, g.pregrasp.as_ref().unwrap_or(&g.joints)].into_iter().enumerate() {
            let q = hand.config_from_map(joints)?;
            let (hm, _) = hand.mesh_at(&q, &record_pose(g))?;
            let parts = [(&mesh, [200, 170, 120]), (&table, [150, 150, 160]), (&hm, [70, 110, 200])];
            for (s, from) in sides.iter().enumerate() {
                let up = if from.z > 0.9 { Vec3::Y } else { Vec3::Z };
                let cam = Camera::framing(lo, hi, *from, up);
                let rgb = render(&parts, &cam, w, h)?;
                let r0 = (gi * 2 + k) * h as usize;
                for y in 0..h as usize {
                    let dst = (r0 + y) * stride + s * row_bytes;
                    image[dst..dst + row_bytes].copy_from_slice(&rgb[y * row_bytes..(y + 1) * row_bytes]);
                }
            }
        }
    }
    write_png(std::path::Path::new(&args[3]), &image, w * sides.len() as u32, h * rows as u32)?;
    Ok(())
}
