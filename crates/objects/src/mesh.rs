//! Meshing a signed distance function: a grid sized to the object, marching cubes, decimation.
//!
//! 1. The grid covers the shape's bounds plus two voxels; its voxel is about 1 mm
//!    ([`MeshOptions::voxel`]), with [`MIN_CELLS`]..[`MAX_CELLS`] cells along the longest side,
//!    and never more than a third of the thinnest feature.
//! 2. Values are sampled in a narrow band only: the grid is split into blocks of 4^3 samples and a
//!    block whose centre is further from the surface than 1.1 x (its half-diagonal + 1.5 voxels)
//!    is filled with the centre's value (its sign is right, and none of its samples is next to a sign
//!    change, so marching cubes never interpolates with them). This is 5-10 times fewer
//!    evaluations than the full grid. If an approximate distance over-estimates, a feature can be
//!    lost, but never the closedness: marching cubes of a field that is outside on the grid border
//!    is closed and manifold whatever the values.
//! 3. `geometry::mc::marching_cubes` extracts the zero level (inside positive: the SDF negated).
//! 4. meshopt's quadric edge collapse decimates to [`MeshOptions::target_triangles`] within a
//!    relative error bound. The result is checked (closed, consistently oriented); if decimation
//!    broke that, the undecimated mesh is kept. The mesh is then placed base on z = 0, centred in
//!    x-y.

use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::topology;
use shapegrasp_geometry::{Aabb, Mesh};

use crate::error::{ObjectsError, Result};
use crate::sdf::Sdf;

/// Most cells along the longest side of an object's grid (before feature refinement).
pub const MAX_CELLS: usize = 180;
/// Fewest cells along the longest side (small objects get finer voxels).
pub const MIN_CELLS: usize = 64;
/// Hard cap on samples along any axis (memory and time guard).
pub const MAX_SAMPLES_PER_AXIS: usize = 320;

/// Block edge (samples) of the narrow-band evaluation.
const BLOCK: usize = 4;

/// How to mesh a shape.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshOptions {
    /// Preferred voxel edge (m); the grid uses between [`MIN_CELLS`] and [`MAX_CELLS`] cells on
    /// the longest side, so the actual voxel may differ.
    pub voxel: f32,
    /// Target triangle count after decimation (0: no decimation).
    pub target_triangles: usize,
    /// Largest decimation error, relative to the mesh's extent.
    pub max_error: f32,
}

impl Default for MeshOptions {
    fn default() -> Self {
        Self { voxel: 0.001, target_triangles: 4000, max_error: 0.002 }
    }
}

/// A sampled grid: values are the negated SDF (inside positive), C order with x slowest.
#[derive(Clone, Debug)]
pub struct Grid {
    /// Samples, `index = (ix * ny + iy) * nz + iz`.
    pub values: Vec<f32>,
    /// Samples per axis.
    pub dims: [usize; 3],
    /// Positions of the first and last samples (m).
    pub bounds: Aabb,
    /// Sample spacing (m).
    pub voxel: f32,
    /// SDF evaluations spent (narrow band).
    pub evaluations: usize,
}

