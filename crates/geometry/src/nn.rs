//! Exact nearest-neighbour queries on 3-D point sets, through a uniform grid.
//!
//! # Why hand-written
//! The surface metrics compare two sets of ~100k points sampled on surfaces that are close to each
//! other, so almost every query has its nearest neighbour within one or two cells of a grid whose
//! cell holds a few points. For that case a uniform grid beats a general KD-tree on both ends: the
//! build is one counting sort (no recursive median splits) and a query reads a handful of
//! contiguous rows of points instead of descending a tree. Measured with `benches/metrics.rs` (see
//! docs/RESULTS.md): kiddo's `ImmutableKdTree` spent most of the surface-metric time in queries.
//! kiddo stays the exact fallback: a query whose nearest neighbour is farther than
//! [`MAX_RING`] cells (a prediction far from the GT, a point outside the set's bounding box) is
//! answered by a kiddo tree built on first need, so every answer is exact for any input.
//!
//! # Layout
//! Cells are cubes of side `h` over the bounding box of the points, chosen so that there are about
//! [`CELLS_PER_POINT`] cells per point (flat or thin sets get one cell along their thin axes).
//! Points are stored sorted by cell (x slowest, z fastest), so the cells of one (x, y) row are one
//! contiguous slice. A query visits cubic shells ("rings") of cells around its own cell, skipping
//! rows and cells farther than the best distance so far, and stops as soon as the best distance
//! is below the distance from the query to the outside of the visited block.

use std::sync::OnceLock;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;

/// Target number of grid cells per point (tuned on `benches/metrics.rs`: surface samples).
pub const CELLS_PER_POINT: f32 = 2.0;

/// Rings searched in the grid before a query falls back to the KD-tree.
pub const MAX_RING: i32 = 3;

/// Most cells a hinted query reads as one box before it searches by rings instead.
const BOX_LIMIT: usize = 64;

/// Most cells along one axis and in total (memory bound: 4 bytes per cell).
const MAX_DIM: usize = 1024;
const MAX_CELLS: usize = 1 << 25;

type Tree = ImmutableKdTree<f32, 3>;

/// Nearest-neighbour index over a fixed point set (units and frame those of the points).
pub struct PointGrid {
    lo: Vec3,
    h: f32,
    inv_h: f32,
    dims: [i32; 3],
    /// `start[c]..start[c + 1]` are the points of cell `c` in `pts` / `ids`.
    start: Vec<u32>,
    /// The points, sorted by cell.
    pts: Vec<Vec3>,
    /// Index in the input of each entry of `pts`.
    ids: Vec<u32>,
    /// Position in `pts` of each input point (the inverse of `ids`).
    pos: Vec<u32>,
    /// Exact fallback for far queries, built on `pts` on first need.
    tree: OnceLock<std::result::Result<Tree, String>>,
}

/// Largest coordinate magnitude [`PointGrid::new`] accepts: squared distances between points
/// within it (at most `3 * (2e18)^2 = 1.2e37`) stay finite in f32. Beyond it every distance was
/// infinite, no neighbour was ever found, and callers indexed with the "none" sentinel (issue
/// 19: `eval shape` on a mesh scaled to 1e30 panicked).
pub const MAX_POINT_COORDINATE: f32 = 1e18;

