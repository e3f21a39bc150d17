//! Random camera poses on the upper hemisphere around an object.

use rand::RngExt;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Mesh, rng};

use crate::camera::look_at;
use crate::error::{Result, SensorError};

/// How views are drawn: elevation above the horizontal plane through the target and distance
/// to it, both uniform in their ranges, azimuth uniform in 0..360 degrees, the distance raised
/// where the camera would come closer than `clearance` to the object's bounding sphere. The
/// defaults are those of a Kinect on a robot head: elevation 15..75 degrees, distance 0.5..1.2 m,
/// clearance 0.55 m (the Kinect reads nothing nearer than 0.5 m: a camera at 0.54 m from the
/// centre of YCB's 13 cm mini soccer ball saw none of it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewSampling {
    /// Elevation range, degrees above the horizontal (world z up).
    pub elevation_deg: (f32, f32),
    /// Camera-to-target distance range, metres.
    pub distance: (f32, f32),
    /// Least distance (m) from the camera to the object's bounding sphere (radius given to
    /// [`hemisphere_views`]); a drawn distance below `radius + clearance` is raised to it, and
    /// views drawn farther are unchanged. 0: no limit.
    pub clearance: f32,
}

impl Default for ViewSampling {
    fn default() -> Self {
        Self { elevation_deg: (15.0, 75.0), distance: (0.5, 1.2), clearance: 0.55 }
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
        if !(self.clearance >= 0.0 && self.clearance.is_finite()) {
            return Err(SensorError::invalid(
                "clearance",
                format!("{} must be finite and >= 0", self.clearance),
            ));
        }
        Ok(())
    }
}

/// `n` camera poses (`world_from_camera`, OpenCV frame) looking at `target` with world z up in
/// the image, each at least `radius + sampling.clearance` from `target` (`radius`: the object's
/// bounding sphere about `target`, m). View `i` depends only on `seed`, `i` and that bound.
pub fn hemisphere_views(
    target: Vec3,
    radius: f32,
    n: usize,
    seed: u64,
    sampling: &ViewSampling,
) -> Result<Vec<Mat4>> {
    sampling.validate()?;
    if !(radius >= 0.0 && radius.is_finite()) {
        return Err(SensorError::invalid("object radius", format!("{radius} must be finite and >= 0")));
    }
    let nearest = if sampling.clearance > 0.0 { radius + sampling.clearance } else { 0.0 };
    (0..n)
        .map(|i| {
            let mut r = rng::stream(seed, i as u64);
            let (e0, e1) = sampling.elevation_deg;
            let (d0, d1) = sampling.distance;
            let elev = (e0 + (e1 - e0) * r.random::<f32>()).to_radians();
            let dist = (d0 + (d1 - d0) * r.random::<f32>()).max(nearest);
            let azim = std::f32::consts::TAU * r.random::<f32>();
            let dir = Vec3::new(elev.cos() * azim.cos(), elev.cos() * azim.sin(), elev.sin());
            look_at(target + dist * dir, target, Vec3::Z)
        })
        .collect()
}

/// Radius of the sphere about the centre of `mesh`'s bounding box that holds the mesh (half
/// the box diagonal; 0 for an empty mesh): the `radius` of [`hemisphere_views`].
pub fn bounding_radius(mesh: &Mesh) -> f32 {
    mesh.aabb().map_or(0.0, |b| b.half_diagonal())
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
        let views = hemisphere_views(target, 0.0, 200, 7, &s).unwrap();
        assert_eq!(views, hemisphere_views(target, 0.0, 200, 7, &s).unwrap());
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
        assert!(
            hemisphere_views(target, 0.0, 1, 0, &ViewSampling { elevation_deg: (10.0, 95.0), ..s }).is_err()
        );
        assert!(hemisphere_views(target, f32::NAN, 1, 0, &s).is_err());
        assert!(hemisphere_views(target, 0.1, 1, 0, &ViewSampling { clearance: -1.0, ..s }).is_err());
    }

    #[test]
    fn cameras_keep_clear_of_the_object() {
        // A ball of radius 0.11 m (bounding sphere of the mini soccer ball's box): no camera
        // within 0.55 m of its surface, and the views drawn farther are the unlimited ones.
        let target = Vec3::new(0.0, 0.0, 0.063);
        let s = ViewSampling::default();
        let free = ViewSampling { clearance: 0.0, ..s };
        let (near, far) = (
            hemisphere_views(target, 0.11, 300, 3, &s).unwrap(),
            hemisphere_views(target, 0.11, 300, 3, &free).unwrap(),
        );
        let mut raised = 0;
        for (a, b) in near.iter().zip(&far) {
            let (da, db) = ((a.w_axis.truncate() - target).length(), (b.w_axis.truncate() - target).length());
            assert!(da >= 0.66 - 1e-4, "{da}");
            if db >= 0.66 {
                assert_eq!(a, b);
            } else {
                raised += 1;
                assert!((da - 0.66).abs() < 1e-4);
                // Same direction, only moved out.
                let (ua, ub) = ((a.w_axis.truncate() - target) / da, (b.w_axis.truncate() - target) / db);
                assert!((ua - ub).length() < 1e-5);
            }
        }
        // (0.66 - 0.5) / 0.7 of the draws: about 69 of 300.
        assert!((40..100).contains(&raised), "{raised}");
    }

    #[test]
    fn bounding_radius_is_half_the_box_diagonal() {
        let m = shapegrasp_geometry::primitives::cuboid(Vec3::new(0.1, 0.2, 0.2));
        assert!((bounding_radius(&m) - 0.15).abs() < 1e-6);
    }
}
