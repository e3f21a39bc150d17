//! Test and bench helpers: a minimal binary PLY reader for the YCB fixtures, the reference point
//! generator of tools/reference/ycb_occupancy.py, and where the shared assets are.
#![allow(dead_code, missing_docs)]

use std::path::{Path, PathBuf};

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `../shared` beside the clone (or `$SHAPEGRASP_SHARED`), if present.
pub fn shared_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("SHAPEGRASP_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo_root().join("../shared"));
    dir.is_dir().then_some(dir)
}

/// Reads a binary little-endian PLY with float vertex properties (x, y, z first) and a face list
/// `uchar` count + `int`/`uint` indices: the layout of the YCB fixtures. Test-only; the project's
/// loader lives in `geometry::io`.
pub fn read_ply(path: &Path) -> Result<Mesh, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or("no end_header")? + 11;
    let header = std::str::from_utf8(&bytes[..end]).map_err(|e| e.to_string())?;
    if !header.contains("format binary_little_endian 1.0") {
        return Err("not binary little-endian".into());
    }
    let (mut nv, mut nf, mut vprops, mut in_vertex) = (0usize, 0usize, 0usize, false);
    for line in header.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["element", "vertex", n] => (nv, in_vertex) = (n.parse().map_err(|_| "bad count")?, true),
            ["element", "face", n] => (nf, in_vertex) = (n.parse().map_err(|_| "bad count")?, false),
            ["property", "float", _] if in_vertex => vprops += 1,
            ["property", t, _] if in_vertex => return Err(format!("vertex property type {t}")),
            ["property", "list", "uchar", "int" | "uint", _] => {}
            ["property", ..] => return Err(format!("unsupported {line}")),
            _ => {}
        }
    }
    let f32_at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let mut o = end;
    if bytes.len() < o + nv * vprops * 4 {
        return Err("truncated".into());
    }
    let vertices = (0..nv).map(|i| {
        let b = o + i * vprops * 4;
        Vec3::new(f32_at(b), f32_at(b + 4), f32_at(b + 8))
    });
    let vertices: Vec<Vec3> = vertices.collect();
    o += nv * vprops * 4;
    let mut faces = Vec::with_capacity(nf);
    for _ in 0..nf {
        if bytes.len() < o + 13 || bytes[o] != 3 {
            return Err("truncated or non-triangle face".into());
        }
        let idx = |k: usize| u32::from_le_bytes(bytes[o + 1 + 4 * k..o + 5 + 4 * k].try_into().unwrap());
        faces.push([idx(0), idx(1), idx(2)]);
        o += 13;
    }
    Mesh::try_new(vertices, faces, &path.display().to_string()).map_err(|e| e.to_string())
}

/// splitmix64's output function.
fn splitmix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
    z ^ (z >> 31)
}

/// The points of tools/reference/ycb_occupancy.py (`reference_points`), bit for bit: `n` points
/// uniform in the vertices' box padded by `padding` times the extent on every side.
pub fn reference_points(mesh: &Mesh, n: usize, seed: u64, padding: f64) -> Vec<Vec3> {
    let b = mesh.aabb().unwrap();
    let (mn, mx) = (b.min.as_dvec3(), b.max.as_dvec3());
    let ext = mx - mn;
    let lo = mn - padding * ext;
    let hi = mx + padding * ext;
    (0..n)
        .map(|i| {
            let c = |a: usize| {
                let k = (3 * i + a) as u64;
                let z = seed.wrapping_add((k + 1).wrapping_mul(0x9E3779B97F4A7C15));
                let u = (splitmix64(z) >> 11) as f64 * 2f64.powi(-53);
                (lo[a] + u * (hi[a] - lo[a])) as f32
            };
            Vec3::new(c(0), c(1), c(2))
        })
        .collect()
}
