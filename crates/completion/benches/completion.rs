//! Benchmarks: one training step of the `cpu` configuration at batch 8 (2048 cloud points and
//! 2048 queries per example), and decoding 262,144 query points (a 64^3 grid) from one latent.
//!
//! Run: `cargo bench -p shapegrasp-completion --bench completion -- --warm-up-time 1 --measurement-time 3`

use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use shapegrasp_completion::train::{self, Batch};
use shapegrasp_completion::{CompletionModel, Device, Example, Vqdif, VqdifConfig};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

fn sphere_example(seed: u64, points: usize, queries: usize) -> Example {
    let mut r = rng::seeded(seed);
    let mut unit = || loop {
        let v = Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
        if v.length() > 1e-3 && v.length() <= 1.0 {
            return v.normalize();
        }
    };
    let cloud: Vec<Vec3> = (0..points).map(|_| unit() * 0.35).collect();
    let queries: Vec<Vec3> = (0..queries).map(|_| unit() * 0.5).collect();
    let labels = queries.iter().map(|q| (q.length() < 0.35) as u8 as f32).collect();
    Example { cloud, queries, labels }
}

fn bench(c: &mut Criterion) {
    let cfg = VqdifConfig::cpu();
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let examples: Vec<Example> = (0..8).map(|i| sphere_example(i, 2048, 2048)).collect();
    let batch = Batch::new(&examples, cfg.max_points, 0);
    let mut net = Some(Vqdif::new(&cfg, 0, &ad));
    let mut optim = burn::optim::AdamWConfig::new().with_weight_decay(0.01).init();
    let mut g = c.benchmark_group("completion");
    g.sample_size(10);
    let mut step = 0;
    g.bench_function("train_step_cpu_b8", |b| {
        b.iter(|| {
            let (n, r) = train::train_step(net.take().unwrap(), &mut optim, 1e-4, &cfg, &batch, step, &ad);
            step += 1;
            net = Some(n);
            r.loss
        })
    });
    let model = CompletionModel::new(cfg.clone(), net.take().unwrap(), &device);
    let latent = model.encode(&examples[0].cloud).unwrap();
    let n = 64;
    let grid: Vec<Vec3> = (0..n * n * n)
        .map(|i| {
            let f = |k: usize| (k as f32 + 0.5) / n as f32 - 0.5;
            Vec3::new(f(i / (n * n)), f(i / n % n), f(i % n))
        })
        .collect();
    g.bench_function("encode_cpu", |b| b.iter(|| model.encode(&examples[0].cloud).unwrap().codes.len()));
    g.bench_function("decode_262144_cpu", |b| b.iter(|| model.decode(&latent, &grid).unwrap().len()));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
