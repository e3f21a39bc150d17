//! Query points with occupancy labels for training and evaluating the completion network (the
//! paper's Algorithm 1).
//!
//! For a mesh in the normalised frame (bounding box centred at the origin, longest side 1; see
//! [`crate::mesh::Normalization`]), [`sample_queries`] draws, with the counts of
//! [`QueryConfig::default`]:
//! - `uniform`: 100,000 points uniform in the padded cube `[-0.5 - p/2, 0.5 + p/2]^3`, padding
//!   `p = 0.1` (so `[-0.55, 0.55]^3`), as Occupancy Networks do;
//! - `noisy`: for each of 10 noise levels `sigma` log-spaced from 0.001 to 0.25, 10,000 surface
//!   points plus isotropic Gaussian noise `N(0, sigma^2 I)`; stored sigma by sigma (the first
//!   10,000 points have the first sigma, and so on);
//! - `balls`: for each of 5 radii linearly spaced from 0.5 to `sqrt(3) * 0.55` (the padded
//!   cube's corner, so rotated objects keep labelled space around them), 100,000 points uniform in
//!   the ball of that radius centred at the origin; stored radius by radius;
//! - `surface`: 100,000 clean area-weighted surface points with their face normals (for metrics).
//!
//! Surface points come from [`crate::sample::sample_surface`].
//!
//! Every labelled set is labelled by [`Occupancy`] (`true` = inside). Results depend only on the
//! seed and the configuration, not on the number of threads: each strategy and each chunk of
//! [`CHUNK`] points draws from its own stream ([`crate::rng::stream`]).
//!
//! # Occupancy convention
//! Occupancies are booleans here (`true` = inside the surface, winding number > 0.5). Files
//! written by the CLI store them bit-packed as Occupancy Networks do (`np.packbits`, big bit order:
//! point 0 is the most significant bit of byte 0; unpack with `np.unpackbits(a)[:n]`).

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::Mesh;
use crate::occupancy::Occupancy;
use crate::rng;
use crate::sample::sample_surface;

/// Points drawn per independent random stream.
pub const CHUNK: usize = 4096;

/// Counts and extents of the query sets; `Default` is the paper's configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct QueryConfig {
    /// Padding of the uniform cube: points in `[-0.5 - padding/2, 0.5 + padding/2]^3`.
    pub padding: f32,
    /// Number of uniform points.
    pub n_uniform: usize,
    /// Standard deviations of the surface noise (normalised units).
    pub noise_sigmas: Vec<f32>,
    /// Noisy points per sigma.
    pub n_per_sigma: usize,
    /// Radii of the balls centred at the origin (normalised units).
    pub ball_radii: Vec<f32>,
    /// Points per ball.
    pub n_per_ball: usize,
    /// Clean surface points (with normals).
    pub n_surface: usize,
}

impl Default for QueryConfig {
    fn default() -> Self {
        Self {
            padding: 0.1,
            n_uniform: 100_000,
            noise_sigmas: logspace(0.001, 0.25, 10),
            n_per_sigma: 10_000,
            ball_radii: linspace(0.5, 3f32.sqrt() * 0.55, 5),
            n_per_ball: 100_000,
            n_surface: 100_000,
        }
    }
}

impl QueryConfig {
    /// The default extents with small counts (1,000 uniform, 100 per sigma, 1,000 per ball,
    /// 1,000 surface points), for tests.
    pub fn small() -> Self {
        Self { n_uniform: 1000, n_per_sigma: 100, n_per_ball: 1000, n_surface: 1000, ..Self::default() }
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(GeometryError::invalid("query config", m));
        if !(self.padding.is_finite() && self.padding >= 0.0) {
            return bad(format!("padding {} must be finite and >= 0", self.padding));
        }
        if let Some(s) = self.noise_sigmas.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
            return bad(format!("noise sigma {s} must be finite and >= 0"));
        }
        if let Some(r) = self.ball_radii.iter().find(|r| !(r.is_finite() && **r > 0.0)) {
            return bad(format!("ball radius {r} must be finite and > 0"));
        }
        Ok(())
    }
}

/// `n` values from `a` to `b` inclusive, evenly spaced.
pub fn linspace(a: f32, b: f32, n: usize) -> Vec<f32> {
    match n {
        0 => vec![],
        1 => vec![a],
        _ => (0..n).map(|i| a + (b - a) * i as f32 / (n - 1) as f32).collect(),
    }
}

/// `n` values from `a` to `b` inclusive (both > 0), evenly spaced in log.
pub fn logspace(a: f32, b: f32, n: usize) -> Vec<f32> {
    linspace(a.ln(), b.ln(), n).into_iter().map(f32::exp).collect()
}

/// Points with their occupancy labels.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LabelledPoints {
    /// Points (normalised frame).
    pub points: Vec<Vec3>,
    /// `true` = inside.
    pub occupancies: Vec<bool>,
}

