//! A conservative signed-distance grid of the object: the broad phase of the hand's collision
//! queries.
//!
//! Grid nodes around the object (object frame, metres) store the exact signed distance to the
//! surface (negative inside), clamped to `+-band`: a node at `+band` is at least `band` outside,
//! one at `-band` at least `band` inside. The signed distance is 1-Lipschitz, so a node value `v`
//! at `c` bounds the value at any `p`: `v - |p - c| <= sdf(p) <= v + |p - c|`. The eight corners
//! of `p`'s cell give a lower and an upper bound that are *proofs*, never estimates: a link
//! whose lower bound exceeds the touch tolerance is certainly not touching, one whose upper
//! bound is negative certainly penetrates, and only links near the surface need the exact
//! queries of [`crate::collision`] and [`crate::distance`]. Shapes (segments, boxes) are bounded
//! by recursive subdivision: a piece of covering radius `r` around centre `m` has a gap of at
//! least `lo(m) - r`; pieces whose bound is already decisive are not split.
//!
//! Building: only nodes within `band` (plus a cell) of a triangle are queried exactly (a
//! dilation of the triangles' cells finds them); the sign of the other nodes comes from a flood
//! fill from the grid's boundary, checked against the exact signs of their neighbours (a mesh
//! with holes or flipped faces fails the check and gets no grid: every query is then exact).
//!
//! Hand-written: the crates we use give exact distances (parry3d) or sampled grids without
//! error bounds; the planner needs cheap *provable* bounds so that the fast path never changes a
//! collision decision.

use rayon::prelude::*;
use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_geometry::mesh::Mesh;

/// What a bound query proved about a gap (signed distance minus the shape's radius, metres)
/// relative to a cut-off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bound {
    /// The gap is at least this value, which is at least the cut-off.
    Above(f32),
    /// The gap is certainly below the cut-off.
    Below,
    /// Undecided: the shape is within the grid's resolution of the cut-off.
    Unknown,
}

impl Bound {
    /// Combines the bounds of two parts of one link (the gap of the union is the minimum).
    pub fn min(self, other: Bound) -> Bound {
        match (self, other) {
            (Bound::Below, _) | (_, Bound::Below) => Bound::Below,
            (Bound::Unknown, _) | (_, Bound::Unknown) => Bound::Unknown,
            (Bound::Above(a), Bound::Above(b)) => Bound::Above(a.min(b)),
        }
    }
}

/// The signed-distance grid (see the module docs).
pub struct DistanceGrid {
    origin: Vec3,
    h: f32,
    inv_h: f32,
    n: [usize; 3],
    band: f32,
    values: Vec<f32>,
    mesh_min: Vec3,
    mesh_max: Vec3,
}

/// Largest depth of the subdivision stacks (a piece is split in two per level).
const STACK: usize = 64;

