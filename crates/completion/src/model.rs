//! The VQDIF network: local PointNet -> grid encoder -> vector quantiser -> 3-D U-Net ->
//! transposed convolutions -> trilinear sampling -> residual MLP -> occupancy logit.

use burn::nn::Linear;
use burn::nn::conv::{Conv3d, ConvTranspose3d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

use crate::config::VqdifConfig;
use crate::grid::{PoolPlan, SparseConvPlan, TrilinearPlan, grid_to_rows, rows_to_grid, sparse_conv_shape};
use crate::layers::{ConvBlock3d, ResBlockFc, avg_pool2_3d, conv3d, linear, up_conv3d};
use crate::vq::VectorQuantizer;

/// Local PointNet (ConvONet's `LocalPoolPointnet` with mean pooling): per-point residual blocks,
/// each after the first seeing its point's feature concatenated with the mean feature of its grid
/// cell; the final per-point features are averaged per cell of the `R^3` grid.
#[derive(Module, Debug)]
pub struct LocalPointNet {
    fc_pos: Linear,
    blocks: Vec<ResBlockFc>,
    fc_c: Linear,
}

impl LocalPointNet {
    fn new(cfg: &VqdifConfig, rng: &mut rng::Rng, device: &Device) -> Self {
        let h = cfg.pointnet_hidden;
        Self {
            fc_pos: linear(3, 2 * h, true, rng, device),
            blocks: (0..cfg.pointnet_blocks).map(|_| ResBlockFc::new(2 * h, h, rng, device)).collect(),
            fc_c: linear(h, cfg.feature_dim, true, rng, device),
        }
    }

    /// `points`: `[P, 3]` -> features of the occupied cells `[plan.occupied, feature_dim]`.
    pub fn forward(&self, points: Tensor<2>, plan: &PoolPlan) -> Tensor<2> {
        let cells = plan.cell_tensor(&points.device());
        let mut net = self.fc_pos.forward(points);
        for (i, block) in self.blocks.iter().enumerate() {
            if i > 0 {
                let pooled = plan.mean(net.clone(), cells.clone()).select(0, cells.clone());
                net = Tensor::cat(vec![net, pooled], 1);
            }
            net = block.forward(net);
        }
        plan.mean(self.fc_c.forward(net), cells)
    }
}

/// 3-D U-Net on the latent grid: a block of two 3x3x3 convolutions per level (one at the
/// coarsest level, the bottleneck, which keeps the `paper` network at ShapeFormer's ~17M
/// parameters), 2x average pooling down, 2x transposed convolution up with skip concatenation.
#[derive(Module, Debug)]
pub struct UNet3d {
    down_blocks: Vec<ConvBlock3d>,
    ups: Vec<ConvTranspose3d>,
    up_blocks: Vec<ConvBlock3d>,
}

impl UNet3d {
    fn new(c_in: usize, channels: &[usize], rng: &mut rng::Rng, device: &Device) -> Self {
        let mut down_blocks = Vec::new();
        let mut prev = c_in;
        for (i, &c) in channels.iter().enumerate() {
            let bottleneck = channels.len() > 1 && i + 1 == channels.len();
            down_blocks.push(ConvBlock3d::new(prev, c, !bottleneck, rng, device));
            prev = c;
        }
        let mut ups = Vec::new();
        let mut up_blocks = Vec::new();
        for i in (0..channels.len() - 1).rev() {
            ups.push(up_conv3d(channels[i + 1], channels[i], rng, device));
            up_blocks.push(ConvBlock3d::new(2 * channels[i], channels[i], true, rng, device));
        }
        Self { down_blocks, ups, up_blocks }
    }

    /// `[B, c_in, L, L, L]` -> `[B, channels[0], L, L, L]`.
    pub fn forward(&self, x: Tensor<5>) -> Tensor<5> {
        let mut skips = Vec::new();
        let mut x = x;
        for (i, block) in self.down_blocks.iter().enumerate() {
            if i > 0 {
                x = avg_pool2_3d(x);
            }
            x = block.forward(x);
            skips.push(x.clone());
        }
        skips.pop();
        for (up, block) in self.ups.iter().zip(&self.up_blocks) {
            let skip = skips.pop().expect("one skip per up level");
            x = relu(up.forward(x));
            x = block.forward(Tensor::cat(vec![x, skip], 1));
        }
        x
    }
}

/// Implicit decoder: sampled grid feature concatenated with the query point, residual MLP,
/// one occupancy logit.
#[derive(Module, Debug)]
pub struct ImplicitDecoder {
    fc_in: Linear,
    blocks: Vec<ResBlockFc>,
    fc_out: Linear,
}

impl ImplicitDecoder {
    fn new(cfg: &VqdifConfig, rng: &mut rng::Rng, device: &Device) -> Self {
        let w = cfg.mlp_width;
        Self {
            fc_in: linear(cfg.decoder_feature_dim() + 3, w, true, rng, device),
            blocks: (0..cfg.mlp_blocks).map(|_| ResBlockFc::new(w, w, rng, device)).collect(),
            fc_out: linear(w, 1, true, rng, device),
        }
    }

    /// The decoder's weights on the host (inference).
    pub(crate) fn to_host(&self) -> crate::host::HostMlp {
        crate::host::HostMlp {
            fc_in: crate::layers::host_linear(&self.fc_in),
            blocks: self.blocks.iter().map(ResBlockFc::to_host).collect(),
            fc_out: crate::layers::host_linear(&self.fc_out),
        }
    }

    /// `features`: `[Q, F]`, `points`: `[Q, 3]` -> logits `[Q]`.
    pub fn forward(&self, features: Tensor<2>, points: Tensor<2>) -> Tensor<1> {
        let mut x = self.fc_in.forward(Tensor::cat(vec![features, points], 1));
        for b in &self.blocks {
            x = b.forward(x);
        }
        let logits = self.fc_out.forward(relu(x));
        let [q, _] = logits.dims();
        logits.reshape([q])
    }
}

/// The VQDIF network.
#[derive(Module, Debug)]
pub struct Vqdif {
    pointnet: LocalPointNet,
    downs: Vec<Conv3d>,
    pre_quant: Conv3d,
    /// The vector quantiser (its codebook is updated by EMA, not by the optimiser).
    pub vq: VectorQuantizer,
    post_quant: Conv3d,
    unet: UNet3d,
    ups: Vec<ConvTranspose3d>,
    implicit: ImplicitDecoder,
    grid_resolution: usize,
    latent_resolution: usize,
}

/// Output of the quantiser on a batch.
#[derive(Debug, Clone)]
pub struct Quantized {
    /// Quantised latent grid with straight-through gradient: `[B, D, L, L, L]`.
    pub grid: Tensor<5>,
    /// Commitment loss `mean ||z - sg(e)||^2` (unweighted), `[1]`.
    pub commitment: Tensor<1>,
    /// Code index of every latent cell, `[B * L^3]`.
    pub indices: Tensor<1, Int>,
    /// Encoder outputs before quantisation, one row per latent cell: `[B * L^3, D]`.
    pub z_rows: Tensor<2>,
}

impl Vqdif {
    /// Builds a network for `cfg` with weights drawn from `seed` (deterministic).
    pub fn new(cfg: &VqdifConfig, seed: u64, device: &Device) -> Self {
        let mut rng = rng::seeded(seed);
        let pointnet = LocalPointNet::new(cfg, &mut rng, device);
        let mut downs = Vec::new();
        let mut prev = cfg.feature_dim;
        for &c in &cfg.down_channels {
            downs.push(conv3d(prev, c, 3, 2, 1, &mut rng, device));
            prev = c;
        }
        let pre_quant = conv3d(prev, cfg.code_dim, 1, 1, 0, &mut rng, device);
        let vq = VectorQuantizer::new(cfg, &mut rng, device);
        let c0 = cfg.unet_channels[0];
        let post_quant = conv3d(cfg.code_dim, c0, 3, 1, 1, &mut rng, device);
        let unet = UNet3d::new(c0, &cfg.unet_channels, &mut rng, device);
        let mut ups = Vec::new();
        let mut prev = c0;
        for &c in &cfg.up_channels {
            ups.push(up_conv3d(prev, c, &mut rng, device));
            prev = c;
        }
        let implicit = ImplicitDecoder::new(cfg, &mut rng, device);
        Self {
            pointnet,
            downs,
            pre_quant,
            vq,
            post_quant,
            unet,
            ups,
            implicit,
            grid_resolution: cfg.grid_resolution,
            latent_resolution: cfg.latent_resolution,
        }
    }

    /// Resolution `R` of the point-feature and decoded feature grids.
    pub fn grid_resolution(&self) -> usize {
        self.grid_resolution
    }

    /// Resolution `L` of the latent grid.
    pub fn latent_resolution(&self) -> usize {
        self.latent_resolution
    }

    /// Encodes clouds (point `j` belongs to example `batch[j]`, points in `[-0.5, 0.5]^3`) to the
    /// continuous latent grid `[B, D, L, L, L]` (before quantisation).
    pub fn encode_continuous(
        &self,
        points: &[Vec3],
        batch: &[usize],
        batch_size: usize,
        device: &Device,
    ) -> Tensor<5> {
        let r = self.grid_resolution;
        let plan = PoolPlan::new(points, batch, batch_size, r);
        let rows = self.pointnet.forward(points_tensor(points, device), &plan);
        // The first convolution reads the occupied cells only (the same function as the dense
        // convolution of the pooled grid, which is zero elsewhere).
        let mut remaining: &[Conv3d] = &self.downs;
        let mut x = match self.downs.first().and_then(|c| sparse_conv_shape(c).map(|shape| (c, shape))) {
            Some((first, (k, s, p))) => {
                remaining = &self.downs[1..];
                let x = SparseConvPlan::new(&plan, batch_size, r, k, s, p).apply(first, rows);
                if remaining.is_empty() { x } else { relu(x) }
            }
            None => rows_to_grid(plan.dense(rows), batch_size, r),
        };
        for (i, conv) in remaining.iter().enumerate() {
            x = conv.forward(x);
            if i + 1 < remaining.len() {
                x = relu(x);
            }
        }
        self.pre_quant.forward(x)
    }

    /// Quantises a continuous latent grid (straight-through estimator).
    pub fn quantize(&self, z: Tensor<5>) -> Quantized {
        let [b, _, l, _, _] = z.dims();
        // Rows are L2-normalised before quantisation (cosine-similarity VQ, as ViT-VQGAN): with
        // raw rows the commitment loss and the EMA codebook shrink together towards zero, the
        // quantised latent becomes ~1e-3 against the decoder's biases, and the decoder learns to
        // ignore the input. Unit rows keep the latent's scale fixed.
        let z_rows = grid_to_rows(z);
        let norm = z_rows.clone().square().sum_dim(1).add_scalar(1e-8).sqrt();
        let z_rows = z_rows / norm;
        let (q_rows, indices, commitment) = self.vq.forward(z_rows.clone());
        Quantized { grid: rows_to_grid(q_rows, b, l), commitment, indices, z_rows }
    }

    /// Decodes a (quantised) latent grid to the feature grid `[B, F, R, R, R]`.
    pub fn decode_features(&self, latent: Tensor<5>) -> Tensor<5> {
        let x = self.decode_trunk(latent);
        match self.ups.last() {
            Some(up) => up.forward(x),
            None => x,
        }
    }

    /// Everything of [`Self::decode_features`] but the last transposed convolution (with its
    /// ReLU when there is one).
    fn decode_trunk(&self, latent: Tensor<5>) -> Tensor<5> {
        let mut x = self.unet.forward(relu(self.post_quant.forward(latent)));
        for up in &self.ups[..self.ups.len().saturating_sub(1)] {
            x = relu(up.forward(x));
        }
        x
    }

    /// Occupancy logits `[Q]` of `queries` (query `j` of example `batch[j]`) straight from a
    /// (quantised) latent grid: the same function as [`Self::decode_features`] followed by
    /// [`Self::decode_logits`], without building the full-resolution feature grid (the last
    /// transposed convolution is evaluated at the sampled cells only,
    /// [`TrilinearPlan::sample_upsampled`]). What training uses.
    pub fn decode_logits_from_latent(
        &self,
        latent: Tensor<5>,
        queries: &[Vec3],
        batch: &[usize],
    ) -> Tensor<1> {
        let Some(last) = self.ups.last() else {
            return self.decode_logits(self.decode_features(latent), queries, batch);
        };
        let device = latent.device();
        let coarse = self.decode_trunk(latent);
        let plan = TrilinearPlan::new(queries, batch, self.grid_resolution);
        let sampled = plan.sample_upsampled(coarse, last);
        self.implicit.forward(sampled, points_tensor(queries, &device))
    }

    /// The implicit decoder's weights on the host (inference without tensors).
    pub(crate) fn implicit_host(&self) -> crate::host::HostMlp {
        self.implicit.to_host()
    }

    /// Occupancy logits `[Q]` of `queries` (query `j` of example `batch[j]`) from the feature grid.
    pub fn decode_logits(&self, features: Tensor<5>, queries: &[Vec3], batch: &[usize]) -> Tensor<1> {
        let device = features.device();
        let plan = TrilinearPlan::new(queries, batch, self.grid_resolution);
        let sampled = plan.sample(features);
        self.implicit.forward(sampled, points_tensor(queries, &device))
    }
}

/// `[P, 3]` tensor of points.
pub(crate) fn points_tensor(points: &[Vec3], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    Tensor::from_data(TensorData::new(flat, [points.len(), 3]), device)
}

/// Binary cross-entropy with logits per element: `max(x, 0) - x y + ln(1 + exp(-|x|))`
/// (the numerically stable form).
pub fn bce_with_logits(logits: Tensor<1>, labels: Tensor<1>) -> Tensor<1> {
    let softplus = logits.clone().abs().neg().exp().add_scalar(1.0).log();
    relu(logits.clone()) - logits * labels + softplus
}

fn path_string(path: &[String]) -> String {
    path.iter().filter(|s| !s.is_empty()).cloned().collect::<Vec<_>>().join(".")
}

fn tensor_values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().unwrap_or_default()
}

