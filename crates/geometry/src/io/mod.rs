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

pub mod point_cloud;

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

/// Prefix of the temporary files of [`atomic_write`]; the writing process's id follows it
/// (`.shapegrasp-tmp-<pid>-<random>`), so that leftovers of a killed process can be told from
/// the files of a live one.
pub const TEMP_PREFIX: &str = ".shapegrasp-tmp-";

/// Whether the process `pid` is alive. Linux: `/proc/<pid>` exists; elsewhere (no `/proc`)
/// every process counts as alive, so that nothing of a live process is ever removed.
pub fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Temporary files older than this without a process id in their name (made before ids were
/// recorded) count as stale.
const LEGACY_TEMP_AGE: std::time::Duration = std::time::Duration::from_secs(3600);

/// Removes the stale temporary files of [`atomic_write`] in `dir`: those of processes that are
/// no longer alive (a `kill -9` between write and rename leaves them), never this process's or
/// another live one's. Returns how many were removed. Called by [`atomic_write`] once per
/// folder and process, so every resumed job cleans the folders it writes into.
pub fn remove_stale_temp_files(dir: &Path) -> Result<usize> {
    let read = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(GeometryError::io(dir, e)),
    };
    let me = std::process::id();
    let mut removed = 0;
    for entry in read {
        let entry = entry.map_err(|e| GeometryError::io(dir, e))?;
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(TEMP_PREFIX)) else { continue };
        let stale = match rest.split_once('-').and_then(|(pid, _)| pid.parse::<u32>().ok()) {
            Some(pid) => pid != me && !process_alive(pid),
            None => entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > LEGACY_TEMP_AGE),
        };
        if stale && entry.file_type().is_ok_and(|t| t.is_file()) {
            match std::fs::remove_file(entry.path()) {
                Ok(()) => removed += 1,
                // Another process cleaning the same folder got there first.
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(GeometryError::io(entry.path(), e)),
            }
        }
    }
    if removed > 0 {
        tracing::info!("{}: removed {removed} stale temporary files of killed runs", dir.display());
    }
    Ok(removed)
}

/// Runs [`remove_stale_temp_files`] on `dir` the first time this process writes there.
fn clean_once(dir: &Path) {
    static CLEANED: std::sync::Mutex<Option<std::collections::HashSet<std::path::PathBuf>>> =
        std::sync::Mutex::new(None);
    let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    let first =
        CLEANED.lock().map(|mut g| g.get_or_insert_with(Default::default).insert(key)).unwrap_or(false);
    if first && let Err(e) = remove_stale_temp_files(dir) {
        // Cleaning is a courtesy; the write itself decides success.
        tracing::warn!("{e}");
    }
}

/// Writes a file atomically: `fill` writes into a buffered temporary file beside `path`, which
/// is flushed, synced and renamed to `path` when `fill` succeeds; on error nothing is left.
/// The first write into a folder also removes the stale temporary files of killed processes
/// there ([`remove_stale_temp_files`]).
pub fn atomic_write<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let io_err = |e| GeometryError::io(path, e);
    clean_once(dir);
    let prefix = format!("{TEMP_PREFIX}{}-", std::process::id());
    let tmp = tempfile::Builder::new().prefix(&prefix).tempfile_in(dir).map_err(io_err)?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file());
        fill(&mut w).map_err(io_err)?;
        w.flush().map_err(io_err)?;
    }
    tmp.as_file().sync_all().map_err(io_err)?;
    // tempfile creates 0600 files; outputs are ordinary files, readable like any other (0644,
    // as `File::create` gives under the usual umask).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644)).map_err(io_err)?;
    }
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
    mesh_from_bytes(&bytes, format, path)
}

