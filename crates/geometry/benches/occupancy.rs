//! Occupancy speed: 100k uniform points (box padded by 10 %) against a 16k-triangle YCB mesh.
//!
//! Mesh: the first of assets/ycb/*.ply, else ../shared/assets/ycb_16k_ply/002_master_chef_can.ply
//! (or $SHAPEGRASP_SHARED), else an icosphere of 20,480 triangles. Run with
//! `cargo bench -p shapegrasp-geometry --bench occupancy -- --warm-up-time 1 --measurement-time 3`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::occupancy::{Occupancy, OccupancyOptions};
use shapegrasp_geometry::{Mesh, primitives};
use std::hint::black_box;

fn bench_mesh() -> (String, Mesh) {
    let local = common::repo_root().join("assets/ycb");
    let mut candidates: Vec<_> = std::fs::read_dir(&local)
        .map(|rd| {
            rd.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "ply")).collect()
        })
        .unwrap_or_default();
    candidates.sort();
    if let Some(s) = common::shared_dir() {
        candidates.push(s.join("assets/ycb_16k_ply/002_master_chef_can.ply"));
    }
    for p in candidates {
        if let Ok(m) = common::read_ply(&p) {
            return (p.file_stem().unwrap().to_string_lossy().into(), m);
        }
    }
    eprintln!("no YCB mesh found: using an icosphere of 20,480 triangles");
    ("icosphere".into(), primitives::icosphere(0.1, 5))
}

fn occupancy(c: &mut Criterion) {
    let (name, mesh) = bench_mesh();
    let points = common::reference_points(&mesh, 100_000, 7, 0.1);
    let occ = Occupancy::new(&mesh).unwrap();
    let plain =
        Occupancy::with_options(&mesh, OccupancyOptions { grid_resolution: Some(0), ..Default::default() })
            .unwrap();
    eprintln!("{name}: {} faces, closed {}", mesh.faces.len(), occ.is_closed());
    let mut g = c.benchmark_group("occupancy");
    g.sample_size(10);
    g.bench_function(format!("build_{name}"), |b| b.iter(|| Occupancy::new(black_box(&mesh)).unwrap()));
    g.bench_function(format!("contains_100k_{name}"), |b| b.iter(|| occ.contains(black_box(&points))));
    g.bench_function(format!("build_and_contains_100k_{name}"), |b| {
        b.iter(|| Occupancy::new(black_box(&mesh)).unwrap().contains(black_box(&points)))
    });
    g.bench_function(format!("contains_100k_no_grid_{name}"), |b| {
        b.iter(|| plain.contains(black_box(&points)))
    });
    g.finish();
}

criterion_group!(benches, occupancy);
criterion_main!(benches);
