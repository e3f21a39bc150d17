//! Building blocks with deterministic initialisation.
//!
//! burn's initialisers draw from a process-wide generator (`Device::seed` is global), which makes
//! weights depend on what else runs in the process (parallel tests, other models). The layers
//! here are built from the project's seeded generator instead, so a model is a pure function of
//! its configuration and seed. Weights are uniform in `+-1/sqrt(fan_in)` (PyTorch's default),
//! biases start at zero.

use burn::module::Param;
use burn::nn::conv::{Conv3d, ConvTranspose3d};
use burn::nn::{Linear, PaddingConfig3d};
use burn::prelude::*;
use burn::tensor::activation::relu;
use rand::RngExt;
use shapegrasp_geometry::rng::Rng;

/// A parameter of `shape` with entries uniform in `+-bound`.
pub(crate) fn uniform_param<const D: usize>(
    shape: [usize; D],
    bound: f32,
    rng: &mut Rng,
    device: &Device,
) -> Param<Tensor<D>> {
    let n: usize = shape.iter().product();
    let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..=bound)).collect();
    Param::from_data(TensorData::new(values, shape), device)
}

fn zeros_param(n: usize, device: &Device) -> Param<Tensor<1>> {
    Param::from_data(TensorData::new(vec![0.0f32; n], [n]), device)
}

/// He (Kaiming) uniform bound for a layer followed by ReLU: weight variance `2 / fan_in`
/// keeps the activation variance constant through the layer. The PyTorch default
/// (`1 / sqrt(fan_in)`, variance `1 / (3 fan_in)`) shrinks the signal about 2.4x per
/// conv + ReLU; without normalisation layers the cpu config's decoder features were ~1e-2 of
/// the query coordinates, and the implicit decoder learned to ignore them.
fn he_bound(fan_in: usize) -> f32 {
    (6.0 / fan_in as f32).sqrt()
}

/// A fully connected layer `d_in -> d_out` (weights `[d_in, d_out]`), He-initialised.
pub fn linear(d_in: usize, d_out: usize, bias: bool, rng: &mut Rng, device: &Device) -> Linear {
    let bound = he_bound(d_in);
    Linear {
        weight: uniform_param([d_in, d_out], bound, rng, device),
        bias: bias.then(|| zeros_param(d_out, device)),
    }
}

/// A linear layer's weights on the host (`[d_in, d_out]` row-major and the bias).
pub(crate) fn host_linear(l: &Linear) -> crate::host::HostLinear {
    let [d_in, d_out] = l.weight.val().dims();
    let values = |t: Tensor<1>| t.into_data().iter::<f32>().collect::<Vec<_>>();
    crate::host::HostLinear {
        d_in,
        d_out,
        w: l.weight.val().into_data().iter::<f32>().collect(),
        b: l.bias.as_ref().map(|b| values(b.val())),
    }
}

/// A Conv3d `c_in -> c_out` with a cubic kernel `k`, stride `s` and symmetric padding `p`.
pub fn conv3d(
    c_in: usize,
    c_out: usize,
    k: usize,
    s: usize,
    p: usize,
    rng: &mut Rng,
    device: &Device,
) -> Conv3d {
    let bound = he_bound(c_in * k * k * k);
    Conv3d {
        weight: uniform_param([c_out, c_in, k, k, k], bound, rng, device),
        bias: Some(zeros_param(c_out, device)),
        stride: [s; 3],
        kernel_size: [k; 3],
        dilation: [1; 3],
        groups: 1,
        padding: PaddingConfig3d::Explicit(p, p, p),
    }
}

/// A ConvTranspose3d `c_in -> c_out` with kernel 2 and stride 2 (doubles the resolution).
pub fn up_conv3d(c_in: usize, c_out: usize, rng: &mut Rng, device: &Device) -> ConvTranspose3d {
    // Stride 2 with a 2^3 kernel: every output voxel sees one kernel tap per input channel.
    let bound = he_bound(c_in);
    ConvTranspose3d {
        weight: uniform_param([c_in, c_out, 2, 2, 2], bound, rng, device),
        bias: Some(zeros_param(c_out, device)),
        stride: [2; 3],
        kernel_size: [2; 3],
        dilation: [1; 3],
        groups: 1,
        padding: [0; 3],
        padding_out: [0; 3],
        channels: [c_in, c_out],
    }
}

/// Residual fully connected block (ConvONet's `ResnetBlockFC`):
/// `y = shortcut(x) + fc1(relu(fc0(relu(x))))`, hidden width `min(d_in, d_out)`.
#[derive(Module, Debug)]
pub struct ResBlockFc {
    fc0: Linear,
    fc1: Linear,
    shortcut: Option<Linear>,
}

impl ResBlockFc {
    pub(crate) fn new(d_in: usize, d_out: usize, rng: &mut Rng, device: &Device) -> Self {
        let h = d_in.min(d_out);
        Self {
            fc0: linear(d_in, h, true, rng, device),
            fc1: linear(h, d_out, true, rng, device),
            shortcut: (d_in != d_out).then(|| linear(d_in, d_out, false, rng, device)),
        }
    }

    /// The block's weights on the host (inference).
    pub(crate) fn to_host(&self) -> crate::host::HostResBlock {
        crate::host::HostResBlock {
            fc0: host_linear(&self.fc0),
            fc1: host_linear(&self.fc1),
            shortcut: self.shortcut.as_ref().map(host_linear),
        }
    }

    /// `x`: `[N, d_in]` -> `[N, d_out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        let dx = self.fc1.forward(relu(self.fc0.forward(relu(x.clone()))));
        let xs = match &self.shortcut {
            Some(s) => s.forward(x),
            None => x,
        };
        xs + dx
    }
}

/// One or two 3x3x3 convolutions with ReLU (resolution kept).
#[derive(Module, Debug)]
pub struct ConvBlock3d {
    c0: Conv3d,
    c1: Option<Conv3d>,
}

impl ConvBlock3d {
    pub(crate) fn new(c_in: usize, c_out: usize, two: bool, rng: &mut Rng, device: &Device) -> Self {
        let c0 = conv3d(c_in, c_out, 3, 1, 1, rng, device);
        Self { c0, c1: two.then(|| conv3d(c_out, c_out, 3, 1, 1, rng, device)) }
    }

    /// `[B, c_in, G, G, G]` -> `[B, c_out, G, G, G]`.
    pub fn forward(&self, x: Tensor<5>) -> Tensor<5> {
        let x = relu(self.c0.forward(x));
        match &self.c1 {
            Some(c) => relu(c.forward(x)),
            None => x,
        }
    }
}

/// 2x2x2 average pooling with stride 2 (burn has no 3-D pooling): a reshape that splits each
/// axis into (G/2, 2) and a mean over the three size-2 axes.
pub fn avg_pool2_3d(x: Tensor<5>) -> Tensor<5> {
    let [b, c, d, h, w] = x.dims();
    let y: Tensor<8> = x.reshape([b, c, d / 2, 2, h / 2, 2, w / 2, 2]);
    y.mean_dim(7).mean_dim(5).mean_dim(3).reshape([b, c, d / 2, h / 2, w / 2])
}
