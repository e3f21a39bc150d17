//! Multi-resolution iso-surface extraction (MISE, Mescheder et al., Occupancy Networks 2019).
//!
//! An implicit function (typically a network) is evaluated on a coarse grid first; only cells
//! whose corners straddle the level, plus a ring of neighbouring cells, are subdivided, and only
//! the new points are evaluated. After the last subdivision the points that were never evaluated
//! take the value of an evaluated grid point of the unrefined cell around them (the same side of
//! the level as that cell's corners), and [`marching_cubes`](crate::mc::marching_cubes) runs on
//! the final grid. The grid is padded by one layer of a clearly-outside value first (as ONet
//! does), so the surface is closed even where it touches the bounds.
//!
//! As in ONet, a part thinner than a coarse cell that no coarse cell's corners straddle (and
//! that lies beyond the ring around those that do) is missed: choose `resolution0` for the
//! thinnest part that must survive.

use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mc;
use crate::mesh::{Aabb, Mesh};

/// Points per call of the implicit function (the last call of a level may be smaller).
pub const BATCH: usize = 1 << 16;

/// What an extraction cost.
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MiseStats {
    /// Total number of points evaluated (each grid point at most once).
    pub evaluations: usize,
    /// Points evaluated at each level, coarsest first (`upsampling_steps + 1` entries).
    pub per_level: Vec<usize>,
    /// Calls of the implicit function.
    pub calls: usize,
    /// Points of the final dense grid, `(resolution0 * 2^upsampling_steps + 1)^3`, for comparison.
    pub dense_points: usize,
}

/// Extracts the iso-surface `{f = level}` of an implicit function with MISE.
///
/// `f` maps a batch of points (same frame and units as `bounds`) to one value each; values greater
/// than `level` are inside. The final grid has `resolution0 * 2^upsampling_steps` cells per axis
/// (points at `bounds.min + (i / R) * extent`, `i = 0..=R`), e.g. 32 and 2 give 128 cells
/// (129^3 points) as in Occupancy Networks. The mesh is closed and outward-oriented.
///
/// # Errors
/// [`GeometryError::InvalidInput`] for `resolution0 == 0`, a final resolution above 1024 cells,
/// bad bounds or level, or when `f` returns the wrong number of values or a non-finite value.
pub fn extract<F>(
    f: F,
    bounds: Aabb,
    resolution0: usize,
    upsampling_steps: u32,
    level: f32,
) -> Result<(Mesh, MiseStats)>
where
    F: Fn(&[Vec3]) -> Vec<f32>,
{
    if resolution0 == 0 || upsampling_steps > 10 || resolution0 << upsampling_steps > 1024 {
        return Err(GeometryError::invalid(
            "mise",
            format!(
                "resolution0 {resolution0} with {upsampling_steps} upsampling steps: need 1..=1024 cells"
            ),
        ));
    }
    if !(bounds.min.is_finite() && bounds.max.is_finite() && bounds.max.cmpgt(bounds.min).all()) {
        return Err(GeometryError::invalid(
            "bounds",
            format!("min {} max {}: must be finite with max > min on every axis", bounds.min, bounds.max),
        ));
    }
    if !level.is_finite() {
        return Err(GeometryError::invalid("level", format!("{level} is not finite")));
    }
    let r = resolution0 << upsampling_steps;
    let n = r + 1;
    let idx = |x: usize, y: usize, z: usize| (x * n + y) * n + z;
    let mut grid = Evaluated {
        values: vec![0.0; n * n * n],
        done: vec![false; n * n * n],
        n,
        bounds,
        r,
        stats: MiseStats { dense_points: n * n * n, ..Default::default() },
    };

    // Level 0: every point of the coarse grid.
    let mut h = 1usize << upsampling_steps;
    let coarse: Vec<usize> = (0..=resolution0)
        .flat_map(|x| (0..=resolution0).flat_map(move |y| (0..=resolution0).map(move |z| [x, y, z])))
        .map(|[x, y, z]| idx(x * h, y * h, z * h))
        .collect();
    grid.evaluate(&f, coarse)?;
    // Candidate cells at the current level, as lower-corner cell coordinates in units of h.
    let mut candidates: Vec<[usize; 3]> = (0..resolution0)
        .flat_map(|x| (0..resolution0).flat_map(move |y| (0..resolution0).map(move |z| [x, y, z])))
        .collect();

    while h > 1 {
        let m = r / h; // cells per axis at this level
        let mut marked = vec![false; m * m * m];
        let mut refine: Vec<[usize; 3]> = Vec::new();
        for &c in &candidates {
            if !grid.straddles(c, h, level) {
                continue;
            }
            // The cell and its 26 neighbours.
            for dx in -1i64..=1 {
                for dy in -1i64..=1 {
                    for dz in -1i64..=1 {
                        let q = [c[0] as i64 + dx, c[1] as i64 + dy, c[2] as i64 + dz];
                        if q.iter().any(|&v| v < 0 || v >= m as i64) {
                            continue;
                        }
                        let q = q.map(|v| v as usize);
                        let k = (q[0] * m + q[1]) * m + q[2];
                        if !marked[k] {
                            marked[k] = true;
                            refine.push(q);
                        }
                    }
                }
            }
        }
        refine.sort_unstable();
        // Subdivide: all points at step h/2 of the refined cells that are still unknown.
        let half = h / 2;
        let mut new_points = Vec::new();
        for &c in &refine {
            for i in 0..3 {
                for j in 0..3 {
                    for k in 0..3 {
                        let p = idx(c[0] * h + i * half, c[1] * h + j * half, c[2] * h + k * half);
                        if !grid.done[p] {
                            grid.done[p] = true;
                            new_points.push(p);
                        }
                    }
                }
            }
        }
        grid.evaluate(&f, new_points)?;
        candidates = refine
            .iter()
            .flat_map(|c| {
                (0..8).map(move |b| [2 * c[0] + (b >> 2 & 1), 2 * c[1] + (b >> 1 & 1), 2 * c[2] + (b & 1)])
            })
            .collect();
        h = half;
    }

    // Fill and pad in one pass: an unevaluated point takes the value of the lower corner of the
    // smallest cell around it (at any level) whose corner was evaluated; the coarse grid's
    // points always are. Then one layer of a value far below the level around everything.
    let fill = level - 1.0e6 * (1.0 + level.abs());
    let p = n + 2;
    let mut padded = vec![fill; p * p * p];
    let (values, done) = (&grid.values, &grid.done);
    padded.par_chunks_mut(p * p).enumerate().for_each(|(px, slice)| {
        if px == 0 || px == p - 1 {
            return;
        }
        let x = px - 1;
        for y in 0..n {
            for z in 0..n {
                let i = idx(x, y, z);
                slice[(y + 1) * p + z + 1] = if done[i] {
                    values[i]
                } else {
                    let mut s = 2;
                    loop {
                        let q = idx(x & !(s - 1), y & !(s - 1), z & !(s - 1));
                        if done[q] {
                            break values[q];
                        }
                        s *= 2;
                    }
                };
            }
        }
    });
    let step = bounds.extent() / r as f32;
    let pb = Aabb { min: bounds.min - step, max: bounds.max + step };
    let mesh = mc::marching_cubes(&padded, [p; 3], pb, level)?;
    Ok((mesh, grid.stats))
}

