//! The paper's completion tables: volumetric IoU, F1, precision, recall and surface Chamfer-L1
//! (x10), F1, precision, recall (mean and std) of a completion model on held-out views, beside
//! a no-learning baseline on the same views ([`hull_baseline`]).

use std::fmt::Write;
use std::time::Instant;

use serde::Serialize;
use shapegrasp_completion::CompletionModel;
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::metrics::{ShapeEvalOptions, ShapeMetrics, evaluate_shape};

use super::{CaseOptions, EvalCase, Progress, Stat, eval_cases, for_each_case, stat};
use crate::complete::{CompleteOptions, complete_cloud_in};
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
    /// Score the no-learning baseline ([`hull_baseline`]) on the same views too.
    pub baseline: bool,
}

/// The no-learning baseline of completion: the convex hull of the observed cloud together with
/// its projection onto the table plane (the object stands on the table, so its hidden side
/// reaches down to it; without a known table, the hull of the cloud alone). What a learned
/// completion must beat to be worth its weights.
pub fn hull_baseline(cloud: &[Vec3], table_z: Option<f32>) -> Result<Mesh> {
    let mut pts = cloud.to_vec();
    if let Some(z) = table_z {
        pts.extend(cloud.iter().map(|p| Vec3::new(p.x, p.y, z)));
    }
    let (vertices, faces) = parry3d::transformation::try_convex_hull(&pts)
        .map_err(|e| crate::error::Error::invalid(format!("hull baseline of {} points: {e:?}", pts.len())))?;
    Ok(Mesh { vertices, faces })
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
    /// The baseline's metrics on the same view (with [`CompletionEvalOptions::baseline`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub baseline: Option<ShapeMetrics>,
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

    /// Mean and std of a metric of the baseline over the rows that have it (`None`: none).
    pub fn baseline_stat(&self, g: fn(&ShapeMetrics) -> f64) -> Option<Stat> {
        let v: Vec<f64> = self.rows.iter().filter_map(|r| r.baseline.as_ref().map(g)).collect();
        (!v.is_empty()).then(|| stat(v.into_iter()))
    }

    /// Objects whose mean IoU over their views is at or above the baseline's, and the objects
    /// with a baseline (`None` without the baseline).
    pub fn at_or_above_baseline(&self) -> Option<(usize, usize)> {
        let mut by: std::collections::BTreeMap<&str, (f64, f64, usize)> = Default::default();
        for r in &self.rows {
            if let Some(b) = &r.baseline {
                let e = by.entry(r.object.as_str()).or_default();
                e.0 += r.metrics.iou;
                e.1 += b.iou;
                e.2 += 1;
            }
        }
        (!by.is_empty()).then(|| (by.values().filter(|(m, b, _)| m >= b).count(), by.len()))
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
        let b = |g| self.baseline_stat(g);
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
            "| model | {} | {} | {} | {} |",
            pct(f(|m| m.iou)),
            pct(f(|m| m.f1)),
            pct(f(|m| m.precision)),
            pct(f(|m| m.recall))
        );
        if let (Some(iou), Some(f1), Some(p), Some(r)) =
            (b(|m| m.iou), b(|m| m.f1), b(|m| m.precision), b(|m| m.recall))
        {
            let _ = writeln!(w, "| hull baseline | {} | {} | {} | {} |", pct(iou), pct(f1), pct(p), pct(r));
        }
        let c = f(|m| 10.0 * m.chamfer_l1);
        let _ = writeln!(
            w,
            "| surface | Chamfer-L1 x10 | F1 % | precision % | recall % |\n|---|---|---|---|---|"
        );
        let _ = writeln!(
            w,
            "| model | {:.3} +- {:.3} | {} | {} | {} |",
            c.mean,
            c.std,
            pct(f(|m| m.surface_f1)),
            pct(f(|m| m.surface_precision)),
            pct(f(|m| m.surface_recall))
        );
        if let (Some(c), Some(f1), Some(p), Some(r)) = (
            b(|m| 10.0 * m.chamfer_l1),
            b(|m| m.surface_f1),
            b(|m| m.surface_precision),
            b(|m| m.surface_recall),
        ) {
            let _ = writeln!(
                w,
                "| hull baseline | {:.3} +- {:.3} | {} | {} | {} |",
                c.mean,
                c.std,
                pct(f1),
                pct(p),
                pct(r)
            );
        }
        if let Some((k, n)) = self.at_or_above_baseline() {
            let _ = writeln!(
                w,
                "model IoU at or above the hull baseline's on {k} of {n} objects (mean over their views)"
            );
        }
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
        let b = |g| self.baseline_stat(g);
        let baseline = self.at_or_above_baseline().map(|(k, n)| {
            serde_json::json!({
                "kind": "convex hull of the cloud and its projection onto the table",
                "volumetric": {"iou": b(|m| m.iou), "f1": b(|m| m.f1), "precision": b(|m| m.precision), "recall": b(|m| m.recall)},
                "surface": {"chamfer_l1_x10": b(|m| 10.0 * m.chamfer_l1), "f1": b(|m| m.surface_f1),
                    "precision": b(|m| m.surface_precision), "recall": b(|m| m.surface_recall)},
                "objects_model_at_or_above": k, "objects": n,
            })
        });
        serde_json::json!({
            "model": model, "views": self.rows.len(), "skipped": self.skipped, "volumetric": volumetric,
            "surface": surface, "seconds_per_view": self.time(), "baseline": baseline, "rows": self.rows,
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
    let skipped =
        for_each_case(&cases, progress, |EvalCase { name, view, cloud, table_z, gt, depth, camera }| {
            let baseline = if o.baseline {
                let hull = hull_baseline(&cloud, table_z).with_context(|| format!("{name} view {view}"))?;
                Some(
                    evaluate_shape(&hull, &gt, &o.metrics)
                        .with_context(|| format!("evaluating the baseline of {name} view {view}"))?,
                )
            } else {
                None
            };
            let t = Instant::now();
            let free = o.complete.free_space(&depth, &camera, table_z, &format!("{name} view {view}"))?;
            let c = complete_cloud_in(model, cloud, free, &o.complete)?;
            let secs = t.elapsed().as_secs_f64();
            let m = evaluate_shape(&c.mesh, &gt, &o.metrics)
                .with_context(|| format!("evaluating {name} view {view}"))?;
            rows.push(CompletionRow { object: name, view, metrics: m, baseline, depth_to_mesh_s: secs });
            Ok(())
        })?;
    if rows.is_empty() {
        bail!("no view could be evaluated ({skipped} objects skipped)");
    }
    Ok(CompletionEval { rows, skipped })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The visible upper half of a unit box standing on the table: with the table the hull is
    /// the whole box (volume 1), without it the upper half (volume 1/2).
    #[test]
    fn hull_baseline_reaches_down_to_the_table() {
        let mut cloud = Vec::new();
        for i in 0..=10 {
            for j in 0..=10 {
                let (u, v) = (i as f32 / 10.0, j as f32 / 10.0);
                cloud.push(Vec3::new(u, v, 1.0));
                cloud.push(Vec3::new(u, 0.0, 0.5 + 0.5 * v));
                cloud.push(Vec3::new(0.0, u, 0.5 + 0.5 * v));
                cloud.push(Vec3::new(u, 1.0, 0.5 + 0.5 * v));
                cloud.push(Vec3::new(1.0, u, 0.5 + 0.5 * v));
            }
        }
        let full = hull_baseline(&cloud, Some(0.0)).unwrap();
        assert!((full.signed_volume() - 1.0).abs() < 1e-4, "{}", full.signed_volume());
        let half = hull_baseline(&cloud, None).unwrap();
        assert!((half.signed_volume() - 0.5).abs() < 1e-4, "{}", half.signed_volume());
        // Degenerate clouds are errors, not panics.
        assert!(hull_baseline(&[Vec3::ZERO, Vec3::X], None).is_err());
        assert!(hull_baseline(&[Vec3::ZERO; 10], Some(0.0)).is_err());
    }
}
