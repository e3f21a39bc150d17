//! Design aid for a tabletop pre-grasp posture of the DLR hand (fingertips pointing down, level):
//! `cargo run --release -p shapegrasp-hand --example tabletop_probe -- [MIN_SEP MAX_SEP]`.
//! For each tilt of the approach in the palm's x-y plane, scans the finger flexion (j1, j2; the
//! three fingers share it) and the thumb flexion for postures whose distal links point down
//! (within 20 degrees), whose other links stay 8 mm above the tip spheres, whose palm stays 35 mm
//! above them, and whose middle and thumb tips are level (within 2 mm); prints the widest ones
//! (horizontal middle-thumb tip distance at least MIN_SEP metres). Heights are along the
//! approach. Ranked by how far past the midpoint both tips can close level (nothing in reach)
//! before a joint limit ends their line: `-- [MIN_SEP] [MAX_SEP]`.

use std::path::Path;

use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_hand::collision::shape_table_gap;
use shapegrasp_hand::{CloseParams, ClosingMode, Hand, Object, Scene};

struct Option1 {
    q: (f32, f32),
    tip: Vec3,
    /// The tip where level closing (nothing in reach) ends.
    end: Vec3,
    /// Lowest point of the tip sphere.
    tip_low: f32,
    /// Lowest point of the other links of the finger.
    rest_low: f32,
    tilt: f32,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let min_sep: f32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(0.10);
    let max_sep: f32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0.20);
    let far = shapegrasp_geometry::primitives::icosphere(0.01, 2)
        .transformed(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::splat(3.0)));
    let object = Object::new(&far).unwrap();
    let scene = Scene::new(&object);
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    let dof = |n: &str| hand.dof_index(n).unwrap();
    let fingers = ["index", "middle", "ring", "thumb"];
    let finger_idx = |n: &str| hand.fingers.iter().position(|f| f.name == n).unwrap();
    let palm_links: Vec<usize> = hand.palm_links().collect();
    if args.len() == 6 {
        // `TILT_DEG FINGER_J1 FINGER_J2 THUMB_J1 THUMB_J2`: the sidecar entry of that posture.
        let v: Vec<f32> = args[1..].iter().map(|s| s.parse().unwrap()).collect();
        let phi = v[0].to_radians();
        let approach = Vec3::new(-phi.cos(), phi.sin(), 0.0);
        let mut q = hand.postures[0].q.clone();
        for fi in fingers {
            let (a, b) = if fi == "thumb" { (v[3], v[4]) } else { (v[1], v[2]) };
            q[dof(&format!("{fi}_j1"))] = a;
            q[dof(&format!("{fi}_j2"))] = b;
        }
        let poses = hand.forward(&q, &Pose::IDENTITY).unwrap();
        let tip = |n: &str| {
            let (l, p) = hand.fingers[finger_idx(n)].tip.unwrap();
            poses[l].transform_point(p)
        };
        let c = 0.5 * (tip("middle") + tip("thumb"));
        println!(
            "approach {approach:?} grasp_center {c:?} (palm frame; tips {:?} {:?})",
            tip("middle"),
            tip("thumb")
        );
        return;
    }
    let mut best: Vec<(f32, String)> = Vec::new();
    for tilt_deg in (-30..=40).step_by(2) {
        let phi = (tilt_deg as f32).to_radians();
        let approach = Vec3::new(-phi.cos(), phi.sin(), 0.0);
        let pose = hand.pose_facing_posture(Vec3::ZERO, approach, Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.0);
        let mut opts: Vec<Vec<Option1>> = vec![Vec::new(), Vec::new()];
        for (k, name) in ["middle", "thumb"].iter().enumerate() {
            let f = &hand.fingers[finger_idx(name)];
            let (tl, tp) = f.tip.unwrap();
            let radius = 0.011;
            for ia in 0..=37 {
                for ib in 0..=35 {
                    let a = -0.349 + 0.05 * ia as f32;
                    let b = 0.05 * ib as f32;
                    let mut q = hand.postures[0].q.clone();
                    for fi in fingers {
                        q[dof(&format!("{fi}_j1"))] = a;
                        q[dof(&format!("{fi}_j2"))] = b;
                    }
                    hand.clamp(&mut q);
                    if (q[dof(&format!("{name}_j1"))] - a).abs() > 1e-4 {
                        continue;
                    }
                    let poses = hand.forward(&q, &pose).unwrap();
                    let tip = poses[tl].transform_point(tp);
                    let dir = (tip - poses[tl].translation).normalize();
                    if dir.dot(Vec3::NEG_Z) < 20f32.to_radians().cos() {
                        continue;
                    }
                    let rest_low = f
                        .links
                        .iter()
                        .filter(|&&l| l != tl)
                        .flat_map(|&l| hand.links[l].shapes.iter().map(move |s| (l, s)))
                        .map(|(l, s)| shape_table_gap(s, &poses[l], 0.0))
                        .fold(f32::INFINITY, f32::min);
                    let tip_low = tip.z - radius;
                    if rest_low < tip_low + 0.008 {
                        continue;
                    }
                    let palm_low = palm_links
                        .iter()
                        .flat_map(|&l| hand.links[l].shapes.iter().map(move |s| (l, s)))
                        .map(|(l, s)| shape_table_gap(s, &poses[l], 0.0))
                        .fold(f32::INFINITY, f32::min);
                    if palm_low < tip_low + 0.035 {
                        continue;
                    }
                    let level = ClosingMode::Level { axis: approach };
                    let g =
                        hand.close_mode(&scene, &pose, &q, level, &CloseParams::default()).unwrap().unwrap();
                    let end = hand.forward(&g.q, &pose).unwrap()[tl].transform_point(tp);
                    opts[k].push(Option1 { q: (a, b), tip, end, tip_low, rest_low, tilt: tilt_deg as f32 });
                }
            }
        }
        for m in &opts[0] {
            for t in &opts[1] {
                if (m.tip_low - t.tip_low).abs() > 0.002 {
                    continue;
                }
                let flat = Vec3::new(1.0, 1.0, 0.0);
                let sep = ((m.tip - t.tip) * flat).length();
                if sep < min_sep || sep > max_sep {
                    continue;
                }
                let u = ((t.tip - m.tip) * flat).normalize();
                let (tm, tt) = ((m.end - m.tip).dot(u), (t.end - t.tip).dot(-u));
                // How far past the midpoint each tip can close level (the smaller of the two).
                let margin = tm.min(tt) - 0.5 * sep;
                best.push((
                    margin,
                    format!(
                        "margin {margin:.3} travel m {tm:.3} t {tt:.3} tilt {:>3} deg sep {:.3} fingers j1 {:.2} j2 {:.2} thumb j1 {:.2} j2 {:.2} tip_low m {:.3} t {:.3} rest m {:.3} t {:.3} tip m {:?} t {:?}",
                        m.tilt, sep, m.q.0, m.q.1, t.q.0, t.q.1, m.tip_low, t.tip_low, m.rest_low, t.rest_low, m.tip, t.tip
                    ),
                ));
            }
        }
    }
    best.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (_, s) in best.iter().take(usize::MAX) {
        println!("{s}");
    }
    println!("{} options", best.len());
}
