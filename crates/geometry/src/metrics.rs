//! Shape metrics as Occupancy Networks / Convolutional Occupancy Networks compute them.
//!
//! - Volumetric ([`volume_metrics`], [`VolumeMetrics::from_labels`]): IoU, precision, recall and
//!   F1 of predicted against ground-truth occupancy on uniform points in the padded unit cube of
//!   the GT's normalised frame.
//! - Surface ([`surface_metrics`]): from points (and normals) sampled on both surfaces:
//!   accuracy (mean distance pred -> GT), completeness (mean GT -> pred), Chamfer-L1 (their
//!   mean), precision / recall / F1 at a distance threshold tau, and normal consistency.
//!
//! Nearest neighbours come from [`crate::nn::PointGrid`] (a uniform grid sized to the point
//! density, exact, with a kiddo KD-tree fallback for far queries), queried in parallel with rayon.
//! Sums are accumulated in f64 over fixed chunks, so results do not depend on the thread count.

use rand::RngExt;
use rayon::prelude::*;
use serde::Serialize;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::nn::PointGrid;
use crate::occupancy::Occupancy;
use crate::{rng, sample};

/// Points per chunk for streaming and deterministic summation.
const CHUNK: usize = 8192;

/// Volumetric agreement of two occupancy labellings of the same points.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct VolumeMetrics {
    /// |pred AND gt| / |pred OR gt| (1 when both are empty).
    pub iou: f64,
    /// |pred AND gt| / |pred| (1 when pred is empty and gt is too, 0 when only pred is).
    pub precision: f64,
    /// |pred AND gt| / |gt| (1 when gt is empty and pred is too, 0 when only gt is).
    pub recall: f64,
    /// Harmonic mean of precision and recall (0 when both are 0).
    pub f1: f64,
}

/// Counts of a labelling comparison.
#[derive(Clone, Copy, Debug, Default)]
struct Counts {
    both: u64,
    pred: u64,
    gt: u64,
}

impl Counts {
    fn add(&mut self, p: bool, g: bool) {
        self.both += (p && g) as u64;
        self.pred += p as u64;
        self.gt += g as u64;
    }

    fn metrics(self) -> VolumeMetrics {
        let union = self.pred + self.gt - self.both;
        let ratio = |num: u64, den: u64| {
            if den == 0 { if union == 0 { 1.0 } else { 0.0 } } else { num as f64 / den as f64 }
        };
        let iou = ratio(self.both, union);
        let precision = ratio(self.both, self.pred);
        let recall = ratio(self.both, self.gt);
        VolumeMetrics { iou, precision, recall, f1: f1(precision, recall) }
    }
}

fn f1(p: f64, r: f64) -> f64 {
    if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }
}

impl VolumeMetrics {
    /// Metrics of two labellings of the same points (`true` = inside).
    ///
    /// # Errors
    /// [`GeometryError::InvalidInput`] when the lengths differ or are zero.
    pub fn from_labels(pred: &[bool], gt: &[bool]) -> Result<Self> {
        if pred.len() != gt.len() || pred.is_empty() {
            return Err(GeometryError::invalid(
                "occupancy labels",
                format!(
                    "{} predicted and {} ground-truth labels: need equal, non-zero counts",
                    pred.len(),
                    gt.len()
                ),
            ));
        }
        let mut c = Counts::default();
        for (&p, &g) in pred.iter().zip(gt) {
            c.add(p, g);
        }
        Ok(c.metrics())
    }
}

/// `n` points uniform in the padded cube `[-(1 + padding) / 2, (1 + padding) / 2]^3` of the
/// normalised frame (padding 0.1 gives ONet's `[-0.55, 0.55]^3`). Deterministic for `seed`,
/// independent of the thread count.
pub fn volume_points(n: usize, padding: f32, seed: u64) -> Vec<Vec3> {
    let mut out = vec![Vec3::ZERO; n];
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(k, chunk)| fill_uniform(chunk, padding, seed, k as u64));
    out
}

fn fill_uniform(chunk: &mut [Vec3], padding: f32, seed: u64, stream: u64) {
    let h = 0.5 * (1.0 + padding);
    let mut r = rng::stream(seed, stream);
    for p in chunk {
        *p = Vec3::new(r.random_range(-h..h), r.random_range(-h..h), r.random_range(-h..h));
    }
}

