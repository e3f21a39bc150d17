//! Inference: a model directory -> ranked grasps for an occupancy grid.
//!
//! A model directory holds `config.json` ([`GraspNetConfig`]), `meta.json` (the
//! [`GraspMeta`] of the training data: hand, joint names), `stage1.bpk` and `stage2.bpk`. The
//! training run directory of [`crate::train::train`] is such a directory once both stages ran.

use std::path::Path;

use burn::prelude::*;
use shapegrasp_completion::store;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};

use crate::config::GraspNetConfig;
use crate::data::{GraspMeta, META_FILE};
use crate::error::{GraspNetError, Result};
use crate::grid::OccupancyGrid;
use crate::model::{JointModel, JointOutputs, PoseModel, grids_tensor};
use crate::pose::RelPose;

/// File name of the network configuration in a model directory.
pub const CONFIG_FILE: &str = "config.json";
/// File name of stage 1's weights in a model directory.
pub const STAGE1_FILE: &str = "stage1.bpk";
/// File name of stage 2's weights in a model directory.
pub const STAGE2_FILE: &str = "stage2.bpk";

/// One predicted grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedGrasp {
    /// Palm position (world, m), correction applied.
    pub position: Vec3,
    /// Palm orientation (world), correction applied.
    pub orientation: Quat,
    /// Actuated joint angles (rad, order of the model's `meta.joint_names`).
    pub joints: Vec<f32>,
    /// Predicted robust quality (epsilon units; clamped at 0).
    pub quality: f32,
    /// The stage-2 head that produced it (the one with the largest logit).
    pub head: usize,
}

impl PredictedGrasp {
    /// The palm pose in the world.
    pub fn pose(&self) -> Pose {
        Pose::from_parts(self.position, self.orientation)
    }
}

fn check_grid(cfg: &GraspNetConfig, grid: &OccupancyGrid) -> Result<()> {
    grid.validate("input grid")?;
    if grid.resolution != cfg.resolution
        || (grid.half_extent - cfg.half_extent).abs() > 1e-5 * cfg.half_extent
    {
        return Err(GraspNetError::Input(format!(
            "input grid is {}^3 with half extent {} m; the model expects {}^3 with {} m",
            grid.resolution, grid.half_extent, cfg.resolution, cfg.half_extent
        )));
    }
    Ok(())
}

fn load_config(dir: &Path) -> Result<(GraspNetConfig, GraspMeta)> {
    let config = store::read_required(&dir.join(CONFIG_FILE), "grasp network configuration")?;
    let cfg = parse_net_config(dir, &config)?;
    let meta = GraspMeta::load(&dir.join(META_FILE))?;
    Ok((cfg, meta))
}

fn parse_net_config(dir: &Path, config: &[u8]) -> Result<GraspNetConfig> {
    let path = dir.join(CONFIG_FILE);
    let cfg: GraspNetConfig = store::parse_json(config, &path)?;
    cfg.validate().map_err(|e| GraspNetError::corrupt(&path, e))?;
    Ok(cfg)
}

fn parse_config(dir: &Path, config: &[u8], meta: &[u8]) -> Result<(GraspNetConfig, GraspMeta)> {
    let cfg = parse_net_config(dir, config)?;
    let meta_path = dir.join(META_FILE);
    let meta: GraspMeta = store::parse_json(meta, &meta_path)?;
    meta.validate(&meta_path)?;
    Ok((cfg, meta))
}

/// The contents of a model directory's files (e.g. embedded in a binary), for
/// [`GraspPredictor::from_bytes`].
#[derive(Debug, Clone, Copy)]
pub struct ModelBytes<'a> {
    /// `config.json`.
    pub config: &'a [u8],
    /// `meta.json`.
    pub meta: &'a [u8],
    /// `stage1.bpk`.
    pub stage1: &'a [u8],
    /// `stage2.bpk`.
    pub stage2: &'a [u8],
}

/// Stage 1 alone: samples palm poses (e.g. for labelling stage 2's extra data).
#[derive(Debug, Clone)]
pub struct PoseSampler {
    config: GraspNetConfig,
    net: PoseModel,
    device: Device,
}

impl PoseSampler {
    /// Wraps a network (inference mode).
    pub fn new(config: GraspNetConfig, net: PoseModel, device: &Device) -> Self {
        Self { config, net: net.valid(), device: device.clone() }
    }

