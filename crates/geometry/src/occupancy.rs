//! Inside/outside labels (occupancy) for arbitrary point sets.
//!
//! # Method: generalized winding number, hierarchical, plus a voxel pre-classification
//!
//! A point `q` is inside when the generalized winding number
//! `w(q) = 1/(4 pi) * sum_t Omega_t(q)` (the signed solid angle of every triangle seen from `q`)
//! exceeds 0.5. For a closed, consistently oriented mesh `w` is exactly 1 inside and 0 outside
//! (an integer per region for nested or overlapping shells); for real meshes (small holes,
//! flipped faces) it degrades gracefully to a value between 0 and 1 instead of flipping whole
//! regions, which is what makes it preferable to ray parity. Ray parity with several rays and a
//! vote was the alternative; it needs several full ray casts per point (slower than one winding
//! evaluation here) and still fails on meshes with holes along the chosen rays, so the winding
//! number was chosen. Measured here (2 shared cores): parry3d's solid point test, a ray-cast
//! parity test, costs about 10 us per point (`notes/rust-stack.md`), i.e. ~1 s CPU for 100k
//! points, against ~0.1 s for the hierarchical winding number alone and a few hundredths with
//! the grid below (see `benches/occupancy.rs`). On all 58 YCB test objects the labels agree with
//! trimesh (embree rays) and libigl's fast winding number on >= 99.999 % of 100k uniform points
//! (`tests/occupancy_reference.rs`).
//!
//! Evaluation follows Barill et al. 2018 ("Fast winding numbers for soups and clouds"):
//! - A BVH over the triangles (median split, written here because the evaluation needs per-node
//!   aggregates that parry3d's BVH does not expose). Every node stores the area-weighted centroid
//!   `p~`, the radius `r` of the ball around `p~` holding all its triangles, the dipole
//!   `N = sum a_t n_t` and the first-order moment `M = sum a_t n_t (c_t - p~)^T`.
//! - Far field (`|q - p~| > beta r`, `beta` = [`OccupancyOptions::beta`], default 2): the node
//!   contributes its Taylor expansion of order 0 and 1 (dipole and first-order term).
//! - Near field: exact solid angles by the formula of Van Oosterom and Strackee (1983), in f32
//!   with the determinant and dot products formed relative to `q`.
//!
//! On top of it, for meshes that are closed (every edge used as often in one direction as in the
//! other), a voxel grid over the bounding box pre-classifies most points exactly:
//! cells that no triangle touches (conservative triangle-box test) are flood-filled into
//! connected empty regions (6-neighbourhood); the winding number is constant on each such region
//! for a closed mesh, so one evaluation at one cell centre labels all its points. Only points in
//! cells that a triangle touches pay a hierarchical evaluation. Points outside the bounding box
//! are outside without any evaluation (exact for a closed mesh; for an open one `|w| <= 0.5`
//! outside the convex hull, so the label is the same).
//!
//! For open meshes (holes, flipped faces, soups) the grid is not used (the winding number varies
//! inside empty regions): every point inside the bounding box is evaluated. Results are the same
//! labels either way for a closed mesh; the grid only saves time.
//!
//! Accuracy: the far-field error of the winding number at `beta = 2` is up to ~0.07 for points far
//! from the surface (where `w` is near 0 or 1, so labels do not change) and vanishes near it,
//! where the nearby triangles are summed exactly. Points within f32 rounding (~1e-7 of the
//! object size) of the surface may get either label, as with any floating-point test.
//!
//! Points are in the mesh's own frame (whatever unit the mesh uses). Non-finite points are
//! labelled outside (`false`) and get a winding number of NaN.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::{Mat3, Vec3};
use crate::mesh::{Aabb, Mesh};

const INV_4PI: f32 = 1.0 / (4.0 * std::f32::consts::PI);
/// Most triangles in a BVH leaf.
const LEAF_SIZE: usize = 8;
/// Points handled per parallel task (bounds the per-task work, keeps memory flat).
const CHUNK: usize = 2048;
/// Size of the traversal stack (see `fwn`).
const STACK: usize = 64;

