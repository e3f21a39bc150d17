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

use std::fmt::Write;
use std::path::PathBuf;

use serde::Serialize;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::math::Pose;
use shapegrasp_grasp_net::GraspPredictor;
use shapegrasp_hand::{ClosedGrasp, Hand};
use shapegrasp_planner::plan::{PlanParams, Planner};
use shapegrasp_planner::quality::QualityEvaluator;
use shapegrasp_planner::verify::{known_postures, nearest_posture_among};

use super::Progress;
use crate::complete::{encode_cloud, occupancy_grid};
use crate::data::read_labels;
use crate::error::{Result, bail};

/// Options of [`evaluate`] (the `eval heads` flags).
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Debug)]
pub struct HeadsOptions {
    /// Dataset made by `data make`.
    #[cfg_attr(feature = "clap", arg(long, value_name = "DATA"))]
    pub data: PathBuf,
    /// Planner labels made by `data grasps` (one `<id>.json` per object); objects without one
    /// are skipped.
    #[cfg_attr(feature = "clap", arg(long, value_name = "GRASPS"))]
    pub labels: PathBuf,
    /// Dataset split.
    #[cfg_attr(feature = "clap", arg(long, default_value = "val"))]
    pub split: String,
    /// Views per object (the first V).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2, value_parser = crate::args::positive))]
    pub views: usize,
    /// At most this many objects.
    #[cfg_attr(feature = "clap", arg(long))]
    pub limit: Option<usize>,
    /// A pose is ambiguous when two heads of the first model, each with probability at least
    /// this, predict joints further apart than `spread`.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.1, value_parser = crate::args::probability))]
    pub min_probability: f32,
    /// RMS joint difference (rad) between two likely heads that makes a pose ambiguous.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.25, value_parser = crate::args::non_negative))]
    pub spread: f32,
    /// Back-off (m) up to which another posture's closing still counts as the same palm pose.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2e-3, value_parser = crate::args::non_negative))]
    pub same_pose: f32,
    /// Moved palm poses tried per label for jump poses.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 8))]
    pub neighbours: usize,
    /// Largest palm shift (m, per axis) of the moved poses.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1e-2, value_parser = crate::args::non_negative))]
    pub jitter: f32,
    /// Largest palm rotation (degrees, per axis of the rotation vector) of the moved poses.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 5.0, value_parser = crate::args::non_negative))]
    pub jitter_deg: f32,
    /// Seed of the moved poses.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1))]
    pub seed: u64,
    /// Penetration (m) above which a configuration counts as colliding.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2e-3, value_parser = crate::args::non_negative))]
    pub collision: f32,
    /// Penetration (m) above which a configuration counts as reaching deep into the object.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1e-2, value_parser = crate::args::non_negative))]
    pub deep: f32,
}

