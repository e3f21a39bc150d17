//! Small software ray caster for pictures of hands and objects (PNG).
//!
//! A picture is a few hundred thousand rays against a BVH of the scene's triangles with
//! Lambert shading: enough for documentation images without a GPU or a rendering crate.

use std::path::Path;

use rayon::prelude::*;
use shapegrasp_geometry::Bvh;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::mesh::Mesh;

use crate::error::{HandError, Result};

/// A pinhole camera looking from `eye` at `target` with `up` (world), vertical field of view
/// `fov_y` in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Camera position (world, metres).
    pub eye: Vec3,
    /// Point looked at (world, metres).
    pub target: Vec3,
    /// Up direction (world).
    pub up: Vec3,
    /// Vertical field of view (radians).
    pub fov_y: f32,
}

impl Camera {
    /// A camera that frames the box `[min, max]` from direction `from` (world; need not be unit).
    pub fn framing(min: Vec3, max: Vec3, from: Vec3, up: Vec3) -> Self {
        let c = 0.5 * (min + max);
        let r = 0.5 * (max - min).length();
        let fov_y = 0.6f32;
        let dist = r / (0.5 * fov_y).sin() * 1.05;
        Self { eye: c + from.normalize() * dist, target: c, up, fov_y }
    }
}

/// Renders meshes with per-mesh RGB colours into a `width x height` RGB image (row-major, 3
/// bytes per pixel), white background, headlight plus a fixed key light.
pub fn render(parts: &[(&Mesh, [u8; 3])], camera: &Camera, width: u32, height: u32) -> Result<Vec<u8>> {
    if width == 0 || height == 0 {
        return Err(HandError::invalid("render", "image size must be positive"));
    }
    let mut all = Mesh::default();
    let mut color_of_face: Vec<[u8; 3]> = Vec::new();
    for (m, c) in parts {
        color_of_face.extend(std::iter::repeat_n(*c, m.faces.len()));
        all.append(m);
    }
    if all.faces.is_empty() {
        return Err(HandError::invalid("render", "nothing to draw"));
    }
    let bvh = Bvh::new(&all)?;
    let fwd = (camera.target - camera.eye).normalize();
    let right = fwd.cross(camera.up).normalize();
    let up = right.cross(fwd);
    let half_h = (0.5 * camera.fov_y).tan();
    let half_w = half_h * width as f32 / height as f32;
    let key = Vec3::new(0.4, -0.3, 0.85).normalize();
    let mut img = vec![255u8; (width * height * 3) as usize];
    img.par_chunks_mut((width * 3) as usize).enumerate().for_each(|(y, row)| {
        for x in 0..width as usize {
            let u = (2.0 * (x as f32 + 0.5) / width as f32 - 1.0) * half_w;
            let v = (1.0 - 2.0 * (y as f32 + 0.5) / height as f32) * half_h;
            let dir = (fwd + u * right + v * up).normalize();
            if let Some(hit) = bvh.cast_ray(camera.eye, dir, 1e3) {
                let f = hit.face as usize;
                let mut n = all.face_normal(f.min(all.faces.len() - 1));
                if n.dot(dir) > 0.0 {
                    n = -n;
                }
                let shade = 0.25 + 0.45 * n.dot(-dir).max(0.0) + 0.3 * n.dot(key).max(0.0);
                let c = color_of_face.get(f).copied().unwrap_or([128, 128, 128]);
                for k in 0..3 {
                    row[3 * x + k] = (c[k] as f32 * shade).clamp(0.0, 255.0) as u8;
                }
            }
        }
    });
    Ok(img)
}

/// Writes an RGB image as PNG (atomically).
pub fn write_png(path: &Path, rgb: &[u8], width: u32, height: u32) -> Result<()> {
    let img = image::RgbImage::from_raw(width, height, rgb.to_vec())
        .ok_or_else(|| HandError::invalid(path.display().to_string(), "image buffer has the wrong size"))?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| HandError::invalid(path.display().to_string(), format!("cannot encode PNG: {e}")))?;
    shapegrasp_geometry::io::atomic_write(path, |w| w.write_all(bytes.get_ref()))?;
    Ok(())
}
