//! Planner report over a folder of meshes (the YCB test objects):
//! `cargo run --release -p shapegrasp-planner --example ycb_report -- DIR [HAND] [N] [CHAINS] [MAX_OBJECTS] [SEED]`.
//! Per object: grasps found, force-closure grasps (epsilon > 0), robust grasps, worst hand-object
//! and hand-table penetration of the returned grasps, seconds; then the force-closure rate (share
//! of objects with at least one force-closure grasp within 1 mm penetration).

use std::path::PathBuf;
use std::time::Instant;

use shapegrasp_geometry::io::load_mesh;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(args.get(1).map_or("../shared/assets/ycb_16k_ply", |s| s.as_str()));
    let hand =
        Hand::load(&PathBuf::from(args.get(2).map_or("hands/dlr_hand2", |s| s.as_str()))).expect("hand");
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let chains: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(24);
    let max: usize = args.get(5).and_then(|s| s.parse().ok()).unwrap_or(usize::MAX);
    let seed: u64 = args.get(6).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("mesh folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ply" || x == "obj" || x == "stl" || x == "off"))
        .collect();
    files.sort();
    files.truncate(max);
    let (mut ok, mut total) = (0, 0);
    for f in &files {
        total += 1;
        let name = f.file_stem().unwrap().to_string_lossy();
        let mesh = match load_mesh(f) {
            Ok(m) => m,
            Err(e) => {
                println!("{name}: error {e}");
                continue;
            }
        };
        let table = mesh.aabb().map(|b| b.min.z);
        let params = PlanParams { num_grasps: n, chains, ..PlanParams::default() };
        let t = Instant::now();
        let res = Planner::new(&hand, &mesh, table, params).and_then(|p| p.plan(seed));
        let (grasps, stats) = match res {
            Ok(r) => r,
            Err(e) => {
                println!("{name}: error {e}");
                continue;
            }
        };
        let fc: Vec<_> = grasps
            .iter()
            .filter(|g| {
                g.epsilon > 0.0 && g.closed.penetration.object <= 1e-3 && g.closed.penetration.table <= 1e-3
            })
            .collect();
        let pen_obj = grasps.iter().map(|g| g.closed.penetration.object).fold(0.0f32, f32::max);
        let pen_tab = grasps.iter().map(|g| g.closed.penetration.table).fold(0.0f32, f32::max);
        let robust = grasps.iter().filter(|g| g.robust == Some(true)).count();
        let extra = fc.iter().filter(|g| g.posture > 0).count();
        if !fc.is_empty() {
            ok += 1;
        }
        println!(
            "{name}: grasps {} force_closure {} (extra posture {extra}) robust {robust} best_eps {:.4} pen_obj_mm {:.2} pen_table_mm {:.2} evals {} fc_states {} s {:.1}",
            grasps.len(),
            fc.len(),
            grasps.iter().map(|g| g.epsilon).fold(0.0, f64::max),
            pen_obj * 1e3,
            pen_tab * 1e3,
            stats.evaluations,
            stats.force_closure_states,
            t.elapsed().as_secs_f32()
        );
    }
    println!(
        "objects with a force-closure grasp: {ok}/{total} ({:.1} %)",
        100.0 * ok as f64 / total.max(1) as f64
    );
}
