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
    // One BVH per part, so that a hit knows its part (and colour); rays take the nearest hit.
    let mut bvhs = Vec::with_capacity(parts.len());
    for (m, c) in parts {
        if !m.faces.is_empty() {
            bvhs.push((Bvh::new(m)?, *c));
        }
    }
    if bvhs.is_empty() {
        return Err(HandError::invalid("render", "nothing to draw"));
    }
    let fwd = (camera.target - camera.eye).normalize();
    let right = fwd.cross(camera.up).normalize();
    let up = right.cross(fwd);
    let half_h = (0.5 * camera.fov_y).tan();
    let half_w = half_h * width as f32 / height as f32;
    let key = (-fwd + 0.8 * up - 0.5 * right).normalize();
    let mut img = vec![255u8; (width * height * 3) as usize];
    img.par_chunks_mut((width * 3) as usize).enumerate().for_each(|(y, row)| {
        for x in 0..width as usize {
            let u = (2.0 * (x as f32 + 0.5) / width as f32 - 1.0) * half_w;
            let v = (1.0 - 2.0 * (y as f32 + 0.5) / height as f32) * half_h;
            let dir = (fwd + u * right + v * up).normalize();
            let mut best: Option<(f32, Vec3, [u8; 3])> = None;
            for (bvh, c) in &bvhs {
                let max_t = best.map_or(1e3, |b| b.0);
                if let Some(hit) = bvh.cast_ray(camera.eye, dir, max_t)
                    && best.is_none_or(|b| hit.t < b.0)
                {
                    best = Some((hit.t, hit.normal, *c));
                }
            }
            if let Some((_, n, c)) = best {
                let n = if n.dot(dir) > 0.0 { -n } else { n };
                let shade = 0.2 + 0.45 * n.dot(-dir).max(0.0) + 0.4 * n.dot(key).max(0.0);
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
