//! Marching cubes: iso-surfaces of dense scalar grids as watertight, outward-oriented meshes.
//!
//! Written here rather than taken from a crate: the Rust crates for this are small or stale and
//! `mcubes` does not share vertices (see `shared/notes/rust-stack.md`). The case table is not the
//! classic hand-written one: it is generated at first use by walking the sign changes around the
//! six faces of the cube ([`CaseTable`]). Each face contributes oriented segments between its
//! crossed edges; the segments of all faces chain into closed loops, and every loop is fanned into
//! triangles. Because a face's segments depend only on that face's four samples, the two cubes
//! sharing a face always agree on them, which is what makes the result watertight.
//!
//! Ambiguous faces (inside corners on one diagonal, outside corners on the other) are resolved by
//! the asymptotic decider of Nielson & Hamann (1991): the inside corners are connected across the
//! face exactly when the bilinear interpolant's saddle value is inside. In the canonical form used
//! here (products of the two diagonal pairs of `value - level`) the decision is bit-exact the same
//! in both cubes sharing the face.
//!
//! Conventions:
//! - Grid: C order with x slowest, `index = (ix * ny + iy) * nz + iz`; sample `(ix, iy, iz)` lies
//!   at `bounds.min + (i / (n - 1)) * extent` (so the grid's corner samples lie on the bounds).
//! - Values GREATER than `level` are inside (occupancy convention; SDF users negate).
//! - Faces are counter-clockwise seen from outside (normals point from inside to outside).
//! - One vertex per crossed grid edge, placed by linear interpolation on the edge.
//! - The grid's border is not closed: a surface that leaves the grid is open there. A field that
//!   is inside only strictly within the grid gives a closed (watertight, manifold) surface. To
//!   close surfaces that touch the border, pad the grid first with [`pad`] (as Occupancy Networks
//!   does: one extra layer of a clearly-outside value, bounds grown by one cell).
//!
//! The grid is processed in slabs of x-layers in parallel (rayon); each slab keeps only two
//! x-slices of edge indices, so memory beyond the output is `O(ny * nz)` per active slab, and
//! the output is identical for any slab size or thread count.

use std::sync::OnceLock;

use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::{Aabb, Mesh};

/// Number of x-layers of cells per parallel slab. Fixed (not derived from the thread count) so
/// that work splitting never depends on the machine; the output does not depend on it anyway.
const SLAB: usize = 8;

/// Sentinel for "no vertex on this edge".
const NONE: u32 = u32::MAX;

/// Extracts the iso-surface `{p : f(p) = level}` of a dense grid as a triangle mesh.
///
/// `values` holds `dims[0] * dims[1] * dims[2]` samples in C order with x slowest; sample
/// `(ix, iy, iz)` lies at `bounds.min + (i / (n - 1)) * bounds.extent()` (same units and frame as
/// `bounds`). Values greater than `level` are inside; the faces are oriented outward (from
/// inside to outside). The surface is open where it meets the grid border (see [`pad`]).
///
/// Returns an empty mesh (no vertices, no faces) when the level is not crossed anywhere.
///
/// # Errors
/// [`GeometryError::InvalidInput`] when a dimension is below 2, `values` has the wrong length,
/// a value or `level` is not finite, or `bounds` is not finite with `max > min` on every axis.
pub fn marching_cubes(values: &[f32], dims: [usize; 3], bounds: Aabb, level: f32) -> Result<Mesh> {
    marching_cubes_slabs(values, dims, bounds, level, SLAB)
}

