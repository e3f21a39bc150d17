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
