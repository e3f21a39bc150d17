//! `shapegrasp mesh occupancy` and `shapegrasp mesh queries`: occupancy labels and the query sets
//! of Algorithm 1 (see `shapegrasp_geometry::occupancy` and `shapegrasp_geometry::queries`).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::{read_points, write_npy};
use shapegrasp_geometry::queries::QueryConfig;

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
    let labels = shapegrasp::tools::occupancy_labels(&mesh, &points, &a.mesh.display().to_string())?;
    write_npy(&a.out, &[labels.len()], &labels)?;
    let inside = labels.iter().filter(|&&l| l == 1).count();
    tracing::info!("{} points, {inside} inside -> {}", labels.len(), a.out.display());
    Ok(())
}

/// Runs `mesh queries`.
pub fn queries(a: QueriesArgs) -> Result<()> {
    let mesh = load_mesh(&a.mesh)?;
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
    let name = a.mesh.display().to_string();
    let (npz, [uniform, noisy, ball, surface]) =
        shapegrasp::tools::query_npz(&mesh, &config, a.seed, a.unpacked, &name)?;
    npz.write(&a.out)?;
    tracing::info!(
        "{uniform} uniform, {noisy} noisy, {ball} ball, {surface} surface points -> {}",
        a.out.display()
    );
    Ok(())
}
