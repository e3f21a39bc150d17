//! Benchmark (an example rather than a criterion bench: criterion's dev-dependency features
//! would force a rebuild of burn): one training step of the `cpu` configuration at batch 8
//! (2048 cloud points and 2048 queries per example), encoding one cloud, and decoding 262,144
//! query points (a 64^3 grid) from one latent. Prints the median and range of a few runs.
//!
//! Run: `cargo run --release -p shapegrasp-completion --example bench [-- CONFIG [RUNS]]`

use std::time::Instant;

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

fn report(name: &str, mut t: Vec<f64>) {
    t.sort_by(f64::total_cmp);
    println!(
        "{name}: median {:.3} s (min {:.3}, max {:.3}, {} runs)",
        t[t.len() / 2],
        t[0],
        t[t.len() - 1],
        t.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("cpu", String::as_str);
    let runs: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let cfg = VqdifConfig::preset(name).expect("config: paper, cpu or tiny");
    let device = Device::flex();
    let ad = device.clone().autodiff();
    let examples: Vec<Example> = (0..8).map(|i| sphere_example(i, 2048, 2048)).collect();
    let batch = Batch::new(&examples, cfg.max_points, 0);
    let mut net = Vqdif::new(&cfg, 0, &ad);
    println!("config {name}: {} parameters", shapegrasp_completion::num_params(&net));
    let mut optim = burn::optim::AdamWConfig::new().with_weight_decay(0.01).init();
    let mut times = Vec::new();
    for step in 0..=runs as u64 {
        let t = Instant::now();
        let (n, _) = train::train_step(net, &mut optim, 1e-4, &cfg, &batch, step, &ad);
        net = n;
        if step > 0 {
            times.push(t.elapsed().as_secs_f64()); // step 0 is warm-up
        }
    }
    report("train_step batch 8", times.clone());
    // Where a step's time goes: the forward stages of the training path (synchronised by
    // reading one value back), the backward pass, and the rest of a step (AdamW, the codebook's
    // EMA update, host transfers) as the difference to the whole step.
    let sync5 = |t: burn::tensor::Tensor<5>| t.sum().into_data();
    let (mut te, mut tq, mut td, mut tb) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for _ in 0..runs {
        let t = Instant::now();
        let z = net.encode_continuous(&batch.points, &batch.point_batch, 8, &ad);
        sync5(z.clone());
        te.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let q = net.quantize(z);
        sync5(q.grid.clone());
        tq.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let logits = net.decode_logits_from_latent(q.grid, &batch.queries, &batch.query_batch);
        let loss = logits.mean() + q.commitment;
        loss.clone().into_data();
        td.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let _ = loss.backward();
        tb.push(t.elapsed().as_secs_f64());
    }
    let med = |t: &[f64]| {
        let mut t = t.to_vec();
        t.sort_by(f64::total_cmp);
        t[t.len() / 2]
    };
    let rest = med(&times) - med(&te) - med(&tq) - med(&td) - med(&tb);
    report("  forward encoder (PointNet, sparse first conv, down convs)", te);
    report("  forward quantiser", tq);
    report("  forward decoder (U-Net, up convs, sampling at the queries, MLP)", td);
    report("  backward", tb);
    println!("  rest of the step (AdamW, codebook EMA, host transfers): {rest:.3} s");
    let model = CompletionModel::new(cfg.clone(), net, &device);
    let n = 64;
    let grid: Vec<Vec3> = (0..n * n * n)
        .map(|i| {
            let f = |k: usize| (k as f32 + 0.5) / n as f32 - 0.5;
            Vec3::new(f(i / (n * n)), f(i / n % n), f(i % n))
        })
        .collect();
    let mut enc = Vec::new();
    let mut dec = Vec::new();
    for _ in 0..runs {
        let t = Instant::now();
        let latent = model.encode(&examples[0].cloud).unwrap();
        enc.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let p = model.decode(&latent, &grid).unwrap();
        dec.push(t.elapsed().as_secs_f64());
        assert_eq!(p.len(), grid.len());
    }
    report("encode 2048 points", enc);
    report("decode 262144 points", dec);
}
