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
        MeshCmd::Occupancy(a) => super::mesh_labels::occupancy(a),
        MeshCmd::Queries(a) => super::mesh_labels::queries(a),
    }
}
