//! `shapegrasp train completion`, `shapegrasp complete` and `shapegrasp eval completion`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};
use shapegrasp_completion::store;
use shapegrasp_completion::train::{RunOptions, SamplerKind, TrainData, train};
use shapegrasp_completion::{
    CompletionError, CompletionModel, Device, Example, ExampleSource, TrainConfig, VqdifConfig,
};
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::io::npy::write_npy;
use shapegrasp_geometry::io::point_cloud::save_point_cloud_ply;
use shapegrasp_geometry::io::{load_mesh, save_mesh};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::metrics::{ShapeEvalOptions, ShapeMetrics, evaluate_shape};
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::views::{ViewSampling, bounding_radius, hemisphere_views, resting_pose};

use crate::pipeline::{self, CompleteOptions};
use crate::util;

/// The shipped completion model, used when `--model` is not given.
pub const DEFAULT_MODEL: &str = "models/completion-cpu";

/// Training variants of the paper's ablation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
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
    fn input(self) -> InputDepth {
        match self {
            Variant::Basic => InputDepth::Basic,
            _ => InputDepth::Kinect,
        }
    }
}

/// Arguments of `train completion`.
#[derive(Args, Debug)]
pub struct TrainCompletionArgs {
    /// Dataset root made by `data make` (its split.json selects train and val objects). With
    /// --resume it defaults to the run's own (and may point to the same data regenerated
    /// elsewhere).
    #[arg(long, value_name = "DATA")]
    data: Option<PathBuf>,
    /// Network configuration: a preset (paper, cpu, tiny) or a JSON file.
    #[arg(long, default_value = "cpu")]
    config: String,
    /// Training variant: which depth the input clouds come from.
    #[arg(long, value_enum, default_value_t = Variant::Kinect)]
    variant: Variant,
    /// Run directory (config, train.json, model.bpk, metrics.jsonl, checkpoint/).
    #[arg(long, value_name = "RUN")]
    out: PathBuf,
    /// Continue the run in --out from its latest checkpoint (same data and settings).
    #[arg(long)]
    resume: bool,
    /// Finetune a trained run or model directory: start from its weights, draw views by their
    /// last loss and objects by inverse class frequency.
    #[arg(long, value_name = "RUN")]
    finetune: Option<PathBuf>,
    /// Maximum number of epochs (overrides the run's value on --resume).
    #[arg(long)]
    epochs: Option<usize>,
    /// Examples per step.
    #[arg(long, default_value_t = 8)]
    batch_size: usize,
    /// Steps per epoch (default: one pass over all training views). Checkpoints and validation
    /// happen once per epoch.
    #[arg(long)]
    steps_per_epoch: Option<usize>,
    /// Validate on at most this many validation views per epoch.
    #[arg(long)]
    val_limit: Option<usize>,
    /// Use at most this many views per object.
    #[arg(long)]
    max_views: Option<usize>,
    /// Query points per example (cropped to the unit cube of the normalised cloud).
    #[arg(long, default_value_t = 2048)]
    queries: usize,
    /// Initial AdamW learning rate.
    #[arg(long, default_value_t = 1e-4)]
    lr: f64,
    /// Reduce-on-plateau patience (epochs).
    #[arg(long, default_value_t = 10)]
    plateau_patience: usize,
    /// Early stopping patience (epochs).
    #[arg(long, default_value_t = 30)]
    early_stop: usize,
    /// Seed of initialisation and sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// What a run directory remembers besides the network and training configs (`run.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct RunInfo {
    data: PathBuf,
    variant: Variant,
    queries: usize,
    max_views: Option<usize>,
    finetune_from: Option<PathBuf>,
}

/// A dataset split as examples for the training core.
pub struct DatasetSource {
    ds: Dataset,
    pairs: Vec<(usize, usize)>,
    queries: usize,
}

impl DatasetSource {
    /// Opens `split` of `data`.
    pub fn open(
        data: &Path,
        split: &str,
        input: InputDepth,
        max_views: Option<usize>,
        queries: usize,
    ) -> Result<Self> {
        let ds = Dataset::open(data, split, input, max_views)?;
        if ds.objects.is_empty() {
            bail!("{}: the {split} split has no objects", data.display());
        }
        let pairs = ds.pairs();
        Ok(Self { ds, pairs, queries })
    }
}

