//! Grasp success on held-out objects: for the top-K predicted grasps of each view, the fraction
//! in force closure (epsilon > 0 after closing the fingers from the predicted pose on the TRUE
//! mesh), the fraction whose predicted configuration is collision-free, both, the open-hand
//! approach, the fingers closed onto the completed mesh (as `grasp --verify` writes them) checked
//! against the truth, and the robust quality.

use std::time::Instant;

use serde::Serialize;
use shapegrasp_planner::plan::RobustnessParams;
use shapegrasp_planner::verify::{Verified, record_collision_free, screen, screening_planner, verify_on};

use super::{CaseOptions, Progress, eval_cases, for_each_case};
use crate::error::{Result, bail};
use crate::pipeline::{GraspPipeline, PipelineOptions, candidates};

/// Options of [`evaluate`].
#[derive(Clone, Debug)]
pub struct GraspEvalOptions {
    /// The views.
    pub cases: CaseOptions,
    /// Poses sampled from stage 1 per view.
    pub n: usize,
    /// Best predicted grasps checked on the true mesh per view.
    pub top: usize,
    /// Screen this many best predictions on the completed mesh first and check the `top` best
    /// of them (0: the `top` best predictions).
    pub pool: usize,
    /// Mesh extraction resolution of the completion.
    pub resolution: usize,
    /// Seed of sampling.
    pub seed: u64,
}

/// One evaluated view (fractions of its checked grasps).
#[derive(Serialize, Clone, Debug)]
pub struct GraspEvalRow {
    /// Object name.
    pub object: String,
    /// View number.
    pub view: usize,
    /// Grasps checked.
    pub checked: usize,
    /// In force closure on the true mesh.
    pub force_closure: f64,
    /// Predicted configuration collision-free (<= 2 mm).
    pub collision_free: f64,
    /// Both.
    pub force_closure_and_free: f64,
    /// Open hand at the predicted pose collision-free.
    pub approach_free: f64,
    /// Force closure and approach-free.
    pub force_closure_and_approach_free: f64,
    /// Fingers closed onto the completed mesh, collision-free on the true one.
    pub refined_collision_free: f64,
    /// Force closure and refined collision-free.
    pub refined_force_closure_and_collision_free: f64,
    /// Mean robust quality.
    pub mean_robust_quality: f64,
    /// Best robust quality.
    pub best_robust_quality: f64,
    /// Pipeline time of the view, s.
    pub seconds: f64,
}

/// The evaluation's rows and skipped objects.
#[derive(Clone, Debug)]
pub struct GraspEval {
    /// One row per view.
    pub rows: Vec<GraspEvalRow>,
    /// Objects whose views could not be made.
    pub skipped: usize,
}

impl GraspEval {
    /// Mean of a column over the views.
    pub fn mean(&self, f: fn(&GraspEvalRow) -> f64) -> f64 {
        self.rows.iter().map(f).sum::<f64>() / self.rows.len() as f64
    }

    /// The Markdown table of `eval grasp` (without a final newline).
    pub fn table(&self, o: &GraspEvalOptions) -> String {
        let mean = |f| self.mean(f);
        format!(
            "{} views ({} skipped), top {} of {} poses each, checked on the true meshes:\n\
         | force closure % | collision-free % | both % | approach-free % | force closure and approach-free % | \
         refined collision-free % | force closure and refined collision-free % | mean robust quality | best robust quality | s / view |\n\
         |---|---|---|---|---|---|---|---|---|---|\n| {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.4} | {:.4} | {:.2} |",
            self.rows.len(),
            self.skipped,
            o.top,
            o.n,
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
        )
    }

    /// The summary of the report (`top`, `pool`, `poses` as evaluated).
    pub fn summary(&self, o: &GraspEvalOptions) -> serde_json::Value {
        let mean = |f| self.mean(f);
        serde_json::json!({
            "views": self.rows.len(), "skipped": self.skipped, "top": o.top, "pool": o.pool, "poses": o.n,
            "force_closure": mean(|r| r.force_closure), "collision_free": mean(|r| r.collision_free),
            "force_closure_and_collision_free": mean(|r| r.force_closure_and_free),
            "approach_free": mean(|r| r.approach_free),
            "force_closure_and_approach_free": mean(|r| r.force_closure_and_approach_free),
            "refined_collision_free": mean(|r| r.refined_collision_free),
            "refined_force_closure_and_collision_free": mean(|r| r.refined_force_closure_and_collision_free),
            "mean_robust_quality": mean(|r| r.mean_robust_quality),
            "best_robust_quality": mean(|r| r.best_robust_quality),
            "seconds_per_view": mean(|r| r.seconds),
        })
    }
}

/// Runs the pipeline of `pipeline` (its models and hand; the options come from `o`) on every
/// view and checks the top grasps on the true mesh.
pub fn evaluate(pipeline: &GraspPipeline, o: &GraspEvalOptions, progress: Progress) -> Result<GraspEval> {
    let hand = pipeline.hand();
    let known = pipeline.predictor().meta().postures.as_deref();
    let cases = eval_cases(&o.cases)?;
    let opts = PipelineOptions {
        n: o.n,
        top: o.top.max(o.pool),
        verify: false,
        // The predictions as the network makes them: this evaluation closes and checks them
        // itself (on the true mesh and, for the pool, on the completed one).
        close: 0,
        pool: 0,
        resolution: o.resolution,
        seed: o.seed,
        ..PipelineOptions::default()
    };
    let mut rows = Vec::new();
    let skipped = for_each_case(&cases, progress, |c| {
        let t = Instant::now();
        let mut run = pipeline.grasp_cloud_with(c.cloud, c.table_z, &opts)?;
        let mut seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let on_completion = if run.completion.is_empty() {
            None
        } else {
            Some(screening_planner(hand, &run.completion.mesh, c.table_z)?)
        };
        if let Some(p) = on_completion.as_ref().filter(|_| o.pool > o.top) {
            let kept = screen(p, hand, &candidates(&run.predicted), o.top, known)?;
            run.predicted = kept.into_iter().map(|i| run.predicted[i].clone()).collect();
        }
        run.predicted.truncate(o.top);
        if o.pool > o.top {
            // The screening is part of the pipeline that produced the checked grasps.
            seconds += t.elapsed().as_secs_f64();
        }
        let predicted = candidates(&run.predicted);
        let gt = screening_planner(hand, &c.gt, c.table_z)?;
        let checks = verify_on(&gt, hand, &predicted, Some(&RobustnessParams::default()), known)?;
        let k = checks.len().max(1) as f64;
        let frac = |f: &dyn Fn(&Verified) -> bool| checks.iter().filter(|(v, _)| f(v)).count() as f64 / k;
        // The fingers closed onto the completed mesh, as `grasp --verify` writes them (here
        // without its 1 mm admissibility rule). Hands that could not be freed there (or an
        // empty completion) count as colliding.
        let refined = match &on_completion {
            None => vec![(Verified::default(), None); predicted.len()],
            Some(p) => verify_on(p, hand, &predicted, None, known)?,
        };
        let refined_free: Vec<bool> = refined
            .iter()
            .map(|(_, r)| r.as_ref().map_or(Ok(false), |r| record_collision_free(hand, &gt, r)))
            .collect::<Result<_, _>>()?;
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
    Ok(GraspEval { rows, skipped })
}
