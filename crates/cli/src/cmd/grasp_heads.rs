//! `eval heads`: stage 2 alone at the planner's labelled poses, to compare grasp models (see
//! `shapegrasp::eval::heads` for the pose sets and what is measured).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shapegrasp::assets;
use shapegrasp::eval::heads::{HeadsOptions, evaluate};
use shapegrasp::grasp_net::GraspPredictor;

use crate::args::{HandArgs, non_negative, positive, probability};
use crate::util;

/// Arguments of `eval heads`.
#[derive(Args, Debug)]
pub struct EvalHeadsArgs {
    /// Grasp models to compare (repeat the flag); the first one defines the ambiguous poses.
    #[arg(long = "model", value_name = "MODEL", required = true)]
    models: Vec<PathBuf>,
    /// Completion model that makes the input grids (default: the shipped completion-cpu).
    #[arg(long, value_name = "MODEL")]
    completion: Option<PathBuf>,
    #[command(flatten)]
    hand: HandArgs,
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
    #[arg(long, default_value_t = 2, value_parser = positive)]
    views: usize,
    /// Evaluate at most this many objects.
    #[arg(long)]
    limit: Option<usize>,
    /// A pose is ambiguous when two heads of the first model, each with probability at least
    /// this, predict joints further apart than --spread.
    #[arg(long, default_value_t = 0.1, value_parser = probability)]
    min_probability: f32,
    /// RMS joint difference (rad) between two likely heads that makes a pose ambiguous.
    #[arg(long, default_value_t = 0.25, value_parser = non_negative)]
    spread: f32,
    /// Back-off (m) up to which another posture's closing still counts as the same palm pose
    /// (planner-ambiguous poses).
    #[arg(long, default_value_t = 2e-3, value_parser = non_negative)]
    same_pose: f32,
    /// Moved palm poses tried per label for jump poses.
    #[arg(long, default_value_t = 8)]
    neighbours: usize,
    /// Largest palm shift (m, per axis) of the moved poses.
    #[arg(long, default_value_t = 1e-2, value_parser = non_negative)]
    jitter: f32,
    /// Largest palm rotation (degrees, per axis of the rotation vector) of the moved poses.
    #[arg(long, default_value_t = 5.0, value_parser = non_negative)]
    jitter_deg: f32,
    /// Seed of the moved poses.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Penetration (m) above which a configuration counts as colliding.
    #[arg(long, default_value_t = 2e-3, value_parser = non_negative)]
    collision: f32,
    /// Penetration (m) above which a configuration counts as reaching deep into the object
    /// (a finger through it, the failure the multi-head output is meant to prevent).
    #[arg(long, default_value_t = 1e-2, value_parser = non_negative)]
    deep: f32,
    /// Write the report as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `eval heads`.
pub fn run(a: EvalHeadsArgs) -> Result<()> {
    util::check_outputs(a.out.as_deref())?;
    let hand = assets::load_hand(a.hand.hand.as_deref())?;
    let completion = assets::load_completion(a.completion.as_deref())?;
    let models: Vec<GraspPredictor> =
        a.models.iter().map(|m| assets::load_grasp(Some(m), &hand)).collect::<shapegrasp::Result<_>>()?;
    let o = HeadsOptions {
        data: a.data.clone(),
        labels: a.labels.clone(),
        split: a.split.clone(),
        views: a.views,
        limit: a.limit,
        min_probability: a.min_probability,
        spread: a.spread,
        same_pose: a.same_pose,
        neighbours: a.neighbours,
        jitter: a.jitter,
        jitter_deg: a.jitter_deg,
        seed: a.seed,
        collision: a.collision,
        deep: a.deep,
    };
    let pb = util::progress(0, "objects");
    let e = evaluate(&completion, &hand, &models, &o, &util::tick(&pb))?;
    pb.finish_and_clear();
    let names: Vec<(String, usize)> =
        models.iter().zip(&a.models).map(|(m, p)| (p.display().to_string(), m.config().heads)).collect();
    print!("{}", e.tables(&o, &names));
    if let Some(out) = &a.out {
        util::write_json(&e.report(&o, &names), Some(out))?;
    }
    Ok(())
}
