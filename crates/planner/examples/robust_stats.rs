//! Why planned grasps fail the pose-uncertainty check, over a folder of meshes standing on a
//! table (procedural objects from `shapegrasp objects`): per shift, the first failing rule, and
//! how many grasps would pass under looser central-contact radii.
//! `cargo run --release -p shapegrasp-planner --example robust_stats -- DIR [HAND] [N] [CHAINS]`.

use std::path::PathBuf;

use shapegrasp_geometry::io::load_mesh;
use shapegrasp_hand::{CloseParams, Hand};
use shapegrasp_planner::plan::{PlanParams, Planner, RobustnessParams};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(args.get(1).map_or("/tmp/o", |s| s.as_str()));
    let hand =
        Hand::load(&PathBuf::from(args.get(2).map_or("hands/dlr_hand2", |s| s.as_str()))).expect("hand");
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let chains: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(24);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("mesh folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "ply" || x == "obj" || x == "stl" || x == "off"))
        .collect();
    files.sort();
    let rp = RobustnessParams::default();
    let radii = [0.01f32];
    // Rows: default radius, then the looser ones. Counters per shift axis (x, y, z).
    let mut shifts = 0usize;
    let (mut not_freed, mut missed, mut off_center, mut joints_only, mut passed) = (0, 0, 0, 0, 0);
    let mut per_axis_pass = [0usize; 3];
    let mut robust_at = vec![0usize; radii.len()];
    let mut robust_no_joint = 0usize;
    let mut grasps_total = 0usize;
    let (mut missed_swept, mut missed_posture) = (0usize, [0usize; 2]);
    let mut grasps_posture = [0usize; 2];
    let mut hist = [0usize; 7];
    for f in &files {
        let Ok(mesh) = load_mesh(f) else { continue };
        let table = mesh.aabb().map(|b| b.min.z);
        for (ri, &r) in radii.iter().enumerate() {
            let params = PlanParams {
                num_grasps: n,
                chains,
                close: CloseParams { central_radius: r, ..CloseParams::default() },
                ..PlanParams::default()
            };
            let planner = Planner::new(&hand, &mesh, table, params).unwrap();
            let (grasps, _) = planner.plan(0).unwrap();
            for g in &grasps {
                let checks = planner.robustness_checks(&g.closed, &rp).unwrap();
                if checks.iter().all(|c| c.passed(&rp)) {
                    robust_at[ri] += 1;
                }
                if ri > 0 {
                    continue;
                }
                grasps_total += 1;
                grasps_posture[g.posture.min(1)] += 1;
                hist[checks.iter().filter(|c| c.passed(&rp)).count()] += 1;
                if checks.iter().all(|c| c.freed && c.lost_fingers.is_empty()) {
                    robust_no_joint += 1;
                }
                for (i, c) in checks.iter().enumerate() {
                    shifts += 1;
                    if c.passed(&rp) {
                        passed += 1;
                        per_axis_pass[i / 2] += 1;
                    } else if !c.freed {
                        not_freed += 1;
                    } else if c.lost_fingers.iter().any(|&f| !c.touching[f]) {
                        missed += 1;
                        // Did the missing finger close to its limits (swept past the object) or
                        // stop early (on the table)?
                        let f = *c.lost_fingers.iter().find(|&&f| !c.touching[f]).unwrap();
                        let at_limit = hand.fingers[f].closing.iter().all(|&(d, v)| {
                            if v > 0.0 {
                                c.q[d] >= hand.dofs[d].upper - 1e-4
                            } else {
                                c.q[d] <= hand.dofs[d].lower + 1e-4
                            }
                        });
                        if at_limit {
                            missed_swept += 1;
                        }
                        missed_posture[g.posture.min(1)] += 1;
                    } else if !c.lost_fingers.is_empty() {
                        off_center += 1;
                    } else {
                        joints_only += 1;
                    }
                }
            }
        }
        eprintln!("{}: done", f.display());
    }
    println!("grasps {grasps_total}, shifts {shifts}: passed {passed}");
    println!(
        "  first failing rule: not freed {not_freed}, a finger no longer touches {missed}, touches only off its central points {off_center}, joint change >= 23 deg only {joints_only}"
    );
    println!(
        "  passes per axis (of {} each): x {} y {} z {}",
        grasps_total * 2,
        per_axis_pass[0],
        per_axis_pass[1],
        per_axis_pass[2]
    );
    println!("  shifts passed per grasp (0..6): {hist:?}");
    println!(
        "  no longer touching: {missed_swept} closed to the joint limits (swept past the object), {} stopped early (table); by posture open/extra {missed_posture:?} of grasps {grasps_posture:?}",
        missed - missed_swept
    );
    println!("  robust without the joint rule: {robust_no_joint}");
    for (r, k) in radii.iter().zip(&robust_at) {
        println!("  central_radius {:.0} mm: {k} robust grasps (re-planned)", r * 1e3);
    }
}
