//! Vector quantiser with EMA codebook updates (VQ-VAE-2 / ShapeFormer) and dead-code restart.

use burn::module::Param;
use burn::prelude::*;
use rand::RngExt;
use shapegrasp_geometry::rng::Rng;

use crate::config::VqdifConfig;

/// Codebook of `K` vectors of dimension `D`.
///
/// The codebook is not trained by the optimiser (its parameters do not require gradients): after
/// every optimiser step, [`VectorQuantizer::ema_update`] moves each code to the moving average of
/// the encoder outputs assigned to it. Codes whose moving-average usage drops below
/// `dead_code_threshold` times the mean usage are restarted on random encoder outputs of the
/// batch. Before the first update the codes are set to random encoder outputs
/// ([`VectorQuantizer::init_from_data`]). The moving
/// averages are module parameters, so they are saved and restored with the weights.
#[derive(Module, Debug)]
pub struct VectorQuantizer {
    /// Codes `[K, D]` (= `embed_sum / smoothed cluster_size`).
    pub codebook: Param<Tensor<2>>,
    /// Moving average of the number of assignments per code and step, `[K]`.
    pub cluster_size: Param<Tensor<1>>,
    /// Moving average of the sum of the vectors assigned to each code, `[K, D]`.
    pub embed_sum: Param<Tensor<2>>,
    decay: f32,
    dead_threshold: f32,
}

/// Laplace smoothing of the cluster sizes (VQ-VAE-2).
const EPS: f32 = 1e-5;

fn frozen<const D: usize>(data: TensorData, device: &Device) -> Param<Tensor<D>> {
    Param::from_data(data, device).set_require_grad(false)
}

impl VectorQuantizer {
    pub(crate) fn new(cfg: &VqdifConfig, rng: &mut Rng, device: &Device) -> Self {
        let (k, d) = (cfg.codebook_size, cfg.code_dim);
        let bound = 1.0 / k as f32;
        let codes: Vec<f32> = (0..k * d).map(|_| rng.random_range(-bound..=bound)).collect();
        Self {
            codebook: frozen(TensorData::new(codes.clone(), [k, d]), device),
            cluster_size: frozen(TensorData::new(vec![1.0f32; k], [k]), device),
            embed_sum: frozen(TensorData::new(codes, [k, d]), device),
            decay: cfg.ema_decay,
            dead_threshold: cfg.dead_code_threshold,
        }
    }

    /// Number of codes `K`.
    pub fn size(&self) -> usize {
        self.codebook.dims()[0]
    }

    /// Nearest code of every row of `z` (`[N, D]`): `[N]`.
    pub fn nearest(&self, z: Tensor<2>) -> Tensor<1, Int> {
        let e = self.codebook.val().detach();
        let [n, _] = z.dims();
        let z = z.detach();
        // ||z - e||^2 = ||z||^2 - 2 z.e + ||e||^2; ||z||^2 is constant per row.
        let e2 = e.clone().square().sum_dim(1).reshape([1, self.size()]);
        let dist = e2 - z.matmul(e.transpose()).mul_scalar(2.0);
        dist.argmin(1).reshape([n])
    }

    /// Quantises rows `z` (`[N, D]`): straight-through quantised rows `z + sg(e - z)`, code
    /// indices `[N]` and the commitment loss `mean ||z - sg(e)||^2` (`[1]`).
    pub fn forward(&self, z: Tensor<2>) -> (Tensor<2>, Tensor<1, Int>, Tensor<1>) {
        let indices = self.nearest(z.clone());
        let q = self.codebook.val().detach().select(0, indices.clone());
        let commitment = (z.clone() - q.clone()).square().mean();
        let st = z.clone() + (q - z).detach();
        (st, indices, commitment)
    }

    /// Whether the codebook is still in its initial state (no EMA update yet): every cluster
    /// size is exactly the initial 1.0.
    pub fn is_fresh(&self) -> bool {
        self.cluster_size
            .val()
            .into_data()
            .try_into_vec_as::<f32>()
            .map(|cs| cs.iter().all(|&c| c == 1.0))
            .unwrap_or(false)
    }