impl DistanceGrid {
    /// Builds the grid of `mesh` (object frame). `signed_distance_within(p, max)` is the exact
    /// signed distance of `p` when the surface is within `max` (the object's own query, so that
    /// grid and exact queries agree on the sign). `None` when the mesh is degenerate or the
    /// flood-filled signs contradict the exact ones (open or inconsistently oriented meshes).
    pub fn build(
        mesh: &Mesh,
        signed_distance_within: impl Fn(Vec3, f32) -> Option<f32> + Sync,
    ) -> Option<Self> {
        let b = mesh.aabb()?;
        let extent = b.extent().max_element();
        if !(extent.is_finite() && extent > 0.0) {
            return None;
        }
        // About 48 cells across the object, between 1 and 8 mm.
        let h = (extent / 48.0).clamp(1e-3, 8e-3);
        let band = 3.0 * h;
        let margin = band + 2.0 * h;
        let origin = b.min - Vec3::splat(margin);
        let span = b.extent() + Vec3::splat(2.0 * margin);
        // Counted in f64 before any cast: for a huge mesh the per-axis counts saturate `usize`
        // and their product wrapped to 0 (issue 19: a panic in `par_chunks_mut`).
        let counts = [0, 1, 2].map(|i| (span[i] as f64 / h as f64).ceil() + 1.0);
        if !counts.iter().all(|c| c.is_finite()) || counts.iter().product::<f64>() > 8_000_000.0 {
            return None;
        }
        let n = counts.map(|c| c as usize);
        let total = n[0] * n[1] * n[2];
        let idx = |i: usize, j: usize, k: usize| (k * n[1] + j) * n[0] + i;
        let cell = |p: Vec3| {
            let g = (p - origin) / h;
            [0, 1, 2].map(|a| (g[a].floor().max(0.0) as usize).min(n[a] - 1))
        };
        // Nodes of the cells the triangles' boxes touch, then dilated: every node within `band`
        // of a triangle point x is within band + h (per axis) of a corner of x's cell.
        let mut near = vec![false; total];
        for f in 0..mesh.faces.len() {
            let [p, q, r] = mesh.triangle(f);
            let lo = cell(p.min(q).min(r));
            let hi = cell(p.max(q).max(r));
            for k in lo[2]..=(hi[2] + 1).min(n[2] - 1) {
                for j in lo[1]..=(hi[1] + 1).min(n[1] - 1) {
                    for i in lo[0]..=(hi[0] + 1).min(n[0] - 1) {
                        near[idx(i, j, k)] = true;
                    }
                }
            }
        }
        // A node within `band` of a triangle point x is within band / h nodes (per axis) of a
        // corner of x's cell.
        let reach = (band / h).ceil() as usize;
        for axis in 0..3 {
            near = dilate(&near, n, axis, reach);
        }
        // Exact values of the near nodes; NaN marks "at least band away, sign unknown".
        let mut values = vec![f32::NAN; total];
        values.par_chunks_mut(n[0] * n[1]).enumerate().for_each(|(k, slab)| {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let id = j * n[0] + i;
                    if !near[k * n[0] * n[1] + id] {
                        continue;
                    }
                    let p = origin + Vec3::new(i as f32, j as f32, k as f32) * h;
                    if let Some(d) = signed_distance_within(p, band) {
                        slab[id] = d.clamp(-band, band);
                    }
                }
            }
        });
        // Flood fill of the far nodes from the boundary (6-connected): two adjacent far nodes
        // are h apart and both farther than band > h from the surface, so no surface lies
        // between them; far nodes the fill does not reach are inside.
        let far = |v: f32| v.is_nan() || v.abs() >= band;
        let mut outside = vec![false; total];
        let mut stack = Vec::new();
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let boundary =
                        i == 0 || j == 0 || k == 0 || i == n[0] - 1 || j == n[1] - 1 || k == n[2] - 1;
                    let id = idx(i, j, k);
                    if boundary {
                        if !far(values[id]) || values[id] < 0.0 {
                            return None;
                        }
                        outside[id] = true;
                        stack.push([i, j, k]);
                    }
                }
            }
        }
        while let Some([i, j, k]) = stack.pop() {
            let mut visit = |i: usize, j: usize, k: usize| {
                let id = idx(i, j, k);
                if !outside[id] && far(values[id]) {
                    outside[id] = true;
                    stack.push([i, j, k]);
                }
            };
            if i > 0 {
                visit(i - 1, j, k);
            }
            if i + 1 < n[0] {
                visit(i + 1, j, k);
            }
            if j > 0 {
                visit(i, j - 1, k);
            }
            if j + 1 < n[1] {
                visit(i, j + 1, k);
            }
            if k > 0 {
                visit(i, j, k - 1);
            }
            if k + 1 < n[2] {
                visit(i, j, k + 1);
            }
        }
        // Signs of far nodes, checked: a far node's exact sign (when known) and the sign of each
        // exactly known neighbour must agree with the fill (|sdf| changes by at most h < band).
        for id in 0..total {
            let v = values[id];
            if !far(v) {
                continue;
            }
            let fill = if outside[id] { band } else { -band };
            if !v.is_nan() && v * fill < 0.0 {
                return None;
            }
            values[id] = fill;
        }
        // Far-field bounds from the distance transform of the exactly known nodes E: for a far
        // node x with closest surface point s, the point y on [x, s] at distance t = band -
        // h sqrt(3) from the surface has its cell's corners in E, so
        // |sdf(x)| = t + |x - y| >= band - 2 h sqrt(3) + min_{c in E} |x - c|.
        let known: Vec<bool> = values.iter().map(|v| v.abs() < band).collect();
        let edt = distance_transform(&known, n);
        let slack = band - 2.0 * 3f32.sqrt() * h;
        for (v, e) in values.iter_mut().zip(&edt) {
            if v.abs() >= band {
                *v = v.signum() * band.max(slack + h * e.sqrt());
            }
        }
        for k in 0..n[2] {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    let v = values[idx(i, j, k)];
                    if v.abs() < band || v.is_nan() {
                        continue;
                    }
                    let nbrs = [
                        (i > 0).then(|| idx(i - 1, j, k)),
                        (i + 1 < n[0]).then(|| idx(i + 1, j, k)),
                        (j > 0).then(|| idx(i, j - 1, k)),
                        (j + 1 < n[1]).then(|| idx(i, j + 1, k)),
                        (k > 0).then(|| idx(i, j, k - 1)),
                        (k + 1 < n[2]).then(|| idx(i, j, k + 1)),
                    ];
                    if nbrs.into_iter().flatten().any(|m| values[m] * v < 0.0 && values[m].abs() > 1e-6) {
                        return None;
                    }
                }
            }
        }
        Some(Self { origin, h, inv_h: 1.0 / h, n, band, values, mesh_min: b.min, mesh_max: b.max })
    }

    /// The grid spacing (metres).
    pub fn spacing(&self) -> f32 {
        self.h
    }

    /// Lower and upper bounds of the signed distance at `p` (object frame; the upper bound may
    /// be infinite, the lower one minus infinite deep inside).
    #[inline]
    pub fn point_bounds(&self, p: Vec3) -> (f32, f32) {
        let g = (p - self.origin) * self.inv_h;
        let (nx, ny, nz) = (self.n[0], self.n[1], self.n[2]);
        if !(g.x >= 0.0
            && g.y >= 0.0
            && g.z >= 0.0
            && g.x <= (nx - 1) as f32
            && g.y <= (ny - 1) as f32
            && g.z <= (nz - 1) as f32)
        {
            // Outside the grid, hence outside the mesh's box by more than the margin.
            let d = (self.mesh_min - p).max(p - self.mesh_max).max(Vec3::ZERO).length();
            return (d, f32::INFINITY);
        }
        let i = (g.x as usize).min(nx - 2);
        let j = (g.y as usize).min(ny - 2);
        let k = (g.z as usize).min(nz - 2);
        let f = g - Vec3::new(i as f32, j as f32, k as f32);
        let base = (k * ny + j) * nx + i;
        let (mut lo, mut hi) = (f32::NEG_INFINITY, f32::INFINITY);
        for c in 0..8 {
            let (dx, dy, dz) = (c & 1, (c >> 1) & 1, c >> 2);
            let v = self.values[base + (dz * ny + dy) * nx + dx];
            let off = Vec3::new(f.x - dx as f32, f.y - dy as f32, f.z - dz as f32);
            let d = self.h * off.length();
            if v > -self.band {
                lo = lo.max(v - d);
            }
            if v < self.band {
                hi = hi.min(v + d);
            }
        }
        (lo, hi)
    }

    /// Whether `p` is certainly inside (`Some(true)`), certainly outside (`Some(false)`) or too
    /// close to the surface to tell (`None`).
    #[inline]
    pub fn inside(&self, p: Vec3) -> Option<bool> {
        let (lo, hi) = self.point_bounds(p);
        if lo > 0.0 {
            Some(false)
        } else if hi < 0.0 {
            Some(true)
        } else {
            None
        }
    }

    /// Bounds the gap of the capsule with core `a`-`b` (object frame) and `radius` against
    /// `cut`; pieces are refined until their bound reaches `target` (>= `cut`; a larger target
    /// gives tighter bounds far from the surface at more work) or a relative precision of 25 %.
    pub fn segment_bound(&self, a: Vec3, b: Vec3, radius: f32, cut: f32, target: f32) -> Bound {
        let leaf = 0.5 * self.h;
        let mut stack = [(Vec3::ZERO, Vec3::ZERO); STACK];
        stack[0] = (a, b);
        let mut top = 1;
        let mut best = f32::INFINITY;
        let mut unknown = false;
        while top > 0 {
            top -= 1;
            let (p, q) = stack[top];
            let m = 0.5 * (p + q);
            let hl = 0.5 * (q - p).length();
            let (lo, hi) = self.point_bounds(m);
            if hi - radius < cut {
                return Bound::Below;
            }
            let l = lo - hl - radius;
            if l >= cut && (l >= target || hl <= leaf || hl <= 0.25 * (l + radius)) {
                best = best.min(l);
                continue;
            }
            if hl <= leaf || top + 2 > STACK {
                unknown = true;
                continue;
            }
            stack[top] = (p, m);
            stack[top + 1] = (m, q);
            top += 2;
        }
        if unknown { Bound::Unknown } else { Bound::Above(best) }
    }

    /// Bounds the gap of the solid box with centre/orientation `pose` (object frame) and
    /// `half_extents` against `cut` (see [`DistanceGrid::segment_bound`]).
    pub fn box_bound(&self, pose: &Pose, half_extents: Vec3, cut: f32, target: f32) -> Bound {
        let leaf = 0.5 * self.h;
        let mut stack = [(Vec3::ZERO, Vec3::ZERO); STACK];
        stack[0] = (Vec3::ZERO, half_extents);
        let mut top = 1;
        let mut best = f32::INFINITY;
        let mut unknown = false;
        while top > 0 {
            top -= 1;
            let (c, he) = stack[top];
            let r = he.length();
            let (lo, hi) = self.point_bounds(pose.transform_point(c));
            if hi < cut {
                return Bound::Below;
            }
            let l = lo - r;
            if l >= cut && (l >= target || r <= leaf || r <= 0.25 * l) {
                best = best.min(l);
                continue;
            }
            if r <= leaf || top + 2 > STACK {
                unknown = true;
                continue;
            }
            // Split along the longest axis.
            let axis = if he.x >= he.y && he.x >= he.z {
                0
            } else if he.y >= he.z {
                1
            } else {
                2
            };
            let mut half = he;
            half[axis] *= 0.5;
            let mut off = Vec3::ZERO;
            off[axis] = half[axis];
            stack[top] = (c - off, half);
            stack[top + 1] = (c + off, half);
            top += 2;
        }
        if unknown { Bound::Unknown } else { Bound::Above(best) }
    }

    /// The gap of the capsule with core `a`-`b` (object frame) and `radius`, refined with exact
    /// queries where the grid cannot decide: pieces proven at least `cut` away contribute their
    /// bound (refined towards `target`); pieces of half length `leaf` or less that may be nearer
    /// are measured by `exact(p, q, limit)`, which returns the piece's gap when it is below
    /// `limit`, else any lower bound of at least `limit`, with what it found. Returns a lower
    /// bound of the gap that is the exact piece gap (with its witness) whenever the gap is
    /// below `cut`. With `stop_below`, returns as soon as the gap is proven below `cut` (the
    /// value is then only an upper bound, negative for `cut <= 0` penetration tests).
    #[allow(clippy::too_many_arguments)]
    pub fn segment_gap<T>(
        &self,
        a: Vec3,
        b: Vec3,
        radius: f32,
        cut: f32,
        target: f32,
        leaf: f32,
        stop_below: bool,
        mut exact: impl FnMut(Vec3, Vec3, f32) -> (f32, Option<T>),
    ) -> (f32, Option<T>) {
        let mut stack = [(Vec3::ZERO, Vec3::ZERO); STACK];
        stack[0] = (a, b);
        let mut top = 1;
        let mut best = f32::INFINITY;
        let mut witness = None;
        while top > 0 {
            top -= 1;
            let (p, q) = stack[top];
            let m = 0.5 * (p + q);
            let hl = 0.5 * (q - p).length();
            let (lo, hi) = self.point_bounds(m);
            if stop_below && hi - radius < cut {
                return (hi - radius, None);
            }
            let l = lo - hl - radius;
            if l >= best {
                continue;
            }
            if l >= cut && (l >= target || hl <= leaf || hl <= 0.25 * (l + radius)) {
                best = l;
                witness = None;
                continue;
            }
            if hl <= leaf || top + 2 > STACK {
                let (g, w) = exact(p, q, best.min(cut.max(l)));
                if g < best {
                    best = g;
                    witness = w;
                    if stop_below && g < cut {
                        return (best, witness);
                    }
                }
                continue;
            }
            stack[top] = (p, m);
            stack[top + 1] = (m, q);
            top += 2;
        }
        (best, witness)
    }

    /// [`DistanceGrid::segment_gap`] for the solid box with centre/orientation `pose` (object
    /// frame) and `half_extents`; `exact(piece_pose, piece_half_extents, limit)` measures pieces
    /// of half diagonal `leaf` or less.
    #[allow(clippy::too_many_arguments)]
    pub fn box_gap<T>(
        &self,
        pose: &Pose,
        half_extents: Vec3,
        cut: f32,
        target: f32,
        leaf: f32,
        stop_below: bool,
        mut exact: impl FnMut(&Pose, Vec3, f32) -> (f32, Option<T>),
    ) -> (f32, Option<T>) {
        let mut stack = [(Vec3::ZERO, Vec3::ZERO); STACK];
        stack[0] = (Vec3::ZERO, half_extents);
        let mut top = 1;
        let mut best = f32::INFINITY;
        let mut witness = None;
        while top > 0 {
            top -= 1;
            let (c, he) = stack[top];
            let r = he.length();
            let (lo, hi) = self.point_bounds(pose.transform_point(c));
            if stop_below && hi < cut {
                return (hi, None);
            }
            let l = lo - r;
            if l >= best {
                continue;
            }
            if l >= cut && (l >= target || r <= leaf || r <= 0.25 * l) {
                best = l;
                witness = None;
                continue;
            }
            if r <= leaf || top + 2 > STACK {
                let piece = Pose::from_parts(pose.transform_point(c), pose.rotation);
                let (g, w) = exact(&piece, he, best.min(cut.max(l)));
                if g < best {
                    best = g;
                    witness = w;
                    if stop_below && g < cut {
                        return (best, witness);
                    }
                }
                continue;
            }
            let axis = if he.x >= he.y && he.x >= he.z {
                0
            } else if he.y >= he.z {
                1
            } else {
                2
            };
            let mut half = he;
            half[axis] *= 0.5;
            let mut off = Vec3::ZERO;
            off[axis] = half[axis];
            stack[top] = (c - off, half);
            stack[top + 1] = (c + off, half);
            top += 2;
        }
        (best, witness)
    }

    /// Bounds the gap of a ball (object frame) against `cut`.
    pub fn ball_bound(&self, center: Vec3, radius: f32, cut: f32) -> Bound {
        let (lo, hi) = self.point_bounds(center);
        if hi - radius < cut {
            Bound::Below
        } else if lo - radius >= cut {
            Bound::Above(lo - radius)
        } else {
            Bound::Unknown
        }
    }
}