/// Pads a grid with one layer of `fill` on every side and grows `bounds` by one cell spacing, so
/// that [`marching_cubes`] of the result closes surfaces that touch the original border.
///
/// Choose `fill` clearly outside (below `level`); the closing caps then lie between the border
/// samples and the new outer layer, at the interpolated crossing. Returns the padded values,
/// dimensions and bounds.
///
/// # Errors
/// As [`marching_cubes`] for malformed grids or bounds.
pub fn pad(
    values: &[f32],
    dims: [usize; 3],
    bounds: Aabb,
    fill: f32,
) -> Result<(Vec<f32>, [usize; 3], Aabb)> {
    check_grid(values, dims, &bounds)?;
    let [nx, ny, nz] = dims;
    let pd = [nx + 2, ny + 2, nz + 2];
    let mut out = vec![fill; pd[0] * pd[1] * pd[2]];
    out.par_chunks_mut(pd[1] * pd[2]).enumerate().for_each(|(px, slice)| {
        if px == 0 || px == nx + 1 {
            return;
        }
        let x = px - 1;
        for y in 0..ny {
            let src = &values[(x * ny + y) * nz..(x * ny + y + 1) * nz];
            let start = (y + 1) * pd[2] + 1;
            slice[start..start + nz].copy_from_slice(src);
        }
    });
    let step = cell_size(dims, &bounds);
    let padded = Aabb { min: bounds.min - step, max: bounds.max + step };
    Ok((out, pd, padded))
}

/// Spacing of the grid samples along each axis.
fn cell_size(dims: [usize; 3], bounds: &Aabb) -> Vec3 {
    let n = Vec3::new((dims[0] - 1) as f32, (dims[1] - 1) as f32, (dims[2] - 1) as f32);
    bounds.extent() / n
}

fn check_grid(values: &[f32], dims: [usize; 3], bounds: &Aabb) -> Result<()> {
    if dims.iter().any(|&d| d < 2) {
        return Err(GeometryError::invalid("grid", format!("dimensions {dims:?}: each must be at least 2")));
    }
    let n = dims.iter().try_fold(1usize, |acc, &d| acc.checked_mul(d));
    if n != Some(values.len()) {
        return Err(GeometryError::invalid(
            "grid",
            format!("dimensions {dims:?} need {n:?} values, got {}", values.len()),
        ));
    }
    if !(bounds.min.is_finite() && bounds.max.is_finite() && bounds.max.cmpgt(bounds.min).all()) {
        return Err(GeometryError::invalid(
            "bounds",
            format!("min {} max {}: must be finite with max > min on every axis", bounds.min, bounds.max),
        ));
    }
    // Chunked: a per-element parallel `position_first` costs more than marching itself.
    const CHUNK: usize = 1 << 16;
    if let Some(c) = values.par_chunks(CHUNK).position_first(|c| c.iter().any(|v| !v.is_finite())) {
        let i = c * CHUNK + values[c * CHUNK..].iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(GeometryError::invalid("grid", format!("value {i} is not finite ({})", values[i])));
    }
    Ok(())
}

/// [`marching_cubes`] with an explicit slab thickness (tests check the output does not depend on it).
pub(crate) fn marching_cubes_slabs(
    values: &[f32],
    dims: [usize; 3],
    bounds: Aabb,
    level: f32,
    slab: usize,
) -> Result<Mesh> {
    check_grid(values, dims, &bounds)?;
    if !level.is_finite() {
        return Err(GeometryError::invalid("level", format!("{level} is not finite")));
    }
    let table = CaseTable::get();
    let [nx, ny, nz] = dims;
    let coord = |axis: usize, n: usize| -> Vec<f32> {
        let (lo, hi) = (bounds.min[axis], bounds.max[axis]);
        (0..n).map(|i| if i + 1 == n { hi } else { lo + (hi - lo) * (i as f32 / (n - 1) as f32) }).collect()
    };
    let grid = Grid { values, ny, nz, level, xs: coord(0, nx), ys: coord(1, ny), zs: coord(2, nz) };
    let cells_x = nx - 1;
    let slab = slab.max(1);
    let n_slabs = cells_x.div_ceil(slab);
    let mut parts: Vec<SlabOut> = (0..n_slabs)
        .into_par_iter()
        .map(|s| grid.slab(table, s * slab, ((s + 1) * slab).min(cells_x)))
        .collect();

    // Stitch: slab k > 0 re-created the vertices of its first slice, which slab k - 1 created as
    // its last block of vertices in the same order; map them there and drop the copies.
    let mut bases = Vec::with_capacity(n_slabs);
    let mut kept = Vec::with_capacity(n_slabs);
    let mut total = 0u32;
    for (k, p) in parts.iter().enumerate() {
        let drop = if k == 0 { 0 } else { p.first_block };
        bases.push(total);
        kept.push(drop);
        total += (p.vertices.len() - drop) as u32;
    }
    let prev_last: Vec<u32> = (0..n_slabs)
        .map(|k| if k == 0 { 0 } else { bases[k - 1] + (parts[k - 1].last_start - kept[k - 1]) as u32 })
        .collect();
    parts.par_iter_mut().enumerate().for_each(|(k, p)| {
        let (base, drop, prev) = (bases[k], kept[k] as u32, prev_last[k]);
        for f in &mut p.faces {
            for i in f.iter_mut() {
                *i = if *i < drop { prev + *i } else { base + *i - drop };
            }
        }
    });
    let n_faces = parts.iter().map(|p| p.faces.len()).sum();
    let mut vertices = Vec::with_capacity(total as usize);
    let mut faces = Vec::with_capacity(n_faces);
    for (k, p) in parts.iter().enumerate() {
        vertices.extend_from_slice(&p.vertices[kept[k]..]);
        faces.extend_from_slice(&p.faces);
    }
    Ok(Mesh { vertices, faces })
}