/// Volumetric metrics of two shapes given as inside tests: `n` uniform points in the padded cube
/// (see [`volume_points`], same points for the same `seed`), labelled by `pred_inside` and
/// `gt_inside` (points in the GT's normalised frame; each returns one label per point). Points
/// are generated and labelled in chunks, so memory stays bounded for any `n`.
///
/// # Errors
/// [`GeometryError::InvalidInput`] for `n == 0`, a negative or non-finite padding, or a labeller
/// that returns the wrong number of labels.
pub fn volume_metrics<P, G>(
    pred_inside: P,
    gt_inside: G,
    n: usize,
    padding: f32,
    seed: u64,
) -> Result<VolumeMetrics>
where
    P: Fn(&[Vec3]) -> Vec<bool>,
    G: Fn(&[Vec3]) -> Vec<bool>,
{
    if n == 0 || !(padding.is_finite() && padding >= 0.0) {
        return Err(GeometryError::invalid("volume metrics", format!("{n} points, padding {padding}")));
    }
    // Label in blocks of many chunks (labellers are parallel inside); the points of a block are
    // the same as `volume_points` would give.
    const BLOCK: usize = 16 * CHUNK;
    let mut counts = Counts::default();
    let mut pts = vec![Vec3::ZERO; BLOCK.min(n)];
    for start in (0..n).step_by(BLOCK) {
        let len = BLOCK.min(n - start);
        let block = &mut pts[..len];
        let first_chunk = start / CHUNK;
        block
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(k, c)| fill_uniform(c, padding, seed, (first_chunk + k) as u64));
        let (p, g) = (pred_inside(block), gt_inside(block));
        if p.len() != len || g.len() != len {
            return Err(GeometryError::invalid(
                "volume metrics",
                format!("labellers returned {} and {} labels for {len} points", p.len(), g.len()),
            ));
        }
        for (&a, &b) in p.iter().zip(&g) {
            counts.add(a, b);
        }
    }
    Ok(counts.metrics())
}

/// Surface agreement of two sampled surfaces (distances in the units of the points, normally the
/// GT's normalised frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SurfaceMetrics {
    /// Mean distance from each predicted point to the nearest GT point.
    pub accuracy: f64,
    /// Mean distance from each GT point to the nearest predicted point.
    pub completeness: f64,
    /// Chamfer-L1: `(accuracy + completeness) / 2`.
    pub chamfer_l1: f64,
    /// Fraction of predicted points within `tau` of the GT points.
    pub precision: f64,
    /// Fraction of GT points within `tau` of the predicted points.
    pub recall: f64,
    /// Harmonic mean of precision and recall (the F-score at `tau`).
    pub f1: f64,
    /// Mean `|n_a . n_b|` of nearest neighbours' unit normals, averaged over both directions;
    /// `None` when normals were not given.
    pub normal_consistency: Option<f64>,
}

/// One direction of the nearest-neighbour comparison.
struct OneWay {
    mean_dist: f64,
    within_tau: f64,
    normal_dot: Option<f64>,
}

