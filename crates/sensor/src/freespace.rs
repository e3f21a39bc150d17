//! The free space a depth image proves: every point between the camera and the surface a pixel
//! sees is empty. A shape completion may be wrong anywhere the camera did not look, but not
//! there; [`FreeSpace::is_free`] tells which query points a completion must leave empty.
//!
//! Two rules keep the test conservative, so that it never carves the object itself:
//! - a point is free only in front of the *nearest* reading of the 3x3 pixels around its
//!   projection, less a margin: at a silhouette a pixel may see the table behind the object while
//!   its neighbour sees the object, and Kinect depth is noisy and quantised;
//! - a pixel without a reading (0: shadow, out of range, a black surface) proves nothing.
//!
//! With a table height, points more than the margin below the table top are not the object either
//! (objects rest on the table; the table's underside is never seen).

use shapegrasp_geometry::math::{Mat4, Vec3};

use crate::camera::Camera;
use crate::depth::DepthImage;
use crate::error::{Result, SensorError};

/// Free space of one depth image; see the module docs.
#[derive(Debug, Clone)]
pub struct FreeSpace {
    camera_from_world: Mat4,
    fx: f32,
    fy: f32,
    cx: f32,
    cy: f32,
    width: u32,
    height: u32,
    /// Per pixel, the nearest reading of its 3x3 neighbourhood; 0 where the pixel itself has no
    /// reading.
    nearest: Vec<f32>,
    margin: f32,
    table_z: Option<f32>,
}

impl FreeSpace {
    /// The free space of `depth` taken by `camera`, `margin` metres short of the surface.
    /// Errors when the image does not fit the camera or the margin is negative or not finite.
    pub fn new(depth: &DepthImage, camera: &Camera, margin: f32, context: &str) -> Result<Self> {
        depth.check_fits(camera, context)?;
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(SensorError::invalid(
                context,
                format!("free-space margin {margin} is not a length >= 0"),
            ));
        }
        let (w, h) = (depth.width as usize, depth.height as usize);
        let mut nearest = vec![0.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                if depth.data[v * w + u] <= 0.0 {
                    continue;
                }
                let mut m = f32::INFINITY;
                for y in v.saturating_sub(1)..(v + 2).min(h) {
                    for x in u.saturating_sub(1)..(u + 2).min(w) {
                        let d = depth.data[y * w + x];
                        if d > 0.0 {
                            m = m.min(d);
                        }
                    }
                }
                nearest[v * w + u] = m;
            }
        }
        Ok(Self {
            camera_from_world: camera.camera_from_world(),
            fx: camera.fx,
            fy: camera.fy,
            cx: camera.cx,
            cy: camera.cy,
            width: depth.width,
            height: depth.height,
            nearest,
            margin,
            table_z: None,
        })
    }

    /// Also counts points more than the margin below the table top `table_z` (world z, up) as
    /// free; `None` leaves the table out.
    pub fn with_table(mut self, table_z: Option<f32>) -> Self {
        self.table_z = table_z.filter(|z| z.is_finite());
        self
    }

    /// Raises the margin to at least `m` metres (a non-finite `m` is ignored).
    pub fn widen_margin(&mut self, m: f32) {
        if m.is_finite() {
            self.margin = self.margin.max(m);
        }
    }

    /// Whether the world point `p` is proven empty by the image (or lies below the table).
    #[inline]
    pub fn is_free(&self, p: Vec3) -> bool {
        if self.table_z.is_some_and(|z| p.z < z - self.margin) {
            return true;
        }
        let c = self.camera_from_world.transform_point3(p);
        if c.z.is_nan() || c.z <= 0.0 {
            return false;
        }
        let (u, v) = (self.fx * c.x / c.z + self.cx, self.fy * c.y / c.z + self.cy);
        if !(u >= 0.0 && v >= 0.0 && u < self.width as f32 && v < self.height as f32) {
            return false;
        }
        let d = self.nearest[v as usize * self.width as usize + u as usize];
        d > 0.0 && c.z < d - self.margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::look_at;

    /// A 64x48 camera 1 m above the origin looking down, and an image of a plane 1 m away with
    /// a box 0.2 m nearer in pixels 20..30 x 20..30 and no reading in column 50.
    fn scene() -> (Camera, DepthImage) {
        let pose = look_at(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y).unwrap();
        let mut cam = Camera::kinect_v1(pose);
        (cam.width, cam.height, cam.cx, cam.cy, cam.fx, cam.fy) = (64, 48, 32.0, 24.0, 50.0, 50.0);
        let mut depth = DepthImage::empty(64, 48);
        for v in 0..48 {
            for u in 0..64 {
                let d = if (20..30).contains(&u) && (20..30).contains(&v) { 0.8 } else { 1.0 };
                depth.data[v * 64 + u] = if u == 50 { 0.0 } else { d };
            }
        }
        (cam, depth)
    }

    /// The world point seen at pixel centre (u, v) at camera depth z.
    fn at(cam: &Camera, u: f32, v: f32, z: f32) -> Vec3 {
        cam.world_from_camera.transform_point3(cam.backproject(u + 0.5, v + 0.5, z))
    }

    #[test]
    fn free_in_front_of_the_surface_only() {
        let (cam, depth) = scene();
        let fs = FreeSpace::new(&depth, &cam, 0.01, "test").unwrap();
        assert!(fs.is_free(at(&cam, 5.0, 5.0, 0.5)), "between the camera and the plane");
        assert!(fs.is_free(at(&cam, 5.0, 5.0, 0.985)), "1.5 cm in front of the plane");
        assert!(!fs.is_free(at(&cam, 5.0, 5.0, 0.995)), "within the margin");
        assert!(!fs.is_free(at(&cam, 5.0, 5.0, 1.2)), "behind the plane: occluded");
        assert!(fs.is_free(at(&cam, 25.0, 25.0, 0.7)), "in front of the box");
        assert!(!fs.is_free(at(&cam, 25.0, 25.0, 0.9)), "behind the box's top");
        // Next to the box, a pixel sees the plane but its neighbour the box: only the space in
        // front of the box's depth counts as free there.
        assert!(!fs.is_free(at(&cam, 30.0, 25.0, 0.85)), "the silhouette's neighbour");
        assert!(fs.is_free(at(&cam, 31.0, 25.0, 0.85)), "two pixels away the plane counts");
        assert!(!fs.is_free(at(&cam, 50.0, 10.0, 0.3)), "no reading: nothing proven");
        assert!(!fs.is_free(Vec3::new(0.0, 0.0, 1.5)), "behind the camera");
        assert!(!fs.is_free(at(&cam, -3.0, 10.0, 0.5)), "outside the image");
    }

    #[test]
    fn below_the_table_is_free_and_bad_margins_are_errors() {
        let (cam, depth) = scene();
        let fs = FreeSpace::new(&depth, &cam, 0.01, "test").unwrap().with_table(Some(0.0));
        assert!(fs.is_free(Vec3::new(0.0, 0.0, -0.02)));
        assert!(!fs.is_free(Vec3::new(0.0, 0.0, -0.005)), "within the margin of the table top");
        let fs = fs.with_table(None);
        assert!(!fs.is_free(Vec3::new(0.0, 0.0, -0.02)), "occluded by the plane, no table");
        for m in [-0.01, f32::NAN, f32::INFINITY] {
            assert!(FreeSpace::new(&depth, &cam, m, "test").is_err(), "{m}");
        }
        assert!(FreeSpace::new(&DepthImage::empty(10, 10), &cam, 0.01, "test").is_err(), "size mismatch");
    }
}