/// Samples `sdf` on a grid sized to it (see the module docs). `min_feature` (m) is the thinnest
/// part the grid must resolve.
pub fn sample_grid(sdf: &Sdf, min_feature: f32, opts: &MeshOptions) -> Result<Grid> {
    let b = sdf.bounds().ok_or_else(|| ObjectsError::Invalid("shape is unbounded".into()))?;
    let ext = b.extent();
    let longest = ext.max_element();
    if !(longest.is_finite() && longest > 0.0 && opts.voxel.is_finite() && opts.voxel > 0.0) {
        return Err(ObjectsError::Invalid(format!(
            "cannot mesh: bounds extent {ext:?}, voxel {} m",
            opts.voxel
        )));
    }
    let cells = (longest / opts.voxel).round().clamp(MIN_CELLS as f32, MAX_CELLS as f32);
    let mut voxel = longest / cells;
    if min_feature.is_finite() && min_feature > 0.0 {
        voxel = voxel.min(min_feature / 3.0);
    }
    // Two voxels of margin on each side, then the cap.
    let need = |v: f32| ext.to_array().map(|e| (e / v).ceil() as usize + 5);
    let mut dims = need(voxel);
    let worst = *dims.iter().max().unwrap_or(&0);
    if worst > MAX_SAMPLES_PER_AXIS {
        voxel *= worst as f32 / MAX_SAMPLES_PER_AXIS as f32;
        dims = need(voxel);
    }
    // The grid is shifted off round positions by fractions of a voxel: designed planes (a base at
    // z = 0, box faces) then never pass exactly through samples, which would give marching cubes
    // vertices at identical positions that meshopt treats as seams (and decimates open).
    let min = b.min - Vec3::new(1.877, 1.764, 1.651) * voxel;
    let max = min + Vec3::new((dims[0] - 1) as f32, (dims[1] - 1) as f32, (dims[2] - 1) as f32) * voxel;
    let [nx, ny, nz] = dims;
    let mut values = vec![0.0f32; nx * ny * nz];
    let half_diag = 0.5 * 3f32.sqrt() * (BLOCK - 1) as f32 * voxel;
    let skip = 1.1 * (half_diag + 1.5 * voxel);
    let pos = |ix: usize, iy: usize, iz: usize| min + Vec3::new(ix as f32, iy as f32, iz as f32) * voxel;
    let evaluations: usize = values
        .par_chunks_mut(BLOCK * ny * nz)
        .enumerate()
        .map(|(bx, slab)| {
            let x0 = bx * BLOCK;
            let sx = slab.len() / (ny * nz);
            let mut evals = 0;
            for y0 in (0..ny).step_by(BLOCK) {
                let sy = BLOCK.min(ny - y0);
                for z0 in (0..nz).step_by(BLOCK) {
                    let sz = BLOCK.min(nz - z0);
                    let c = min
                        + Vec3::new(
                            x0 as f32 + 0.5 * (sx - 1) as f32,
                            y0 as f32 + 0.5 * (sy - 1) as f32,
                            z0 as f32 + 0.5 * (sz - 1) as f32,
                        ) * voxel;
                    let dc = sdf.eval(c);
                    evals += 1;
                    let far = dc.abs() > skip;
                    for lx in 0..sx {
                        for ly in 0..sy {
                            let row = (lx * ny + y0 + ly) * nz + z0;
                            for lz in 0..sz {
                                slab[row + lz] = if far {
                                    -dc
                                } else {
                                    evals += 1;
                                    -sdf.eval(pos(x0 + lx, y0 + ly, z0 + lz))
                                };
                            }
                        }
                    }
                }
            }
            evals
        })
        .sum();
    // Samples within a thousandth of a voxel of the surface are pushed to that distance: a sample
    // at (nearly) zero puts the vertices of all its crossed edges at one f32 position, which
    // meshopt reads as a seam and decimates open. The shift is far below the mesh's accuracy.
    let eps = 1e-3 * voxel;
    values.par_iter_mut().for_each(|v| {
        if v.abs() < eps {
            *v = if *v > 0.0 { eps } else { -eps };
        }
    });
    Ok(Grid { values, dims, bounds: Aabb { min, max }, voxel, evaluations })
}

/// Result of meshing a shape.
#[derive(Clone, Debug)]
pub struct Meshed {
    /// The closed, outward-oriented mesh (m), base on z = 0, centred in x-y.
    pub mesh: Mesh,
    /// The grid's voxel (m).
    pub voxel: f32,
    /// Triangles straight out of marching cubes.
    pub raw_triangles: usize,
    /// Whether decimation was kept (false: it broke closedness, or was off).
    pub decimated: bool,
    /// The translation applied to put the mesh on the table: mesh = shape + offset (m).
    pub offset: Vec3,
}