impl PointGrid {
    /// Indexes `points`.
    ///
    /// # Errors
    /// [`GeometryError::InvalidInput`] for an empty set, more than `u32::MAX` points, or a
    /// non-finite coordinate or one beyond `+-`[`MAX_POINT_COORDINATE`].
    pub fn new(points: &[Vec3]) -> Result<Self> {
        if points.is_empty() || points.len() > u32::MAX as usize {
            return Err(GeometryError::invalid("nearest-neighbour grid", format!("{} points", points.len())));
        }
        if let Some(i) = points.iter().position(|p| !p.is_finite()) {
            return Err(GeometryError::invalid(
                "nearest-neighbour grid",
                format!("point {i} is not finite ({})", points[i]),
            ));
        }
        if let Some(i) = points.iter().position(|p| p.abs().max_element() > MAX_POINT_COORDINATE) {
            return Err(GeometryError::invalid(
                "nearest-neighbour grid",
                format!(
                    "point {i} ({}) is beyond +-{MAX_POINT_COORDINATE:e}: its squared distances overflow",
                    points[i]
                ),
            ));
        }
        let (lo, hi) = points
            .par_iter()
            .fold(|| (Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), &p| (a.min(p), b.max(p)))
            .reduce(|| (Vec3::INFINITY, Vec3::NEG_INFINITY), |(a, b), (c, d)| (a.min(c), b.max(d)));
        let ext = hi - lo;
        let h = cell_size(ext, points.len());
        let dims = ext.to_array().map(|e| ((e / h).floor() as usize + 1).min(MAX_DIM) as i32);
        let mut grid = Self {
            lo,
            h,
            inv_h: 1.0 / h,
            dims,
            start: Vec::new(),
            pts: Vec::new(),
            ids: Vec::new(),
            pos: Vec::new(),
            tree: OnceLock::new(),
        };
        // Counting sort by cell.
        let cells: Vec<u32> = points.par_iter().map(|&p| grid.cell_index(grid.cell_of(p)) as u32).collect();
        let n_cells = (dims[0] * dims[1] * dims[2]) as usize;
        let mut start = vec![0u32; n_cells + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut pts = vec![Vec3::ZERO; points.len()];
        let mut ids = vec![0u32; points.len()];
        let mut pos = vec![0u32; points.len()];
        for (i, (&c, &p)) in cells.iter().zip(points).enumerate() {
            let k = &mut next[c as usize];
            pts[*k as usize] = p;
            ids[*k as usize] = i as u32;
            pos[i] = *k;
            *k += 1;
        }
        (grid.start, grid.pts, grid.ids, grid.pos) = (start, pts, ids, pos);
        Ok(grid)
    }

    /// Number of indexed points.
    pub fn len(&self) -> usize {
        self.pts.len()
    }

    /// Always false: a grid holds at least one point.
    pub fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    /// The indexed points in the grid's storage order (sorted by cell: spatially coherent, good
    /// as a query order), with their indices in the input.
    pub fn sorted(&self) -> (&[Vec3], &[u32]) {
        (&self.pts, &self.ids)
    }

    /// Grid cells along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims.map(|d| d as usize)
    }

    /// The nearest indexed point to `q`: `(index in the input, squared distance)`. Exact (the
    /// squared distance is `(p - q).length_squared()` of the returned point, the least over all
    /// points); among points at the same distance any one may be returned. `q` must be finite.
    pub fn nearest(&self, q: Vec3) -> (u32, f32) {
        self.ring_search(q, (u32::MAX, f32::INFINITY))
    }

    /// [`PointGrid::nearest`], starting from `hint`, the input index of a point that is probably
    /// close to the answer (for a stream of nearby queries: the previous query's answer). The
    /// result is the same exact nearest distance for any hint; a good hint makes the query
    /// cheaper: only the cells within the hint's distance are read.
    ///
    /// # Panics
    /// When `hint` is not an index of the indexed points.
    pub fn nearest_hinted(&self, q: Vec3, hint: u32) -> (u32, f32) {
        let k = self.pos[hint as usize] as usize;
        let best = (hint, (self.pts[k] - q).length_squared());
        // Every point at least as close as the hint lies in the cells of this box (the cell
        // assignment is monotonic in each coordinate); padded against rounding of the sqrt.
        let r = best.1.sqrt() * (1.0 + 1e-5) + 1e-30;
        let (a, b) = (self.cell_of(q - Vec3::splat(r)), self.cell_of(q + Vec3::splat(r)));
        let cells = (0..3).map(|i| (b[i] - a[i] + 1) as usize).product::<usize>();
        if cells > BOX_LIMIT {
            return self.ring_search(q, best);
        }
        let mut best = best;
        self.visit_box(q, a, b, &mut best);
        best
    }