/// Tuning knobs of [`Occupancy`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyOptions {
    /// Far-field criterion: a node is approximated when the query is farther than `beta` times
    /// its radius from its centre. Larger is more accurate and slower; Barill et al. use 2.
    pub beta: f32,
    /// Target number of cells of the pre-classification grid (cubic cells, sized so the
    /// bounding box holds about this many); `None` picks `clamp(32 F, 2^15, 2^21)` for `F`
    /// triangles (524,288 for 16k triangles); `Some(0)` disables the grid.
    pub grid_cells: Option<usize>,
}

impl Default for OccupancyOptions {
    fn default() -> Self {
        Self { beta: 2.0, grid_cells: None }
    }
}

#[derive(Clone, Copy, Debug)]
struct Node {
    /// Area-weighted centroid of the node's triangles.
    center: Vec3,
    /// Radius of the ball around `center` that holds every vertex of the node.
    radius: f32,
    /// Sum of area-weighted normals (the dipole), `sum a_t n_t`.
    dipole: Vec3,
    /// First-order moment `sum a_t n_t (c_t - center)^T` (column j = sum a n (c - p)_j).
    moment: Mat3,
    /// Leaf: first triangle; inner: index of the second child (the first is `self + 1`).
    index: u32,
    /// Leaf: triangle count (> 0); inner: 0.
    count: u32,
}

/// Per-cell label of the pre-classification grid.
const TOUCHED: u32 = u32::MAX;

struct Grid {
    origin: Vec3,
    inv_cell: f32,
    dims: [usize; 3],
    /// Component id per cell (TOUCHED for cells a triangle touches).
    cells: Vec<u32>,
    /// Inside label per empty component.
    inside: Vec<bool>,
}

impl Grid {
    #[inline]
    fn cell_of(&self, p: Vec3) -> Option<usize> {
        let g = (p - self.origin) * self.inv_cell;
        if !(g.x >= 0.0 && g.y >= 0.0 && g.z >= 0.0) {
            return None;
        }
        let (i, j, k) = (g.x as usize, g.y as usize, g.z as usize);
        if i >= self.dims[0] || j >= self.dims[1] || k >= self.dims[2] {
            return None;
        }
        Some((i * self.dims[1] + j) * self.dims[2] + k)
    }
}

/// Occupancy (inside/outside) of a triangle mesh, built once and queried many times.
pub struct Occupancy {
    nodes: Vec<Node>,
    /// Triangle corners in leaf order.
    tris: Vec<[Vec3; 3]>,
    bbox: Aabb,
    closed: bool,
    beta2: f32,
    grid: Option<Grid>,
}

impl Occupancy {
    /// Builds the hierarchy (and the grid for closed meshes) with default options.
    pub fn new(mesh: &Mesh) -> Result<Self> {
        Self::with_options(mesh, OccupancyOptions::default())
    }

    /// Builds with explicit options. Fails for a mesh without faces, with non-finite vertices,
    /// out-of-range indices or zero total area, or for a non-positive `beta`.
    pub fn with_options(mesh: &Mesh, options: OccupancyOptions) -> Result<Self> {
        let checked = Mesh::try_new(mesh.vertices.clone(), mesh.faces.clone(), "occupancy mesh")?;
        if !(options.beta.is_finite() && options.beta > 0.0) {
            return Err(GeometryError::invalid("occupancy options", format!("beta {} <= 0", options.beta)));
        }
        let mut tris: Vec<[Vec3; 3]> = (0..checked.faces.len()).map(|f| checked.triangle(f)).collect();
        let total_area: f32 = tris.iter().map(|t| tri_area_vec(t).length()).sum();
        if total_area.is_nan() || total_area <= 0.0 {
            return Err(GeometryError::invalid("occupancy mesh", "all faces are degenerate (zero area)"));
        }
        let bbox = checked.aabb().expect("checked mesh has vertices");
        let nodes = build_bvh(&mut tris);
        let closed = is_closed(&checked);
        let mut occ = Self { nodes, tris, bbox, closed, beta2: options.beta * options.beta, grid: None };
        if closed {
            let res =
                options.grid_cells.unwrap_or_else(|| (32 * checked.faces.len()).clamp(1 << 15, 1 << 21));
            if res > 0 {
                occ.grid = Some(occ.build_grid(res));
            }
        }
        Ok(occ)
    }

    /// Whether the mesh is closed (every edge is used equally often in each direction), so that
    /// the winding number is an integer off the surface and the grid pre-classification applies.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Bounding box of the mesh.
    pub fn bbox(&self) -> Aabb {
        self.bbox
    }