/// Meshes `sdf` (see the module docs). Fails if marching cubes fails or its result is not closed
/// and consistently oriented.
pub fn mesh_sdf(sdf: &Sdf, min_feature: f32, opts: &MeshOptions) -> Result<Meshed> {
    let grid = sample_grid(sdf, min_feature, opts)?;
    let raw = shapegrasp_geometry::mc::marching_cubes(&grid.values, grid.dims, grid.bounds, 0.0)?;
    let raw = compact(&raw);
    if raw.faces.is_empty() {
        return Err(ObjectsError::Invalid("marching cubes found no surface".into()));
    }
    let report = topology::edge_report(&raw);
    if !report.is_watertight() {
        return Err(ObjectsError::Invalid(format!("marching cubes gave an open mesh: {report:?}")));
    }
    let raw_triangles = raw.faces.len();
    // A decimation that cannot stay closed (`decimate_closed` locks the vertices of pinching
    // collapses first), or lines vertices up into slivers that cannot be split, is tried with a
    // gentler target (x2, x4, x8) before the undecimated mesh is kept.
    for factor in [1, 2, 4, 8] {
        let target = opts.target_triangles * factor;
        if opts.target_triangles == 0 || raw.faces.len() <= target {
            break; // decimation off, or nothing (more) to remove
        }
        match decimate_closed(&raw, target, opts.max_error) {
            Some(m) => match finish(m) {
                Some((mesh, offset)) => {
                    return Ok(Meshed { mesh, voxel: grid.voxel, raw_triangles, decimated: true, offset });
                }
                None => {
                    tracing::debug!("decimation to {target} triangles left unsplittable slivers; retrying")
                }
            },
            None => {
                tracing::debug!("decimation to {target} triangles could not keep the mesh closed; retrying")
            }
        }
    }
    match finish(raw) {
        Some((mesh, offset)) => {
            Ok(Meshed { mesh, voxel: grid.voxel, raw_triangles, decimated: false, offset })
        }
        None => Err(ObjectsError::Invalid("could not remove zero-area triangles".into())),
    }
}

/// Puts a closed mesh on the table and splits its exactly collinear slivers (decimation lines
/// vertices up on flat faces: valid topology, but the project's loader drops zero-area faces,
/// which would open the mesh on reload; done after placement, since moving the vertices changes
/// the rounding). `None` when that leaves the mesh open.
fn finish(mut mesh: Mesh) -> Option<(Mesh, Vec3)> {
    let offset = place_on_table(&mut mesh);
    (split_slivers(&mut mesh) && topology::edge_report(&mesh).is_watertight()).then_some((mesh, offset))
}

/// meshopt quadric edge collapse of a closed mesh towards `target` triangles within
/// `max_error` (relative to the mesh's extent), returning a closed result or `None`.
///
/// A collapse can join two sheets of the surface into an edge of four faces (the two sides of
/// a thin wall, or a pinch on a flat face of a marching-cubes mesh: a truncated cone of
/// `data make --procedural 1000 --seed 15` kept its 195,204 triangles so at any target and
/// error); meshopt does not check that, so the vertices of such edges and their neighbours are
/// locked and the decimation redone, up to 8 times. Written here because meshopt has no
/// manifold-preserving mode; its lock mask is what makes the retry local.
pub fn decimate_closed(mesh: &Mesh, target: usize, max_error: f32) -> Option<Mesh> {
    let indices: Vec<u32> = mesh.faces.iter().flatten().copied().collect();
    let positions: Vec<[f32; 3]> = mesh.vertices.iter().map(|v| v.to_array()).collect();
    let mut locks = vec![false; mesh.vertices.len()];
    let mut neighbours: Option<Vec<Vec<u32>>> = None;
    for attempt in 0..8 {
        let out = meshopt::simplify_with_locks_decoder(
            &indices,
            &positions,
            &locks,
            3 * target.max(4),
            max_error,
            meshopt::SimplifyOptions::None,
            None,
        );
        if out.len() < 12 {
            return None;
        }
        let faces: Vec<[u32; 3]> = out.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let bad = non_manifold_vertices(&faces);
        if bad.is_empty() {
            let m = compact(&Mesh { vertices: mesh.vertices.clone(), faces });
            return topology::edge_report(&m).is_watertight().then_some(m);
        }
        tracing::debug!(
            "decimation attempt {attempt}: {} vertices on non-manifold edges; locking",
            bad.len()
        );
        let nb = neighbours.get_or_insert_with(|| {
            let mut nb = vec![Vec::new(); mesh.vertices.len()];
            for f in &mesh.faces {
                for k in 0..3 {
                    nb[f[k] as usize].push(f[(k + 1) % 3]);
                }
            }
            nb
        });
        for v in bad {
            locks[v as usize] = true;
            for &w in &nb[v as usize] {
                locks[w as usize] = true;
            }
        }
    }
    None
}

