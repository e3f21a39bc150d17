//! The two networks: the 3-D CNN grid encoder, stage 1's autoregressive pose model and stage 2's
//! multi-head joint model, with their losses.

use burn::nn::Linear;
use burn::nn::conv::Conv3d;
use burn::prelude::*;
use burn::tensor::activation::{log_softmax, relu, softmax};
use rand::RngExt;
use shapegrasp_completion::layers::{conv3d, linear};
use shapegrasp_geometry::rng;

use crate::config::GraspNetConfig;
use crate::grid::OccupancyGrid;
use crate::pose::{self, COMPONENTS, RelPose};

/// 3-D CNN encoder of occupancy grids: stride-2 3x3x3 convolutions, flatten, linear to the
/// embedding (all with ReLU).
#[derive(Module, Debug)]
pub struct GridEncoder {
    convs: Vec<Conv3d>,
    fc: Linear,
}

impl GridEncoder {
    fn new(cfg: &GraspNetConfig, rng: &mut rng::Rng, device: &Device) -> Self {
        let mut convs = Vec::new();
        let mut prev = 1;
        for &c in &cfg.encoder_channels {
            convs.push(conv3d(prev, c, 3, 2, 1, rng, device));
            prev = c;
        }
        let g = cfg.encoder_output_resolution();
        Self { convs, fc: linear(prev * g * g * g, cfg.embedding, true, rng, device) }
    }

    /// `grids`: `[B, 1, R, R, R]` -> embeddings `[B, E]`.
    pub fn forward(&self, grids: Tensor<5>) -> Tensor<2> {
        let mut x = grids;
        for c in &self.convs {
            x = relu(c.forward(x));
        }
        let [b, c, g, _, _] = x.dims();
        relu(self.fc.forward(x.reshape([b, c * g * g * g])))
    }
}

/// `[B, 1, R, R, R]` tensor of grids (values shifted to `[-0.5, 0.5]`).
pub fn grids_tensor(grids: &[&OccupancyGrid], device: &Device) -> Tensor<5> {
    let r = grids.first().map_or(0, |g| g.resolution);
    let flat: Vec<f32> = grids.iter().flat_map(|g| g.values.iter().map(|v| v - 0.5)).collect();
    Tensor::from_data(TensorData::new(flat, [grids.len(), 1, r, r, r]), device)
}

