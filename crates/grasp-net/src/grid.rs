//! The network input: occupancy probabilities on a gravity-aligned cube of cells.

use shapegrasp_geometry::math::Vec3;

use crate::error::{GraspNetError, Result};

/// Default grid resolution `R` (cells per axis).
pub const DEFAULT_RESOLUTION: usize = 32;
/// Default half edge length `h` of the grid cube (m).
pub const DEFAULT_HALF_EXTENT: f32 = 0.18;

/// Occupancy probabilities on an axis-aligned cube of `R^3` cells in the world frame (world z up,
/// gravity-aligned: the grid is never rotated with the camera).
///
/// Cell `(x, y, z)` is `values[(x * R + y) * R + z]`; its centre is
/// `center + ((i + 0.5) / R * 2h - h)` per axis (metres, world frame). Values are probabilities in
/// `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    /// Cells per axis `R`.
    pub resolution: usize,
    /// Centre of the cube (world frame, m).
    pub center: [f32; 3],
    /// Half edge length `h` of the cube (m).
    pub half_extent: f32,
    /// `R^3` occupancy probabilities, index `(x * R + y) * R + z`.
    pub values: Vec<f32>,
}

impl OccupancyGrid {
    /// The centres of all cells (world frame, m) in value order.
    pub fn cell_centers(center: [f32; 3], half_extent: f32, resolution: usize) -> Vec<Vec3> {
        let c = Vec3::from_array(center);
        let r = resolution;
        let step = 2.0 * half_extent / r as f32;
        let coord = |i: usize| (i as f32 + 0.5) * step - half_extent;
        let mut out = Vec::with_capacity(r * r * r);
        for x in 0..r {
            for y in 0..r {
                for z in 0..r {
                    out.push(c + Vec3::new(coord(x), coord(y), coord(z)));
                }
            }
        }
        out
    }

    /// Samples `f` (occupancy probability of world points, e.g. the completion network's
    /// decoder) at the cell centres. Errors when `f` returns the wrong number of values or values
    /// that are not probabilities, or for a bad centre, extent or resolution.
    pub fn sample(
        center: [f32; 3],
        half_extent: f32,
        resolution: usize,
        f: impl FnOnce(&[Vec3]) -> Vec<f32>,
    ) -> Result<Self> {
        Self::try_sample(center, half_extent, resolution, |p| Ok(f(p)))
    }

    /// As [`OccupancyGrid::sample`] with a fallible `f`; its error is passed through, this
    /// crate's errors are converted into `E` (e.g. `anyhow::Error`).
    pub fn try_sample<E: From<GraspNetError>>(
        center: [f32; 3],
        half_extent: f32,
        resolution: usize,
        f: impl FnOnce(&[Vec3]) -> std::result::Result<Vec<f32>, E>,
    ) -> std::result::Result<Self, E> {
        check_frame(center, half_extent, resolution)?;
        let points = Self::cell_centers(center, half_extent, resolution);
        let values = f(&points)?;
        let grid = Self { resolution, center, half_extent, values };
        grid.validate("sampled occupancy grid")?;
        Ok(grid)
    }

    /// Checks sizes and values; `what` names the grid in the error.
    pub fn validate(&self, what: &str) -> Result<()> {
        check_frame(self.center, self.half_extent, self.resolution)
            .map_err(|e| GraspNetError::Input(format!("{what}: {e}")))?;
        let n = self.resolution.pow(3);
        if self.values.len() != n {
            return Err(GraspNetError::Input(format!(
                "{what}: {} values for a {r}^3 grid ({n} expected)",
                self.values.len(),
                r = self.resolution
            )));
        }
        if let Some(i) = self.values.iter().position(|v| !(0.0..=1.0).contains(v)) {
            return Err(GraspNetError::Input(format!(
                "{what}: value {i} is {} (not a probability in [0, 1])",
                self.values[i]
            )));
        }
        Ok(())
    }

    /// Trilinear interpolation of the cell values at `rel`, a point relative to the centre (m,
    /// world axes). Cell centres carry the values; between the outermost centres and the cube's
    /// faces the nearest layer is held; outside the cube the value is 0 (empty).
    pub fn trilinear(&self, rel: Vec3) -> f32 {
        let (r, h) = (self.resolution, self.half_extent);
        // (glam's max_element skips NaN, hence the finiteness check.)
        if !rel.is_finite() || rel.abs().max_element() > h {
            return 0.0;
        }
        let last = (r - 1) as f32;
        let t = ((rel + Vec3::splat(h)) / (2.0 * h) * r as f32 - Vec3::splat(0.5))
            .clamp(Vec3::ZERO, Vec3::splat(last));
        let i0 = t.floor();
        let f = t - i0;
        let (x0, y0, z0) = (i0.x as usize, i0.y as usize, i0.z as usize);
        let (x1, y1, z1) = ((x0 + 1).min(r - 1), (y0 + 1).min(r - 1), (z0 + 1).min(r - 1));
        let v = |x: usize, y: usize, z: usize| self.values[(x * r + y) * r + z];
        let lerp = |a: f32, b: f32, u: f32| a + (b - a) * u;
        let c00 = lerp(v(x0, y0, z0), v(x0, y0, z1), f.z);
        let c01 = lerp(v(x0, y1, z0), v(x0, y1, z1), f.z);
        let c10 = lerp(v(x1, y0, z0), v(x1, y0, z1), f.z);
        let c11 = lerp(v(x1, y1, z0), v(x1, y1, z1), f.z);
        lerp(lerp(c00, c01, f.y), lerp(c10, c11, f.y), f.x)
    }

