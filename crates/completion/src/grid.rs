//! Point <-> grid operations burn lacks: scatter-mean pooling of point features into grid cells
//! and trilinear interpolation of a grid at query points.
//!
//! Conventions: points are in the normalised frame `[-0.5, 0.5]^3`; a grid `[B, C, G, G, G]` has
//! axes (x, y, z) in that order and its values sit at cell centres `(i + 0.5) / G - 0.5`. The flat
//! cell index of `(ix, iy, iz)` in example `b` is `((b * G + ix) * G + iy) * G + iz`.
//! Index and weight computation happens on the host (positions need no gradient); the feature
//! gather/scatter happens in burn with autodiff.

use burn::nn::PaddingConfig3d;
use burn::nn::conv::{Conv3d, ConvTranspose3d};
use burn::prelude::*;
use burn::tensor::IndexingUpdateOp;
use shapegrasp_geometry::math::Vec3;

/// A device tensor of indices.
fn index_tensor(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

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
        let idx = index_tensor(self.indices.clone(), &device);
        let w = Tensor::<2>::from_data(TensorData::new(self.weights.clone(), [8 * self.queries, 1]), &device);
        let corners = flat.select(0, idx) * w;
        corners.reshape([8, self.queries, c]).sum_dim(0).reshape([self.queries, c])
    }

    /// Samples the output of `up` (an [`crate::layers::up_conv3d`] layer: kernel 2, stride 2)
    /// applied to `coarse` (`[B, C_in, G/2, G/2, G/2]`, the plan made at the output's resolution
    /// `G`), without building that output: `[Q, C_out]`, equal to
    /// `self.sample(up.forward(coarse))` (tested).
    ///
    /// Why: output voxel `(2i + a, 2j + b, 2l + c)` of such a layer is the coarse voxel
    /// `(i, j, l)` times tap `(a, b, c)` of the weight plus the bias, so the samples need only
    /// the product of the coarse rows with the 8 taps (one GEMM) and a gather. The full-resolution
    /// output and its transposed convolution were the second most expensive part of a training
    /// step (`examples/layers.rs`).
    pub fn sample_upsampled(&self, coarse: Tensor<5>, up: &ConvTranspose3d) -> Tensor<2> {
        let [_, ci, h, _, _] = coarse.dims();
        let device = coarse.device();
        let weight = up.weight.val();
        let [_, co, _, _, _] = weight.dims();
        let (g, q) = (2 * h, self.queries);
        let g3 = g * g * g;
        // Every (corner, query) entry's coarse row and tap. The entries are grouped by tap and
        // each group padded to the largest (padding: row 0, weight 0, so it adds nothing, also
        // to the gradient), so that all taps are one batched GEMM `[8, M, C_in] x [8, C_in,
        // C_out]`. The 8 corners of a query have 8 different parities except at the border, so
        // the groups hold about Q entries each.
        let mut entries: [Vec<(i64, f32, i64)>; 8] = Default::default();
        for (e, (&i, &wt)) in self.indices.iter().zip(&self.weights).enumerate() {
            let i = i as usize;
            let (bi, cell) = (i / g3, i % g3);
            let (x, y, z) = (cell / (g * g), cell / g % g, cell % g);
            let row = (((bi * h + x / 2) * h + y / 2) * h + z / 2) as i64;
            entries[(x % 2) * 4 + (y % 2) * 2 + z % 2].push((row, wt, (e % q) as i64));
        }
        let m = entries.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let (mut rows, mut weights, mut query) =
            (Vec::with_capacity(8 * m), Vec::with_capacity(8 * m), Vec::with_capacity(8 * m));
        for group in &entries {
            for k in 0..m {
                let (r, wt, j) = group.get(k).copied().unwrap_or((0, 0.0, 0));
                rows.push(r);
                weights.push(wt);
                query.push(j);
            }
        }
        let gathered: Tensor<3> =
            grid_to_rows(coarse).select(0, index_tensor(rows, &device)).reshape([8, m, ci]);
        let taps: Tensor<3> = weight.reshape([ci, co, 8]).permute([2, 0, 1]);
        let w = Tensor::<2>::from_data(TensorData::new(weights, [8 * m, 1]), &device);
        let corners = gathered.matmul(taps).reshape([8 * m, co]) * w;
        let mut out = Tensor::<2>::zeros([q, co], &device).select_assign(
            0,
            index_tensor(query, &device),
            corners,
            IndexingUpdateOp::Add,
        );
        if let Some(bias) = &up.bias {
            // The 8 weights sum to 1: the bias of every corner adds up to one bias.
            out = out + bias.val().reshape([1, co]);
        }
        out
    }
}

