//! `shapegrasp render | views | cloud`: depth rendering, random views, depth -> point cloud.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, ValueEnum};
use shapegrasp::tools::{SceneSpec, build_scene, depth_cloud, render_views, sense};
use shapegrasp_geometry::math::Mat4;
use shapegrasp_sensor::cloud::{SegmentConfig, save_points};
use shapegrasp_sensor::depth::{save_depth_preview, save_normals_png};
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::views::ViewSampling;
use shapegrasp_sensor::{Camera, DepthImage};

/// Sensor model of the rendered depth.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Sensor {
    /// Exact ray-cast depth.
    Clean,
    /// Clean depth plus Gaussian noise; edge pixels noisier and half removed.
    Basic,
    /// Kinect v1 structured-light simulation (projector shadows, 9x9 window, 1/8 px disparity).
    Kinect,
}

impl From<Sensor> for SensorMode {
    fn from(s: Sensor) -> Self {
        match s {
            Sensor::Clean => SensorMode::Clean,
            Sensor::Basic => SensorMode::Basic,
            Sensor::Kinect => SensorMode::Kinect,
        }
    }
}

/// Scene flags shared by `render` and `views`.
#[derive(Args, Debug)]
pub struct SceneArgs {
    /// Object mesh (PLY, OBJ, STL or OFF), metres; repeat for several objects.
    #[arg(long, required = true)]
    mesh: Vec<PathBuf>,
    /// Pose of each mesh in the world: a JSON 4x4 row-major matrix (or {"world_from_object": ...});
    /// repeat in the order of --mesh. Without it a mesh is used as is, or, with --table, placed
    /// resting on the table, centred on the world z axis.
    #[arg(long)]
    pose: Vec<PathBuf>,
    /// Add the table plane world z = --table-z.
    #[arg(long)]
    table: bool,
    /// Height of the table plane (world z, metres).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    table_z: f32,
    /// Sensor model.
    #[arg(long, value_enum, default_value_t = Sensor::Clean)]
    sensor: Sensor,
    /// Seed of the sensor noise (and of the views).
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Arguments of `render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Camera file (JSON: width, height, fx, fy, cx, cy or K, depth_scale, world_from_camera).
    #[arg(long)]
    camera: PathBuf,
    /// Depth image to write: 16-bit PNG (units of the camera's depth_scale) or float32 .npy (m).
    #[arg(long)]
    out: PathBuf,
    /// Also write camera-frame normals as an RGB PNG ((n + 1) / 2).
    #[arg(long)]
    normals_out: Option<PathBuf>,
    /// Also write a colour-mapped picture of the depth (near blue, far yellow, no reading black).
    #[arg(long)]
    preview_out: Option<PathBuf>,
}

/// Arguments of `views`.
#[derive(Args, Debug)]
pub struct ViewsArgs {
    #[command(flatten)]
    scene: SceneArgs,
    /// Number of views.
    #[arg(long)]
    n: usize,
    /// Output folder: NNNN.json (camera) and NNNN.png (depth) per view.
    #[arg(long)]
    out: PathBuf,
    /// Camera intrinsics template (its pose is replaced); default: Kinect v1 (640x480, f = 525 px).
    #[arg(long)]
    camera: Option<PathBuf>,
    /// Lowest camera elevation above the horizontal, degrees.
    #[arg(long, default_value_t = 15.0)]
    elevation_min: f32,
    /// Highest camera elevation, degrees.
    #[arg(long, default_value_t = 75.0)]
    elevation_max: f32,
    /// Nearest camera distance to the object centre, metres.
    #[arg(long, default_value_t = 0.5)]
    distance_min: f32,
    /// Farthest camera distance, metres.
    #[arg(long, default_value_t = 1.2)]
    distance_max: f32,
    /// Least distance from the camera to the meshes' bounding sphere, metres: a nearer draw is
    /// moved out to it (the Kinect reads nothing within 0.5 m); 0: no limit.
    #[arg(long, default_value_t = 0.55)]
    clearance: f32,
}

/// Output frame of `cloud`.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Frame {
    /// World frame (through the camera's world_from_camera).
    World,
    /// Camera frame (OpenCV: x right, y down, z forward).
    Camera,
}

/// Arguments of `cloud`.
#[derive(Args, Debug)]
pub struct CloudArgs {
    /// Depth image: 16-bit PNG (times the camera's depth_scale) or float32 .npy in metres.
    #[arg(long)]
    depth: PathBuf,
    /// Camera file of the depth image.
    #[arg(long)]
    camera: PathBuf,
    /// Remove the table (RANSAC plane), keep the object cluster, drop outliers, recover the bottom.
    #[arg(long)]
    segment_table: bool,
    /// Frame of the output points.
    #[arg(long, value_enum, default_value_t = Frame::World)]
    frame: Frame,
    /// Output: .ply (binary) or .npy (float32, shape (N, 3)).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the RANSAC plane fit.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Table plane inlier tolerance, metres.
    #[arg(long, default_value_t = 0.008)]
    plane_tolerance: f32,
    /// Region of interest for the object cluster, pixels "u0,v0,u1,v1" (default: central half).
    #[arg(long, value_delimiter = ',', value_name = "U0,V0,U1,V1")]
    roi: Option<Vec<u32>>,
    /// Only accept a table plane within this angle (degrees) of horizontal (world z up).
    #[arg(long)]
    max_table_tilt: Option<f32>,
}

/// The scene of the flags.
fn scene_spec(a: &SceneArgs) -> SceneSpec {
    SceneSpec { meshes: a.mesh.clone(), poses: a.pose.clone(), table_z: a.table.then_some(a.table_z) }
}

/// Runs `render`.
pub fn run_render(a: RenderArgs) -> Result<()> {
    let camera = Camera::load(&a.camera)?;
    let (scene, _) = build_scene(&scene_spec(&a.scene))?;
    let (depth, normals) = sense(&scene, &camera, a.scene.sensor.into(), a.scene.seed)?;
    if depth.valid_count() == 0 {
        tracing::warn!("the camera sees nothing: the depth image has no reading");
    }
    depth.save(&a.out, camera.depth_scale)?;
    if let Some(p) = &a.normals_out {
        save_normals_png(p, camera.width, camera.height, &normals)?;
    }
    if let Some(p) = &a.preview_out {
        save_depth_preview(p, &depth, None)?;
    }
    tracing::info!(valid = depth.valid_count(), out = %a.out.display(), "rendered");
    Ok(())
}

/// Runs `views`.
pub fn run_views(a: ViewsArgs) -> Result<()> {
    let template = match &a.camera {
        Some(p) => Camera::load(p)?,
        None => Camera::kinect_v1(Mat4::IDENTITY),
    };
    let sampling = ViewSampling {
        elevation_deg: (a.elevation_min, a.elevation_max),
        distance: (a.distance_min, a.distance_max),
        clearance: a.clearance,
    };
    let pb = crate::util::progress(a.n as u64, "views");
    let (spec, mode) = (scene_spec(&a.scene), a.scene.sensor.into());
    render_views(&spec, &template, (a.n, a.scene.seed), &sampling, mode, &a.out, &|_, _| pb.inc(1))?;
    pb.finish_and_clear();
    tracing::info!(n = a.n, out = %a.out.display(), "views written");
    Ok(())
}

/// Runs `cloud`.
pub fn run_cloud(a: CloudArgs) -> Result<()> {
    let roi = match a.roi.as_deref() {
        None => None,
        Some(&[u0, v0, u1, v1]) if u0 < u1 && v0 < v1 => Some([u0, v0, u1, v1]),
        Some(r) => {
            anyhow::bail!("--roi {r:?}: expected four pixel bounds \"u0,v0,u1,v1\" with u0 < u1 and v0 < v1")
        }
    };
    let camera = Camera::load(&a.camera)?;
    let depth = DepthImage::load(&a.depth, camera.depth_scale)?;
    let config = SegmentConfig {
        plane_tolerance: a.plane_tolerance,
        roi,
        max_tilt_deg: a.max_table_tilt,
        ..SegmentConfig::default()
    };
    let segment = a.segment_table.then_some(&config);
    let mut cloud = depth_cloud(&depth, &camera, segment, a.seed, &a.depth.display().to_string())?;
    if a.frame == Frame::Camera {
        cloud.transform(&camera.camera_from_world());
    }
    save_points(&a.out, &cloud.points)?;
    tracing::info!(points = cloud.len(), out = %a.out.display(), "cloud written");
    Ok(())
}
