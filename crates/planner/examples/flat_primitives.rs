//! Planner report over small and flat primitive objects on a table (the tuning set for the
//! tabletop postures; YCB is only reported, never tuned on):
//! `cargo run --release -p shapegrasp-planner --example flat_primitives -- [HAND] [CHAINS] [SEED]`.
//! Per object: force-closure grasps within 1 mm penetration, how many from each posture, best
//! epsilon; then the count of objects with one.

use std::path::PathBuf;

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};

fn on_table(mut m: Mesh, yaw: f32) -> Mesh {
    m.transform(&Mat4::from_rotation_z(yaw));
    let b = m.aabb().unwrap();
    m.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, -b.min.z)));
    m
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let hand =
        Hand::load(&PathBuf::from(args.get(1).map_or("hands/dlr_hand2", |s| s.as_str()))).expect("hand");
    let chains: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(24);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let c = |x: f32, y: f32, z: f32, yaw: f32| on_table(primitives::cuboid(Vec3::new(x, y, z)), yaw);
    let objects: Vec<(&str, Mesh)> = vec![
        ("cube 1.7", c(0.017, 0.017, 0.017, 0.3)),
        ("cube 2.5", c(0.025, 0.025, 0.025, 0.0)),
        ("block 3x5x2.4", c(0.03, 0.05, 0.024, 0.7)),
        ("bar 1.5x2.5x18", c(0.015, 0.025, 0.18, 0.0)),
        ("stick 1.6x2x20 flat", c(0.20, 0.02, 0.016, 0.4)),
        ("stick 1.2x3x16 flat", c(0.16, 0.03, 0.012, 1.1)),
        ("slab 1.8x7x12", c(0.12, 0.07, 0.018, 0.0)),
        ("slab 1.5x10x14", c(0.14, 0.10, 0.015, 0.5)),
        ("plank 2x4x25", c(0.25, 0.04, 0.02, 0.2)),
        ("sphere 2", on_table(primitives::icosphere(0.01, 3), 0.0)),
        ("sphere 3", on_table(primitives::icosphere(0.015, 3), 0.0)),
        ("disc 1.6x6", on_table(primitives::cylinder(0.03, 0.016, 32), 0.0)),
        ("disc 2x12", on_table(primitives::cylinder(0.06, 0.02, 48), 0.0)),
        ("rod 1.6x15 lying", {
            let mut m = primitives::cylinder(0.008, 0.15, 24);
            m.transform(&Mat4::from_rotation_y(std::f32::consts::FRAC_PI_2));
            on_table(m, 0.6)
        }),
        ("rod 2.4x12 lying", {
            let mut m = primitives::cylinder(0.012, 0.12, 24);
            m.transform(&Mat4::from_rotation_y(std::f32::consts::FRAC_PI_2));
            on_table(m, 0.0)
        }),
    ];
    let mut ok = 0;
    for (name, mesh) in &objects {
        let params = PlanParams { chains, ..PlanParams::default() };
        let (grasps, _) =
            Planner::new(&hand, mesh, Some(0.0), params).and_then(|p| p.plan(seed)).expect("plan");
        let fc: Vec<_> = grasps
            .iter()
            .filter(|g| {
                g.epsilon > 0.0 && g.closed.penetration.object <= 1e-3 && g.closed.penetration.table <= 1e-3
            })
            .collect();
        let mut per = vec![0; hand.postures.len()];
        for g in &fc {
            per[g.posture] += 1;
        }
        if !fc.is_empty() {
            ok += 1;
        }
        println!(
            "{name:>22}: force_closure {} per posture {per:?} best_eps {:.4}",
            fc.len(),
            fc.iter().map(|g| g.epsilon).fold(0.0, f64::max)
        );
    }
    println!("objects with a force-closure grasp: {ok}/{}", objects.len());
}