/// Parses and cleans a mesh file held in memory; `path` names it in errors.
pub fn mesh_from_bytes(bytes: &[u8], format: MeshFormat, path: &Path) -> Result<(Mesh, LoadReport)> {
    let raw = match format {
        MeshFormat::Ply => ply::parse(bytes, path)?,
        MeshFormat::Obj => obj::parse(bytes, path)?,
        MeshFormat::Stl => stl::parse(bytes, path)?,
        MeshFormat::Off => off::parse(bytes, path)?,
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

/// A mesh as binary little-endian PLY bytes, the format [`save_mesh`] writes to a `.ply` (for
/// senders that do not write a file, such as a service answering with the mesh).
pub fn ply_bytes(mesh: &Mesh) -> Vec<u8> {
    let mut out = Vec::new();
    // Writing into a Vec cannot fail.
    let _ = ply::write_binary(&mut out, mesh);
    out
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

    use crate::primitives;

    /// The test box: unequal sides, 8 vertices, 12 triangles (6 quads).
    fn test_box() -> Mesh {
        primitives::cuboid(Vec3::new(0.1, 0.06, 0.04))
    }

    const BOX_QUADS: [[u32; 4]; 6] =
        [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];

    fn box_obj() -> String {
        let m = test_box();
        let mut s = String::from("# box\nmtllib missing.mtl\no box\n");
        for v in &m.vertices {
            s += &format!("v {} {} {}\n", v.x, v.y, v.z);
        }
        s += "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\nusemtl nothing\n";
        for (k, q) in BOX_QUADS.iter().enumerate() {
            // Mix the index styles: plain, v/vt, v//vn, negative.
            let t = |i: u32| match k % 4 {
                0 => format!("{}", i + 1),
                1 => format!("{}/{}", i + 1, i % 3 + 1),
                2 => format!("{}//1", i + 1),
                _ => format!("{}", i as i64 - 8),
            };
            s += &format!("f {} {} {} {}\n", t(q[0]), t(q[1]), t(q[2]), t(q[3]));
        }
        s
    }

    fn box_off() -> String {
        let m = test_box();
        let mut s = String::from("OFF\n# a box\n8 6 12\n");
        for v in &m.vertices {
            s += &format!("{} {} {}\n", v.x, v.y, v.z);
        }
        for q in BOX_QUADS {
            s += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]);
        }
        s
    }

    fn box_ascii_ply(list: &str, name: &str) -> String {
        let m = test_box();
        let mut s = format!(
            "ply\nformat ascii 1.0\ncomment test\nelement vertex 8\nproperty double x\nproperty double y\n\
             property double z\nproperty uchar red\nelement face 6\nproperty list {list} {name}\n\
             property float quality\nelement edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n"
        );
        for v in &m.vertices {
            s += &format!("{} {} {} 255\n", v.x, v.y, v.z);
        }
        for q in BOX_QUADS {
            s += &format!("4 {} {} {} {} 0.5\n", q[0], q[1], q[2], q[3]);
        }
        s += "0 1\n";
        s
    }

    fn box_be_ply() -> Vec<u8> {
        let m = test_box();
        let mut b =
            b"ply\nformat binary_big_endian 1.0\nelement vertex 8\nproperty float x\nproperty float y\n\
            property float z\nelement face 6\nproperty list uchar ushort vertex_index\nend_header\n"
                .to_vec();
        for v in &m.vertices {
            for c in v.to_array() {
                b.extend_from_slice(&c.to_be_bytes());
            }
        }
        for q in BOX_QUADS {
            b.push(4);
            for i in q {
                b.extend_from_slice(&(i as u16).to_be_bytes());
            }
        }
        b
    }

    fn stl_binary(m: &Mesh, header: &[u8]) -> Vec<u8> {
        let mut b = vec![0u8; 80];
        b[..header.len()].copy_from_slice(header);
        b.extend_from_slice(&(m.faces.len() as u32).to_le_bytes());
        for f in 0..m.faces.len() {
            let n = m.face_normal(f);
            for v in std::iter::once(n).chain(m.triangle(f)) {
                for c in v.to_array() {
                    b.extend_from_slice(&c.to_le_bytes());
                }
            }
            b.extend_from_slice(&[0, 0]);
        }
        b
    }

    fn stl_ascii(m: &Mesh) -> String {
        let mut s = String::from("solid\n");
        for f in 0..m.faces.len() {
            let n = m.face_normal(f);
            s += &format!("  facet normal {} {} {}\n    outer loop\n", n.x, n.y, n.z);
            for v in m.triangle(f) {
                s += &format!("      vertex {} {} {}\n", v.x, v.y, v.z);
            }
            s += "    endloop\n  endfacet\n";
        }
        s + "endsolid box\n"
    }

    /// All valid encodings of the test box: (file name, bytes).
    fn box_files() -> Vec<(&'static str, Vec<u8>)> {
        let m = test_box();
        let mut ply = Vec::new();
        ply::write_binary(&mut ply, &m).unwrap();
        let mut obj_out = Vec::new();
        obj::write(&mut obj_out, &m).unwrap();
        vec![
            ("box.obj", box_obj().into_bytes()),
            ("saved.obj", obj_out),
            ("box.off", box_off().into_bytes()),
            ("box_ascii.ply", box_ascii_ply("uchar int", "vertex_indices").into_bytes()),
            ("box_ascii2.ply", box_ascii_ply("int uint", "vertex_index").into_bytes()),
            ("box_be.ply", box_be_ply()),
            ("box_le.ply", ply),
            ("box.stl", stl_binary(&m, b"shapegrasp test box")),
            ("box_solid_header.stl", stl_binary(&m, b"solid but binary")),
            ("box_ascii.stl", stl_ascii(&m).into_bytes()),
        ]
    }

    /// Same box up to vertex order: compare sorted triangles (each rotated to start at its
    /// smallest corner, orientation kept).
    fn same_surface(a: &Mesh, b: &Mesh) -> bool {
        let canon = |m: &Mesh| {
            let mut t: Vec<[[u32; 3]; 3]> = (0..m.faces.len())
                .map(|f| {
                    let c = m.triangle(f).map(|v| v.to_array().map(f32::to_bits));
                    let k = (0..3).min_by_key(|&k| c[k]).unwrap();
                    [c[k], c[(k + 1) % 3], c[(k + 2) % 3]]
                })
                .collect();
            t.sort();
            t
        };
        canon(a) == canon(b)
    }

    #[test]
    fn every_format_loads_the_box() {
        let dir = tempfile::tempdir().unwrap();
        let reference = test_box();
        for (name, bytes) in box_files() {
            let p = dir.path().join(name);
            std::fs::write(&p, &bytes).unwrap();
            let (m, report) = load_mesh_with_report(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!((m.vertices.len(), m.faces.len()), (8, 12), "{name}");
            assert!(same_surface(&m, &reference), "{name}");
            assert!((m.signed_volume() - 0.1 * 0.06 * 0.04).abs() < 1e-9, "{name}");
            assert_eq!(report.file_triangles, 12, "{name}");
            if name.ends_with(".stl") {
                assert_eq!((report.file_vertices, report.clean.merged_vertices), (36, 28), "{name}");
            } else {
                assert_eq!(report.clean, CleanReport::default(), "{name}");
            }
        }
    }

    #[test]
    fn save_load_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let mut m = primitives::icosphere(0.05, 3);
        m.transform(&crate::math::Mat4::from_translation(Vec3::new(0.1, -0.2, 1.0 / 3.0)));
        for name in ["s.ply", "S.PLY", "s.obj"] {
            let p = dir.path().join(name);
            save_mesh(&p, &m).unwrap();
            let back = load_mesh(&p).unwrap();
            assert_eq!((back.vertices.len(), back.faces.len()), (m.vertices.len(), m.faces.len()));
            if name.ends_with(".obj") {
                // tobj numbers vertices in order of first use: same bits, other order.
                assert!(same_surface(&back, &m), "{name}");
            } else {
                assert!(back == m, "{name}: not bit-identical");
            }
        }
        assert!(matches!(
            save_mesh(&dir.path().join("s.stl"), &m),
            Err(GeometryError::UnsupportedFormat { .. })
        ));
        assert!(!dir.path().join("s.stl").exists());
    }

    fn load_err(dir: &Path, name: &str, bytes: &[u8]) -> GeometryError {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = load_mesh(&p).expect_err(name);
        assert!(e.to_string().contains(name), "{name}: message does not name the file: {e}");
        e
    }

    #[test]
    fn typed_errors_name_the_file() {
        let d = tempfile::tempdir().unwrap();
        let d = d.path();
        assert!(matches!(load_err(d, "m.xyz", b"1 2 3"), GeometryError::UnsupportedFormat { .. }));
        assert!(matches!(load_mesh(&d.join("missing.ply")), Err(GeometryError::Io { .. })));
        let e = load_err(d, "nan.obj", b"v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n");
        assert!(matches!(e, GeometryError::NonFiniteVertex { index: 1, .. }), "{e}");
        let e = load_err(d, "inf.off", b"OFF\n3 1 0\n0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n");
        assert!(matches!(e, GeometryError::NonFiniteVertex { index: 1, .. }), "{e}");
        let e = load_err(d, "range.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
        assert!(matches!(e, GeometryError::IndexOutOfRange { index: 4, vertex_count: 3, .. }), "{e}");
        let e = load_err(d, "zero.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
        assert!(matches!(e, GeometryError::IndexOutOfRange { index: 0, .. }), "{e}");
        let e = load_err(d, "neg.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
        assert!(matches!(e, GeometryError::IndexOutOfRange { index: -1, face: 0, .. }), "{e}");
        let e = load_err(d, "range.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
        assert!(matches!(e, GeometryError::IndexOutOfRange { index: 3, .. }), "{e}");
        let e = load_err(d, "vt.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/0 2/1 3/1\n");
        assert!(e.to_string().contains("texture coordinate index 0"), "{e}");
        let e = load_err(d, "vn.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//2 2//1 3//1\n");
        assert!(e.to_string().contains("normal index 2"), "{e}");
        let mut ply = box_ascii_ply("uchar int", "vertex_indices");
        ply = ply.replace("4 0 2 3 1 0.5", "4 0 2 3 8 0.5");
        let e = load_err(d, "range.ply", ply.as_bytes());
        assert!(matches!(e, GeometryError::IndexOutOfRange { index: 8, face: 0, .. }), "{e}");
        // No faces at all, or only degenerate ones.
        for (name, bytes) in [
            ("nofaces.obj", &b"v 0 0 0\nv 1 0 0\n"[..]),
            ("empty.obj", b""),
            ("nofaces.off", b"OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"),
            ("degenerate.off", b"OFF\n3 2 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n3 0 0 1\n"),
            ("nofaces.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n"),
            ("empty.stl", b"solid x\nendsolid x\n"),
        ] {
            let e = load_err(d, name, bytes);
            assert!(matches!(e, GeometryError::NoFaces { .. }), "{name}: {e}");
        }
        for (name, bytes) in [
            ("text.ply", &b"hello world\n"[..]),
            ("noend.ply", b"ply\nformat ascii 1.0\nelement vertex 3\n"),
            ("noxyz.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float u\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n0\n"),
            ("floatlist.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nelement face 0\nproperty list uchar float vertex_indices\nend_header\n0 0 0\n"),
            ("short.stl", b"\x00\x01"),
            ("bad.stl", b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0\n"),
            ("bad.off", b"COFF\n1 1\nx y z\n"),
            ("bad.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n"),
            ("latin1.obj", b"v 0 0 0\n# \xe9t\xe9\n"),
        ] {
            let e = load_err(d, name, bytes);
            assert!(matches!(e, GeometryError::Parse { .. }), "{name}: {e}");
        }
    }

    #[test]
    fn cleaning_on_load_is_reported() {
        let d = tempfile::tempdir().unwrap();
        // A square as two triangles with duplicated corners, one zero-area face, one unused vertex.
        let off = b"OFF\n8 3 0\n0 0 0\n1 0 0\n1 1 0\n0 0 0\n1 1 0\n0 1 0\n0.5 0 0\n7 7 7\n3 0 1 2\n3 3 4 5\n3 0 6 1\n";
        let p = d.path().join("soup.off");
        std::fs::write(&p, off).unwrap();
        let (m, r) = load_mesh_with_report(&p).unwrap();
        assert_eq!((r.file_vertices, r.file_triangles), (8, 3));
        assert_eq!(
            r.clean,
            CleanReport { merged_vertices: 2, degenerate_faces: 1, unreferenced_vertices: 2 }
        );
        assert_eq!((m.vertices.len(), m.faces.len()), (4, 2));
        assert!((m.area() - 1.0).abs() < 1e-12);
    }

    /// Truncating a valid file anywhere, or filling it with random bytes, never panics; binary
    /// formats always report the truncation.
    #[test]
    fn broken_files_never_panic() {
        use rand::RngExt;
        let mut rng = crate::rng::seeded(11);
        let mut files = box_files();
        let mut sphere = Vec::new();
        ply::write_binary(&mut sphere, &primitives::icosphere(1.0, 2)).unwrap();
        files.push(("sphere.ply", sphere));
        for (name, bytes) in &files {
            let p = Path::new(name);
            let format = MeshFormat::from_path(p).unwrap();
            let load = |b: &[u8]| mesh_from_bytes(b, format, p);
            let binary = name.ends_with("le.ply")
                || name.ends_with("be.ply")
                || *name == "sphere.ply"
                || (name.ends_with(".stl") && !name.contains("ascii"));
            let step = (bytes.len() / 200).max(1);
            for cut in (0..bytes.len()).step_by(step) {
                let r = load(&bytes[..cut]);
                if binary {
                    assert!(r.is_err(), "{name} cut at {cut} loaded");
                }
                if let Err(e) = r {
                    let msg = e.to_string();
                    assert!(msg.contains(name) && !msg.contains('\n'), "{msg}");
                }
            }
            for _ in 0..40 {
                // Random bytes, and the valid file with a few bytes overwritten.
                let len = rng.random_range(0..2 * bytes.len());
                let junk: Vec<u8> = (0..len).map(|_| rng.random::<u8>()).collect();
                let _ = load(&junk);
                let mut b = bytes.clone();
                for _ in 0..4 {
                    let i = rng.random_range(0..b.len());
                    b[i] =
                        *[b'0', b'9', b'-', b' ', b'\n', b'/', 0xff, 0].get(rng.random_range(0..8)).unwrap();
                }
                let _ = load(&b);
            }
        }
    }

    /// Issue 19, item 12: temporary files of a process killed between write and rename stayed
    /// in the output folder and a resume did not remove them. Now the next write into the
    /// folder removes those of dead processes, and only those.
    #[test]
    fn stale_temp_files_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        // 4e9 is above any Linux pid limit (2^22): certainly not a live process.
        let dead = d.join(format!("{TEMP_PREFIX}4000000000-aB3xYz"));
        let mine = d.join(format!("{TEMP_PREFIX}{}-q1w2e3", std::process::id()));
        let live = d.join(format!("{TEMP_PREFIX}1-r4t5y6"));
        let legacy_new = d.join(format!("{TEMP_PREFIX}Ab12Cd"));
        let other = d.join("keep.json");
        for f in [&dead, &mine, &live, &legacy_new, &other] {
            std::fs::write(f, b"x").unwrap();
        }
        atomic_write(&d.join("out.json"), |w| w.write_all(b"{}")).unwrap();
        assert!(!dead.exists(), "the dead process's file is removed by the first write");
        for f in [&mine, &live, &legacy_new, &other] {
            assert!(f.exists(), "{}", f.display());
        }
        assert_eq!(std::fs::read(d.join("out.json")).unwrap(), b"{}");
        std::fs::write(&dead, b"x").unwrap();
        assert_eq!(remove_stale_temp_files(d).unwrap(), 1);
        assert_eq!(remove_stale_temp_files(&d.join("missing")).unwrap(), 0);
        let names: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.iter().filter(|n| n.starts_with(TEMP_PREFIX)).count(), 3, "{names:?}");
    }
}
