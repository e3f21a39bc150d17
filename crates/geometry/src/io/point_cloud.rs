//! Point cloud files.

use std::io::Write;
use std::path::Path;

use crate::error::{GeometryError, Result};
use crate::io::atomic_write;
use crate::math::Vec3;

/// Saves points (metres) as a binary little-endian PLY with `float x, y, z` vertex properties
/// and no faces, atomically.
pub fn save_point_cloud_ply(path: &Path, points: &[Vec3]) -> Result<()> {
    atomic_write(path, |w: &mut dyn Write| {
        write!(
            w,
            "ply\nformat binary_little_endian 1.0\ncomment shapegrasp point cloud\nelement vertex {}\n\
             property float x\nproperty float y\nproperty float z\nend_header\n",
            points.len()
        )?;
        for p in points {
            for c in p.to_array() {
                w.write_all(&c.to_le_bytes())?;
            }
        }
        Ok(())
    })
}

/// Loads a point cloud (metres): a `.ply` file's vertices (faces, if any, are ignored; the
/// layout [`save_point_cloud_ply`] writes and any PLY with scalar x, y, z) or an `.npy` array of
/// shape (N, 3). Errors name the file: unreadable or malformed, unsupported extension, no
/// points, a non-finite coordinate.
pub fn load_point_cloud(path: &Path) -> Result<Vec<Vec3>> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let points = match ext.as_deref() {
        Some("ply") => crate::io::ply::parse_with(&crate::io::read_bytes(path)?, path, false)?.vertices,
        Some("npy") => crate::io::npy::read_points(path)?,
        _ => {
            return Err(GeometryError::UnsupportedFormat { path: path.into(), expected: ".ply, .npy" });
        }
    };
    if points.is_empty() {
        return Err(GeometryError::parse(path, "the point cloud has no points"));
    }
    if let Some(index) = points.iter().position(|p| !p.is_finite()) {
        return Err(GeometryError::NonFiniteVertex { path: path.into(), index });
    }
    Ok(points)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn load_round_trips_and_rejects_bad_clouds() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ply");
        let points = [Vec3::new(1.0, -2.0, 0.5), Vec3::new(0.25, 0.0, 3.0)];
        save_point_cloud_ply(&path, &points).unwrap();
        assert_eq!(load_point_cloud(&path).unwrap(), points);
        // A mesh file is a cloud too (its vertices).
        let mesh = dir.path().join("m.ply");
        crate::io::save_mesh(&mesh, &crate::primitives::cuboid(Vec3::ONE)).unwrap();
        assert_eq!(load_point_cloud(&mesh).unwrap().len(), 8);
        let empty = dir.path().join("e.ply");
        save_point_cloud_ply(&empty, &[]).unwrap();
        assert!(load_point_cloud(&empty).unwrap_err().to_string().contains("no points"));
        let nan = dir.path().join("n.ply");
        save_point_cloud_ply(&nan, &[Vec3::ZERO, Vec3::new(0.0, f32::NAN, 0.0)]).unwrap();
        assert!(load_point_cloud(&nan).unwrap_err().to_string().contains("vertex 1"));
        let txt = dir.path().join("c.txt");
        std::fs::write(&txt, "1 2 3").unwrap();
        assert!(load_point_cloud(&txt).unwrap_err().to_string().contains("unsupported"));
    }

    #[test]
    fn ply_layout() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.ply");
        save_point_cloud_ply(&path, &[Vec3::new(1.0, -2.0, 0.5), Vec3::ZERO]).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let header_end = bytes.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let header = std::str::from_utf8(&bytes[..header_end]).unwrap();
        assert!(header.contains("element vertex 2\n"));
        let body = &bytes[header_end..];
        assert_eq!(body.len(), 24);
        assert_eq!(f32::from_le_bytes(body[4..8].try_into().unwrap()), -2.0);
    }
}
