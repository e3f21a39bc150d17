//! `eval heads`: stage 2 alone at the planner's labelled poses, to compare grasp models (the
//! paper's multi-head argument: one head regresses the mean of several valid finger
//! configurations, and the mean of two valid configurations can reach into the object).
//!
//! Every model sees the same inputs: the completion's grid of each held-out view and the
//! planner's labelled palm poses of its object. Per model it reports how far the chosen head's
//! joints are from the label and how often that configuration, placed at the labelled pose on the
//! TRUE mesh, penetrates the object or the table. "Ambiguous" poses are those where the first
//! model (normally the multi-head one) gives two distinct likely finger configurations.
//!
//! A second, model-free set answers the paper's butter-box question directly: "planner-ambiguous"
//! poses are labelled poses where the fingers closed from another of the model's pre-grasp
//! postures, at the same palm pose, also make a valid grasp (no back-off, within the planner's
//! penetration limit, force closure) with different joints. Both configurations are right there,
//! so a prediction is scored against the nearer one, and the mean of the two (what one head
//! regressing both would learn) is reported as well.
//!
//! A third set looks for the jump across neighbouring poses that the butter box shows (a finger
//! that lands on the box at one pose and passes beside it at the next): "jump" poses are
//! labelled poses where the fingers closed from the label's posture at a slightly moved palm pose
//! (seeded, up to `--jitter` and `--jitter-deg`) make a valid closing with joints further than
//! `--spread` from the label. A network fitting the pose -> joints map smoothly averages across
//! the jump; the mean of the two configurations placed at the label's pose shows what that costs.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use shapegrasp_completion::CompletionModel;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::math::Pose;
use shapegrasp_grasp_net::GraspPredictor;
use shapegrasp_hand::{ClosedGrasp, Hand};
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_planner::quality::QualityEvaluator;

use crate::cmd::completion::DEFAULT_MODEL as DEFAULT_COMPLETION;
use crate::cmd::grasp::{
    DEFAULT_HAND, known_postures, load_grasp_model, nearest_posture_among, occupancy_grid, read_labels,
};
use crate::{pipeline, util};

