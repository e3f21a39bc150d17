//! `shapegrasp mesh occupancy` and `shapegrasp mesh queries`: occupancy labels and the query sets
//! of Algorithm 1 (see `shapegrasp_geometry::occupancy` and `shapegrasp_geometry::queries`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::{NpzBuilder, read_points, write_npy};
use shapegrasp_geometry::occupancy::Occupancy;
use shapegrasp_geometry::queries::{QueryConfig, sample_queries_with};

/// Points labelled per pass, so the label buffer stays small for huge inputs.
const STREAM: usize = 1 << 20;

/// Arguments of `mesh occupancy`.
#[derive(Args, Debug)]
pub struct OccupancyArgs {
    /// The mesh (PLY, OBJ, STL or OFF).
    #[arg(long)]
    mesh: PathBuf,
    /// Query points: .npy, float32 or float64, shape (N, 3), in the mesh's own frame.
    #[arg(long)]
    points: PathBuf,
    /// Output .npy: uint8, shape (N,), 1 = inside (generalized winding number > 0.5).
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `mesh queries`.
///
/// The mesh is first normalised (bounding box centred at the origin, longest side 1); all points
/// are in that frame. The .npz holds (N = points per set):
///   uniform_points (N,3) f32, uniform_occupancies;
///   noisy_points (N,3) f32, noisy_occupancies, noise_sigmas (K,) f32 (N/K points per sigma,
///   in order);
///   ball_points (N,3) f32, ball_occupancies, ball_radii (B,) f32 (N/B points per radius, in order);
///   surface_points (N,3) f32, surface_normals (N,3) f32;
///   normalization_center (3,) f32, normalization_scale (1,) f32 (normalised = (metres - center) * scale).
/// Occupancies are bit-packed like Occupancy Networks (np.packbits, uint8 (ceil(N/8),); unpack with
/// np.unpackbits(a)[:N]); with --unpacked they are uint8 (N,), 1 = inside.
#[derive(Args, Debug)]
pub struct QueriesArgs {
    /// The mesh (PLY, OBJ, STL or OFF), in any frame.
    #[arg(long)]
    mesh: PathBuf,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output .npz.
    #[arg(long)]
    out: PathBuf,
    /// Padding of the uniform cube [-0.5 - p/2, 0.5 + p/2]^3.
    #[arg(long, default_value_t = 0.1)]
    padding: f32,
    /// Uniform points.
    #[arg(long, default_value_t = 100_000)]
    n_uniform: usize,
    /// Noise standard deviations, comma-separated (default: 10 log-spaced from 0.001 to 0.25).
    #[arg(long, value_delimiter = ',')]
    sigmas: Option<Vec<f32>>,
    /// Noisy surface points per sigma.
    #[arg(long, default_value_t = 10_000)]
    n_per_sigma: usize,
    /// Ball radii, comma-separated (default: 5 from 0.5 to sqrt(3) * 0.55).
    #[arg(long, value_delimiter = ',')]
    radii: Option<Vec<f32>>,
    /// Points per ball.
    #[arg(long, default_value_t = 100_000)]
    n_per_ball: usize,
    /// Clean surface points (with normals).
    #[arg(long, default_value_t = 100_000)]
    n_surface: usize,
    /// Store occupancies as uint8 (N,) instead of bit-packed.
    #[arg(long)]
    unpacked: bool,
}

/// Runs `mesh occupancy`.
pub fn occupancy(a: OccupancyArgs) -> Result<()> {
    let mesh = load_mesh(&a.mesh)?;
    let points = read_points(&a.points)?;
    let occ =
        Occupancy::new(&mesh).with_context(|| format!("{}: cannot build occupancy", a.mesh.display()))?;
    let mut labels = Vec::with_capacity(points.len());
    let mut buf = vec![false; STREAM.min(points.len())];
    for chunk in points.chunks(STREAM) {
        let out = &mut buf[..chunk.len()];
        occ.contains_into(chunk, out);
        labels.extend(out.iter().map(|&b| b as u8));
    }
    write_npy(&a.out, &[labels.len()], &labels)?;
    let inside = labels.iter().filter(|&&l| l == 1).count();
    tracing::info!("{} points, {inside} inside -> {}", labels.len(), a.out.display());
    Ok(())
}

/// `np.packbits` (big bit order).
fn packbits(bits: &[bool]) -> Vec<u8> {
    bits.chunks(8)
        .map(|c| c.iter().enumerate().fold(0u8, |acc, (i, &b)| acc | ((b as u8) << (7 - i))))
        .collect()
}

/// Runs `mesh queries`.
pub fn queries(a: QueriesArgs) -> Result<()> {
    let mut mesh = load_mesh(&a.mesh)?;
    let norm = mesh.normalize().with_context(|| format!("{}: cannot normalise", a.mesh.display()))?;
    let defaults = QueryConfig::default();
    let config = QueryConfig {
        padding: a.padding,
        n_uniform: a.n_uniform,
        noise_sigmas: a.sigmas.unwrap_or(defaults.noise_sigmas),
        n_per_sigma: a.n_per_sigma,
        ball_radii: a.radii.unwrap_or(defaults.ball_radii),
        n_per_ball: a.n_per_ball,
        n_surface: a.n_surface,
    };
    let occ =
        Occupancy::new(&mesh).with_context(|| format!("{}: cannot build occupancy", a.mesh.display()))?;
    let q = sample_queries_with(&mesh, &occ, &config, a.seed)?;
    let mut npz = NpzBuilder::new();
    for (name, set) in [("uniform", &q.uniform), ("noisy", &q.noisy), ("ball", &q.balls)] {
        npz.add_points(&format!("{name}_points"), &set.points)?;
        let occ_name = format!("{name}_occupancies");
        if a.unpacked {
            let bytes: Vec<u8> = set.occupancies.iter().map(|&b| b as u8).collect();
            npz.add(&occ_name, &[bytes.len()], &bytes)?;
        } else {
            let packed = packbits(&set.occupancies);
            npz.add(&occ_name, &[packed.len()], &packed)?;
        }
    }
    npz.add("noise_sigmas", &[q.noise_sigmas.len()], &q.noise_sigmas)?;
    npz.add("ball_radii", &[q.ball_radii.len()], &q.ball_radii)?;
    npz.add_points("surface_points", &q.surface_points)?;
    npz.add_points("surface_normals", &q.surface_normals)?;
    npz.add("normalization_center", &[3], &norm.center.to_array())?;
    npz.add("normalization_scale", &[1], &[norm.scale])?;
    npz.write(&a.out)?;
    tracing::info!(
        "{} uniform, {} noisy, {} ball, {} surface points -> {}",
        q.uniform.points.len(),
        q.noisy.points.len(),
        q.balls.points.len(),
        q.surface_points.len(),
        a.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::packbits;

    #[test]
    fn packbits_matches_numpy() {
        // np.packbits([1,0,1,1,0,0,0,0, 1]) == [176, 128]
        let bits = [true, false, true, true, false, false, false, false, true];
        assert_eq!(packbits(&bits), vec![176, 128]);
        assert!(packbits(&[]).is_empty());
    }
}
