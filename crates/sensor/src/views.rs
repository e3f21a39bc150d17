//! Random camera poses on the upper hemisphere around an object.

use rand::RngExt;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Mesh, rng};

use crate::camera::look_at;
use crate::error::{Result, SensorError};

/// How views are drawn: elevation above the horizontal plane through the target and distance
/// to it, both uniform in their ranges, azimuth uniform in 0..360 degrees. The defaults are
/// those of a Kinect on a robot head: elevation 15..75 degrees, distance 0.5..1.2 m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSampling {
    /// Elevation range, degrees above the horizontal (world z up).
    pub elevation_deg: (f32, f32),
    /// Camera-to-target distance range, metres.
    pub distance: (f32, f32),
}

impl Default for ViewSampling {
    fn default() -> Self {
        Self { elevation_deg: (15.0, 75.0), distance: (0.5, 1.2) }
    }
}

impl ViewSampling {
    /// Checks the ranges: elevations within 0..90 (exclusive of 90, where "up" is undefined),
    /// distances positive, each `min <= max`.
    pub fn validate(&self) -> Result<()> {
        let (e0, e1) = self.elevation_deg;
        let (d0, d1) = self.distance;
        if !(0.0..90.0).contains(&e0) || !(0.0..90.0).contains(&e1) || e0 > e1 {
            return Err(SensorError::invalid(
                "elevation",
                format!("range {e0}..{e1} must lie in 0..90 degrees"),
            ));
        }
        if !(d0 > 0.0 && d0 <= d1 && d1.is_finite()) {
            return Err(SensorError::invalid(
                "distance",
                format!("range {d0}..{d1} must be positive and ordered"),
            ));
        }
        Ok(())
    }
}

/// `n` camera poses (`world_from_camera`, OpenCV frame) looking at `target` with world z up in
/// the image. View `i` depends only on `seed` and `i`.
pub fn hemisphere_views(target: Vec3, n: usize, seed: u64, sampling: &ViewSampling) -> Result<Vec<Mat4>> {
    sampling.validate()?;
    (0..n)
        .map(|i| {
            let mut r = rng::stream(seed, i as u64);
            let (e0, e1) = sampling.elevation_deg;
            let (d0, d1) = sampling.distance;
            let elev = (e0 + (e1 - e0) * r.random::<f32>()).to_radians();
            let dist = d0 + (d1 - d0) * r.random::<f32>();
            let azim = std::f32::consts::TAU * r.random::<f32>();
            let dir = Vec3::new(elev.cos() * azim.cos(), elev.cos() * azim.sin(), elev.sin());
            look_at(target + dist * dir, target, Vec3::Z)
        })
        .collect()
}

/// The pose that puts `mesh` on the table z = `table_z`: translated so that its bounding box is
/// centred on the world z axis and its lowest point touches the table (no rotation).
pub fn resting_pose(mesh: &Mesh, table_z: f32) -> Result<Mat4> {
    let b = mesh.aabb().ok_or_else(|| SensorError::invalid("mesh", "no vertices"))?;
    let c = b.center();
    Ok(Mat4::from_translation(Vec3::new(-c.x, -c.y, table_z - b.min.z)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::math::Mat3;

    #[test]
    fn views_look_at_target_within_ranges() {
        let target = Vec3::new(0.1, -0.2, 0.05);
        let s = ViewSampling::default();
        let views = hemisphere_views(target, 200, 7, &s).unwrap();
        assert_eq!(views, hemisphere_views(target, 200, 7, &s).unwrap());
        let (mut low, mut high) = (90f32, 0f32);
        for m in &views {
            let eye = m.w_axis.truncate();
            let d = eye - target;
            assert!((0.5 - 1e-4..=1.2 + 1e-4).contains(&d.length()));
            let elev = (d.z / d.length()).asin().to_degrees();
            assert!((15.0 - 1e-3..=75.0 + 1e-3).contains(&elev));
            low = low.min(elev);
            high = high.max(elev);
            let r = Mat3::from_mat4(*m);
            // Optical axis through the target; image "down" has a negative world z component.
            assert!((r.z_axis + d.normalize()).length() < 1e-5);
            assert!(r.y_axis.z < 0.0 && r.x_axis.z.abs() < 1e-5);
        }
        assert!(low < 20.0 && high > 70.0, "{low} {high}");
        assert!(hemisphere_views(target, 1, 0, &ViewSampling { elevation_deg: (10.0, 95.0), ..s }).is_err());
    }
}