struct Grid<'a> {
    values: &'a [f32],
    ny: usize,
    nz: usize,
    level: f32,
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
}

struct SlabOut {
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    /// Number of vertices on the slab's first x-slice (created first, in raster order).
    first_block: usize,
    /// Index of the first vertex of the slab's last x-slice (created in the same order as the
    /// next slab's first block).
    last_start: usize,
}

/// Per-slice working data: inside flags, square codes and edge-vertex indices.
struct SliceData {
    /// `value > level` per sample, index `iy * nz + iz`.
    inside: Vec<u8>,
    /// Per yz-square (lower corner `iy * nz + iz`): inside bits of its four samples, bit
    /// `(cy << 1) | cz`.
    square: Vec<u8>,
    /// Vertex on the y-edge from each sample (or [`NONE`]).
    y: Vec<u32>,
    /// Vertex on the z-edge from each sample (or [`NONE`]).
    z: Vec<u32>,
}

impl SliceData {
    fn new(n: usize) -> Self {
        Self { inside: vec![0; n], square: vec![0; n], y: vec![NONE; n], z: vec![NONE; n] }
    }
}

impl Grid<'_> {
    #[inline]
    fn slice(&self, x: usize) -> &[f32] {
        let n = self.ny * self.nz;
        &self.values[x * n..(x + 1) * n]
    }

    /// Interpolation parameter of the crossing between values `a` and `b` (one inside, one not).
    #[inline]
    fn t(&self, a: f32, b: f32) -> f32 {
        ((self.level - a) / (b - a)).clamp(0.0, 1.0)
    }

    /// Fills the inside flags and square codes of slice `x` and creates the vertices on its y-
    /// and z-edges, in raster order.
    fn prepare_slice(&self, x: usize, s: &mut SliceData, verts: &mut Vec<Vec3>) {
        let (ny, nz, l) = (self.ny, self.nz, self.level);
        let v = self.slice(x);
        for (f, &val) in s.inside.iter_mut().zip(v) {
            *f = (val > l) as u8;
        }
        let ins = &s.inside;
        for iy in 0..ny - 1 {
            let r = iy * nz;
            let (row0, row1) = (&ins[r..r + nz], &ins[r + nz..r + 2 * nz]);
            let sq = &mut s.square[r..r + nz - 1];
            for (iz, q) in sq.iter_mut().enumerate() {
                *q = row0[iz] | row0[iz + 1] << 1 | row1[iz] << 2 | row1[iz + 1] << 3;
            }
        }
        let px = self.xs[x];
        for iy in 0..ny {
            let r = iy * nz;
            for iz in 0..nz {
                let i = r + iz;
                let a = ins[i];
                s.y[i] = NONE;
                s.z[i] = NONE;
                if iy + 1 < ny && a != ins[i + nz] {
                    let t = self.t(v[i], v[i + nz]);
                    s.y[i] = verts.len() as u32;
                    let y = self.ys[iy] + t * (self.ys[iy + 1] - self.ys[iy]);
                    verts.push(Vec3::new(px, y, self.zs[iz]));
                }
                if iz + 1 < nz && a != ins[i + 1] {
                    let t = self.t(v[i], v[i + 1]);
                    s.z[i] = verts.len() as u32;
                    let z = self.zs[iz] + t * (self.zs[iz + 1] - self.zs[iz]);
                    verts.push(Vec3::new(px, self.ys[iy], z));
                }
            }
        }
    }

    /// Creates the vertices on the x-edges between slices `x` and `x + 1`, in raster order.
    fn x_vertices(&self, x: usize, lo: &SliceData, hi: &SliceData, out: &mut [u32], verts: &mut Vec<Vec3>) {
        let (v0, v1) = (self.slice(x), self.slice(x + 1));
        let (x0, x1) = (self.xs[x], self.xs[x + 1]);
        for iy in 0..self.ny {
            let r = iy * self.nz;
            for iz in 0..self.nz {
                let i = r + iz;
                out[i] = if lo.inside[i] != hi.inside[i] {
                    let t = self.t(v0[i], v1[i]);
                    verts.push(Vec3::new(x0 + t * (x1 - x0), self.ys[iy], self.zs[iz]));
                    (verts.len() - 1) as u32
                } else {
                    NONE
                };
            }
        }
    }

    /// Marches the cell layers `x0..x1` (cells between slices x and x + 1).
    fn slab(&self, table: &CaseTable, x0: usize, x1: usize) -> SlabOut {
        let (ny, nz, l) = (self.ny, self.nz, self.level);
        let n = ny * nz;
        let mut verts = Vec::new();
        let mut faces = Vec::new();
        let mut lo = SliceData::new(n);
        let mut hi = SliceData::new(n);
        let mut xe = vec![NONE; n];
        self.prepare_slice(x0, &mut lo, &mut verts);
        let first_block = verts.len();
        let mut last_start = 0;
        let mut centers: Vec<u32> = Vec::new();
        for x in x0..x1 {
            // The x-edge vertices need both slices' inside flags, but must come before the upper
            // slice's y/z vertices (the stitching relies on that order): flags first.
            for (f, &val) in hi.inside.iter_mut().zip(self.slice(x + 1)) {
                *f = (val > l) as u8;
            }
            self.x_vertices(x, &lo, &hi, &mut xe, &mut verts);
            last_start = verts.len();
            self.prepare_slice(x + 1, &mut hi, &mut verts);
            let (v0, v1) = (self.slice(x), self.slice(x + 1));
            for iy in 0..ny - 1 {
                let r = iy * nz;
                let (sq0, sq1) = (&lo.square[r..r + nz - 1], &hi.square[r..r + nz - 1]);
                for (iz, (&s0, &s1)) in sq0.iter().zip(sq1).enumerate() {
                    // Corner c = (cx << 2) | (cy << 1) | cz.
                    let case = (s0 | s1 << 4) as usize;
                    if case == 0 || case == 255 {
                        continue;
                    }
                    let i = r + iz;
                    let mut connect = 0usize;
                    let amb = table.ambiguous[case];
                    if amb != 0 {
                        let f = [
                            v0[i],
                            v0[i + 1],
                            v0[i + nz],
                            v0[i + nz + 1],
                            v1[i],
                            v1[i + 1],
                            v1[i + nz],
                            v1[i + nz + 1],
                        ];
                        for (face, corners) in FACE_CORNERS.iter().enumerate() {
                            if amb & (1 << face) != 0 {
                                let [a, b, c, d] = corners.map(|c| f[c as usize] - l);
                                // (a, c) and (b, d) are the diagonals; one pair is inside.
                                let (pin, pout) = if a > 0.0 { (a * c, b * d) } else { (b * d, a * c) };
                                if pin > pout {
                                    connect |= 1 << face;
                                }
                            }
                        }
                    }
                    let edge_vertex = |e: u8| -> u32 {
                        let e = e as usize;
                        match e >> 2 {
                            0 => xe[i + (e >> 1 & 1) * nz + (e & 1)],
                            1 => {
                                let s = if e & 2 != 0 { &hi } else { &lo };
                                s.y[i + (e & 1)]
                            }
                            _ => {
                                let s = if e & 2 != 0 { &hi } else { &lo };
                                s.z[i + (e & 1) * nz]
                            }
                        }
                    };
                    let entry = case * 64 + connect;
                    let loops = table.center_loops(entry);
                    if loops.is_empty() {
                        for tri in table.triangles(entry) {
                            faces.push(tri.map(edge_vertex));
                        }
                    } else {
                        // Loops that no fan over their own vertices can triangulate without a
                        // diagonal on a cube face get a vertex at their centroid (rare).
                        centers.clear();
                        for lp in loops {
                            let sum: Vec3 = lp.iter().map(|&e| verts[edge_vertex(e) as usize]).sum();
                            centers.push(verts.len() as u32);
                            verts.push(sum / lp.len() as f32);
                        }
                        for tri in table.triangles(entry) {
                            faces.push(
                                tri.map(|e| if e < 12 { edge_vertex(e) } else { centers[(e - 12) as usize] }),
                            );
                        }
                    }
                }
            }
            std::mem::swap(&mut lo, &mut hi);
        }
        debug_assert!(faces.iter().flatten().all(|&v| v != NONE));
        SlabOut { vertices: verts, faces, first_block, last_start }
    }
}

