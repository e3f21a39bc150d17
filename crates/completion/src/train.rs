//! Training core: examples, batches, one training step, validation, the epoch loop with
//! checkpoints, exact resume, reduce-on-plateau, early stopping and a JSON-lines metrics log.
//!
//! A run directory holds:
//! - `config.json` (network) and `train.json` (training parameters),
//! - `model.bpk`: the best model so far (by validation loss) — with `config.json` the directory
//!   loads as a [`CompletionModel`](crate::CompletionModel),
//! - `metrics.jsonl`: one [`EpochMetrics`] per line,
//! - `checkpoint/epoch-NNNN/{model.bpk, optim.bpk, state.json}` and `checkpoint/latest.json`
//!   naming the newest complete checkpoint (written last, atomically; older ones are removed).

use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::optim::{AdamWConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::Bytes;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;

use crate::config::VqdifConfig;
use crate::error::{CompletionError, Result};
use crate::inference::{CONFIG_FILE, META_FILE, WEIGHTS_FILE, check_points, subsample};
use crate::model::{Vqdif, bce_with_logits};
use crate::sampler::{ImportanceSampler, uniform_epoch};
use crate::schedule::{EarlyStopping, ReduceOnPlateau};
use crate::store;

/// One training example in the normalised frame (`[-0.5, 0.5]^3`).
#[derive(Debug, Clone, PartialEq)]
pub struct Example {
    /// The partial input cloud.
    pub cloud: Vec<Vec3>,
    /// Query points.
    pub queries: Vec<Vec3>,
    /// Occupancy of each query (1 inside, 0 outside).
    pub labels: Vec<f32>,
}

impl Example {
    /// Checks sizes and finiteness; `index` names the example in the error.
    pub fn check(&self, index: usize) -> Result<()> {
        check_points(&self.cloud, &format!("example {index}: cloud"))?;
        check_points(&self.queries, &format!("example {index}: queries"))?;
        if self.labels.len() != self.queries.len() {
            return Err(CompletionError::Input(format!(
                "example {index}: {} labels for {} queries",
                self.labels.len(),
                self.queries.len()
            )));
        }
        if self.labels.iter().any(|l| !l.is_finite()) {
            return Err(CompletionError::Input(format!("example {index}: non-finite label")));
        }
        Ok(())
    }
}

/// A source of examples (the dataset crate implements it on disk data).
pub trait ExampleSource: Sync {
    /// Number of examples (views).
    fn len(&self) -> usize;
    /// Whether the source is empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Example `index`; `seed` drives its random choices (query subset, noise), so the same
    /// `(index, seed)` must give the same example.
    fn example(&self, index: usize, seed: u64) -> Result<Example>;
    /// The object example `index` shows (for the importance sampler; default: its own object).
    fn object_of(&self, index: usize) -> usize {
        index
    }
    /// Number of objects (default: one per example).
    fn num_objects(&self) -> usize {
        self.len()
    }
    /// Class of object `object` (default: all one class).
    fn class_of(&self, _object: usize) -> usize {
        0
    }
}

/// How examples are drawn each epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// A seeded permutation of all examples.
    Uniform,
    /// Finetuning: views by their last loss, objects by inverse class frequency.
    Importance,
}

/// Training parameters (defaults as the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Initial learning rate of AdamW.
    pub learning_rate: f64,
    /// AdamW weight decay.
    pub weight_decay: f32,
    /// Examples per step.
    pub batch_size: usize,
    /// Maximum number of epochs.
    pub max_epochs: usize,
    /// Reduce-on-plateau patience (epochs).
    pub plateau_patience: usize,
    /// Reduce-on-plateau factor.
    pub plateau_factor: f64,
    /// Lower bound of the learning rate.
    pub min_learning_rate: f64,
    /// Early stopping after this many epochs without a better validation loss.
    pub early_stop_patience: usize,
    /// Steps per epoch (default: one pass over the training examples).
    pub steps_per_epoch: Option<usize>,
    /// Validate on at most this many validation examples (default: all).
    pub val_limit: Option<usize>,
    /// With `val_limit`: take the validation examples evenly spaced over the source (every
    /// category of a split sorted by category), not its first ones. New runs do; a run record
    /// without the field (made before) keeps its first-`val_limit` set, so that its epochs stay
    /// comparable on resume.
    #[serde(default)]
    pub val_spread: bool,
    /// Seed of initialisation, sampling and codebook restarts.
    pub seed: u64,
    /// Example sampler.
    pub sampler: SamplerKind,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-4,
            weight_decay: 0.01,
            batch_size: 8,
            max_epochs: 100,
            plateau_patience: 10,
            plateau_factor: 0.1,
            min_learning_rate: 1e-7,
            early_stop_patience: 30,
            steps_per_epoch: None,
            val_limit: None,
            val_spread: true,
            seed: 0,
            sampler: SamplerKind::Uniform,
        }
    }
}