    /// Data-dependent initialisation: every code becomes a distinct random row of `z` (`[N, D]`
    /// host data; rows are reused only when `N < K`). Without it the codebook starts far from
    /// the encoder outputs and nearly all of them pick the same code (codebook collapse), so the
    /// latent carries no information.
    pub fn init_from_data(&mut self, z: &[f32], rng: &mut Rng) {
        let (k, d) = (self.size(), self.codebook.dims()[1]);
        let n = z.len() / d;
        if n == 0 {
            return;
        }
        let rows: Vec<usize> = if n >= k {
            rand::seq::index::sample(rng, n, k).into_vec()
        } else {
            (0..k).map(|_| rng.random_range(0..n)).collect()
        };
        let mut codes = vec![0f32; k * d];
        for (i, &r) in rows.iter().enumerate() {
            codes[i * d..(i + 1) * d].copy_from_slice(&z[r * d..(r + 1) * d]);
        }
        let device = self.codebook.device();
        let ids = (self.codebook.id, self.embed_sum.id);
        let t = || Tensor::<2>::from_data(TensorData::new(codes.clone(), [k, d]), &device);
        self.codebook = Param::initialized(ids.0, t()).set_require_grad(false);
        self.embed_sum = Param::initialized(ids.1, t()).set_require_grad(false);
    }

    /// Codes of the given indices `[N]`: `[N, D]`.
    pub fn lookup(&self, indices: Tensor<1, Int>) -> Tensor<2> {
        self.codebook.val().detach().select(0, indices)
    }

    /// EMA update of the codebook from one batch: encoder outputs `z` (`[N, D]`, row-major host
    /// data) and their code indices. Restarts dead codes on random rows of `z` drawn from `rng`.
    /// Returns the number of restarted codes.
    pub fn ema_update(&mut self, z: &[f32], indices: &[i64], rng: &mut Rng) -> usize {
        let k = self.size();
        let d = self.codebook.dims()[1];
        let n = indices.len();
        debug_assert_eq!(z.len(), n * d);
        let device = self.codebook.device();
        let mut cs =
            self.cluster_size.val().into_data().try_into_vec_as::<f32>().unwrap_or_else(|_| vec![1.0; k]);
        let mut es =
            self.embed_sum.val().into_data().try_into_vec_as::<f32>().unwrap_or_else(|_| vec![0.0; k * d]);
        let mut count = vec![0f32; k];
        let mut sum = vec![0f32; k * d];
        for (row, &i) in indices.iter().enumerate() {
            let i = i as usize;
            count[i] += 1.0;
            for (s, v) in sum[i * d..(i + 1) * d].iter_mut().zip(&z[row * d..(row + 1) * d]) {
                *s += v;
            }
        }
        let a = self.decay;
        for i in 0..k {
            cs[i] = a * cs[i] + (1.0 - a) * count[i];
        }
        for (e, s) in es.iter_mut().zip(&sum) {
            *e = a * *e + (1.0 - a) * s;
        }
        let mut restarted = 0;
        let mean_usage = n as f32 / k as f32;
        if n > 0 {
            for i in 0..k {
                if cs[i] < self.dead_threshold * mean_usage {
                    let row = rng.random_range(0..n);
                    es[i * d..(i + 1) * d].copy_from_slice(&z[row * d..(row + 1) * d]);
                    cs[i] = 1.0;
                    restarted += 1;
                }
            }
        }
        let total: f32 = cs.iter().sum();
        let mut codes = vec![0f32; k * d];
        for i in 0..k {
            let smoothed = (cs[i] + EPS) / (total + k as f32 * EPS) * total;
            for j in 0..d {
                codes[i * d + j] = es[i * d + j] / smoothed;
            }
            // The encoder rows are unit vectors (see `Vqdif::quantize`): so are the codes.
            let c = &mut codes[i * d..(i + 1) * d];
            let n = c.iter().map(|v| v * v).sum::<f32>().sqrt();
            if n > 1e-12 {
                c.iter_mut().for_each(|v| *v /= n);
            }
        }
        let ids = (self.codebook.id, self.cluster_size.id, self.embed_sum.id);
        self.codebook = Param::initialized(ids.0, Tensor::from_data(TensorData::new(codes, [k, d]), &device))
            .set_require_grad(false);
        self.cluster_size = Param::initialized(ids.1, Tensor::from_data(TensorData::new(cs, [k]), &device))
            .set_require_grad(false);
        self.embed_sum = Param::initialized(ids.2, Tensor::from_data(TensorData::new(es, [k, d]), &device))
            .set_require_grad(false);
        restarted
    }
}