/// Vertices of edges used by more than two faces.
fn non_manifold_vertices(faces: &[[u32; 3]]) -> Vec<u32> {
    let mut edges: Vec<u64> = faces
        .iter()
        .flat_map(|f| {
            (0..3).map(move |k| {
                let (a, b) = (f[k] as u64, f[(k + 1) % 3] as u64);
                (a.min(b) << 32) | a.max(b)
            })
        })
        .collect();
    edges.sort_unstable();
    let mut out = Vec::new();
    for run in edges.chunk_by(|a, b| a == b) {
        if run.len() > 2 {
            out.extend([(run[0] >> 32) as u32, run[0] as u32]);
        }
    }
    out
}

/// Removes exactly zero-area triangles `(a, b, c)` (corners collinear in f64, `c` between `a` and
/// `b`) by splitting the neighbour across `a`-`b` at `c`: `(b, a, d)` becomes `(b, c, d)` and
/// `(c, a, d)`, which take over the sliver's edges. Topology and shape are unchanged. Returns
/// false if slivers remain after 32 passes.
pub fn split_slivers(mesh: &mut Mesh) -> bool {
    use shapegrasp_geometry::io::clean::is_degenerate;
    use std::collections::HashMap;
    for _pass in 0..32 {
        let slivers: Vec<usize> =
            (0..mesh.faces.len()).filter(|&f| is_degenerate(mesh, mesh.faces[f])).collect();
        if slivers.is_empty() {
            return true;
        }
        let mut owner: HashMap<(u32, u32), usize> = HashMap::with_capacity(3 * mesh.faces.len());
        for (fi, f) in mesh.faces.iter().enumerate() {
            for k in 0..3 {
                owner.insert((f[k], f[(k + 1) % 3]), fi);
            }
        }
        for fi in slivers {
            let f = mesh.faces[fi];
            if !is_degenerate(mesh, f) || f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                continue;
            }
            // Rotate (orientation kept) so that c is opposite the longest edge.
            let len =
                |i: u32, j: u32| (mesh.vertices[i as usize] - mesh.vertices[j as usize]).length_squared();
            let k = (0..3).max_by(|&x, &y| len(f[x], f[(x + 1) % 3]).total_cmp(&len(f[y], f[(y + 1) % 3])));
            let k = k.unwrap_or(0);
            let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
            let Some(&ni) = owner.get(&(b, a)) else { return false };
            let n = mesh.faces[ni];
            let Some(&d) = n.iter().find(|&&v| v != a && v != b) else { return false };
            if d == c {
                return false;
            }
            for g in [f, n] {
                for k in 0..3 {
                    owner.remove(&(g[k], g[(k + 1) % 3]));
                }
            }
            mesh.faces[fi] = [b, c, d];
            mesh.faces[ni] = [c, a, d];
            for g in [fi, ni] {
                let g2 = mesh.faces[g];
                for k in 0..3 {
                    owner.insert((g2[k], g2[(k + 1) % 3]), g);
                }
            }
        }
    }
    (0..mesh.faces.len()).all(|f| !is_degenerate(mesh, mesh.faces[f]))
}

/// Drops unreferenced vertices and faces with a repeated index (renumbering in first-use order).
pub fn compact(mesh: &Mesh) -> Mesh {
    let mut map = vec![u32::MAX; mesh.vertices.len()];
    let mut vertices = Vec::new();
    let mut faces = Vec::with_capacity(mesh.faces.len());
    for f in &mesh.faces {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            continue;
        }
        faces.push(f.map(|i| {
            if map[i as usize] == u32::MAX {
                map[i as usize] = vertices.len() as u32;
                vertices.push(mesh.vertices[i as usize]);
            }
            map[i as usize]
        }));
    }
    Mesh { vertices, faces }
}