/// Arguments of `eval heads`.
#[derive(Args, Debug)]
pub struct EvalHeadsArgs {
    /// Grasp models to compare (repeat the flag); the first one defines the ambiguous poses.
    #[arg(long = "model", value_name = "MODEL", required = true)]
    models: Vec<PathBuf>,
    /// Completion model that makes the input grids.
    #[arg(long, value_name = "MODEL", default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// Dataset made by `data make`.
    #[arg(long, value_name = "DATA")]
    data: PathBuf,
    /// Planner labels made by `data grasps` (one `<id>.json` per object); objects without one
    /// are skipped.
    #[arg(long, value_name = "GRASPS")]
    labels: PathBuf,
    /// Dataset split.
    #[arg(long, default_value = "val")]
    split: String,
    /// Views per object (the first V).
    #[arg(long, default_value_t = 2)]
    views: usize,
    /// Evaluate at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// A pose is ambiguous when two heads of the first model, each with probability at least
    /// this, predict joints further apart than --spread.
    #[arg(long, default_value_t = 0.1)]
    min_probability: f32,
    /// RMS joint difference (rad) between two likely heads that makes a pose ambiguous.
    #[arg(long, default_value_t = 0.25)]
    spread: f32,
    /// Back-off (m) up to which another posture's closing still counts as the same palm pose
    /// (planner-ambiguous poses).
    #[arg(long, default_value_t = 2e-3)]
    same_pose: f32,
    /// Moved palm poses tried per label for jump poses.
    #[arg(long, default_value_t = 8)]
    neighbours: usize,
    /// Largest palm shift (m, per axis) of the moved poses.
    #[arg(long, default_value_t = 1e-2)]
    jitter: f32,
    /// Largest palm rotation (degrees, per axis of the rotation vector) of the moved poses.
    #[arg(long, default_value_t = 5.0)]
    jitter_deg: f32,
    /// Seed of the moved poses.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Penetration (m) above which a configuration counts as colliding.
    #[arg(long, default_value_t = 2e-3)]
    collision: f32,
    /// Penetration (m) above which a configuration counts as reaching deep into the object
    /// (a finger through it, the failure the multi-head output is meant to prevent).
    #[arg(long, default_value_t = 1e-2)]
    deep: f32,
    /// Write the report as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Per-model sums over a set of poses.
#[derive(Default, Clone, Serialize)]
struct Tally {
    poses: usize,
    joint_sq: f64,
    colliding: usize,
    deep: usize,
    penetration: f64,
    /// Sum over poses of (prediction - label) per joint.
    bias: Vec<f64>,
}

/// Mean squared joint difference (rad^2).
fn joint_mse(q: &[f32], label: &[f32]) -> f64 {
    q.iter().zip(label).map(|(a, b)| f64::from(a - b).powi(2)).sum::<f64>() / q.len().max(1) as f64
}

/// RMS joint difference (rad).
fn joint_rms(a: &[f32], b: &[f32]) -> f32 {
    joint_mse(a, b).sqrt() as f32
}

/// Whether `closed` is a valid closing at the palm pose it was started from: no back-off beyond
/// `same_pose` (m) and within `planner`'s penetration limit.
fn valid_closing(planner: &Planner, closed: &ClosedGrasp, same_pose: f32) -> bool {
    closed.backoff <= same_pose && planner.admissible(closed)
}

/// The valid finger configurations at a labelled palm pose other than the label's own: the
/// fingers closed from each of `postures` at `pose`, kept when the hand did not have to back off
/// more than `same_pose`, stays within the planner's penetration limit, holds the object in force
/// closure, and differs from the label by more than `spread` (RMS rad) and from the ones already
/// kept.
fn alternatives(
    planner: &Planner,
    pose: &Pose,
    label: &[f32],
    postures: &[usize],
    (same_pose, spread): (f32, f32),
    eval: &mut QualityEvaluator,
) -> Result<Vec<Vec<f32>>> {
    let mut out: Vec<Vec<f32>> = Vec::new();
    for &s in postures {
        let Some(closed) = planner.close_at_posture(pose, s)? else { continue };
        if !valid_closing(planner, &closed, same_pose)
            || joint_rms(&closed.q, label) <= spread
            || out.iter().any(|q| joint_rms(q, &closed.q) <= spread)
        {
            continue;
        }
        let q = closed.q.clone();
        if planner.score_posture(closed, s, eval)?.epsilon > 0.0 {
            out.push(q);
        }
    }
    Ok(out)
}

/// The first valid closing (no back-off beyond `same_pose`, within the penetration limit) from
/// `posture` at a palm pose moved from `pose` by at most `jitter` (m, per axis) and `jitter_rad`
/// (per rotation-vector axis) whose joints differ from `label` by more than `spread`; `tries`
/// moved poses, drawn from `seed`.
#[allow(clippy::too_many_arguments)]
fn jump(
    planner: &Planner,
    pose: &Pose,
    label: &[f32],
    posture: usize,
    tries: usize,
    (jitter, jitter_rad): (f32, f32),
    (same_pose, spread): (f32, f32),
    seed: u64,
) -> Result<Option<Vec<f32>>> {
    use rand::RngExt;
    use shapegrasp_geometry::math::{Quat, Vec3};
    let mut rng = shapegrasp_geometry::rng::seeded(seed);
    let mut u = || 2.0 * rng.random::<f32>() - 1.0;
    for _ in 0..tries {
        let d = Vec3::new(u(), u(), u()) * jitter;
        let w = Vec3::new(u(), u(), u()) * jitter_rad;
        let moved = Pose::from_parts(pose.translation + d, Quat::from_scaled_axis(w) * pose.rotation);
        let Some(closed) = planner.close_at_posture(&moved, posture)? else { continue };
        if valid_closing(planner, &closed, same_pose) && joint_rms(&closed.q, label) > spread {
            return Ok(Some(closed.q));
        }
    }
    Ok(None)
}

/// Element-wise mean of configurations.
fn mean_config(configs: &[Vec<f32>]) -> Vec<f32> {
    let n = configs.len().max(1) as f32;
    let mut mean = vec![0f32; configs.first().map_or(0, Vec::len)];
    for c in configs {
        for (m, x) in mean.iter_mut().zip(c) {
            *m += x / n;
        }
    }
    mean
}

/// Prints the table of one pose set: a title line with the set's size (of `labels`) and the
/// figures of its mean configurations (`mean`), then one row per model (`names`: path, heads)
/// from `sets`, with an optional last column.
fn print_set(
    title: &str,
    rmse_header: &str,
    (mean, labels): (&Tally, usize),
    names: &[(String, usize)],
    sets: &[&Tally],
    extra: Option<(&str, &[f64])>,
) {
    let (extra_header, extra_rule) = extra.map_or((String::new(), ""), |(h, _)| (format!(" {h} |"), "---|"));
    println!(
        "\n{title}: {} of {labels} labels; their mean configuration: {:.1} % colliding, {:.1} % deep, \
         {:.2} mm mean penetration\n\
         | model | heads | poses x views | {rmse_header} | colliding % | deep % | mean penetration (mm) |{extra_header}\n\
         |---|---|---|---|---|---|---|{extra_rule}",
        mean.poses,
        100.0 * mean.colliding(),
        100.0 * mean.deep(),
        mean.mean_penetration_mm(),
    );
    for (i, ((name, heads), t)) in names.iter().zip(sets).enumerate() {
        let last = extra.map_or(String::new(), |(_, v)| format!(" {:.1} |", 100.0 * v[i]));
        println!(
            "| {name} | {heads} | {} | {:.3} | {:.1} | {:.1} | {:.2} |{last}",
            t.poses,
            t.joint_rmse(),
            100.0 * t.colliding(),
            100.0 * t.deep(),
            t.mean_penetration_mm(),
        );
    }
}

impl Tally {
    fn add(&mut self, q: &[f32], label: &[f32], penetration: f32, thresholds: (f32, f32)) {
        self.poses += 1;
        self.joint_sq += joint_mse(q, label);
        self.penetration += f64::from(penetration);
        self.colliding += usize::from(penetration > thresholds.0);
        self.deep += usize::from(penetration > thresholds.1);
        self.bias.resize(q.len(), 0.0);
        for (b, (x, l)) in self.bias.iter_mut().zip(q.iter().zip(label)) {
            *b += f64::from(x - l);
        }
    }

