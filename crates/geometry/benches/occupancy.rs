//! Occupancy speed: 100k uniform points (box padded by 10 %) against a 16k-triangle YCB mesh, and
//! the query sets of one object with the default counts (800k labelled points).
//!
//! Besides criterion's wall-clock figures it prints the process CPU time per call (all threads,
//! from /proc/self/stat on Linux): on a shared, overloaded machine that is the steadier figure;
//! CPU time / cores is the wall time to expect on idle cores with perfect scaling.
//!
//! Mesh: the first of assets/ycb/*.ply, else ../shared/assets/ycb_16k_ply/002_master_chef_can.ply
//! (or $SHAPEGRASP_SHARED), else an icosphere of 20,480 triangles. Run with
//! `cargo bench -p shapegrasp-geometry --bench occupancy -- --warm-up-time 1 --measurement-time 3`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::occupancy::{Occupancy, OccupancyOptions};
use shapegrasp_geometry::queries::{QueryConfig, sample_queries_with};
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

/// User + system CPU seconds of this process (all threads), if /proc is there.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // Fields 14 and 15 of proc(5) (utime, stime) are 12 and 13 after the command name; 100 Hz ticks.
    Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
}

fn cpu_per_call<T>(name: &str, iters: usize, mut f: impl FnMut() -> T) {
    let (Some(t0), w0) = (cpu_seconds(), std::time::Instant::now()) else { return };
    for _ in 0..iters {
        black_box(f());
    }
    let (t1, wall) = (cpu_seconds().unwrap_or(t0), w0.elapsed().as_secs_f64());
    eprintln!(
        "cpu {name}: {:.4} s CPU per call over {iters} calls ({:.4} s wall per call)",
        (t1 - t0) / iters as f64,
        wall / iters as f64
    );
}

fn occupancy(c: &mut Criterion) {
    let (name, mesh) = bench_mesh();
    let points = common::reference_points(&mesh, 100_000, 7, 0.1);
    let occ = Occupancy::new(&mesh).unwrap();
    let plain =
        Occupancy::with_options(&mesh, OccupancyOptions { grid_cells: Some(0), ..Default::default() })
            .unwrap();
    eprintln!("{name}: {} faces, closed {}", mesh.faces.len(), occ.is_closed());
    cpu_per_call("build", 20, || Occupancy::new(&mesh).unwrap());
    cpu_per_call("contains_100k", 20, || occ.contains(&points));
    cpu_per_call("build_and_contains_100k", 20, || Occupancy::new(&mesh).unwrap().contains(&points));
    cpu_per_call("contains_100k_no_grid", 5, || plain.contains(&points));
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

fn queries(c: &mut Criterion) {
    let (name, mut mesh) = bench_mesh();
    mesh.normalize().unwrap();
    let cfg = QueryConfig::default();
    cpu_per_call("queries_default", 5, || {
        let occ = Occupancy::new(&mesh).unwrap();
        sample_queries_with(&mesh, &occ, &cfg, 1).unwrap()
    });
    let mut g = c.benchmark_group("queries");
    g.sample_size(10);
    g.bench_function(format!("default_counts_{name}"), |b| {
        b.iter(|| {
            let occ = Occupancy::new(black_box(&mesh)).unwrap();
            sample_queries_with(&mesh, &occ, &cfg, 1).unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, occupancy, queries);
criterion_main!(benches);
