//! `shapegrasp train completion`, `shapegrasp complete` and `shapegrasp eval completion`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use shapegrasp::assets;
use shapegrasp::complete::{CompleteOptions, View, complete_cloud_in, object_cloud, write_outputs};
use shapegrasp::completion::TrainConfig;
use shapegrasp::eval::completion::{CompletionEvalOptions, evaluate};
use shapegrasp::eval::{CaseOptions, CaseSource};
use shapegrasp::geometry::metrics::ShapeEvalOptions;
use shapegrasp::train::{CompletionTrainOptions, Variant, train_completion};

use crate::args::{CarveArgs, positive, probability, resolution};
use crate::util;

/// Arguments of `train completion`.
#[derive(Args, Debug)]
pub struct TrainCompletionArgs {
    /// Dataset root made by `data make` (its split.json selects train and val objects). Repeat
    /// it to train on several datasets as one (e.g. procedural objects and a mesh collection:
    /// their train splits together, their val splits together; no object in two of them). With
    /// --resume it defaults to the run's own (and may point to the same data regenerated
    /// elsewhere: then give every root, in the run's order).
    #[arg(long, value_name = "DATA")]
    data: Vec<PathBuf>,
    /// Network configuration: a preset (paper, cpu, tiny) or a JSON file.
    #[arg(long, default_value = "cpu")]
    config: String,
    /// Training variant: which depth the input clouds come from (basic: clean depth with
    /// Gaussian and edge noise; kinect: Kinect-simulated depth; kinect-scale: Kinect depth on a
    /// dataset made with `data make --scale-aug`).
    #[arg(long, default_value = "kinect", value_parser = ["basic", "kinect", "kinect-scale"])]
    variant: String,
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
    #[arg(long, default_value_t = 8, value_parser = positive)]
    batch_size: usize,
    /// Steps per epoch (default: one pass over all training views). Checkpoints and validation
    /// happen once per epoch.
    #[arg(long, value_parser = positive)]
    steps_per_epoch: Option<usize>,
    /// Validate on at most this many validation views per epoch (evenly spaced over the val
    /// split, so every category is in; runs made before session 16 keep their first views).
    #[arg(long)]
    val_limit: Option<usize>,
    /// Use at most this many views per object.
    #[arg(long, value_parser = positive)]
    max_views: Option<usize>,
    /// Query points per example (cropped to the unit cube of the normalised cloud).
    #[arg(long, default_value_t = 2048, value_parser = positive)]
    queries: usize,
    /// Initial AdamW learning rate.
    #[arg(long, default_value_t = 1e-4, value_parser = crate::args::positive_f64)]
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
    /// Where the network trains: cpu (burn's Flex backend, always built) or wgpu (the best GPU
    /// wgpu finds; needs a build with `--features wgpu`, see tools/gpu/train-paper.sh). A run
    /// may resume on another device.
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "wgpu"])]
    device: String,
}

