//! Marching cubes speed: an analytic sphere field on a 128^3 grid (target <= 0.034 s on 2 cores).

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Aabb, mc};

fn sphere_field(n: usize, r: f32) -> Vec<f32> {
    let c = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
    let mut v = Vec::with_capacity(n * n * n);
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                v.push(r - Vec3::new(c(x), c(y), c(z)).length());
            }
        }
    }
    v
}

fn bench(c: &mut Criterion) {
    let bounds = Aabb { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) };
    let n = 128;
    let field = sphere_field(n, 0.8);
    c.bench_function("marching_cubes_sphere_128", |b| {
        b.iter(|| mc::marching_cubes(&field, [n; 3], bounds, 0.0).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
