//! Grasp prediction commands: `data grasp-train` (training data for the grasp network),
//! `train grasp`, `grasp` (depth image -> ranked grasps) and `eval grasp`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use shapegrasp_completion::CompletionModel;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_grasp_net::data::EXAMPLES_DIR;
use shapegrasp_grasp_net::{
    GraspDataset, GraspExample, GraspKind, GraspMeta, GraspPredictor, GraspTrainConfig, LocalGrid,
    OccupancyGrid, PoseSampler, PredictedGrasp, Stage,
};
use shapegrasp_hand::Hand;
use shapegrasp_planner::format::{ContactRecord, GraspFile, GraspRecord};
use shapegrasp_planner::plan::{PlanParams, Planner, RobustnessParams};
use shapegrasp_planner::quality::QualityEvaluator;

use crate::cmd::completion::DEFAULT_MODEL as DEFAULT_COMPLETION;
use crate::cmd::eval_sim::{SimEval, System};
use crate::cmd::sim::SimFlags;
use crate::pipeline::{self, CompleteOptions, Completion, Encoded};
use crate::util;

/// The shipped grasp model, used when `--model` is not given.
pub const DEFAULT_GRASP_MODEL: &str = "models/grasp-cpu";
/// The default hand.
pub const DEFAULT_HAND: &str = "hands/dlr_hand2";

/// The grasp network's input: the completion's probabilities on a gravity-aligned metric cube
/// centred on the input cloud's bounding box. Cells outside the completion's unit cube (where it
/// was never trained) are empty.
pub fn occupancy_grid(
    model: &CompletionModel,
    c: &Encoded,
    resolution: usize,
    half_extent: f32,
) -> Result<OccupancyGrid> {
    let center = c.norm.invert(Vec3::ZERO).to_array();
    let grid = OccupancyGrid::try_sample(center, half_extent, resolution, |world: &[Vec3]| {
        let local: Vec<Vec3> = world.iter().map(|&p| c.norm.apply(p)).collect();
        let inside: Vec<usize> = (0..local.len()).filter(|&i| local[i].abs().max_element() <= 0.5).collect();
        let pts: Vec<Vec3> = inside.iter().map(|&i| local[i]).collect();
        let probs = model.decode(&c.latent, &pts)?;
        let mut out = vec![0.0f32; world.len()];
        for (&i, p) in inside.iter().zip(probs) {
            out[i] = p;
        }
        Ok::<_, anyhow::Error>(out)
    })?;
    Ok(grid)
}

/// Arguments of `data grasp-train`.
#[derive(Args, Debug)]
pub struct GraspTrainDataArgs {
    /// Dataset made by `data make` (its train split is used).
    #[arg(long, value_name = "DATA")]
    data: PathBuf,
    /// Completion model whose predictions on each view's Kinect cloud form the network inputs.
    #[arg(long, value_name = "MODEL", default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// Output GDATA folder (meta.json, examples/*.npz).
    #[arg(long, value_name = "GDATA")]
    out: PathBuf,
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// Views per object (the first V of the dataset's views).
    #[arg(long, default_value_t = 2)]
    views: usize,
    /// Planner labels made by `data grasps` (one `<id>.json` per object, in the dataset's world
    /// frame): used instead of planning again, so that inputs from a new completion model are
    /// cheap to remake. Objects without a file are planned.
    #[arg(long, value_name = "GRASPS")]
    labels: Option<PathBuf>,
    /// Grasps the planner keeps per object.
    #[arg(long, default_value_t = 10)]
    grasps: usize,
    /// Annealing chains of the planner.
    #[arg(long, default_value_t = 24)]
    chains: usize,
    /// Use at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// Stage-2 extra data: a trained grasp model (or stage-1 run) whose pose samples on each view
    /// are labelled by the planner at that pose (kind 1 grasps).
    #[arg(long, value_name = "MODEL")]
    sampler: Option<PathBuf>,
    /// Stage-2 extra poses per view (with --sampler).
    #[arg(long, default_value_t = 32)]
    extra: usize,
    /// Grid resolution and half extent (m) of the network input.
    #[arg(long, default_value_t = 32)]
    resolution: usize,
    /// Half edge of the input cube (m).
    #[arg(long, default_value_t = 0.18)]
    half_extent: f32,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// This process's shard (0-based); object i belongs to shard i % num-shards.
    #[arg(long, default_value_t = 0)]
    shard: usize,
    /// Number of shards.
    #[arg(long, default_value_t = 1)]
    num_shards: usize,
}

fn example_path(out: &Path, id: &str, view: usize, extra: bool) -> PathBuf {
    let suffix = if extra { "_s2" } else { "" };
    out.join(EXAMPLES_DIR).join(format!("{id}_v{view:04}{suffix}.npz"))
}