/// Surface metrics of predicted points against GT points (same frame, same units), with optional
/// normals (any length; normalised here). `tau` is the F-score threshold (ONet/ConvONet: 0.01 of
/// the normalised size); a distance equal to `tau` counts as within.
///
/// # Errors
/// [`GeometryError::InvalidInput`] for an empty point set, non-finite coordinates, normals
/// whose count differs from the points', or a `tau` that is not finite and positive.
pub fn surface_metrics(
    pred: &[Vec3],
    pred_normals: Option<&[Vec3]>,
    gt: &[Vec3],
    gt_normals: Option<&[Vec3]>,
    tau: f32,
) -> Result<SurfaceMetrics> {
    check_points("predicted points", pred, pred_normals)?;
    check_points("ground-truth points", gt, gt_normals)?;
    if !(tau.is_finite() && tau > 0.0) {
        return Err(GeometryError::invalid("tau", format!("{tau}: must be finite and positive")));
    }
    // One grid per set; each set is queried in the other's grid (batched by cell); the sums run
    // over fixed chunks in the input order, so they do not depend on the thread count.
    let (grid_pred, grid_gt) = rayon::join(|| PointGrid::new(pred), || PointGrid::new(gt));
    let (grid_pred, grid_gt) = (grid_pred?, grid_gt?);
    let (acc, comp) = rayon::join(
        || one_way(pred, pred_normals, &grid_gt, gt_normals, tau),
        || one_way(gt, gt_normals, &grid_pred, pred_normals, tau),
    );
    Ok(SurfaceMetrics {
        accuracy: acc.mean_dist,
        completeness: comp.mean_dist,
        chamfer_l1: 0.5 * (acc.mean_dist + comp.mean_dist),
        precision: acc.within_tau,
        recall: comp.within_tau,
        f1: f1(acc.within_tau, comp.within_tau),
        normal_consistency: acc.normal_dot.zip(comp.normal_dot).map(|(a, b)| 0.5 * (a + b)),
    })
}

fn check_points(what: &str, p: &[Vec3], n: Option<&[Vec3]>) -> Result<()> {
    if p.is_empty() {
        return Err(GeometryError::invalid(what, "no points"));
    }
    if let Some(i) = p.iter().position(|v| !v.is_finite()) {
        return Err(GeometryError::invalid(what, format!("point {i} is not finite ({})", p[i])));
    }
    if let Some(n) = n {
        if n.len() != p.len() {
            return Err(GeometryError::invalid(what, format!("{} points but {} normals", p.len(), n.len())));
        }
        if let Some(i) = n.iter().position(|v| !v.is_finite()) {
            return Err(GeometryError::invalid(what, format!("normal {i} is not finite ({})", n[i])));
        }
    }
    Ok(())
}

/// Nearest neighbours of the points `from` in `to`: mean distance, fraction within `tau`, and
/// mean |dot| of the unit normals of the neighbour pairs (when both normals are given).
fn one_way(
    from: &[Vec3],
    from_normals: Option<&[Vec3]>,
    to: &PointGrid,
    to_normals: Option<&[Vec3]>,
    tau: f32,
) -> OneWay {
    let tau2 = tau * tau;
    let normals = from_normals.zip(to_normals);
    let nn = to.nearest_all(from);
    // Per chunk: (sum of distances, count within tau, sum of |dot|).
    let sums: Vec<(f64, u64, f64)> = nn
        .par_chunks(CHUNK)
        .enumerate()
        .map(|(k, chunk)| {
            let (mut d, mut w, mut nd) = (0.0f64, 0u64, 0.0f64);
            for (i, &(j, d2)) in chunk.iter().enumerate() {
                d += (d2 as f64).sqrt();
                w += (d2 <= tau2) as u64;
                if let Some((a, b)) = normals {
                    let (na, nb) = (a[k * CHUNK + i].normalize_or_zero(), b[j as usize].normalize_or_zero());
                    nd += na.dot(nb).abs().min(1.0) as f64;
                }
            }
            (d, w, nd)
        })
        .collect();
    let n = from.len() as f64;
    let (d, w, nd) = sums.iter().fold((0.0, 0u64, 0.0), |a, s| (a.0 + s.0, a.1 + s.1, a.2 + s.2));
    OneWay { mean_dist: d / n, within_tau: w as f64 / n, normal_dot: normals.map(|_| nd / n) }
}

/// Options of [`evaluate_shape`] (defaults as in Occupancy Networks / ConvONet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeEvalOptions {
    /// Surface points sampled on each mesh (default 100,000).
    pub n_points: usize,
    /// F-score threshold in the GT's normalised frame (default 0.01).
    pub tau: f32,
    /// Uniform points for the volumetric metrics (default 1,000,000).
    pub n_volume: usize,
    /// Padding of the volume cube (default 0.1: `[-0.55, 0.55]^3`).
    pub padding: f32,
    /// Seed of all sampling: both surfaces are sampled with `seed` (identical meshes give identical
    /// samples, hence perfect scores), the volume points with `seed + 1`.
    pub seed: u64,
}