/// Host-side plan of a scatter-mean of point features into the occupied cells of a grid.
///
/// Only occupied cells get a row: a single view's cloud fills a few percent of a `32^3` grid, and
/// the first convolution reads those rows directly ([`SparseConvPlan`]), so the dense grid of
/// mostly zeros is never built in training (see `examples/layers.rs`).
#[derive(Debug, Clone)]
pub struct PoolPlan {
    /// Row (index into [`Self::occupied`]) of every point.
    pub cells: Vec<i64>,
    /// Flat cell index (in `B * G^3`) of every row, ascending.
    pub occupied: Vec<usize>,
    /// `1 / count` per row.
    pub inv_count: Vec<f32>,
    /// Number of cells of the dense grid, `B * G^3`.
    pub num_cells: usize,
}

impl PoolPlan {
    /// Plans pooling `points` (point `j` of example `batch[j]`, `batch_size` examples) on a grid
    /// of resolution `g`.
    pub fn new(points: &[Vec3], batch: &[usize], batch_size: usize, g: usize) -> Self {
        let num_cells = batch_size * g * g * g;
        let flat: Vec<usize> = points.iter().zip(batch).map(|(&p, &b)| flat_cell(b, p, g)).collect();
        let mut occupied = flat.clone();
        occupied.sort_unstable();
        occupied.dedup();
        let mut count = vec![0u32; occupied.len()];
        let cells: Vec<i64> = flat
            .iter()
            .map(|c| {
                let row = occupied.binary_search(c).expect("every cell is in the occupied list");
                count[row] += 1;
                row as i64
            })
            .collect();
        let inv_count = count.iter().map(|&n| 1.0 / n.max(1) as f32).collect();
        Self { cells, occupied, inv_count, num_cells }
    }

    /// Device tensor of the point rows.
    pub fn cell_tensor(&self, device: &Device) -> Tensor<1, Int> {
        index_tensor(self.cells.clone(), device)
    }

    /// Mean of the point features `[P, C]` per occupied cell: `[occupied, C]`, by scatter-add and
    /// division by the counts (its gradient is well defined, unlike scatter-max).
    pub fn mean(&self, features: Tensor<2>, cells: Tensor<1, Int>) -> Tensor<2> {
        let [_, c] = features.dims();
        let device = features.device();
        let sum = Tensor::<2>::zeros([self.occupied.len(), c], &device).select_assign(
            0,
            cells,
            features,
            IndexingUpdateOp::Add,
        );
        let n = self.occupied.len();
        let inv = Tensor::<2>::from_data(TensorData::new(self.inv_count.clone(), [n, 1]), &device);
        sum * inv
    }

    /// The rows of occupied cells `[occupied, C]` spread onto the dense grid's rows
    /// `[B * G^3, C]` (zero in empty cells).
    pub fn dense(&self, rows: Tensor<2>) -> Tensor<2> {
        let [_, c] = rows.dims();
        let device = rows.device();
        let idx = index_tensor(self.occupied.iter().map(|&i| i as i64).collect(), &device);
        Tensor::<2>::zeros([self.num_cells, c], &device).select_assign(0, idx, rows, IndexingUpdateOp::Add)
    }
}

/// A `Conv3d`'s cubic kernel, stride and padding when the layer is one [`SparseConvPlan`] can
/// compute (cubic, symmetric padding, no dilation, no groups); `None` otherwise.
pub fn sparse_conv_shape(conv: &Conv3d) -> Option<(usize, usize, usize)> {
    let [k, k1, k2] = conv.kernel_size;
    let [s, s1, s2] = conv.stride;
    let PaddingConfig3d::Explicit(p, p1, p2) = conv.padding else { return None };
    (k == k1
        && k == k2
        && s == s1
        && s == s2
        && p == p1
        && p == p2
        && conv.dilation == [1; 3]
        && conv.groups == 1)
        .then_some((k, s, p))
}