impl ExampleSource for DatasetSource {
    fn len(&self) -> usize {
        self.pairs.len()
    }
    fn example(&self, index: usize, seed: u64) -> shapegrasp_completion::Result<Example> {
        let (o, v) = self.pairs[index];
        // A view whose cloud is unusable (too few points after table removal, no query in its
        // cube) is replaced by the object's next usable view, deterministically, so that one bad
        // rendering does not stop a long run.
        let n = self.ds.objects[o].views.len();
        let mut first_err = None;
        let mut sample = None;
        for k in 0..n {
            match self.ds.sample(o, (v + k) % n, self.queries, seed) {
                Ok(s) => {
                    sample = Some(s);
                    break;
                }
                Err(e) => {
                    if first_err.is_none() {
                        tracing::debug!("{e}; using another view of the object");
                        first_err = Some(e);
                    }
                }
            }
        }
        let Some(s) = sample else {
            let e = first_err.map(|e| e.to_string()).unwrap_or_default();
            return Err(CompletionError::Input(format!("no usable view of {}: {e}", self.ds.objects[o].id)));
        };
        Ok(Example {
            cloud: s.cloud,
            queries: s.queries,
            labels: s.occupancies.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect(),
        })
    }
    fn object_of(&self, index: usize) -> usize {
        self.pairs[index].0
    }
    fn num_objects(&self) -> usize {
        self.ds.objects.len()
    }
    fn class_of(&self, object: usize) -> usize {
        self.ds.objects[object].class
    }
}

/// Loads a network configuration: a preset name or a JSON file.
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