/// Cube edges as corner pairs, corner `c = (cx << 2) | (cy << 1) | cz`. Edges 0..4 run along x
/// (index `(cy << 1) | cz`), 4..8 along y (`(cx << 1) | cz`), 8..12 along z (`(cx << 1) | cy`).
pub(crate) const EDGE_CORNERS: [[u8; 2]; 12] =
    [[0, 4], [1, 5], [2, 6], [3, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 1], [2, 3], [4, 5], [6, 7]];

/// The four corners of each cube face in counter-clockwise order seen from outside the cube.
/// Faces: -x, +x, -y, +y, -z, +z.
pub(crate) const FACE_CORNERS: [[u8; 4]; 6] = face_corners();

const fn face_corners() -> [[u8; 4]; 6] {
    let mut out = [[0u8; 4]; 6];
    let mut f = 0;
    while f < 6 {
        let (axis, side) = (f / 2, f % 2);
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        // (u, v) = (0,0), (1,0), (1,1), (0,1) is counter-clockwise seen from +axis.
        let square = [[0, 0], [1, 0], [1, 1], [0, 1]];
        let mut k = 0;
        while k < 4 {
            let [su, sv] = if side == 1 { square[k] } else { square[(4 - k) % 4] };
            let mut bits = [0usize; 3];
            bits[axis] = side;
            bits[u] = su;
            bits[v] = sv;
            out[f][k] = ((bits[0] << 2) | (bits[1] << 1) | bits[2]) as u8;
            k += 1;
        }
        f += 1;
    }
    out
}