/// The final-resolution grid with the points evaluated so far.
struct Evaluated {
    values: Vec<f32>,
    /// Whether a point has been evaluated (or is being evaluated in the current batch).
    done: Vec<bool>,
    n: usize,
    bounds: Aabb,
    r: usize,
    stats: MiseStats,
}

impl Evaluated {
    fn position(&self, i: usize) -> Vec3 {
        let n = self.n;
        let (x, y, z) = (i / (n * n), i / n % n, i % n);
        let t = Vec3::new(x as f32, y as f32, z as f32) / self.r as f32;
        self.bounds.min + t * self.bounds.extent()
    }

    /// Evaluates `f` on the given grid points, in batches of [`BATCH`], and marks them done.
    fn evaluate<F: Fn(&[Vec3]) -> Vec<f32>>(&mut self, f: &F, points: Vec<usize>) -> Result<()> {
        let mut pos = Vec::with_capacity(BATCH.min(points.len()));
        for chunk in points.chunks(BATCH) {
            pos.clear();
            pos.extend(chunk.iter().map(|&i| self.position(i)));
            let v = f(&pos);
            self.stats.calls += 1;
            if v.len() != chunk.len() {
                return Err(GeometryError::invalid(
                    "mise",
                    format!("the implicit function returned {} values for {} points", v.len(), chunk.len()),
                ));
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(GeometryError::invalid(
                    "mise",
                    format!("the implicit function returned {} at point {}", v[k], pos[k]),
                ));
            }
            for (&i, &val) in chunk.iter().zip(&v) {
                self.values[i] = val;
                self.done[i] = true;
            }
        }
        self.stats.evaluations += points.len();
        self.stats.per_level.push(points.len());
        Ok(())
    }