    /// Generalized winding number at `p` (hierarchical approximation: accurate to ~1e-3 away
    /// from the surface). 1 inside and 0 outside a closed outward-oriented mesh; NaN for a
    /// non-finite `p`.
    pub fn winding_number(&self, p: Vec3) -> f32 {
        if !p.is_finite() {
            return f32::NAN;
        }
        self.fwn(p)
    }

    /// Winding numbers of many points (parallel).
    pub fn winding_numbers(&self, points: &[Vec3]) -> Vec<f32> {
        let mut out = vec![0.0; points.len()];
        out.par_chunks_mut(CHUNK)
            .zip(points.par_chunks(CHUNK))
            .for_each(|(o, p)| o.iter_mut().zip(p).for_each(|(o, &p)| *o = self.winding_number(p)));
        out
    }

    /// The exact winding number at `p`, summing every triangle's solid angle in f64 (O(F); for
    /// tests and reference values).
    pub fn winding_number_exact(&self, p: Vec3) -> f64 {
        let q = crate::math::to_f64(p);
        let sum: f64 = self
            .tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|v| crate::math::to_f64(v) - q);
                let (la, lb, lc) = (a.length(), b.length(), c.length());
                let det = a.dot(b.cross(c));
                let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
                2.0 * det.atan2(den)
            })
            .sum();
        sum / (4.0 * std::f64::consts::PI)
    }

    /// Inside labels (`true` = inside) of `points`, in parallel chunks. Non-finite points are
    /// outside.
    pub fn contains(&self, points: &[Vec3]) -> Vec<bool> {
        let mut out = vec![false; points.len()];
        self.contains_into(points, &mut out);
        out
    }

    /// Like [`Occupancy::contains`], writing into `out` (same length as `points`), so that a
    /// caller streaming a huge point set reuses one buffer per chunk.
    ///
    /// # Panics
    /// If `out.len() != points.len()` (a programming error, not bad input).
    pub fn contains_into(&self, points: &[Vec3], out: &mut [bool]) {
        assert_eq!(points.len(), out.len(), "contains_into: output length differs from input");
        out.par_chunks_mut(CHUNK)
            .zip(points.par_chunks(CHUNK))
            .for_each(|(o, p)| o.iter_mut().zip(p).for_each(|(o, &p)| *o = self.contains_point(p)));
    }

    /// Inside label of one point.
    #[inline]
    pub fn contains_point(&self, p: Vec3) -> bool {
        if !p.is_finite() || !self.bbox.contains(p) {
            return false;
        }
        if let Some(g) = &self.grid
            && let Some(c) = g.cell_of(p)
        {
            let id = g.cells[c];
            if id != TOUCHED {
                return g.inside[id as usize];
            }
        }
        self.fwn(p) > 0.5
    }

    /// Hierarchical fast winding number at a finite point.
    fn fwn(&self, q: Vec3) -> f32 {
        // Median splits bound the depth by log2(F / LEAF_SIZE) + 1 <= 32, and the stack never
        // holds more than depth + 1 entries.
        let mut stack = [0u32; STACK];
        let mut top = 1usize;
        let mut far = 0.0f32; // solid angle of far nodes
        let mut near = 0.0f32; // half solid angles of near triangles
        while top > 0 {
            top -= 1;
            let ni = stack[top];
            let node = &self.nodes[ni as usize];
            let d = node.center - q;
            let d2 = d.length_squared();
            if d2 > self.beta2 * node.radius * node.radius {
                // Far field, Taylor expansion of a n . g(x - q), g(y) = y / |y|^3, around the
                // node centre: N . g(d) + M : Dg(d), Dg = I / |d|^3 - 3 d d^T / |d|^5.
                let inv = 1.0 / d2.sqrt();
                let inv3 = inv * inv * inv;
                let inv5 = inv3 * inv * inv;
                let m = &node.moment;
                let tr = m.x_axis.x + m.y_axis.y + m.z_axis.z;
                far += (node.dipole.dot(d) + tr) * inv3 - 3.0 * d.dot(*m * d) * inv5;
            } else if node.count > 0 {
                let first = node.index as usize;
                for t in &self.tris[first..first + node.count as usize] {
                    near += half_solid_angle(t, q);
                }
            } else {
                debug_assert!(top + 2 <= STACK);
                stack[top] = ni + 1;
                stack[top + 1] = node.index;
                top += 2;
            }
        }
        (far + 2.0 * near) * INV_4PI
    }

    /// The pre-classification grid: about `target` cubic cells over the box. Cells are sized
    /// by volume, not by the longest side, so that thin objects get thin-enough cells.
    fn build_grid(&self, target: usize) -> Grid {
        let ext = self.bbox.extent();
        let longest = ext.max_element();
        // Flat boxes count at least 1/64 of the longest side in each direction.
        let padded = ext.max(Vec3::splat(longest / 64.0));
        let cell = ((padded.x * padded.y * padded.z) / target as f32).cbrt().max(longest / 1024.0);
        // A margin of one cell on each side so that the region outside the mesh is connected.
        let origin = self.bbox.min - Vec3::splat(cell);
        let dims = [0, 1, 2].map(|a| ((ext[a] / cell).ceil() as usize).max(1) + 2);
        let (ny, nz) = (dims[1], dims[2]);
        let mut cells = vec![0u32; dims[0] * ny * nz];
        let inv_cell = 1.0 / cell;
        // Conservative triangle-box test: cells of the triangle's box, kept when the triangle's
        // plane passes within the (slightly enlarged) cell. Superset of the true overlaps.
        // The margin also covers the f32 rounding of coordinates at the mesh's magnitude: for a
        // small mesh far from the origin (1 mm sides at 10 m) cell centres and corners carry
        // absolute errors far above 1e-3 of a cell, a face on a cell boundary then marked no
        // cell, the outside flood leaked in and interior points were labelled outside.
        let magnitude = self.bbox.min.abs().max(self.bbox.max.abs()).max_element();
        let eps = cell * 1e-3 + 8.0 * f32::EPSILON * (magnitude + cell);
        let half = Vec3::splat(0.5 * cell + eps);
        for t in &self.tris {
            let lo = t[0].min(t[1]).min(t[2]) - Vec3::splat(eps);
            let hi = t[0].max(t[1]).max(t[2]) + Vec3::splat(eps);
            let to_idx = |v: Vec3, a: usize| {
                (((v[a] - origin[a]) * inv_cell).floor().max(0.0) as usize).min(dims[a] - 1)
            };
            let n = (t[1] - t[0]).cross(t[2] - t[0]);
            let reach = n.abs().dot(half);
            for i in to_idx(lo, 0)..=to_idx(hi, 0) {
                for j in to_idx(lo, 1)..=to_idx(hi, 1) {
                    for k in to_idx(lo, 2)..=to_idx(hi, 2) {
                        let c = origin + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * cell;
                        if n.dot(c - t[0]).abs() <= reach {
                            cells[(i * ny + j) * nz + k] = TOUCHED;
                        }
                    }
                }
            }
        }
        // Flood fill empty cells into components (ids 0.., stored +1 during the fill).
        let mut inside = Vec::new();
        let mut queue = Vec::new();
        let mut next_id = 0u32;
        const UNSEEN: u32 = 0;
        for seed in 0..cells.len() {
            if cells[seed] != UNSEEN {
                continue;
            }
            next_id += 1;
            cells[seed] = next_id;
            queue.clear();
            queue.push(seed);
            while let Some(c) = queue.pop() {
                let (i, j, k) = (c / (ny * nz), (c / nz) % ny, c % nz);
                let mut visit = |nc: usize| {
                    if cells[nc] == UNSEEN {
                        cells[nc] = next_id;
                        queue.push(nc);
                    }
                };
                if i > 0 {
                    visit(c - ny * nz);
                }
                if i + 1 < dims[0] {
                    visit(c + ny * nz);
                }
                if j > 0 {
                    visit(c - nz);
                }
                if j + 1 < ny {
                    visit(c + nz);
                }
                if k > 0 {
                    visit(c - 1);
                }
                if k + 1 < nz {
                    visit(c + 1);
                }
            }
            let (i, j, k) = (seed / (ny * nz), (seed / nz) % ny, seed % nz);
            let centre = origin + (Vec3::new(i as f32, j as f32, k as f32) + 0.5) * cell;
            // The centre is at least half a cell from every triangle: the approximation is
            // accurate there, and the closed mesh makes w an integer.
            let w = self.fwn(centre);
            if (w - w.round()).abs() > 0.1 {
                tracing::warn!(w, "occupancy grid: winding number of an empty region is not near an integer");
            }
            inside.push(w > 0.5);
        }
        for c in &mut cells {
            if *c != TOUCHED {
                *c -= 1;
            }
        }
        Grid { origin, inv_cell, dims, cells, inside }
    }
}

