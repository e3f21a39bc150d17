//! Speed of the planner: robustness-checked grasps per second on a 16k-triangle YCB mesh with the
//! DLR hand (005_tomato_soup_can from ../shared/assets/ycb_16k_ply beside the repository, or
//! $SHAPEGRASP_SHARED; a sphere of 20k triangles when it is absent), on one thread.
//!
//! - `plan_10_grasps_1_thread`: one plan of 10 grasps (24 chains x 13 closings, then 10 x 6
//!   re-closings of the robustness check); grasps/s = 10 / time.
//! - `close_32_candidates_1_thread`: 32 finger closings from planner-like candidate poses
//!   (surface point, inward approach, random roll, grasp centre up to one radius inside).
//! - `robust_grasps_per_second`: the speed target (>= 20 per second per core): each
//!   element is one robustness-checked grasp = close the hand at a grasp's palm pose, epsilon
//!   with the full friction model (8 cone edges), and the 6 shifted re-closings of the
//!   robustness check; over the 8 best grasps of a plan (both postures as planned), one thread.
//!   Criterion's throughput line gives grasps/s directly.
//!
//! Run: `cargo bench -p shapegrasp-planner --bench plan -- --warm-up-time 1 --measurement-time 3`.

use std::path::PathBuf;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand::RngExt;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::sample::SurfaceSampler;
use shapegrasp_geometry::{primitives, rng};
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_planner::quality::QualityEvaluator;

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let hand = Hand::load(&root.join("hands/dlr_hand2")).expect("hands/dlr_hand2");
    let shared =
        std::env::var_os("SHAPEGRASP_SHARED").map(PathBuf::from).unwrap_or_else(|| root.join("../shared"));
    let ycb = shared.join("assets/ycb_16k_ply/005_tomato_soup_can.ply");
    let mesh = match load_mesh(&ycb) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e}: benchmarking a sphere instead");
            let mut m = primitives::icosphere(0.04, 5);
            m.transform(&Mat4::from_translation(Vec3::new(0.0, 0.0, 0.04)));
            m
        }
    };
    let table = mesh.aabb().map(|b| b.min.z);
    let planner = Planner::new(&hand, &mesh, table, PlanParams::default()).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let mut seed = 0;
    c.bench_function("plan_10_grasps_1_thread", |b| {
        b.iter(|| {
            seed += 1;
            pool.install(|| planner.plan(seed).unwrap())
        })
    });
    let sampler = SurfaceSampler::new(&mesh).unwrap();
    let mut r = rng::seeded(1);
    let radius = mesh.aabb().unwrap().extent().length() * 0.5;
    let poses: Vec<_> = (0..32)
        .map(|_| {
            let (p, n, _) = sampler.draw(&mesh, &mut r);
            let roll = std::f32::consts::TAU * r.random::<f32>();
            hand.pose_facing(p, -n, roll, -radius * r.random::<f32>())
        })
        .collect();
    c.bench_function("close_32_candidates_1_thread", |b| {
        b.iter(|| pool.install(|| poses.iter().filter(|p| planner.close_at(p).unwrap().is_some()).count()))
    });
    // Palm poses and postures of planned grasps (the pre-closing pose is the returned palm pose:
    // closing there again needs no back-off, as for a predicted grasp being verified).
    let (grasps, _) = planner.plan(1).unwrap();
    let grasps: Vec<_> = grasps.iter().take(8).map(|g| (g.closed.palm_pose, g.posture)).collect();
    assert!(!grasps.is_empty(), "the plan found no grasp to re-check");
    let mut group = c.benchmark_group("robust");
    group.throughput(Throughput::Elements(grasps.len() as u64));
    let mut eval = QualityEvaluator::new(planner.params.friction);
    group.bench_function("robust_grasps_per_second", |b| {
        b.iter(|| {
            pool.install(|| {
                let mut robust = 0;
                for (pose, posture) in &grasps {
                    let closed = planner.close_at_posture(pose, *posture).unwrap().expect("closes");
                    let g = planner.score_posture(closed, *posture, &mut eval).unwrap();
                    robust += usize::from(g.robust == Some(true));
                }
                robust
            })
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