    /// Whether the corners of cell `c` (size `h`, all evaluated) lie on both sides of `level`.
    fn straddles(&self, c: [usize; 3], h: usize, level: f32) -> bool {
        let n = self.n;
        let mut inside = 0;
        for b in 0..8 {
            let (x, y, z) =
                (c[0] * h + (b >> 2 & 1) * h, c[1] * h + (b >> 1 & 1) * h, c[2] * h + (b & 1) * h);
            inside += (self.values[(x * n + y) * n + z] > level) as u32;
        }
        inside != 0 && inside != 8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> Aabb {
        Aabb { min: Vec3::splat(-0.55), max: Vec3::splat(0.55) }
    }

    fn dense(f: impl Fn(Vec3) -> f32, r: usize) -> Mesh {
        let n = r + 1;
        let b = bounds();
        let mut v = Vec::with_capacity(n * n * n);
        for x in 0..n {
            for y in 0..n {
                for z in 0..n {
                    let t = Vec3::new(x as f32, y as f32, z as f32) / r as f32;
                    v.push(f(b.min + t * b.extent()));
                }
            }
        }
        let (pv, pd, pb) = mc::pad(&v, [n; 3], b, -1.0e6).unwrap();
        mc::marching_cubes(&pv, pd, pb, 0.0).unwrap()
    }

    #[test]
    fn sphere_needs_far_fewer_evaluations_and_matches_dense() {
        let field = |p: Vec3| 0.3 - (p - Vec3::new(0.05, -0.02, 0.01)).length();
        let (m, stats) =
            extract(|ps: &[Vec3]| ps.iter().map(|&p| field(p)).collect(), bounds(), 32, 2, 0.0).unwrap();
        eprintln!("sphere r=0.3, 32 -> 128: {stats:?}");
        assert_eq!(stats.dense_points, 129 * 129 * 129);
        assert_eq!(stats.per_level.len(), 3);
        assert_eq!(stats.per_level[0], 33 * 33 * 33);
        assert!(stats.evaluations < stats.dense_points / 10, "{stats:?}");
        let d = dense(field, 128);
        // Same grid values near the surface, so the same triangles up to ordering.
        assert_eq!(m.faces.len(), d.faces.len());
        assert!((m.area() - d.area()).abs() < 1e-6 * d.area(), "{} vs {}", m.area(), d.area());
        assert!((m.signed_volume() - d.signed_volume()).abs() < 1e-6 * d.signed_volume());
        let r = 0.3f64;
        assert!((m.signed_volume() / (4.0 / 3.0 * std::f64::consts::PI * r.powi(3)) - 1.0).abs() < 0.01);
    }

    #[test]
    fn plate_and_border_box_match_dense_and_close() {
        // A plate a little thicker than a coarse cell (0.069), not aligned with the coarse grid,
        // plus a box that pokes out of the bounds (closed by the padding).
        let field = |p: Vec3| {
            let slab = 0.04 - (p.x - 0.0137).abs();
            let boxy = 0.1 - (p - Vec3::new(0.5, 0.3, 0.3)).abs().max_element();
            slab.min(0.4 - p.y.abs().max(p.z.abs())).max(boxy)
        };
        let (m, stats) =
            extract(|ps: &[Vec3]| ps.iter().map(|&p| field(p)).collect(), bounds(), 16, 3, 0.0).unwrap();
        assert!(stats.evaluations < stats.dense_points / 3, "{stats:?}");
        let d = dense(field, 128);
        let (vm, vd) = (m.signed_volume(), d.signed_volume());
        assert!((vm - vd).abs() < 0.02 * vd, "mise volume {vm}, dense {vd}");
        // Every edge in two faces with opposite directions.
        let mut edges = std::collections::HashMap::new();
        for f in &m.faces {
            for k in 0..3 {
                *edges.entry((f[k], f[(k + 1) % 3])).or_insert(0) += 1;
            }
        }
        assert!(edges.iter().all(|(&(a, b), &c)| c == 1 && edges.get(&(b, a)) == Some(&1)));
    }

    #[test]
    fn bad_functions_and_arguments_are_errors() {
        let ok = |ps: &[Vec3]| vec![0.0f32; ps.len()];
        assert!(extract(|ps: &[Vec3]| vec![0.0; ps.len() - 1], bounds(), 4, 1, 0.0).is_err());
        assert!(extract(|ps: &[Vec3]| vec![f32::NAN; ps.len()], bounds(), 4, 1, 0.0).is_err());
        assert!(extract(ok, bounds(), 0, 1, 0.0).is_err());
        assert!(extract(ok, bounds(), 64, 5, 0.0).is_err());
        let (m, s) = extract(ok, bounds(), 4, 2, 0.5).unwrap();
        assert!(m.faces.is_empty());
        assert_eq!(s.evaluations, 125);
    }
}
