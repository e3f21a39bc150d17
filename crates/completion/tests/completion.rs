//! Tests of the VQDIF network, its training core and inference (tiny configuration).

use std::path::Path;

use burn::prelude::*;
use rand::RngExt;
use shapegrasp_completion::grid::{PoolPlan, SparseConvPlan, TrilinearPlan, rows_to_grid};
use shapegrasp_completion::layers::{conv3d, up_conv3d};
use shapegrasp_completion::model::bce_with_logits;
use shapegrasp_completion::train::{self, Batch, RunOptions, SamplerKind, TrainData};
use shapegrasp_completion::{
    CompletionError, CompletionModel, Example, ExampleSource, TrainConfig, Vqdif, VqdifConfig,
};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

/// Sphere of radius `r` at `c`, seen from above: the cloud covers the upper half only.
struct Spheres {
    objects: Vec<(Vec3, f32)>,
    cloud_points: usize,
    queries: usize,
}

fn random_unit(r: &mut rng::Rng) -> Vec3 {
    loop {
        let v = Vec3::new(r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
        let n = v.length();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}

impl Spheres {
    fn one() -> Self {
        Self { objects: vec![(Vec3::ZERO, 0.3)], cloud_points: 400, queries: 1024 }
    }

    fn several(n: usize) -> Self {
        let objects =
            (0..n).map(|i| (Vec3::new(0.05 * i as f32 - 0.05, 0.0, 0.0), 0.2 + 0.04 * i as f32)).collect();
        Self { objects, cloud_points: 200, queries: 256 }
    }

    fn occupied(&self, index: usize, p: Vec3) -> bool {
        let (c, r) = self.objects[index];
        (p - c).length() < r
    }
}

impl ExampleSource for Spheres {
    fn len(&self) -> usize {
        self.objects.len()
    }

    fn example(&self, index: usize, seed: u64) -> shapegrasp_completion::Result<Example> {
        let (c, radius) = self.objects[index];
        let mut r = rng::seeded(seed);
        let mut cloud = Vec::new();
        while cloud.len() < self.cloud_points {
            let d = random_unit(&mut r);
            if d.z > 0.0 {
                cloud.push(c + d * radius);
            }
        }
        let mut queries = Vec::new();
        for i in 0..self.queries {
            if i % 2 == 0 {
                queries.push(Vec3::new(
                    r.random_range(-0.5..0.5),
                    r.random_range(-0.5..0.5),
                    r.random_range(-0.5..0.5),
                ));
            } else {
                let d = random_unit(&mut r);
                queries.push(c + d * (radius + r.random_range(-0.05..0.05)));
            }
        }
        let labels = queries.iter().map(|&q| self.occupied(index, q) as u8 as f32).collect();
        Ok(Example { cloud, queries, labels })
    }
}

fn dev() -> Device {
    Device::flex()
}

fn tiny_batch(n: usize) -> Batch {
    let s = Spheres::several(n);
    let ex: Vec<Example> = (0..n).map(|i| s.example(i, 5 + i as u64).unwrap()).collect();
    Batch::new(&ex, 512, 1)
}

/// Direct trilinear interpolation with hat functions over all cells (no corner logic).
fn trilinear_direct(grid: &[f32], b: usize, c: usize, ch: usize, g: usize, p: Vec3) -> f32 {
    let u = |x: f32| ((x + 0.5) * g as f32 - 0.5).clamp(0.0, (g - 1) as f32);
    let (ux, uy, uz) = (u(p.x), u(p.y), u(p.z));
    let hat = |d: f32| (1.0 - d.abs()).max(0.0);
    let mut acc = 0.0;
    for i in 0..g {
        for j in 0..g {
            for k in 0..g {
                let w = hat(ux - i as f32) * hat(uy - j as f32) * hat(uz - k as f32);
                acc += w * grid[(((b * c + ch) * g + i) * g + j) * g + k];
            }
        }
    }
    acc
}

#[test]
fn trilinear_matches_direct_computation_and_reproduces_affine_fields() {
    let (b, c, g) = (2, 3, 5);
    let mut r = rng::seeded(3);
    let values: Vec<f32> = (0..b * c * g * g * g).map(|_| r.random_range(-1.0..1.0)).collect();
    let grid = Tensor::<5>::from_data(TensorData::new(values.clone(), [b, c, g, g, g]), &dev());
    let mut pts: Vec<Vec3> = (0..200)
        .map(|_| Vec3::new(r.random_range(-0.6..0.6), r.random_range(-0.6..0.6), r.random_range(-0.6..0.6)))
        .collect();
    pts.push(Vec3::splat(0.5)); // corner: clamps to the last cell centre
    pts.push(Vec3::splat(-0.5));
    pts.push(Vec3::new(0.1, 0.1, 0.1)); // exactly on a cell centre (g = 5)
    let batch: Vec<usize> = (0..pts.len()).map(|i| i % b).collect();
    let out = TrilinearPlan::new(&pts, &batch, g).sample(grid).into_data().try_into_vec_as::<f32>().unwrap();
    for (j, p) in pts.iter().enumerate() {
        for ch in 0..c {
            let want = trilinear_direct(&values, batch[j], c, ch, g, *p);
            let got = out[j * c + ch];
            assert!((got - want).abs() < 1e-5, "point {p:?} channel {ch}: {got} vs {want}");
        }
    }
    // An affine field sampled at cell centres is reproduced exactly inside the centre hull.
    let f = |p: Vec3| 0.3 + 2.0 * p.x - 1.5 * p.y + 0.7 * p.z;
    let mut field = vec![0f32; g * g * g];
    for i in 0..g {
        for j in 0..g {
            for k in 0..g {
                let centre = |n: usize| (n as f32 + 0.5) / g as f32 - 0.5;
                field[(i * g + j) * g + k] = f(Vec3::new(centre(i), centre(j), centre(k)));
            }
        }
    }
    let grid = Tensor::<5>::from_data(TensorData::new(field, [1, 1, g, g, g]), &dev());
    let inner: Vec<Vec3> = (0..100)
        .map(|_| Vec3::new(r.random_range(-0.4..0.4), r.random_range(-0.4..0.4), r.random_range(-0.4..0.4)))
        .collect();
    let out = TrilinearPlan::new(&inner, &vec![0; inner.len()], g)
        .sample(grid)
        .into_data()
        .try_into_vec_as::<f32>()
        .unwrap();
    for (p, v) in inner.iter().zip(out) {
        assert!((v - f(*p)).abs() < 1e-5, "{p:?}: {v} vs {}", f(*p));
    }
}

#[test]
fn scatter_mean_pools_per_cell() {
    let g = 2;
    let pts = vec![Vec3::splat(-0.3), Vec3::splat(-0.2), Vec3::splat(0.3), Vec3::new(-0.3, -0.3, 0.3)];
    let batch = vec![0, 0, 0, 1];
    let plan = PoolPlan::new(&pts, &batch, 2, g);
    let feats = Tensor::<2>::from_data(
        TensorData::new(vec![1.0f32, 10.0, 3.0, 20.0, 5.0, 7.0, 9.0, 11.0], [4, 2]),
        &dev(),
    );
    let compact = plan.mean(feats, plan.cell_tensor(&dev()));
    assert_eq!(compact.dims(), [3, 2], "three occupied cells");
    assert_eq!(plan.occupied, vec![0, 7, 9]);
    let rows = plan.dense(compact).into_data().try_into_vec_as::<f32>().unwrap();
    assert_eq!(rows.len(), 2 * 8 * 2);
    assert_eq!(&rows[0..2], &[2.0, 15.0]); // cell (0,0,0) of example 0: mean of two points
    assert_eq!(&rows[7 * 2..8 * 2], &[5.0, 7.0]); // cell (1,1,1)
    assert_eq!(&rows[(8 + 1) * 2..(8 + 2) * 2], &[9.0, 11.0]); // example 1, cell (0,0,1)
    let nonzero = rows.iter().filter(|&&x| x != 0.0).count();
    assert_eq!(nonzero, 6, "every other cell is empty");
}

/// Values of a tensor and the gradients of `sum(y * probe)`.
fn values_and_grads<const D: usize>(y: Tensor<D>, probe: &Tensor<D>) -> (Vec<f32>, burn::tensor::Gradients) {
    let values = y.clone().into_data().try_into_vec_as::<f32>().unwrap();
    (values, (y * probe.clone()).sum().backward())
}

fn grad_of<const D: usize>(t: &Tensor<D>, grads: &burn::tensor::Gradients) -> Vec<f32> {
    t.grad(grads).expect("a gradient").into_data().try_into_vec_as::<f32>().unwrap()
}

fn assert_close(a: &[f32], b: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let scale = b.iter().fold(1f32, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!((x - y).abs() <= tol * scale, "{what}[{i}]: {x} vs {y}");
    }
}

#[test]
fn sparse_convolution_equals_the_dense_one_in_value_and_gradient() {
    let ad = dev().autodiff();
    let mut r = rng::seeded(11);
    let (b, g, ci, co) = (2, 8, 3, 4);
    // Random points plus the grid's corners and faces, where the padding matters.
    let mut pts: Vec<Vec3> = (0..60)
        .map(|_| Vec3::new(r.random_range(-0.5..0.5), r.random_range(-0.5..0.5), r.random_range(-0.5..0.5)))
        .collect();
    pts.extend([Vec3::splat(-0.49), Vec3::splat(0.49), Vec3::new(0.49, -0.49, 0.0)]);
    let batch: Vec<usize> = (0..pts.len()).map(|i| i % b).collect();
    let pool = PoolPlan::new(&pts, &batch, b, g);
    let n = pool.occupied.len();
    for (k, s, p) in [(3, 2, 1), (3, 1, 1), (1, 1, 0), (2, 2, 0), (3, 2, 0)] {
        let conv = conv3d(ci, co, k, s, p, &mut r, &ad);
        let rows: Vec<f32> = (0..n * ci).map(|_| r.random_range(-1.0..1.0)).collect();
        let rows = Tensor::<2>::from_data(TensorData::new(rows, [n, ci]), &ad).require_grad();
        let sparse_plan = SparseConvPlan::new(&pool, b, g, k, s, p);
        let sparse = sparse_plan.apply(&conv, rows.clone());
        let dense = conv.forward(rows_to_grid(pool.dense(rows.clone()), b, g));
        assert_eq!(sparse.dims(), dense.dims(), "k {k} s {s} p {p}");
        let o = sparse_plan.out_resolution;
        let probe: Vec<f32> = (0..b * co * o * o * o).map(|_| r.random_range(-1.0..1.0)).collect();
        let probe = Tensor::<5>::from_data(TensorData::new(probe, [b, co, o, o, o]), &ad);
        let w = conv.weight.val();
        let (vs, gs) = values_and_grads(sparse, &probe);
        let (vd, gd) = values_and_grads(dense, &probe);
        assert_close(&vs, &vd, 1e-5, &format!("values, k {k} s {s} p {p}"));
        let what = |x: &str| format!("{x} gradient, k {k} s {s} p {p}");
        assert_close(&grad_of(&rows, &gs), &grad_of(&rows, &gd), 1e-5, &what("input"));
        assert_close(&grad_of(&w, &gs), &grad_of(&w, &gd), 1e-5, &what("weight"));
    }
}

#[test]
fn upsampled_sampling_equals_sampling_the_upsampled_grid() {
    let ad = dev().autodiff();
    let mut r = rng::seeded(12);
    let (b, h, ci, co) = (2, 4, 5, 3);
    let up = up_conv3d(ci, co, &mut r, &ad);
    let values: Vec<f32> = (0..b * ci * h * h * h).map(|_| r.random_range(-1.0..1.0)).collect();
    let coarse = Tensor::<5>::from_data(TensorData::new(values, [b, ci, h, h, h]), &ad).require_grad();
    // Queries inside, on cell centres, on the border and beyond it (clamped).
    let mut pts: Vec<Vec3> = (0..300)
        .map(|_| Vec3::new(r.random_range(-0.6..0.6), r.random_range(-0.6..0.6), r.random_range(-0.6..0.6)))
        .collect();
    pts.extend([Vec3::splat(0.5), Vec3::splat(-0.5), Vec3::new(1.0 / 16.0, 0.0, -1.0 / 16.0)]);
    let batch: Vec<usize> = (0..pts.len()).map(|i| (i / 7) % b).collect();
    let plan = TrilinearPlan::new(&pts, &batch, 2 * h);
    let fused = plan.sample_upsampled(coarse.clone(), &up);
    let reference = plan.sample(up.forward(coarse.clone()));
    assert_eq!(fused.dims(), [pts.len(), co]);
    let probe: Vec<f32> = (0..pts.len() * co).map(|_| r.random_range(-1.0..1.0)).collect();
    let probe = Tensor::<2>::from_data(TensorData::new(probe, [pts.len(), co]), &ad);
    let w = up.weight.val();
    let (vf, gf) = values_and_grads(fused, &probe);
    let (vr, gr) = values_and_grads(reference, &probe);
    assert_close(&vf, &vr, 1e-5, "values");
    assert_close(&grad_of(&coarse, &gf), &grad_of(&coarse, &gr), 1e-5, "gradient of the coarse grid");
    assert_close(&grad_of(&w, &gf), &grad_of(&w, &gr), 1e-5, "gradient of the weight");
}

#[test]
fn training_forward_equals_the_feature_grid_path() {
    // decode_logits_from_latent (training) against decode_features + decode_logits (inference),
    // and the parameter gradients of both.
    let cfg = VqdifConfig::tiny();
    let ad = dev().autodiff();
    let net = Vqdif::new(&cfg, 5, &ad);
    let batch = tiny_batch(2);
    let logits = |fused: bool| {
        let z = net.encode_continuous(&batch.points, &batch.point_batch, 2, &ad);
        let q = net.quantize(z);
        if fused {
            net.decode_logits_from_latent(q.grid, &batch.queries, &batch.query_batch)
        } else {
            net.decode_logits(net.decode_features(q.grid), &batch.queries, &batch.query_batch)
        }
    };
    let (a, b) = (logits(true), logits(false));
    let va = a.clone().into_data().try_into_vec_as::<f32>().unwrap();
    let vb = b.clone().into_data().try_into_vec_as::<f32>().unwrap();
    assert_close(&va, &vb, 1e-5, "logits");
    let grads = |l: Tensor<1>| {
        let g = l.sum().backward();
        net.param_grads(&g)
            .into_iter()
            .filter_map(|p| p.grad.map(|(norm, _)| (p.path, norm)))
            .collect::<Vec<_>>()
    };
    let (ga, gb) = (grads(a), grads(b));
    assert_eq!(ga.len(), gb.len());
    for ((pa, na), (pb, nb)) in ga.iter().zip(&gb) {
        assert_eq!(pa, pb);
        assert!((na - nb).abs() <= 1e-4 * nb.max(1.0), "{pa}: gradient norm {na} vs {nb}");
    }
}

#[test]
fn block_shapes_and_gradients_reach_every_trainable_parameter() {
    let cfg = VqdifConfig::tiny();
    let ad = dev().autodiff();
    let net = Vqdif::new(&cfg, 1, &ad);
    let batch = tiny_batch(2);
    let z = net.encode_continuous(&batch.points, &batch.point_batch, 2, &ad);
    assert_eq!(z.dims(), [2, cfg.code_dim, 4, 4, 4]);
    let q = net.quantize(z);
    assert_eq!(q.grid.dims(), [2, cfg.code_dim, 4, 4, 4]);
    assert_eq!(q.indices.dims(), [2 * 64]);
    let f = net.decode_features(q.grid);
    assert_eq!(f.dims(), [2, cfg.decoder_feature_dim(), 8, 8, 8]);
    let logits = net.decode_logits(f, &batch.queries, &batch.query_batch);
    assert_eq!(logits.dims(), [batch.queries.len()]);
    // BCE only: the encoder receives gradient solely through the straight-through estimator.
    let labels = Tensor::<1>::from_data(TensorData::new(batch.labels.clone(), [batch.labels.len()]), &ad);
    let loss = bce_with_logits(logits, labels).mean();
    let grads = loss.backward();
    let report = net.param_grads(&grads);
    let mut trainable = 0;
    for p in &report {
        if p.path.starts_with("vq.") {
            assert!(!p.trainable && p.grad.is_none(), "{}: codebook must not be trained by gradient", p.path);
            continue;
        }
        trainable += 1;
        let (norm, finite) = p.grad.unwrap_or_else(|| panic!("{}: no gradient", p.path));
        assert!(finite && norm > 0.0, "{}: gradient norm {norm}, finite {finite}", p.path);
    }
    assert!(report.iter().any(|p| p.path.starts_with("pointnet.fc_pos")));
    assert!(trainable > 30, "only {trainable} trainable tensors");
}

#[test]
fn quantiser_picks_nearest_codes_and_ema_moves_them() {
    let cfg = VqdifConfig::tiny();
    let mut net = Vqdif::new(&cfg, 2, &dev());
    let k = cfg.codebook_size;
    let d = cfg.code_dim;
    let mut r = rng::seeded(9);
    // Unit rows, as `Vqdif::quantize` feeds the quantiser.
    let mut z: Vec<f32> = (0..40 * d).map(|_| r.random_range(-0.1..0.1)).collect();
    for row in z.chunks_mut(d) {
        let n = row.iter().map(|v| v * v).sum::<f32>().sqrt();
        row.iter_mut().for_each(|v| *v /= n);
    }
    let zt = Tensor::<2>::from_data(TensorData::new(z.clone(), [40, d]), &dev());
    let idx = net.vq.nearest(zt).into_data().try_into_vec_as::<i64>().unwrap();
    let codes = net.vq.codebook.val().into_data().try_into_vec_as::<f32>().unwrap();
    let dist = |row: usize, code: usize| -> f32 {
        (0..d).map(|j| (z[row * d + j] - codes[code * d + j]).powi(2)).sum()
    };
    for (row, &i) in idx.iter().enumerate() {
        let best = (0..k).map(|c| dist(row, c)).fold(f32::INFINITY, f32::min);
        assert!(dist(row, i as usize) <= best + 1e-6, "row {row}: not the nearest code");
    }
    // EMA: a used code moves towards the mean of its vectors.
    // EMA: a used code turns towards the mean direction of its vectors (codes stay unit).
    let used = idx[0] as usize;
    let members: Vec<usize> = (0..40).filter(|&r| idx[r] as usize == used).collect();
    let mean: Vec<f32> = (0..d).map(|j| members.iter().map(|&m| z[m * d + j]).sum::<f32>()).collect();
    let cos = |c: &[f32]| {
        let dot: f32 = c.iter().zip(&mean).map(|(a, b)| a * b).sum();
        dot / (c.iter().map(|v| v * v).sum::<f32>().sqrt() * mean.iter().map(|v| v * v).sum::<f32>().sqrt())
    };
    let before = cos(&codes[used * d..(used + 1) * d]);
    net.vq.ema_update(&z, &idx, &mut rng::seeded(1));
    let after_codes = net.vq.codebook.val().into_data().try_into_vec_as::<f32>().unwrap();
    let after = &after_codes[used * d..(used + 1) * d];
    assert!(cos(after) > before, "code did not turn towards its members ({before} -> {})", cos(after));
    let n: f32 = after.iter().map(|v| v * v).sum::<f32>().sqrt();
    assert!((n - 1.0).abs() < 1e-4, "code norm {n}");
    // Dead codes (usage decayed below the threshold) are restarted on batch vectors.
    let mut restarted = 0;
    for _ in 0..60 {
        restarted += net.vq.ema_update(&z, &idx, &mut rng::seeded(2));
    }
    let unused = (0..k).filter(|c| !idx.contains(&(*c as i64))).count();
    assert!(unused > 0 && restarted >= unused, "{restarted} restarts for {unused} unused codes");
    let codes = net.vq.codebook.val().into_data().try_into_vec_as::<f32>().unwrap();
    assert!(codes.iter().all(|x| x.is_finite()));
}

fn iou(model: &CompletionModel, src: &Spheres, seed: u64) -> f32 {
    let ex = src.example(0, seed).unwrap();
    let latent = model.encode(&ex.cloud).unwrap();
    let p = model.decode(&latent, &ex.queries).unwrap();
    let (mut i, mut u) = (0, 0);
    for (prob, l) in p.iter().zip(&ex.labels) {
        let (a, b) = (*prob > 0.5, *l > 0.5);
        i += (a && b) as usize;
        u += (a || b) as usize;
    }
    i as f32 / u as f32
}

#[test]
fn overfits_one_partially_seen_sphere() {
    let cfg = VqdifConfig::tiny();
    let ad = dev().autodiff();
    let src = Spheres::one();
    let mut net = Vqdif::new(&cfg, 4, &ad);
    let mut optim = burn::optim::AdamWConfig::new().with_weight_decay(0.01).init();
    let steps = 400;
    let mut last = 0.0;
    for s in 0..steps {
        let ex = [src.example(0, 100 + s).unwrap()];
        let batch = Batch::new(&ex, cfg.max_points, s);
        let (n, r) = train::train_step(net, &mut optim, 2e-3, &cfg, &batch, s, &ad);
        net = n;
        last = r.loss;
    }
    let model = CompletionModel::new(cfg, net, &dev());
    let v = iou(&model, &src, 7);
    println!("IoU {v} after {steps} steps (last loss {last})");
    assert!(v > 0.9, "IoU {v} after {steps} steps (last loss {last})");
}

/// Regression test for codebook collapse: with a codebook initialised far from the encoder
/// outputs, every latent cell picked the same code and the decoder's output did not depend on the
/// input at all. After a few steps on two spheres of different size, the two latents must use
/// several codes and decode differently where the spheres differ.
#[test]
fn latent_depends_on_the_input_after_training() {
    let cfg = VqdifConfig::tiny();
    let ad = dev().autodiff();
    let src =
        Spheres { objects: vec![(Vec3::ZERO, 0.15), (Vec3::ZERO, 0.4)], cloud_points: 300, queries: 512 };
    let mut net = Vqdif::new(&cfg, 3, &ad);
    let mut optim = burn::optim::AdamWConfig::new().with_weight_decay(0.01).init();
    for s in 0..150u64 {
        let ex = [src.example(0, 2 * s).unwrap(), src.example(1, 2 * s + 1).unwrap()];
        let batch = Batch::new(&ex, cfg.max_points, s);
        net = train::train_step(net, &mut optim, 2e-3, &cfg, &batch, s, &ad).0;
    }
    let model = CompletionModel::new(cfg, net, &dev());
    let (a, b) = (src.example(0, 999).unwrap(), src.example(1, 999).unwrap());
    let (la, lb) = (model.encode(&a.cloud).unwrap(), model.encode(&b.cloud).unwrap());
    let distinct = |c: &[i64]| {
        let mut v = c.to_vec();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    let (da, db) = (distinct(&la.codes), distinct(&lb.codes));
    assert!(da.max(db) > 1, "collapsed codebook: {da} and {db} distinct codes");
    assert_ne!(la.codes, lb.codes);
    {
        let net = model.net();
        let feat = |c: &[Vec3]| {
            let z = net.encode_continuous(c, &vec![0; c.len()], 1, &dev());
            let zv = z.clone().into_data().try_into_vec_as::<f32>().unwrap();
            let q = net.quantize(z);
            let qv = q.grid.clone().into_data().try_into_vec_as::<f32>().unwrap();
            let f = net.decode_features(q.grid).into_data().try_into_vec_as::<f32>().unwrap();
            (zv, qv, f)
        };
        let (za, qa, fa) = feat(&a.cloud);
        let (zb, qb, fb) = feat(&b.cloud);
        let d =
            |x: &[f32], y: &[f32]| x.iter().zip(y).map(|(p, q)| (p - q).abs()).sum::<f32>() / x.len() as f32;
        let m = |x: &[f32]| x.iter().map(|v| v.abs()).sum::<f32>() / x.len() as f32;
        println!("z diff {} (|z| {}), q diff {} (|q| {})", d(&za, &zb), m(&za), d(&qa, &qb), m(&qa));
        // The decoder's features must carry the input, not only its biases.
        assert!(d(&fa, &fb) > 0.05 * m(&fa), "features differ by {} of {}", d(&fa, &fb), m(&fa));
    }
    // A point between the two radii: inside the large sphere only.
    let p = [Vec3::new(0.28, 0.0, 0.0)];
    let (pa, pb) = (model.decode(&la, &p).unwrap()[0], model.decode(&lb, &p).unwrap()[0]);
    assert!(pb - pa > 0.05, "small sphere {pa}, large sphere {pb} at r = 0.28");
}

/// The host decoder (the inference path) computes the network's own decoder function: a random
/// tiny model and the shipped `cpu` model, on points inside, on the faces of and outside the
/// unit cube (where interpolation clamps).
#[test]
fn host_decoder_matches_the_network() {
    let tiny = VqdifConfig::tiny();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/completion-cpu");
    let models = [
        CompletionModel::new(tiny.clone(), Vqdif::new(&tiny, 11, &dev()), &dev()),
        CompletionModel::load(&shipped).expect("shipped model"),
    ];
    let mut r = rng::seeded(4);
    let mut pts: Vec<Vec3> = (0..3000).map(|_| random_unit(&mut r) * 0.6 * r.random::<f32>()).collect();
    pts.extend([Vec3::splat(-0.5), Vec3::splat(0.5), Vec3::new(0.5, -0.5, 0.0), Vec3::splat(0.7)]);
    let src = Spheres::one();
    let ex = src.example(0, 3).unwrap();
    for m in &models {
        let latent = m.encode(&ex.cloud).unwrap();
        let (fast, reference) = (m.decode(&latent, &pts).unwrap(), m.decode_network(&latent, &pts).unwrap());
        let worst = fast.iter().zip(&reference).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "host and tensor decoders differ by {worst}");
        let spread =
            reference.iter().fold(0.0f32, |a, &b| a.max(b)) - reference.iter().fold(1.0f32, |a, &b| a.min(b));
        assert!(spread > 1e-3, "degenerate decoder output (spread {spread})");
    }
}

#[test]
fn save_then_load_gives_identical_outputs_and_bad_files_give_errors() {
    let cfg = VqdifConfig::tiny();
    let model = CompletionModel::new(cfg.clone(), Vqdif::new(&cfg, 5, &dev()), &dev());
    let dir = tempfile::tempdir().unwrap();
    let mdir = dir.path().join("model");
    model.save(&mdir).unwrap();
    let loaded = CompletionModel::load(&mdir).unwrap();
    let src = Spheres::one();
    let ex = src.example(0, 1).unwrap();
    let a = model.decode(&model.encode(&ex.cloud).unwrap(), &ex.queries).unwrap();
    let la = loaded.encode(&ex.cloud).unwrap();
    let b = loaded.decode(&la, &ex.queries).unwrap();
    assert_eq!(a, b);
    assert_eq!(model.encode(&ex.cloud).unwrap().codes, la.codes);

    // Bad inputs.
    assert!(matches!(model.encode(&[]), Err(CompletionError::Input(_))));
    let mut nan = ex.cloud.clone();
    nan[3].y = f32::NAN;
    let e = model.encode(&nan).unwrap_err();
    assert!(e.to_string().contains("point 3"), "{e}");
    assert!(model.decode(&la, &[Vec3::new(0.0, f32::INFINITY, 0.0)]).is_err());

    // Missing and corrupt files.
    let missing = CompletionModel::load(&dir.path().join("nothing")).unwrap_err();
    assert!(matches!(missing, CompletionError::Missing { .. }), "{missing}");
    assert!(missing.to_string().contains("config.json"));
    std::fs::write(mdir.join("model.bpk"), b"not weights").unwrap();
    let corrupt = CompletionModel::load(&mdir).unwrap_err();
    assert!(
        matches!(corrupt, CompletionError::Corrupt { .. }) && corrupt.to_string().contains("model.bpk"),
        "{corrupt}"
    );
    std::fs::remove_file(mdir.join("model.bpk")).unwrap();
    assert!(matches!(CompletionModel::load(&mdir), Err(CompletionError::Missing { .. })));
    std::fs::write(mdir.join("config.json"), b"{\"grid_resolution\": 8").unwrap();
    assert!(matches!(CompletionModel::load(&mdir), Err(CompletionError::Corrupt { .. })));
    // Weights of another architecture.
    let other = VqdifConfig { mlp_width: 24, ..cfg.clone() };
    CompletionModel::new(other, Vqdif::new(&VqdifConfig { mlp_width: 24, ..cfg.clone() }, 0, &dev()), &dev())
        .save(&dir.path().join("other"))
        .unwrap();
    std::fs::copy(dir.path().join("other/model.bpk"), mdir.join("model.bpk")).unwrap();
    model.save(&dir.path().join("m2")).unwrap();
    std::fs::copy(dir.path().join("m2/config.json"), mdir.join("config.json")).unwrap();
    let wrong = CompletionModel::load(&mdir).unwrap_err();
    assert!(matches!(wrong, CompletionError::Corrupt { .. }), "{wrong}");
}

fn run(out: &Path, epochs: usize, resume: bool, sampler: SamplerKind) -> train::TrainOutcome {
    let cfg = VqdifConfig::tiny();
    let tcfg = TrainConfig {
        learning_rate: 1e-3,
        batch_size: 2,
        max_epochs: epochs,
        steps_per_epoch: Some(2),
        seed: 21,
        sampler,
        plateau_patience: 0,
        ..TrainConfig::default()
    };
    let opts = RunOptions { resume, init_from: None };
    train::train(
        &cfg,
        &tcfg,
        TrainData { train: &Spheres::several(3), val: &Spheres::several(2) },
        out,
        &opts,
        &dev(),
        &mut |_| {},
    )
    .unwrap()
}

fn checkpoint_params(out: &Path, epoch: usize) -> Vec<(String, Vec<f32>)> {
    let dir = out.join(format!("checkpoint/epoch-{epoch:04}"));
    let cfg = VqdifConfig::tiny();
    shapegrasp_completion::store::load_module(Vqdif::new(&cfg, 0, &dev()), &dir.join("model.bpk"))
        .unwrap()
        .param_values()
}

#[test]
fn resume_reproduces_the_uninterrupted_run() {
    for sampler in [SamplerKind::Uniform, SamplerKind::Importance] {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let full = run(&a, 3, false, sampler);
        run(&b, 2, false, sampler);
        assert!(b.join("checkpoint/epoch-0002").is_dir() && !b.join("checkpoint/epoch-0001").exists());
        // Starting again over an existing run is refused; resuming continues it.
        let cfg = VqdifConfig::tiny();
        let again = train::train(
            &cfg,
            &TrainConfig::default(),
            TrainData { train: &Spheres::several(3), val: &Spheres::several(2) },
            &b,
            &RunOptions::default(),
            &dev(),
            &mut |_| {},
        );
        assert!(matches!(again, Err(CompletionError::Config(_))));
        let resumed = run(&b, 3, true, sampler);
        assert_eq!(full.state.epoch, 3);
        assert_eq!(resumed.state.step, full.state.step);
        assert_eq!(resumed.state.scheduler, full.state.scheduler);
        assert_eq!(resumed.state.sampler, full.state.sampler);
        println!("history {:?}", full.state.history);
        // The JSON log holds decimal numbers (last digit may differ); weights must match exactly.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(1.0);
        for (x, y) in full.state.history.iter().zip(&resumed.state.history) {
            assert_eq!(x.epoch, y.epoch);
            assert!(close(x.train_loss, y.train_loss) && close(x.val_loss, y.val_loss), "{x:?} vs {y:?}");
            assert!(close(x.val_iou, y.val_iou) && x.lr == y.lr, "{x:?} vs {y:?}");
        }
        let (pa, pb) = (checkpoint_params(&a, 3), checkpoint_params(&b, 3));
        assert_eq!(pa.len(), pb.len());
        for ((na, va), (nb, vb)) in pa.iter().zip(&pb) {
            assert_eq!(na, nb);
            assert_eq!(va, vb, "{na} differs after resume ({sampler:?})");
        }
        let log = std::fs::read_to_string(b.join("metrics.jsonl")).unwrap();
        assert_eq!(log.lines().count(), 3);
        let first: serde_json::Value = serde_json::from_str(log.lines().next().unwrap()).unwrap();
        for key in ["epoch", "train_loss", "val_loss", "val_iou", "lr", "time_s"] {
            assert!(first.get(key).is_some(), "metrics line lacks {key}");
        }
        // The best model of the run loads for inference.
        CompletionModel::load(&b).unwrap();
    }
}

#[test]
fn bad_training_inputs_give_errors() {
    struct Bad;
    impl ExampleSource for Bad {
        fn len(&self) -> usize {
            1
        }
        fn example(&self, _index: usize, _seed: u64) -> shapegrasp_completion::Result<Example> {
            Ok(Example { cloud: vec![Vec3::ZERO], queries: vec![Vec3::ZERO; 3], labels: vec![1.0] })
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let e = train::train(
        &VqdifConfig::tiny(),
        &TrainConfig { max_epochs: 1, ..TrainConfig::default() },
        TrainData { train: &Bad, val: &Bad },
        dir.path(),
        &RunOptions::default(),
        &dev(),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("1 labels for 3 queries"), "{e}");
    let e = train::train(
        &VqdifConfig::tiny(),
        &TrainConfig::default(),
        TrainData { train: &Bad, val: &Bad },
        &dir.path().join("r"),
        &RunOptions { resume: true, init_from: None },
        &dev(),
        &mut |_| {},
    )
    .unwrap_err();
    assert!(matches!(e, CompletionError::Missing { .. }), "{e}");
    let bad_cfg = VqdifConfig { grid_resolution: 12, ..VqdifConfig::tiny() };
    assert!(bad_cfg.validate().is_err());
}

#[test]
fn config_files_match_presets() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/completion");
    for name in ["paper", "cpu", "tiny"] {
        let cfg = VqdifConfig::load(&root.join(format!("{name}.json"))).unwrap();
        assert_eq!(Some(cfg), VqdifConfig::preset(name), "{name}.json differs from the preset");
    }
    let counts: Vec<usize> = ["tiny", "cpu", "paper"]
        .iter()
        .map(|n| shapegrasp_completion::num_params(&Vqdif::new(&VqdifConfig::preset(n).unwrap(), 0, &dev())))
        .collect();
    println!("parameters: tiny {}, cpu {}, paper {}", counts[0], counts[1], counts[2]);
    assert!(counts[0] < 100_000 && counts[1] < 2_000_000, "{counts:?}");
    assert!((15_000_000..19_000_000).contains(&counts[2]), "paper should have ~17M: {counts:?}");
}

/// Writes the NaN `ff ff ff 7f` over the first stored copy of `value` in `path` (a parameter's
/// bytes, so the corruption lands in tensor data, not in the header).
fn poison(path: &Path, value: f32) {
    let mut bytes = std::fs::read(path).unwrap();
    let needle = value.to_le_bytes();
    let at = bytes.windows(4).position(|w| w == needle).expect("parameter bytes in the file");
    bytes[at..at + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]);
    std::fs::write(path, bytes).unwrap();
}

/// Issue 19, item 4: four bytes `ff ff ff 7f` in a copy of `model.bpk` gave a constant occupancy
/// of 0.498 and exit 0. With the sha256 recorded in `meta.json` the file is refused by its
/// checksum; without a record (older directories) by the finite-value check of every tensor.
#[test]
fn corrupt_weights_are_refused_by_checksum_and_by_value() {
    let cfg = VqdifConfig::tiny();
    let model = CompletionModel::new(cfg.clone(), Vqdif::new(&cfg, 7, &dev()), &dev());
    let dir = tempfile::tempdir().unwrap();
    let mdir = dir.path().join("m");
    model.save(&mdir).unwrap();
    let (weights, config) = (mdir.join("model.bpk"), mdir.join("meta.json"));
    let recorded = shapegrasp_completion::store::recorded_sha256(&config).unwrap();
    assert_eq!(
        recorded.get("model.bpk"),
        Some(&shapegrasp_completion::store::file_sha256(&weights).unwrap())
    );
    let (name, values) =
        model.net().param_values().into_iter().find(|(_, v)| v.iter().any(|x| *x != 0.0)).unwrap();
    let value = *values.iter().find(|x| **x != 0.0).unwrap();
    poison(&weights, value);
    let e = CompletionModel::load(&mdir).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: sha256 ", weights.display())), "{e}");
    assert!(
        e.contains(&format!("recorded in {}: the file is corrupt or was replaced", config.display())),
        "{e}"
    );
    // The same file in a directory without a checksum record (made before them).
    std::fs::remove_file(&config).unwrap();
    let e = CompletionModel::load(&mdir).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: parameter `", weights.display())), "{e}");
    assert!(e.contains("holds 1 non-finite values (NaN or infinity)"), "{name}: {e}");
}

/// The shipped weights carry their sha256 and load under the check.
#[test]
fn shipped_completion_weights_match_their_recorded_sha256() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/completion-cpu");
    let recorded = shapegrasp_completion::store::recorded_sha256(&dir.join("meta.json")).unwrap();
    let actual = shapegrasp_completion::store::file_sha256(&dir.join("model.bpk")).unwrap();
    assert_eq!(recorded.get("model.bpk"), Some(&actual));
    assert_eq!(actual, "2063e3f252e68e2ac08d3a8e1fbb8a920b63ed02fabcd70acb825feae8c63831");
    assert!(CompletionModel::load(&dir).is_ok());
}