/// The cube edge joining corners `a` and `b` (adjacent).
const fn edge_of(a: u8, b: u8) -> u8 {
    let mut e = 0;
    while e < 12 {
        let [p, q] = EDGE_CORNERS[e];
        if (p == a && q == b) || (p == b && q == a) {
            return e as u8;
        }
        e += 1;
    }
    panic!("corners are not adjacent");
}

/// The generated case table: for each of the 256 inside/outside corner patterns and each choice
/// of connection on its ambiguous faces, the triangles as cube-edge triples (codes 0..12 are
/// cube edges, `12 + m` the centroid vertex of the entry's m-th centred loop).
pub(crate) struct CaseTable {
    /// Triangles, flattened, for entry `case * 64 + connect`.
    tris: Vec<[u8; 3]>,
    /// Start of each entry in `tris` (length 256 * 64 + 1).
    start: Vec<u32>,
    /// Per entry, the loops (as cube edges) that get a centroid vertex.
    centers: Vec<Vec<Vec<u8>>>,
    /// Bit mask of ambiguous faces per case.
    pub(crate) ambiguous: [u8; 256],
}

impl CaseTable {
    /// The table, generated on first use (a few milliseconds).
    pub(crate) fn get() -> &'static CaseTable {
        static TABLE: OnceLock<CaseTable> = OnceLock::new();
        TABLE.get_or_init(CaseTable::generate)
    }

    /// Triangles of entry `case * 64 + connect`.
    #[inline]
    pub(crate) fn triangles(&self, entry: usize) -> &[[u8; 3]] {
        &self.tris[self.start[entry] as usize..self.start[entry + 1] as usize]
    }

    /// Loops of entry `case * 64 + connect` that are fanned around a centroid vertex.
    #[inline]
    pub(crate) fn center_loops(&self, entry: usize) -> &[Vec<u8>] {
        &self.centers[entry]
    }

    fn generate() -> Self {
        let mut tris = Vec::new();
        let mut start = Vec::with_capacity(256 * 64 + 1);
        let mut centers = Vec::with_capacity(256 * 64);
        let mut ambiguous = [0u8; 256];
        for (case, amb) in ambiguous.iter_mut().enumerate() {
            let inside = |c: u8| case >> c & 1 == 1;
            for (f, q) in FACE_CORNERS.iter().enumerate() {
                if inside(q[0]) == inside(q[2])
                    && inside(q[1]) == inside(q[3])
                    && inside(q[0]) != inside(q[1])
                {
                    *amb |= 1 << f;
                }
            }
            for connect in 0..64usize {
                start.push(tris.len() as u32);
                let (t, c) = Self::case_triangles(case, connect);
                tris.extend(t);
                centers.push(c);
            }
        }
        start.push(tris.len() as u32);
        Self { tris, start, centers, ambiguous }
    }

    /// Triangles of one case: chain the faces' oriented segments into loops and fan them.
    ///
    /// A diagonal of a fan must not join two vertices on one cube face (other than a segment of
    /// that face): the neighbouring cube sharing the face could use the same pair and the edge
    /// would be in four triangles. Such pairs only occur on faces with four crossings. A loop gets
    /// a fan from the first apex without such a diagonal, or else a centroid vertex.
    fn case_triangles(case: usize, connect: usize) -> (Vec<[u8; 3]>, Vec<Vec<u8>>) {
        // Faces each edge lies on, as a bit mask.
        let mut on_face = [0u8; 12];
        for (e, [a, b]) in EDGE_CORNERS.iter().enumerate() {
            for (f, q) in FACE_CORNERS.iter().enumerate() {
                if q.contains(a) && q.contains(b) {
                    on_face[e] |= 1 << f;
                }
            }
        }
        let inside = |c: u8| case >> c & 1 == 1;
        // next[e] = the edge the surface boundary goes to from edge e (on the face where the
        // walk counter-clockwise from outside enters the inside region at e).
        let mut next = [u8::MAX; 12];
        for (f, q) in FACE_CORNERS.iter().enumerate() {
            let crossings: Vec<usize> = (0..4).filter(|&i| inside(q[i]) != inside(q[(i + 1) % 4])).collect();
            for (k, &i) in crossings.iter().enumerate() {
                let entry = !inside(q[i]) && inside(q[(i + 1) % 4]);
                if !entry {
                    continue;
                }
                let m = crossings.len();
                // With two crossings both rules pick the only exit. With four, following the
                // face counter-clockwise, the next crossing cuts the inside corner off (inside
                // corners separate); the previous one keeps the inside band connected.
                let j =
                    if connect >> f & 1 == 1 { crossings[(k + m - 1) % m] } else { crossings[(k + 1) % m] };
                let e_in = edge_of(q[i], q[(i + 1) % 4]);
                let e_out = edge_of(q[j], q[(j + 1) % 4]);
                next[e_in as usize] = e_out;
            }
        }
        let mut out = Vec::new();
        let mut centred = Vec::new();
        let mut seen = [false; 12];
        for s in 0..12 {
            if next[s] == u8::MAX || seen[s] {
                continue;
            }
            let mut lp = Vec::new();
            let mut e = s;
            while !seen[e] {
                seen[e] = true;
                lp.push(e as u8);
                e = next[e] as usize;
            }
            debug_assert_eq!(e, s, "segments must close into loops");
            // Loop order gives outward normals for a fan (p_k, p_i, p_{i+1}) (checked by tests).
            let n = lp.len();
            let apex = (0..n).find(|&k| {
                (2..n - 1).all(|d| on_face[lp[k] as usize] & on_face[lp[(k + d) % n] as usize] == 0)
            });
            match apex {
                Some(k) => {
                    for d in 1..n - 1 {
                        out.push([lp[k], lp[(k + d) % n], lp[(k + d + 1) % n]]);
                    }
                }
                None => {
                    let c = 12 + centred.len() as u8;
                    for i in 0..n {
                        out.push([c, lp[i], lp[(i + 1) % n]]);
                    }
                    centred.push(lp);
                }
            }
        }
        (out, centred)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Each undirected edge used by exactly two faces, once in each direction; no degenerate
    /// index triples.
    fn assert_watertight(m: &Mesh) {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for f in &m.faces {
            assert!(f[0] != f[1] && f[1] != f[2] && f[0] != f[2], "repeated index in {f:?}");
            for k in 0..3 {
                *directed.entry((f[k], f[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "directed edge {a}->{b} used {n} times");
            assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}->{b} has no opposite");
        }
    }

    /// Signed volume of each edge-connected shell.
    fn shell_volumes(m: &Mesh) -> Vec<f64> {
        let mut parent: Vec<usize> = (0..m.vertices.len()).collect();
        fn root(p: &mut [usize], mut i: usize) -> usize {
            while p[i] != i {
                p[i] = p[p[i]];
                i = p[i];
            }
            i
        }
        for f in &m.faces {
            for k in 1..3 {
                let (a, b) = (root(&mut parent, f[0] as usize), root(&mut parent, f[k] as usize));
                parent[a] = b;
            }
        }
        let mut vols: HashMap<usize, f64> = HashMap::new();
        for (fi, f) in m.faces.iter().enumerate() {
            let [a, b, c] = m.triangle(fi).map(crate::math::to_f64);
            *vols.entry(root(&mut parent, f[0] as usize)).or_default() += a.dot(b.cross(c)) / 6.0;
        }
        vols.into_values().collect()
    }

    fn cube_bounds() -> Aabb {
        Aabb { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) }
    }

    fn sphere_field(n: usize, r: f32) -> Vec<f32> {
        let c = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
        let mut v = Vec::with_capacity(n * n * n);
        for x in 0..n {
            for y in 0..n {
                for z in 0..n {
                    v.push(r - Vec3::new(c(x), c(y), c(z)).length());
                }
            }
        }
        v
    }

    #[test]
    fn face_corners_are_counter_clockwise_from_outside() {
        let pos = |c: u8| Vec3::new((c >> 2 & 1) as f32, (c >> 1 & 1) as f32, (c & 1) as f32);
        for (f, q) in FACE_CORNERS.iter().enumerate() {
            let [a, b, c, _] = q.map(pos);
            let n = (b - a).cross(c - a);
            let axis = f / 2;
            let mut expect = Vec3::ZERO;
            expect[axis] = if f % 2 == 1 { 1.0 } else { -1.0 };
            assert_eq!(n, expect, "face {f}");
        }
    }

    #[test]
    fn sphere_area_and_volume_within_one_percent() {
        let n = 128;
        let r = 0.8f32;
        let m = marching_cubes(&sphere_field(n, r), [n; 3], cube_bounds(), 0.0).unwrap();
        assert_watertight(&m);
        let area = 4.0 * std::f64::consts::PI * (r as f64).powi(2);
        let volume = 4.0 / 3.0 * std::f64::consts::PI * (r as f64).powi(3);
        let (ea, ev) = (m.area() / area - 1.0, m.signed_volume() / volume - 1.0);
        assert!(ea.abs() < 0.01 && ev.abs() < 0.01, "area error {ea}, volume error {ev}");
        // Every vertex on the sphere to within the chord error of a cell.
        let h = 2.0 / (n - 1) as f32;
        let worst = m.vertices.iter().map(|v| (v.length() - r).abs()).fold(0.0, f32::max);
        assert!(worst < 0.05 * h, "worst radial error {worst}");
    }

    #[test]
    fn all_256_cases_close_and_face_outward() {
        // The case's cube sits in the middle of a 4^3 grid whose other samples are outside, so
        // the surface is closed; every ambiguous-face choice is exercised by random magnitudes.
        let mut rng = crate::rng::seeded(7);
        use rand::RngExt;
        for case in 0..256usize {
            for trial in 0..24 {
                let mut v = vec![-1.0f32; 64];
                for c in 0..8usize {
                    let (cx, cy, cz) = (c >> 2 & 1, c >> 1 & 1, c & 1);
                    let mag: f32 = if trial == 0 { 1.0 } else { rng.random_range(0.05..1.0) };
                    v[((1 + cx) * 4 + 1 + cy) * 4 + 1 + cz] = if case >> c & 1 == 1 { mag } else { -mag };
                }
                let b = Aabb { min: Vec3::ZERO, max: Vec3::splat(3.0) };
                let m = marching_cubes(&v, [4; 3], b, 0.0).unwrap();
                if case == 0 {
                    assert!(m.faces.is_empty());
                    continue;
                }
                assert_watertight(&m);
                // Outward: every connected shell encloses positive volume (shells of one cube
                // never nest, so a flipped shell would show as negative volume).
                for (k, vol) in shell_volumes(&m).iter().enumerate() {
                    assert!(*vol > 0.0, "case {case} trial {trial}: shell {k} volume {vol}");
                }
            }
        }
    }

    #[test]
    fn random_fields_are_watertight_and_slab_independent() {
        use rand::RngExt;
        let mut rng = crate::rng::seeded(3);
        for trial in 0..20 {
            let dims =
                [rng.random_range(3..20usize), rng.random_range(3..12usize), rng.random_range(3..12usize)];
            let n = dims[0] * dims[1] * dims[2];
            // Random values, with the border forced outside so the surface is closed.
            let mut v: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0f32..1.0)).collect();
            for x in 0..dims[0] {
                for y in 0..dims[1] {
                    for z in 0..dims[2] {
                        if x == 0
                            || y == 0
                            || z == 0
                            || x + 1 == dims[0]
                            || y + 1 == dims[1]
                            || z + 1 == dims[2]
                        {
                            v[(x * dims[1] + y) * dims[2] + z] = -0.5;
                        }
                    }
                }
            }
            let level = if trial % 2 == 0 { 0.0 } else { 0.3 };
            let m = marching_cubes_slabs(&v, dims, cube_bounds(), level, 1000).unwrap();
            assert_watertight(&m);
            assert!(m.signed_volume() > 0.0);
            for slab in [1, 2, 3, 8] {
                let m2 = marching_cubes_slabs(&v, dims, cube_bounds(), level, slab).unwrap();
                assert_eq!(m, m2, "slab {slab} differs");
            }
        }
    }

    #[test]
    fn pad_closes_a_field_touching_the_border() {
        // A half-space x < 0.2 (inside) cut by the grid: open without padding, closed with it.
        let n = 9;
        let c = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
        let mut v = Vec::new();
        for x in 0..n {
            for _ in 0..n * n {
                v.push(0.2 - c(x));
            }
        }
        let open = marching_cubes(&v, [n; 3], cube_bounds(), 0.0).unwrap();
        assert!((open.area() - 4.0).abs() < 1e-4, "plane patch area {}", open.area());
        assert!(open.faces.iter().all(|f| {
            let nrm = (open.vertices[f[1] as usize] - open.vertices[f[0] as usize])
                .cross(open.vertices[f[2] as usize] - open.vertices[f[0] as usize]);
            nrm.x > 0.0 && nrm.y.abs() < 1e-6 && nrm.z.abs() < 1e-6
        }));
        let (pv, pd, pb) = pad(&v, [n; 3], cube_bounds(), -10.0).unwrap();
        let closed = marching_cubes(&pv, pd, pb, 0.0).unwrap();
        assert_watertight(&closed);
        assert!(closed.signed_volume() > 0.0);
    }

    #[test]
    fn rejects_bad_input() {
        let b = cube_bounds();
        assert!(marching_cubes(&[0.0; 8], [2, 2, 1], b, 0.0).is_err());
        assert!(marching_cubes(&[0.0; 7], [2, 2, 2], b, 0.0).is_err());
        let mut v = [0.0; 8];
        v[3] = f32::NAN;
        let e = marching_cubes(&v, [2, 2, 2], b, 0.0).unwrap_err();
        assert!(e.to_string().contains("value 3"), "{e}");
        assert!(marching_cubes(&[0.0; 8], [2, 2, 2], b, f32::INFINITY).is_err());
        let flat = Aabb { min: Vec3::ZERO, max: Vec3::new(1.0, 0.0, 1.0) };
        assert!(marching_cubes(&[0.0; 8], [2, 2, 2], flat, 0.0).is_err());
        assert!(marching_cubes(&[-1.0; 8], [2, 2, 2], b, 0.0).unwrap().faces.is_empty());
    }
}