/// A batch assembled from examples: points and queries of all examples concatenated, with the
/// example index of each.
#[derive(Debug, Clone, Default)]
pub struct Batch {
    /// Number of examples.
    pub size: usize,
    /// Input points.
    pub points: Vec<Vec3>,
    /// Example of each input point.
    pub point_batch: Vec<usize>,
    /// Query points.
    pub queries: Vec<Vec3>,
    /// Example of each query.
    pub query_batch: Vec<usize>,
    /// Label of each query.
    pub labels: Vec<f32>,
}

impl Batch {
    /// Assembles examples; clouds are subsampled to `max_points` with `seed`.
    pub fn new(examples: &[Example], max_points: usize, seed: u64) -> Self {
        let mut b = Batch { size: examples.len(), ..Default::default() };
        for (i, ex) in examples.iter().enumerate() {
            let cloud = subsample(&ex.cloud, max_points, seed.wrapping_add(i as u64));
            b.point_batch.extend(std::iter::repeat_n(i, cloud.len()));
            b.points.extend(cloud);
            b.query_batch.extend(std::iter::repeat_n(i, ex.queries.len()));
            b.queries.extend_from_slice(&ex.queries);
            b.labels.extend_from_slice(&ex.labels);
        }
        b
    }
}

/// Losses and metrics of a forward pass on a batch.
#[derive(Debug, Clone)]
pub struct BatchResult {
    /// BCE + commitment-weighted VQ loss (the optimised objective).
    pub loss: f64,
    /// Mean binary cross-entropy.
    pub bce: f64,
    /// Commitment loss (unweighted).
    pub commitment: f64,
    /// Mean BCE of each example.
    pub example_bce: Vec<f32>,
    /// Volumetric IoU of each example (prediction: logit > 0; label > 0.5).
    pub example_iou: Vec<f32>,
}

struct Forward {
    loss: Tensor<1>,
    bce: Tensor<1>,
    commitment: Tensor<1>,
    logits: Tensor<1>,
    z_rows: Tensor<2>,
    indices: Tensor<1, Int>,
}

fn forward(net: &Vqdif, cfg: &VqdifConfig, batch: &Batch, device: &Device) -> Forward {
    let z = net.encode_continuous(&batch.points, &batch.point_batch, batch.size, device);
    let q = net.quantize(z);
    let logits = net.decode_logits_from_latent(q.grid, &batch.queries, &batch.query_batch);
    let labels = Tensor::<1>::from_data(TensorData::new(batch.labels.clone(), [batch.labels.len()]), device);
    let bce = bce_with_logits(logits.clone(), labels);
    let loss = bce.clone().mean() + q.commitment.clone().mul_scalar(cfg.commitment);
    Forward { loss, bce, commitment: q.commitment, logits, z_rows: q.z_rows, indices: q.indices }
}

fn host_f32<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec_as::<f32>().expect("f32 tensor data")
}