    /// Loads `dir/config.json` and `dir/stage1.bpk` onto the CPU.
    pub fn load(dir: &Path) -> Result<Self> {
        let (config, _) = load_config(dir)?;
        let device = Device::flex();
        let net = store::load_module_verified(
            PoseModel::new(&config, 0, &device),
            &dir.join(STAGE1_FILE),
            &dir.join(META_FILE),
        )?;
        Ok(Self::new(config, net, &device))
    }

    /// The configuration.
    pub fn config(&self) -> &GraspNetConfig {
        &self.config
    }

    /// The network.
    pub fn net(&self) -> &PoseModel {
        &self.net
    }

    /// `n` palm poses sampled from `p(h | grid)` (world frame), deterministic for `seed`.
    pub fn sample(&self, grid: &OccupancyGrid, n: usize, seed: u64) -> Result<Vec<Pose>> {
        Ok(self
            .sample_relative(grid, n, seed)?
            .into_iter()
            .map(|p| Pose::from_parts(grid.center_vec() + p.position, p.orientation))
            .collect())
    }

    /// As [`PoseSampler::sample`], relative to the grid centre.
    pub fn sample_relative(&self, grid: &OccupancyGrid, n: usize, seed: u64) -> Result<Vec<RelPose>> {
        check_grid(&self.config, grid)?;
        let emb = self.net.embed(grids_tensor(&[grid], &self.device));
        Ok(self.net.sample(&self.config, emb, n, seed))
    }
}

/// Both stages: grid -> ranked grasps.
#[derive(Debug, Clone)]
pub struct GraspPredictor {
    sampler: PoseSampler,
    meta: GraspMeta,
    joint: JointModel,
}

impl GraspPredictor {
    /// Wraps trained networks (inference mode). Errors when `joint`'s joints differ from `meta`.
    pub fn new(sampler: PoseSampler, meta: GraspMeta, joint: JointModel) -> Result<Self> {
        if joint.dof() != meta.dof || joint.heads() != sampler.config.heads {
            return Err(GraspNetError::Config(format!(
                "stage 2 has {} joints and {} heads; meta says {} joints, the configuration {} heads",
                joint.dof(),
                joint.heads(),
                meta.dof,
                sampler.config.heads
            )));
        }
        Ok(Self { sampler, meta, joint: joint.valid() })
    }

    /// Loads a model directory (`config.json`, `meta.json`, `stage1.bpk`, `stage2.bpk`) onto
    /// the CPU.
    pub fn load(dir: &Path) -> Result<Self> {
        let sampler = PoseSampler::load(dir)?;
        let (_, meta) = load_config(dir)?;
        let joint = JointModel::new(&sampler.config, meta.dof, 0, &sampler.device);
        let joint = store::load_module_verified(joint, &dir.join(STAGE2_FILE), &dir.join(META_FILE))?;
        Self::new(sampler, meta, joint)
    }

    /// A model from the contents of a model directory's files (e.g. embedded in a binary);
    /// errors name the files as if they were in `dir`.
    pub fn from_bytes(dir: &Path, files: ModelBytes) -> Result<Self> {
        let (config, meta) = parse_config(dir, files.config, files.meta)?;
        let device = Device::flex();
        let pose = PoseModel::new(&config, 0, &device);
        let pose = store::load_module_bytes(pose, files.stage1.to_vec(), &dir.join(STAGE1_FILE))?;
        let sampler = PoseSampler::new(config, pose, &device);
        let joint = JointModel::new(&sampler.config, meta.dof, 0, &sampler.device);
        let joint = store::load_module_bytes(joint, files.stage2.to_vec(), &dir.join(STAGE2_FILE))?;
        Self::new(sampler, meta, joint)
    }