/// The query sets of one object (see the module docs for their layout).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QuerySet {
    /// Uniform points in the padded cube.
    pub uniform: LabelledPoints,
    /// Noisy surface points, `n_per_sigma` per sigma in the order of `noise_sigmas`.
    pub noisy: LabelledPoints,
    /// The sigmas of `noisy`.
    pub noise_sigmas: Vec<f32>,
    /// Points uniform in balls, `n_per_ball` per radius in the order of `ball_radii`.
    pub balls: LabelledPoints,
    /// The radii of `balls`.
    pub ball_radii: Vec<f32>,
    /// Clean surface points.
    pub surface_points: Vec<Vec3>,
    /// Unit face normals at `surface_points`.
    pub surface_normals: Vec<Vec3>,
}

/// Stream ids per strategy (high bits), so strategies never share random numbers.
const UNIFORM: u64 = 1 << 40;
const NOISY: u64 = 2 << 40;
const BALLS: u64 = 3 << 40;
const SURFACE: u64 = 4 << 40;

/// Draws and labels the query sets of a normalised `mesh` (builds the [`Occupancy`] once).
pub fn sample_queries(mesh: &Mesh, config: &QueryConfig, seed: u64) -> Result<QuerySet> {
    let occ = Occupancy::new(mesh)?;
    sample_queries_with(mesh, &occ, config, seed)
}

/// Like [`sample_queries`] with an occupancy built beforehand from the same mesh.
pub fn sample_queries_with(
    mesh: &Mesh,
    occ: &Occupancy,
    config: &QueryConfig,
    seed: u64,
) -> Result<QuerySet> {
    config.validate()?;
    let half = 0.5 + 0.5 * config.padding;
    let uniform = generate(config.n_uniform, seed, UNIFORM, |rng, _| {
        Vec3::new(
            rng.random_range(-half..=half),
            rng.random_range(-half..=half),
            rng.random_range(-half..=half),
        )
    });
    let n_noisy = config.n_per_sigma * config.noise_sigmas.len();
    let on_surface = sample_surface(mesh, n_noisy, sub_seed(seed, NOISY))?.points;
    let noisy = generate(n_noisy, seed, NOISY, |rng, i| {
        on_surface[i] + config.noise_sigmas[i / config.n_per_sigma] * gaussian3(rng)
    });
    let mut balls = Vec::with_capacity(config.n_per_ball * config.ball_radii.len());
    for (k, &radius) in config.ball_radii.iter().enumerate() {
        balls.extend(generate(config.n_per_ball, seed, BALLS | (k as u64) << 32, |rng, _| {
            // Direction from an isotropic Gaussian, radius with density ~ r^2.
            let d = loop {
                let g = gaussian3(rng);
                if g.length_squared() > 1e-12 {
                    break g.normalize();
                }
            };
            d * (radius * rng.random::<f32>().cbrt())
        }));
    }
    let surface = sample_surface(mesh, config.n_surface, sub_seed(seed, SURFACE))?;
    let label = |points: Vec<Vec3>| LabelledPoints { occupancies: occ.contains(&points), points };
    Ok(QuerySet {
        uniform: label(uniform),
        noisy: label(noisy),
        noise_sigmas: config.noise_sigmas.clone(),
        balls: label(balls),
        ball_radii: config.ball_radii.clone(),
        surface_points: surface.points,
        surface_normals: surface.normals,
    })
}

/// `n` items from `f`, chunk `c` drawing from stream `tag | c` of `seed` (thread-count independent).
fn generate<T, F>(n: usize, seed: u64, tag: u64, f: F) -> Vec<T>
where
    T: Send + Default + Clone,
    F: Fn(&mut rng::Rng, usize) -> T + Sync,
{
    let mut out = vec![T::default(); n];
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        let mut r = rng::stream(seed, tag | c as u64);
        for (i, o) in chunk.iter_mut().enumerate() {
            *o = f(&mut r, c * CHUNK + i);
        }
    });
    out
}

fn gaussian3(rng: &mut rng::Rng) -> Vec3 {
    let mut g = || -> f32 { StandardNormal.sample(rng) };
    Vec3::new(g(), g(), g())
}