    /// The nearest indexed point of every query, as [`PointGrid::nearest`] gives it, in the
    /// order of `queries`; parallel. Faster than one [`PointGrid::nearest`] per query: queries are
    /// binned by cell, the points of the 3x3x3 cells around a cell are copied once into a
    /// contiguous buffer, and each query of the cell takes the minimum over that buffer in a
    /// branch-free loop the compiler vectorises. A query whose answer is not certain from that
    /// block (the minimum is not closer than the block's outside) goes on with the ring search.
    ///
    /// # Panics
    /// When a query is not finite.
    pub fn nearest_all(&self, queries: &[Vec3]) -> Vec<(u32, f32)> {
        assert!(queries.len() <= u32::MAX as usize, "too many queries");
        let n_cells = self.start.len() - 1;
        let cells: Vec<u32> = queries.par_iter().map(|&q| self.cell_index(self.cell_of(q)) as u32).collect();
        let mut start = vec![0u32; n_cells + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..n_cells {
            start[c + 1] += start[c];
        }
        let mut order = vec![0u32; queries.len()];
        for (i, &c) in cells.iter().enumerate() {
            let k = &mut start[c as usize];
            order[*k as usize] = i as u32;
            *k += 1;
        }
        drop(start);
        let mut sorted = vec![(0u32, 0f32); queries.len()];
        sorted.par_chunks_mut(4096).zip(order.par_chunks(4096)).for_each_init(
            Block::default,
            |block, (res, ord)| {
                let mut k = 0;
                while k < ord.len() {
                    let cell = cells[ord[k] as usize];
                    let mut e = k + 1;
                    while e < ord.len() && cells[ord[e] as usize] == cell {
                        e += 1;
                    }
                    let c = self.cell_of(queries[ord[k] as usize]);
                    block.gather(self, c);
                    for (r, &qi) in res[k..e].iter_mut().zip(&ord[k..e]) {
                        let q = queries[qi as usize];
                        let best = block.nearest(q);
                        *r = match self.outside_bound(q, c, 1) {
                            None => best,
                            Some(b) => {
                                let b = (b - 1e-4 * self.h).max(0.0);
                                if best.1 < b * b { best } else { self.ring_search_from(q, best, 2) }
                            }
                        };
                    }
                    k = e;
                }
            },
        );
        let mut out = vec![(0u32, 0f32); queries.len()];
        for (&qi, &r) in order.iter().zip(&sorted) {
            out[qi as usize] = r;
        }
        out
    }

    fn ring_search(&self, q: Vec3, best: (u32, f32)) -> (u32, f32) {
        self.ring_search_from(q, best, 0)
    }

    /// Ring search from ring `r0` on (rings below it already visited into `best`).
    fn ring_search_from(&self, q: Vec3, mut best: (u32, f32), r0: i32) -> (u32, f32) {
        let c = self.cell_of(q);
        for r in r0..=MAX_RING {
            self.visit_ring(q, c, r, &mut best);
            match self.outside_bound(q, c, r) {
                None => return best,
                // Conservative against rounding in the cell assignment.
                Some(b) => {
                    let b = (b - 1e-4 * self.h).max(0.0);
                    if best.1 < b * b {
                        return best;
                    }
                }
            }
        }
        let t = self.nearest_tree(q);
        if t.1 < best.1 { t } else { best }
    }

    /// Visits every cell of the box `a..=b` (cell coordinates), skipping those farther than the
    /// best distance so far.
    #[inline]
    fn visit_box(&self, q: Vec3, a: [i32; 3], b: [i32; 3], best: &mut (u32, f32)) {
        for x in a[0]..=b[0] {
            let gx = self.axis_gap(q.x, 0, x);
            if gx > best.1 {
                continue;
            }
            for y in a[1]..=b[1] {
                let gxy = gx + self.axis_gap(q.y, 1, y);
                if gxy > best.1 {
                    continue;
                }
                let row = self.cell_index([x, y, 0]);
                let (mut za, mut zb) = (a[2], b[2]);
                while za <= zb && gxy + self.axis_gap(q.z, 2, za) > best.1 {
                    za += 1;
                }
                while zb >= za && gxy + self.axis_gap(q.z, 2, zb) > best.1 {
                    zb -= 1;
                }
                if za <= zb {
                    self.scan(q, self.start[row + za as usize], self.start[row + zb as usize + 1], best);
                }
            }
        }
    }

    fn nearest_tree(&self, q: Vec3) -> (u32, f32) {
        let tree = self.tree.get_or_init(|| {
            let a: Vec<[f32; 3]> = self.pts.iter().map(|p| p.to_array()).collect();
            Tree::new_from_slice(&a).map_err(|e| format!("{e:?}"))
        });
        match tree {
            Ok(t) => {
                let nn = t.query(&q.to_array()).nearest_one::<SquaredEuclidean<f32>>().execute();
                // The distance as `nearest` computes it.
                let k = nn.item as usize;
                (self.ids[k], (self.pts[k] - q).length_squared())
            }
            // The tree cannot fail on finite points; brute force keeps this total anyway.
            Err(_) => {
                let mut best = (u32::MAX, f32::INFINITY);
                for (p, &id) in self.pts.iter().zip(&self.ids) {
                    consider(&mut best, id, (*p - q).length_squared());
                }
                best
            }
        }
    }

    #[inline]
    fn cell_of(&self, p: Vec3) -> [i32; 3] {
        let f = ((p - self.lo) * self.inv_h).to_array();
        [0, 1, 2].map(|i| (f[i].floor() as i32).clamp(0, self.dims[i] - 1))
    }

    #[inline]
    fn cell_index(&self, c: [i32; 3]) -> usize {
        ((c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]) as usize
    }

    /// Lower bound of the squared distance from coordinate `q` to cell `k` along one axis.
    #[inline]
    fn axis_gap(&self, q: f32, axis: usize, k: i32) -> f32 {
        let lo = self.lo.to_array()[axis] + k as f32 * self.h;
        // Shrunk by a hair: a point's cell comes from a floor that may round across a face.
        let g = ((lo - q).max(q - (lo + self.h)) - 1e-5 * self.h).max(0.0);
        g * g
    }

    /// Visits the cells at Chebyshev distance exactly `r` from cell `c`.
    #[inline]
    fn visit_ring(&self, q: Vec3, c: [i32; 3], r: i32, best: &mut (u32, f32)) {
        let [nx, ny, nz] = self.dims;
        let (z0, z1) = ((c[2] - r).max(0), (c[2] + r).min(nz - 1));
        for x in (c[0] - r).max(0)..=(c[0] + r).min(nx - 1) {
            let gx = self.axis_gap(q.x, 0, x);
            if gx > best.1 {
                continue;
            }
            for y in (c[1] - r).max(0)..=(c[1] + r).min(ny - 1) {
                let gxy = gx + self.axis_gap(q.y, 1, y);
                if gxy > best.1 {
                    continue;
                }
                let row = self.cell_index([x, y, 0]);
                if (x - c[0]).abs() == r || (y - c[1]).abs() == r {
                    // The whole z range of the ring, narrowed to the cells that can still hold
                    // a closer point.
                    let (mut za, mut zb) = (z0, z1);
                    while za <= zb && gxy + self.axis_gap(q.z, 2, za) > best.1 {
                        za += 1;
                    }
                    while zb >= za && gxy + self.axis_gap(q.z, 2, zb) > best.1 {
                        zb -= 1;
                    }
                    if za <= zb {
                        self.scan(q, self.start[row + za as usize], self.start[row + zb as usize + 1], best);
                    }
                } else {
                    for z in [c[2] - r, c[2] + r] {
                        if (0..nz).contains(&z) && gxy + self.axis_gap(q.z, 2, z) <= best.1 {
                            let k = row + z as usize;
                            self.scan(q, self.start[k], self.start[k + 1], best);
                        }
                    }
                }
            }
        }
    }

    #[inline]
    fn scan(&self, q: Vec3, a: u32, b: u32, best: &mut (u32, f32)) {
        let (a, b) = (a as usize, b as usize);
        for (p, &id) in self.pts[a..b].iter().zip(&self.ids[a..b]) {
            let d = (*p - q).length_squared();
            if d < best.1 {
                *best = (id, d);
            }
        }
    }

    /// Distance from `q` to the outside of the block of cells within Chebyshev distance `r` of
    /// `c` (only the sides where cells remain); `None` when the block covers the grid.
    fn outside_bound(&self, q: Vec3, c: [i32; 3], r: i32) -> Option<f32> {
        let (qa, la) = (q.to_array(), self.lo.to_array());
        let mut bound: Option<f32> = None;
        for i in 0..3 {
            if c[i] - r > 0 {
                let d = qa[i] - (la[i] + (c[i] - r) as f32 * self.h);
                bound = Some(bound.map_or(d, |b| b.min(d)));
            }
            if c[i] + r < self.dims[i] - 1 {
                let d = la[i] + (c[i] + r + 1) as f32 * self.h - qa[i];
                bound = Some(bound.map_or(d, |b| b.min(d)));
            }
        }
        bound
    }
}

/// Lanes of the vectorised minimum (8 f32: one AVX register, two SSE ones).
const LANES: usize = 8;

/// The points of a block of cells, structure-of-arrays, padded to a multiple of [`LANES`] with
/// points at infinity.
#[derive(Default)]
struct Block {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    ids: Vec<u32>,
}

impl Block {
    /// Collects the points of the 3x3x3 cells around cell `c` of `g`.
    fn gather(&mut self, g: &PointGrid, c: [i32; 3]) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.ids.clear();
        let [nx, ny, nz] = g.dims;
        let (z0, z1) = ((c[2] - 1).max(0), (c[2] + 1).min(nz - 1));
        for x in (c[0] - 1).max(0)..=(c[0] + 1).min(nx - 1) {
            for y in (c[1] - 1).max(0)..=(c[1] + 1).min(ny - 1) {
                let row = g.cell_index([x, y, 0]);
                let (a, b) = (g.start[row + z0 as usize] as usize, g.start[row + z1 as usize + 1] as usize);
                for p in &g.pts[a..b] {
                    self.x.push(p.x);
                    self.y.push(p.y);
                    self.z.push(p.z);
                }
                self.ids.extend_from_slice(&g.ids[a..b]);
            }
        }
        while !self.x.len().is_multiple_of(LANES) {
            self.x.push(f32::INFINITY);
            self.y.push(f32::INFINITY);
            self.z.push(f32::INFINITY);
        }
    }

