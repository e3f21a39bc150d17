//! Time to sample and mesh one object (grid, marching cubes, decimation, checks).
//!
//! Run: `cargo bench -p shapegrasp-objects --bench generate -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_objects::{Category, MeshOptions, generate, object_seed};

fn bench(c: &mut Criterion) {
    let opts = MeshOptions::default();
    let mut g = c.benchmark_group("generate");
    g.sample_size(10);
    for cat in [Category::Box, Category::Bottle, Category::Mug, Category::Tool] {
        g.bench_function(cat.name(), |b| b.iter(|| generate(cat, object_seed(3, 0), &opts).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