fn summarize(f: &Forward, batch: &Batch) -> BatchResult {
    let bce = host_f32(f.bce.clone());
    let logits = host_f32(f.logits.clone());
    let mut sum = vec![0f64; batch.size];
    let mut n = vec![0usize; batch.size];
    let mut inter = vec![0usize; batch.size];
    let mut union = vec![0usize; batch.size];
    for (j, &b) in batch.query_batch.iter().enumerate() {
        sum[b] += bce[j] as f64;
        n[b] += 1;
        let (p, l) = (logits[j] > 0.0, batch.labels[j] > 0.5);
        inter[b] += (p && l) as usize;
        union[b] += (p || l) as usize;
    }
    let example_bce = sum.iter().zip(&n).map(|(s, &c)| (s / c.max(1) as f64) as f32).collect();
    let example_iou =
        inter.iter().zip(&union).map(|(&i, &u)| if u == 0 { 1.0 } else { i as f32 / u as f32 }).collect();
    let scalar = |t: &Tensor<1>| host_f32(t.clone())[0] as f64;
    BatchResult {
        loss: scalar(&f.loss),
        bce: bce.iter().map(|&x| x as f64).sum::<f64>() / bce.len().max(1) as f64,
        commitment: scalar(&f.commitment),
        example_bce,
        example_iou,
    }
}

/// Evaluates a batch without gradients.
pub fn evaluate(net: &Vqdif, cfg: &VqdifConfig, batch: &Batch, device: &Device) -> BatchResult {
    summarize(&forward(net, cfg, batch, device), batch)
}

/// One optimisation step: forward, backward, AdamW step with learning rate `lr`, then the EMA
/// codebook update (dead codes restarted from `restart_seed`). `net` lives on an autodiff device.
pub fn train_step(
    net: Vqdif,
    optim: &mut ModuleOptimizer,
    lr: f64,
    cfg: &VqdifConfig,
    batch: &Batch,
    restart_seed: u64,
    device: &Device,
) -> (Vqdif, BatchResult) {
    let mut net = net;
    if net.vq.is_fresh() {
        // Data-dependent codebook initialisation on the first batch, then the real step.
        let f = forward(&net, cfg, batch, device);
        let z = host_f32(f.z_rows.detach());
        net.vq.init_from_data(&z, &mut rng::seeded(restart_seed ^ 0x1417));
    }
    let f = forward(&net, cfg, batch, device);
    let result = summarize(&f, batch);
    let grads = GradientsParams::from_grads(f.loss.backward(), &net);
    net = optim.step(lr, net, grads);
    let z = host_f32(f.z_rows.detach());
    let idx = f.indices.into_data().try_into_vec_as::<i64>().expect("int tensor data");
    net.vq.ema_update(&z, &idx, &mut rng::seeded(restart_seed));
    (net, result)
}

/// Metrics of one epoch (one line of `metrics.jsonl`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpochMetrics {
    /// Epoch number (1-based).
    pub epoch: usize,
    /// Mean training loss.
    pub train_loss: f64,
    /// Validation loss.
    pub val_loss: f64,
    /// Mean validation IoU.
    pub val_iou: f64,
    /// Learning rate used in the epoch.
    pub lr: f64,
    /// Wall time of the epoch in seconds.
    pub time_s: f64,
    /// Of which waiting for the next training batch (seconds: batches are read and assembled on
    /// another thread during the previous step; 0 in runs before it was recorded).
    #[serde(default)]
    pub data_s: f64,
    /// Of which the optimisation steps (forward, backward, AdamW, codebook update; seconds).
    #[serde(default)]
    pub step_s: f64,
}

/// Everything besides weights and optimiser needed to continue a run exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Completed epochs.
    pub epoch: usize,
    /// Completed optimisation steps.
    pub step: u64,
    /// Learning-rate scheduler.
    pub scheduler: ReduceOnPlateau,
    /// Early stopping (holds the best validation loss and its epoch).
    pub early_stop: EarlyStopping,
    /// Importance sampler state (finetuning), if used.
    pub sampler: Option<ImportanceSampler>,
    /// Metrics of all completed epochs.
    pub history: Vec<EpochMetrics>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Latest {
    epoch: usize,
    dir: String,
}

/// What a run ended with.
#[derive(Debug, Clone)]
pub struct TrainOutcome {
    /// Final state (epochs, best validation loss, history).
    pub state: TrainState,
    /// Whether early stopping ended the run.
    pub early_stopped: bool,
}

/// Progress report after every step.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// Current epoch (1-based).
    pub epoch: usize,
    /// Step within the epoch (1-based).
    pub step: usize,
    /// Steps per epoch.
    pub steps: usize,
    /// Loss of the step.
    pub loss: f64,
}