fn int_tensor(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

fn float_tensor<const D: usize>(v: Vec<f32>, shape: [usize; D], device: &Device) -> Tensor<D> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// One autoregressive head: `p(h_i | h_<i, o)` as logits over the bins of component `i`.
#[derive(Module, Debug)]
pub struct ArHead {
    emb: Linear,
    prev: Option<Linear>,
    hidden: Linear,
    out: Linear,
}

impl ArHead {
    /// Logits `[M, bins]` from the embedding rows `[M, E]` and the previous components' features
    /// `[M, i * F]` (None for the first head).
    fn forward(&self, emb_proj: Tensor<2>, prev: Option<Tensor<2>>) -> Tensor<2> {
        let mut h = emb_proj;
        if let (Some(l), Some(p)) = (&self.prev, prev) {
            h = h + l.forward(p);
        }
        let h = relu(self.hidden.forward(relu(h)));
        self.out.forward(h)
    }
}

/// Stage 1: `p(h | o) = prod_i p(h_i | h_<i, o)` over the six binned pose components of
/// [`crate::pose`], each head conditioned on the grid embedding and on the features of the
/// previous components.
#[derive(Module, Debug)]
pub struct PoseModel {
    encoder: GridEncoder,
    heads: Vec<ArHead>,
}

impl PoseModel {
    /// A network for `cfg` with weights drawn from `seed`.
    pub fn new(cfg: &GraspNetConfig, seed: u64, device: &Device) -> Self {
        let mut rng = rng::seeded(seed);
        let encoder = GridEncoder::new(cfg, &mut rng, device);
        let fc = pose::features_per_component(cfg.fourier);
        let h = cfg.pose_hidden;
        let heads = (0..COMPONENTS)
            .map(|i| ArHead {
                emb: linear(cfg.embedding, h, true, &mut rng, device),
                prev: (i > 0).then(|| linear(i * fc, h, false, &mut rng, device)),
                hidden: linear(h, h, true, &mut rng, device),
                out: linear(h, cfg.bins, true, &mut rng, device),
            })
            .collect();
        Self { encoder, heads }
    }

    /// Grid embeddings `[B, E]`.
    pub fn embed(&self, grids: Tensor<5>) -> Tensor<2> {
        self.encoder.forward(grids)
    }

    /// Log-probability `[M]` (sum over components of the log bin probabilities, nats) of each
    /// pose `poses[m]` given grid `grid_index[m]` of the embeddings `emb` (`[B, E]`).
    pub fn log_prob(
        &self,
        cfg: &GraspNetConfig,
        emb: Tensor<2>,
        poses: &[RelPose],
        grid_index: &[usize],
    ) -> Tensor<1> {
        let device = emb.device();
        let m = poses.len();
        let fc = pose::features_per_component(cfg.fourier);
        let mut feats = Vec::with_capacity(m * COMPONENTS * fc);
        let mut targets: Vec<Vec<i64>> = (0..COMPONENTS).map(|_| Vec::with_capacity(m)).collect();
        for p in poses {
            let c = p.components();
            for (i, &v) in c.iter().enumerate() {
                pose::push_features(&mut feats, i, v, cfg.position_range, cfg.fourier);
                targets[i].push(pose::bin_of(i, v, cfg.position_range, cfg.bins) as i64);
            }
        }
        let feats = float_tensor(feats, [m, COMPONENTS * fc], &device);
        let idx = int_tensor(grid_index.iter().map(|&i| i as i64).collect(), &device);
        let mut total: Option<Tensor<2>> = None;
        for (i, (head, t)) in self.heads.iter().zip(targets).enumerate() {
            let e = head.emb.forward(emb.clone()).select(0, idx.clone());
            let prev = (i > 0).then(|| feats.clone().narrow(1, 0, i * fc));
            let lp = log_softmax(head.forward(e, prev), 1);
            let t: Tensor<2, Int> = int_tensor(t, &device).reshape([m, 1]);
            let g = lp.gather(1, t);
            total = Some(match total {
                None => g,
                Some(s) => s + g,
            });
        }
        total.expect("six heads").reshape([m])
    }

    /// Samples `n` poses for one grid embedding `emb` (`[1, E]`): one batched pass per component,
    /// a categorical draw per row, then uniform jitter within the drawn bin. Deterministic for
    /// `seed`.
    pub fn sample(&self, cfg: &GraspNetConfig, emb: Tensor<2>, n: usize, seed: u64) -> Vec<RelPose> {
        let device = emb.device();
        let fc = pose::features_per_component(cfg.fourier);
        let mut rng = rng::seeded(seed);
        let mut comps = vec![[0f32; COMPONENTS]; n];
        let mut feats: Vec<Vec<f32>> = (0..n).map(|_| Vec::with_capacity(COMPONENTS * fc)).collect();
        if n == 0 {
            return Vec::new();
        }
        let mut probs = Vec::new();
        for (i, head) in self.heads.iter().enumerate() {
            let e = head.emb.forward(emb.clone()).repeat_dim(0, n);
            let prev = (i > 0).then(|| {
                let flat: Vec<f32> = feats.iter().flat_map(|f| f.iter().copied()).collect();
                float_tensor(flat, [n, i * fc], &device)
            });
            let p = softmax(head.forward(e, prev), 1);
            probs.clear();
            probs.extend(p.into_data().iter::<f32>());
            for (row, (c, f)) in probs.chunks_exact(cfg.bins).zip(comps.iter_mut().zip(feats.iter_mut())) {
                let b = draw(row, rng.random::<f32>());
                let v = pose::bin_value(i, b, rng.random::<f32>(), cfg.position_range, cfg.bins);
                c[i] = v;
                pose::push_features(f, i, v, cfg.position_range, cfg.fourier);
            }
        }
        comps.iter().map(RelPose::from_components).collect()
    }
}

/// Index drawn from unnormalised weights `w` with a uniform `u` in `[0, 1)`.
fn draw(w: &[f32], u: f32) -> usize {
    let total: f32 = w.iter().sum();
    let mut t = u * total;
    for (i, &x) in w.iter().enumerate() {
        if t < x {
            return i;
        }
        t -= x;
    }
    // Rounding: the last bin with weight.
    w.iter().rposition(|&x| x > 0.0).unwrap_or(w.len() - 1)
}

/// Stage 2's outputs for `M` poses and `K` heads, in network units (corrections in
/// `translation_scale` / `rotation_scale`, quality in `quality_scale`).
#[derive(Debug, Clone)]
pub struct JointOutputs {
    /// Joint angles `[M, K, J]` (rad).
    pub joints: Tensor<3>,
    /// Pose corrections `[M, K, 6]`: translation (units of `translation_scale`), rotation
    /// vector (units of `rotation_scale`).
    pub correction: Tensor<3>,
    /// Quality `[M, K]` (units of `quality_scale`).
    pub quality: Tensor<2>,
    /// Head logits `[M, K]`.
    pub logits: Tensor<2>,
}

/// Stage 2: `(o, h) -> K` heads of (joints, pose correction, quality, logit).
#[derive(Module, Debug)]
pub struct JointModel {
    encoder: GridEncoder,
    emb: Linear,
    pose: Linear,
    /// The local lattice's samples (with [`GraspNetConfig::local`]); a layer of its own so that
    /// the pose features keep their initial scale next to hundreds of occupancy inputs.
    local: Option<Linear>,
    hidden: Vec<Linear>,
    out: Linear,
    heads: usize,
    dof: usize,
}

impl JointModel {
    /// A network for `cfg` and a hand with `dof` actuated joints, weights drawn from `seed`.
    pub fn new(cfg: &GraspNetConfig, dof: usize, seed: u64, device: &Device) -> Self {
        let mut rng = rng::seeded(seed ^ 0x5354_4147_4532); // independent of stage 1's draw
        let encoder = GridEncoder::new(cfg, &mut rng, device);
        let h = cfg.joint_hidden;
        Self {
            encoder,
            emb: linear(cfg.embedding, h, true, &mut rng, device),
            pose: linear(pose::stage2_features(cfg.fourier), h, false, &mut rng, device),
            local: cfg.local.as_ref().map(|l| linear(l.len(), h, false, &mut rng, device)),
            hidden: (1..cfg.joint_layers).map(|_| linear(h, h, true, &mut rng, device)).collect(),
            out: linear(h, cfg.heads * (dof + 8), true, &mut rng, device),
            heads: cfg.heads,
            dof,
        }
    }

    /// Number of heads `K`.
    pub fn heads(&self) -> usize {
        self.heads
    }

    /// Number of joints `J`.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// Grid embeddings `[B, E]`.
    pub fn embed(&self, grids: Tensor<5>) -> Tensor<2> {
        self.encoder.forward(grids)
    }

    /// `[M, P]` tensor of stage-2 input features: each pose's features and, with
    /// [`GraspNetConfig::local`], the occupancy of its grid `grids[grid_index[m]]` at the local
    /// lattice placed at the pose (shifted to `[-0.5, 0.5]` as the grid input).
    pub fn pose_features(
        cfg: &GraspNetConfig,
        poses: &[RelPose],
        grids: &[&OccupancyGrid],
        grid_index: &[usize],
        device: &Device,
    ) -> Tensor<2> {
        let p = stage2_inputs(cfg);
        let lattice = cfg.local.as_ref().map(|l| l.lattice()).unwrap_or_default();
        let mut f = Vec::with_capacity(poses.len() * p);
        for (q, &gi) in poses.iter().zip(grid_index) {
            pose::push_stage2_features(&mut f, q, cfg.position_range, cfg.fourier);
            if !lattice.is_empty() {
                let grid = grids[gi];
                f.extend(lattice.iter().map(|&l| grid.trilinear(q.position + q.orientation * l) - 0.5));
            }
        }
        float_tensor(f, [poses.len(), p], device)
    }

    /// The heads' outputs for poses (features `[M, P]`) on grids `grid_index[m]` of `emb`.
    pub fn forward(&self, emb: Tensor<2>, pose_features: Tensor<2>, grid_index: &[usize]) -> JointOutputs {
        let device = emb.device();
        let m = grid_index.len();
        let e = self.emb.forward(emb);
        let e = if e.dims()[0] == 1 {
            e.repeat_dim(0, m)
        } else {
            e.select(0, int_tensor(grid_index.iter().map(|&i| i as i64).collect(), &device))
        };
        // The pose features are the first columns, as wide as the pose layer's input.
        let p = self.pose.weight.dims()[0];
        let mut h = e + self.pose.forward(pose_features.clone().narrow(1, 0, p));
        if let Some(l) = &self.local {
            let n = pose_features.dims()[1] - p;
            h = h + l.forward(pose_features.narrow(1, p, n));
        }
        let mut h = relu(h);
        for l in &self.hidden {
            h = relu(l.forward(h));
        }
        let (k, j) = (self.heads, self.dof);
        let o: Tensor<3> = self.out.forward(h).reshape([m, k, j + 8]);
        JointOutputs {
            joints: o.clone().narrow(2, 0, j),
            correction: o.clone().narrow(2, j, 6),
            quality: o.clone().narrow(2, j + 6, 1).reshape([m, k]),
            logits: o.narrow(2, j + 7, 1).reshape([m, k]),
        }
    }
}

/// Width of stage 2's pose input: the pose features and the local lattice's samples.
fn stage2_inputs(cfg: &GraspNetConfig) -> usize {
    pose::stage2_features(cfg.fourier) + cfg.local.as_ref().map_or(0, |l| l.len())
}

/// Labels of stage 2 for `M` poses, in network units.
#[derive(Debug, Clone)]
pub struct JointLabels {
    /// Joint angles `[M, J]` (rad).
    pub joints: Tensor<2>,
    /// Corrections back to the label pose `[M, 6]` (network units).
    pub correction: Tensor<2>,
    /// Quality `[M]` (network units).
    pub quality: Tensor<1>,
}

/// The multi-head loss and its parts (means over the `M` poses).
#[derive(Debug, Clone)]
pub struct MultiHeadLoss {
    /// `joint + correction_weight * correction + quality_weight * quality + cross_entropy`, `[1]`.
    pub total: Tensor<1>,
    /// `||q_label - q_j||^2` (sum over joints, rad^2), `[1]`.
    pub joint: Tensor<1>,
    /// `||dh_label - dh_j||^2` (network units), `[1]`.
    pub correction: Tensor<1>,
    /// `(s_label - s_j)^2` (network units), `[1]`.
    pub quality: Tensor<1>,
    /// `-log softmax(l)_j`, `[1]`.
    pub cross_entropy: Tensor<1>,
    /// The chosen head `j = argmin_k ||q_label - q_k||^2` of each pose, `[M]`.
    pub chosen: Tensor<1, Int>,
}

/// The stage-2 loss: `j = argmin_k ||q_label - q_k||^2` per pose; the joint, correction and
/// quality errors of head `j`, and the cross-entropy `-log softmax(l)_j` that teaches the logits
/// to point at the head that fits.
pub fn multi_head_loss(
    out: &JointOutputs,
    labels: &JointLabels,
    correction_weight: f32,
    quality_weight: f32,
) -> MultiHeadLoss {
    let [m, k, _] = out.joints.dims();
    let jerr = (out.joints.clone() - labels.joints.clone().unsqueeze_dim::<3>(1))
        .square()
        .sum_dim(2)
        .reshape([m, k]);
    let chosen: Tensor<2, Int> = jerr.clone().detach().argmin(1);
    let pick = |t: Tensor<2>| t.gather(1, chosen.clone()).mean();
    let derr = (out.correction.clone() - labels.correction.clone().unsqueeze_dim::<3>(1))
        .square()
        .sum_dim(2)
        .reshape([m, k]);
    let serr = (out.quality.clone() - labels.quality.clone().unsqueeze_dim::<2>(1)).square();
    let ce = log_softmax(out.logits.clone(), 1).neg();
    let joint = pick(jerr);
    let correction = pick(derr);
    let quality = pick(serr);
    let cross_entropy = pick(ce);
    let total = joint.clone()
        + correction.clone().mul_scalar(correction_weight)
        + quality.clone().mul_scalar(quality_weight)
        + cross_entropy.clone();
    MultiHeadLoss { total, joint, correction, quality, cross_entropy, chosen: chosen.reshape([m]) }
}

/// Every float parameter's values, in traversal order (for comparisons in tests and tools; the
/// weight files also hold random parameter ids, so their bytes differ between equal models).
pub fn param_values<M: Module>(module: &M) -> Vec<Vec<f32>> {
    struct V(Vec<Vec<f32>>);
    impl burn::module::ModuleVisitor for V {
        fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
            self.0.push(param.val().into_data().iter::<f32>().collect());
        }
    }
    let mut v = V(Vec::new());
    module.visit(&mut v);
    v.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draw_follows_the_weights() {
        let w = [0.0, 1.0, 0.0, 3.0];
        assert_eq!(draw(&w, 0.0), 1);
        assert_eq!(draw(&w, 0.2499), 1);
        assert_eq!(draw(&w, 0.2501), 3);
        assert_eq!(draw(&w, 0.99999), 3);
        assert_eq!(draw(&[0.0, 2.0, 0.0], 0.9999999), 1);
    }
}