    /// The nearest point of the block to `q` (squared distance as `Vec3::length_squared`
    /// computes it); `(u32::MAX, inf)` for an empty block.
    #[inline]
    fn nearest(&self, q: Vec3) -> (u32, f32) {
        let mut m = [f32::INFINITY; LANES];
        let mut mi = [0u32; LANES];
        let mut base = 0u32;
        for ((xs, ys), zs) in
            self.x.chunks_exact(LANES).zip(self.y.chunks_exact(LANES)).zip(self.z.chunks_exact(LANES))
        {
            for l in 0..LANES {
                let (dx, dy, dz) = (xs[l] - q.x, ys[l] - q.y, zs[l] - q.z);
                let d = dx * dx + dy * dy + dz * dz;
                let better = d < m[l];
                m[l] = if better { d } else { m[l] };
                mi[l] = if better { base + l as u32 } else { mi[l] };
            }
            base += LANES as u32;
        }
        let mut best = (u32::MAX, f32::INFINITY);
        for l in 0..LANES {
            if m[l] < best.1 {
                best = (self.ids[mi[l] as usize], m[l]);
            }
        }
        best
    }
}

#[inline]
fn consider(best: &mut (u32, f32), id: u32, d: f32) {
    if d < best.1 || (d == best.1 && id < best.0) {
        *best = (id, d);
    }
}

