//! Mesh loading (with cleaning), topology and surface sampling on a 16k-triangle YCB scan
//! (assets/ycb/014_lemon.ply). Run with
//! `cargo bench -p shapegrasp-geometry --bench mesh_io -- --warm-up-time 1 --measurement-time 3`.

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::{io, sample, topology};

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/ycb/014_lemon.ply");
    let mesh = io::load_mesh(&path).expect("assets/ycb/014_lemon.ply");
    c.bench_function("load_ply_16k_triangles", |b| b.iter(|| io::load_mesh(&path).unwrap()));
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("lemon.obj");
    io::save_mesh(&obj, &mesh).unwrap();
    c.bench_function("load_obj_16k_triangles", |b| b.iter(|| io::load_mesh(&obj).unwrap()));
    c.bench_function("edge_report_and_components_16k", |b| {
        b.iter(|| (topology::edge_report(&mesh), topology::component_count(&mesh)))
    });
    c.bench_function("sample_surface_100k_on_16k", |b| {
        b.iter(|| sample::sample_surface(&mesh, 100_000, 1).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
