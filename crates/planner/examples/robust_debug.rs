//! Why grasps fail the robustness check: plans on a mesh (or a 6 x 6 x 12 cm box / a 6.6 cm x
//! 10 cm can when the argument is `box` / `can`) and prints each shift's outcome.
//! `cargo run --release -p shapegrasp-planner --example robust_debug -- box|can|MESH [N]`.

use std::path::Path;

use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner, RobustnessParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map_or("box", |s| s.as_str());
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(6);
    let mut mesh = match what {
        "box" => primitives::cuboid(Vec3::new(0.06, 0.06, 0.12)),
        "bigbox" => primitives::cuboid(Vec3::new(0.08, 0.1, 0.16)),
        "bigcan" => primitives::cylinder(0.04, 0.14, 48),
        "can" => primitives::cylinder(0.033, 0.10, 48),
        p => load_mesh(Path::new(p)).unwrap(),
    };
    let b = mesh.aabb().unwrap();
    mesh.transform(&Mat4::from_translation(Vec3::new(-b.center().x, -b.center().y, -b.min.z)));
    let hand = Hand::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    let params = PlanParams { num_grasps: n, chains: 3 * n, ..PlanParams::default() };
    let planner = Planner::new(&hand, &mesh, Some(0.0), params).unwrap();
    let (grasps, stats) = if std::env::var_os("SIDE").is_some() {
        // A side grasp at mid height, fingers closing horizontally, from several standoffs.
        let mut eval = shapegrasp_planner::quality::QualityEvaluator::new(Default::default());
        let b = mesh.aabb().unwrap();
        let mut v = Vec::new();
        for k in 0..5 {
            let target = b.center() - Vec3::X * (0.5 * b.extent().x);
            let pose = hand.pose_facing(target, Vec3::X, std::f32::consts::FRAC_PI_2, -0.01 * k as f32);
            if let Some(c) = planner.close_at(&pose).unwrap() {
                v.push(planner.score(c, &mut eval).unwrap());
            }
        }
        (v, Default::default())
    } else {
        planner.plan(0).unwrap()
    };
    println!("{} grasps, {stats:?}", grasps.len());
    let rp = RobustnessParams::default();
    for (i, g) in grasps.iter().enumerate() {
        println!("grasp {i}: eps {:.3} quality {:.3} robust {:?}", g.epsilon, g.quality, g.robust);
        for c in &g.closed.contacts {
            println!(
                "   contact {} central {} p {:.3?} n {:.2?} gap {:.4}",
                hand.links[c.link].name, c.central, c.point, c.normal, c.gap
            );
        }
        for c in planner.robustness_checks(&g.closed, &rp).unwrap() {
            println!(
                "   shift {:+.2?}: freed {} max_dq {:.1} deg ({:?}) lost {:?} touching {:?} -> {}",
                c.shift,
                c.freed,
                c.max_joint_change.to_degrees(),
                c.worst_dof.map(|d| hand.dofs[d].name.clone()),
                c.lost_fingers.iter().map(|&f| hand.fingers[f].name.clone()).collect::<Vec<_>>(),
                c.touching,
                c.passed(&rp)
            );
        }
    }
}