    /// Writes a model directory (`config.json`, `meta.json`, `stage1.bpk`, `stage2.bpk`;
    /// atomically per file, creating `dir`).
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| GraspNetError::io(dir, e))?;
        store::write_json(&dir.join(CONFIG_FILE), self.config())?;
        let sha = std::collections::BTreeMap::from([
            (STAGE1_FILE.to_string(), store::save_module(&self.sampler.net, &dir.join(STAGE1_FILE))?),
            (STAGE2_FILE.to_string(), store::save_module(&self.joint, &dir.join(STAGE2_FILE))?),
        ]);
        store::write_json_with_sha256(&dir.join(META_FILE), &self.meta, &sha)?;
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &GraspNetConfig {
        &self.sampler.config
    }

    /// The hand and joint names the model was trained for.
    pub fn meta(&self) -> &GraspMeta {
        &self.meta
    }

    /// Stage 1.
    pub fn sampler(&self) -> &PoseSampler {
        &self.sampler
    }

    /// The stage-2 network.
    pub fn joint_net(&self) -> &JointModel {
        &self.joint
    }

    /// Stage 2's raw outputs for poses relative to `grid` (network units).
    pub fn joint_outputs(&self, grid: &OccupancyGrid, poses: &[RelPose]) -> Result<JointOutputs> {
        check_grid(self.config(), grid)?;
        let device = &self.sampler.device;
        let emb = self.joint.embed(grids_tensor(&[grid], device));
        let feats = JointModel::pose_features(self.config(), poses, &[grid], &vec![0; poses.len()], device);
        Ok(self.joint.forward(emb, feats, &vec![0; poses.len()]))
    }

    /// Stage 2 alone at given palm poses (world frame, e.g. planner labels): per pose the
    /// largest-logit head's joints, corrected pose and quality, in input order, with the raw
    /// outputs of every head (for comparing heads).
    pub fn predict_at(
        &self,
        grid: &OccupancyGrid,
        poses: &[Pose],
    ) -> Result<(Vec<PredictedGrasp>, HostOutputs)> {
        let c = grid.center_vec();
        let rel: Vec<RelPose> =
            poses.iter().map(|p| RelPose { position: p.translation - c, orientation: p.rotation }).collect();
        if rel.is_empty() {
            let (heads, dof) = (self.config().heads, self.meta.dof);
            let empty = HostOutputs {
                rows: 0,
                heads,
                dof,
                joints: Vec::new(),
                correction: Vec::new(),
                quality: Vec::new(),
                logits: Vec::new(),
            };
            return Ok((Vec::new(), empty));
        }
        let out = HostOutputs::from_tensors(self.joint_outputs(grid, &rel)?);
        Ok((decode(self.config(), c, &rel, &out), out))
    }

    /// `n` grasps for `grid`, best first: stage 1 samples `n` poses (seeded), stage 2 predicts
    /// per pose with the largest-logit head, whose correction is applied and whose quality ranks
    /// the grasps. World frame.
    pub fn predict(&self, grid: &OccupancyGrid, n: usize, seed: u64) -> Result<Vec<PredictedGrasp>> {
        let poses = self.sampler.sample_relative(grid, n, seed)?;
        if poses.is_empty() {
            return Ok(Vec::new());
        }
        let out = self.joint_outputs(grid, &poses)?;
        let mut grasps = decode(self.config(), grid.center_vec(), &poses, &HostOutputs::from_tensors(out));
        grasps.sort_by(|a, b| b.quality.total_cmp(&a.quality));
        for g in &mut grasps {
            g.quality = g.quality.max(0.0);
        }
        Ok(grasps)
    }
}

/// Stage 2's outputs copied to the host, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct HostOutputs {
    /// Poses `M`.
    pub rows: usize,
    /// Heads `K`.
    pub heads: usize,
    /// Joints `J`.
    pub dof: usize,
    /// `[M, K, J]`.
    pub joints: Vec<f32>,
    /// `[M, K, 6]`.
    pub correction: Vec<f32>,
    /// `[M, K]`.
    pub quality: Vec<f32>,
    /// `[M, K]`.
    pub logits: Vec<f32>,
}

impl HostOutputs {
    /// Copies the tensors to the host.
    pub fn from_tensors(out: JointOutputs) -> Self {
        let [rows, heads, dof] = out.joints.dims();
        let v = |t: Tensor<2>| t.into_data().iter::<f32>().collect::<Vec<_>>();
        let v3 = |t: Tensor<3>| t.into_data().iter::<f32>().collect::<Vec<_>>();
        Self {
            rows,
            heads,
            dof,
            joints: v3(out.joints),
            correction: v3(out.correction),
            quality: v(out.quality),
            logits: v(out.logits),
        }
    }
}