/// Cell side for `n` points over a bounding box of extents `ext`: about `CELLS_PER_POINT * n`
/// cells, axes thinner than a cell getting one cell, within the memory bounds.
fn cell_size(ext: Vec3, n: usize) -> f32 {
    let target = (CELLS_PER_POINT * n as f32).clamp(1.0, MAX_CELLS as f32);
    let e = ext.to_array();
    let max_e = ext.max_element();
    if max_e <= 0.0 {
        return 1.0;
    }
    // Solve prod(max(1, e_i / h)) = target over the axes that stay thicker than a cell.
    let mut h = max_e / target;
    for _ in 0..3 {
        let thick: Vec<f32> = e.iter().copied().filter(|&x| x > h).collect();
        let vol: f32 = thick.iter().product();
        let next = (vol / target).powf(1.0 / thick.len() as f32);
        if (next - h).abs() <= 1e-6 * h {
            break;
        }
        h = next;
    }
    h.max(max_e / MAX_DIM as f32).max(f32::MIN_POSITIVE)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng;
    use rand::RngExt;

    fn brute(points: &[Vec3], q: Vec3) -> f32 {
        points.iter().map(|p| (*p - q).length_squared()).fold(f32::INFINITY, f32::min)
    }

    /// The grid's answer is the brute-force distance, and the returned point has it.
    fn check(grid: &PointGrid, points: &[Vec3], q: Vec3) {
        let (i, d) = grid.nearest(q);
        assert_eq!(d, brute(points, q), "query {q}");
        assert_eq!((points[i as usize] - q).length_squared(), d, "query {q}");
    }

    fn sphere(n: usize, r: f32, seed: u64) -> Vec<Vec3> {
        let mut g = rng::seeded(seed);
        (0..n)
            .map(|_| {
                let z: f32 = g.random_range(-1.0..1.0);
                let phi: f32 = g.random_range(0.0..std::f32::consts::TAU);
                let s = (1.0 - z * z).sqrt();
                Vec3::new(s * phi.cos(), s * phi.sin(), z) * r
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_near_far_and_outside() {
        let pts = sphere(20_000, 0.4, 1);
        let grid = PointGrid::new(&pts).unwrap();
        let mut g = rng::seeded(2);
        // Near queries (another sphere), uniform ones in and around the box (many far from every
        // point: the tree fallback), and far outside.
        let mut queries = sphere(3000, 0.41, 3);
        queries.extend((0..3000).map(|_| {
            Vec3::new(g.random_range(-0.7..0.7), g.random_range(-0.7..0.7), g.random_range(-0.7..0.7))
        }));
        queries.extend([Vec3::splat(10.0), Vec3::new(-5.0, 0.0, 0.0), Vec3::ZERO]);
        // Exact copies of indexed points.
        queries.extend(pts.iter().step_by(97));
        let all = grid.nearest_all(&queries);
        for (&q, &(i, d)) in queries.iter().zip(&all) {
            assert_eq!(d, brute(&pts, q), "query {q}");
            assert_eq!((pts[i as usize] - q).length_squared(), d);
        }
        for (k, &q) in queries.iter().enumerate() {
            check(&grid, &pts, q);
            // Any hint gives the same distance: a near one, a random one, the answer itself.
            for hint in [grid.nearest(q).0, (k * 7919 % pts.len()) as u32, 0] {
                let (i, d) = grid.nearest_hinted(q, hint);
                assert_eq!(d, brute(&pts, q), "query {q}, hint {hint}");
                assert_eq!((pts[i as usize] - q).length_squared(), d);
            }
        }
    }

    #[test]
    fn flat_thin_tiny_and_duplicate_sets() {
        let mut g = rng::seeded(4);
        let mut r = || g.random_range(0.0f32..1.0);
        // A plane (zero z extent), a line, a single point, and a set with duplicates.
        let plane: Vec<Vec3> = (0..5000).map(|_| Vec3::new(r(), r(), 0.25)).collect();
        let line: Vec<Vec3> = (0..2000).map(|_| Vec3::new(r(), 0.0, 0.0)).collect();
        let single = vec![Vec3::new(0.1, 0.2, 0.3)];
        let mut dup: Vec<Vec3> = (0..500).map(|_| Vec3::new(r(), r(), r())).collect();
        dup.extend(dup.clone());
        let queries: Vec<Vec3> = (0..2000).map(|_| Vec3::new(r(), r(), r()) * 1.4 - 0.2).collect();
        for set in [&plane, &line, &single, &dup] {
            let grid = PointGrid::new(set).unwrap();
            assert!(grid.dims().iter().product::<usize>() <= (CELLS_PER_POINT as usize + 1) * set.len() + 8);
            for q in queries.iter().chain(set.iter().take(100)) {
                check(&grid, set, *q);
            }
            for (q, &(i, d)) in queries.iter().zip(&grid.nearest_all(&queries)) {
                assert_eq!(d, brute(set, *q), "query {q}");
                assert_eq!((set[i as usize] - *q).length_squared(), d);
            }
        }
        assert_eq!(PointGrid::new(&plane).unwrap().dims()[2], 1);
        // Duplicates (same cell): the lower index wins.
        let grid = PointGrid::new(&dup).unwrap();
        assert_eq!(grid.nearest(dup[700]), (200, 0.0));
    }

    #[test]
    fn rejects_bad_input() {
        assert!(PointGrid::new(&[]).is_err());
        assert!(PointGrid::new(&[Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)]).is_err());
    }
}
