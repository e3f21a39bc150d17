//! Ray-cast rendering of z-depth and camera-frame normals.
//!
//! A [`Scene`] holds meshes placed in the world (each with its own BVH, built once in world
//! coordinates) and optionally a table: the infinite plane world z = `table_z`, which fills the
//! view like a large table. [`render`] casts one ray per pixel centre, in parallel over rows.
//!
//! Speed: each ray is first tested analytically against each object's world bounding box (slab
//! test); rays that miss every box hit only the table plane, which is a division. Only the few
//! rays that reach an object's box descend its BVH, and they stop at the table distance.

use rayon::prelude::*;
use shapegrasp_geometry::math::{Mat3, Mat4, Vec3};
use shapegrasp_geometry::{Aabb, Bvh, Mesh};

use crate::camera::Camera;
use crate::depth::DepthImage;
use crate::error::{Result, SensorError};

/// What a pixel's ray hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// The table plane.
    Table,
    /// Object number `i` (in the order added to the scene).
    Object(usize),
}

/// Label value of "nothing hit" in [`Rendering::labels`].
pub const LABEL_NONE: u16 = 0;
/// Label value of the table in [`Rendering::labels`]; object `i` has label `i + 2`.
pub const LABEL_TABLE: u16 = 1;

impl Surface {
    /// The label value used in [`Rendering::labels`].
    pub fn label(self) -> u16 {
        match self {
            Surface::Table => LABEL_TABLE,
            Surface::Object(i) => (i + 2).min(u16::MAX as usize) as u16,
        }
    }
}

/// A ray hit in the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHit {
    /// Ray parameter of the hit (in units of the direction's length).
    pub t: f32,
    /// Unit surface normal in the world frame, facing the ray origin.
    pub normal: Vec3,
    /// What was hit.
    pub surface: Surface,
}

struct Object {
    bvh: Bvh,
    aabb: Aabb,
}

/// Meshes placed in the world plus an optional table plane (world z up, metres).
pub struct Scene {
    objects: Vec<Object>,
    /// Height of the table plane (world z), if there is a table.
    pub table_z: Option<f32>,
}

impl Default for Scene {
    fn default() -> Self {
        Self::new()
    }
}

impl Scene {
    /// An empty scene without table.
    pub fn new() -> Self {
        Self { objects: Vec::new(), table_z: None }
    }

    /// Adds the table plane world z = `table_z`.
    pub fn with_table(mut self, table_z: f32) -> Self {
        self.table_z = Some(table_z);
        self
    }

    /// Adds a mesh at pose `world_from_object`; returns its object index. Fails for a mesh
    /// without faces or with non-finite vertices after the transform.
    pub fn add_mesh(&mut self, mesh: &Mesh, world_from_object: &Mat4) -> Result<usize> {
        let world = mesh.transformed(world_from_object);
        if world.vertices.iter().any(|v| !v.is_finite()) {
            return Err(SensorError::invalid("scene", "mesh has non-finite vertices after the pose"));
        }
        let aabb = world.aabb().ok_or_else(|| SensorError::invalid("scene", "mesh has no vertices"))?;
        let bvh = Bvh::new(&world)?;
        self.objects.push(Object { bvh, aabb });
        Ok(self.objects.len() - 1)
    }

    /// Number of objects.
    pub fn object_count(&self) -> usize {
        self.objects.len()
    }

    /// World bounding box of object `i`.
    pub fn object_aabb(&self, i: usize) -> Aabb {
        self.objects[i].aabb
    }

