//! Simulated lift tests per second: one planner grasp of a YCB mesh (16k triangles; the
//! procedural can when ../shared is absent) executed under the default protocol, the object's
//! collision shape prepared once (as every user of the crate does per mesh), plus the cost of
//! that preparation.
//!
//! `cargo bench -p shapegrasp-sim` (single-threaded figures: one trial runs on one core).

use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, plan_object};
use shapegrasp_sim::{Execution, Scene, SimObject, SimParams, simulate};

fn on_table(m: Mesh) -> Mesh {
    let b = m.aabb().expect("a mesh with vertices");
    let c = b.center();
    m.transformed(&Mat4::from_translation(Vec3::new(-c.x, -c.y, -b.min.z)))
}

fn meshes() -> Vec<(String, Mesh)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/assets/ycb_16k_ply");
    let names = ["005_tomato_soup_can", "065-a_cups", "008_pudding_box", "042_adjustable_wrench"];
    let mut out: Vec<(String, Mesh)> = names
        .iter()
        .filter_map(|n| {
            let p = root.join(format!("{n}.ply"));
            shapegrasp_geometry::io::load_mesh(Path::new(&p)).ok().map(|m| (n.to_string(), on_table(m)))
        })
        .collect();
    if out.is_empty() {
        eprintln!("../shared/assets/ycb_16k_ply not found: benchmarking the procedural can");
        out.push(("can".into(), on_table(shapegrasp_geometry::primitives::cylinder(0.033, 0.12, 64))));
    }
    out
}

fn bench(c: &mut Criterion) {
    let hand = Hand::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2")).unwrap();
    let p = SimParams::default();
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    for (name, mesh) in meshes() {
        let plan =
            plan_object(&mesh, Some(0.0), &hand, &PlanParams { num_grasps: 1, ..PlanParams::default() }, 1)
                .expect("planning");
        let Some(record) = plan.file.grasps.first() else {
            eprintln!("{name}: the planner found no grasp; skipped");
            continue;
        };
        let grasp = Execution::from_record(&hand, record, 0).unwrap();
        g.bench_function(format!("prepare_{name}_{}tris", mesh.faces.len()), |b| {
            b.iter(|| SimObject::new(&mesh, &name, &p).unwrap())
        });
        let object = SimObject::new(&mesh, &name, &p).unwrap();
        let scene = Scene::new(&object);
        g.bench_function(format!("lift_test_{name}_{}pieces", object.pieces), |b| {
            b.iter(|| simulate(&hand, &scene, &grasp, &p).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