/// Half the signed solid angle of triangle `t` seen from `q` (Van Oosterom & Strackee:
/// `tan(Omega / 2) = det[a b c] / (|a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|)`), positive when
/// `q` lies behind the counter-clockwise triangle.
#[inline]
fn half_solid_angle(t: &[Vec3; 3], q: Vec3) -> f32 {
    let a = t[0] - q;
    let b = t[1] - q;
    let c = t[2] - q;
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    det.atan2(den)
}

/// Area vector (area times unit normal) of a triangle.
#[inline]
fn tri_area_vec(t: &[Vec3; 3]) -> Vec3 {
    0.5 * (t[1] - t[0]).cross(t[2] - t[0])
}

/// Whether every undirected edge is used as often in one direction as in the other (the mesh is
/// a closed 2-cycle, so its winding number is integer off the surface).
fn is_closed(mesh: &Mesh) -> bool {
    let mut count: HashMap<(u32, u32), i32> = HashMap::with_capacity(mesh.faces.len() * 3 / 2);
    for f in &mesh.faces {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            if a == b {
                continue;
            }
            let (key, s) = if a < b { ((a, b), 1) } else { ((b, a), -1) };
            *count.entry(key).or_insert(0) += s;
        }
    }
    count.values().all(|&c| c == 0)
}

