//! File input and output.
//!
//! - [`load_mesh`] / [`save_mesh`]: meshes by extension (PLY, OBJ, STL, OFF; saving PLY and
//!   OBJ), cleaned on load ([`clean`]).
//! - [`npy`]: NumPy `.npy` / `.npz` arrays (points, labels, grids).
//!
//! Every writer in the project goes through [`atomic_write`]: the bytes are written to a
//! temporary file in the destination folder and renamed into place only when complete, so a
//! crash or a failed run never leaves a half-written output behind.

use std::io::Write;
use std::path::Path;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::Mesh;

pub mod clean;
pub mod npy;
mod obj;
mod off;
mod ply;
mod stl;

pub use clean::CleanReport;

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

/// Extensions [`load_mesh`] understands (case-insensitive).
pub const MESH_EXTENSIONS: &str = "ply, obj, stl, off";

/// A mesh format, chosen by file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Stanford PLY (ASCII, binary little or big endian).
    Ply,
    /// Wavefront OBJ.
    Obj,
    /// STL (ASCII or binary).
    Stl,
    /// Object File Format.
    Off,
}

impl MeshFormat {
    /// The format of `path` by its extension, or an [`GeometryError::UnsupportedFormat`].
    pub fn from_path(path: &Path) -> Result<Self> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("ply") => Ok(Self::Ply),
            Some("obj") => Ok(Self::Obj),
            Some("stl") => Ok(Self::Stl),
            Some("off") => Ok(Self::Off),
            _ => Err(GeometryError::UnsupportedFormat { path: path.into(), expected: MESH_EXTENSIONS }),
        }
    }
}

/// What [`load_mesh_with_report`] found in the file and what cleaning changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LoadReport {
    /// Vertices as stored in the file (for STL: three per facet).
    pub file_vertices: usize,
    /// Triangles after triangulating the file's polygons.
    pub file_triangles: usize,
    /// Cleaning steps and their counts.
    #[serde(flatten)]
    pub clean: CleanReport,
}

/// Loads a mesh, choosing the format by extension (PLY, OBJ, STL, OFF), and cleans it (see
/// [`clean::clean`]): exactly duplicate vertices merged, degenerate faces and unreferenced
/// vertices dropped. Coordinates are taken as stored (metres for the project's assets).
///
/// Errors name the file: unreadable, truncated or malformed, unsupported extension, no faces,
/// NaN/inf vertex, face index out of range. No file makes this panic.
pub fn load_mesh(path: &Path) -> Result<Mesh> {
    load_mesh_with_report(path).map(|(m, _)| m)
}

/// [`load_mesh`], also returning what the file held and what cleaning did.
pub fn load_mesh_with_report(path: &Path) -> Result<(Mesh, LoadReport)> {
    let format = MeshFormat::from_path(path)?;
    let bytes = read_bytes(path)?;
    let raw = match format {
        MeshFormat::Ply => ply::parse(&bytes, path)?,
        MeshFormat::Obj => obj::parse(&bytes, path)?,
        MeshFormat::Stl => stl::parse(&bytes, path)?,
        MeshFormat::Off => off::parse(&bytes, path)?,
    };
    let (file_vertices, file_triangles) = (raw.vertices.len(), raw.faces.len());
    let mut mesh = Mesh::try_new(raw.vertices, raw.faces, &path.display().to_string())?;
    let clean = clean::clean(&mut mesh);
    if mesh.faces.is_empty() {
        return Err(GeometryError::NoFaces { path: path.into() });
    }
    let report = LoadReport { file_vertices, file_triangles, clean };
    if clean.degenerate_faces > 0 || clean.unreferenced_vertices > 0 {
        tracing::info!(
            "{}: dropped {} degenerate faces and {} unreferenced vertices; merged {} duplicate vertices",
            path.display(),
            clean.degenerate_faces,
            clean.unreferenced_vertices,
            clean.merged_vertices
        );
    } else {
        tracing::debug!(
            "{}: {} vertices, {} faces ({} duplicate vertices merged)",
            path.display(),
            mesh.vertices.len(),
            mesh.faces.len(),
            clean.merged_vertices
        );
    }
    Ok((mesh, report))
}

/// Saves a mesh, choosing the format by extension: `.ply` (binary little endian, `float` x y z
/// and `uchar`/`int` vertex_indices) or `.obj`. Written atomically.
pub fn save_mesh(path: &Path, mesh: &Mesh) -> Result<()> {
    match MeshFormat::from_path(path)? {
        MeshFormat::Ply => atomic_write(path, |w| ply::write_binary(w, mesh)),
        MeshFormat::Obj => atomic_write(path, |w| obj::write(w, mesh)),
        MeshFormat::Stl | MeshFormat::Off => {
            Err(GeometryError::UnsupportedFormat { path: path.into(), expected: "ply, obj (for saving)" })
        }
    }
}

/// Vertices and triangles as parsed, before validation and cleaning.
pub(crate) struct RawMesh {
    pub vertices: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
}

/// Fan-triangulates polygon number `face` (indices as stored, already 0-based) into `out`,
/// rejecting negative or too large indices. Polygons with fewer than 3 corners are skipped.
pub(crate) fn push_polygon(
    out: &mut Vec<[u32; 3]>,
    poly: &[i64],
    face: usize,
    vertex_count: usize,
    path: &Path,
) -> Result<()> {
    let idx = |i: i64| -> Result<u32> {
        if i < 0 || i as u64 >= vertex_count as u64 {
            return Err(GeometryError::IndexOutOfRange { path: path.into(), face, index: i, vertex_count });
        }
        Ok(i as u32)
    };
    if poly.len() < 3 {
        // A point or an edge: validated but not a face.
        for &i in poly {
            idx(i)?;
        }
        return Ok(());
    }
    let a = idx(poly[0])?;
    let mut b = idx(poly[1])?;
    for &i in &poly[2..] {
        let c = idx(i)?;
        out.push([a, b, c]);
        b = c;
    }
    Ok(())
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
