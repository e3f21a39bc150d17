//! Training of stage 1 (pose likelihood) and stage 2 (multi-head joints, correction, quality).
//!
//! Both stages train into one run directory `out` (which becomes the model directory):
//! - `config.json` (the [`GraspNetConfig`]) and `meta.json` (the data's [`GraspMeta`]), written by
//!   the first stage that runs and checked by the other,
//! - `stage1.bpk` / `stage2.bpk`: the best weights so far (by validation loss),
//! - `stageN/train.json` (the [`GraspTrainConfig`]), `stageN/metrics.jsonl` (one
//!   [`EpochMetrics`] per line), `stageN/checkpoint/epoch-NNNN/{model.bpk, optim.bpk,
//!   state.json}` and `stageN/checkpoint/latest.json`, written last, atomically (older
//!   checkpoints are removed).
//!
//! Every random choice (initialisation, split, batches, grasps, pose noise) is derived from the
//! configuration's seed and the step number, so a resumed run continues exactly.
//!
//! The validation split is chosen per file name (a hash of name and seed), over all example files
//! before any filtering, so stage 1 and stage 2 hold out the same views. All examples are read
//! into memory at the start (about `4 R^3` bytes per view plus the grasps).

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use shapegrasp_completion::sampler::uniform_epoch;
use shapegrasp_completion::schedule::{EarlyStopping, ReduceOnPlateau};
use shapegrasp_completion::store;
use shapegrasp_geometry::math::{Quat, Vec3};
use shapegrasp_geometry::rng;

use crate::config::{GraspNetConfig, GraspTrainConfig};
use crate::data::{GraspDataset, GraspKind, GraspMeta, META_FILE};
use crate::error::{GraspNetError, Result};
use crate::grid::OccupancyGrid;
use crate::model::{JointLabels, JointModel, PoseModel, grids_tensor, multi_head_loss};
use crate::pose::RelPose;
use crate::predict::{CONFIG_FILE, STAGE1_FILE, STAGE2_FILE};

/// Which network to train.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stage {
    /// Stage 1, the pose model (planner grasps, `kind` 0, only).
    One,
    /// Stage 2, the joint model (all grasps).
    Two,
}

impl Stage {
    /// Stage by number (1 or 2).
    pub fn from_number(n: u32) -> Option<Self> {
        match n {
            1 => Some(Self::One),
            2 => Some(Self::Two),
            _ => None,
        }
    }

    /// 1 or 2.
    pub fn number(self) -> u32 {
        match self {
            Self::One => 1,
            Self::Two => 2,
        }
    }

    /// The stage's folder in a run directory (`stage1`, `stage2`).
    pub fn dir_name(self) -> &'static str {
        match self {
            Self::One => "stage1",
            Self::Two => "stage2",
        }
    }

    /// The stage's weight file in a model directory.
    pub fn weights_file(self) -> &'static str {
        match self {
            Self::One => STAGE1_FILE,
            Self::Two => STAGE2_FILE,
        }
    }
}

/// One view in memory: its grid and grasps relative to the grid centre.
#[derive(Debug, Clone)]
pub struct View {
    /// Source file name (for the split).
    pub name: String,
    /// Input grid.
    pub grid: OccupancyGrid,
    /// Label poses relative to the grid centre.
    pub poses: Vec<RelPose>,
    /// Joints `n * J`.
    pub joints: Vec<f32>,
    /// Quality of each grasp.
    pub quality: Vec<f32>,
    /// Grasps this stage trains on.
    pub eligible: Vec<usize>,
}

/// A training batch on the host.
#[derive(Debug, Clone, Default)]
pub struct Batch<'a> {
    /// The views' grids.
    pub grids: Vec<&'a OccupancyGrid>,
    /// Grid of each row.
    pub grid_index: Vec<usize>,
    /// Input pose of each row (stage 2: with noise).
    pub poses: Vec<RelPose>,
    /// Joint labels `[rows, J]`.
    pub joints: Vec<f32>,
    /// Correction labels `[rows, 6]` in network units (stage 2).
    pub correction: Vec<f32>,
    /// Quality labels in network units (stage 2).
    pub quality: Vec<f32>,
}

