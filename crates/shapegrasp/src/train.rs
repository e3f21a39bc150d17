//! Training runs over datasets: the completion network on a `data make` dataset (with resume
//! and finetuning), and one stage of the grasp network on GDATA (with the configuration
//! overrides of `train grasp`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use shapegrasp_completion::train::{Progress, RunOptions, SamplerKind, TrainData, TrainOutcome, train};
use shapegrasp_completion::{Device, DeviceChoice, ExampleSource, TrainConfig, VqdifConfig, store};
use shapegrasp_datagen::read::InputDepth;
use shapegrasp_grasp_net::{GraspMeta, GraspTrainConfig, LocalGrid, Stage};

use crate::assets;
use crate::data::DatasetSource;
use crate::error::{Context, Result, bail};

/// Training variants of the paper's ablation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// Clean depth with Gaussian and edge noise (`depth.png` + the basic sensor model).
    Basic,
    /// Kinect-simulated depth (`kinect.png`).
    Kinect,
    /// Kinect depth on a scale-augmented dataset (`data make --scale-aug`).
    KinectScale,
}

impl Variant {
    /// The variant named `basic`, `kinect` or `kinect-scale`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "basic" => Some(Variant::Basic),
            "kinect" => Some(Variant::Kinect),
            "kinect-scale" => Some(Variant::KinectScale),
            _ => None,
        }
    }

    fn input(self) -> InputDepth {
        match self {
            Variant::Basic => InputDepth::Basic,
            _ => InputDepth::Kinect,
        }
    }
}

/// A network configuration: a preset name (paper, cpu, tiny) or a JSON file.
pub fn network_config(spec: &str) -> Result<VqdifConfig> {
    if let Some(c) = VqdifConfig::preset(spec) {
        return Ok(c);
    }
    let p = Path::new(spec);
    if p.exists() {
        return Ok(VqdifConfig::load(p)?);
    }
    bail!("--config {spec}: neither a preset (paper, cpu, tiny) nor a file")
}

/// Options of [`train_completion`] (`train completion`).
#[derive(Clone, Debug)]
pub struct CompletionTrainOptions {
    /// Dataset roots, trained on as one (their objects together, categories merged by name);
    /// empty with `resume`: the run's own.
    pub data: Vec<PathBuf>,
    /// Network configuration: a preset or a JSON file.
    pub config: String,
    /// Which depth the input clouds come from.
    pub variant: Variant,
    /// Run directory.
    pub out: PathBuf,
    /// Continue the run in `out` from its latest checkpoint.
    pub resume: bool,
    /// Finetune a trained run or model directory.
    pub finetune: Option<PathBuf>,
    /// Maximum number of epochs (overrides the run's value on resume; default 100).
    pub epochs: Option<usize>,
    /// The training configuration of a new run (learning rate, batch, patience, steps, seed;
    /// `max_epochs` and `sampler` are set from the other options).
    pub train: TrainConfig,
    /// Use at most this many views per object.
    pub max_views: Option<usize>,
    /// Query points per example.
    pub queries: usize,
    /// Where the network trains (`--device`; the GPU needs a build with the `wgpu` feature).
    /// Not part of the run record: a run may resume on another device.
    pub device: DeviceChoice,
}

/// What a run directory remembers besides the network and training configs (`run.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RunInfo {
    data: PathBuf,
    /// Further dataset roots trained on together with `data` (absent in runs made before).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    more_data: Vec<PathBuf>,
    variant: Variant,
    queries: usize,
    max_views: Option<usize>,
    finetune_from: Option<PathBuf>,
}