/// Moves the mesh so that its bounding box's bottom is at z = 0 and its x-y centre at the
/// origin; returns the translation applied.
pub fn place_on_table(mesh: &mut Mesh) -> Vec3 {
    let Some(b) = mesh.aabb() else { return Vec3::ZERO };
    let c = b.center();
    let shift = Vec3::new(-c.x, -c.y, -b.min.z);
    for v in &mut mesh.vertices {
        *v += shift;
    }
    shift
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::io::clean::is_degenerate;
    use shapegrasp_geometry::primitives;

    #[test]
    fn slivers_are_split_without_opening_the_mesh() {
        // A unit cube whose -z face diagonal 0-3 carries a midpoint m and a collinear sliver.
        let mut m = primitives::cuboid(Vec3::ONE);
        assert_eq!(m.faces[0], [0, 2, 3]);
        let mid = m.vertices.len() as u32;
        m.vertices.push(0.5 * (m.vertices[0] + m.vertices[3]));
        m.faces[0] = [0, 2, mid];
        m.faces.push([mid, 2, 3]);
        m.faces.push([0, mid, 3]);
        assert!(topology::edge_report(&m).is_watertight());
        assert_eq!(m.faces.iter().filter(|f| is_degenerate(&m, **f)).count(), 1);
        assert!(split_slivers(&mut m));
        assert!(topology::edge_report(&m).is_watertight());
        assert!(m.faces.iter().all(|f| !is_degenerate(&m, *f)));
        assert!((m.signed_volume() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn grid_covers_the_shape_with_outside_border() {
        let sdf = Sdf::Sphere { radius: 0.03 };
        let g = sample_grid(&sdf, 0.0, &MeshOptions::default()).unwrap();
        assert!(g.bounds.min.max_element() < -0.03 - g.voxel && g.bounds.max.min_element() > 0.03 + g.voxel);
        // 6 cm at 1 mm would be 60 cells: below MIN_CELLS, so 64 cells.
        assert!((g.voxel - 0.06 / MIN_CELLS as f32).abs() < 1e-7, "{}", g.voxel);
        let [nx, ny, nz] = g.dims;
        // Border samples are outside (negative), the centre inside with the exact depth.
        assert!(g.values[..ny * nz].iter().all(|&v| v < 0.0));
        // Every sample has the right sign; near the surface the value is the exact distance.
        let mut near = 0;
        for ix in 0..nx {
            for iy in 0..ny {
                for iz in 0..nz {
                    let p = g.bounds.min + Vec3::new(ix as f32, iy as f32, iz as f32) * g.voxel;
                    let (v, exact) = (g.values[(ix * ny + iy) * nz + iz], 0.03 - p.length());
                    assert_eq!(v > 0.0, exact > 0.0, "{p:?}");
                    if exact.abs() < g.voxel && exact.abs() > 0.01 * g.voxel {
                        assert!((v - exact).abs() < 1e-6, "{p:?}: {v} vs {exact}");
                        near += 1;
                    }
                }
            }
        }
        assert!(near > 1000);
        // The narrow band saves most evaluations.
        assert!(g.evaluations < g.values.len() / 2, "{} of {}", g.evaluations, g.values.len());
        let m = mesh_sdf(&sdf, 0.0, &MeshOptions::default()).unwrap();
        let v = 4.0 / 3.0 * std::f64::consts::PI * 0.03f64.powi(3);
        assert!((m.mesh.signed_volume() - v).abs() < 0.01 * v);
        assert!(m.decimated && m.mesh.faces.len() <= 4000);
        assert!(
            sample_grid(&Sdf::HalfSpace { normal: Vec3::Z, offset: 0.0 }, 0.0, &MeshOptions::default())
                .is_err()
        );
    }
}