/// Options of [`train`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Continue the run in the output directory from its latest checkpoint.
    pub resume: bool,
    /// Start from these weights (a model directory), e.g. for finetuning.
    pub init_from: Option<PathBuf>,
}

fn checkpoint_root(out: &Path) -> PathBuf {
    out.join("checkpoint")
}

fn load_examples(source: &dyn ExampleSource, indices: &[usize], seed: u64) -> Result<Vec<Example>> {
    indices
        .par_iter()
        .map(|&i| {
            let ex = source.example(i, derive_seed(seed, i as u64))?;
            ex.check(i)?;
            Ok(ex)
        })
        .collect()
}

/// A seed derived from `seed` for stream `stream`.
fn derive_seed(seed: u64, stream: u64) -> u64 {
    rand::Rng::next_u64(&mut rng::stream(seed, stream))
}

/// The `n` of `len` validation examples used: evenly spaced when `spread`, else the first `n`.
fn validation_indices(len: usize, n: usize, spread: bool) -> Vec<usize> {
    if spread && n < len { (0..n).map(|i| i * len / n).collect() } else { (0..n.min(len)).collect() }
}

/// Validation loss and IoU over (at most `val_limit` of) `val`, in batches.
pub fn validate(
    net: &Vqdif,
    cfg: &VqdifConfig,
    tcfg: &TrainConfig,
    val: &dyn ExampleSource,
    device: &Device,
) -> Result<(f64, f64)> {
    let n = tcfg.val_limit.map_or(val.len(), |l| l.min(val.len()));
    if n == 0 {
        return Err(CompletionError::Input("validation source is empty".into()));
    }
    let seed = tcfg.seed ^ 0x5641_4c49_4441_5445; // fixed per run: comparable across epochs
    let (mut loss, mut iou) = (0.0, 0.0);
    let idx = validation_indices(val.len(), n, tcfg.val_spread);
    for chunk in idx.chunks(tcfg.batch_size.max(1)) {
        let ex = load_examples(val, chunk, seed)?;
        let batch = Batch::new(&ex, cfg.max_points, seed);
        let r = evaluate(net, cfg, &batch, device);
        loss += r.loss * chunk.len() as f64;
        iou += r.example_iou.iter().map(|&x| x as f64).sum::<f64>();
    }
    Ok((loss / n as f64, iou / n as f64))
}

/// The examples of a run.
#[derive(Clone, Copy)]
pub struct TrainData<'a> {
    /// Training examples.
    pub train: &'a dyn ExampleSource,
    /// Validation examples.
    pub val: &'a dyn ExampleSource,
}