/// Gradient report of one parameter.
#[derive(Debug, Clone)]
pub struct ParamGrad {
    /// Parameter path, e.g. `pointnet.fc_pos.weight`.
    pub path: String,
    /// Whether the parameter is trained by the optimiser.
    pub trainable: bool,
    /// L2 norm of its gradient and whether all entries are finite (None: no gradient).
    pub grad: Option<(f32, bool)>,
}

impl Vqdif {
    /// Every float parameter as `(path, values)` in traversal order (for tests and tools).
    pub fn param_values(&self) -> Vec<(String, Vec<f32>)> {
        struct V {
            path: Vec<String>,
            out: Vec<(String, Vec<f32>)>,
        }
        impl burn::module::ModuleVisitor for V {
            fn enter_module(&mut self, name: &str, _container_type: &str) {
                self.path.push(name.to_string());
            }
            fn exit_module(&mut self, _name: &str, _container_type: &str) {
                self.path.pop();
            }
            fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
                self.out.push((path_string(&self.path), tensor_values(param.val())));
            }
        }
        let mut v = V { path: Vec::new(), out: Vec::new() };
        burn::module::Module::visit(self, &mut v);
        v.out
    }

    /// The gradient of every float parameter in `grads` (from `loss.backward()`).
    pub fn param_grads(&self, grads: &burn::tensor::Gradients) -> Vec<ParamGrad> {
        struct V<'a> {
            path: Vec<String>,
            grads: &'a burn::tensor::Gradients,
            out: Vec<ParamGrad>,
        }
        impl burn::module::ModuleVisitor for V<'_> {
            fn enter_module(&mut self, name: &str, _container_type: &str) {
                self.path.push(name.to_string());
            }
            fn exit_module(&mut self, _name: &str, _container_type: &str) {
                self.path.pop();
            }
            fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
                let path = path_string(&self.path);
                let t = param.val();
                let grad = t.grad(self.grads).map(|g| {
                    let v = tensor_values(g);
                    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
                    (norm, v.iter().all(|x| x.is_finite()))
                });
                self.out.push(ParamGrad { path, trainable: t.is_require_grad(), grad });
            }
        }
        let mut v = V { path: Vec::new(), grads, out: Vec::new() };
        burn::module::Module::visit(self, &mut v);
        v.out
    }
}
