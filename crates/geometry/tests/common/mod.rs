//! Test and bench helpers: mesh loading, the reference point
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

/// Loads a mesh with the project's loader (error as text, for tests).
pub fn read_ply(path: &Path) -> Result<Mesh, String> {
    shapegrasp_geometry::io::load_mesh(path).map_err(|e| e.to_string())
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