/// Runs `data grasp-train`.
pub fn run_data(a: GraspTrainDataArgs) -> Result<()> {
    if a.num_shards == 0 || a.shard >= a.num_shards {
        bail!("--shard {} of --num-shards {}: need 0 <= shard < num-shards", a.shard, a.num_shards);
    }
    let hand = Hand::load(&a.hand).with_context(|| format!("loading hand {}", a.hand.display()))?;
    let model = CompletionModel::load(&a.completion)
        .with_context(|| format!("loading completion model {}", a.completion.display()))?;
    let sampler = match &a.sampler {
        Some(p) => {
            Some(PoseSampler::load(p).with_context(|| format!("loading pose sampler {}", p.display()))?)
        }
        None => None,
    };
    let ds = Dataset::open(&a.data, "train", InputDepth::Kinect, Some(a.views))?;
    let meta = GraspMeta {
        hand: hand.name.clone(),
        dof: hand.dof(),
        joint_names: hand.dofs.iter().map(|d| d.name.clone()).collect(),
        resolution: a.resolution,
        half_extent: a.half_extent,
        // The labels are closed from the hand's postures as loaded now (`data grasps` with the
        // same hand).
        postures: Some(hand.postures.iter().map(|p| p.name.clone()).collect()),
    };
    GraspDataset::create(&a.out, &meta)?;
    let n = a.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
    let mine: Vec<usize> = (0..n).filter(|i| i % a.num_shards == a.shard).collect();
    let params = PlanParams { num_grasps: a.grasps, chains: a.chains, ..PlanParams::default() };
    let pb = util::progress(mine.len() as u64, "objects");
    let t0 = Instant::now();
    let (mut written, mut skipped, mut failed, mut grasps_total) = (0usize, 0usize, 0usize, 0usize);
    for &o in &mine {
        let obj = &ds.objects[o];
        let views = obj.views.len();
        let done = (0..views).all(|v| {
            example_path(&a.out, &obj.id, v, false).exists()
                && (sampler.is_none() || example_path(&a.out, &obj.id, v, true).exists())
        });
        if done {
            skipped += 1;
            pb.inc(1);
            continue;
        }
        let oseed = rand::Rng::next_u64(&mut rng::stream(a.seed, o as u64));
        match label_object(&ds, o, &hand, &model, sampler.as_ref(), &params, &meta, &a, oseed) {
            Ok(k) => {
                written += 1;
                grasps_total += k;
            }
            Err(e) => {
                failed += 1;
                tracing::warn!(object = %obj.id, "skipped: {e:#}");
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!(
        "shard {}/{}: {written} objects labelled ({grasps_total} planner grasps), {skipped} already done, \
         {failed} failed; {:.1} s",
        a.shard,
        a.num_shards,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// A planner label: palm pose (world), joint angles, robust quality.
pub type Label = (Pose, Vec<f32>, f32);

/// The grasps of a `data grasps` file as labels (joints in `hand`'s dof order).
pub fn read_labels(hand: &Hand, file: &Path) -> Result<Vec<Label>> {
    GraspFile::read(file)?
        .grasps
        .iter()
        .map(|r| {
            let q = hand.config_from_map(&r.joints)?;
            let rotation = shapegrasp_geometry::math::Quat::from_array(r.orientation).normalize();
            Ok((Pose::from_parts(Vec3::from_array(r.position), rotation), q, r.quality as f32))
        })
        .collect::<Result<_>>()
        .with_context(|| format!("{}: bad grasp labels", file.display()))
}

#[allow(clippy::too_many_arguments)]
fn label_object(
    ds: &Dataset,
    o: usize,
    hand: &Hand,
    model: &CompletionModel,
    sampler: Option<&PoseSampler>,
    params: &PlanParams,
    meta: &GraspMeta,
    a: &GraspTrainDataArgs,
    seed: u64,
) -> Result<usize> {
    let obj = &ds.objects[o];
    // Views of one object share its pose unless the dataset is scale-augmented: one world mesh,
    // one planner and one set of labels per distinct scale.
    let mut scales: Vec<f32> = obj.views.iter().map(|v| v.scale_z).collect();
    scales.sort_by(f32::total_cmp);
    scales.dedup();
    let mut planner_grasps = 0;
    for scale in scales {
        let views: Vec<usize> = (0..obj.views.len()).filter(|&v| obj.views[v].scale_z == scale).collect();
        let mesh = ds.world_mesh(o, views[0])?;
        let planner = Planner::new(hand, &mesh, Some(obj.views[views[0]].table_z), params.clone())?;
        let file = a.labels.as_ref().map(|d| d.join(format!("{}.json", obj.id))).filter(|f| f.is_file());
        let labels: Vec<Label> = match file {
            // `data grasps` labels the unaugmented pose only.
            Some(f) if scale == 1.0 => read_labels(hand, &f)?,
            _ => planner
                .plan(seed)?
                .0
                .iter()
                .map(|g| (g.closed.palm_pose, g.closed.q.clone(), g.quality as f32))
                .collect(),
        };
        tracing::debug!(object = %obj.id, grasps = labels.len(), "planned");
        if labels.is_empty() {
            bail!("the planner found no force-closure grasp");
        }
        planner_grasps += labels.len();
        for v in views {
            let enc = pipeline::encode_cloud(model, ds.cloud(o, v)?.as_ref().clone())?;
            let grid = occupancy_grid(model, &enc, meta.resolution, meta.half_extent)?;
            let ex = example_of(
                grid.clone(),
                labels.iter().map(|(p, q, s)| (*p, q.clone(), *s, GraspKind::Planner)),
            );
            ex.write(&example_path(&a.out, &obj.id, v, false), meta.dof)?;
            if let Some(sampler) = sampler {
                let poses = sampler.sample(&grid, a.extra, seed ^ (v as u64) << 32)?;
                let mut eval = QualityEvaluator::new(params.friction);
                let mut extra = Vec::new();
                for pose in poses {
                    if let Some(closed) = planner.close_at(&pose)? {
                        let g = planner.score(closed, &mut eval)?;
                        extra.push((
                            g.closed.palm_pose,
                            g.closed.q.clone(),
                            g.quality as f32,
                            GraspKind::Sampled,
                        ));
                    }
                }
                example_of(grid, extra.into_iter())
                    .write(&example_path(&a.out, &obj.id, v, true), meta.dof)?;
            }
        }
    }
    Ok(planner_grasps)
}

fn example_of(
    grid: OccupancyGrid,
    grasps: impl Iterator<Item = (Pose, Vec<f32>, f32, GraspKind)>,
) -> GraspExample {
    let mut ex = GraspExample {
        grid,
        positions: Vec::new(),
        orientations: Vec::new(),
        joints: Vec::new(),
        quality: Vec::new(),
        kind: Vec::new(),
    };
    for (p, q, s, k) in grasps {
        ex.positions.push(p.translation);
        ex.orientations.push(p.rotation.normalize());
        ex.joints.extend(q);
        ex.quality.push(s.max(0.0));
        ex.kind.push(k);
    }
    ex
}

/// Arguments of `train grasp`.
#[derive(Args, Debug)]
pub struct TrainGraspArgs {
    /// GDATA folder made by `data grasp-train`.
    #[arg(long, value_name = "GDATA")]
    data: PathBuf,
    /// Which stage to train: 1 (pose likelihood) or 2 (joints, correction, quality; multi-head).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=2))]
    stage: u32,
    /// Training configuration: a preset (cpu, tiny) or a JSON file (configs/grasp/*.json).
    #[arg(long, default_value = "cpu")]
    config: String,
    /// Run directory; both stages train into the same one, which then is the model directory.
    #[arg(long, value_name = "RUN")]
    out: PathBuf,
    /// Continue the stage from its latest checkpoint.
    #[arg(long)]
    resume: bool,
    /// Maximum number of epochs (overrides the configuration).
    #[arg(long)]
    epochs: Option<usize>,
    /// Steps per epoch (overrides the configuration).
    #[arg(long)]
    steps_per_epoch: Option<usize>,
    /// Stage-2 heads (overrides the configuration; 1 for the single-head ablation).
    #[arg(long)]
    heads: Option<usize>,
    /// Seed (overrides the configuration).
    #[arg(long)]
    seed: Option<u64>,
    /// Stage 2 also sees the occupancy on an N^3 lattice in the palm frame over the box the
    /// fingers sweep (computed from --hand); 0: off. A configuration setting, so give the same
    /// value to both stages of a run (stage 1 ignores it).
    #[arg(long, default_value_t = 0)]
    local_points: usize,
    /// The hand the GDATA was labelled with (for --local-points; its name and joints must match
    /// the GDATA's meta.json).
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
}

/// Runs `train grasp`.
pub fn run_train(a: TrainGraspArgs) -> Result<()> {
    let stage = Stage::from_number(a.stage).context("--stage must be 1 or 2")?;
    let mut cfg = match GraspTrainConfig::preset(&a.config) {
        Some(c) => c,
        None => GraspTrainConfig::load(Path::new(&a.config)).with_context(|| {
            format!("--config {}: neither a preset (cpu, tiny) nor a readable file", a.config)
        })?,
    };
    if let Some(e) = a.epochs {
        cfg.max_epochs = e;
    }
    if let Some(s) = a.steps_per_epoch {
        cfg.steps_per_epoch = Some(s);
    }
    if let Some(h) = a.heads {
        cfg.net.heads = h;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if a.local_points > 0 {
        let meta_file = a.data.join(shapegrasp_grasp_net::data::META_FILE);
        let meta = GraspMeta::load(&meta_file)?;
        let hand = Hand::load(&a.hand).with_context(|| format!("loading hand {}", a.hand.display()))?;
        if hand.name != meta.hand || hand.dof() != meta.dof {
            bail!(
                "--hand {} is \"{}\" with {} joints; {} was made for \"{}\" with {}",
                a.hand.display(),
                hand.name,
                hand.dof(),
                meta_file.display(),
                meta.hand,
                meta.dof
            );
        }
        let (lo, hi) = hand
            .finger_workspace()
            .with_context(|| format!("hand {} has no finger links for --local-points", a.hand.display()))?;
        cfg.net.local = Some(LocalGrid { points: a.local_points, min: lo.to_array(), max: hi.to_array() });
    }
    let pb = util::progress(0, "epoch");
    let mut last = 0;
    let outcome = shapegrasp_grasp_net::train(&a.data, stage, &cfg, &a.out, a.resume, &mut |p| {
        if p.epoch != last {
            last = p.epoch;
            pb.reset();
            pb.set_length(p.steps as u64);
            pb.set_message(format!("stage {} epoch {}", a.stage, p.epoch));
        }
        pb.set_position(p.step as u64);
    })?;
    pb.finish_and_clear();
    if let Some(m) = outcome.state.history.last() {
        tracing::info!(stage = a.stage, epochs = outcome.state.epoch, metrics = ?m, "training finished");
    }
    Ok(())
}

/// A predicted grasp checked by the analytical model.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Verified {
    /// Epsilon of the re-closed hand (0 without force closure).
    pub epsilon: f64,
    /// Robust quality (epsilon, devalued when the +-2 cm check fails).
    pub quality: f64,
    /// Whether the predicted configuration is free of the object and the table (penetration
    /// at most 2 mm).
    pub collision_free: bool,
    /// Deepest penetration of the predicted configuration (m).
    pub penetration: f32,
    /// Whether the open hand (the pre-grasp posture nearest the predicted joints, as the
    /// planner pre-shapes it over the table) at the predicted palm pose is free of the object
    /// and the table (<= 2 mm): the hand can be brought there before closing.
    pub approach_free: bool,
    /// The pre-grasp posture the fingers were closed from (index into the hand's postures).
    pub posture: usize,
    /// Whether the closed hand stays within the planner's penetration limit (1 mm into the
    /// object and the table), as the planner requires of its own grasps.
    pub admissible: bool,
}

/// Indices of the hand's postures named in `known` (a grasp model's [`GraspMeta::postures`]:
/// the grasp types of its training labels); `None` or no match: all of them.
pub fn known_postures(hand: &Hand, known: Option<&[String]>) -> Vec<usize> {
    let all = 0..hand.postures.len();
    let named: Vec<usize> = match known {
        Some(names) => all.clone().filter(|&i| names.contains(&hand.postures[i].name)).collect(),
        None => Vec::new(),
    };
    if named.is_empty() { all.collect() } else { named }
}

/// The posture of `candidates` (indices into the hand's postures) nearest `q` in joint space:
/// the grasp type a prediction is of (e.g. the DLR hand's power pre-grasp or its pinch from
/// above).
pub fn nearest_posture_among(hand: &Hand, q: &[f32], candidates: &[usize]) -> usize {
    let d = |p: &[f32]| p.iter().zip(q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
    candidates
        .iter()
        .copied()
        .min_by(|&a, &b| d(&hand.postures[a].q).total_cmp(&d(&hand.postures[b].q)))
        .unwrap_or(0)
}

/// A planner on `mesh` without the robustness check (that one is asked for per call by
/// [`verify_on`]), so that one distance grid serves screening and verification.
pub fn screening_planner<'a>(hand: &'a Hand, mesh: &'a Mesh, table_z: Option<f32>) -> Result<Planner<'a>> {
    Ok(Planner::new(hand, mesh, table_z, PlanParams { robustness: None, ..PlanParams::default() })?)
}

/// The `predicted` grasps re-ranked by the epsilon of their fingers closed by `planner` (no
/// robustness check: a screening pass several times cheaper than verification); the best
/// `keep`, ties in predicted order. What `grasp --verify --pool` keeps.
pub fn screen(
    planner: &Planner,
    hand: &Hand,
    predicted: &[PredictedGrasp],
    keep: usize,
    known: Option<&[String]>,
) -> Result<Vec<PredictedGrasp>> {
    let v = verify_on(planner, hand, predicted, None, known)?;
    let mut order: Vec<usize> = (0..predicted.len()).collect();
    order.sort_by(|&x, &y| v[y].0.epsilon.total_cmp(&v[x].0.epsilon));
    Ok(order.into_iter().take(keep).map(|i| predicted[i].clone()).collect())
}

/// Checks predicted grasps with `planner` (its mesh in the world frame, above its table): the
/// predicted configuration's penetration, then the fingers closed from the predicted palm pose
/// (from the nearest `known` posture), epsilon and, with `robust`, the pose-uncertainty check
/// (`None`: quality = epsilon). Returns the re-closed grasp records (same order).
pub fn verify_on(
    planner: &Planner,
    hand: &Hand,
    grasps: &[PredictedGrasp],
    robust: Option<&RobustnessParams>,
    known: Option<&[String]>,
) -> Result<Vec<(Verified, Option<GraspRecord>)>> {
    use rayon::prelude::*;
    let known = known_postures(hand, known);
    grasps
        .par_iter()
        .map_init(
            || QualityEvaluator::new(PlanParams::default().friction),
            |eval, g| -> Result<(Verified, Option<GraspRecord>)> {
                let pose = g.pose();
                let mut q = g.joints.clone();
                hand.clamp(&mut q);
                let pen = planner.penetration_at(&q, &pose)?;
                let penetration = pen.object.max(pen.table);
                let posture = nearest_posture_among(hand, &q, &known);
                let open = planner.penetration_at(&planner.preshape_posture(&pose, posture), &pose)?;
                let approach_free = open.object.max(open.table) <= 2e-3;
                let mut admissible = false;
                let (epsilon, quality, record) = match planner.close_at_posture(&pose, posture)? {
                    Some(closed) => {
                        admissible = planner.admissible(&closed);
                        let mut pg = planner.score_posture(closed, posture, eval)?;
                        if let Some(rp) = robust {
                            let failed = planner.robustness_failures(&pg.closed, rp)?;
                            let ok = !failed.iter().any(|&f| f);
                            pg.robust = Some(ok);
                            pg.failed_shifts = failed;
                            if !ok {
                                pg.quality = pg.epsilon * rp.factor;
                            }
                        }
                        let rec = planner.to_file(std::slice::from_ref(&pg)).grasps.pop();
                        (pg.epsilon, pg.quality, rec)
                    }
                    None => (0.0, 0.0, None),
                };
                let collision_free = penetration <= 2e-3;
                Ok((
                    Verified {
                        epsilon,
                        quality,
                        collision_free,
                        penetration,
                        approach_free,
                        posture,
                        admissible,
                    },
                    record,
                ))
            },
        )
        .collect()
}

/// A predicted grasp as a grasp-file record (predicted joints and quality; `epsilon` 0 and no
/// contacts until verified). Its execution plan: the pre-grasp posture among `known` nearest
/// the predicted joints, pre-shaped over the table as the planner would close from it, and the
/// hand's approach axis at the predicted pose.
fn record_of(
    hand: &Hand,
    meta: &GraspMeta,
    g: &PredictedGrasp,
    table_z: Option<f32>,
    known: &[usize],
) -> Result<GraspRecord> {
    let mut q = hand.pregrasp.clone();
    for (name, v) in meta.joint_names.iter().zip(&g.joints) {
        let i = hand.dof_index(name).with_context(|| format!("hand {} has no joint `{name}`", hand.name))?;
        q[i] = *v;
    }
    hand.clamp(&mut q);
    let pose = g.pose();
    let posture = &hand.postures[nearest_posture_among(hand, &q, known)];
    let clearance = 2.0 * PlanParams::default().close.touch_tolerance;
    let open = shapegrasp_planner::plan::preshape_over_table(hand, &posture.q, &pose, table_z, clearance);
    Ok(GraspRecord {
        position: g.position.to_array(),
        orientation: g.orientation.normalize().to_array(),
        joints: hand.joint_map(&q).into_iter().collect(),
        pregrasp: Some(hand.joint_map(&open).into_iter().collect()),
        approach: Some(hand.approach_world(&pose).normalize().to_array()),
        epsilon: 0.0,
        quality: g.quality as f64,
        volume: None,
        robust: None,
        sim_success: None,
        contacts: Vec::<ContactRecord>::new(),
    })
}

/// Everything the `grasp` pipeline produced.
pub struct GraspRun {
    /// The completion.
    pub completion: Completion,
    /// The predictions, in the order of `file.grasps` (best predicted quality first; with
    /// verification, best verified quality first).
    pub predicted: Vec<PredictedGrasp>,
    /// The grasp file (world frame).
    pub file: GraspFile,
    /// Verification of the top grasps on the completed mesh, when asked.
    pub verified: Vec<Verified>,
    /// Stage timings (s).
    pub timings: BTreeMap<String, f64>,
}

/// Options of [`run_pipeline`].
pub struct PipelineOptions {
    /// Poses sampled from stage 1.
    pub n: usize,
    /// Grasps kept (best predicted quality first).
    pub top: usize,
    /// Verify the kept grasps on the completed mesh.
    pub verify: bool,
    /// With `verify`: screen this many best predictions on the completed mesh first (epsilon
    /// of the closed fingers) and keep the `top` best of them; 0 or <= `top`: no screening.
    pub pool: usize,
    /// Mesh extraction resolution.
    pub resolution: usize,
    /// Seed of sampling and RANSAC.
    pub seed: u64,
}

/// Depth image -> cloud -> completion -> grid -> stage 1 -> stage 2 -> ranked grasps.
pub fn run_pipeline(
    depth: &shapegrasp_sensor::DepthImage,
    camera: &shapegrasp_sensor::Camera,
    name: &str,
    completion_model: &CompletionModel,
    predictor: &GraspPredictor,
    hand: &Hand,
    opts: &PipelineOptions,
) -> Result<GraspRun> {
    let t = Instant::now();
    let (cloud, table_z) = pipeline::object_cloud(depth, camera, name, opts.seed)?;
    let cloud_s = t.elapsed().as_secs_f64();
    let mut run = run_on_cloud(cloud, table_z, completion_model, predictor, hand, opts)?;
    run.timings.insert("cloud_s".to_string(), cloud_s);
    let total = run.timings.iter().filter(|(k, _)| {
        !matches!(k.as_str(), "verify_setup_s" | "verify_s" | "screen_s" | "depth_to_grasps_s")
    });
    let total: f64 = total.map(|(_, v)| v).sum();
    run.timings.insert("depth_to_grasps_s".to_string(), total);
    Ok(run)
}

/// The pipeline from a segmented object cloud (world frame) and the table height under it.
pub fn run_on_cloud(
    cloud: Vec<Vec3>,
    table_z: Option<f32>,
    completion_model: &CompletionModel,
    predictor: &GraspPredictor,
    hand: &Hand,
    opts: &PipelineOptions,
) -> Result<GraspRun> {
    let known = predictor.meta().postures.as_deref();
    let mut timings = BTreeMap::new();
    let c = pipeline::complete_cloud(
        completion_model,
        cloud,
        &CompleteOptions { resolution: opts.resolution, threshold: 0.5 },
    )?;
    timings.insert("encode_s".to_string(), c.timings.encode_s);
    timings.insert("mesh_s".to_string(), c.timings.mesh_s);
    let t = Instant::now();
    let cfg = predictor.config();
    let grid = occupancy_grid(completion_model, &c.encoded, cfg.resolution, cfg.half_extent)?;
    timings.insert("grid_s".to_string(), t.elapsed().as_secs_f64());
    let t = Instant::now();
    let mut predicted = predictor.predict(&grid, opts.n, opts.seed)?;
    timings.insert("grasp_network_s".to_string(), t.elapsed().as_secs_f64());
    let planner = if opts.verify && !c.mesh.faces.is_empty() {
        let t = Instant::now();
        let p = screening_planner(hand, &c.mesh, table_z)?;
        timings.insert("verify_setup_s".to_string(), t.elapsed().as_secs_f64());
        Some(p)
    } else {
        None
    };
    if let Some(planner) = planner.as_ref().filter(|_| opts.pool > opts.top) {
        let t = Instant::now();
        predicted.truncate(opts.pool);
        predicted = screen(planner, hand, &predicted, opts.top, known)?;
        timings.insert("screen_s".to_string(), t.elapsed().as_secs_f64());
    }
    predicted.truncate(opts.top);
    let meta = predictor.meta();
    let postures = known_postures(hand, known);
    let mut records = predicted
        .iter()
        .map(|g| record_of(hand, meta, g, table_z, &postures))
        .collect::<Result<Vec<GraspRecord>>>()?;
    let mut verified = Vec::new();
    if let Some(planner) = &planner {
        let t = Instant::now();
        let v = verify_on(planner, hand, &predicted, Some(&RobustnessParams::default()), known)?;
        // The verified grasp replaces the prediction: its pose (after any back-off), joints
        // (closed onto the completed surface), epsilon, robust quality and contacts belong
        // together, and its joints do not reach into the completed shape as the regressed
        // ones usually do. A hand that could not be freed, or closes deeper than the planner's
        // 1 mm limit, keeps the prediction and scores 0. Re-ranked by the verified robust
        // quality (the file is sorted best first).
        for (rec, (ver, closed)) in records.iter_mut().zip(&v) {
            match closed {
                Some(cl) if ver.admissible => *rec = cl.clone(),
                _ => (rec.epsilon, rec.quality) = (0.0, 0.0),
            }
        }
        let mut order: Vec<usize> = (0..records.len()).collect();
        order.sort_by(|&x, &y| records[y].quality.total_cmp(&records[x].quality));
        records = order.iter().map(|&i| records[i].clone()).collect();
        predicted = order.iter().map(|&i| predicted[i].clone()).collect();
        verified = order.iter().map(|&i| v[i].0.clone()).collect();
        timings.insert("verify_s".to_string(), t.elapsed().as_secs_f64());
    }
    let file = GraspFile { hand: hand.name.clone(), frame: "world".into(), grasps: records, timings: None };
    Ok(GraspRun { completion: c, predicted, file, verified, timings })
}

/// Arguments of `grasp`.
#[derive(Args, Debug)]
pub struct GraspArgs {
    /// Depth image (16-bit PNG with the camera's depth_scale, or float32 .npy in metres).
    #[arg(long)]
    depth: PathBuf,
    /// Camera JSON (intrinsics and world_from_camera pose).
    #[arg(long)]
    camera: PathBuf,
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// Completion model directory.
    #[arg(long, default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// Grasp model directory (config.json, meta.json, stage1.bpk, stage2.bpk).
    #[arg(long, default_value = DEFAULT_GRASP_MODEL)]
    model: PathBuf,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Grasps written (best predicted quality first).
    #[arg(long, default_value_t = 100)]
    top: usize,
    /// Verify and refine the written grasps with the analytical model on the completed mesh:
    /// the fingers are closed from the predicted pose (from the pre-grasp posture nearest the
    /// predicted joints), and the written grasp is that closed one (pose, joints, contacts,
    /// epsilon, +-2 cm robust quality) instead of the regressed joints, ranked by that quality.
    #[arg(long)]
    verify: bool,
    /// With --verify: first screen this many best predictions on the completed mesh (fingers
    /// closed, epsilon, no robustness check) and verify the --top best of them (0 or <= --top:
    /// verify the --top best predictions only). With the shipped models 50 raises the
    /// force-closure rate of the top 10 on the true meshes from about 29 to 50 % (YCB) and 47
    /// to 71 % (procedural validation objects), for about 0.2 s per 10 screened grasps on 2
    /// cores. Ignored without --verify.
    #[arg(long, default_value_t = 0)]
    pool: usize,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 64)]
    resolution: usize,
    /// Seed of pose sampling and table RANSAC.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output grasp JSON (world frame).
    #[arg(long)]
    out: PathBuf,
    /// Also write the completed mesh (world frame) here.
    #[arg(long)]
    mesh_out: Option<PathBuf>,
}

/// Loads the models of the grasp pipeline; errors name the directory.
pub fn load_models(
    completion: &Path,
    grasp: &Path,
    hand: &Path,
) -> Result<(CompletionModel, GraspPredictor, Hand)> {
    let c = CompletionModel::load(completion)
        .with_context(|| format!("loading completion model {}", completion.display()))?;
    let h = Hand::load(hand).with_context(|| format!("loading hand {}", hand.display()))?;
    let g = load_grasp_model(grasp, &h)?;
    Ok((c, g, h))
}

/// Loads a grasp model directory and checks it was trained for `hand`.
pub fn load_grasp_model(dir: &Path, hand: &Hand) -> Result<GraspPredictor> {
    let g = GraspPredictor::load(dir).with_context(|| format!("loading grasp model {}", dir.display()))?;
    let joints: Vec<&str> = hand.dofs.iter().map(|d| d.name.as_str()).collect();
    g.meta().check_hand(&hand.name, &joints, &dir.join(shapegrasp_grasp_net::data::META_FILE))?;
    Ok(g)
}

/// Runs `grasp`.
pub fn run_grasp(a: GraspArgs) -> Result<()> {
    // Output folders checked before any work, so that a bad --mesh-out fails before --out is
    // written (issue 19, item 13).
    for p in std::iter::once(&a.out).chain(a.mesh_out.as_ref()) {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty())
            && !dir.is_dir()
        {
            bail!("{}: folder {} does not exist", p.display(), dir.display());
        }
    }
    let t = Instant::now();
    let (cm, gm, hand) = load_models(&a.completion, &a.model, &a.hand)?;
    let load_s = t.elapsed().as_secs_f64();
    let (depth, camera) = pipeline::load_view(&a.depth, &a.camera)?;
    let opts = PipelineOptions {
        n: a.n,
        top: a.top,
        verify: a.verify,
        pool: a.pool,
        resolution: a.resolution,
        seed: a.seed,
    };
    let mut run = run_pipeline(&depth, &camera, &a.depth.display().to_string(), &cm, &gm, &hand, &opts)?;
    run.timings.insert("model_load_s".into(), load_s);
    run.file.timings = Some(run.timings.clone());
    run.file.validate(&a.out.display().to_string())?;
    util::write_json(&run.file, Some(&a.out))?;
    if let Some(m) = &a.mesh_out {
        if run.completion.mesh.faces.is_empty() {
            tracing::warn!("the completion is empty: {} not written", m.display());
        } else if let Err(e) = shapegrasp_geometry::io::save_mesh(m, &run.completion.mesh) {
            // One run, one outcome: no grasp file without the mesh that was asked for.
            let _ = std::fs::remove_file(&a.out);
            return Err(e.into());
        }
    }
    let line: Vec<String> = run.timings.iter().map(|(k, v)| format!("{k} {v:.3}")).collect();
    println!("{} grasps -> {}; {}", run.file.grasps.len(), a.out.display(), line.join(", "));
    if !run.verified.is_empty() {
        let n = run.verified.len() as f64;
        let fc = run.verified.iter().filter(|v| v.epsilon > 0.0).count() as f64 / n;
        let free = run.verified.iter().filter(|v| v.collision_free).count() as f64 / n;
        println!(
            "verified on the completed mesh: force closure {:.0} %, collision-free {:.0} %",
            100.0 * fc,
            100.0 * free
        );
    }
    Ok(())
}

/// Arguments of `eval grasp`.
#[derive(Args, Debug)]
pub struct EvalGraspArgs {
    /// Grasp model directory.
    #[arg(long, default_value = DEFAULT_GRASP_MODEL)]
    model: PathBuf,
    /// Completion model directory.
    #[arg(long, default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// A dataset made by `data make` (evaluates --split of it, on its Kinect views).
    #[arg(long, conflicts_with = "meshes", required_unless_present = "meshes")]
    data: Option<PathBuf>,
    /// Dataset split.
    #[arg(long, default_value = "val")]
    split: String,
    /// A folder of meshes in metres (e.g. YCB): each on a table, seen from --views Kinect views.
    #[arg(long)]
    meshes: Option<PathBuf>,
    /// Views per object.
    #[arg(long, default_value_t = 1)]
    views: usize,
    /// Evaluate at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// Poses sampled from stage 1 per view.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Best predicted grasps checked on the true mesh per view.
    #[arg(long, default_value_t = 10)]
    top: usize,
    /// Screen this many best predictions on the completed mesh first (as `grasp --verify
    /// --pool`) and check the --top best of them (0: the --top best predictions).
    #[arg(long, default_value_t = 0)]
    pool: usize,
    /// Mesh extraction resolution of the completion.
    #[arg(long, default_value_t = 64)]
    resolution: usize,
    /// Seed of views, noise and sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the report (summary and per-view rows) as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The paper's protocol in physics instead: each object grasped --rotations times, turned
    /// randomly about the up axis, one Kinect view each; the --top best grasps of every
    /// --systems system executed in the simulator on the true mesh; top-1 and top-K success per
    /// object and overall (--views is ignored; --pool is the verify-pool system's pool).
    #[arg(long)]
    sim: bool,
    /// With --sim: grasps of each object, each with a random turn about the up axis.
    #[arg(long, default_value_t = 10)]
    rotations: usize,
    /// With --sim: the systems to execute (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [System::Network, System::Verify, System::VerifyPool, System::Plan])]
    systems: Vec<System>,
    #[command(flatten)]
    sim_flags: SimFlags,
}

#[derive(Serialize)]
struct GraspEvalRow {
    object: String,
    view: usize,
    checked: usize,
    force_closure: f64,
    collision_free: f64,
    force_closure_and_free: f64,
    approach_free: f64,
    force_closure_and_approach_free: f64,
    refined_collision_free: f64,
    refined_force_closure_and_collision_free: f64,
    mean_robust_quality: f64,
    best_robust_quality: f64,
    seconds: f64,
}

/// Whether a grasp record (its joints at its pose) penetrates the mesh of `planner` and its
/// table by at most 2 mm: how the `grasp --verify` output (fingers closed onto the completed
/// mesh) fares against the TRUE mesh.
pub fn record_collision_free(hand: &Hand, planner: &Planner, record: &GraspRecord) -> Result<bool> {
    let q = hand.config_from_map(&record.joints)?;
    let pen = planner.penetration_at(&q, &record_pose(record))?;
    Ok(pen.object.max(pen.table) <= 2e-3)
}

/// The palm pose of a grasp record.
pub fn record_pose(r: &GraspRecord) -> Pose {
    let rotation = shapegrasp_geometry::math::Quat::from_array(r.orientation).normalize();
    Pose::from_parts(Vec3::from_array(r.position), rotation)
}

/// Runs `eval grasp`: for the top-K predicted grasps of each view, the fraction in force closure
/// (epsilon > 0 after closing the fingers from the predicted pose on the TRUE mesh), the fraction
/// whose predicted configuration is collision-free, both, and the mean robust quality.
pub fn run_eval(a: EvalGraspArgs) -> Result<()> {
    if a.sim {
        return crate::cmd::eval_sim::run(SimEval {
            model: &a.model,
            completion: &a.completion,
            hand: &a.hand,
            data: a.data.as_deref(),
            split: &a.split,
            meshes: a.meshes.as_deref(),
            limit: a.limit,
            rotations: a.rotations,
            n: a.n,
            top: a.top,
            pool: if a.pool == 0 { 50 } else { a.pool },
            resolution: a.resolution,
            seed: a.seed,
            systems: a.systems.clone(),
            params: a.sim_flags.params()?,
            out: a.out.as_deref(),
        });
    }
    let (cm, gm, hand) = load_models(&a.completion, &a.model, &a.hand)?;
    let known = gm.meta().postures.as_deref();
    let cases = crate::cmd::completion::eval_cases(
        a.data.as_deref(),
        &a.split,
        a.meshes.as_deref(),
        a.views,
        a.limit,
        a.seed,
    )?;
    let opts = PipelineOptions {
        n: a.n,
        top: a.top.max(a.pool),
        verify: false,
        pool: 0,
        resolution: a.resolution,
        seed: a.seed,
    };
    let mut rows = Vec::new();
    let skipped = crate::cmd::completion::for_each_case(&cases, |c| {
        let t = Instant::now();
        let mut run = run_on_cloud(c.cloud, c.table_z, &cm, &gm, &hand, &opts)?;
        let mut seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let on_completion = if run.completion.mesh.faces.is_empty() {
            None
        } else {
            Some(screening_planner(&hand, &run.completion.mesh, c.table_z)?)
        };
        if let Some(p) = on_completion.as_ref().filter(|_| a.pool > a.top) {
            run.predicted = screen(p, &hand, &run.predicted, a.top, known)?;
        }
        run.predicted.truncate(a.top);
        if a.pool > a.top {
            // The screening is part of the pipeline that produced the checked grasps.
            seconds += t.elapsed().as_secs_f64();
        }
        let gt = screening_planner(&hand, &c.gt, c.table_z)?;
        let checks = verify_on(&gt, &hand, &run.predicted, Some(&RobustnessParams::default()), known)?;
        let k = checks.len().max(1) as f64;
        let frac = |f: &dyn Fn(&Verified) -> bool| checks.iter().filter(|(v, _)| f(v)).count() as f64 / k;
        // The fingers closed onto the completed mesh, as `grasp --verify` writes them (here
        // without its 1 mm admissibility rule). Hands that could not be freed there (or an
        // empty completion) count as colliding.
        let refined = match &on_completion {
            None => vec![(Verified::default(), None); run.predicted.len()],
            Some(p) => verify_on(p, &hand, &run.predicted, None, known)?,
        };
        let refined_free: Vec<bool> = refined
            .iter()
            .map(|(_, r)| r.as_ref().map_or(Ok(false), |r| record_collision_free(&hand, &gt, r)))
            .collect::<Result<_>>()?;
        let count = |f: &dyn Fn(usize) -> bool| (0..checks.len()).filter(|&i| f(i)).count() as f64 / k;
        rows.push(GraspEvalRow {
            object: c.name,
            view: c.view,
            checked: checks.len(),
            force_closure: frac(&|v| v.epsilon > 0.0),
            collision_free: frac(&|v| v.collision_free),
            force_closure_and_free: frac(&|v| v.epsilon > 0.0 && v.collision_free),
            approach_free: frac(&|v| v.approach_free),
            force_closure_and_approach_free: frac(&|v| v.epsilon > 0.0 && v.approach_free),
            refined_collision_free: count(&|i| refined_free[i]),
            refined_force_closure_and_collision_free: count(&|i| {
                refined_free[i] && checks[i].0.epsilon > 0.0
            }),
            mean_robust_quality: checks.iter().map(|(v, _)| v.quality).sum::<f64>() / k,
            best_robust_quality: checks.iter().map(|(v, _)| v.quality).fold(0.0, f64::max),
            seconds,
        });
        Ok(())
    })?;
    if rows.is_empty() {
        bail!("no view could be evaluated ({skipped} skipped)");
    }
    let n = rows.len() as f64;
    let mean = |f: fn(&GraspEvalRow) -> f64| rows.iter().map(f).sum::<f64>() / n;
    let summary = serde_json::json!({
        "views": rows.len(), "skipped": skipped, "top": a.top, "pool": a.pool, "poses": a.n,
        "force_closure": mean(|r| r.force_closure), "collision_free": mean(|r| r.collision_free),
        "force_closure_and_collision_free": mean(|r| r.force_closure_and_free),
        "approach_free": mean(|r| r.approach_free),
        "force_closure_and_approach_free": mean(|r| r.force_closure_and_approach_free),
        "refined_collision_free": mean(|r| r.refined_collision_free),
        "refined_force_closure_and_collision_free": mean(|r| r.refined_force_closure_and_collision_free),
        "mean_robust_quality": mean(|r| r.mean_robust_quality),
        "best_robust_quality": mean(|r| r.best_robust_quality),
        "seconds_per_view": mean(|r| r.seconds),
    });
    println!(
        "{} views ({} skipped), top {} of {} poses each, checked on the true meshes:\n\
         | force closure % | collision-free % | both % | approach-free % | force closure and approach-free % | \
         refined collision-free % | force closure and refined collision-free % | mean robust quality | best robust quality | s / view |\n\
         |---|---|---|---|---|---|---|---|---|---|\n| {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.4} | {:.4} | {:.2} |",
        rows.len(),
        skipped,
        a.top,
        a.n,
        100.0 * mean(|r| r.force_closure),
        100.0 * mean(|r| r.collision_free),
        100.0 * mean(|r| r.force_closure_and_free),
        100.0 * mean(|r| r.approach_free),
        100.0 * mean(|r| r.force_closure_and_approach_free),
        100.0 * mean(|r| r.refined_collision_free),
        100.0 * mean(|r| r.refined_force_closure_and_collision_free),
        mean(|r| r.mean_robust_quality),
        mean(|r| r.best_robust_quality),
        mean(|r| r.seconds)
    );
    if let Some(out) = &a.out {
        util::write_json(&serde_json::json!({"summary": summary, "rows": rows}), Some(out))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Screening keeps the prediction whose fingers close into force closure on the mesh over
    /// a better-ranked one that touches nothing, and verification writes the closed grasp.
    #[test]
    fn screening_prefers_grasps_that_close_on_the_mesh() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2");
        let hand = Hand::load(&dir).unwrap();
        let sphere = shapegrasp_geometry::primitives::icosphere(0.04, 3);
        let good = hand.pose_facing(Vec3::ZERO, Vec3::NEG_Z, 0.0, 0.0);
        let predicted = |pose: Pose, quality: f32| PredictedGrasp {
            position: pose.translation,
            orientation: pose.rotation,
            joints: hand.pregrasp.clone(),
            quality,
            head: 0,
        };
        let far = Pose::from_parts(good.translation + Vec3::new(0.5, 0.0, 0.0), good.rotation);
        let grasps = vec![predicted(far, 1.0), predicted(good, 0.5)];
        let planner = screening_planner(&hand, &sphere, None).unwrap();
        let v = verify_on(&planner, &hand, &grasps, None, None).unwrap();
        assert_eq!(v[0].0.epsilon, 0.0, "the far hand touches nothing");
        assert!(v[0].1.as_ref().is_none_or(|r| r.contacts.is_empty()));
        assert!(v[1].0.epsilon > 0.0, "the hand around the sphere closes into force closure");
        let rec = v[1].1.as_ref().unwrap();
        assert!(rec.contacts.len() >= 3 && rec.epsilon == v[1].0.epsilon);
        let kept = screen(&planner, &hand, &grasps, 1, None).unwrap();
        assert_eq!(kept, vec![grasps[1].clone()]);
    }

    fn nearest_known_posture(hand: &Hand, q: &[f32], known: Option<&[String]>) -> usize {
        nearest_posture_among(hand, q, &known_postures(hand, known))
    }

    #[test]
    fn nearest_posture_recognises_each_pre_grasp() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../hands/dlr_hand2");
        let hand = Hand::load(&dir).unwrap();
        assert!(hand.postures.len() >= 3, "the DLR hand has a power, a pinch and a tabletop pre-grasp");
        for (i, p) in hand.postures.iter().enumerate() {
            assert_eq!(nearest_known_posture(&hand, &p.q, None), i, "posture {}", p.name);
            // A small perturbation keeps the type.
            let q: Vec<f32> = p.q.iter().map(|x| x + 0.02).collect();
            assert_eq!(nearest_known_posture(&hand, &q, None), i);
        }
        // A model trained on labels of the first two postures never gets the third.
        let known: Vec<String> = hand.postures[..2].iter().map(|p| p.name.clone()).collect();
        let third = &hand.postures[2].q;
        assert!(nearest_known_posture(&hand, third, Some(&known)) < 2);
        assert_eq!(nearest_known_posture(&hand, &hand.postures[1].q, Some(&known)), 1);
        // Unknown names fall back to all postures.
        assert_eq!(nearest_known_posture(&hand, third, Some(&["nothing".to_string()])), 2);
    }
}
