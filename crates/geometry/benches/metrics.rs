//! Surface metrics speed: Chamfer-L1 + F-score (+ normal consistency) for 100k vs 100k points
//! (target <= 0.06 s on 2 cores), and its split: index builds vs nearest-neighbour queries, for
//! the uniform grid in use (`nn::PointGrid`) and for kiddo's `ImmutableKdTree` (the structure it
//! replaced, kept here as the reference).

use criterion::{Criterion, criterion_group, criterion_main};
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::RngExt;
use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::nn::PointGrid;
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

/// Sum of nearest distances of `q` in `nn` (parallel, as the metrics query).
fn query_all(q: &[Vec3], nn: impl Fn(Vec3) -> f32 + Sync) -> f64 {
    q.par_chunks(8192).map(|c| c.iter().map(|&p| (nn(p) as f64).sqrt()).sum::<f64>()).sum()
}

fn split(c: &mut Criterion) {
    let (gt, _) = sphere_points(100_000, 0.4, 1);
    let (pred, _) = sphere_points(100_000, 0.41, 2);
    let arr = |p: &[Vec3]| p.iter().map(|v| v.to_array()).collect::<Vec<_>>();
    let (gt_a, pred_a) = (arr(&gt), arr(&pred));
    c.bench_function("split_kiddo_build_2x100k", |b| {
        b.iter(|| {
            rayon::join(
                || ImmutableKdTree::<f32, 3>::new_from_slice(&gt_a).unwrap(),
                || ImmutableKdTree::<f32, 3>::new_from_slice(&pred_a).unwrap(),
            )
        })
    });
    let (tg, tp) = (
        ImmutableKdTree::<f32, 3>::new_from_slice(&gt_a).unwrap(),
        ImmutableKdTree::<f32, 3>::new_from_slice(&pred_a).unwrap(),
    );
    // Queries in grid (cell-sorted) order for both structures, as the metrics now issue them.
    let (gg, gp) = (PointGrid::new(&gt).unwrap(), PointGrid::new(&pred).unwrap());
    let (gt_q, pred_q) = (gg.sorted().0.to_vec(), gp.sorted().0.to_vec());
    c.bench_function("split_kiddo_queries_2x100k", |b| {
        b.iter(|| {
            let k = |t: &ImmutableKdTree<f32, 3>, p: Vec3| {
                t.query(&p.to_array()).nearest_one::<SquaredEuclidean<f32>>().execute().distance
            };
            query_all(&pred_q, |p| k(&tg, p)) + query_all(&gt_q, |p| k(&tp, p))
        })
    });
    c.bench_function("split_grid_build_2x100k", |b| {
        b.iter(|| rayon::join(|| PointGrid::new(&gt).unwrap(), || PointGrid::new(&pred).unwrap()))
    });
    c.bench_function("split_grid_queries_2x100k", |b| {
        b.iter(|| query_all(&pred_q, |p| gg.nearest(p).1) + query_all(&gt_q, |p| gp.nearest(p).1))
    });
    // As the metrics query: each query hinted with the previous answer (of its chunk).
    let hinted = |q: &[Vec3], g: &PointGrid| -> f64 {
        q.par_chunks(8192)
            .map(|c| {
                let mut h = g.nearest(c[0]).0;
                c.iter()
                    .map(|&p| {
                        let (j, d) = g.nearest_hinted(p, h);
                        h = j;
                        (d as f64).sqrt()
                    })
                    .sum::<f64>()
            })
            .sum()
    };
    c.bench_function("split_grid_queries_hinted_2x100k", |b| {
        b.iter(|| hinted(&pred_q, &gg) + hinted(&gt_q, &gp))
    });
    // As the metrics query now: batched by cell.
    c.bench_function("split_grid_queries_batched_2x100k", |b| {
        b.iter(|| (gg.nearest_all(&pred).len(), gp.nearest_all(&gt).len()))
    });
}

criterion_group!(benches, bench, split);
criterion_main!(benches);