/// Squared Euclidean distance transform (in node units) of the set `inside` on the grid `n`
/// (Felzenszwalb and Huttenlocher's lower envelope of parabolas, one axis at a time).
fn distance_transform(inside: &[bool], n: [usize; 3]) -> Vec<f32> {
    let big = 1e12f32;
    let mut f: Vec<f32> = inside.iter().map(|&b| if b { 0.0 } else { big }).collect();
    let longest = n[0].max(n[1]).max(n[2]);
    let (mut line, mut out) = (vec![0.0f32; longest], vec![0.0f32; longest]);
    let (mut v, mut z) = (vec![0usize; longest], vec![0.0f32; longest + 1]);
    for axis in 0..3 {
        let stride = [1, n[0], n[0] * n[1]][axis];
        let len = n[axis];
        for start in 0..f.len() {
            if !(start / stride).is_multiple_of(len) {
                continue;
            }
            for t in 0..len {
                line[t] = f[start + t * stride];
            }
            envelope(&line[..len], &mut out[..len], &mut v, &mut z);
            for t in 0..len {
                f[start + t * stride] = out[t];
            }
        }
    }
    f
}

/// One-dimensional squared distance transform of the sampled function `g` into `d`.
fn envelope(g: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let len = g.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    let inter = |q: usize, p: usize| {
        let (qf, pf) = (q as f32, p as f32);
        ((g[q] + qf * qf) - (g[p] + pf * pf)) / (2.0 * (qf - pf))
    };
    for q in 1..len {
        let mut s = inter(q, v[k]);
        while s <= z[k] {
            if k == 0 {
                break;
            }
            k -= 1;
            s = inter(q, v[k]);
        }
        if s <= z[k] {
            // k == 0 and the new parabola dominates everywhere.
            v[0] = q;
            z[1] = f32::INFINITY;
            continue;
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    let mut k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let dq = q as f32 - v[k] as f32;
        *out = dq * dq + g[v[k]];
    }
}

/// Dilation of a boolean grid by `r` nodes along `axis` (a running count per line).
fn dilate(src: &[bool], n: [usize; 3], axis: usize, r: usize) -> Vec<bool> {
    let stride = [1, n[0], n[0] * n[1]][axis];
    let len = n[axis];
    let mut out = vec![false; src.len()];
    for start in 0..src.len() {
        // Visit each line once, from its first node.
        if !(start / stride).is_multiple_of(len) {
            continue;
        }
        let mut count = 0usize;
        // Window [t - r, t + r]: prime with the first r nodes.
        for t in 0..r.min(len) {
            count += src[start + t * stride] as usize;
        }
        for t in 0..len {
            if t + r < len {
                count += src[start + (t + r) * stride] as usize;
            }
            if t > r {
                count -= src[start + (t - r - 1) * stride] as usize;
            }
            out[start + t * stride] = count > 0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::primitives;

    fn sphere_object(r: f32) -> crate::Object {
        let o = crate::Object::new(&primitives::icosphere(r, 4)).unwrap();
        assert!(o.grid().is_some(), "a closed sphere has a grid");
        o
    }

    /// Issue 19, item 1: a cube scaled to 1e30 wrapped the node count to zero and panicked
    /// ("chunk_size must not be zero"); any mesh too large for the grid now just gets none.
    #[test]
    fn huge_meshes_get_no_grid_instead_of_a_panic() {
        let cube = primitives::cuboid(Vec3::splat(1.0));
        for scale in [1e30f32, 1e13, 1e4] {
            let huge = Mesh {
                vertices: cube.vertices.iter().map(|&p| p * scale).collect(),
                faces: cube.faces.clone(),
            };
            let calls = std::sync::atomic::AtomicUsize::new(0);
            let grid = DistanceGrid::build(&huge, |_, _| {
                calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                None
            });
            assert!(grid.is_none(), "scale {scale}");
            assert_eq!(calls.into_inner(), 0, "scale {scale}: refused before any query");
        }
    }

    #[test]
    fn point_bounds_bracket_the_exact_distance() {
        let r = 0.05;
        let o = sphere_object(r);
        let g = o.grid().unwrap();
        let mut state = 12345u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((state >> 33) as f32 / (1u64 << 31) as f32) * 2.0 - 1.0
        };
        let mut tight = 0;
        for _ in 0..2000 {
            let p = Vec3::new(next(), next(), next()) * 0.09;
            let exact = o.signed_distance(p).0;
            let (lo, hi) = g.point_bounds(p);
            assert!(lo <= exact + 1e-5 && exact <= hi + 1e-5, "{p:?}: {lo} <= {exact} <= {hi}");
            if exact.abs() < g.band && hi - lo < 2.0 * g.spacing() {
                tight += 1;
            }
        }
        assert!(tight > 100, "bounds near the surface should be within two cells ({tight})");
        // Far outside the grid: the distance to the mesh box.
        let (lo, _) = g.point_bounds(Vec3::new(0.3, 0.0, 0.0));
        assert!((lo - (0.3 - r)).abs() < 1e-3, "{lo}");
        assert_eq!(g.inside(Vec3::ZERO), Some(true));
        assert_eq!(g.inside(Vec3::new(0.0, 0.0, 0.08)), Some(false));
    }

    #[test]
    fn shape_bounds_decide_correctly() {
        let r = 0.05;
        let o = sphere_object(r);
        let g = o.grid().unwrap();
        // A capsule of radius 5 mm whose core runs tangentially at height z: gap = z - r' - 5 mm
        // with r' the polyhedron's distance (<= r).
        let seg = |z: f32| (Vec3::new(-0.03, 0.0, z), Vec3::new(0.03, 0.0, z));
        let (a, b) = seg(0.08);
        match g.segment_bound(a, b, 0.005, 0.001, 0.03) {
            Bound::Above(l) => assert!(l > 0.001 && l <= 0.08 - 0.005 - 0.0499 + 1e-6, "{l}"),
            other => panic!("far capsule: {other:?}"),
        }
        // Core through the object: certainly below any positive cut.
        let (a, b) = seg(0.0);
        assert_eq!(g.segment_bound(a, b, 0.005, 0.0, 0.0), Bound::Below);
        // A box straddling the surface penetrates; a distant one does not.
        let pose = Pose::from_translation(Vec3::new(0.0, 0.0, 0.05));
        assert_eq!(g.box_bound(&pose, Vec3::splat(0.01), 0.0, 0.0), Bound::Below);
        let pose = Pose::from_translation(Vec3::new(0.0, 0.0, 0.09));
        match g.box_bound(&pose, Vec3::splat(0.01), 0.0, 0.03) {
            Bound::Above(l) => assert!(l > 0.0 && l <= 0.09 - 0.01 - 0.0499 + 1e-6, "{l}"),
            other => panic!("far box: {other:?}"),
        }
        // A ball just touching: undecided or below, never "above".
        assert!(!matches!(g.ball_bound(Vec3::new(0.0, 0.0, 0.0505), 0.001, 0.001), Bound::Above(_)));
    }

    #[test]
    fn distance_transform_matches_brute_force() {
        let n = [7, 5, 6];
        let total = n[0] * n[1] * n[2];
        let mut inside = vec![false; total];
        for &id in &[3usize, 40, 77, 150, 201] {
            inside[id] = true;
        }
        let f = distance_transform(&inside, n);
        let pos = |id: usize| {
            Vec3::new((id % n[0]) as f32, ((id / n[0]) % n[1]) as f32, (id / (n[0] * n[1])) as f32)
        };
        for (id, &fi) in f.iter().enumerate() {
            let brute = (0..total)
                .filter(|&j| inside[j])
                .map(|j| (pos(id) - pos(j)).length_squared())
                .fold(f32::INFINITY, f32::min);
            assert!((fi - brute).abs() < 1e-3, "{id}: {fi} vs {brute}");
        }
    }

    #[test]
    fn open_mesh_has_no_grid() {
        let mut m = primitives::icosphere(0.05, 3);
        m.faces.truncate(m.faces.len() / 2);
        let tm = parry3d::shape::TriMesh::new(m.vertices.clone(), m.faces.clone()).unwrap();
        let g = DistanceGrid::build(&m, |p, max| {
            use parry3d::query::PointQueryWithLocation;
            let (proj, (tri, _)) = tm.project_local_point_and_get_location_with_max_dist(p, false, max)?;
            let t = tm.triangle(tri);
            let n = (t.b - t.a).cross(t.c - t.a);
            let v = p - proj.point;
            Some(if v.dot(n) < 0.0 { -v.length() } else { v.length() })
        });
        assert!(g.is_none(), "a half sphere cannot have consistent signs");
    }
}