/// Builds the BVH over `tris`, reordering them into leaf order. Median split on the longest axis
/// of the centroid box; nodes in depth-first order (first child right after its parent).
fn build_bvh(tris: &mut [[Vec3; 3]]) -> Vec<Node> {
    let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_SIZE + 2);
    build_rec(tris, 0, &mut nodes);
    nodes
}

fn build_rec(tris: &mut [[Vec3; 3]], offset: usize, nodes: &mut Vec<Node>) -> usize {
    let me = nodes.len();
    // Aggregates of the node.
    let mut area = 0.0f32;
    let mut weighted = Vec3::ZERO;
    let mut dipole = Vec3::ZERO;
    let mut cmin = Vec3::splat(f32::INFINITY);
    let mut cmax = Vec3::splat(f32::NEG_INFINITY);
    for t in tris.iter() {
        let av = tri_area_vec(t);
        let a = av.length();
        let c = (t[0] + t[1] + t[2]) / 3.0;
        area += a;
        weighted += a * c;
        dipole += av;
        cmin = cmin.min(c);
        cmax = cmax.max(c);
    }
    let center = if area > 0.0 { weighted / area } else { 0.5 * (cmin + cmax) };
    let mut radius2 = 0.0f32;
    let mut moment = Mat3::ZERO;
    for t in tris.iter() {
        for v in t {
            radius2 = radius2.max((*v - center).length_squared());
        }
        let av = tri_area_vec(t);
        let dc = (t[0] + t[1] + t[2]) / 3.0 - center;
        // Column j = av * dc_j (outer product av dc^T).
        moment += Mat3::from_cols(av * dc.x, av * dc.y, av * dc.z);
    }
    // A hair of slack so rounding never makes a near node look far.
    let radius = radius2.sqrt() * 1.0001;
    nodes.push(Node { center, radius, dipole, moment, index: offset as u32, count: tris.len() as u32 });
    if tris.len() > LEAF_SIZE {
        let axis = (cmax - cmin).max_position();
        let mid = tris.len() / 2;
        let key = |t: &[Vec3; 3]| t[0][axis] + t[1][axis] + t[2][axis];
        tris.select_nth_unstable_by(mid, |a, b| key(a).total_cmp(&key(b)));
        let (left, right) = tris.split_at_mut(mid);
        build_rec(left, offset, nodes);
        let second = build_rec(right, offset + mid, nodes);
        nodes[me].index = second as u32;
        nodes[me].count = 0;
    }
    me
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat4;
    use crate::primitives;
    use rand::RngExt;

    fn random_points(n: usize, half: f32, seed: u64) -> Vec<Vec3> {
        let mut rng = crate::rng::seeded(seed);
        (0..n)
            .map(|_| {
                Vec3::new(
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                    rng.random_range(-half..half),
                )
            })
            .collect()
    }

    #[test]
    fn fast_winding_number_matches_exact_sum() {
        let s = primitives::icosphere(0.5, 4);
        let occ = Occupancy::new(&s).unwrap();
        let points = random_points(2000, 0.8, 1);
        let exact: Vec<f64> = points.iter().map(|&p| occ.winding_number_exact(p)).collect();
        let errors = |occ: &Occupancy| {
            let e: Vec<f64> =
                points.iter().zip(&exact).map(|(&p, e)| (occ.winding_number(p) as f64 - e).abs()).collect();
            (e.iter().cloned().fold(0.0, f64::max), e.iter().sum::<f64>() / e.len() as f64)
        };
        // Measured: worst 0.072, mean 0.005 at beta 2 (the worst near the centre, far from the
        // surface, where labels cannot flip); both shrink as beta grows.
        let (worst, mean) = errors(&occ);
        assert!(worst < 0.1 && mean < 0.008, "beta 2: worst {worst}, mean {mean}");
        let tight = Occupancy::with_options(&s, OccupancyOptions { beta: 5.0, grid_cells: None }).unwrap();
        let (worst5, mean5) = errors(&tight);
        assert!(worst5 < 0.25 * worst && mean5 < 0.25 * mean, "beta 5: worst {worst5}, mean {mean5}");
        let labels_agree =
            points.iter().zip(&exact).filter(|(p, e)| (occ.winding_number(**p) > 0.5) == (**e > 0.5));
        assert_eq!(labels_agree.count(), points.len());
        assert!((occ.winding_number_exact(Vec3::ZERO) - 1.0).abs() < 1e-9);
        assert!(occ.winding_number_exact(Vec3::splat(2.0)).abs() < 1e-9);
    }

    #[test]
    fn sphere_points_at_known_distances() {
        let r = 0.5;
        let s = primitives::icosphere(r, 5);
        assert!(is_closed(&s));
        let occ = Occupancy::new(&s).unwrap();
        assert!(occ.is_closed());
        // The icosphere's faces lie inside the true sphere by at most r (1 - cos(edge/2)) ~ 6e-5.
        let dirs = random_points(3000, 1.0, 2)
            .into_iter()
            .filter(|d| d.length() > 0.1)
            .map(|d| d.normalize())
            .collect::<Vec<_>>();
        for rho in [0.0, 0.1, 0.3, 0.45, 0.49, 0.499] {
            let pts: Vec<Vec3> = dirs.iter().map(|d| *d * rho).collect();
            assert!(occ.contains(&pts).iter().all(|&b| b), "radius {rho}: not all inside");
        }
        for rho in [0.501, 0.51, 0.6, 1.0, 5.0] {
            let pts: Vec<Vec3> = dirs.iter().map(|d| *d * rho).collect();
            assert!(occ.contains(&pts).iter().all(|&b| !b), "radius {rho}: not all outside");
        }
    }

    #[test]
    fn cube_grid_and_plain_agree_with_analytic() {
        let m = primitives::cuboid(Vec3::new(1.0, 0.6, 0.4))
            .transformed(&Mat4::from_translation(Vec3::new(0.3, -0.2, 0.1)));
        let with_grid = Occupancy::new(&m).unwrap();
        let plain =
            Occupancy::with_options(&m, OccupancyOptions { grid_cells: Some(0), ..Default::default() })
                .unwrap();
        assert!(with_grid.grid.is_some() && plain.grid.is_none());
        let pts: Vec<Vec3> =
            random_points(20_000, 0.8, 3).into_iter().map(|p| p + Vec3::new(0.3, -0.2, 0.1)).collect();
        let lab_g = with_grid.contains(&pts);
        let lab_p = plain.contains(&pts);
        let mut checked = 0;
        for ((p, g), pl) in pts.iter().zip(&lab_g).zip(&lab_p) {
            let l = (*p - Vec3::new(0.3, -0.2, 0.1)).abs() - Vec3::new(0.5, 0.3, 0.2);
            let margin = l.max_element();
            if margin.abs() > 1e-4 {
                checked += 1;
                assert_eq!(*g, margin < 0.0, "grid label wrong at {p}");
                assert_eq!(*pl, margin < 0.0, "plain label wrong at {p}");
            }
        }
        assert!(checked > 19_000);
        let inside = lab_g.iter().filter(|&&b| b).count() as f64 / pts.len() as f64;
        assert!((inside - 0.24 / 1.6f64.powi(3)).abs() < 0.01, "inside fraction {inside}");
    }

    #[test]
    fn flipped_faces_and_mixed_orientation() {
        // A sphere with every face flipped reads w = -1 inside: nothing is inside, as for trimesh.
        let mut s = primitives::icosphere(0.5, 3);
        s.flip();
        let occ = Occupancy::new(&s).unwrap();
        assert!((occ.winding_number_exact(Vec3::ZERO) + 1.0).abs() < 1e-6);
        assert!((occ.winding_number(Vec3::ZERO) + 1.0).abs() < 0.1);
        assert!(!occ.contains_point(Vec3::ZERO));
        // Flip 5 % of the faces of a sphere: open as a 2-cycle, but the centre region keeps w
        // near 1 - 2 * 0.05 (the flipped faces' share of the solid angle) and the outside near 0.
        let mut s = primitives::icosphere(0.5, 4);
        for (i, f) in s.faces.iter_mut().enumerate() {
            if i % 20 == 0 {
                f.swap(1, 2);
            }
        }
        let occ = Occupancy::new(&s).unwrap();
        assert!(!occ.is_closed());
        let w = occ.winding_number(Vec3::ZERO) as f64;
        let exact = occ.winding_number_exact(Vec3::ZERO);
        assert!((0.85..0.97).contains(&exact) && (w - exact).abs() < 0.08, "w at centre {w} vs {exact}");
        let pts: Vec<Vec3> = random_points(5000, 0.7, 4);
        let lab = occ.contains(&pts);
        for (p, l) in pts.iter().zip(lab) {
            if (p.length() - 0.5).abs() > 0.05 {
                assert_eq!(l, p.length() < 0.5, "{p}");
            }
        }
    }

    #[test]
    fn two_disjoint_shells_and_nesting() {
        let mut m = primitives::icosphere(0.3, 3);
        m.transform(&Mat4::from_translation(Vec3::new(-0.5, 0.0, 0.0)));
        m.append(&primitives::cuboid(Vec3::splat(0.4)).transformed(&Mat4::from_translation(Vec3::X * 0.5)));
        let occ = Occupancy::new(&m).unwrap();
        assert!(occ.is_closed());
        let q = [
            Vec3::new(-0.5, 0.0, 0.0),
            Vec3::new(-0.5, 0.25, 0.0),
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::new(0.69, 0.19, -0.19),
            Vec3::ZERO,
            Vec3::new(-0.5, 0.32, 0.0),
            Vec3::new(0.71, 0.0, 0.0),
            Vec3::new(0.5, 0.0, 0.25),
        ];
        assert_eq!(occ.contains(&q), vec![true, true, true, true, false, false, false, false]);
        // A hollow ball: an inner, inverted shell carves a cavity (w = 0 inside it).
        let mut hollow = primitives::icosphere(0.5, 3);
        let mut inner = primitives::icosphere(0.25, 3);
        inner.flip();
        hollow.append(&inner);
        let occ = Occupancy::new(&hollow).unwrap();
        let q = [Vec3::ZERO, Vec3::new(0.2, 0.0, 0.0), Vec3::new(0.0, 0.35, 0.0), Vec3::new(0.0, 0.0, -0.45)];
        assert_eq!(occ.contains(&q), vec![false, false, true, true]);
    }

    #[test]
    fn small_hole_keeps_labels() {
        // Remove the faces of a small cap (about 1 % of the area) of a sphere.
        let s = primitives::icosphere(0.5, 4);
        let faces: Vec<[u32; 3]> = s
            .faces
            .iter()
            .copied()
            .filter(|f| {
                let c = f.iter().map(|&i| s.vertices[i as usize]).sum::<Vec3>() / 3.0;
                c.z < 0.49
            })
            .collect();
        assert!(faces.len() < s.faces.len());
        let holed = Mesh { vertices: s.vertices.clone(), faces };
        let occ = Occupancy::new(&holed).unwrap();
        assert!(!occ.is_closed());
        let pts = random_points(5000, 0.7, 5);
        let lab = occ.contains(&pts);
        let mut wrong = 0;
        for (p, l) in pts.iter().zip(lab) {
            if (p.length() - 0.5).abs() > 0.02 && l != (p.length() < 0.5) {
                wrong += 1;
            }
        }
        assert_eq!(wrong, 0);
        // Right under the hole the winding number is well below 1 yet the centre is inside.
        assert!(occ.winding_number(Vec3::new(0.0, 0.0, 0.48)) < 0.9);
        assert!(occ.contains_point(Vec3::ZERO));
    }

    #[test]
    fn far_and_non_finite_points() {
        let occ = Occupancy::new(&primitives::icosphere(1.0, 2)).unwrap();
        let far: Vec<Vec3> =
            random_points(1000, 1.0, 6).into_iter().map(|p| p * 1e6 + Vec3::X * 1e7).collect();
        assert!(occ.contains(&far).iter().all(|&b| !b));
        assert!(occ.winding_number(Vec3::splat(1e6)).abs() < 1e-6);
        assert!(!occ.contains_point(Vec3::new(f32::NAN, 0.0, 0.0)));
        assert!(occ.winding_number(Vec3::new(0.0, f32::INFINITY, 0.0)).is_nan());
        assert!(occ.contains(&[]).is_empty());
    }

    #[test]
    fn rejects_bad_meshes() {
        let v = vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(Occupancy::new(&Mesh { vertices: v.clone(), faces: vec![[0, 1, 2]] }).is_err());
        assert!(Occupancy::new(&Mesh { vertices: v.clone(), faces: vec![] }).is_err());
        assert!(Occupancy::new(&Mesh { vertices: v, faces: vec![[0, 1, 5]] }).is_err());
        let opts = OccupancyOptions { beta: 0.0, ..Default::default() };
        assert!(Occupancy::with_options(&primitives::cuboid(Vec3::ONE), opts).is_err());
    }

    /// Issue 19, item 3: from about 1e13 the solid angles overflowed f32 and interior points
    /// were labelled outside. Up to [`crate::mesh::MAX_COORDINATE`] the labels of a unit-shaped
    /// cube are those of the small one; past it the mesh is refused instead of mislabelled.
    #[test]
    fn huge_meshes_are_labelled_right_or_refused() {
        let small = primitives::cuboid(Vec3::splat(2.0));
        let points = random_points(4000, 1.5, 7);
        let truth: Vec<bool> = points.iter().map(|p| p.abs().max_element() < 1.0).collect();
        for scale in [1.0f32, 1e3, 1e5, crate::mesh::MAX_COORDINATE] {
            let big = small.transformed(&Mat4::from_scale(Vec3::splat(scale)));
            let occ = Occupancy::new(&big).unwrap();
            let scaled: Vec<Vec3> = points.iter().map(|&p| p * scale).collect();
            let wrong = occ.contains(&scaled).iter().zip(&truth).filter(|(a, b)| a != b).count();
            assert_eq!(wrong, 0, "scale {scale}");
            assert!((occ.winding_number(Vec3::splat(0.3 * scale)) - 1.0).abs() < 1e-3, "scale {scale}");
        }
        // Found by the property test: a 1.4 x 0.15 x 0.12 cm box at 9.75 m had its centre
        // labelled outside by the grid (its faces fell through the triangle-cell test).
        let size = Vec3::new(0.014145116, 0.0015235168, 0.0011585131);
        let centre = Vec3::new(0.0, 9.749363, 0.0);
        let mut far = primitives::cuboid(size);
        far.vertices.iter_mut().for_each(|v| *v += centre);
        let occ = Occupancy::new(&far).unwrap();
        assert!(occ.is_closed());
        let inner: Vec<Vec3> = random_points(500, 0.49, 8).into_iter().map(|p| centre + p * size).collect();
        assert!(occ.contains(&inner).iter().all(|&b| b), "interior of the far box");
        let outer: Vec<Vec3> = random_points(500, 1.5, 9)
            .into_iter()
            .filter(|p| p.abs().max_element() > 0.51)
            .map(|p| centre + p * size)
            .collect();
        assert!(occ.contains(&outer).iter().all(|&b| !b), "outside of the far box");
        for scale in [1e13f32, 1e30] {
            let big = small.transformed(&Mat4::from_scale(Vec3::splat(scale)));
            let e = Occupancy::new(&big).err().expect("refused");
            assert!(matches!(e, GeometryError::CoordinateOutOfRange { .. }), "{e}");
        }
    }
}