/// Runs `train completion`.
pub fn run_train(a: TrainCompletionArgs) -> Result<()> {
    let variant = Variant::from_name(&a.variant).context("--variant: basic, kinect or kinect-scale")?;
    let options = CompletionTrainOptions {
        data: a.data,
        config: a.config,
        variant,
        out: a.out,
        resume: a.resume,
        finetune: a.finetune,
        epochs: a.epochs,
        train: TrainConfig {
            learning_rate: a.lr,
            batch_size: a.batch_size,
            plateau_patience: a.plateau_patience,
            early_stop_patience: a.early_stop,
            steps_per_epoch: a.steps_per_epoch,
            val_limit: a.val_limit,
            seed: a.seed,
            ..TrainConfig::default()
        },
        max_views: a.max_views,
        queries: a.queries,
        device: a.device.parse()?,
    };
    let pb = util::progress(0, "epoch");
    let mut last_epoch = 0;
    let outcome = train_completion(&options, &mut |p| {
        if p.epoch != last_epoch {
            last_epoch = p.epoch;
            pb.reset();
            pb.set_length(p.steps as u64);
            pb.set_message(format!("epoch {}", p.epoch));
        }
        pb.set_position(p.step as u64);
        if p.step == p.steps {
            tracing::debug!(epoch = p.epoch, loss = p.loss, "epoch trained");
        }
    })?;
    pb.finish_and_clear();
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
    /// Completion model: a directory (config.json + model.bpk) or a name looked for in
    /// $SHAPEGRASP_HOME/models and the built-in models (default: the shipped completion-cpu).
    #[arg(long, value_name = "MODEL")]
    model: Option<PathBuf>,
    /// Final resolution of the mesh extraction (MISE from a 16..31 coarse grid). 64 by default:
    /// the shipped model's feature grid is 32^3, and 128 gave the same YCB IoU (41.6 vs 41.5 %)
    /// and Chamfer (0.604 vs 0.605 x10) at 4x the time (docs/RESULTS.md).
    #[arg(long, default_value_t = 64, value_parser = resolution)]
    resolution: usize,
    #[command(flatten)]
    carve: CarveArgs,
    /// Resolution of the dense probability grid written to occupancy.npy (1 to 256).
    #[arg(long, default_value_t = 32)]
    grid_resolution: usize,
    /// Occupancy probability of the surface.
    #[arg(long, default_value_t = 0.5, value_parser = probability)]
    threshold: f32,
    /// Seed of the table RANSAC.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: mesh.ply, occupancy.npy, grid.json, cloud.ply, timings.json.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `complete`.
pub fn run_complete(a: CompleteArgs) -> Result<()> {
    // Checked before anything is loaded or allocated: 5000^3 query points aborted the process
    // on a failed allocation (issue 19); 256^3 is ~200 MB of points and probabilities.
    if !(1..=256).contains(&a.grid_resolution) {
        anyhow::bail!("--grid-resolution {}: must be 1 to 256", a.grid_resolution);
    }
    let t0 = Instant::now();
    let model = assets::load_completion_as(a.model.as_deref(), "model")?;
    let load_s = t0.elapsed().as_secs_f64();
    let t = Instant::now();
    let view = View::load(&a.depth, &a.camera)?;
    let (cloud, table_z) = object_cloud(&view.depth, &view.camera, &view.name, a.seed)?;
    let opts =
        CompleteOptions { resolution: a.resolution, threshold: a.threshold, carve_margin: a.carve.margin() };
    let free = opts.free_space(&view.depth, &view.camera, table_z, &view.name)?;
    let cloud_s = t.elapsed().as_secs_f64();
    let c = complete_cloud_in(&model, cloud, free, &opts)?;
    let total = cloud_s + c.encoded.encode_s + c.mesh_s;
    let mut distinct = c.encoded.latent.codes.clone();
    distinct.sort_unstable();
    distinct.dedup();
    tracing::debug!(latent_cells = c.encoded.latent.codes.len(), distinct_codes = distinct.len(), "latent");
    write_outputs(&model, &c, a.grid_resolution, &a.out, (load_s, cloud_s))?;
    println!(
        "cloud {:.3} s ({} points), encode {:.3} s, mesh {:.3} s ({} decoder evaluations, {} triangles): \
         depth -> mesh {:.3} s (model load {:.3} s)",
        cloud_s,
        c.cloud().len(),
        c.encoded.encode_s,
        c.mesh_s,
        c.evaluations,
        c.mesh.faces.len(),
        total,
        load_s
    );
    Ok(())
}

/// Which held-out views an evaluation runs on.
#[derive(Args, Debug, Clone)]
pub struct CaseArgs {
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
    /// Evaluate at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// Exit successfully even when some objects were skipped (their views could not be made).
    #[arg(long)]
    pub keep_going: bool,
}

impl CaseArgs {
    /// The dataset, split, mesh folder and limit, for evaluations that make their own views.
    pub fn parts(&self) -> (Option<&std::path::Path>, &str, Option<&std::path::Path>, Option<usize>) {
        (self.data.as_deref(), &self.split, self.meshes.as_deref(), self.limit)
    }

    /// The facade's case options.
    pub fn options(&self, views: usize, seed: u64) -> CaseOptions {
        let source = match (&self.data, &self.meshes) {
            (Some(data), _) => CaseSource::Dataset { data: data.clone(), split: self.split.clone() },
            (None, Some(dir)) => CaseSource::Meshes(dir.clone()),
            // clap requires one of them.
            (None, None) => CaseSource::Meshes(PathBuf::new()),
        };
        CaseOptions { source, views, limit: self.limit, seed }
    }
}

/// Fails after an evaluation that skipped objects, unless `--keep-going`.
pub fn skipped_policy(skipped: usize, keep_going: bool) -> Result<()> {
    if skipped > 0 && !keep_going {
        anyhow::bail!("{skipped} objects skipped (see the warnings); --keep-going accepts the others");
    }
    Ok(())
}

/// Arguments of `eval completion`.
#[derive(Args, Debug)]
pub struct EvalCompletionArgs {
    /// Completion model (default: the shipped completion-cpu).
    #[arg(long, value_name = "MODEL")]
    model: Option<PathBuf>,
    #[command(flatten)]
    cases: CaseArgs,
    /// Views per object (--meshes: rendered; --data: the first V of the dataset's views).
    #[arg(long, default_value_t = 3, value_parser = positive)]
    views: usize,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 128, value_parser = resolution)]
    resolution: usize,
    /// Uniform points for the volumetric metrics (the paper: 1M).
    #[arg(long, default_value_t = 1_000_000, value_parser = positive)]
    n_volume: usize,
    /// Surface points for the surface metrics.
    #[arg(long, default_value_t = 100_000, value_parser = positive)]
    n_points: usize,
    /// Seed of views, noise and metric sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the report (tables and per-view rows) as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Leave out the no-learning baseline (the convex hull of the cloud and its projection onto
    /// the table), which is scored on the same views by default.
    #[arg(long)]
    no_baseline: bool,
    /// Occupancy probability of the surface.
    #[arg(long, default_value_t = 0.5, value_parser = probability)]
    threshold: f32,
    #[command(flatten)]
    carve: CarveArgs,
}

/// Runs `eval completion`.
pub fn run_eval(a: EvalCompletionArgs) -> Result<()> {
    util::check_outputs(a.out.as_deref())?;
    let found = assets::locate_completion(a.model.as_deref())?;
    let model = assets::load_completion_as(a.model.as_deref(), "model")?;
    let o = CompletionEvalOptions {
        cases: a.cases.options(a.views, a.seed),
        complete: CompleteOptions {
            resolution: a.resolution,
            threshold: a.threshold,
            carve_margin: a.carve.margin(),
        },
        metrics: ShapeEvalOptions {
            n_points: a.n_points,
            n_volume: a.n_volume,
            seed: a.seed,
            ..Default::default()
        },
        baseline: !a.no_baseline,
    };
    let pb = util::progress(0, "evaluating");
    let e = evaluate(&model, &o, &util::tick(&pb))?;
    pb.finish_and_clear();
    print!("{}", e.tables(&o.cases.source.path().display().to_string(), &found.to_string()));
    if let Some(out) = &a.out {
        util::write_json(&e.report(&found.to_string()), Some(out))?;
    }
    skipped_policy(e.skipped, a.cases.keep_going)
}
