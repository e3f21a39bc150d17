//! Speed of the planner: robustness-checked grasps per second on a 16k-triangle YCB mesh with the
//! DLR hand (../shared/assets/ycb_16k_ply beside the repository; a sphere of 20k triangles when
//! it is absent). One iteration plans 10 grasps (24 chains x 13 closings, then 10 x 6 re-closings).

use std::path::PathBuf;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::primitives;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};

fn bench(c: &mut Criterion) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let hand = Hand::load(&root.join("hands/dlr_hand2")).expect("hands/dlr_hand2");
    let ycb = root.join("../shared/assets/ycb_16k_ply/005_tomato_soup_can.ply");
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
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10);
    targets = bench
}
criterion_main!(benches);
