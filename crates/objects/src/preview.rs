//! A tiny ray-cast renderer for pictures of object samples (documentation, eyeballing).
//!
//! Private to the object library on purpose: one orthographic view per object through
//! `geometry::Bvh`, Lambert shading with two lights, tiles composed into a grid. The project's
//! camera model and depth renderer live in the sensor crate.

use std::path::Path;

use image::{Rgb, RgbImage};
use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Bvh, Mesh};

use crate::error::{ObjectsError, Result};

/// Largest tile edge in pixels (a 4096^2 tile is 48 MiB of RGB; larger is no preview).
pub const MAX_TILE: u32 = 4096;

/// Largest number of columns of a preview grid.
pub const MAX_COLS: usize = 64;

/// Checks a preview layout before any work: a tile edge in `1..=`[`MAX_TILE`] and `1..=`
/// [`MAX_COLS`] columns. Callers check first so that a bad flag fails before objects are made
/// (issue 19: `--preview-tile 0` panicked after the meshes were written).
pub fn check_layout(cols: usize, tile: u32) -> Result<()> {
    if !(1..=MAX_TILE).contains(&tile) {
        return Err(ObjectsError::Invalid(format!("preview tile of {tile} px: must be 1 to {MAX_TILE} px")));
    }
    if !(1..=MAX_COLS).contains(&cols) {
        return Err(ObjectsError::Invalid(format!("preview of {cols} columns: must be 1 to {MAX_COLS}")));
    }
    Ok(())
}

/// Renders `mesh` into a `size` x `size` tile: orthographic, seen from azimuth 40 degrees and
/// elevation 30 degrees (z up), fitted to the bounding sphere, shaded in `color` on a light grey
/// background.
pub fn render_tile(mesh: &Mesh, color: [u8; 3], size: u32) -> Result<RgbImage> {
    check_layout(1, size)?;
    let bvh = Bvh::new(mesh)?;
    let b = mesh.aabb().ok_or_else(|| ObjectsError::Invalid("cannot render an empty mesh".into()))?;
    let centre = b.center();
    let radius = 0.5 * b.extent().length() * 1.05;
    let (az, el) = (40f32.to_radians(), 30f32.to_radians());
    let back = Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()); // towards the camera
    let right = Vec3::Z.cross(back).normalize();
    let up = back.cross(right);
    let light_a = (back + 0.6 * right + 0.8 * up).normalize();
    let light_b = (back - 0.8 * right).normalize();
    let base = Vec3::new(color[0] as f32, color[1] as f32, color[2] as f32) / 255.0;
    let n = size as usize;
    let mut pixels = vec![[235u8, 235, 235]; n * n];
    pixels.par_chunks_mut(n).enumerate().for_each(|(row, line)| {
        for (col, px) in line.iter_mut().enumerate() {
            let u = (2.0 * (col as f32 + 0.5) / n as f32 - 1.0) * radius;
            let v = (1.0 - 2.0 * (row as f32 + 0.5) / n as f32) * radius;
            let origin = centre + u * right + v * up + 3.0 * radius * back;
            if let Some(hit) = bvh.cast_ray(origin, -back, 6.0 * radius) {
                let mut nrm = hit.normal.normalize_or_zero();
                if nrm.dot(back) < 0.0 {
                    nrm = -nrm;
                }
                let shade = 0.25 + 0.55 * nrm.dot(light_a).max(0.0) + 0.25 * nrm.dot(light_b).max(0.0);
                let c = (base * shade).clamp(Vec3::ZERO, Vec3::ONE) * 255.0;
                *px = [c.x as u8, c.y as u8, c.z as u8];
            }
        }
    });
    let mut img = RgbImage::new(size, size);
    for (i, p) in pixels.into_iter().enumerate() {
        img.put_pixel((i % n) as u32, (i / n) as u32, Rgb(p));
    }
    Ok(img)
}

/// Renders meshes into a grid of `cols` columns of `tile`-pixel tiles (row-major), with a
/// 2-pixel white gutter.
pub fn render_grid(items: &[(&Mesh, [u8; 3])], cols: usize, tile: u32) -> Result<RgbImage> {
    if items.is_empty() || cols == 0 {
        return Err(ObjectsError::Invalid("nothing to render".into()));
    }
    check_layout(cols, tile)?;
    let rows = items.len().div_ceil(cols);
    let g = 2u32;
    let w = cols as u32 * (tile + g) + g;
    let h = rows as u32 * (tile + g) + g;
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for (k, (mesh, color)) in items.iter().enumerate() {
        let t = render_tile(mesh, *color, tile)?;
        let (x0, y0) = (g + (k % cols) as u32 * (tile + g), g + (k / cols) as u32 * (tile + g));
        for (x, y, p) in t.enumerate_pixels() {
            img.put_pixel(x0 + x, y0 + y, *p);
        }
    }
    Ok(img)
}

/// Writes `img` as PNG to `path`, atomically.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| ObjectsError::Invalid(format!("{}: cannot encode PNG: {e}", path.display())))?;
    shapegrasp_geometry::io::atomic_write(path, |w| w.write_all(&bytes))?;
    Ok(())
}

/// A distinct colour per index (golden-angle hues).
pub fn palette(i: usize) -> [u8; 3] {
    let h = (i as f32 * 137.508).rem_euclid(360.0) / 60.0;
    let x = 1.0 - (h.rem_euclid(2.0) - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    let mix = |c: f32| (255.0 * (0.35 + 0.55 * c)) as u8;
    [mix(r), mix(g), mix(b)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::primitives;

    #[test]
    fn renders_a_sphere_as_a_disc() {
        let img = render_tile(&primitives::icosphere(0.05, 3), [200, 100, 50], 64).unwrap();
        let bg = Rgb([235u8, 235, 235]);
        // Fitted to the bounding box's sphere (radius sqrt(3) * r * 1.05): the disc covers
        // pi / (4 * 3 * 1.05^2) of the tile.
        let covered = img.pixels().filter(|p| **p != bg).count() as f64 / (64.0 * 64.0);
        let expected = std::f64::consts::PI / (4.0 * 3.0 * 1.05f64.powi(2));
        assert!((covered - expected).abs() < 0.02, "{covered} vs {expected}");
        assert_ne!(*img.get_pixel(32, 32), bg);
        assert_eq!(*img.get_pixel(0, 0), bg);
        let grid = render_grid(&[(&primitives::cuboid(Vec3::ONE), palette(0)); 3], 2, 16).unwrap();
        assert_eq!((grid.width(), grid.height()), (2 * 18 + 2, 2 * 18 + 2));
    }

    /// Issue 19, item 2: a zero tile panicked in `par_chunks_mut(0)`; now an error, as is a
    /// tile too large to allocate.
    #[test]
    fn bad_tile_sizes_are_errors() {
        let cube = primitives::cuboid(Vec3::ONE);
        for tile in [0, MAX_TILE + 1, u32::MAX] {
            let e = render_tile(&cube, palette(0), tile).unwrap_err().to_string();
            assert_eq!(e, format!("preview tile of {tile} px: must be 1 to 4096 px"));
            assert!(render_grid(&[(&cube, palette(0))], 2, tile).is_err());
        }
        let e = check_layout(0, 16).unwrap_err().to_string();
        assert_eq!(e, "preview of 0 columns: must be 1 to 64");
        assert!(check_layout(MAX_COLS, MAX_TILE).is_ok());
    }
}
