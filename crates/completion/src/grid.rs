//! Point <-> grid operations burn lacks: scatter-mean pooling of point features into grid cells
//! and trilinear interpolation of a grid at query points.
//!
//! Conventions: points are in the normalised frame `[-0.5, 0.5]^3`; a grid `[B, C, G, G, G]` has
//! axes (x, y, z) in that order and its values sit at cell centres `(i + 0.5) / G - 0.5`. The flat
//! cell index of `(ix, iy, iz)` in example `b` is `((b * G + ix) * G + iy) * G + iz`.
//! Index and weight computation happens on the host (positions need no gradient); the feature
//! gather/scatter happens in burn with autodiff.

use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use shapegrasp_geometry::math::Vec3;

/// The cell (per axis) containing coordinate `x`, clamped into `[0, g)`.
#[inline]
pub fn cell_of(x: f32, g: usize) -> usize {
    let u = ((x + 0.5) * g as f32).floor();
    (u.max(0.0) as usize).min(g - 1)
}

/// The flat cell index of point `p` of example `b` on a grid of resolution `g`.
#[inline]
pub fn flat_cell(b: usize, p: Vec3, g: usize) -> usize {
    ((b * g + cell_of(p.x, g)) * g + cell_of(p.y, g)) * g + cell_of(p.z, g)
}

/// Lower corner and fractional offset of trilinear interpolation along one axis; coordinates
/// beyond the outermost cell centres clamp to the border value.
#[inline]
pub fn axis_weights(x: f32, g: usize) -> (usize, f32) {
    if g == 1 {
        return (0, 0.0);
    }
    let u = ((x + 0.5) * g as f32 - 0.5).clamp(0.0, (g - 1) as f32);
    let i0 = (u.floor() as usize).min(g - 2);
    (i0, u - i0 as f32)
}

/// The 8 corner cells (flat index `(x * g + y) * g + z` in a `g^3` grid) and trilinear weights
/// of `p` (normalised frame), corner `c` taking the upper cell along x, y, z where bits 4, 2, 1
/// of `c` are set; the weights sum to 1.
#[inline]
pub fn corners(p: Vec3, g: usize) -> [(usize, f32); 8] {
    let (x0, tx) = axis_weights(p.x, g);
    let (y0, ty) = axis_weights(p.y, g);
    let (z0, tz) = axis_weights(p.z, g);
    let step = |i0: usize, t: f32, hi: bool| -> (usize, f32) {
        if hi { ((i0 + 1).min(g - 1), t) } else { (i0, 1.0 - t) }
    };
    std::array::from_fn(|c| {
        let (ix, wx) = step(x0, tx, c & 4 != 0);
        let (iy, wy) = step(y0, ty, c & 2 != 0);
        let (iz, wz) = step(z0, tz, c & 1 != 0);
        ((ix * g + iy) * g + iz, wx * wy * wz)
    })
}

/// Host-side plan of a trilinear interpolation: for each query the 8 corner cells and weights.
#[derive(Debug, Clone)]
pub struct TrilinearPlan {
    /// Flat corner indices, corner-major: `indices[c * q + j]` is corner `c` of query `j`.
    pub indices: Vec<i64>,
    /// Weights, laid out as `indices`; the 8 weights of a query sum to 1.
    pub weights: Vec<f32>,
    /// Number of queries.
    pub queries: usize,
}

impl TrilinearPlan {
    /// Plans the interpolation of `points` (query `j` belongs to example `batch[j]`) on a grid of
    /// resolution `g`.
    pub fn new(points: &[Vec3], batch: &[usize], g: usize) -> Self {
        let q = points.len();
        let mut indices = vec![0i64; 8 * q];
        let mut weights = vec![0f32; 8 * q];
        for (j, (p, &b)) in points.iter().zip(batch).enumerate() {
            for (c, (cell, w)) in corners(*p, g).into_iter().enumerate() {
                indices[c * q + j] = (b * g * g * g + cell) as i64;
                weights[c * q + j] = w;
            }
        }
        Self { indices, weights, queries: q }
    }

    /// Samples `grid` (`[B, C, G, G, G]`) at the planned queries: `[Q, C]`.
    pub fn sample(&self, grid: Tensor<5>) -> Tensor<2> {
        let [b, c, g, _, _] = grid.dims();
        let device = grid.device();
        let flat = grid.reshape([b, c, g * g * g]).swap_dims(1, 2).reshape([b * g * g * g, c]);
        let idx =
            Tensor::<1, Int>::from_data(TensorData::new(self.indices.clone(), [8 * self.queries]), &device);
        let w = Tensor::<2>::from_data(TensorData::new(self.weights.clone(), [8 * self.queries, 1]), &device);
        let corners = flat.select(0, idx) * w;
        corners.reshape([8, self.queries, c]).sum_dim(0).reshape([self.queries, c])
    }
}

/// Host-side plan of a scatter-mean of point features into grid cells.
#[derive(Debug, Clone)]
pub struct PoolPlan {
    /// Flat cell index of every point.
    pub cells: Vec<i64>,
    /// `1 / max(count, 1)` per cell (`[B * G^3]`).
    pub inv_count: Vec<f32>,
    /// Number of cells `B * G^3`.
    pub num_cells: usize,
}

impl PoolPlan {
    /// Plans pooling `points` (point `j` of example `batch[j]`, `batch_size` examples) on a grid
    /// of resolution `g`.
    pub fn new(points: &[Vec3], batch: &[usize], batch_size: usize, g: usize) -> Self {
        let num_cells = batch_size * g * g * g;
        let mut count = vec![0u32; num_cells];
        let cells: Vec<i64> = points
            .iter()
            .zip(batch)
            .map(|(&p, &b)| {
                let c = flat_cell(b, p, g);
                count[c] += 1;
                c as i64
            })
            .collect();
        let inv_count = count.iter().map(|&n| 1.0 / n.max(1) as f32).collect();
        Self { cells, inv_count, num_cells }
    }

    /// Device tensor of the point cells.
    pub fn cell_tensor(&self, device: &Device) -> Tensor<1, Int> {
        Tensor::from_data(TensorData::new(self.cells.clone(), [self.cells.len()]), device)
    }

    /// Mean of the point features `[P, C]` per cell: `[B * G^3, C]` (zero in empty cells), by
    /// scatter-add and division by the counts (its gradient is well defined, unlike scatter-max).
    pub fn mean(&self, features: Tensor<2>, cells: Tensor<1, Int>) -> Tensor<2> {
        let [_, c] = features.dims();
        let device = features.device();
        let sum = Tensor::<2>::zeros([self.num_cells, c], &device).select_assign(
            0,
            cells,
            features,
            IndexingUpdateOp::Add,
        );
        let inv =
            Tensor::<2>::from_data(TensorData::new(self.inv_count.clone(), [self.num_cells, 1]), &device);
        sum * inv
    }
}

/// Turns per-cell rows `[B * G^3, C]` into a grid `[B, C, G, G, G]`.
pub fn rows_to_grid(rows: Tensor<2>, batch_size: usize, g: usize) -> Tensor<5> {
    let [_, c] = rows.dims();
    rows.reshape([batch_size, g * g * g, c]).swap_dims(1, 2).reshape([batch_size, c, g, g, g])
}

/// Turns a grid `[B, C, G, G, G]` into per-cell rows `[B * G^3, C]`.
pub fn grid_to_rows(grid: Tensor<5>) -> Tensor<2> {
    let [b, c, g, _, _] = grid.dims();
    grid.reshape([b, c, g * g * g]).swap_dims(1, 2).reshape([b * g * g * g, c])
}