    /// First hit of the ray `origin + t * dir` with `0 < t <= max_t`.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, max_t: f32) -> Option<SceneHit> {
        let mut best: Option<SceneHit> = None;
        let mut limit = max_t;
        if let Some(z) = self.table_z
            && dir.z != 0.0
        {
            let t = (z - origin.z) / dir.z;
            if t > 0.0 && t <= limit {
                limit = t;
                let n = if dir.z < 0.0 { Vec3::Z } else { Vec3::NEG_Z };
                best = Some(SceneHit { t, normal: n, surface: Surface::Table });
            }
        }
        let inv = dir.recip();
        for (i, obj) in self.objects.iter().enumerate() {
            if !slab_hit(&obj.aabb, origin, inv, limit) {
                continue;
            }
            if let Some(hit) = obj.bvh.cast_ray(origin, dir, limit) {
                if hit.t <= 0.0 {
                    continue;
                }
                limit = hit.t;
                let n = if hit.normal.dot(dir) > 0.0 { -hit.normal } else { hit.normal };
                best =
                    Some(SceneHit { t: hit.t, normal: n.normalize_or_zero(), surface: Surface::Object(i) });
            }
        }
        best
    }

    /// Whether the segment from `from` to `to` is blocked by a surface more than `tolerance`
    /// metres before `to` (for shadow tests: does a light at `from` reach the point `to`?).
    pub fn occluded(&self, from: Vec3, to: Vec3, tolerance: f32) -> bool {
        let d = to - from;
        let len = d.length();
        if len <= tolerance {
            return false;
        }
        self.intersect(from, d, 1.0 - tolerance / len).is_some()
    }
}

/// Whether the ray `o + t d` (`inv` = 1/d componentwise) meets the box for some `0 <= t <= max_t`.
#[inline]
fn slab_hit(b: &Aabb, o: Vec3, inv: Vec3, max_t: f32) -> bool {
    let t1 = (b.min - o) * inv;
    let t2 = (b.max - o) * inv;
    // NaN (0 * inf, ray in a slab plane) is treated by min/max ignoring it; pad the box a bit.
    let tmin = t1.min(t2).max_element().max(0.0);
    let tmax = t1.max(t2).min_element().min(max_t);
    tmin <= tmax * (1.0 + 1e-5) + 1e-6
}

/// Rendering options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Surfaces farther than this z-depth (metres) give no reading (the table plane reaches the
    /// horizon otherwise). Default 10 m.
    pub max_depth: f32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { max_depth: 10.0 }
    }
}

/// Clean z-depth, normals and hit labels of one view.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendering {
    /// z-depth along the camera's optical axis, metres (0 = nothing hit).
    pub depth: DepthImage,
    /// Unit surface normals in the camera frame, facing the camera (zero where nothing was hit).
    pub normals: Vec<Vec3>,
    /// What each pixel sees: [`LABEL_NONE`], [`LABEL_TABLE`] or `2 + object index`.
    pub labels: Vec<u16>,
}