/// Per-model sums over a set of poses.
#[derive(Default, Clone, Debug, Serialize)]
pub struct Tally {
    /// Poses x views counted.
    pub poses: usize,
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

impl Tally {
    /// Counts configuration `q` against `label` with its `penetration` (m) and the
    /// (colliding, deep) thresholds (m).
    pub(crate) fn add(&mut self, q: &[f32], label: &[f32], penetration: f32, thresholds: (f32, f32)) {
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

    /// The number of poses, at least 1 (the divisor of the means).
    pub fn n(&self) -> f64 {
        self.poses.max(1) as f64
    }

    /// RMS joint error (rad).
    pub fn joint_rmse(&self) -> f64 {
        (self.joint_sq / self.n()).sqrt()
    }

    /// Fraction of poses penetrating more than the colliding threshold.
    pub fn colliding(&self) -> f64 {
        self.colliding as f64 / self.n()
    }

    /// Fraction of poses penetrating more than the deep threshold.
    pub fn deep(&self) -> f64 {
        self.deep as f64 / self.n()
    }

    /// Mean penetration (mm).
    pub fn mean_penetration_mm(&self) -> f64 {
        1e3 * self.penetration / self.n()
    }

    /// The JSON summary of the set.
    pub fn summary(&self) -> serde_json::Value {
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

/// What [`evaluate`] measured.
#[derive(Clone, Debug)]
pub struct HeadsEval {
    /// Objects with labels.
    pub objects: usize,
    /// Objects without labels (or without unaugmented views).
    pub skipped: usize,
    /// Per model, per pose set: 0 = all, 1 = ambiguous, 2 = all with the head nearest the
    /// label (oracle), 3 = planner-ambiguous against the nearest valid configuration, 4 = jump.
    pub tallies: Vec<[Tally; 5]>,
    /// Per model: poses where the largest logit picked the head nearest the label.
    pub logit_hits: Vec<usize>,
    /// The labels themselves, scored against themselves.
    pub labels: Tally,
    /// Planner-ambiguous poses: the mean of the label and its alternatives, against the label.
    pub planner_ambiguous_mean: Tally,
    /// Jump poses: the mean of the label and the moved pose's configuration, at the label's pose.
    pub jump_mean: Tally,
}

impl HeadsEval {
    /// The Markdown tables of `eval heads` (`models`: each model's name and heads).
    pub fn tables(&self, a: &HeadsOptions, names: &[(String, usize)]) -> String {
        let mut w = String::new();
        let _ = writeln!(
            w,
            "{} objects ({} without labels), {} labelled poses x views; the labels themselves: \
             {:.1} % colliding\n\
             | model | heads | poses | joint RMSE (rad) | colliding % | deep % | mean penetration (mm) | \
             ambiguous poses | ambiguous: joint RMSE | ambiguous: colliding % | ambiguous: deep % | \
             nearest head: joint RMSE | nearest head: colliding % | nearest head: deep % |\n\
             |---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            self.objects,
            self.skipped,
            self.tallies[0][0].poses,
            100.0 * self.labels.colliding()
        );
        for ((name, heads), [all, amb, nearest, _, _]) in names.iter().zip(&self.tallies) {
            let _ = writeln!(
                w,
                "| {name} | {heads} | {} | {:.3} | {:.1} | {:.1} | {:.2} | {} | {:.3} | {:.1} | {:.1} | {:.3} | {:.1} | {:.1} |",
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
        }
        let hits: Vec<f64> = (0..names.len()).map(|mi| self.logit_hit_rate(mi)).collect();
        print_set(
            &mut w,
            "planner-ambiguous poses (another known posture closes in force closure at the same pose)",
            "joint RMSE to the nearest valid (rad)",
            (&self.planner_ambiguous_mean, self.labels.poses),
            names,
            &self.tallies.iter().map(|t| &t[3]).collect::<Vec<_>>(),
            Some(("logit picks the nearest head, all poses %", &hits)),
        );
        print_set(
            &mut w,
            &format!(
                "jump poses (a palm moved by up to {:.0} mm / {:.0} deg closes validly to joints {:.2} rad RMS away)",
                1e3 * a.jitter,
                a.jitter_deg,
                a.spread
            ),
            "joint RMSE (rad)",
            (&self.jump_mean, self.labels.poses),
            names,
            &self.tallies.iter().map(|t| &t[4]).collect::<Vec<_>>(),
            None,
        );
        w
    }

    /// Fraction of all poses where model `mi`'s largest logit picked the head nearest the label.
    pub fn logit_hit_rate(&self, mi: usize) -> f64 {
        self.logit_hits[mi] as f64 / self.tallies[mi][0].n()
    }

    /// The JSON report; `models` names each model (path) with its number of heads.
    pub fn report(&self, o: &HeadsOptions, models: &[(String, usize)]) -> serde_json::Value {
        let per_model: Vec<serde_json::Value> = models
            .iter()
            .enumerate()
            .map(|(mi, (name, heads))| {
                let t = &self.tallies[mi];
                serde_json::json!({
                    "model": name, "heads": heads, "all": t[0].summary(), "ambiguous": t[1].summary(),
                    "nearest_head": t[2].summary(), "planner_ambiguous": t[3].summary(),
                    "jump": t[4].summary(),
                    "logit_picks_nearest_head": self.logit_hit_rate(mi),
                })
            })
            .collect();
        serde_json::json!({
            "objects": self.objects, "skipped": self.skipped, "split": o.split, "views": o.views,
            "labels": self.labels.summary(), "models": per_model,
            "planner_ambiguous_mean_configuration": self.planner_ambiguous_mean.summary(),
            "jump_mean_configuration": self.jump_mean.summary(),
            "jump": {"neighbours": o.neighbours, "jitter_m": o.jitter, "jitter_deg": o.jitter_deg, "seed": o.seed},
            "ambiguity": {"min_probability": o.min_probability, "spread_rad": o.spread},
            "thresholds_m": {"colliding": o.collision, "deep": o.deep},
        })
    }
}

/// Writes the table of one pose set: a title line with the set's size (of `labels`) and the
/// figures of its mean configurations (`mean`), then one row per model (`names`: path, heads)
/// from `sets`, with an optional last column.
fn print_set(
    w: &mut String,
    title: &str,
    rmse_header: &str,
    (mean, labels): (&Tally, usize),
    names: &[(String, usize)],
    sets: &[&Tally],
    extra: Option<(&str, &[f64])>,
) {
    let (extra_header, extra_rule) = extra.map_or((String::new(), ""), |(h, _)| (format!(" {h} |"), "---|"));
    let _ = writeln!(
        w,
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
        let _ = writeln!(
            w,
            "| {name} | {heads} | {} | {:.3} | {:.1} | {:.1} | {:.2} |{last}",
            t.poses,
            t.joint_rmse(),
            100.0 * t.colliding(),
            100.0 * t.deep(),
            t.mean_penetration_mm(),
        );
    }
}

/// Stage 2 of every model in `models` at the labelled poses of each labelled object, on the
/// grids `completion` makes of its views. The first model defines the ambiguous poses.
pub fn evaluate(
    completion: &shapegrasp_completion::CompletionModel,
    hand: &Hand,
    models: &[GraspPredictor],
    a: &HeadsOptions,
    progress: Progress,
) -> Result<HeadsEval> {
    let Some(first) = models.first() else { bail!("no grasp model to evaluate") };
    let (res, half) = (first.meta().resolution, first.meta().half_extent);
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
    let known = known_postures(hand, first.meta().postures.as_deref());
    let jitter = (a.jitter, a.jitter_deg.to_radians());
    let mut eval = QualityEvaluator::new(PlanParams::default().friction);
    let (mut objects, mut skipped) = (0usize, 0usize);
    for o in 0..n {
        progress(o + 1, n);
        let obj = &ds.objects[o];
        let file = a.labels.join(format!("{}.json", obj.id));
        if !file.is_file() {
            skipped += 1;
            continue;
        }
        let labels = read_labels(hand, &file)?;
        // `data grasps` labels the unaugmented object only.
        let views: Vec<usize> = (0..obj.views.len()).filter(|&v| obj.views[v].scale_z == 1.0).collect();
        if labels.is_empty() || views.is_empty() {
            skipped += 1;
            continue;
        }
        objects += 1;
        let mesh = ds.world_mesh(o, views[0])?;
        let planner = Planner::new(hand, &mesh, Some(obj.views[views[0]].table_z), PlanParams::default())?;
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
            let posture = nearest_posture_among(hand, q, &known);
            // One stream per object, one draw per label: independent of the other objects.
            let seed = rand::Rng::next_u64(&mut label_seeds);
            let j = jump(&planner, p, q, posture, a.neighbours, jitter, (a.same_pose, a.spread), seed)?;
            if let Some(other) = &j {
                add_mean(&mut jump_mean_tally, &[q.clone(), other.clone()])?;
            }
            jumps.push(j.is_some());
        }
        for &v in &views {
            let enc = encode_cloud(completion, ds.cloud(o, v)?.as_ref().clone())?;
            let grid = occupancy_grid(completion, &enc, res, half)?;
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
    if objects == 0 {
        bail!("no object of split {:?} has labels in {} ({skipped} skipped)", a.split, a.labels.display());
    }
    Ok(HeadsEval {
        objects,
        skipped,
        tallies,
        logit_hits,
        labels: labels_tally,
        planner_ambiguous_mean: mean_tally,
        jump_mean: jump_mean_tally,
    })
}
