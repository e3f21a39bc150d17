//! `shapegrasp mesh ...`: mesh tools of the geometry core.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde::Serialize;
use shapegrasp_geometry::io::load_mesh;

/// Mesh subcommands.
#[derive(Subcommand, Debug)]
pub enum MeshCmd {
    /// Print facts about a mesh as JSON: vertices, faces, watertight, components, bounds, area, volume.
    Info(InfoArgs),
    /// Extract the iso-surface of a dense scalar grid (marching cubes) into a mesh file.
    Iso(IsoArgs),
}

/// Arguments of `mesh info`.
#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The mesh (PLY, OBJ, STL or OFF).
    #[arg(long)]
    mesh: PathBuf,
}

#[derive(Serialize)]
struct Info {
    vertices: usize,
    faces: usize,
    bounds: [[f32; 3]; 2],
    area: f64,
    volume: f64,
}

/// Runs a mesh subcommand.
pub fn run(cmd: MeshCmd) -> Result<()> {
    match cmd {
        MeshCmd::Iso(a) => iso(a),
        MeshCmd::Info(a) => {
            let mesh = load_mesh(&a.mesh)?;
            let b = mesh.aabb().expect("a loaded mesh has faces, so vertices");
            let info = Info {
                vertices: mesh.vertices.len(),
                faces: mesh.faces.len(),
                bounds: [b.min.to_array(), b.max.to_array()],
                area: mesh.area(),
                volume: mesh.signed_volume(),
            };
            crate::util::write_json(&info, None)
        }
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

fn iso(a: IsoArgs) -> Result<()> {
    use anyhow::{Context, bail};
    use shapegrasp_geometry::math::Vec3;
    use shapegrasp_geometry::{Aabb, mc};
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
    let values = arr.to_f32(&ctx)?;
    let mut mesh = if a.close {
        let (lo, hi) = values.iter().fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        let fill = a.level.min(lo) - 1.0 - (hi - lo);
        let (pv, pd, pb) = mc::pad(&values, dims, bounds, fill).with_context(|| ctx.clone())?;
        mc::marching_cubes(&pv, pd, pb, a.level)
    } else {
        mc::marching_cubes(&values, dims, bounds, a.level)
    }
    .with_context(|| ctx.clone())?;
    if mesh.faces.is_empty() {
        bail!("{ctx}: the grid does not cross level {} (no surface)", a.level);
    }
    // Zero-area triangles (from samples exactly at the level) are kept: dropping them could open
    // the surface; loaders drop them where needed.
    mesh.vertices.shrink_to_fit();
    shapegrasp_geometry::io::save_mesh(&a.out, &mesh)?;
    tracing::info!("{}: {} vertices, {} faces", a.out.display(), mesh.vertices.len(), mesh.faces.len());
    Ok(())
}
