//! The paper's completion tables: volumetric IoU, F1, precision, recall and surface Chamfer-L1
//! (x10), F1, precision, recall (mean and std) of a completion model on held-out views.

use std::fmt::Write;
use std::time::Instant;

use serde::Serialize;
use shapegrasp_completion::CompletionModel;
use shapegrasp_geometry::metrics::{ShapeEvalOptions, ShapeMetrics, evaluate_shape};

use super::{CaseOptions, EvalCase, Progress, Stat, eval_cases, for_each_case, stat};
use crate::complete::{CompleteOptions, complete_cloud};
use crate::error::{Context, Result, bail};

/// Options of [`evaluate`].
#[derive(Clone, Debug)]
pub struct CompletionEvalOptions {
    /// The views.
    pub cases: CaseOptions,
    /// Mesh extraction.
    pub complete: CompleteOptions,
    /// Metric sampling (points, seed).
    pub metrics: ShapeEvalOptions,
}

/// One evaluated view.
#[derive(Serialize, Clone, Debug)]
pub struct CompletionRow {
    /// Object name.
    pub object: String,
    /// View number.
    pub view: usize,
    /// Shape metrics against the true mesh.
    pub metrics: ShapeMetrics,
    /// Cloud -> mesh time, s.
    pub depth_to_mesh_s: f64,
}

/// The evaluation's rows and skipped objects.
#[derive(Clone, Debug)]
pub struct CompletionEval {
    /// One row per view.
    pub rows: Vec<CompletionRow>,
    /// Objects whose views could not be made.
    pub skipped: usize,
}

impl CompletionEval {
    /// Mean and std of a metric over the rows.
    pub fn stat(&self, g: fn(&ShapeMetrics) -> f64) -> Stat {
        stat(self.rows.iter().map(|r| g(&r.metrics)))
    }

    /// Mean and std of the completion time.
    pub fn time(&self) -> Stat {
        stat(self.rows.iter().map(|r| r.depth_to_mesh_s))
    }

    /// The Markdown tables of `eval completion` (`source`: the dataset or folder, `model`).
    pub fn tables(&self, source: &str, model: &str) -> String {
        let mut w = String::new();
        let pct = |s: Stat| format!("{:.1} +- {:.1}", 100.0 * s.mean, 100.0 * s.std);
        let f = |g| self.stat(g);
        let _ = writeln!(
            w,
            "{} views of {} ({} skipped), model {}",
            self.rows.len(),
            source,
            self.skipped,
            model
        );
        let _ = writeln!(w, "| volumetric | IoU % | F1 % | precision % | recall % |\n|---|---|---|---|---|");
        let _ = writeln!(
            w,
            "| | {} | {} | {} | {} |",
            pct(f(|m| m.iou)),
            pct(f(|m| m.f1)),
            pct(f(|m| m.precision)),
            pct(f(|m| m.recall))
        );
        let c = f(|m| 10.0 * m.chamfer_l1);
        let _ = writeln!(
            w,
            "| surface | Chamfer-L1 x10 | F1 % | precision % | recall % |\n|---|---|---|---|---|"
        );
        let _ = writeln!(
            w,
            "| | {:.3} +- {:.3} | {} | {} | {} |",
            c.mean,
            c.std,
            pct(f(|m| m.surface_f1)),
            pct(f(|m| m.surface_precision)),
            pct(f(|m| m.surface_recall))
        );
        let time = self.time();
        let _ =
            writeln!(w, "completion time per view (cloud -> mesh): {:.3} +- {:.3} s", time.mean, time.std);
        w
    }

    /// The report: tables and rows (`model` names the model).
    pub fn report(&self, model: &str) -> serde_json::Value {
        let f = |g| self.stat(g);
        let volumetric = serde_json::json!({
            "iou": f(|m| m.iou), "f1": f(|m| m.f1), "precision": f(|m| m.precision), "recall": f(|m| m.recall),
        });
        let surface = serde_json::json!({
            "chamfer_l1_x10": f(|m| 10.0 * m.chamfer_l1), "f1": f(|m| m.surface_f1),
            "precision": f(|m| m.surface_precision), "recall": f(|m| m.surface_recall),
        });
        serde_json::json!({
            "model": model, "views": self.rows.len(), "skipped": self.skipped, "volumetric": volumetric,
            "surface": surface, "seconds_per_view": self.time(), "rows": self.rows,
        })
    }
}

/// Completes every view and scores it against the true mesh.
pub fn evaluate(
    model: &CompletionModel,
    o: &CompletionEvalOptions,
    progress: Progress,
) -> Result<CompletionEval> {
    o.complete.validate()?;
    let cases = eval_cases(&o.cases)?;
    let mut rows = Vec::new();
    let skipped = for_each_case(&cases, progress, |EvalCase { name, view, cloud, gt, .. }| {
        let t = Instant::now();
        let c = complete_cloud(model, cloud, &o.complete)?;
        let secs = t.elapsed().as_secs_f64();
        let m = evaluate_shape(&c.mesh, &gt, &o.metrics)
            .with_context(|| format!("evaluating {name} view {view}"))?;
        rows.push(CompletionRow { object: name, view, metrics: m, depth_to_mesh_s: secs });
        Ok(())
    })?;
    if rows.is_empty() {
        bail!("no view could be evaluated ({skipped} objects skipped)");
    }
    Ok(CompletionEval { rows, skipped })
}