impl Default for ShapeEvalOptions {
    fn default() -> Self {
        Self { n_points: 100_000, tau: 0.01, n_volume: 1_000_000, padding: 0.1, seed: 0 }
    }
}

/// All shape metrics of a predicted mesh against a ground-truth mesh, both taken into the GT's
/// normalised frame (see [`crate::Normalization`]). Field names are those of the
/// `shapegrasp eval shape` JSON.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ShapeMetrics {
    /// Volumetric IoU.
    pub iou: f64,
    /// Volumetric precision.
    pub precision: f64,
    /// Volumetric recall.
    pub recall: f64,
    /// Volumetric F1.
    pub f1: f64,
    /// Chamfer-L1 (normalised frame units).
    pub chamfer_l1: f64,
    /// Mean distance pred -> GT.
    pub accuracy: f64,
    /// Mean distance GT -> pred.
    pub completeness: f64,
    /// Surface F-score at tau.
    pub surface_f1: f64,
    /// Fraction of predicted surface points within tau of the GT surface points.
    pub surface_precision: f64,
    /// Fraction of GT surface points within tau of the predicted surface points.
    pub surface_recall: f64,
    /// Normal consistency (mean |cos| of nearest neighbours' normals, both directions).
    pub normal_consistency: f64,
}

/// Worst-case distance of Occupancy Networks' evaluation for an empty prediction: `sqrt(3)`, the
/// diagonal of the unit cube `[-0.5, 0.5]^3` (ONet `im2mesh/eval.py` and ConvONet `src/eval.py`,
/// `EMPTY_PCL_DICT`: accuracy = completeness = sqrt(3)).
pub const EMPTY_DISTANCE: f64 = 1.732_050_807_568_877_2;

impl ShapeMetrics {
    /// The scores of an empty prediction (no triangles, or no surface area), as Occupancy
    /// Networks / ConvONet score it (`MeshEvaluator.eval_mesh` with an empty mesh): IoU 0;
    /// accuracy = completeness = [`EMPTY_DISTANCE`]; normal consistency -1
    /// (`EMPTY_PCL_DICT_NORMALS`). ONet's empty dictionary has no `chamfer-L1` entry (its
    /// "chamfer" 6 is the squared-distance sum 3 + 3); Chamfer-L1 here is the mean of accuracy
    /// and completeness as for any other prediction, hence also `sqrt(3)`. The volumetric
    /// precision, recall and F1 and all surface F-score values are 0 (nothing predicted, nothing
    /// matched), which is what ConvONet's F-score gives for no points within tau.
    pub fn empty_prediction() -> Self {
        Self {
            iou: 0.0,
            precision: 0.0,
            recall: 0.0,
            f1: 0.0,
            chamfer_l1: EMPTY_DISTANCE,
            accuracy: EMPTY_DISTANCE,
            completeness: EMPTY_DISTANCE,
            surface_f1: 0.0,
            surface_precision: 0.0,
            surface_recall: 0.0,
            normal_consistency: -1.0,
        }
    }
}