/// Renders z-depth and camera-frame normals of `scene` seen by `camera` (one ray per pixel
/// centre, rows in parallel).
pub fn render(scene: &Scene, camera: &Camera, options: &RenderOptions) -> Rendering {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut depth = vec![0f32; w * h];
    let mut normals = vec![Vec3::ZERO; w * h];
    let mut labels = vec![LABEL_NONE; w * h];
    let rot = Mat3::from_mat4(camera.world_from_camera);
    let rot_t = rot.transpose();
    let origin = camera.position();
    depth
        .par_chunks_mut(w)
        .zip(normals.par_chunks_mut(w))
        .zip(labels.par_chunks_mut(w))
        .enumerate()
        .for_each(|(v, ((drow, nrow), lrow))| {
            for u in 0..w {
                let dir = rot * camera.pixel_ray(u as f32, v as f32);
                if let Some(hit) = scene.intersect(origin, dir, options.max_depth) {
                    drow[u] = hit.t;
                    nrow[u] = rot_t * hit.normal;
                    lrow[u] = hit.surface.label();
                }
            }
        });
    Rendering {
        depth: DepthImage { width: camera.width, height: camera.height, data: depth },
        normals,
        labels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::look_at;
    use shapegrasp_geometry::primitives;

    #[test]
    fn tilted_table_plane_depth_is_analytic() {
        // Camera 0.8 m above the table z = 0.05, pitched down 50 degrees from horizontal.
        let eye = Vec3::new(-0.3, 0.2, 0.85);
        let target = eye + Vec3::new(50f32.to_radians().cos(), 0.0, -50f32.to_radians().sin());
        let cam = Camera::kinect_v1(look_at(eye, target, Vec3::Z).unwrap());
        let scene = Scene::new().with_table(0.05);
        let r = render(&scene, &cam, &RenderOptions::default());
        let rot = Mat3::from_mat4(cam.world_from_camera);
        let mut checked = 0;
        for v in (0..cam.height).step_by(7) {
            for u in (0..cam.width).step_by(5) {
                let d = (rot * cam.pixel_ray(u as f32, v as f32)).as_dvec3();
                let expect = if d.z < 0.0 { (0.05 - 0.85) / d.z } else { 0.0 };
                let expect = if expect > 10.0 { 0.0 } else { expect };
                let got = r.depth.get(u, v) as f64;
                assert!((got - expect).abs() < 1e-4, "pixel {u},{v}: {got} vs {expect}");
                if got > 0.0 {
                    let n = r.normals[(v * cam.width + u) as usize];
                    assert!((rot * n - Vec3::Z).length() < 1e-5);
                    checked += 1;
                }
            }
        }
        assert!(checked > 5000);
    }

    #[test]
    fn sphere_depth_is_analytic() {
        // A finely tessellated sphere of radius 0.1 at 0.7 m; the facets lie inside the true
        // sphere by at most r (1 - cos(edge/2r)) ~ 3e-5 m at 5 subdivisions.
        let r = 0.1f32;
        let mesh = primitives::icosphere(r, 5);
        let c = Vec3::new(0.05, -0.02, 0.7);
        let mut scene = Scene::new();
        scene.add_mesh(&mesh, &Mat4::from_translation(c)).unwrap();
        let cam = Camera::kinect_v1(Mat4::IDENTITY);
        let out = render(&scene, &cam, &RenderOptions::default());
        let (mut inside, mut worst) = (0, 0f64);
        for v in 0..cam.height {
            for u in 0..cam.width {
                let d = cam.pixel_ray(u as f32, v as f32).as_dvec3();
                let cd = c.as_dvec3();
                // |t d - c|^2 = r^2, nearest root.
                let (a, b, cc) =
                    (d.length_squared(), -2.0 * d.dot(cd), cd.length_squared() - (r as f64).powi(2));
                let disc = b * b - 4.0 * a * cc;
                let got = out.depth.get(u, v) as f64;
                if disc > 1e-4 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    // Skip the grazing rim (incidence > 72 deg) where the facet error is magnified.
                    let n = (d * t - cd).normalize();
                    if n.dot(-d.normalize()) > 0.3 {
                        worst = worst.max((got - t).abs());
                        inside += 1;
                        let nc = out.normals[(v * cam.width + u) as usize].as_dvec3();
                        assert!(nc.dot(n) > 0.999, "normal at {u},{v}");
                    }
                } else if disc < -1e-3 {
                    assert_eq!(got, 0.0);
                }
            }
        }
        assert!(inside > 15_000, "{inside}");
        assert!(worst < 1e-4, "worst sphere depth error {worst}");
    }

    #[test]
    fn object_occludes_table_and_labels() {
        let mut scene = Scene::new().with_table(0.0);
        scene
            .add_mesh(
                &primitives::cuboid(Vec3::splat(0.1)),
                &Mat4::from_translation(Vec3::new(0.0, 0.0, 0.05)),
            )
            .unwrap();
        let cam = Camera::kinect_v1(look_at(Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO, Vec3::Y).unwrap());
        let r = render(&scene, &cam, &RenderOptions::default());
        let centre = (240 * 640 + 320) as usize;
        assert_eq!(r.labels[centre], 2);
        assert!((r.depth.data[centre] - 0.9).abs() < 1e-5);
        assert_eq!(r.labels[0], LABEL_TABLE);
        // z-depth (not range) of a plane parallel to the image is constant.
        assert!((r.depth.data[0] - 1.0).abs() < 1e-5);
        assert!(scene.occluded(Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, -0.5), 1e-3));
        assert!(!scene.occluded(Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 0.1), 1e-3));
    }
}
