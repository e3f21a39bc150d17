//! `shapegrasp eval ...`: evaluation of completions (shape metrics).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use shapegrasp_geometry::metrics::ShapeEvalOptions;

/// Evaluation subcommands.
#[derive(Subcommand, Debug)]
pub enum EvalCmd {
    /// Shape metrics of a predicted mesh against a ground-truth mesh, as JSON (both meshes in the
    /// GT's normalised frame): iou, precision, recall, f1 (volumetric), chamfer_l1, accuracy,
    /// completeness, surface_f1, surface_precision, surface_recall, normal_consistency.
    Shape(ShapeArgs),
    /// The paper's completion tables for a model: volumetric IoU, F1, precision, recall and
    /// surface Chamfer-L1 (x10), F1, precision, recall (mean and std), on a dataset split or on a
    /// folder of meshes seen by simulated Kinect views.
    Completion(crate::cmd::completion::EvalCompletionArgs),
    /// Grasp success of a grasp model on held-out objects: the top-K predicted grasps per view
    /// checked on the true mesh (force closure after closing the fingers from the pre-grasp
    /// posture nearest the prediction, collision of the predicted configuration, collision of
    /// the open hand at the predicted pose, robust quality), and the time per view.
    Grasp(crate::cmd::grasp::EvalGraspArgs),
    /// Stage 2 alone at the planner's labelled poses of held-out objects, for comparing grasp
    /// models (e.g. 5 heads vs 1): joint error of the chosen head, and how often its
    /// configuration penetrates the true mesh, over all poses and over the ambiguous ones.
    Heads(crate::cmd::grasp_heads::EvalHeadsArgs),
}

/// Arguments of `eval shape`.
#[derive(Args, Debug)]
pub struct ShapeArgs {
    /// The predicted mesh (PLY, OBJ, STL or OFF); one without faces scores the worst case (IoU 0,
    /// F1 0, accuracy = completeness = Chamfer-L1 = sqrt(3), normal consistency -1), as in ONet.
    #[arg(long)]
    pred: PathBuf,
    /// The ground-truth mesh; its normalisation (bounding box centred, longest side 1) is the frame.
    #[arg(long)]
    gt: PathBuf,
    /// Surface points sampled on each mesh.
    #[arg(long, default_value_t = 100_000)]
    n_points: usize,
    /// F-score distance threshold in the normalised frame.
    #[arg(long, default_value_t = 0.01)]
    tau: f32,
    /// Uniform points in the padded cube [-0.55, 0.55]^3 for the volumetric metrics.
    #[arg(long, default_value_t = 1_000_000)]
    n_volume: usize,
    /// Seed of the sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the JSON here (atomically) instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs an eval subcommand.
pub fn run(cmd: EvalCmd) -> Result<()> {
    match cmd {
        EvalCmd::Completion(a) => crate::cmd::completion::run_eval(a),
        EvalCmd::Grasp(a) => crate::cmd::grasp::run_eval(a),
        EvalCmd::Heads(a) => crate::cmd::grasp_heads::run(a),
        EvalCmd::Shape(a) => {
            let opts = ShapeEvalOptions {
                n_points: a.n_points,
                tau: a.tau,
                n_volume: a.n_volume,
                seed: a.seed,
                ..Default::default()
            };
            crate::util::write_json(
                &shapegrasp::tools::shape_metrics(&a.pred, &a.gt, &opts)?,
                a.out.as_deref(),
            )
        }
    }
}