/// Assembles a batch of `views`: `grasps_per_view` eligible grasps drawn per view (with
/// replacement), and for stage 2 the input poses perturbed (`p + e_t`, `exp(e_r) q`, Gaussian per
/// axis) with the correction `(-e_t, -e_r)` back to the label as target. Deterministic in `seed`.
pub fn make_batch<'a>(
    views: &[&'a View],
    stage: Stage,
    tcfg: &GraspTrainConfig,
    dof: usize,
    seed: u64,
) -> Batch<'a> {
    let cfg = &tcfg.net;
    let mut b = Batch::default();
    for (vi, v) in views.iter().enumerate() {
        b.grids.push(&v.grid);
        let mut r = rng::stream(seed, vi as u64);
        for _ in 0..tcfg.grasps_per_view {
            let g = v.eligible[r.random_range(0..v.eligible.len())];
            b.grid_index.push(vi);
            b.joints.extend_from_slice(&v.joints[g * dof..(g + 1) * dof]);
            let label = v.poses[g];
            if stage == Stage::One {
                b.poses.push(label);
                continue;
            }
            let mut n = |s: f32| -> f32 {
                let z: f32 = StandardNormal.sample(&mut r);
                z * s
            };
            let et =
                Vec3::new(n(tcfg.noise_translation), n(tcfg.noise_translation), n(tcfg.noise_translation));
            let er = Vec3::new(n(tcfg.noise_rotation), n(tcfg.noise_rotation), n(tcfg.noise_rotation));
            b.poses.push(RelPose {
                position: label.position + et,
                orientation: (Quat::from_scaled_axis(er) * label.orientation).normalize(),
            });
            let (ts, rs) = (cfg.translation_scale, cfg.rotation_scale);
            b.correction.extend_from_slice(&[
                -et.x / ts,
                -et.y / ts,
                -et.z / ts,
                -er.x / rs,
                -er.y / rs,
                -er.z / rs,
            ]);
            b.quality.push(v.quality[g] / cfg.quality_scale);
        }
    }
    b
}

/// Losses of a batch.
#[derive(Debug, Clone, Copy)]
pub struct StepLosses {
    /// The optimised loss (stage 1: mean NLL in nats per pose; stage 2: the multi-head loss).
    pub loss: f64,
    /// Stage 2: mean squared joint error of the chosen head (rad^2, summed over joints).
    pub joint: Option<f64>,
}

fn scalar(t: Tensor<1>) -> f64 {
    t.into_data().iter::<f32>().next().unwrap_or(f32::NAN) as f64
}

/// The networks a stage trains, behind one interface for the training loop.
pub trait StageNet: Module {
    /// Loss tensor and its values for a batch.
    fn batch_loss(
        &self,
        tcfg: &GraspTrainConfig,
        batch: &Batch<'_>,
        device: &Device,
    ) -> (Tensor<1>, StepLosses);
}

impl StageNet for PoseModel {
    fn batch_loss(
        &self,
        tcfg: &GraspTrainConfig,
        batch: &Batch<'_>,
        device: &Device,
    ) -> (Tensor<1>, StepLosses) {
        let emb = self.embed(grids_tensor(&batch.grids, device));
        let loss = self.log_prob(&tcfg.net, emb, &batch.poses, &batch.grid_index).mean().neg();
        let v = scalar(loss.clone());
        (loss, StepLosses { loss: v, joint: None })
    }
}

impl StageNet for JointModel {
    fn batch_loss(
        &self,
        tcfg: &GraspTrainConfig,
        batch: &Batch<'_>,
        device: &Device,
    ) -> (Tensor<1>, StepLosses) {
        let m = batch.poses.len();
        let emb = self.embed(grids_tensor(&batch.grids, device));
        let feats =
            JointModel::pose_features(&tcfg.net, &batch.poses, &batch.grids, &batch.grid_index, device);
        let out = self.forward(emb, feats, &batch.grid_index);
        let t2 = |v: &[f32], c: usize| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [m, c]), device);
        let labels = JointLabels {
            joints: t2(&batch.joints, self.dof()),
            correction: t2(&batch.correction, 6),
            quality: Tensor::<1>::from_data(TensorData::new(batch.quality.clone(), [m]), device),
        };
        let l = multi_head_loss(&out, &labels, tcfg.correction_weight, tcfg.quality_weight);
        let v = scalar(l.total.clone());
        (l.total, StepLosses { loss: v, joint: Some(scalar(l.joint)) })
    }
}

