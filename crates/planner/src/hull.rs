//! Convex hulls of point sets in `D` dimensions (quickhull), for the grasp wrench space (`D = 6`).
//!
//! Hand-written because no kept pure-Rust crate computes hulls beyond 3-D: the `qhull` crate wraps
//! the C library through bindgen, which needs libclang (absent on a fresh machine), and the pure
//! Rust hull crates on crates.io are 2-D/3-D only. The algorithm is the quickhull of Barber, Dobkin
//! and Huhdanpaa (1996) with a simplicial (triangulated) output:
//!
//! - the initial simplex is grown greedily from the point farthest from the centroid, each next
//!   vertex the point farthest from the affine span so far; when no point is farther than the
//!   tolerance the set is flat and [`HullShape::Flat`] reports its affine rank;
//! - every facet keeps the points outside it in an intrusive list; the farthest one is added by
//!   deleting the facets it sees (breadth-first through neighbours) and coning the horizon ridges
//!   to it; ridges are matched through a hash table on order-independent hashes of their vertices
//!   (checked);
//! - facet normals are computed by Gram-Schmidt against an interior point, so they always point
//!   outward; points within the tolerance of a facet are coplanar and never added, and facets
//!   coplanar with the added point are replaced too (no sliver facets);
//! - every result is verified (each point beneath each facet within ten tolerances); when
//!   rounding broke the topology (a ridge not shared by exactly two facets, a sliver facet) or
//!   the check fails, the build is retried on a joggled copy of the points (as qhull's `QJ`), at
//!   most four times with growing amplitude (1e-8 .. 1e-5 of the coordinate scale, so epsilon is
//!   then exact to about that); the facets still name the original point indices.
//!
//! All buffers live in [`HullBuilder`], so building many small hulls (one per grasp) allocates
//! only while the buffers grow.

/// Marks an unused slot.
const NONE: u32 = u32::MAX;

/// Tolerance relative to the largest absolute coordinate: points closer than this to a facet's
/// hyperplane count as on it. Facets seen from a point within this distance count as visible,
/// so every new facet stands at least this high over its horizon ridge (no slivers).
const REL_TOL: f64 = 1e-9;

/// Relative distance below which a point set counts as flat (affinely dependent).
const REL_FLAT: f64 = 1e-9;

/// A facet of a hull: a `(D-1)`-simplex on the boundary.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Facet<const D: usize> {
    /// Indices of the facet's vertices in the input point slice.
    pub vertices: [u32; D],
    /// Outward unit normal.
    pub normal: [f64; D],
    /// Offset: `normal . x = offset` on the facet's hyperplane, `normal . x < offset` inside.
    pub offset: f64,
}

impl<const D: usize> Facet<D> {
    /// Signed distance of `x` from the facet's hyperplane (positive outside).
    #[inline]
    pub fn distance(&self, x: &[f64; D]) -> f64 {
        dot(&self.normal, x) - self.offset
    }
}

/// A full-dimensional convex hull.
#[derive(Clone, Debug)]
pub struct ConvexHull<const D: usize> {
    facets: Vec<Facet<D>>,
    interior: [f64; D],
    volume: f64,
    tolerance: f64,
}

impl<const D: usize> ConvexHull<D> {
    /// The boundary facets (a triangulation of the hull's boundary).
    pub fn facets(&self) -> &[Facet<D>] {
        &self.facets
    }

    /// A point strictly inside the hull (the centroid of the initial simplex).
    pub fn interior_point(&self) -> [f64; D] {
        self.interior
    }

    /// The `D`-dimensional volume of the hull.
    pub fn volume(&self) -> f64 {
        self.volume
    }

    /// The coplanarity tolerance used (absolute, in input units).
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Signed distance from `x` to the hull's boundary: positive inside (the radius of the largest
    /// ball around `x` inside the hull), negative or zero outside (minus the largest violation of
    /// a facet hyperplane, which is not the Euclidean distance to the hull).
    pub fn depth(&self, x: &[f64; D]) -> f64 {
        self.facets.iter().map(|f| -f.distance(x)).fold(f64::INFINITY, f64::min)
    }
}

/// The outcome of a hull computation.
#[derive(Clone, Debug)]
pub enum HullShape<const D: usize> {
    /// The points span all `D` dimensions.
    Full(ConvexHull<D>),
    /// The points lie (within tolerance) in an affine subspace of dimension `rank < D`; their hull
    /// has zero `D`-volume and no interior.
    Flat {
        /// Affine rank of the point set (0 for a single point or an empty set).
        rank: usize,
    },
}