/// A seed for sub-task `tag` of `seed` (independent of the chunk streams of [`generate`]).
fn sub_seed(seed: u64, tag: u64) -> u64 {
    use rand::Rng;
    rng::stream(seed, tag | (1 << 63)).next_u64()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    fn unit_sphere() -> Mesh {
        // A sphere of radius 0.5: its normalised frame is its own.
        primitives::icosphere(0.5, 4)
    }

    #[test]
    fn default_config_is_the_papers() {
        let c = QueryConfig::default();
        assert_eq!(
            (c.n_uniform, c.n_per_sigma, c.n_per_ball, c.n_surface),
            (100_000, 10_000, 100_000, 100_000)
        );
        assert_eq!(c.noise_sigmas.len(), 10);
        assert!((c.noise_sigmas[0] - 0.001).abs() < 1e-7 && (c.noise_sigmas[9] - 0.25).abs() < 1e-6);
        // Log-spaced: constant ratio (0.25 / 0.001)^(1/9).
        let ratio = 250f32.powf(1.0 / 9.0);
        assert!(c.noise_sigmas.windows(2).all(|w| (w[1] / w[0] - ratio).abs() < 1e-4));
        assert_eq!(c.ball_radii.len(), 5);
        assert!((c.ball_radii[4] - 0.952_627_9).abs() < 1e-5 && c.ball_radii[0] == 0.5);
    }

    #[test]
    fn sets_have_the_right_shape_distribution_and_labels() {
        let mesh = unit_sphere();
        let cfg = QueryConfig { n_uniform: 20_000, n_per_ball: 5000, ..QueryConfig::small() };
        let q = sample_queries(&mesh, &cfg, 7).unwrap();
        assert_eq!(q.uniform.points.len(), 20_000);
        assert_eq!(q.noisy.points.len(), 1000);
        assert_eq!(q.balls.points.len(), 25_000);
        assert_eq!(q.surface_points.len(), 1000);
        assert!(q.uniform.points.iter().all(|p| p.abs().max_element() <= 0.55));
        // Inside fraction of the cube: (4/3 pi 0.5^3) / 1.1^3, up to the icosphere's deficit.
        let frac = q.uniform.occupancies.iter().filter(|&&b| b).count() as f64 / 20_000.0;
        let expect = 4.0 / 3.0 * std::f64::consts::PI * 0.125 / 1.331;
        assert!((frac - expect).abs() < 0.012, "inside fraction {frac} vs {expect}");
        // Labels: inside iff |p| < 0.5 for points clear of the surface.
        for set in [&q.uniform, &q.noisy, &q.balls] {
            for (p, &o) in set.points.iter().zip(&set.occupancies) {
                if (p.length() - 0.5).abs() > 2e-3 {
                    assert_eq!(o, p.length() < 0.5, "{p}");
                }
            }
        }
        // Surface points lie on the sphere with outward normals.
        for (p, n) in q.surface_points.iter().zip(&q.surface_normals) {
            assert!((p.length() - 0.5).abs() < 2e-3 && n.dot(p.normalize()) > 0.99);
        }
        // Noise: the radial spread of each sigma's block is about sigma.
        for (k, &s) in q.noise_sigmas.iter().enumerate().filter(|(_, s)| **s < 0.1) {
            let block = &q.noisy.points[k * 100..(k + 1) * 100];
            let rms = (block.iter().map(|p| (p.length() - 0.5).powi(2)).sum::<f32>() / 100.0).sqrt();
            assert!(rms > 0.6 * s && rms < 1.5 * s + 1e-4, "sigma {s}: rms {rms}");
        }
        // Balls: radius r per block, density ~ r^2 (median radius = R / 2^(1/3)).
        for (k, &r) in q.ball_radii.iter().enumerate() {
            let mut radii: Vec<f32> =
                q.balls.points[k * 5000..(k + 1) * 5000].iter().map(|p| p.length()).collect();
            assert!(radii.iter().all(|&x| x <= r * 1.000_01));
            radii.sort_by(f32::total_cmp);
            let median = radii[2500];
            assert!((median / r - 0.5f32.cbrt()).abs() < 0.02, "ball {r}: median {median}");
        }
    }

    #[test]
    fn deterministic_and_thread_independent() {
        let mesh = unit_sphere();
        let cfg = QueryConfig { n_uniform: 3 * CHUNK + 17, ..QueryConfig::small() };
        let a = sample_queries(&mesh, &cfg, 3).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = pool.install(|| sample_queries(&mesh, &cfg, 3).unwrap());
        assert_eq!(a, b);
        let c = sample_queries(&mesh, &cfg, 4).unwrap();
        assert_ne!(a.uniform.points, c.uniform.points);
        // Different strategies use different streams.
        assert_ne!(a.surface_points[0], a.noisy.points[0]);
    }

    #[test]
    fn rejects_bad_configs() {
        let mesh = unit_sphere();
        let bad = [
            QueryConfig { padding: f32::NAN, ..QueryConfig::small() },
            QueryConfig { noise_sigmas: vec![0.01, -1.0], ..QueryConfig::small() },
            QueryConfig { ball_radii: vec![0.0], ..QueryConfig::small() },
        ];
        for c in bad {
            assert!(sample_queries(&mesh, &c, 0).is_err());
        }
        let empty =
            QueryConfig { n_uniform: 0, noise_sigmas: vec![], ball_radii: vec![], ..QueryConfig::small() };
        let q = sample_queries(&mesh, &empty, 0).unwrap();
        assert!(q.uniform.points.is_empty() && q.noisy.points.is_empty() && q.balls.points.is_empty());
    }
}