/// Trains (or resumes, or finetunes) the completion network; `progress` sees every step with
/// the number of steps per epoch.
pub fn train_completion(
    a: &CompletionTrainOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<TrainOutcome> {
    // Before anything is read or written: a build without the backend is refused at once.
    let device = a.device.device()?;
    let info_path = a.out.join("run.json");
    let (cfg, mut tcfg, info) = if a.resume {
        let mut info: RunInfo = store::read_json(&info_path, "run record")?;
        // The same datasets regenerated elsewhere (e.g. on a fresh machine), all of them in
        // the run's order.
        if !a.data.is_empty() {
            let had = 1 + info.more_data.len();
            if a.data.len() != had {
                bail!(
                    "{}: the run trains on {had} dataset root(s), --data gives {}: give them all, in the run's order",
                    info_path.display(),
                    a.data.len()
                );
            }
            info.data = a.data[0].clone();
            info.more_data = a.data[1..].to_vec();
        }
        let cfg = VqdifConfig::load(&a.out.join("config.json"))?;
        let mut tcfg: TrainConfig = store::read_json(&a.out.join("train.json"), "training configuration")?;
        if let Some(e) = a.epochs {
            tcfg.max_epochs = e;
        }
        (cfg, tcfg, info)
    } else {
        let Some((data, more_data)) = a.data.split_first() else {
            bail!("--data is required (except with --resume)")
        };
        let cfg = match &a.finetune {
            Some(run) => VqdifConfig::load(&run.join("config.json"))?,
            None => network_config(&a.config)?,
        };
        let tcfg = TrainConfig {
            max_epochs: a.epochs.unwrap_or(100),
            sampler: if a.finetune.is_some() { SamplerKind::Importance } else { SamplerKind::Uniform },
            ..a.train.clone()
        };
        let info = RunInfo {
            data: data.clone(),
            more_data: more_data.to_vec(),
            variant: a.variant,
            queries: a.queries,
            max_views: a.max_views,
            finetune_from: a.finetune.clone(),
        };
        (cfg, tcfg, info)
    };
    let roots: Vec<PathBuf> =
        std::iter::once(info.data.clone()).chain(info.more_data.iter().cloned()).collect();
    if info.variant == Variant::KinectScale {
        for root in &roots {
            let meta = shapegrasp_datagen::read_split(root)?;
            let first =
                meta.train.first().with_context(|| format!("{}: empty train split", root.display()))?;
            if !shapegrasp_datagen::read_meta(&root.join(first))?.scale_aug {
                bail!(
                    "{}: variant kinect-scale needs a dataset made with `data make --scale-aug`",
                    root.display()
                );
            }
        }
    }
    tcfg.batch_size = tcfg.batch_size.max(1);
    let t = Instant::now();
    let open =
        |split| DatasetSource::open_many(&roots, split, info.variant.input(), info.max_views, info.queries);
    let train_src = open("train")?;
    let val_src = match open("val") {
        Ok(v) => v,
        Err(e) => {
            // Tiny datasets (fewer than 5 objects per category) have an empty val split.
            tracing::warn!("{e}: validating on the training split");
            open("train")?
        }
    };
    tracing::info!(
        train_views = train_src.len(),
        val_views = val_src.len(),
        params =
            shapegrasp_completion::num_params(&shapegrasp_completion::Vqdif::new(&cfg, 0, &Device::flex())),
        secs = t.elapsed().as_secs_f64(),
        "data opened"
    );
    std::fs::create_dir_all(&a.out)
        .map_err(|e| shapegrasp_geometry::GeometryError::io(&a.out, e))
        .with_context(|| format!("creating {}", a.out.display()))?;
    if !a.resume {
        store::write_json(&info_path, &info)?;
    }
    let options = RunOptions { resume: a.resume, init_from: info.finetune_from.clone() };
    let data = TrainData { train: &train_src, val: &val_src };
    tracing::info!(device = %a.device, "training device");
    let outcome = train(&cfg, &tcfg, data, &a.out, &options, &device, progress)?;
    for m in &outcome.state.history {
        tracing::debug!(epoch = m.epoch, val_loss = m.val_loss, val_iou = m.val_iou, "history");
    }
    Ok(outcome)
}

/// Options of [`grasp_train_config`] (`train grasp`).
#[derive(Clone, Debug, Default)]
pub struct GraspTrainOverrides {
    /// A preset (cpu, tiny) or a JSON file.
    pub config: String,
    /// Maximum number of epochs.
    pub epochs: Option<usize>,
    /// Steps per epoch.
    pub steps_per_epoch: Option<usize>,
    /// Stage-2 heads.
    pub heads: Option<usize>,
    /// Seed.
    pub seed: Option<u64>,
    /// Stage 2's palm-frame local lattice (N^3 over the box the fingers of `hand` sweep; 0: off).
    pub local_points: usize,
    /// The hand the GDATA was labelled with (for `local_points`).
    pub hand: Option<PathBuf>,
}

/// The training configuration of `train grasp` on the GDATA `data`: the preset or file with
/// the overrides applied; the local lattice's box from the hand, which must be the GDATA's.
pub fn grasp_train_config(data: &Path, o: &GraspTrainOverrides) -> Result<GraspTrainConfig> {
    let mut cfg = match GraspTrainConfig::preset(&o.config) {
        Some(c) => c,
        None => GraspTrainConfig::load(Path::new(&o.config)).with_context(|| {
            format!("--config {}: neither a preset (cpu, tiny) nor a readable file", o.config)
        })?,
    };
    if let Some(e) = o.epochs {
        cfg.max_epochs = e;
    }
    if let Some(s) = o.steps_per_epoch {
        cfg.steps_per_epoch = Some(s);
    }
    if let Some(h) = o.heads {
        cfg.net.heads = h;
    }
    if let Some(s) = o.seed {
        cfg.seed = s;
    }
    if o.local_points > 0 {
        let meta_file = data.join(shapegrasp_grasp_net::data::META_FILE);
        let meta = GraspMeta::load(&meta_file)?;
        let found = assets::locate_hand(o.hand.as_deref())?;
        let hand = assets::load_hand(o.hand.as_deref())?;
        if hand.name != meta.hand || hand.dof() != meta.dof {
            bail!(
                "--hand {found} is \"{}\" with {} joints; {} was made for \"{}\" with {}",
                hand.name,
                hand.dof(),
                meta_file.display(),
                meta.hand,
                meta.dof
            );
        }
        let (lo, hi) = hand
            .finger_workspace()
            .with_context(|| format!("hand {found} has no finger links for --local-points"))?;
        cfg.net.local = Some(LocalGrid { points: o.local_points, min: lo.to_array(), max: hi.to_array() });
    }
    Ok(cfg)
}

/// Trains one stage of the grasp network into `out`, on `device` (the GPU needs a build with
/// the `wgpu` feature; a run may resume on another device).
pub fn train_grasp(
    data: &Path,
    stage: Stage,
    cfg: &GraspTrainConfig,
    out: &Path,
    resume: bool,
    device: DeviceChoice,
    progress: &mut dyn FnMut(shapegrasp_grasp_net::Progress),
) -> Result<shapegrasp_grasp_net::TrainOutcome> {
    let d = device.device()?;
    tracing::info!(device = %device, "training device");
    Ok(shapegrasp_grasp_net::train::train_on(data, stage, cfg, out, resume, &d, progress)?)
}
