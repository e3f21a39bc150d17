//! The implicit decoder on the host: trilinear feature interpolation and the residual MLP in
//! plain Rust, for inference.
//!
//! Why by hand: mesh extraction decodes a few hundred thousand query points per object, and
//! through burn's tensor ops each chunk gathers an `[8 Q, F]` corner tensor and materialises
//! every layer's activations, which made decoding the slowest stage of depth -> mesh (0.95 s of
//! 1.0 s at 128^3 on 2 cores). The MLP is tiny (width 32), so a per-point loop with the weights
//! in L1 and rayon over chunks does the same arithmetic without the tensor traffic. The tensor
//! path stays the reference: `host_decoder_matches_the_network` checks the two agree.

use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;

use crate::grid::corners;

/// Points per parallel task.
const CHUNK: usize = 512;

/// A dense layer `y = x W + b` (`W` is `[d_in, d_out]` row-major, burn's layout).
#[derive(Debug, Clone)]
pub(crate) struct HostLinear {
    pub d_in: usize,
    pub d_out: usize,
    pub w: Vec<f32>,
    pub b: Option<Vec<f32>>,
}

impl HostLinear {
    /// `y = x W + b` for one row; `relu_in` applies ReLU to `x` first.
    #[inline]
    fn apply(&self, x: &[f32], relu_in: bool, y: &mut [f32]) {
        match &self.b {
            Some(b) => y.copy_from_slice(b),
            None => y.fill(0.0),
        }
        for (i, &xi) in x.iter().enumerate() {
            let xi = if relu_in { xi.max(0.0) } else { xi };
            if xi == 0.0 {
                continue;
            }
            let row = &self.w[i * self.d_out..(i + 1) * self.d_out];
            for (yo, &w) in y.iter_mut().zip(row) {
                *yo += xi * w;
            }
        }
    }
}

/// A residual block `x + fc1(relu(fc0(relu(x))))` (with a linear shortcut when the widths differ).
#[derive(Debug, Clone)]
pub(crate) struct HostResBlock {
    pub fc0: HostLinear,
    pub fc1: HostLinear,
    pub shortcut: Option<HostLinear>,
}

/// The implicit decoder's weights: `fc_in([features, point])`, residual blocks, `fc_out(relu(x))`.
#[derive(Debug, Clone)]
pub(crate) struct HostMlp {
    pub fc_in: HostLinear,
    pub blocks: Vec<HostResBlock>,
    pub fc_out: HostLinear,
}

/// Per-task scratch buffers (no allocation per point).
struct Scratch {
    input: Vec<f32>,
    x: Vec<f32>,
    h: Vec<f32>,
    dx: Vec<f32>,
    s: Vec<f32>,
}

impl HostMlp {
    fn scratch(&self) -> Scratch {
        let w =
            self.blocks.iter().map(|b| b.fc1.d_out.max(b.fc0.d_out)).max().unwrap_or(0).max(self.fc_in.d_out);
        Scratch {
            input: vec![0.0; self.fc_in.d_in],
            x: vec![0.0; w],
            h: vec![0.0; w],
            dx: vec![0.0; w],
            s: vec![0.0; w],
        }
    }

    /// Occupancy probabilities of `points` (normalised frame) on the feature grid `grid`
    /// (`[G^3, F]`, cell-major, resolution `g`), in parallel.
    pub fn decode(&self, grid: &[f32], g: usize, points: &[Vec3]) -> Vec<f32> {
        let f = self.fc_in.d_in - 3;
        let mut out = vec![0.0f32; points.len()];
        out.par_chunks_mut(CHUNK).zip(points.par_chunks(CHUNK)).for_each(|(out, pts)| {
            let mut s = self.scratch();
            for (o, p) in out.iter_mut().zip(pts) {
                interpolate(grid, g, f, *p, &mut s.input[..f]);
                s.input[f..].copy_from_slice(&[p.x, p.y, p.z]);
                *o = sigmoid(self.logit(&mut s));
            }
        });
        out
    }

    fn logit(&self, s: &mut Scratch) -> f32 {
        let mut w = self.fc_in.d_out;
        self.fc_in.apply(&s.input, false, &mut s.x[..w]);
        for b in &self.blocks {
            let (h, o) = (b.fc0.d_out, b.fc1.d_out);
            b.fc0.apply(&s.x[..w], true, &mut s.h[..h]);
            b.fc1.apply(&s.h[..h], true, &mut s.dx[..o]);
            match &b.shortcut {
                Some(sc) => {
                    sc.apply(&s.x[..w], false, &mut s.s[..o]);
                    for i in 0..o {
                        s.x[i] = s.s[i] + s.dx[i];
                    }
                }
                None => {
                    for i in 0..o {
                        s.x[i] += s.dx[i];
                    }
                }
            }
            w = o;
        }
        let mut y = [0.0f32; 1];
        self.fc_out.apply(&s.x[..w], true, &mut y);
        y[0]
    }
}

/// Trilinear interpolation of the `[G^3, F]` grid at `p` (the corners of
/// [`crate::grid::corners`], as the tensor path's [`crate::grid::TrilinearPlan`]).
#[inline]
fn interpolate(grid: &[f32], g: usize, f: usize, p: Vec3, out: &mut [f32]) {
    out.fill(0.0);
    for (cell, w) in corners(p, g) {
        for (o, &v) in out.iter_mut().zip(&grid[cell * f..(cell + 1) * f]) {
            *o += w * v;
        }
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// `[1, F, G, G, G]` feature values (channel-major, as the tensor's data) -> `[G^3, F]`.
pub(crate) fn cell_major(values: &[f32], f: usize, g: usize) -> Vec<f32> {
    let cells = g * g * g;
    let mut out = vec![0.0f32; cells * f];
    for c in 0..f {
        for (cell, &v) in values[c * cells..(c + 1) * cells].iter().enumerate() {
            out[cell * f + c] = v;
        }
    }
    out
}
