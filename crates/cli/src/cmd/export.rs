//! `shapegrasp export`: a grasp file (and optionally the object's cloud and meshes) as one 3-D
//! scene in binary glTF.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use shapegrasp::export::ResultScene;
use shapegrasp::geometry::io::{load_mesh, point_cloud::load_point_cloud};
use shapegrasp::planner::format::GraspFile;

use crate::args::{HandArgs, positive};
use crate::util;

/// Arguments of `export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Grasp JSON (docs/GRASPS.md), best first, as `plan`, `grasp` and `demo` write it.
    #[arg(long, value_name = "GRASPS")]
    grasps: PathBuf,
    /// The completed (or any estimated) mesh of the object, world frame: PLY, OBJ, STL or OFF;
    /// drawn translucent violet.
    #[arg(long, value_name = "MESH")]
    mesh: Option<PathBuf>,
    /// The true mesh of the object, when known (world frame); drawn opaque grey.
    #[arg(long, value_name = "MESH")]
    truth: Option<PathBuf>,
    /// The object's point cloud, world frame: a PLY (vertices; e.g. `complete`'s cloud.ply) or
    /// an .npy of shape (N, 3); drawn as blue points.
    #[arg(long, value_name = "CLOUD")]
    cloud: Option<PathBuf>,
    #[command(flatten)]
    hand: HandArgs,
    /// How many of the best grasps to draw (coloured by quality, red to green).
    #[arg(long, default_value_t = 10, value_parser = positive)]
    top: usize,
    /// Output scene (.glb).
    #[arg(long, value_name = "GLB")]
    out: PathBuf,
}

/// Runs `export`.
pub fn run(a: ExportArgs) -> Result<()> {
    util::check_outputs([a.out.as_path()])?;
    if a.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("glb") {
        bail!("{}: the scene is binary glTF; name it .glb", a.out.display());
    }
    let file = GraspFile::read(&a.grasps)?;
    let hand = shapegrasp::assets::load_hand(a.hand.hand.as_deref())?;
    if file.hand != hand.name {
        bail!(
            "{}: the grasps are for hand \"{}\", the hand given is \"{}\"",
            a.grasps.display(),
            file.hand,
            hand.name
        );
    }
    if file.grasps.is_empty() {
        bail!("{}: the file holds no grasps", a.grasps.display());
    }
    let mesh = a.mesh.as_deref().map(load_mesh).transpose()?;
    let truth = a.truth.as_deref().map(load_mesh).transpose()?;
    let cloud = a.cloud.as_deref().map(load_point_cloud).transpose()?;
    let scene = ResultScene {
        cloud: cloud.as_deref(),
        completion: mesh.as_ref(),
        truth: truth.as_ref(),
        grasps: Some((&hand, &file)),
        top: a.top,
    };
    scene.write(&a.out).with_context(|| format!("{}: exporting {}", a.out.display(), a.grasps.display()))?;
    println!(
        "{} of {} grasps{}{}{} -> {}",
        a.top.min(file.grasps.len()),
        file.grasps.len(),
        cloud.as_ref().map(|c| format!(", {} cloud points", c.len())).unwrap_or_default(),
        mesh.as_ref().map(|m| format!(", mesh ({} triangles)", m.faces.len())).unwrap_or_default(),
        truth.as_ref().map(|m| format!(", true mesh ({} triangles)", m.faces.len())).unwrap_or_default(),
        a.out.display()
    );
    Ok(())
}
