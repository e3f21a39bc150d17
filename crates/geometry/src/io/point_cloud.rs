//! Point cloud files.

use std::io::Write;
use std::path::Path;

use crate::error::Result;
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

#[cfg(test)]
mod tests {
    use super::*;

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