impl HostOutputs {
    /// Softmax of row `m`'s head logits: the probability of each head.
    pub fn head_probabilities(&self, m: usize) -> Vec<f32> {
        let row = &self.logits[m * self.heads..(m + 1) * self.heads];
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let e: Vec<f32> = row.iter().map(|&l| (l - max).exp()).collect();
        let sum: f32 = e.iter().sum();
        e.into_iter().map(|x| x / sum).collect()
    }

    /// Joint angles of head `k` at row `m` (rad).
    pub fn head_joints(&self, m: usize, k: usize) -> &[f32] {
        let r = m * self.heads + k;
        &self.joints[r * self.dof..(r + 1) * self.dof]
    }

    /// The largest RMS joint difference (rad) between two heads of row `m` that both have
    /// probability at least `min_probability`: 0 when fewer than two heads are that likely. A
    /// large value means the model sees two distinct finger configurations for the pose.
    pub fn mode_spread(&self, m: usize, min_probability: f32) -> f32 {
        let p = self.head_probabilities(m);
        let likely: Vec<usize> = (0..self.heads).filter(|&k| p[k] >= min_probability).collect();
        let mut spread = 0.0f32;
        for (i, &a) in likely.iter().enumerate() {
            for &b in &likely[i + 1..] {
                let (qa, qb) = (self.head_joints(m, a), self.head_joints(m, b));
                let ms = qa.iter().zip(qb).map(|(x, y)| (x - y) * (x - y)).sum::<f32>() / self.dof as f32;
                spread = spread.max(ms.sqrt());
            }
        }
        spread
    }
}

/// The largest-logit head of each row of `[M, K]` logits (the first on ties).
pub fn max_logit_heads(logits: &[f32], heads: usize) -> Vec<usize> {
    logits
        .chunks_exact(heads)
        .map(|row| {
            let mut best = 0;
            for (k, &l) in row.iter().enumerate() {
                if l > row[best] {
                    best = k;
                }
            }
            best
        })
        .collect()
}

/// Turns stage 2's outputs for `poses` (relative to a grid centred at `center`) into grasps
/// (unsorted, quality not clamped): per pose the largest-logit head, its joints, its correction
/// (scaled to m / rad and applied as [`RelPose::corrected`]) and its quality.
pub fn decode(
    cfg: &GraspNetConfig,
    center: Vec3,
    poses: &[RelPose],
    out: &HostOutputs,
) -> Vec<PredictedGrasp> {
    let (k, j) = (out.heads, out.dof);
    max_logit_heads(&out.logits, k)
        .into_iter()
        .zip(poses)
        .enumerate()
        .map(|(m, (head, p))| {
            let r = m * k + head;
            let d = &out.correction[r * 6..r * 6 + 6];
            let dt = Vec3::new(d[0], d[1], d[2]) * cfg.translation_scale;
            let dr = Vec3::new(d[3], d[4], d[5]) * cfg.rotation_scale;
            let c = p.corrected(dt, dr);
            PredictedGrasp {
                position: center + c.position,
                orientation: c.orientation,
                joints: out.joints[r * j..(r + 1) * j].to_vec(),
                quality: out.quality[r] * cfg.quality_scale,
                head,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outputs() -> HostOutputs {
        // 1 row, 3 heads, 2 joints: heads 0 and 2 likely and 0.5 rad apart in both joints.
        HostOutputs {
            rows: 1,
            heads: 3,
            dof: 2,
            joints: vec![0.0, 0.0, 5.0, 5.0, 0.5, 0.5],
            correction: vec![0.0; 18],
            quality: vec![0.0; 3],
            logits: vec![1.0, -10.0, 1.0f32.ln() + 1.0],
        }
    }

    #[test]
    fn head_probabilities_are_a_softmax() {
        let p = outputs().head_probabilities(0);
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!((p[0] - p[2]).abs() < 1e-6);
        let expected = 1.0 / (2.0 + (-11.0f32).exp());
        assert!((p[0] - expected).abs() < 1e-6, "{p:?}");
    }

    #[test]
    fn mode_spread_ignores_unlikely_heads() {
        let o = outputs();
        // Head 1 (5 rad away) is unlikely: the spread is heads 0 vs 2, RMS 0.5 rad.
        assert!((o.mode_spread(0, 0.1) - 0.5).abs() < 1e-6);
        // Demanding more than either head's probability leaves no pair.
        assert_eq!(o.mode_spread(0, 0.6), 0.0);
    }
}
