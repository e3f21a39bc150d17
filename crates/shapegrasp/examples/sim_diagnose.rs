//! Why planner grasps drop in physics: plans on every mesh of a folder (turned once at random
//! about the up axis, standing on the table, as `eval grasp --sim` does), executes the 10 best in
//! the simulator and prints one line per grasp (posture, epsilon, outcome, lift, slip, contacts)
//! and the success per posture. A development tool for the planner and the simulator; tune on
//! procedural objects (`shapegrasp objects`), never on the YCB test meshes.
//!
//! ```sh
//! cargo run --release --example sim_diagnose -- out/tune/objects [limit] [seed]
//! ```
//!
//! Environment: `SIM_SET` (settings), `SWEEP` (settings to compare on the same plans), `ONLY`
//! (object names), `SCALE_TO` (rescale to small objects), `NUM_GRASPS` (grasps planned and
//! executed, 10), `RANK` and `POOL` (the planner's ranking), `CONTACTS` (print the planner's
//! contacts), `HAND` (another hand); see the comments at each.

use std::collections::BTreeMap;

use rand::RngExt;
use shapegrasp::assets::load_hand;
use shapegrasp::eval::sim::{at_rest, turned};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::rng;
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_sensor::views::resting_pose;
use shapegrasp_sim::{Execution, Scene, SimObject, SimParams, simulate_all};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // RUST_LOG=shapegrasp_sim=debug: the simulator's contact forces per phase.
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    let args: Vec<String> = std::env::args().collect();
    let dir = args.get(1).ok_or("usage: sim_diagnose DIR [limit] [seed]")?;
    let limit: usize = args.get(2).map_or(Ok(usize::MAX), |s| s.parse())?;
    let seed: u64 = args.get(3).map_or(Ok(0), |s| s.parse())?;
    // HAND=dir: another hand (a URDF folder with its sidecar) than the shipped DLR hand.
    let hand_dir = std::env::var("HAND").ok().map(std::path::PathBuf::from);
    let hand = load_hand(hand_dir.as_deref())?;
    // SIM_SET="squeeze=0.1,friction=0.8": settings other than the defaults.
    let mut params = serde_json::to_value(SimParams::default())?;
    if let Ok(set) = std::env::var("SIM_SET") {
        for kv in set.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = kv.split_once('=').ok_or("SIM_SET: key=value")?;
            params[k] = serde_json::from_str(v)?;
        }
    }
    let params: SimParams = serde_json::from_value(params)?;
    let mut files: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "ply" || e == "obj" || e == "stl"))
        .collect();
    files.sort();
    files.truncate(limit);
    // Per posture name: (top-1 trials, top-1 lifts, all trials, all lifts).
    let mut by_posture: BTreeMap<String, [usize; 4]> = BTreeMap::new();
    let (mut top1, mut scenes) = (0, 0);
    for (oi, f) in files.iter().enumerate() {
        let name = f.file_stem().unwrap_or_default().to_string_lossy().to_string();
        // ONLY=0014,0033: just these objects (same turns and seeds as in the full run).
        if let Ok(only) = std::env::var("ONLY")
            && !only.split(',').any(|o| name.contains(o))
        {
            continue;
        }
        let mut mesh = load_mesh(f)?;
        let mut r = rng::stream(seed, oi as u64 * 1000);
        // SCALE_TO="0.015,0.035": scale each mesh so that its longest side is drawn uniformly
        // from this range (m): small objects (dice, marbles, fruit) from the procedural ones.
        if let Ok(range) = std::env::var("SCALE_TO") {
            let (lo, hi) = range.split_once(',').ok_or("SCALE_TO: lo,hi")?;
            let (lo, hi): (f32, f32) = (lo.parse()?, hi.parse()?);
            let mut draw = rng::stream(seed, 1_000_000 + oi as u64);
            let side = lo + (hi - lo) * draw.random::<f32>();
            let ext = mesh.aabb().map(|b| b.extent().max_element()).ok_or("empty mesh")?;
            mesh.transform(&shapegrasp_geometry::math::Mat4::from_scale(
                shapegrasp_geometry::math::Vec3::splat(side / ext),
            ));
        }
        let angle = r.random::<f32>() * std::f32::consts::TAU;
        let scene_seed: u64 = r.random();
        let rotated = turned(&mesh, angle)?;
        let placed = rotated.transformed(&resting_pose(&rotated, 0.0)?);
        // As `eval grasp --sim`: planned on and grasped where the object comes to rest.
        let object = SimObject::new(&placed, &name, &params)?;
        let (world, object_pose) = at_rest(&placed, &object, &params)?;
        let num_grasps = std::env::var("NUM_GRASPS").map_or(Ok(10), |s| s.parse())?;
        // RANK=epsilon, POOL=1: the planner's ranking before session 13 (the ablation).
        let rank_by = match std::env::var("RANK").as_deref() {
            Ok("epsilon") => shapegrasp_planner::plan::RankBy::Epsilon,
            _ => shapegrasp_planner::plan::RankBy::Lift,
        };
        let rerank_pool = std::env::var("POOL").map_or(Ok(2), |s| s.parse())?;
        let plan_params =
            PlanParams { num_grasps, rank_by, rerank_pool, chains: 24, ..PlanParams::default() };
        // One planner for the plan and the sharpness of its contacts (as `plan_object` does).
        let planner = Planner::new(&hand, &world, Some(0.0), plan_params)?;
        // CONTACTS=1 only: the object for the link heights (its distance grid is not free).
        let planner_object = if std::env::var("CONTACTS").is_ok() {
            Some(shapegrasp_hand::Object::new(&world)?)
        } else {
            None
        };
        let (planned, _) = planner.plan(scene_seed)?;
        let file = planner.to_file(&planned);
        let sharpness = |g: &shapegrasp_planner::plan::PlannedGrasp| {
            g.closed.contacts.iter().map(|c| planner.contact_sharpness(c.point, c.normal)).fold(0.0, f32::max)
        };
        let scene = Scene { object_pose, ..Scene::new(&object) };
        let grasps: Vec<Execution> = file
            .grasps
            .iter()
            .enumerate()
            .map(|(i, g)| Execution::from_record(&hand, g, i))
            .collect::<Result<_, _>>()?;
        // SWEEP="squeeze=0.1;squeeze=0.3": also every grasp under each of these settings, one
        // compact line per grasp and setting (plan, decomposition and rest pose shared).
        if let Ok(sweep) = std::env::var("SWEEP") {
            for set in sweep.split(';').filter(|s| !s.is_empty()) {
                let mut v = serde_json::to_value(&params)?;
                for kv in set.split(',') {
                    let (k, x) = kv.split_once('=').ok_or("SWEEP: key=value")?;
                    v[k] = serde_json::from_str(x)?;
                }
                let sp: SimParams = serde_json::from_value(v)?;
                for (i, t) in simulate_all(&hand, &scene, &grasps, &sp)?.iter().enumerate() {
                    println!(
                        "sweep {name} {:.4} {:.5} {i} {} {set} {:?} {:.3}",
                        object.mass.mass(),
                        world.aabb().map(|b| b.extent().min_element()).unwrap_or_default(),
                        hand.postures[planned[i].posture].name,
                        t.outcome,
                        t.lift
                    );
                }
            }
        }
        let trials = simulate_all(&hand, &scene, &grasps, &params)?;
        scenes += 1;
        let ext = world.aabb().map(|b| b.extent()).unwrap_or_default();
        println!(
            "{name}: {:.0}x{:.0}x{:.0} mm, {:.3} kg, {} grasps",
            ext.x * 1e3,
            ext.y * 1e3,
            ext.z * 1e3,
            object.mass.mass(),
            trials.len()
        );
        for (i, (g, t)) in planned.iter().zip(&trials).enumerate() {
            let posture = hand.postures[g.posture].name.clone();
            let e = by_posture.entry(posture.clone()).or_default();
            if i == 0 {
                e[0] += 1;
                e[1] += t.lifted() as usize;
                top1 += t.lifted() as usize;
            }
            e[2] += 1;
            e[3] += t.lifted() as usize;
            let target: Vec<String> = g.closed.q.iter().map(|v| format!("{v:.2}")).collect();
            let closed: Vec<String> = t.closed.iter().map(|v| format!("{v:.2}")).collect();
            println!(
                "  #{i} {posture:9} eps {:.3} q {:.3} lift_q {:.3} sharp {:.2} fingers {} {:?} lift {:.3} slip {:.3} moved {:.3} contacts {} \
                 startpen {:.4} backoff {:.3}\n      target [{}]\n      closed [{}]",
                g.epsilon,
                g.quality,
                g.lift,
                sharpness(g),
                g.closed.finger_contact.iter().filter(|&&c| c).count(),
                t.outcome,
                t.lift,
                t.slip,
                t.close_motion,
                t.contacts,
                t.start_penetration,
                g.closed.backoff,
                target.join(" "),
                closed.join(" "),
            );
            // CONTACTS=1: the planner's contacts of each grasp (link, point, normal, gap).
            if let Some(obj) = &planner_object {
                // Lowest point of each link above the table, open (start) and closed.
                let tz = shapegrasp_hand::collision::Scene::new(obj).with_table(0.0);
                let open = hand.forward(&g.closed.q_start, &g.closed.palm_pose)?;
                let shut = hand.forward(&g.closed.q, &g.closed.palm_pose)?;
                let heights: Vec<String> = (0..hand.links.len())
                    .filter(|&l| !hand.links[l].shapes.is_empty())
                    .map(|l| {
                        format!(
                            "{} {:.1}/{:.1}",
                            hand.links[l].name,
                            hand.link_table_gap(l, &open[l], &tz) * 1e3,
                            hand.link_table_gap(l, &shut[l], &tz) * 1e3
                        )
                    })
                    .collect();
                println!("      heights mm (open/closed): {}", heights.join(", "));
                for c in &g.closed.contacts {
                    println!(
                        "      contact {:14} p [{:.4} {:.4} {:.4}] n [{:.2} {:.2} {:.2}] gap {:.4}",
                        hand.links[c.link].name,
                        c.point.x,
                        c.point.y,
                        c.point.z,
                        c.normal.x,
                        c.normal.y,
                        c.normal.z,
                        c.gap
                    );
                }
            }
        }
    }
    println!("top-1: {top1}/{scenes}");
    for (p, e) in by_posture {
        println!("{p:10} top-1 {}/{}  all {}/{}", e[1], e[0], e[3], e[2]);
    }
    Ok(())
}