/// Metrics of one epoch (one line of `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// Stage 2: validation mean squared joint error of the chosen head (rad^2).
    pub val_joint: Option<f64>,
    /// Learning rate of the epoch.
    pub lr: f64,
    /// Wall time of the epoch (s).
    pub time_s: f64,
}

/// Everything besides weights and optimiser needed to continue a run exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Completed epochs.
    pub epoch: usize,
    /// Completed steps.
    pub step: u64,
    /// Learning-rate scheduler.
    pub scheduler: ReduceOnPlateau,
    /// Early stopping (best validation loss and its epoch).
    pub early_stop: EarlyStopping,
    /// Metrics of the completed epochs.
    pub history: Vec<EpochMetrics>,
}

/// What a run ended with.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// The final state.
    pub state: TrainState,
    /// Whether early stopping ended the run.
    pub early_stopped: bool,
    /// Number of parameters of the trained network.
    pub params: usize,
    /// Training and validation views.
    pub views: (usize, usize),
    /// Stage 1: eligible grasps whose palm position lies outside the binned cube
    /// `[-position_range, position_range]^3` around the grid centre (they train the edge bins;
    /// many of them mean the range is too small).
    pub out_of_range: usize,
}

/// Progress after every step (the CLI turns it into a progress bar).
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Stage being trained.
    pub stage: Stage,
    /// Epoch (1-based).
    pub epoch: usize,
    /// Step within the epoch (1-based).
    pub step: usize,
    /// Steps per epoch.
    pub steps: usize,
    /// Loss of the step.
    pub loss: f64,
}

#[derive(Debug, Serialize, Deserialize)]
struct Latest {
    epoch: usize,
    dir: String,
}

fn derive_seed(seed: u64, stream: u64) -> u64 {
    rand::Rng::next_u64(&mut rng::stream(seed, stream))
}

