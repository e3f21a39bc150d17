//! Where a training step of the `cpu` configuration spends its time, layer by layer: forward +
//! backward of every convolution at its real shape (batch 8), and the two layers at the full
//! `32^3` resolution both ways: dense (burn's convolutions) and as the network computes them
//! (the sparse first convolution, [`SparseConvPlan`]; the last transposed convolution evaluated
//! at the sampled cells only, [`TrilinearPlan::sample_upsampled`]). Prints medians of a few runs.
//!
//! Run: `cargo run --release -p shapegrasp-completion --example layers [-- RUNS]`

use std::time::Instant;

use burn::prelude::*;
use burn::tensor::Distribution;
use rand::RngExt;
use shapegrasp_completion::Device;
use shapegrasp_completion::grid::{PoolPlan, SparseConvPlan, TrilinearPlan, rows_to_grid};
use shapegrasp_completion::layers::{conv3d, up_conv3d};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

fn median(mut t: Vec<f64>) -> f64 {
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Times `f` (which returns its forward and backward seconds): one warm-up, then `runs`.
fn time<F: FnMut() -> (f64, f64)>(name: &str, runs: usize, mut f: F) -> (f64, f64) {
    f();
    let (mut fw, mut bw) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        let (a, b) = f();
        fw.push(a);
        bw.push(b);
    }
    let (a, b) = (median(fw), median(bw));
    println!("{name:<56} forward {:7.1} ms  backward {:7.1} ms", a * 1e3, b * 1e3);
    (a, b)
}

/// Forward (synchronised by reading the sum back) and backward seconds of `y = f()`.
fn fwd_bwd<const D: usize>(f: impl FnOnce() -> Tensor<D>) -> (f64, f64) {
    let t0 = Instant::now();
    let l = f().sum();
    let _ = l.clone().into_data();
    let fw = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let _ = l.backward();
    (fw, t1.elapsed().as_secs_f64())
}

/// `n` points on the upper half of a sphere of radius 0.35 (one view's worth of surface).
fn half_sphere(seed: u64, n: usize) -> Vec<Vec3> {
    let mut r = rng::seeded(seed);
    (0..n)
        .map(|_| {
            loop {
                let v =
                    Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(0.0..1.0));
                if v.length() > 1e-3 && v.length() <= 1.0 {
                    break v.normalize() * 0.35;
                }
            }
        })
        .collect()
}

fn main() {
    let runs: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(5);
    let ad = Device::flex().autodiff();
    let mut r = rng::seeded(0);
    let (b, g) = (8, 32);
    println!("cpu configuration, batch {b}, grid {g}^3");

    // The first convolution (16 -> 32, kernel 3, stride 2) of the pooled cloud.
    let points: Vec<Vec3> = (0..b).flat_map(|i| half_sphere(i as u64, 2048)).collect();
    let batch: Vec<usize> = (0..b).flat_map(|i| std::iter::repeat_n(i, 2048)).collect();
    let pool = PoolPlan::new(&points, &batch, b, g);
    println!(
        "occupied cells: {} of {} ({:.1} %)",
        pool.occupied.len(),
        pool.num_cells,
        100.0 * pool.occupied.len() as f64 / pool.num_cells as f64
    );
    let first = conv3d(16, 32, 3, 2, 1, &mut r, &ad);
    let rows = || Tensor::<2>::random([pool.occupied.len(), 16], Distribution::Default, &ad).require_grad();
    time("first conv 16->32 k3 s2, dense grid (burn)", runs, || {
        let x = rows();
        fwd_bwd(|| first.forward(rows_to_grid(pool.dense(x), b, g)))
    });
    let sparse = SparseConvPlan::new(&pool, b, g, 3, 2, 1);
    let t_first = time("first conv 16->32 k3 s2, occupied cells (SparseConvPlan)", runs, || {
        let x = rows();
        fwd_bwd(|| sparse.apply(&first, x))
    });

    // The other convolutions: (name, c_in, c_out, kernel, stride, padding, resolution, count).
    let convs = [
        ("down 32->64 k3 s2 at 16^3", 32, 64, 3, 2, 1, 16, 1),
        ("pre-quant 64->64 k1 at 8^3", 64, 64, 1, 1, 0, 8, 1),
        ("64->64 k3 at 8^3 (post-quant, U-Net)", 64, 64, 3, 1, 1, 8, 4),
        ("U-Net bottleneck 64->128 k3 at 4^3", 64, 128, 3, 1, 1, 4, 1),
        ("U-Net up block 128->64 k3 at 8^3", 128, 64, 3, 1, 1, 8, 1),
    ];
    let mut total = t_first;
    for (name, ci, co, k, s, p, res, count) in convs {
        let conv = conv3d(ci, co, k, s, p, &mut r, &ad);
        let t = time(&format!("{name} (x{count})"), runs, || {
            let x = Tensor::<5>::random([b, ci, res, res, res], Distribution::Default, &ad).require_grad();
            fwd_bwd(|| conv.forward(x))
        });
        total = (total.0 + t.0 * count as f64, total.1 + t.1 * count as f64);
    }
    for (name, ci, co, res) in
        [("up-conv 128->64 4^3->8^3", 128, 64, 4), ("up-conv 64->32 8^3->16^3", 64, 32, 8)]
    {
        let up = up_conv3d(ci, co, &mut r, &ad);
        let t = time(name, runs, || {
            let x = Tensor::<5>::random([b, ci, res, res, res], Distribution::Default, &ad).require_grad();
            fwd_bwd(|| up.forward(x))
        });
        total = (total.0 + t.0, total.1 + t.1);
    }

    // The last transposed convolution (32 -> 16, 16^3 -> 32^3) and the trilinear sampling of its
    // output at 2048 queries per example.
    let queries: Vec<Vec3> = (0..b * 2048)
        .map(|_| Vec3::new(r.random_range(-0.5..0.5), r.random_range(-0.5..0.5), r.random_range(-0.5..0.5)))
        .collect();
    let qbatch: Vec<usize> = (0..b).flat_map(|i| std::iter::repeat_n(i, 2048)).collect();
    let plan = TrilinearPlan::new(&queries, &qbatch, g);
    let up = up_conv3d(32, 16, &mut r, &ad);
    let coarse =
        || Tensor::<5>::random([b, 32, g / 2, g / 2, g / 2], Distribution::Default, &ad).require_grad();
    time("last up-conv 32->16 to 32^3 + sampling (burn)", runs, || {
        let x = coarse();
        fwd_bwd(|| plan.sample(up.forward(x)))
    });
    let t = time("last up-conv + sampling at the queries (sample_upsampled)", runs, || {
        let x = coarse();
        fwd_bwd(|| plan.sample_upsampled(x, &up))
    });
    total = (total.0 + t.0, total.1 + t.1);
    println!(
        "{:<56} forward {:7.1} ms  backward {:7.1} ms",
        "all convolutions as the network computes them",
        total.0 * 1e3,
        total.1 * 1e3
    );
}