/// Trains a network on `data.train`, validating on `data.val` after every epoch, in run
/// directory `out`.
/// `device` is the execution device (e.g. `Device::flex()`); autodiff is enabled internally.
/// `progress` is called after every step.
pub fn train(
    cfg: &VqdifConfig,
    tcfg: &TrainConfig,
    data: TrainData<'_>,
    out: &Path,
    options: &RunOptions,
    device: &Device,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrainOutcome> {
    cfg.validate()?;
    let TrainData { train, val } = data;
    if train.is_empty() {
        return Err(CompletionError::Input("training source is empty".into()));
    }
    if tcfg.batch_size == 0 {
        return Err(CompletionError::Config("batch_size must be > 0".into()));
    }
    let ad = device.clone().autodiff();
    std::fs::create_dir_all(checkpoint_root(out)).map_err(|e| CompletionError::io(out, e))?;
    let latest_path = checkpoint_root(out).join("latest.json");

    let mut net = Vqdif::new(cfg, tcfg.seed, &ad);
    let mut optim = AdamWConfig::new().with_weight_decay(tcfg.weight_decay).init();
    let mut state;
    if options.resume {
        let latest: Latest = store::read_json(&latest_path, "latest checkpoint (nothing to resume?)")?;
        let saved: VqdifConfig = store::read_json(&out.join(CONFIG_FILE), "run configuration")?;
        if &saved != cfg {
            return Err(CompletionError::Config(format!(
                "{}: the run was started with another network configuration",
                out.join(CONFIG_FILE).display()
            )));
        }
        let dir = checkpoint_root(out).join(&latest.dir);
        let spath = dir.join("state.json");
        net = store::load_module_verified(net, &dir.join(WEIGHTS_FILE), &spath)?;
        let opath = dir.join("optim.bpk");
        let bytes = store::read_required(&opath, "optimizer state")?;
        store::verify_sha256(&bytes, &opath, &spath)?;
        optim = optim
            .from_bytes(Bytes::from_bytes_vec(bytes))
            .map_err(|e| CompletionError::corrupt(&opath, format!("not an optimizer record: {e}")))?;
        state = store::read_json::<TrainState>(&dir.join("state.json"), "training state")?;
        state.early_stop.patience = tcfg.early_stop_patience;
        state.scheduler.patience = tcfg.plateau_patience;
    } else {
        if latest_path.exists() {
            return Err(CompletionError::Config(format!(
                "{} already holds a run (resume it, or choose another output directory)",
                out.display()
            )));
        }
        if let Some(init) = &options.init_from {
            let init_cfg: VqdifConfig = store::read_json(&init.join(CONFIG_FILE), "model configuration")?;
            if &init_cfg != cfg {
                return Err(CompletionError::Config(format!(
                    "{}: configuration differs from the one being trained",
                    init.join(CONFIG_FILE).display()
                )));
            }
            net = store::load_module_verified(net, &init.join(WEIGHTS_FILE), &init.join(META_FILE))?;
        }
        let sampler = match tcfg.sampler {
            SamplerKind::Uniform => None,
            SamplerKind::Importance => Some(ImportanceSampler::new(
                (0..train.len()).map(|i| train.object_of(i)).collect(),
                (0..train.num_objects()).map(|o| train.class_of(o)).collect(),
                1.0,
            )?),
        };
        state = TrainState {
            epoch: 0,
            step: 0,
            scheduler: ReduceOnPlateau::new(
                tcfg.learning_rate,
                tcfg.plateau_factor,
                tcfg.plateau_patience,
                tcfg.min_learning_rate,
            ),
            early_stop: EarlyStopping::new(tcfg.early_stop_patience),
            sampler,
            history: Vec::new(),
        };
        store::write_json(&out.join(CONFIG_FILE), cfg)?;
    }
    store::write_json(&out.join("train.json"), tcfg)?;

    let steps = tcfg.steps_per_epoch.unwrap_or(train.len().div_ceil(tcfg.batch_size)).max(1);
    let mut early_stopped = state.early_stop.should_stop();
    while state.epoch < tcfg.max_epochs && !early_stopped {
        let epoch = state.epoch + 1;
        let start = Instant::now();
        let lr = state.scheduler.lr;
        let n = steps * tcfg.batch_size;
        let order: Vec<usize> = match &state.sampler {
            Some(s) => s.sample(n, tcfg.seed, epoch as u64),
            None => {
                let mut o = Vec::with_capacity(n);
                let mut pass = 0u64;
                while o.len() < n {
                    o.extend(uniform_epoch(train.len(), tcfg.seed, (epoch as u64) << 16 | pass));
                    pass += 1;
                }
                o.truncate(n);
                o
            }
        };
        let mut train_loss = 0.0;
        let (mut data_s, mut step_s) = (0.0, 0.0);
        // The next batch is read and assembled on another thread while this one trains (one
        // batch ahead): the step leaves part of the two cores idle (single-threaded ops), and a
        // batch of views not yet cached costs the segmentation and the npz decoding. The seeds
        // are those of the sequential loop, so the run is the same.
        let chunks: Vec<&[usize]> = order.chunks(tcfg.batch_size).collect();
        let first_step = state.step;
        net = std::thread::scope(|scope| -> Result<Vqdif> {
            let mut net = net;
            let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Batch>>(1);
            let loader_chunks = &chunks;
            scope.spawn(move || {
                for (s, idx) in loader_chunks.iter().enumerate() {
                    let step_seed = derive_seed(tcfg.seed, 1 << 40 | (first_step + s as u64));
                    let batch = load_examples(train, idx, step_seed)
                        .map(|ex| Batch::new(&ex, cfg.max_points, step_seed));
                    let failed = batch.is_err();
                    if tx.send(batch).is_err() || failed {
                        break;
                    }
                }
            });
            for (s, idx) in chunks.iter().enumerate() {
                let t = Instant::now();
                let batch = rx
                    .recv()
                    .map_err(|_| CompletionError::Input("the batch loader stopped early".into()))??;
                data_s += t.elapsed().as_secs_f64();
                let step_seed = derive_seed(tcfg.seed, 1 << 40 | state.step);
                let t = Instant::now();
                let (next, r) = train_step(net, &mut optim, lr, cfg, &batch, step_seed, &ad);
                step_s += t.elapsed().as_secs_f64();
                net = next;
                if let Some(sampler) = &mut state.sampler {
                    for (&i, &l) in idx.iter().zip(&r.example_bce) {
                        sampler.update(i, l);
                    }
                }
                train_loss += r.loss;
                state.step += 1;
                progress(Progress { epoch, step: s + 1, steps, loss: r.loss });
            }
            Ok(net)
        })?;
        let (val_loss, val_iou) = validate(&net.valid(), cfg, tcfg, val, device)?;
        if state.early_stop.step(epoch, val_loss) {
            let sha = store::save_module(&net.valid(), &out.join(WEIGHTS_FILE))?;
            store::record_sha256_only(&out.join(META_FILE), &out.join(WEIGHTS_FILE), &sha)?;
        }
        state.scheduler.step(val_loss);
        state.history.push(EpochMetrics {
            epoch,
            train_loss: train_loss / steps as f64,
            val_loss,
            val_iou,
            lr,
            time_s: start.elapsed().as_secs_f64(),
            data_s,
            step_s,
        });
        state.epoch = epoch;
        early_stopped = state.early_stop.should_stop();
        save_checkpoint(out, &net, &optim, &state)?;
    }
    Ok(TrainOutcome { state, early_stopped })
}

fn save_checkpoint(out: &Path, net: &Vqdif, optim: &ModuleOptimizer, state: &TrainState) -> Result<()> {
    let root = checkpoint_root(out);
    let name = format!("epoch-{:04}", state.epoch);
    let dir = root.join(&name);
    std::fs::create_dir_all(&dir).map_err(|e| CompletionError::io(&dir, e))?;
    let model_sha = store::save_module(net, &dir.join(WEIGHTS_FILE))?;
    let opath = dir.join("optim.bpk");
    let bytes = optim.into_bytes().map_err(|e| CompletionError::corrupt(&opath, e))?;
    store::write_bytes(&opath, &bytes)?;
    let sha = std::collections::BTreeMap::from([
        (WEIGHTS_FILE.to_string(), model_sha),
        ("optim.bpk".to_string(), store::sha256_hex(&bytes)),
    ]);
    store::write_json_with_sha256(&dir.join("state.json"), state, &sha)?;
    // The metrics log is rewritten whole, so after a resume it holds exactly the completed epochs.
    let mut lines = String::new();
    for m in &state.history {
        lines.push_str(&serde_json::to_string(m).map_err(|e| CompletionError::corrupt(out, e))?);
        lines.push('\n');
    }
    store::write_bytes(&out.join("metrics.jsonl"), lines.as_bytes())?;
    store::write_json(&root.join("latest.json"), &Latest { epoch: state.epoch, dir: name.clone() })?;
    if let Ok(entries) = std::fs::read_dir(&root) {
        for e in entries.flatten() {
            let fname = e.file_name();
            let f = fname.to_string_lossy();
            if f.starts_with("epoch-") && *f != name {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_views_spread_over_the_split_in_new_runs_only() {
        assert_eq!(validation_indices(10, 4, true), [0, 2, 5, 7]);
        assert_eq!(validation_indices(10, 4, false), [0, 1, 2, 3]);
        assert_eq!(validation_indices(3, 3, true), [0, 1, 2]);
        // A run record written before the field keeps the first-n set; a new one spreads.
        let old: TrainConfig = serde_json::from_str(r#"{"val_limit": 64}"#).unwrap();
        assert!(!old.val_spread && TrainConfig::default().val_spread);
    }
}