/// Evaluates `pred` against `gt`: both are mapped into the GT's normalised frame; surfaces are
/// sampled by area ([`crate::sample::sample_surface`]) and compared with [`surface_metrics`];
/// occupancy comes from [`crate::occupancy::Occupancy`] (generalized winding number, inside
/// above 0.5) on [`volume_points`].
///
/// An empty prediction (no faces, or faces of zero total area: nothing can be sampled) is not an
/// error: it scores [`ShapeMetrics::empty_prediction`], the worst case, as in ONet. A prediction
/// with a surface but no volume (an open sheet, or a shape away from the GT) is evaluated
/// normally and gets IoU 0 from the labels.
///
/// # Errors
/// A GT mesh that cannot be normalised, sampled or labelled (no faces, zero area), a predicted
/// mesh with non-finite vertices, or bad options.
pub fn evaluate_shape(pred: &Mesh, gt: &Mesh, opts: &ShapeEvalOptions) -> Result<ShapeMetrics> {
    if opts.n_points == 0 || opts.n_volume == 0 {
        return Err(GeometryError::invalid(
            "shape evaluation",
            format!(
                "{} surface points and {} volume points: both must be positive",
                opts.n_points, opts.n_volume
            ),
        ));
    }
    let norm = gt.normalization()?;
    let m = norm.matrix();
    let (gt_n, pred_n) = (gt.transformed(&m), pred.transformed(&m));
    let gs = sample::sample_surface(&gt_n, opts.n_points, opts.seed)?;
    if let Some(i) = pred.vertices.iter().position(|v| !v.is_finite()) {
        return Err(GeometryError::invalid("predicted mesh", format!("vertex {i} is not finite")));
    }
    let area = pred_n.area();
    if pred_n.faces.is_empty() || area.is_nan() || area <= 0.0 {
        tracing::warn!(
            "empty prediction ({} faces, area {area}): scored as the worst case",
            pred.faces.len()
        );
        return Ok(ShapeMetrics::empty_prediction());
    }
    let ps = sample::sample_surface(&pred_n, opts.n_points, opts.seed)?;
    let s = surface_metrics(&ps.points, Some(&ps.normals), &gs.points, Some(&gs.normals), opts.tau)?;
    let (occ_pred, occ_gt) = (Occupancy::new(&pred_n)?, Occupancy::new(&gt_n)?);
    let v = volume_metrics(
        |p| occ_pred.contains(p),
        |p| occ_gt.contains(p),
        opts.n_volume,
        opts.padding,
        opts.seed.wrapping_add(1),
    )?;
    Ok(ShapeMetrics {
        iou: v.iou,
        precision: v.precision,
        recall: v.recall,
        f1: v.f1,
        chamfer_l1: s.chamfer_l1,
        accuracy: s.accuracy,
        completeness: s.completeness,
        surface_f1: s.f1,
        surface_precision: s.precision,
        surface_recall: s.recall,
        normal_consistency: s.normal_consistency.unwrap_or(f64::NAN),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A square grid of points on the plane z = `z`, side 1 with `k x k` points.
    fn plane(k: usize, z: f32, x_max: f32) -> Vec<Vec3> {
        let mut v = Vec::new();
        for i in 0..k {
            for j in 0..k {
                let x = i as f32 / (k - 1) as f32;
                if x <= x_max + 1e-6 {
                    v.push(Vec3::new(x, j as f32 / (k - 1) as f32, z));
                }
            }
        }
        v
    }

    /// Issue 19, item 1: points past f32's squared-distance range (a mesh scaled to 1e30) made
    /// every distance infinite and `one_way` index a missing neighbour; now an error.
    #[test]
    fn huge_points_are_an_error_not_a_panic() {
        let gt = plane(20, 0.0, 1.0);
        let huge: Vec<Vec3> = gt.iter().map(|&p| p * 1e30).collect();
        for (pred, gt) in [(&huge, &gt), (&gt, &huge)] {
            let e = surface_metrics(pred, None, gt, None, 0.01).unwrap_err().to_string();
            assert!(e.starts_with("nearest-neighbour grid: point ") && e.contains("overflow"), "{e}");
        }
        let far: Vec<Vec3> = gt.iter().map(|&p| p * 1e15).collect();
        let s = surface_metrics(&far, None, &gt, None, 0.01).unwrap();
        assert!(s.accuracy > 1e13 && s.accuracy.is_finite(), "{s:?}");
    }

    #[test]
    fn surface_against_itself_is_perfect() {
        let p = plane(50, 0.0, 1.0);
        let n = vec![Vec3::Z; p.len()];
        let m = surface_metrics(&p, Some(&n), &p, Some(&n), 0.01).unwrap();
        assert_eq!((m.accuracy, m.completeness, m.chamfer_l1), (0.0, 0.0, 0.0));
        assert_eq!((m.precision, m.recall, m.f1), (1.0, 1.0, 1.0));
        assert!((m.normal_consistency.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn shifted_plane_gives_the_shift_as_chamfer() {
        let gt = plane(40, 0.0, 1.0);
        for (d, inside) in [(0.002f32, true), (0.05, false)] {
            let pred = plane(40, d, 1.0);
            // Tilted pred normals: |dot| = cos(angle).
            let ang = 0.3f32;
            let pn = vec![Vec3::new(ang.sin(), 0.0, -ang.cos()); pred.len()];
            let gn = vec![Vec3::Z * 2.0; gt.len()];
            let m = surface_metrics(&pred, Some(&pn), &gt, Some(&gn), 0.01).unwrap();
            for v in [m.accuracy, m.completeness, m.chamfer_l1] {
                assert!((v - d as f64).abs() < 1e-6, "d {d}: {m:?}");
            }
            let expect = if inside { 1.0 } else { 0.0 };
            assert_eq!((m.precision, m.recall, m.f1), (expect, expect, expect));
            assert!((m.normal_consistency.unwrap() - ang.cos() as f64).abs() < 1e-6);
        }
    }

    #[test]
    fn partial_prediction_is_precise_but_incomplete() {
        let gt = plane(41, 0.0, 1.0);
        // Left 11 of 41 columns.
        let pred = plane(41, 0.0, 0.25);
        let m = surface_metrics(&pred, None, &gt, None, 0.01).unwrap();
        assert_eq!(m.precision, 1.0);
        assert_eq!(m.accuracy, 0.0);
        assert!((m.recall - 11.0 / 41.0).abs() < 1e-12, "{m:?}");
        // Completeness: column i (x = i/40) is (i - 10)/40 from the prediction for i > 10.
        let expect: f64 = (11..41).map(|i| (i - 10) as f64 / 40.0).sum::<f64>() / 41.0;
        assert!((m.completeness - expect).abs() < 1e-6, "{} vs {expect}", m.completeness);
        assert!(m.normal_consistency.is_none());
        // Swapping roles swaps precision and recall.
        let s = surface_metrics(&gt, None, &pred, None, 0.01).unwrap();
        assert_eq!((s.precision, s.recall), (m.recall, m.precision));
        assert_eq!((s.accuracy, s.completeness), (m.completeness, m.accuracy));
    }

    #[test]
    fn volume_metrics_of_analytic_boxes() {
        // GT: x < 0; pred: x < 0.1375 (a quarter of the cube's 1.1 width more), same points.
        let gt = |ps: &[Vec3]| ps.iter().map(|p| p.x < 0.0).collect::<Vec<_>>();
        let pred = |ps: &[Vec3]| ps.iter().map(|p| p.x < 0.1375).collect::<Vec<_>>();
        let same = volume_metrics(gt, gt, 200_000, 0.1, 5).unwrap();
        assert_eq!((same.iou, same.precision, same.recall, same.f1), (1.0, 1.0, 1.0, 1.0));
        let m = volume_metrics(pred, gt, 200_000, 0.1, 5).unwrap();
        // Expected: |gt| = 0.5, |pred| = 0.625 of the cube; IoU 0.8, precision 0.8, recall 1.
        assert_eq!(m.recall, 1.0);
        assert!((m.iou - 0.8).abs() < 0.005 && (m.precision - 0.8).abs() < 0.005, "{m:?}");
        // The streamed labelling uses exactly the points of `volume_points`.
        let pts = volume_points(200_000, 0.1, 5);
        let direct = VolumeMetrics::from_labels(&pred(&pts), &gt(&pts)).unwrap();
        assert_eq!(direct, m);
        assert!(pts.iter().all(|p| p.abs().max_element() <= 0.55));
        assert_eq!(volume_points(1000, 0.1, 6), volume_points(1000, 0.1, 6));
        assert_ne!(volume_points(1000, 0.1, 6), volume_points(1000, 0.1, 7));
    }

    #[test]
    fn evaluate_shape_of_cubes() {
        use crate::math::Mat4;
        let opts = ShapeEvalOptions { n_points: 20_000, n_volume: 200_000, ..Default::default() };
        // In metres, off-centre: the GT frame normalises it to the unit cube.
        let gt = crate::primitives::cuboid(Vec3::splat(0.2))
            .transformed(&Mat4::from_translation(Vec3::new(0.3, -0.1, 0.7)));
        let same = evaluate_shape(&gt, &gt, &opts).unwrap();
        assert_eq!((same.iou, same.f1), (1.0, 1.0));
        assert_eq!((same.chamfer_l1, same.surface_f1, same.normal_consistency), (0.0, 1.0, 1.0));
        // The same cube tessellated differently (each face split into 4 triangles) is not the
        // same sample set: Chamfer-L1 is then the sampling spacing (~0.5 sqrt(area / n)).
        let mut fine = gt.clone();
        for f in 0..12 {
            let [a, b, c] = gt.faces[f];
            let m = (gt.vertices[a as usize] + gt.vertices[b as usize] + gt.vertices[c as usize]) / 3.0;
            fine.vertices.push(m);
            let k = fine.vertices.len() as u32 - 1;
            fine.faces[f] = [a, b, k];
            fine.faces.extend([[b, c, k], [c, a, k]]);
        }
        let re = evaluate_shape(&fine, &gt, &opts).unwrap();
        assert_eq!(re.iou, 1.0);
        assert!(re.chamfer_l1 > 0.0 && re.chamfer_l1 < 0.6 * (6.0f64 / 20_000.0).sqrt(), "{re:?}");
        // Only points near the cube edges find a neighbour on the perpendicular face.
        assert!(re.normal_consistency > 0.97 && re.normal_consistency < 1.0, "{re:?}");
        // A cube 10 % larger (same centre): in the GT frame side 1.1 vs 1, volume ratio 1/1.331.
        let big = crate::primitives::cuboid(Vec3::splat(0.22))
            .transformed(&Mat4::from_translation(Vec3::new(0.3, -0.1, 0.7)));
        let m = evaluate_shape(&big, &gt, &opts).unwrap();
        assert_eq!(m.recall, 1.0);
        assert!((m.iou - 1.0 / 1.331).abs() < 0.01, "{m:?}");
        assert!((m.precision - 1.0 / 1.331).abs() < 0.01);
        // Faces 0.05 apart, so every pred point is >= 0.05 from the GT points except near edges.
        assert!(m.accuracy > 0.045 && m.accuracy < 0.07, "{m:?}");
        assert!(m.surface_f1 < 0.05, "{m:?}");
    }

    #[test]
    fn empty_prediction_is_the_worst_case() {
        let opts = ShapeEvalOptions { n_points: 5000, n_volume: 50_000, ..Default::default() };
        let gt = crate::primitives::cuboid(Vec3::splat(0.2));
        // No faces at all, and faces of zero area (all three corners equal).
        let none = Mesh::default();
        let flat = Mesh { vertices: vec![Vec3::ONE; 3], faces: vec![[0, 1, 2]] };
        for pred in [&none, &flat] {
            let m = evaluate_shape(pred, &gt, &opts).unwrap();
            assert_eq!(m, ShapeMetrics::empty_prediction());
            assert_eq!((m.iou, m.f1, m.surface_f1, m.normal_consistency), (0.0, 0.0, 0.0, -1.0));
            assert_eq!(m.chamfer_l1, 3f64.sqrt());
        }
        // Worse than any real prediction inside the unit cube: the farthest two points of the
        // cube are sqrt(3) apart.
        let small = crate::primitives::cuboid(Vec3::splat(0.02))
            .transformed(&crate::math::Mat4::from_translation(Vec3::splat(0.09)));
        let m = evaluate_shape(&small, &gt, &opts).unwrap();
        assert!(m.chamfer_l1 < EMPTY_DISTANCE && m.iou > 0.0 && m.iou < 0.01, "{m:?}");
        // A prediction with a surface but no volume (one open square) has IoU 0 from the labels.
        let sheet = Mesh {
            vertices: vec![
                Vec3::ZERO,
                Vec3::new(0.1, 0.0, 0.0),
                Vec3::new(0.1, 0.1, 0.0),
                Vec3::new(0.0, 0.1, 0.0),
            ],
            faces: vec![[0, 1, 2], [0, 2, 3]],
        };
        let m = evaluate_shape(&sheet, &gt, &opts).unwrap();
        assert_eq!((m.iou, m.precision, m.recall), (0.0, 0.0, 0.0), "{m:?}");
        assert!(m.chamfer_l1 > 0.0 && m.chamfer_l1 < 0.5, "{m:?}");
        // The GT must still be a real mesh, and a NaN prediction is an error.
        assert!(evaluate_shape(&gt, &none, &opts).is_err());
        let nan = Mesh { vertices: vec![Vec3::NAN; 3], faces: vec![[0, 1, 2]] };
        assert!(evaluate_shape(&nan, &gt, &opts).is_err());
    }

    #[test]
    fn surface_metrics_match_brute_force() {
        // Two noisy spheres, one partial (a cap only), so that some queries are far from the
        // other set (the grid's tree fallback) and most are near.
        let mut g = rng::seeded(9);
        let mut sphere = |n: usize, r: f32, cap: f32| {
            let mut v = Vec::new();
            while v.len() < n {
                let p = Vec3::new(
                    g.random_range(-1.0..1.0),
                    g.random_range(-1.0..1.0),
                    g.random_range(-1.0..1.0),
                );
                let l = p.length();
                if l > 0.1 && l <= 1.0 && p.z / l >= cap {
                    v.push(p / l * r + Vec3::splat(g.random_range(-0.003..0.003)));
                }
            }
            v
        };
        let gt = sphere(6000, 0.4, -1.0);
        let pred = sphere(5000, 0.41, 0.3);
        let gn: Vec<Vec3> = gt.iter().map(|p| p.normalize()).collect();
        let pn: Vec<Vec3> = pred.iter().map(|p| p.normalize() * 3.0).collect();
        let m = surface_metrics(&pred, Some(&pn), &gt, Some(&gn), 0.01).unwrap();
        let brute = |from: &[Vec3], fn_: &[Vec3], to: &[Vec3], tn: &[Vec3]| {
            let (mut d, mut w, mut nd) = (0.0f64, 0usize, 0.0f64);
            for (p, n) in from.iter().zip(fn_) {
                let (j, d2) = to.iter().enumerate().fold((0, f32::INFINITY), |b, (j, q)| {
                    let d2 = (*q - *p).length_squared();
                    if d2 < b.1 { (j, d2) } else { b }
                });
                d += (d2 as f64).sqrt();
                w += (d2 <= 1e-4) as usize;
                nd += n.normalize().dot(tn[j].normalize()).abs().min(1.0) as f64;
            }
            let k = from.len() as f64;
            (d / k, w as f64 / k, nd / k)
        };
        let (acc, prec, na) = brute(&pred, &pn, &gt, &gn);
        let (comp, rec, nc) = brute(&gt, &gn, &pred, &pn);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
        assert!(close(m.accuracy, acc) && close(m.completeness, comp), "{m:?} vs {acc} {comp}");
        assert_eq!((m.precision, m.recall), (prec, rec));
        assert!(close(m.normal_consistency.unwrap(), 0.5 * (na + nc)));
        // The cap leaves most of the GT far from the prediction.
        assert!(m.recall < 0.5 && m.completeness > 0.1, "{m:?}");
    }

    #[test]
    fn label_edge_cases_and_errors() {
        let m = VolumeMetrics::from_labels(&[false, false], &[false, false]).unwrap();
        assert_eq!((m.iou, m.f1), (1.0, 1.0));
        let m = VolumeMetrics::from_labels(&[true, false], &[false, false]).unwrap();
        assert_eq!((m.iou, m.precision, m.recall, m.f1), (0.0, 0.0, 0.0, 0.0));
        let m = VolumeMetrics::from_labels(&[true, true, false, false], &[true, false, true, false]).unwrap();
        assert_eq!((m.iou, m.precision, m.recall), (1.0 / 3.0, 0.5, 0.5));
        assert!(VolumeMetrics::from_labels(&[true], &[]).is_err());
        let p = [Vec3::ZERO];
        assert!(surface_metrics(&[], None, &p, None, 0.01).is_err());
        assert!(surface_metrics(&[Vec3::NAN], None, &p, None, 0.01).is_err());
        assert!(surface_metrics(&p, Some(&[]), &p, None, 0.01).is_err());
        assert!(surface_metrics(&p, None, &p, None, 0.0).is_err());
        let bad = |ps: &[Vec3]| vec![true; ps.len() + 1];
        let ok = |ps: &[Vec3]| vec![true; ps.len()];
        assert!(volume_metrics(bad, ok, 10, 0.1, 0).is_err());
    }
}