/// Host-side plan of a convolution of a grid that is zero outside a few occupied cells.
///
/// Why by hand: burn has no sparse convolution. The first layer of the encoder convolves the
/// pooled point features, which are zero in ~97 % of the `32^3` cells, and as a dense im2col
/// convolution it was the most expensive layer of a training step (`examples/layers.rs`). Here
/// only the output voxels whose window holds an occupied cell are computed: their patches are
/// gathered from the occupied rows (a zero row standing for empty cells), multiplied by the
/// kernel in one GEMM and spread onto the output grid; all burn ops with autodiff. The result
/// equals the dense convolution (tested).
#[derive(Debug, Clone)]
pub struct SparseConvPlan {
    /// Per computed output voxel and tap, the input row (`occupied` = the zero row).
    patches: Vec<i64>,
    /// Flat index (in `B * O^3`) of every computed output voxel.
    outputs: Vec<i64>,
    /// Output resolution `O`.
    pub out_resolution: usize,
    batch_size: usize,
    k: usize,
    rows: usize,
}

impl SparseConvPlan {
    /// Plans convolving the rows of `pool`'s occupied cells (grid resolution `g`) with a cubic
    /// kernel `k`, stride `s`, padding `p`.
    pub fn new(pool: &PoolPlan, batch_size: usize, g: usize, k: usize, s: usize, p: usize) -> Self {
        let o = (g + 2 * p - k) / s + 1;
        let g3 = g * g * g;
        let rows = pool.occupied.len();
        // Row of every occupied cell of the dense grid (u32::MAX: empty).
        let mut row_of = vec![u32::MAX; pool.num_cells];
        for (n, &cell) in pool.occupied.iter().enumerate() {
            row_of[cell] = n as u32;
        }
        // Along one axis: the outputs whose window reads input coordinate x.
        let reached = |x: usize| {
            (0..k).filter_map(move |t| {
                (x + p).checked_sub(t).filter(|v| v % s == 0 && v / s < o).map(|v| v / s)
            })
        };
        let mut outputs: Vec<i64> = Vec::new();
        for &cell in &pool.occupied {
            let (b, c) = (cell / g3, cell % g3);
            for ox in reached(c / (g * g)) {
                for oy in reached(c / g % g) {
                    for oz in reached(c % g) {
                        outputs.push((((b * o + ox) * o + oy) * o + oz) as i64);
                    }
                }
            }
        }
        outputs.sort_unstable();
        outputs.dedup();
        let taps = k * k * k;
        let mut patches = Vec::with_capacity(outputs.len() * taps);
        let o3 = o * o * o;
        for &out in &outputs {
            let out = out as usize;
            let (b, v) = (out / o3, out % o3);
            let (ox, oy, oz) = (v / (o * o), v / o % o, v % o);
            for t in 0..taps {
                let (tx, ty, tz) = (t / (k * k), t / k % k, t % k);
                let at = |ov: usize, tv: usize| (ov * s + tv).checked_sub(p).filter(|&x| x < g);
                let row = match (at(ox, tx), at(oy, ty), at(oz, tz)) {
                    (Some(x), Some(y), Some(z)) => row_of[b * g3 + (x * g + y) * g + z],
                    _ => u32::MAX,
                };
                patches.push(if row == u32::MAX { rows as i64 } else { row as i64 });
            }
        }
        Self { patches, outputs, out_resolution: o, batch_size, k, rows }
    }

    /// Convolves the occupied rows `[occupied, C_in]` with `conv` (the layer the plan was made
    /// for): `[B, C_out, O, O, O]`, bias included.
    pub fn apply(&self, conv: &Conv3d, rows: Tensor<2>) -> Tensor<5> {
        let device = rows.device();
        let [n, ci] = rows.dims();
        debug_assert_eq!(n, self.rows);
        let weight = conv.weight.val();
        let [co, _, _, _, _] = weight.dims();
        let taps = self.k * self.k * self.k;
        // Patch columns ordered (tap, c_in), as the gathered rows below.
        let w = weight.reshape([co, ci, taps]).permute([2, 1, 0]).reshape([taps * ci, co]);
        let padded = Tensor::cat(vec![rows, Tensor::<2>::zeros([1, ci], &device)], 0);
        let idx = index_tensor(self.patches.clone(), &device);
        let m = self.outputs.len();
        let values = padded.select(0, idx).reshape([m, taps * ci]).matmul(w);
        let out_idx = index_tensor(self.outputs.clone(), &device);
        let o = self.out_resolution;
        let mut out = Tensor::<2>::zeros([self.batch_size * o * o * o, co], &device).select_assign(
            0,
            out_idx,
            values,
            IndexingUpdateOp::Add,
        );
        if let Some(bias) = &conv.bias {
            out = out + bias.val().reshape([1, co]);
        }
        rows_to_grid(out, self.batch_size, o)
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
