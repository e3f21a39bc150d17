//! File input and output.
//!
//! Every writer in the project goes through [`atomic_write`]: the bytes are written to a
//! temporary file in the destination folder and renamed into place only when complete, so a
//! crash or a failed run never leaves a half-written output behind.

use std::io::Write;
use std::path::Path;

pub mod point_cloud;

use crate::error::{GeometryError, Result};

/// Writes a file atomically: `fill` writes into a buffered temporary file beside `path`, which
/// is flushed, synced and renamed to `path` when `fill` succeeds; on error nothing is left.
pub fn atomic_write<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let io_err = |e| GeometryError::io(path, e);
    let tmp = tempfile::Builder::new().prefix(".shapegrasp-tmp-").tempfile_in(dir).map_err(io_err)?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file());
        fill(&mut w).map_err(io_err)?;
        w.flush().map_err(io_err)?;
    }
    tmp.as_file().sync_all().map_err(io_err)?;
    tmp.persist(path).map_err(|e| GeometryError::io(path, e.error))?;
    Ok(())
}

/// Reads a whole file, mapping errors to [`GeometryError::Io`] with the path.
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| GeometryError::io(path, e))
}

/// Loads a mesh, choosing the format by extension (PLY, OBJ, STL, OFF).
pub fn load_mesh(path: &Path) -> Result<crate::mesh::Mesh> {
    Err(GeometryError::UnsupportedFormat {
        path: path.into(),
        expected: "ply, obj, stl, off (loaders not written yet)",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_leaves_nothing_on_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        let r = atomic_write(&path, |w| {
            w.write_all(b"partial")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!path.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        atomic_write(&path, |w| w.write_all(b"done")).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"done");
    }
}
