//! `eval heads`: stage 2 alone at the planner's labelled poses, to compare grasp models (the
//! paper's multi-head argument: one head regresses the mean of several valid finger
//! configurations, and the mean of two valid configurations can reach into the object).
//!
//! Every model sees the same inputs: the completion's grid of each held-out view and the
//! planner's labelled palm poses of its object. Per model it reports how far the chosen head's
//! joints are from the label and how often that configuration, placed at the labelled pose on the
//! TRUE mesh, penetrates the object or the table. "Ambiguous" poses are those where the first
//! model (normally the multi-head one) gives two distinct likely finger configurations.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use shapegrasp_completion::CompletionModel;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::math::Pose;
use shapegrasp_grasp_net::GraspPredictor;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, Planner};

use crate::cmd::completion::DEFAULT_MODEL as DEFAULT_COMPLETION;
use crate::cmd::grasp::{DEFAULT_HAND, load_grasp_model, occupancy_grid, read_labels};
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
    // [model][0 = all, 1 = ambiguous, 2 = all with the head nearest the label (oracle)]
    let mut tallies = vec![[Tally::default(), Tally::default(), Tally::default()]; models.len()];
    let mut labels_tally = Tally::default();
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
        for (p, q, _) in &labels {
            let pen = planner.penetration_at(q, p)?;
            labels_tally.add(q, q, pen.object.max(pen.table), th);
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
        let [all, amb, nearest] = &tallies[mi];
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
            "nearest_head": nearest.summary(),
        }));
    }
    if let Some(out) = &a.out {
        let j = serde_json::json!({
            "objects": objects, "skipped": skipped, "split": a.split, "views": a.views,
            "labels": labels_tally.summary(), "models": report,
            "ambiguity": {"min_probability": a.min_probability, "spread_rad": a.spread},
            "thresholds_m": {"colliding": a.collision, "deep": a.deep},
        });
        util::write_json(&j, Some(out))?;
    }
    Ok(())
}