    fn n(&self) -> f64 {
        self.poses.max(1) as f64
    }

    fn joint_rmse(&self) -> f64 {
        (self.joint_sq / self.n()).sqrt()
    }

    fn colliding(&self) -> f64 {
        self.colliding as f64 / self.n()
    }

    fn deep(&self) -> f64 {
        self.deep as f64 / self.n()
    }

    fn mean_penetration_mm(&self) -> f64 {
        1e3 * self.penetration / self.n()
    }

    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "poses": self.poses,
            "joint_rmse_rad": self.joint_rmse(),
            "colliding": self.colliding(),
            "deep": self.deep(),
            "joint_bias_rad": self.bias.iter().map(|b| b / self.n()).collect::<Vec<_>>(),
            "mean_penetration_mm": self.mean_penetration_mm(),
        })
    }
}

/// Runs `eval heads`.
pub fn run(a: EvalHeadsArgs) -> Result<()> {
    let hand = Hand::load(&a.hand).with_context(|| format!("loading hand {}", a.hand.display()))?;
    let completion = CompletionModel::load(&a.completion)
        .with_context(|| format!("loading completion model {}", a.completion.display()))?;
    let models: Vec<GraspPredictor> =
        a.models.iter().map(|m| load_grasp_model(m, &hand)).collect::<Result<_>>()?;
    let (res, half) = (models[0].meta().resolution, models[0].meta().half_extent);
    if models.iter().any(|m| m.meta().resolution != res || m.meta().half_extent != half) {
        bail!("the models expect different input grids; compare models trained on the same GDATA");
    }
    let ds = Dataset::open(&a.data, &a.split, InputDepth::Kinect, Some(a.views))?;
    let n = a.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
    let th = (a.collision, a.deep);
    // [model][0 = all, 1 = ambiguous, 2 = all with the head nearest the label (oracle),
    //  3 = planner-ambiguous, against the nearest valid configuration, 4 = jump poses]
    let mut tallies = vec![std::array::from_fn::<Tally, 5, _>(|_| Tally::default()); models.len()];
    // Per model: poses where the largest logit picked the head nearest the label.
    let mut logit_hits = vec![0usize; models.len()];
    let mut labels_tally = Tally::default();
    // Planner-ambiguous poses: the mean of the label and its alternatives, scored against the label.
    let mut mean_tally = Tally::default();
    // Jump poses: the mean of the label and the moved pose's configuration, at the label's pose.
    let mut jump_mean_tally = Tally::default();
    let known = known_postures(&hand, models[0].meta().postures.as_deref());
    let jitter = (a.jitter, a.jitter_deg.to_radians());
    let mut eval = QualityEvaluator::new(PlanParams::default().friction);
    let (mut objects, mut skipped) = (0usize, 0usize);
    let pb = util::progress(n as u64, "objects");
    for o in 0..n {
        pb.inc(1);
        let obj = &ds.objects[o];
        let file = a.labels.join(format!("{}.json", obj.id));
        if !file.is_file() {
            skipped += 1;
            continue;
        }
        let labels = read_labels(&hand, &file)?;
        // `data grasps` labels the unaugmented object only.
        let views: Vec<usize> = (0..obj.views.len()).filter(|&v| obj.views[v].scale_z == 1.0).collect();
        if labels.is_empty() || views.is_empty() {
            skipped += 1;
            continue;
        }
        objects += 1;
        let mesh = ds.world_mesh(o, views[0])?;
        let planner = Planner::new(&hand, &mesh, Some(obj.views[views[0]].table_z), PlanParams::default())?;
        let poses: Vec<Pose> = labels.iter().map(|(p, _, _)| *p).collect();
        // Per label: every valid configuration at its pose (the label first).
        let mut valid: Vec<Vec<Vec<f32>>> = Vec::with_capacity(labels.len());
        let mut jumps: Vec<bool> = Vec::with_capacity(labels.len());
        let mut label_seeds = shapegrasp_geometry::rng::stream(a.seed, o as u64);
        for (p, q, _) in &labels {
            let pen = planner.penetration_at(q, p)?;
            labels_tally.add(q, q, pen.object.max(pen.table), th);
            let mut v = vec![q.clone()];
            v.extend(alternatives(&planner, p, q, &known, (a.same_pose, a.spread), &mut eval)?);
            // What one head fitting every valid configuration would give, scored at the label's pose.
            let add_mean = |tally: &mut Tally, configs: &[Vec<f32>]| -> Result<()> {
                let mean = mean_config(configs);
                let pen = planner.penetration_at(&mean, p)?;
                tally.add(&mean, q, pen.object.max(pen.table), th);
                Ok(())
            };
            if v.len() > 1 {
                add_mean(&mut mean_tally, &v)?;
            }
            valid.push(v);
            let posture = nearest_posture_among(&hand, q, &known);
            // One stream per object, one draw per label: independent of the other objects.
            let seed = rand::Rng::next_u64(&mut label_seeds);
            let j = jump(&planner, p, q, posture, a.neighbours, jitter, (a.same_pose, a.spread), seed)?;
            if let Some(other) = &j {
                add_mean(&mut jump_mean_tally, &[q.clone(), other.clone()])?;
            }
            jumps.push(j.is_some());
        }
        for &v in &views {
            let enc = pipeline::encode_cloud(&completion, ds.cloud(o, v)?.as_ref().clone())?;
            let grid = occupancy_grid(&completion, &enc, res, half)?;
            let mut ambiguous = vec![false; poses.len()];
            for (mi, model) in models.iter().enumerate() {
                let (pred, raw) = model.predict_at(&grid, &poses)?;
                if mi == 0 {
                    for (i, amb) in ambiguous.iter_mut().enumerate() {
                        *amb = raw.mode_spread(i, a.min_probability) > a.spread;
                    }
                }
                for (i, g) in pred.iter().enumerate() {
                    let mut q = g.joints.clone();
                    hand.clamp(&mut q);
                    let pen = planner.penetration_at(&q, &poses[i])?;
                    let depth = pen.object.max(pen.table);
                    tallies[mi][0].add(&q, &labels[i].1, depth, th);
                    if ambiguous[i] {
                        tallies[mi][1].add(&q, &labels[i].1, depth, th);
                    }
                    // The head a perfect selector would pick: how much of the error is the
                    // choice of head rather than the heads themselves.
                    let nearest = (0..raw.heads)
                        .min_by(|&x, &y| {
                            joint_mse(raw.head_joints(i, x), &labels[i].1)
                                .total_cmp(&joint_mse(raw.head_joints(i, y), &labels[i].1))
                        })
                        .unwrap_or(0);
                    logit_hits[mi] += usize::from(g.head == nearest);
                    if valid[i].len() > 1 {
                        let target = valid[i]
                            .iter()
                            .min_by(|x, y| joint_mse(&q, x).total_cmp(&joint_mse(&q, y)))
                            .expect("the label is valid");
                        tallies[mi][3].add(&q, target, depth, th);
                    }
                    if jumps[i] {
                        tallies[mi][4].add(&q, &labels[i].1, depth, th);
                    }
                    let mut qn = raw.head_joints(i, nearest).to_vec();
                    hand.clamp(&mut qn);
                    let pen = planner.penetration_at(&qn, &poses[i])?;
                    tallies[mi][2].add(&qn, &labels[i].1, pen.object.max(pen.table), th);
                }
            }
        }
    }
    pb.finish_and_clear();
    if objects == 0 {
        bail!("no object of split {:?} has labels in {} ({skipped} skipped)", a.split, a.labels.display());
    }
    println!(
        "{objects} objects ({skipped} without labels), {} labelled poses x views; the labels themselves: \
         {:.1} % colliding\n\
         | model | heads | poses | joint RMSE (rad) | colliding % | deep % | mean penetration (mm) | \
         ambiguous poses | ambiguous: joint RMSE | ambiguous: colliding % | ambiguous: deep % | \
         nearest head: joint RMSE | nearest head: colliding % | nearest head: deep % |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        tallies[0][0].poses,
        100.0 * labels_tally.colliding()
    );
    let mut report = Vec::new();
    for (mi, model) in models.iter().enumerate() {
        let [all, amb, nearest, _, _] = &tallies[mi];
        println!(
            "| {} | {} | {} | {:.3} | {:.1} | {:.1} | {:.2} | {} | {:.3} | {:.1} | {:.1} | {:.3} | {:.1} | {:.1} |",
            a.models[mi].display(),
            model.config().heads,
            all.poses,
            all.joint_rmse(),
            100.0 * all.colliding(),
            100.0 * all.deep(),
            all.mean_penetration_mm(),
            amb.poses,
            amb.joint_rmse(),
            100.0 * amb.colliding(),
            100.0 * amb.deep(),
            nearest.joint_rmse(),
            100.0 * nearest.colliding(),
            100.0 * nearest.deep(),
        );
        report.push(serde_json::json!({
            "model": a.models[mi], "heads": model.config().heads, "all": all.summary(), "ambiguous": amb.summary(),
            "nearest_head": nearest.summary(), "planner_ambiguous": tallies[mi][3].summary(),
            "jump": tallies[mi][4].summary(),
            "logit_picks_nearest_head": logit_hits[mi] as f64 / all.n(),
        }));
    }
    let names: Vec<(String, usize)> =
        models.iter().zip(&a.models).map(|(m, p)| (p.display().to_string(), m.config().heads)).collect();
    let hits: Vec<f64> = (0..models.len()).map(|mi| logit_hits[mi] as f64 / tallies[mi][0].n()).collect();
    print_set(
        "planner-ambiguous poses (another known posture closes in force closure at the same pose)",
        "joint RMSE to the nearest valid (rad)",
        (&mean_tally, labels_tally.poses),
        &names,
        &tallies.iter().map(|t| &t[3]).collect::<Vec<_>>(),
        Some(("logit picks the nearest head, all poses %", &hits)),
    );
    print_set(
        &format!(
            "jump poses (a palm moved by up to {:.0} mm / {:.0} deg closes validly to joints {:.2} rad RMS away)",
            1e3 * a.jitter,
            a.jitter_deg,
            a.spread
        ),
        "joint RMSE (rad)",
        (&jump_mean_tally, labels_tally.poses),
        &names,
        &tallies.iter().map(|t| &t[4]).collect::<Vec<_>>(),
        None,
    );
    if let Some(out) = &a.out {
        let j = serde_json::json!({
            "objects": objects, "skipped": skipped, "split": a.split, "views": a.views,
            "labels": labels_tally.summary(), "models": report,
            "planner_ambiguous_mean_configuration": mean_tally.summary(),
            "jump_mean_configuration": jump_mean_tally.summary(),
            "jump": {"neighbours": a.neighbours, "jitter_m": a.jitter, "jitter_deg": a.jitter_deg, "seed": a.seed},
            "ambiguity": {"min_probability": a.min_probability, "spread_rad": a.spread},
            "thresholds_m": {"colliding": a.collision, "deep": a.deep},
        });
        util::write_json(&j, Some(out))?;
    }
    Ok(())
}