/// Runs `train completion`.
pub fn run_train(a: TrainCompletionArgs) -> Result<()> {
    let info_path = a.out.join("run.json");
    let (cfg, mut tcfg, info) = if a.resume {
        let mut info: RunInfo = store::read_json(&info_path, "run record")?;
        // The same dataset regenerated elsewhere (e.g. on a fresh machine).
        if let Some(d) = &a.data {
            info.data = d.clone();
        }
        let cfg = VqdifConfig::load(&a.out.join("config.json"))?;
        let mut tcfg: TrainConfig = store::read_json(&a.out.join("train.json"), "training configuration")?;
        if let Some(e) = a.epochs {
            tcfg.max_epochs = e;
        }
        (cfg, tcfg, info)
    } else {
        let Some(data) = a.data.clone() else { bail!("--data is required (except with --resume)") };
        let cfg = match &a.finetune {
            Some(run) => VqdifConfig::load(&run.join("config.json"))?,
            None => network_config(&a.config)?,
        };
        let tcfg = TrainConfig {
            learning_rate: a.lr,
            batch_size: a.batch_size,
            max_epochs: a.epochs.unwrap_or(100),
            plateau_patience: a.plateau_patience,
            early_stop_patience: a.early_stop,
            steps_per_epoch: a.steps_per_epoch,
            val_limit: a.val_limit,
            seed: a.seed,
            sampler: if a.finetune.is_some() { SamplerKind::Importance } else { SamplerKind::Uniform },
            ..TrainConfig::default()
        };
        let info = RunInfo {
            data,
            variant: a.variant,
            queries: a.queries,
            max_views: a.max_views,
            finetune_from: a.finetune.clone(),
        };
        (cfg, tcfg, info)
    };
    if info.variant == Variant::KinectScale {
        let meta = shapegrasp_datagen::read_split(&info.data)?;
        let first = meta.train.first().context("empty train split")?;
        if !shapegrasp_datagen::read_meta(&info.data.join(first))?.scale_aug {
            bail!("variant kinect-scale needs a dataset made with `data make --scale-aug`");
        }
    }
    tcfg.batch_size = tcfg.batch_size.max(1);
    let t = Instant::now();
    let train_src =
        DatasetSource::open(&info.data, "train", info.variant.input(), info.max_views, info.queries)?;
    let val_src =
        match DatasetSource::open(&info.data, "val", info.variant.input(), info.max_views, info.queries) {
            Ok(v) => v,
            Err(e) => {
                // Tiny datasets (fewer than 5 objects per category) have an empty val split.
                tracing::warn!("{e:#}: validating on the training split");
                DatasetSource::open(&info.data, "train", info.variant.input(), info.max_views, info.queries)?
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
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    if !a.resume {
        util::write_json(&info, Some(&info_path))?;
    }
    let options = RunOptions { resume: a.resume, init_from: info.finetune_from.clone() };
    let steps = tcfg.steps_per_epoch.unwrap_or(train_src.len().div_ceil(tcfg.batch_size)) as u64;
    let pb = util::progress(steps, "epoch");
    let mut last_epoch = 0;
    let outcome = train(
        &cfg,
        &tcfg,
        TrainData { train: &train_src, val: &val_src },
        &a.out,
        &options,
        &Device::flex(),
        &mut |p| {
            if p.epoch != last_epoch {
                last_epoch = p.epoch;
                pb.reset();
                pb.set_message(format!("epoch {}/{}", p.epoch, tcfg.max_epochs));
            }
            pb.set_position(p.step as u64);
            if p.step == p.steps {
                tracing::debug!(epoch = p.epoch, loss = p.loss, "epoch trained");
            }
        },
    )?;
    pb.finish_and_clear();
    for m in &outcome.state.history {
        tracing::debug!(epoch = m.epoch, val_loss = m.val_loss, val_iou = m.val_iou, "history");
    }
    if let Some(m) = outcome.state.history.last() {
        tracing::info!(
            epochs = outcome.state.epoch,
            steps = outcome.state.step,
            val_loss = m.val_loss,
            val_iou = m.val_iou,
            early_stopped = outcome.early_stopped,
            "training finished"
        );
    }
    Ok(())
}

/// Arguments of `complete`.
#[derive(Args, Debug)]
pub struct CompleteArgs {
    /// Depth image (16-bit PNG with the camera's depth_scale, or float32 .npy in metres).
    #[arg(long)]
    depth: PathBuf,
    /// Camera JSON (intrinsics and world_from_camera pose).
    #[arg(long)]
    camera: PathBuf,
    /// Model directory (config.json + model.bpk).
    #[arg(long, default_value = DEFAULT_MODEL)]
    model: PathBuf,
    /// Final resolution of the mesh extraction (MISE from a 16..31 coarse grid). 64 by default:
    /// the shipped model's feature grid is 32^3, and 128 gave the same YCB IoU (41.6 vs 41.5 %)
    /// and Chamfer (0.604 vs 0.605 x10) at 4x the time (docs/RESULTS.md).
    #[arg(long, default_value_t = 64)]
    resolution: usize,
    /// Resolution of the dense probability grid written to occupancy.npy (1 to 256).
    #[arg(long, default_value_t = 32)]
    grid_resolution: usize,
    /// Occupancy probability of the surface.
    #[arg(long, default_value_t = 0.5)]
    threshold: f32,
    /// Seed of the table RANSAC.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: mesh.ply, occupancy.npy, grid.json, cloud.ply, timings.json.
    #[arg(long)]
    out: PathBuf,
}

/// Largest `--grid-resolution` of `complete` (cells per axis of the dense grid).
const MAX_GRID_RESOLUTION: usize = 256;

/// The bounds of `occupancy.npy` (`grid.json`).
#[derive(Serialize)]
struct GridInfo {
    frame: &'static str,
    min: [f32; 3],
    max: [f32; 3],
    resolution: usize,
    layout: &'static str,
}

/// Runs `complete`.
pub fn run_complete(a: CompleteArgs) -> Result<()> {
    // Checked before anything is loaded or allocated: 5000^3 query points aborted the process
    // on a failed allocation (issue 19); 256^3 is ~200 MB of points and probabilities.
    if !(1..=MAX_GRID_RESOLUTION).contains(&a.grid_resolution) {
        bail!("--grid-resolution {}: must be 1 to {MAX_GRID_RESOLUTION}", a.grid_resolution);
    }
    let t0 = Instant::now();
    let model =
        CompletionModel::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let load_s = t0.elapsed().as_secs_f64();
    let t = Instant::now();
    let (depth, camera) = pipeline::load_view(&a.depth, &a.camera)?;
    let (cloud, _) = pipeline::object_cloud(&depth, &camera, &a.depth.display().to_string(), a.seed)?;
    let cloud_s = t.elapsed().as_secs_f64();
    let opts = CompleteOptions { resolution: a.resolution, threshold: a.threshold };
    let mut c = pipeline::complete_cloud(&model, cloud, &opts)?;
    c.timings.cloud_s = cloud_s;
    let total = cloud_s + c.timings.encode_s + c.timings.mesh_s;
    let mut distinct = c.encoded.latent.codes.clone();
    distinct.sort_unstable();
    distinct.dedup();
    tracing::debug!(latent_cells = c.encoded.latent.codes.len(), distinct_codes = distinct.len(), "latent");
    let (probs, bounds) = pipeline::dense_grid(&model, &c.encoded, a.grid_resolution)?;
    std::fs::create_dir_all(&a.out).with_context(|| a.out.display().to_string())?;
    if c.mesh.faces.is_empty() {
        tracing::warn!("the completion is empty (no probability above the threshold): mesh.ply not written");
    } else {
        save_mesh(&a.out.join("mesh.ply"), &c.mesh)?;
    }
    save_point_cloud_ply(&a.out.join("cloud.ply"), &c.encoded.cloud)?;
    let r = a.grid_resolution;
    write_npy(&a.out.join("occupancy.npy"), &[r, r, r], &probs)?;
    let info = GridInfo {
        frame: "world",
        min: bounds.min.to_array(),
        max: bounds.max.to_array(),
        resolution: r,
        layout: "C order [x][y][z]; value i,j,k at min + (i + 0.5) / resolution * (max - min)",
    };
    util::write_json(&info, Some(&a.out.join("grid.json")))?;
    let timings = serde_json::json!({
        "model_load_s": load_s, "cloud_s": cloud_s, "encode_s": c.timings.encode_s,
        "mesh_s": c.timings.mesh_s, "depth_to_mesh_s": total, "decoder_evaluations": c.evaluations,
        "cloud_points": c.encoded.cloud.len(), "triangles": c.mesh.faces.len(),
    });
    util::write_json(&timings, Some(&a.out.join("timings.json")))?;
    println!(
        "cloud {:.3} s ({} points), encode {:.3} s, mesh {:.3} s ({} decoder evaluations, {} triangles): \
         depth -> mesh {:.3} s (model load {:.3} s)",
        cloud_s,
        c.encoded.cloud.len(),
        c.timings.encode_s,
        c.timings.mesh_s,
        c.evaluations,
        c.mesh.faces.len(),
        total,
        load_s
    );
    Ok(())
}

/// Arguments of `eval completion`.
#[derive(Args, Debug)]
pub struct EvalCompletionArgs {
    /// Model directory.
    #[arg(long, default_value = DEFAULT_MODEL)]
    model: PathBuf,
    /// A dataset made by `data make` (evaluates --split of it, on its Kinect views).
    #[arg(long, conflicts_with = "meshes", required_unless_present = "meshes")]
    data: Option<PathBuf>,
    /// Dataset split.
    #[arg(long, default_value = "val")]
    split: String,
    /// A folder of meshes in metres (e.g. YCB): each is put on a table and seen from --views
    /// random upper-hemisphere Kinect views.
    #[arg(long)]
    meshes: Option<PathBuf>,
    /// Views per object (--meshes: rendered; --data: the first V of the dataset's views).
    #[arg(long, default_value_t = 3)]
    views: usize,
    /// Evaluate at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 128)]
    resolution: usize,
    /// Uniform points for the volumetric metrics (the paper: 1M).
    #[arg(long, default_value_t = 1_000_000)]
    n_volume: usize,
    /// Surface points for the surface metrics.
    #[arg(long, default_value_t = 100_000)]
    n_points: usize,
    /// Seed of views, noise and metric sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the report (tables and per-view rows) as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// One evaluation view: the object's segmented cloud and its true mesh (world frame).
pub struct EvalCase {
    /// Object name.
    pub name: String,
    /// View number.
    pub view: usize,
    /// Segmented object cloud (world, m).
    pub cloud: Vec<Vec3>,
    /// Table height under the object (world z), if known.
    pub table_z: Option<f32>,
    /// True mesh (world, m).
    pub gt: Mesh,
}

/// The views of one evaluation object, loaded on demand.
pub type Case = Box<dyn Fn() -> Result<Vec<EvalCase>>>;

/// Loads each object's views and calls `f` on every view; an object whose views cannot be
/// made (e.g. too few points after table removal) is skipped with a warning. Returns the number
/// of skipped objects.
pub fn for_each_case(cases: &[Case], mut f: impl FnMut(EvalCase) -> Result<()>) -> Result<usize> {
    let pb = util::progress(cases.len() as u64, "evaluating");
    let mut skipped = 0;
    for case in cases {
        match case() {
            Ok(views) => views.into_iter().try_for_each(&mut f)?,
            Err(e) => {
                tracing::warn!("skipped: {e:#}");
                skipped += 1;
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    Ok(skipped)
}

#[derive(Serialize)]
struct EvalRow {
    object: String,
    view: usize,
    metrics: ShapeMetrics,
    depth_to_mesh_s: f64,
}

/// Mean and standard deviation.
#[derive(Serialize, Clone, Copy, Default)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
}

fn stat(v: impl Iterator<Item = f64>) -> Stat {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Stat { mean: f64::NAN, std: f64::NAN };
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    Stat { mean: m, std: var.sqrt() }
}

/// Builds the evaluation cases of a dataset split (its first `views` Kinect views per object) or
/// of a folder of meshes in metres (each on a table, `views` random upper-hemisphere Kinect
/// views).
pub fn eval_cases(
    data: Option<&Path>,
    split: &str,
    meshes: Option<&Path>,
    views: usize,
    limit: Option<usize>,
    seed: u64,
) -> Result<Vec<Case>> {
    let mut cases: Vec<Case> = Vec::new();
    if let Some(data) = data {
        let ds = std::sync::Arc::new(Dataset::open(data, split, InputDepth::Kinect, Some(views))?);
        let n = limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
        for o in 0..n {
            let ds = ds.clone();
            cases.push(Box::new(move || {
                (0..ds.objects[o].views.len())
                    .map(|v| {
                        Ok(EvalCase {
                            name: ds.objects[o].id.clone(),
                            view: v,
                            cloud: ds.cloud(o, v)?.as_ref().clone(),
                            table_z: Some(ds.objects[o].views[v].table_z),
                            gt: ds.world_mesh(o, v)?,
                        })
                    })
                    .collect()
            }));
        }
    } else if let Some(dir) = meshes {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("{}: cannot list", dir.display()))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                matches!(
                    p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref(),
                    Some("ply" | "obj" | "stl" | "off")
                )
            })
            .collect();
        files.sort();
        if let Some(l) = limit {
            files.truncate(l);
        }
        if files.is_empty() {
            bail!("{}: no mesh files (ply, obj, stl, off)", dir.display());
        }
        for (oi, f) in files.into_iter().enumerate() {
            cases.push(Box::new(move || {
                // The mesh is loaded and placed once; each view renders the same scene.
                let mesh = load_mesh(&f)?;
                let name = f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
                let pose = resting_pose(&mesh, 0.0)?;
                let target = pose.transform_point3(mesh.aabb().context("empty mesh")?.center());
                let obj_seed = rand::Rng::next_u64(&mut rng::stream(seed, oi as u64));
                let radius = bounding_radius(&mesh);
                let poses = hemisphere_views(target, radius, views, obj_seed, &ViewSampling::default())?;
                poses
                    .into_iter()
                    .enumerate()
                    .map(|(v, cam_pose)| {
                        let camera = Camera::kinect_v1(cam_pose);
                        let (depth, world) = pipeline::simulate_on_table(
                            &mesh,
                            &camera,
                            SensorMode::Kinect,
                            obj_seed ^ v as u64,
                        )?;
                        let what = format!("{} view {v}", f.display());
                        let (cloud, table_z) = pipeline::object_cloud(&depth, &camera, &what, v as u64)?;
                        Ok(EvalCase { name: name.clone(), view: v, cloud, table_z, gt: world })
                    })
                    .collect()
            }));
        }
    }
    Ok(cases)
}

/// Runs `eval completion`.
pub fn run_eval(a: EvalCompletionArgs) -> Result<()> {
    let model =
        CompletionModel::load(&a.model).with_context(|| format!("loading model {}", a.model.display()))?;
    let opts = CompleteOptions { resolution: a.resolution, ..Default::default() };
    let metric_opts =
        ShapeEvalOptions { n_points: a.n_points, n_volume: a.n_volume, seed: a.seed, ..Default::default() };
    let cases = eval_cases(a.data.as_deref(), &a.split, a.meshes.as_deref(), a.views, a.limit, a.seed)?;
    let mut rows = Vec::new();
    let failures = for_each_case(&cases, |EvalCase { name, view, cloud, gt, .. }| {
        let t = Instant::now();
        let c = pipeline::complete_cloud(&model, cloud, &opts)?;
        let secs = t.elapsed().as_secs_f64();
        let m = evaluate_shape(&c.mesh, &gt, &metric_opts)
            .with_context(|| format!("evaluating {name} view {view}"))?;
        rows.push(EvalRow { object: name, view, metrics: m, depth_to_mesh_s: secs });
        Ok(())
    })?;
    if rows.is_empty() {
        bail!("no view could be evaluated ({failures} objects skipped)");
    }
    let f = |g: fn(&ShapeMetrics) -> f64| stat(rows.iter().map(|r| g(&r.metrics)));
    let volumetric = serde_json::json!({
        "iou": f(|m| m.iou), "f1": f(|m| m.f1), "precision": f(|m| m.precision), "recall": f(|m| m.recall),
    });
    let surface = serde_json::json!({
        "chamfer_l1_x10": f(|m| 10.0 * m.chamfer_l1), "f1": f(|m| m.surface_f1),
        "precision": f(|m| m.surface_precision), "recall": f(|m| m.surface_recall),
    });
    let pct = |s: Stat| format!("{:.1} +- {:.1}", 100.0 * s.mean, 100.0 * s.std);
    println!(
        "{} views of {} ({} skipped), model {}",
        rows.len(),
        a.data.as_ref().or(a.meshes.as_ref()).map(|p| p.display().to_string()).unwrap_or_default(),
        failures,
        a.model.display()
    );
    println!("| volumetric | IoU % | F1 % | precision % | recall % |\n|---|---|---|---|---|");
    println!(
        "| | {} | {} | {} | {} |",
        pct(f(|m| m.iou)),
        pct(f(|m| m.f1)),
        pct(f(|m| m.precision)),
        pct(f(|m| m.recall))
    );
    let c = f(|m| 10.0 * m.chamfer_l1);
    println!("| surface | Chamfer-L1 x10 | F1 % | precision % | recall % |\n|---|---|---|---|---|");
    println!(
        "| | {:.3} +- {:.3} | {} | {} | {} |",
        c.mean,
        c.std,
        pct(f(|m| m.surface_f1)),
        pct(f(|m| m.surface_precision)),
        pct(f(|m| m.surface_recall))
    );
    let time = stat(rows.iter().map(|r| r.depth_to_mesh_s));
    println!("completion time per view (cloud -> mesh): {:.3} +- {:.3} s", time.mean, time.std);
    if let Some(out) = &a.out {
        let report = serde_json::json!({
            "model": a.model, "views": rows.len(), "skipped": failures, "volumetric": volumetric,
            "surface": surface, "seconds_per_view": time, "rows": rows,
        });
        util::write_json(&report, Some(out))?;
    }
    Ok(())
}
