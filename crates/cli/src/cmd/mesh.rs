//! `shapegrasp mesh ...`: mesh tools of the geometry core.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Subcommand};
use serde::Serialize;
use shapegrasp_geometry::io::{load_mesh, npy};
use shapegrasp_geometry::{sample, topology};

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

/// `mesh info` output. Metres (or the mesh's unit): bounds as [min, max], area m^2, signed
/// volume m^3 (positive for outward faces). `watertight`: every edge has exactly two faces in
/// opposite directions; `closed_volume`: faces pair up on every edge (shells may touch along an
/// edge); `components`: connected by shared vertices.
#[derive(Serialize)]
struct Info {
    vertices: usize,
    faces: usize,
    watertight: bool,
    components: usize,
    bounds: [[f32; 3]; 2],
    area: f64,
    volume: f64,
    closed_volume: bool,
    boundary_edges: usize,
    non_manifold_edges: usize,
}

/// Runs a mesh subcommand.
pub fn run(cmd: MeshCmd) -> Result<()> {
    match cmd {
        MeshCmd::Info(a) => {
            let mesh = load_mesh(&a.mesh)?;
            let b = mesh.aabb().expect("a loaded mesh has faces, so vertices");
            let edges = topology::edge_report(&mesh);
            let info = Info {
                vertices: mesh.vertices.len(),
                faces: mesh.faces.len(),
                watertight: edges.is_watertight(),
                components: topology::component_count(&mesh),
                bounds: [b.min.to_array(), b.max.to_array()],
                area: mesh.area(),
                volume: mesh.signed_volume(),
                closed_volume: edges.is_closed_volume(),
                boundary_edges: edges.boundary_edges,
                non_manifold_edges: edges.non_manifold_edges,
            };
            crate::util::write_json(&info, None)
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
