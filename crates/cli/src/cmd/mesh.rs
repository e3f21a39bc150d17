//! `shapegrasp mesh ...`: mesh tools of the geometry core.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use shapegrasp_geometry::io::{load_mesh, npy};
use shapegrasp_geometry::sample;

/// Mesh subcommands.
#[derive(Subcommand, Debug)]
pub enum MeshCmd {
    /// Print facts about a mesh as JSON: vertices, faces, watertight, components, bounds, area, volume.
    Info(InfoArgs),
    /// Sample points uniformly by area on the surface, with face normals, to float32 (N, 3) .npy.
    Sample(SampleArgs),
    /// Label points inside (1) or outside (0) a mesh: P.npy (N,3) float32/float64 -> O.npy uint8 (N,).
    Occupancy(super::mesh_labels::OccupancyArgs),
    /// Draw and label the query sets of Algorithm 1 for the normalised mesh into an .npz.
    Queries(super::mesh_labels::QueriesArgs),
    /// Extract the iso-surface of a dense scalar grid (marching cubes) into a mesh file.
    Iso(IsoArgs),
    /// Make a mesh watertight (mesh-fusion: depth views, TSDF, marching cubes, decimation) and
    /// write it (PLY or OBJ, same frame and units); prints a JSON summary.
    Watertight(WatertightArgs),
}

/// Arguments of `mesh watertight`.
#[derive(Args, Debug)]
pub struct WatertightArgs {
    /// The input mesh (PLY, OBJ, STL or OFF); may be open or have flipped faces.
    input: PathBuf,
    /// The output mesh (.ply or .obj), written atomically.
    output: PathBuf,
    /// Grid samples per axis of the fusion volume.
    #[arg(long, default_value_t = 256)]
    resolution: usize,
    /// Depth views, uniform on the sphere.
    #[arg(long, default_value_t = 100)]
    views: usize,
}

/// Arguments of `mesh info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The mesh (PLY, OBJ, STL or OFF).
    #[arg(long)]
    mesh: PathBuf,
}

/// Arguments of `mesh sample`.
#[derive(Args, Debug)]
pub struct SampleArgs {
    /// The mesh (PLY, OBJ, STL or OFF).
    #[arg(long)]
    mesh: PathBuf,
    /// Number of points.
    #[arg(long)]
    n: usize,
    /// Random seed (same seed, same points, whatever the thread count).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output points: float32 (N, 3) .npy in the mesh's frame and unit.
    #[arg(long)]
    out: PathBuf,
    /// Also write the unit face normals at the points: float32 (N, 3) .npy.
    #[arg(long)]
    normals_out: Option<PathBuf>,
}

/// Runs a mesh subcommand.
pub fn run(cmd: MeshCmd) -> Result<()> {
    match cmd {
        MeshCmd::Iso(a) => iso(a),
        MeshCmd::Watertight(a) => watertight(a),
        MeshCmd::Info(a) => {
            crate::util::write_json(&shapegrasp::tools::mesh_info(&load_mesh(&a.mesh)?), None)
        }
        MeshCmd::Sample(a) => {
            let mesh = load_mesh(&a.mesh)?;
            let s = sample::sample_surface(&mesh, a.n, a.seed)
                .map_err(|e| anyhow::anyhow!("{}: {e}", a.mesh.display()))?;
            npy::write_points(&a.out, &s.points)?;
            if let Some(n) = &a.normals_out
                && let Err(e) = npy::write_points(n, &s.normals)
            {
                // Leave no half of the output behind.
                let _ = std::fs::remove_file(&a.out);
                return Err(e.into());
            }
            tracing::info!("sampled {} points on {}", a.n, a.mesh.display());
            Ok(())
        }
        MeshCmd::Occupancy(a) => super::mesh_labels::occupancy(a),
        MeshCmd::Queries(a) => super::mesh_labels::queries(a),
    }
}

/// Arguments of `mesh iso`.
#[derive(Args, Debug)]
pub struct IsoArgs {
    /// The grid: a `.npy` float32 (or float64) array of shape (X, Y, Z), C order, x slowest.
    #[arg(long)]
    grid: PathBuf,
    /// The iso level; values greater than it are inside.
    #[arg(long, allow_hyphen_values = true)]
    level: f32,
    /// Where the corner samples lie: x0,y0,z0,x1,y1,z1 (sample (i,j,k) at min + i/(X-1) * extent).
    #[arg(long, allow_hyphen_values = true)]
    bounds: String,
    /// Close the surface where it meets the grid border (pads one layer of outside values).
    #[arg(long)]
    close: bool,
    /// The output mesh (`.ply` or `.obj`), outward-oriented.
    #[arg(long)]
    out: PathBuf,
}

fn watertight(a: WatertightArgs) -> Result<()> {
    crate::util::write_json(&shapegrasp::tools::watertight(&a.input, &a.output, a.resolution, a.views)?, None)
}

fn iso(a: IsoArgs) -> Result<()> {
    use anyhow::{Context, bail};
    use shapegrasp_geometry::Aabb;
    use shapegrasp_geometry::math::Vec3;
    let b: Vec<f32> = a
        .bounds
        .split(',')
        .map(|t| t.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--bounds {:?}: expected six numbers x0,y0,z0,x1,y1,z1", a.bounds))?;
    if b.len() != 6 {
        bail!("--bounds {:?}: expected six numbers x0,y0,z0,x1,y1,z1, got {}", a.bounds, b.len());
    }
    let bounds = Aabb { min: Vec3::new(b[0], b[1], b[2]), max: Vec3::new(b[3], b[4], b[5]) };
    let ctx = a.grid.display().to_string();
    let arr = shapegrasp_geometry::io::npy::read_npy(&a.grid)?;
    let dims: [usize; 3] =
        arr.shape.as_slice().try_into().map_err(|_| {
            anyhow::anyhow!("{ctx}: expected a 3-D array (X, Y, Z), found shape {:?}", arr.shape)
        })?;
    let mesh = shapegrasp::tools::iso_surface(&arr.to_f32(&ctx)?, dims, bounds, a.level, a.close, &ctx)?;
    shapegrasp_geometry::io::save_mesh(&a.out, &mesh)?;
    tracing::info!("{}: {} vertices, {} faces", a.out.display(), mesh.vertices.len(), mesh.faces.len());
    Ok(())
}