/// Why a hull could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// An input coordinate is NaN or infinite.
    #[error("convex hull: point {index} has a non-finite coordinate")]
    NonFinite {
        /// Index of the point.
        index: usize,
    },
    /// Rounding broke the hull's topology even on joggled input.
    #[error(
        "convex hull: numerically degenerate input of {points} points in {dim}-D (joggling did not help)"
    )]
    Numerical {
        /// Number of input points.
        points: usize,
        /// Dimension.
        dim: usize,
    },
}

#[derive(Clone, Copy, Debug)]
struct WorkFacet<const D: usize> {
    vertices: [u32; D],
    /// `neighbors[k]` shares every vertex but `vertices[k]`.
    neighbors: [u32; D],
    normal: [f64; D],
    offset: f64,
    alive: bool,
    /// Head of the intrusive list of outside points (through `HullBuilder::next`).
    outside: u32,
    furthest: u32,
    furthest_dist: f64,
    visible_stamp: u32,
}

impl<const D: usize> WorkFacet<D> {
    /// A live facet with no outside points yet.
    fn new(vertices: [u32; D], neighbors: [u32; D], normal: [f64; D], offset: f64) -> Self {
        Self {
            vertices,
            neighbors,
            normal,
            offset,
            alive: true,
            outside: NONE,
            furthest: NONE,
            furthest_dist: 0.0,
            visible_stamp: 0,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Horizon {
    /// The visible facet and the slot of its vertex that the new facet replaces by the apex.
    visible: u32,
    slot: usize,
    /// The non-visible neighbour across the ridge.
    other: u32,
}

/// Reusable buffers for building hulls (keep one per thread).
#[derive(Debug, Default)]
pub struct HullBuilder<const D: usize> {
    pts: Vec<[f64; D]>,
    facets: Vec<WorkFacet<D>>,
    next: Vec<u32>,
    stack: Vec<u32>,
    visible: Vec<u32>,
    horizon: Vec<Horizon>,
    new_facets: Vec<u32>,
    /// (order-independent hash of the ridge's vertices, new facet, slot opposite the ridge).
    ridges: Vec<(u64, u32, u32)>,
    /// Open-addressing table matching `ridges` (same layout; facet `NONE` marks an empty slot,
    /// slot `NONE` a matched ridge).
    table: Vec<(u64, u32, u32)>,
    /// The points, coordinate-major (for the convexity check).
    cols: Vec<f64>,
    stamp: u32,
    attempts: u32,
    /// Tests only: build every facet plane by Gram-Schmidt (the reference path).
    #[cfg(test)]
    reference: bool,
    /// Tests only: how many cone-step planes took the O(D) path and how many Gram-Schmidt.
    #[cfg(test)]
    pub(crate) fast_planes: usize,
    #[cfg(test)]
    pub(crate) slow_planes: usize,
}

impl<const D: usize> HullBuilder<D> {
    /// An empty builder.
    pub fn new() -> Self {
        Self {
            pts: Vec::new(),
            facets: Vec::new(),
            next: Vec::new(),
            stack: Vec::new(),
            visible: Vec::new(),
            horizon: Vec::new(),
            new_facets: Vec::new(),
            ridges: Vec::new(),
            table: Vec::new(),
            cols: Vec::new(),
            stamp: 0,
            attempts: 0,
            #[cfg(test)]
            reference: false,
            #[cfg(test)]
            fast_planes: 0,
            #[cfg(test)]
            slow_planes: 0,
        }
    }

    /// Tests only: a builder that takes the reference path (every plane by Gram-Schmidt).
    #[cfg(test)]
    pub(crate) fn reference() -> Self {
        Self { reference: true, ..Self::new() }
    }

    /// How many tries the last [`HullBuilder::build`] took (1 unless the input had to be joggled).
    pub fn last_attempts(&self) -> u32 {
        self.attempts
    }

    /// The convex hull of `points`.
    pub fn build(&mut self, points: &[[f64; D]]) -> Result<HullShape<D>, HullError> {
        if let Some(index) = points.iter().position(|p| p.iter().any(|c| !c.is_finite())) {
            return Err(HullError::NonFinite { index });
        }
        let scale = points.iter().flat_map(|p| p.iter()).fold(0.0f64, |m, c| m.max(c.abs()));
        if points.len() <= D || scale == 0.0 {
            let rank = if points.is_empty() { 0 } else { affine_rank(points, REL_FLAT * scale.max(1e-300)) };
            return Ok(HullShape::Flat { rank });
        }
        for attempt in 0..5u32 {
            self.pts.clear();
            if attempt == 0 {
                self.pts.extend_from_slice(points);
            } else {
                // 1e-8 .. 1e-5 of the scale: always above the tolerance, so that joggling breaks
                // the coplanarities that broke the previous try.
                let amp = scale * 1e-9 * 10f64.powi(attempt as i32);
                let mut state = 0x9E37_79B9_7F4A_7C15u64 ^ attempt as u64;
                self.pts.extend(points.iter().map(|p| {
                    let mut q = *p;
                    for c in &mut q {
                        *c += amp * (2.0 * unit_f64(&mut state) - 1.0);
                    }
                    q
                }));
            }
            self.attempts = attempt + 1;
            match self.run(scale) {
                Ok(HullShape::Full(h)) if !self.is_convex(&h) => {
                    tracing::debug!(attempt, n = points.len(), "hull: not convex, joggling");
                }
                Ok(shape) => return Ok(shape),
                Err(()) => {
                    tracing::debug!(attempt, n = points.len(), "hull: topology broke, joggling");
                }
            }
        }
        Err(HullError::Numerical { points: points.len(), dim: D })
    }

    fn run(&mut self, scale: f64) -> Result<HullShape<D>, ()> {
        let tol = REL_TOL * scale;
        let n = self.pts.len();
        let simplex = match initial_simplex(&self.pts, REL_FLAT * scale) {
            Ok(s) => s,
            Err(rank) => return Ok(HullShape::Flat { rank }),
        };
        let mut interior = [0.0; D];
        for &v in &simplex {
            add_scaled(&mut interior, &self.pts[v as usize], 1.0 / (D + 1) as f64);
        }
        self.facets.clear();
        self.next.clear();
        self.next.resize(n, NONE);
        // Facet i of the simplex omits simplex vertex i; its neighbour across vertex slot k is the
        // facet that omits that vertex.
        for i in 0..=D {
            let mut vertices = [0u32; D];
            let mut neighbors = [0u32; D];
            let mut k = 0;
            for (j, &v) in simplex.iter().enumerate() {
                if j != i {
                    vertices[k] = v;
                    neighbors[k] = j as u32;
                    k += 1;
                }
            }
            let (normal, offset) = hyperplane(&self.pts, &vertices, &interior, tol).ok_or(())?;
            self.facets.push(WorkFacet::new(vertices, neighbors, normal, offset));
        }
        for p in 0..n as u32 {
            if simplex.contains(&p) {
                continue;
            }
            let x = self.pts[p as usize];
            let mut best = (NONE, tol);
            for (fi, f) in self.facets.iter().enumerate() {
                let d = dot(&f.normal, &x) - f.offset;
                if d > best.1 {
                    best = (fi as u32, d);
                }
            }
            if best.0 != NONE {
                self.push_outside(best.0, p, best.1);
            }
        }

        let mut i = 0usize;
        while i < self.facets.len() {
            if self.facets[i].alive && self.facets[i].outside != NONE {
                self.add_point(i as u32, &interior, tol)?;
            }
            i += 1;
        }

        let mut facets = Vec::with_capacity(self.facets.len() / 2);
        let mut volume = 0.0;
        let mut fact = 1.0;
        for k in 2..=D {
            fact *= k as f64;
        }
        for f in self.facets.iter().filter(|f| f.alive) {
            let mut m = [[0.0; D]; D];
            for (row, &v) in m.iter_mut().zip(&f.vertices) {
                *row = sub(&self.pts[v as usize], &interior);
            }
            volume += determinant(m).abs() / fact;
            facets.push(Facet { vertices: f.vertices, normal: f.normal, offset: f.offset });
        }
        Ok(HullShape::Full(ConvexHull { facets, interior, volume, tolerance: tol }))
    }

    /// The check that makes the result trustworthy: every (possibly joggled) point lies beneath
    /// every facet within ten tolerances. With the closed boundary that the construction
    /// guarantees, every facet is then a supporting hyperplane and the facets cover the hull's
    /// boundary, so [`ConvexHull::depth`] is exact to the tolerance.
    ///
    /// The points are transposed into `cols` (coordinate-major) so that the distances of four
    /// points at a time vectorise; each distance is summed in the same order as
    /// [`Facet::distance`], so the outcome is the same bit for bit.
    fn is_convex(&mut self, h: &ConvexHull<D>) -> bool {
        if h.volume <= 0.0 {
            return false;
        }
        let lim = 10.0 * h.tolerance;
        let n = self.pts.len();
        let m = n.div_ceil(4) * 4;
        self.cols.clear();
        self.cols.resize(D * m, 0.0);
        for i in 0..m {
            // Padded with copies of the last point, which change nothing.
            let p = self.pts[i.min(n - 1)];
            for (k, &x) in p.iter().enumerate() {
                self.cols[k * m + i] = x;
            }
        }
        h.facets.iter().all(|f| {
            let mut worst = [f64::NEG_INFINITY; 4];
            for c in (0..m).step_by(4) {
                let mut d = [0.0; 4];
                for k in 0..D {
                    let col = &self.cols[k * m + c..k * m + c + 4];
                    for j in 0..4 {
                        d[j] += f.normal[k] * col[j];
                    }
                }
                for j in 0..4 {
                    worst[j] = worst[j].max(d[j] - f.offset);
                }
            }
            let worst = worst.iter().fold(f64::NEG_INFINITY, |a, &b| a.max(b));
            worst <= lim
        })
    }

    /// The hyperplane of the new facet over horizon ridge `h` with `vertices` (the ridge and the
    /// apex) in O(D) instead of [`hyperplane`]'s O(D^3) Gram-Schmidt: the ridge is orthogonal to
    /// both facets that share it, so the new facet's normal lies in the plane of their two normals
    /// (`n_f`, `n_g`); in it, the normal is the direction orthogonal to the apex's offset from the
    /// ridge. `None` (the caller falls back to [`hyperplane`]) when the two normals are nearly
    /// parallel, the apex or the interior point is nearly on the ridge's span, or any vertex is
    /// farther than `1e-4 tol` from the result: so every facet's plane is within rounding of the
    /// Gram-Schmidt plane through its vertices, and errors do not accumulate over generations.
    fn cone_plane(
        &self,
        h: Horizon,
        vertices: &[u32; D],
        interior: &[f64; D],
        tol: f64,
    ) -> Option<([f64; D], f64)> {
        #[cfg(test)]
        if self.reference {
            return None;
        }
        let nf = self.facets[h.visible as usize].normal;
        let ng = self.facets[h.other as usize].normal;
        let c = dot(&nf, &ng);
        if c.abs() > 1.0 - 1e-6 {
            return None;
        }
        let mut u = ng;
        add_scaled(&mut u, &nf, -c);
        let ulen = norm2(&u).sqrt();
        let u = scale(&u, 1.0 / ulen);
        let r0 = self.pts[vertices[(h.slot + 1) % D] as usize];
        let e = sub(&self.pts[vertices[h.slot] as usize], &r0);
        let (a, b) = (dot(&u, &e), dot(&nf, &e));
        let len = (a * a + b * b).sqrt();
        if len <= tol * 1e-3 {
            return None;
        }
        let mut normal = scale(&nf, a / len);
        add_scaled(&mut normal, &u, -b / len);
        let side = dot(&normal, &sub(&r0, interior));
        if side.abs() <= tol * 1e-3 {
            return None;
        }
        if side < 0.0 {
            normal = scale(&normal, -1.0);
        }
        // Renormalise (the two parts are orthogonal only to rounding).
        let normal = scale(&normal, 1.0 / norm2(&normal).sqrt());
        let mut d = [0.0; D];
        for (dk, &v) in d.iter_mut().zip(vertices) {
            *dk = dot(&normal, &self.pts[v as usize]);
        }
        let offset = d.iter().sum::<f64>() / D as f64;
        if d.iter().any(|dk| (dk - offset).abs() > tol * 1e-4) {
            return None;
        }
        Some((normal, offset))
    }

    fn push_outside(&mut self, facet: u32, p: u32, d: f64) {
        let f = &mut self.facets[facet as usize];
        self.next[p as usize] = f.outside;
        f.outside = p;
        if f.furthest == NONE || d > f.furthest_dist {
            f.furthest = p;
            f.furthest_dist = d;
        }
    }

    /// Adds the farthest outside point of `start` to the hull.
    fn add_point(&mut self, start: u32, interior: &[f64; D], tol: f64) -> Result<(), ()> {
        let apex = self.facets[start as usize].furthest;
        let x = self.pts[apex as usize];
        self.stamp = self.stamp.wrapping_add(1).max(1);
        let stamp = self.stamp;

        // Visible facets: breadth-first from `start` through neighbours that see the apex.
        self.visible.clear();
        self.stack.clear();
        self.stack.push(start);
        self.facets[start as usize].visible_stamp = stamp;
        self.horizon.clear();
        while let Some(f) = self.stack.pop() {
            self.visible.push(f);
            for k in 0..D {
                let g = self.facets[f as usize].neighbors[k];
                let gf = &mut self.facets[g as usize];
                if gf.visible_stamp == stamp {
                    continue;
                }
                if dot(&gf.normal, &x) - gf.offset > -tol {
                    gf.visible_stamp = stamp;
                    self.stack.push(g);
                }
            }
        }
        for vi in 0..self.visible.len() {
            let f = self.visible[vi];
            for k in 0..D {
                let g = self.facets[f as usize].neighbors[k];
                if self.facets[g as usize].visible_stamp != stamp {
                    self.horizon.push(Horizon { visible: f, slot: k, other: g });
                }
            }
        }
        if self.horizon.len() < D {
            return Err(());
        }

        // Cone the horizon to the apex.
        self.new_facets.clear();
        self.ridges.clear();
        for hi in 0..self.horizon.len() {
            let h = self.horizon[hi];
            let mut vertices = self.facets[h.visible as usize].vertices;
            vertices[h.slot] = apex;
            let (normal, offset) = match self.cone_plane(h, &vertices, interior, tol) {
                Some(plane) => {
                    #[cfg(test)]
                    {
                        self.fast_planes += 1;
                    }
                    plane
                }
                None => {
                    #[cfg(test)]
                    {
                        self.slow_planes += 1;
                    }
                    hyperplane(&self.pts, &vertices, interior, tol).ok_or(())?
                }
            };
            let id = self.facets.len() as u32;
            let mut neighbors = [NONE; D];
            neighbors[h.slot] = h.other;
            // The outer neighbour now borders the new facet instead of the visible one.
            let other = &mut self.facets[h.other as usize];
            let back = other.neighbors.iter().position(|&g| g == h.visible).ok_or(())?;
            other.neighbors[back] = id;
            self.facets.push(WorkFacet::new(vertices, neighbors, normal, offset));
            self.new_facets.push(id);
            let total = vertices.iter().fold(0u64, |s, &v| s.wrapping_add(mix(v)));
            for (m, &v) in vertices.iter().enumerate() {
                if m != h.slot {
                    self.ridges.push((total.wrapping_sub(mix(v)), id, m as u32));
                }
            }
        }
        // Ridges through the apex are shared by exactly two new facets: matched through an
        // open-addressing table on their hashes (linear in the ridges, where sorting them took a
        // sixth of the hull's time); a third ridge with the same hash, a hash collision between
        // different ridges or an unmatched ridge breaks the topology.
        let n = self.ridges.len();
        if !n.is_multiple_of(2) {
            return Err(());
        }
        let mask = (2 * n).next_power_of_two().max(4) - 1;
        self.table.clear();
        self.table.resize(mask + 1, (0, NONE, NONE));
        let mut pairs = 0;
        for ri in 0..n {
            let (key, fa, sa) = self.ridges[ri];
            let mut i = key as usize & mask;
            loop {
                let (k, fb, sb) = self.table[i];
                if fb == NONE {
                    self.table[i] = (key, fa, sa);
                    break;
                }
                if k == key {
                    // `sb == NONE`: already matched, a third facet on the ridge.
                    if sb == NONE || !same_ridge(&self.facets[fa as usize], sa, &self.facets[fb as usize], sb)
                    {
                        return Err(());
                    }
                    self.facets[fa as usize].neighbors[sa as usize] = fb;
                    self.facets[fb as usize].neighbors[sb as usize] = fa;
                    self.table[i].2 = NONE;
                    pairs += 1;
                    break;
                }
                i = (i + 1) & mask;
            }
        }
        if 2 * pairs != n {
            return Err(());
        }

        // Hand the visible facets' outside points to the new facets; drop the ones now inside.
        for vi in 0..self.visible.len() {
            let f = self.visible[vi] as usize;
            self.facets[f].alive = false;
            let mut p = self.facets[f].outside;
            self.facets[f].outside = NONE;
            while p != NONE {
                let after = self.next[p as usize];
                if p != apex {
                    let y = self.pts[p as usize];
                    let mut best = (NONE, tol);
                    for &nf in &self.new_facets {
                        let g = &self.facets[nf as usize];
                        let d = dot(&g.normal, &y) - g.offset;
                        if d > best.1 {
                            best = (nf, d);
                        }
                    }
                    if best.0 != NONE {
                        self.push_outside(best.0, p, best.1);
                    } else {
                        self.next[p as usize] = NONE;
                    }
                }
                p = after;
            }
        }
        Ok(())
    }
}

/// The convex hull of `points` (a convenience over [`HullBuilder::build`]).
pub fn convex_hull<const D: usize>(points: &[[f64; D]]) -> Result<HullShape<D>, HullError> {
    HullBuilder::new().build(points)
}

/// A 64-bit mix of a vertex index (splitmix64's finaliser), summed into ridge hashes.
#[inline]
fn mix(v: u32) -> u64 {
    let mut z = (v as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Whether facet `a` without its vertex in slot `sa` and `b` without slot `sb` have the same
/// vertices (facet vertices are distinct, so one inclusion suffices).
fn same_ridge<const D: usize>(a: &WorkFacet<D>, sa: u32, b: &WorkFacet<D>, sb: u32) -> bool {
    // Branch-free inner loop: D is small and the answer is nearly always yes.
    let mut all = true;
    for i in 0..D {
        let v = a.vertices[i];
        let mut found = i == sa as usize;
        for j in 0..D {
            found |= (j != sb as usize) & (b.vertices[j] == v);
        }
        all &= found;
    }
    all
}

/// Greedy initial simplex: `D + 1` point indices, or `Err(rank)` when the set is flat.
fn initial_simplex<const D: usize>(pts: &[[f64; D]], flat: f64) -> Result<Vec<u32>, usize> {
    let mut centroid = [0.0; D];
    for p in pts {
        add_scaled(&mut centroid, p, 1.0 / pts.len() as f64);
    }
    let far = |from: &[f64; D]| {
        let mut best = (0usize, -1.0);
        for (i, p) in pts.iter().enumerate() {
            let d = norm2(&sub(p, from));
            if d > best.1 {
                best = (i, d);
            }
        }
        best.0
    };
    let first = far(&centroid);
    let mut simplex = vec![first as u32];
    let origin = pts[first];
    let mut basis: Vec<[f64; D]> = Vec::with_capacity(D);
    for _ in 0..D {
        let mut best = (usize::MAX, flat);
        for (i, p) in pts.iter().enumerate() {
            let r = residual(&sub(p, &origin), &basis);
            let len = norm2(&r).sqrt();
            if len > best.1 {
                best = (i, len);
            }
        }
        if best.0 == usize::MAX {
            return Err(basis.len());
        }
        let r = residual(&sub(&pts[best.0], &origin), &basis);
        basis.push(scale(&r, 1.0 / norm2(&r).sqrt()));
        simplex.push(best.0 as u32);
    }
    Ok(simplex)
}

/// Affine rank of a point set (for reporting flat sets).
fn affine_rank<const D: usize>(pts: &[[f64; D]], flat: f64) -> usize {
    let origin = pts[0];
    let mut basis: Vec<[f64; D]> = Vec::with_capacity(D);
    loop {
        let mut best = (usize::MAX, flat);
        for (i, p) in pts.iter().enumerate() {
            let len = norm2(&residual(&sub(p, &origin), &basis)).sqrt();
            if len > best.1 {
                best = (i, len);
            }
        }
        if best.0 == usize::MAX || basis.len() == D {
            return basis.len();
        }
        let r = residual(&sub(&pts[best.0], &origin), &basis);
        basis.push(scale(&r, 1.0 / norm2(&r).sqrt()));
    }
}

/// `v` minus its projection onto the orthonormal `basis` (modified Gram-Schmidt, twice for
/// stability).
fn residual<const D: usize>(v: &[f64; D], basis: &[[f64; D]]) -> [f64; D] {
    let mut r = *v;
    for _ in 0..2 {
        for b in basis {
            let c = dot(&r, b);
            add_scaled(&mut r, b, -c);
        }
    }
    r
}

/// The hyperplane through the facet's vertices, normal pointing away from `interior`; `None` for
/// a sliver whose vertices are (nearly) affinely dependent.
fn hyperplane<const D: usize>(
    pts: &[[f64; D]],
    vertices: &[u32; D],
    interior: &[f64; D],
    tol: f64,
) -> Option<([f64; D], f64)> {
    let v0 = pts[vertices[0] as usize];
    let mut basis = [[0.0; D]; D];
    for k in 1..D {
        let e = sub(&pts[vertices[k] as usize], &v0);
        let r = residual(&e, &basis[..k - 1]);
        let len = norm2(&r).sqrt();
        if len <= tol * 1e-3 {
            return None;
        }
        basis[k - 1] = scale(&r, 1.0 / len);
    }
    let r = residual(&sub(&v0, interior), &basis[..D - 1]);
    let len = norm2(&r).sqrt();
    if len <= tol * 1e-3 {
        return None;
    }
    let normal = scale(&r, 1.0 / len);
    let offset = vertices.iter().map(|&v| dot(&normal, &pts[v as usize])).sum::<f64>() / D as f64;
    Some((normal, offset))
}

/// Determinant by Gaussian elimination with partial pivoting.
fn determinant<const D: usize>(mut m: [[f64; D]; D]) -> f64 {
    let mut det = 1.0;
    for c in 0..D {
        let p = (c..D).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs())).unwrap_or(c);
        if m[p][c] == 0.0 {
            return 0.0;
        }
        if p != c {
            m.swap(p, c);
            det = -det;
        }
        det *= m[c][c];
        let pivot = m[c];
        for row in m.iter_mut().skip(c + 1) {
            let f = row[c] / pivot[c];
            for (x, p) in row.iter_mut().zip(&pivot).skip(c) {
                *x -= f * p;
            }
        }
    }
    det
}

/// A uniform number in [0, 1) from a splitmix64 state (the joggle needs no seed from the caller:
/// it is part of the algorithm and must be deterministic).
fn unit_f64(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[inline]
pub(crate) fn dot<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[inline]
fn norm2<const D: usize>(a: &[f64; D]) -> f64 {
    dot(a, a)
}

#[inline]
fn sub<const D: usize>(a: &[f64; D], b: &[f64; D]) -> [f64; D] {
    std::array::from_fn(|i| a[i] - b[i])
}

#[inline]
fn scale<const D: usize>(a: &[f64; D], s: f64) -> [f64; D] {
    std::array::from_fn(|i| a[i] * s)
}

#[inline]
fn add_scaled<const D: usize>(a: &mut [f64; D], b: &[f64; D], s: f64) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += s * y;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn rng(seed: u64) -> shapegrasp_geometry::rng::Rng {
        shapegrasp_geometry::rng::seeded(seed)
    }

    fn full<const D: usize>(pts: &[[f64; D]]) -> ConvexHull<D> {
        match convex_hull(pts).unwrap() {
            HullShape::Full(h) => h,
            HullShape::Flat { rank } => panic!("flat, rank {rank}"),
        }
    }

    /// Every input point is inside or on every facet, every facet's vertices lie on it, and every
    /// facet has `D` distinct neighbours' worth of vertices (closed boundary).
    fn check_convex<const D: usize>(h: &ConvexHull<D>, pts: &[[f64; D]]) {
        let tol = 1e-9 * pts.iter().flatten().fold(0.0f64, |m, c| m.max(c.abs()));
        for f in h.facets() {
            for p in pts {
                assert!(f.distance(p) <= tol, "point outside a facet by {}", f.distance(p));
            }
            for &v in &f.vertices {
                assert!(f.distance(&pts[v as usize]).abs() <= tol);
            }
            let n: f64 = f.normal.iter().map(|c| c * c).sum();
            assert!((n - 1.0).abs() < 1e-12);
        }
        // Closed boundary: every ridge is shared by exactly two facets.
        let mut ridges = std::collections::HashMap::new();
        for f in h.facets() {
            for m in 0..D {
                let mut key = f.vertices.to_vec();
                key.remove(m);
                key.sort_unstable();
                *ridges.entry(key).or_insert(0) += 1;
            }
        }
        assert!(ridges.values().all(|&c| c == 2), "open boundary");
    }

    #[test]
    fn square_with_inner_and_edge_points() {
        let mut pts = vec![[0.0, 0.0], [2.0, 0.0], [2.0, 1.0], [0.0, 1.0], [1.0, 0.0], [2.0, 0.5]];
        let mut r = rng(1);
        for _ in 0..50 {
            pts.push([r.random_range(0.0..2.0), r.random_range(0.0..1.0)]);
        }
        let h = full(&pts);
        check_convex(&h, &pts);
        assert_eq!(h.facets().len(), 4);
        assert!((h.volume() - 2.0).abs() < 1e-12);
        assert!((h.depth(&[1.0, 0.5]) - 0.5).abs() < 1e-12);
        assert!((h.depth(&[0.5, 0.25]) - 0.25).abs() < 1e-12);
        assert!(h.depth(&[3.0, 0.5]) < 0.0);
    }

    #[test]
    fn cube_3d_with_face_points() {
        let mut pts: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    (i & 1) as f64 * 2.0 - 1.0,
                    ((i >> 1) & 1) as f64 * 2.0 - 1.0,
                    ((i >> 2) & 1) as f64 * 2.0 - 1.0,
                ]
            })
            .collect();
        let mut r = rng(2);
        for _ in 0..200 {
            let mut p = [r.random_range(-1.0..1.0), r.random_range(-1.0..1.0), r.random_range(-1.0..1.0)];
            if r.random_bool(0.3) {
                let axis = r.random_range(0..3);
                p[axis] = if r.random_bool(0.5) { 1.0 } else { -1.0 };
            }
            pts.push(p);
        }
        let h = full(&pts);
        check_convex(&h, &pts);
        assert!((h.volume() - 8.0).abs() < 1e-9, "{}", h.volume());
        assert!((h.depth(&[0.0; 3]) - 1.0).abs() < 1e-9);
        assert!((h.depth(&[0.5, 0.0, 0.0]) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn hypercube_6d() {
        let mut pts: Vec<[f64; 6]> =
            (0..64).map(|i| std::array::from_fn(|k| if (i >> k) & 1 == 1 { 1.0 } else { -1.0 })).collect();
        let mut r = rng(3);
        for _ in 0..100 {
            pts.push(std::array::from_fn(|_| r.random_range(-1.0..1.0)));
        }
        let h = full(&pts);
        check_convex(&h, &pts);
        assert!((h.volume() - 64.0).abs() < 1e-8, "{}", h.volume());
        assert!((h.depth(&[0.0; 6]) - 1.0).abs() < 1e-9);
        let x = [0.2, -0.3, 0.1, 0.0, 0.6, -0.1];
        assert!((h.depth(&x) - 0.4).abs() < 1e-9);
    }

    #[test]
    fn cross_polytope_6d_rotated_and_shifted() {
        // The 6-D cross-polytope: volume 2^6 / 6!, inradius 1 / sqrt(6); a random orthogonal
        // transform and a shift change neither.
        let mut r = rng(4);
        let q: Vec<[f64; 6]> = (0..6).map(|_| std::array::from_fn(|_| r.random_range(-1.0..1.0))).collect();
        // Orthonormalise rows.
        let mut basis: Vec<[f64; 6]> = Vec::new();
        for row in q.iter() {
            let res = residual(row, &basis);
            basis.push(scale(&res, 1.0 / norm2(&res).sqrt()));
        }
        let shift = [0.3, -1.0, 2.0, 0.5, 0.0, 1.5];
        let mut pts = Vec::new();
        for b in &basis {
            for s in [1.0, -1.0] {
                pts.push(std::array::from_fn(|k| shift[k] + s * b[k]));
            }
        }
        let h = full(&pts);
        check_convex(&h, &pts);
        assert_eq!(h.facets().len(), 64);
        assert!((h.volume() - 64.0 / 720.0).abs() < 1e-12);
        assert!((h.depth(&shift) - 1.0 / 6f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn random_sphere_points_6d_order_invariant() {
        let mut r = rng(5);
        let mut pts: Vec<[f64; 6]> = (0..60)
            .map(|_| {
                let v: [f64; 6] = std::array::from_fn(|_| r.random_range(-1.0..1.0));
                scale(&v, 1.0 / norm2(&v).sqrt())
            })
            .collect();
        let a = full(&pts);
        check_convex(&a, &pts);
        // Every point on the sphere is a vertex of the hull.
        let mut used = vec![false; pts.len()];
        for f in a.facets() {
            for &v in &f.vertices {
                used[v as usize] = true;
            }
        }
        assert!(used.iter().all(|&u| u));
        pts.reverse();
        let b = full(&pts);
        check_convex(&b, &pts);
        assert!((a.volume() - b.volume()).abs() < 1e-12 * a.volume().max(1.0));
        assert!((a.depth(&[0.0; 6]) - b.depth(&[0.0; 6])).abs() < 1e-12);
        // Hull of points on the unit sphere lies inside the unit ball (6-D volume pi^3/6).
        assert!(a.volume() < std::f64::consts::PI.powi(3) / 6.0);
    }

    #[test]
    fn flat_sets_report_rank() {
        // Points in a 4-D affine subspace of R^6.
        let mut r = rng(6);
        let pts: Vec<[f64; 6]> = (0..40)
            .map(|_| {
                let (a, b, c, d) = (
                    r.random_range(-1.0..1.0),
                    r.random_range(-1.0..1.0),
                    r.random_range(-1.0..1.0),
                    r.random_range(-1.0..1.0),
                );
                [a, b, c, d, 0.5, a + b]
            })
            .collect();
        assert!(matches!(convex_hull(&pts).unwrap(), HullShape::Flat { rank: 4 }));
        assert!(matches!(convex_hull::<6>(&[]).unwrap(), HullShape::Flat { rank: 0 }));
        assert!(matches!(convex_hull(&[[1.0; 6]; 3]).unwrap(), HullShape::Flat { rank: 0 }));
        let two = [[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
        assert!(matches!(convex_hull(&two).unwrap(), HullShape::Flat { rank: 1 }));
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let mut pts = vec![[0.0; 3]; 5];
        pts[3][1] = f64::NAN;
        assert_eq!(convex_hull(&pts).unwrap_err(), HullError::NonFinite { index: 3 });
    }

    #[test]
    fn builder_reuse_gives_same_result() {
        let mut r = rng(7);
        let mut b = HullBuilder::<6>::new();
        for _ in 0..5 {
            let pts: Vec<[f64; 6]> =
                (0..30).map(|_| std::array::from_fn(|_| r.random_range(-1.0..1.0))).collect();
            let (HullShape::Full(x), HullShape::Full(y)) =
                (b.build(&pts).unwrap(), convex_hull(&pts).unwrap())
            else {
                panic!("flat")
            };
            assert_eq!(x.facets().len(), y.facets().len());
            assert!((x.volume() - y.volume()).abs() < 1e-14);
            check_convex(&x, &pts);
        }
    }
}