    /// The centre as a vector (world frame, m).
    pub fn center_vec(&self) -> Vec3 {
        Vec3::from_array(self.center)
    }
}

fn check_frame(center: [f32; 3], half_extent: f32, resolution: usize) -> Result<()> {
    if resolution == 0 {
        return Err(GraspNetError::Input("grid resolution must be > 0".into()));
    }
    if !(half_extent.is_finite() && half_extent > 0.0) {
        return Err(GraspNetError::Input(format!("grid half extent {half_extent} must be finite and > 0")));
    }
    if center.iter().any(|c| !c.is_finite()) {
        return Err(GraspNetError::Input(format!("grid centre {center:?} is not finite")));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_centres_follow_the_index_convention() {
        let c = [0.1, -0.2, 0.5];
        let pts = OccupancyGrid::cell_centers(c, 0.2, 4);
        assert_eq!(pts.len(), 64);
        // Cell (x=3, y=0, z=1): index (3*4+0)*4+1 = 49; step 0.1, coords -0.15 + i*0.1.
        let p = pts[49];
        assert!((p - Vec3::new(0.1 + 0.15, -0.2 - 0.15, 0.5 - 0.05)).length() < 1e-6, "{p}");
        let g = OccupancyGrid::sample(c, 0.2, 4, |p| p.iter().map(|q| (q.x > 0.1) as u8 as f32).collect())
            .unwrap();
        assert_eq!(g.values.iter().sum::<f32>(), 32.0);
        assert_eq!(g.values[49], 1.0);
    }

    #[test]
    fn trilinear_is_exact_on_a_linear_field() {
        // f(p) = 0.5 + 0.8 x - 0.6 y + 0.4 z (relative, m): trilinear interpolation reproduces a
        // linear field exactly between the cell centres.
        let f = |p: Vec3| 0.5 + 0.8 * p.x - 0.6 * p.y + 0.4 * p.z;
        let (c, h, r) = ([0.1, -0.2, 0.3], 0.25, 8);
        let cv = Vec3::from_array(c);
        let g = OccupancyGrid::sample(c, h, r, |pts| pts.iter().map(|&p| f(p - cv)).collect()).unwrap();
        let inner = h - h / r as f32; // the outermost cell centres
        for &p in
            &[Vec3::ZERO, Vec3::new(0.1, -0.05, 0.17), Vec3::new(-inner, inner, 0.0), Vec3::splat(0.013)]
        {
            assert!((g.trilinear(p) - f(p)).abs() < 1e-5, "{p:?}: {} vs {}", g.trilinear(p), f(p));
        }
        // Beyond the last centre the layer is held; outside the cube (and for NaN) it is empty.
        let edge = Vec3::new(h - 1e-4, 0.0, 0.0);
        assert!((g.trilinear(edge) - f(Vec3::new(inner, 0.0, 0.0))).abs() < 1e-5);
        assert_eq!(g.trilinear(Vec3::new(h + 1e-3, 0.0, 0.0)), 0.0);
        assert_eq!(g.trilinear(Vec3::new(f32::NAN, 0.0, 0.0)), 0.0);
    }

    #[test]
    fn bad_samples_are_errors() {
        assert!(OccupancyGrid::sample([0.0; 3], 0.2, 4, |p| vec![0.5; p.len() - 1]).is_err());
        assert!(OccupancyGrid::sample([0.0; 3], 0.2, 4, |p| vec![f32::NAN; p.len()]).is_err());
        assert!(OccupancyGrid::sample([0.0; 3], 0.2, 4, |p| vec![1.5; p.len()]).is_err());
        assert!(OccupancyGrid::sample([0.0; 3], -0.2, 4, |p| vec![0.5; p.len()]).is_err());
        assert!(OccupancyGrid::sample([f32::INFINITY, 0.0, 0.0], 0.2, 4, |p| vec![0.5; p.len()]).is_err());
        assert!(OccupancyGrid::sample([0.0; 3], 0.2, 0, |p| vec![0.5; p.len()]).is_err());
        let e = OccupancyGrid::try_sample([0.0; 3], 0.2, 4, |_| {
            Err(GraspNetError::Input("decoder failed".into()))
        });
        assert!(e.unwrap_err().to_string().contains("decoder failed"));
    }
}