/// FNV-1a of the name, mixed with the seed: the split key of a file.
fn split_key(name: &str, seed: u64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    for b in name.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// Names of the validation files: the `round(val_fraction * n)` names (at least one when
/// `val_fraction > 0` and there are two or more files) with the smallest split keys.
pub fn validation_names(names: &[String], val_fraction: f64, seed: u64) -> Vec<String> {
    if val_fraction <= 0.0 || names.len() < 2 {
        return Vec::new();
    }
    let k = ((val_fraction * names.len() as f64).round() as usize).clamp(1, names.len() - 1);
    let mut keyed: Vec<(u64, &String)> = names.iter().map(|n| (split_key(n, seed), n)).collect();
    keyed.sort();
    keyed.into_iter().take(k).map(|(_, n)| n.clone()).collect()
}

/// Reads every example of `ds` as views for `stage` (views without eligible grasps dropped).
pub fn load_views(ds: &GraspDataset, stage: Stage) -> Result<Vec<View>> {
    let mut out = Vec::new();
    for (i, f) in ds.files.iter().enumerate() {
        let ex = ds.example(i)?;
        // Stage 1 imitates the planner's grasps that hold: a physics-checked label that never
        // lifted (`data grasps --sim`, quality 0) is a negative for stage 2's quality head, not
        // a pose to learn (analytic labels all have quality > 0).
        let eligible: Vec<usize> = (0..ex.len())
            .filter(|&g| stage == Stage::Two || (ex.kind[g] == GraspKind::Planner && ex.quality[g] > 0.0))
            .collect();
        if eligible.is_empty() {
            continue;
        }
        let c = ex.grid.center_vec();
        let poses = ex
            .positions
            .iter()
            .zip(&ex.orientations)
            .map(|(&p, &q)| RelPose { position: p - c, orientation: q })
            .collect();
        out.push(View {
            name: file_name(f),
            grid: ex.grid,
            poses,
            joints: ex.joints,
            quality: ex.quality,
            eligible,
        });
    }
    Ok(out)
}

fn file_name(p: &Path) -> String {
    p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
}

/// Trains `stage` on the GDATA directory `data` with `config` into run directory `out` (see the
/// module doc), on the CPU. With `resume`, continues the stage's run from its latest checkpoint
/// (bit-for-bit as if uninterrupted; `max_epochs` and patiences may be changed). `progress` is
/// called after every step.
pub fn train(
    data: &Path,
    stage: Stage,
    config: &GraspTrainConfig,
    out: &Path,
    resume: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrainOutcome> {
    train_on(data, stage, config, out, resume, &Device::flex(), progress)
}

/// As [`train`], on `device` (autodiff is enabled internally).
pub fn train_on(
    data: &Path,
    stage: Stage,
    config: &GraspTrainConfig,
    out: &Path,
    resume: bool,
    device: &Device,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrainOutcome> {
    config.validate()?;
    let cfg = &config.net;
    let ds = GraspDataset::open(data)?;
    let meta = &ds.meta;
    if meta.resolution != cfg.resolution || (meta.half_extent - cfg.half_extent).abs() > 1e-6 {
        return Err(GraspNetError::Config(format!(
            "{}: the data are {}^3 grids of half extent {} m, the network expects {}^3 and {} m",
            data.join(META_FILE).display(),
            meta.resolution,
            meta.half_extent,
            cfg.resolution,
            cfg.half_extent
        )));
    }
    let names: Vec<String> = ds.files.iter().map(|f| file_name(f)).collect();
    let val_names = validation_names(&names, config.val_fraction, config.seed);
    let views = load_views(&ds, stage)?;
    let (val, train): (Vec<&View>, Vec<&View>) = views.iter().partition(|v| val_names.contains(&v.name));
    if train.is_empty() {
        return Err(GraspNetError::Input(format!(
            "{}: no training views with {} grasps",
            data.display(),
            if stage == Stage::One { "planner (kind 0)" } else { "any" }
        )));
    }
    // Without held-out views (a single file, val_fraction 0) the training views validate.
    let val = if val.is_empty() { train.clone() } else { val };

    std::fs::create_dir_all(out).map_err(|e| GraspNetError::io(out, e))?;
    check_or_write(&out.join(CONFIG_FILE), cfg, "network configuration")?;
    check_or_write(&out.join(META_FILE), meta, "data metadata (hand, joints)")?;
    let sdir = out.join(stage.dir_name());
    let ad = device.clone().autodiff();
    let mut ctx = RunCtx { config, stage, out, sdir: &sdir, dof: meta.dof, device, ad: ad.clone(), progress };
    let (state, early_stopped, params) = match stage {
        Stage::One => {
            let (s, e, net) = ctx.run(PoseModel::new(cfg, config.seed, &ad), &train, &val, resume)?;
            (s, e, net.num_params())
        }
        Stage::Two => {
            let (s, e, net) =
                ctx.run(JointModel::new(cfg, meta.dof, config.seed, &ad), &train, &val, resume)?;
            (s, e, net.num_params())
        }
    };
    let r = cfg.position_range;
    let out_of_range = match stage {
        Stage::One => views
            .iter()
            .map(|v| v.eligible.iter().filter(|&&g| v.poses[g].position.abs().max_element() > r).count())
            .sum(),
        Stage::Two => 0,
    };
    Ok(TrainOutcome { state, early_stopped, params, views: (train.len(), val.len()), out_of_range })
}

/// Writes `value` to `path`, or checks that the file there holds the same value.
fn check_or_write<T>(path: &Path, value: &T, what: &str) -> Result<()>
where
    T: Serialize + serde::de::DeserializeOwned + PartialEq,
{
    if path.exists() {
        let old: T = store::read_json(path, what)?;
        if &old != value {
            return Err(GraspNetError::Config(format!(
                "{}: the run directory holds another {what} (choose another output directory)",
                path.display()
            )));
        }
        return Ok(());
    }
    store::write_json(path, value)?;
    Ok(())
}

struct RunCtx<'a> {
    config: &'a GraspTrainConfig,
    stage: Stage,
    out: &'a Path,
    sdir: &'a Path,
    dof: usize,
    device: &'a Device,
    ad: Device,
    progress: &'a mut dyn FnMut(Progress),
}

impl RunCtx<'_> {
    fn checkpoint_root(&self) -> PathBuf {
        self.sdir.join("checkpoint")
    }

    fn run<M: StageNet>(
        &mut self,
        mut net: M,
        train: &[&View],
        val: &[&View],
        resume: bool,
    ) -> Result<(TrainState, bool, M)> {
        let tcfg = self.config;
        let root = self.checkpoint_root();
        std::fs::create_dir_all(&root).map_err(|e| GraspNetError::io(&root, e))?;
        let latest_path = root.join("latest.json");
        let ad = self.ad.clone();
        let mut optim = AdamWConfig::new().with_weight_decay(tcfg.weight_decay).init();
        let mut state = if resume {
            let latest: Latest = store::read_json(&latest_path, "latest checkpoint (nothing to resume?)")?;
            let dir = root.join(&latest.dir);
            let spath = dir.join("state.json");
            net = store::load_module_verified(net, &dir.join("model.bpk"), &spath)?;
            let opath = dir.join("optim.bpk");
            let bytes = store::read_required(&opath, "optimizer state")?;
            store::verify_sha256(&bytes, &opath, &spath)?;
            optim = optim
                .from_bytes(Bytes::from_bytes_vec(bytes))
                .map_err(|e| GraspNetError::corrupt(&opath, format!("not an optimizer record: {e}")))?;
            let mut s: TrainState = store::read_json(&dir.join("state.json"), "training state")?;
            s.early_stop.patience = tcfg.early_stop_patience;
            s.scheduler.patience = tcfg.plateau_patience;
            s
        } else {
            if latest_path.exists() {
                return Err(GraspNetError::Config(format!(
                    "{} already holds a stage-{} run (resume it, or choose another output directory)",
                    self.out.display(),
                    self.stage.number()
                )));
            }
            TrainState {
                epoch: 0,
                step: 0,
                scheduler: ReduceOnPlateau::new(
                    tcfg.learning_rate,
                    tcfg.plateau_factor,
                    tcfg.plateau_patience,
                    tcfg.min_learning_rate,
                ),
                early_stop: EarlyStopping::new(tcfg.early_stop_patience),
                history: Vec::new(),
            }
        };
        store::write_json(&self.sdir.join("train.json"), tcfg)?;

        let bs = tcfg.batch_size;
        let steps = tcfg.steps_per_epoch.unwrap_or(train.len().div_ceil(bs)).max(1);
        let mut early_stopped = state.early_stop.should_stop();
        while state.epoch < tcfg.max_epochs && !early_stopped {
            let epoch = state.epoch + 1;
            let start = Instant::now();
            let lr = state.scheduler.lr;
            let n = steps * bs;
            let mut order = Vec::with_capacity(n);
            let mut pass = 0u64;
            while order.len() < n {
                order.extend(uniform_epoch(train.len(), tcfg.seed, (epoch as u64) << 16 | pass));
                pass += 1;
            }
            order.truncate(n);
            let mut train_loss = 0.0;
            for (s, idx) in order.chunks(bs).enumerate() {
                let step_seed = derive_seed(tcfg.seed, 1 << 40 | state.step);
                let views: Vec<&View> = idx.iter().map(|&i| train[i]).collect();
                let batch = make_batch(&views, self.stage, tcfg, self.dof, step_seed);
                let (loss, l) = net.batch_loss(tcfg, &batch, &ad);
                if !l.loss.is_finite() {
                    return Err(GraspNetError::Input(format!(
                        "stage {} epoch {epoch} step {}: the loss is not finite ({})",
                        self.stage.number(),
                        s + 1,
                        l.loss
                    )));
                }
                let grads = GradientsParams::from_grads(loss.backward(), &net);
                net = optim.step(lr, net, grads);
                train_loss += l.loss;
                state.step += 1;
                (self.progress)(Progress { stage: self.stage, epoch, step: s + 1, steps, loss: l.loss });
            }
            let (val_loss, val_joint) = validate(&net.valid(), tcfg, self.stage, self.dof, val, self.device);
            if state.early_stop.step(epoch, val_loss) {
                let weights = self.out.join(self.stage.weights_file());
                let sha = store::save_module(&net.valid(), &weights)?;
                // The model's meta.json records the sha256 of both stages' weights.
                store::record_sha256::<GraspMeta>(
                    &self.out.join(META_FILE),
                    "model metadata",
                    &weights,
                    &sha,
                )?;
            }
            state.scheduler.step(val_loss);
            state.history.push(EpochMetrics {
                epoch,
                train_loss: train_loss / steps as f64,
                val_loss,
                val_joint,
                lr,
                time_s: start.elapsed().as_secs_f64(),
            });
            state.epoch = epoch;
            early_stopped = state.early_stop.should_stop();
            self.save_checkpoint(&net, &optim, &state)?;
        }
        Ok((state, early_stopped, net))
    }

    fn save_checkpoint<M: Module>(&self, net: &M, optim: &ModuleOptimizer, state: &TrainState) -> Result<()> {
        let root = self.checkpoint_root();
        let name = format!("epoch-{:04}", state.epoch);
        let dir = root.join(&name);
        std::fs::create_dir_all(&dir).map_err(|e| GraspNetError::io(&dir, e))?;
        let model_sha = store::save_module(net, &dir.join("model.bpk"))?;
        let opath = dir.join("optim.bpk");
        let bytes = optim.into_bytes().map_err(|e| GraspNetError::corrupt(&opath, e))?;
        store::write_bytes(&opath, &bytes)?;
        let sha = std::collections::BTreeMap::from([
            ("model.bpk".to_string(), model_sha),
            ("optim.bpk".to_string(), store::sha256_hex(&bytes)),
        ]);
        store::write_json_with_sha256(&dir.join("state.json"), state, &sha)?;
        // Rewritten whole, so after a resume it holds exactly the completed epochs.
        let mut lines = String::new();
        for m in &state.history {
            lines.push_str(&serde_json::to_string(m).map_err(|e| GraspNetError::corrupt(self.sdir, e))?);
            lines.push('\n');
        }
        store::write_bytes(&self.sdir.join("metrics.jsonl"), lines.as_bytes())?;
        store::write_json(&root.join("latest.json"), &Latest { epoch: state.epoch, dir: name.clone() })?;
        if let Ok(entries) = std::fs::read_dir(&root) {
            for e in entries.flatten() {
                let f = e.file_name().to_string_lossy().into_owned();
                if f.starts_with("epoch-") && f != name {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(())
    }
}

/// Validation loss (mean over views, fixed seed per run) and, for stage 2, the joint error.
pub fn validate<M: StageNet>(
    net: &M,
    tcfg: &GraspTrainConfig,
    stage: Stage,
    dof: usize,
    val: &[&View],
    device: &Device,
) -> (f64, Option<f64>) {
    let seed = tcfg.seed ^ 0x5641_4c49_4441_5445;
    let (mut loss, mut joint) = (0.0, 0.0);
    for (c, chunk) in val.chunks(tcfg.batch_size).enumerate() {
        let batch = make_batch(chunk, stage, tcfg, dof, derive_seed(seed, c as u64));
        let (_, l) = net.batch_loss(tcfg, &batch, device);
        loss += l.loss * chunk.len() as f64;
        joint += l.joint.unwrap_or(0.0) * chunk.len() as f64;
    }
    let n = val.len().max(1) as f64;
    (loss / n, (stage == Stage::Two).then_some(joint / n))
}

/// The network configuration and metadata of a run directory (for tools).
pub fn read_run(out: &Path) -> Result<(GraspNetConfig, GraspMeta)> {
    let cfg: GraspNetConfig = store::read_json(&out.join(CONFIG_FILE), "network configuration")?;
    Ok((cfg, GraspMeta::load(&out.join(META_FILE))?))
}
