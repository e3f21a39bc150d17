//! Surface metrics speed: Chamfer-L1 + F-score (+ normal consistency) for 100k vs 100k points
//! (target <= 0.06 s on 2 cores).

use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{metrics, rng};

/// `n` points uniform on a sphere of `radius` with their normals.
fn sphere_points(n: usize, radius: f32, seed: u64) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut r = rng::seeded(seed);
    let normals: Vec<Vec3> = (0..n)
        .map(|_| {
            let z: f32 = r.random_range(-1.0..1.0);
            let phi: f32 = r.random_range(0.0..std::f32::consts::TAU);
            let s = (1.0 - z * z).sqrt();
            Vec3::new(s * phi.cos(), s * phi.sin(), z)
        })
        .collect();
    (normals.iter().map(|&n| n * radius).collect(), normals)
}

fn bench(c: &mut Criterion) {
    let (gt, gn) = sphere_points(100_000, 0.4, 1);
    let (pred, pn) = sphere_points(100_000, 0.41, 2);
    c.bench_function("surface_metrics_100k_vs_100k", |b| {
        b.iter(|| metrics::surface_metrics(&pred, Some(&pn), &gt, Some(&gn), 0.01).unwrap())
    });
    c.bench_function("surface_metrics_100k_vs_100k_no_normals", |b| {
        b.iter(|| metrics::surface_metrics(&pred, None, &gt, None, 0.01).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
