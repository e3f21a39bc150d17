//! Depth image -> segmented object cloud (world frame) -> normalised cloud -> VQDIF latent ->
//! mesh (MISE) in the world frame, and the grids sampled from the latent (the dense grid of
//! `complete`, the grasp network's gravity-aligned input grid).

use std::cell::RefCell;
use std::path::Path;
use std::time::Instant;

use shapegrasp_completion::{CompletionModel, Latent};
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Aabb, Mesh, Normalization, mise};
use shapegrasp_grasp_net::OccupancyGrid;
use shapegrasp_sensor::cloud::{SegmentConfig, backproject, segment_object};
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::resting_pose;
use shapegrasp_sensor::{Camera, DepthImage};

use crate::error::{Context, Error, Result, bail};

/// A depth image, its camera and the name that errors use for it (normally its file).
#[derive(Clone, Debug)]
pub struct View {
    /// The depth image (metres, 0 = no reading).
    pub depth: DepthImage,
    /// Its camera (intrinsics and world pose).
    pub camera: Camera,
    /// What errors call the image.
    pub name: String,
}

impl View {
    /// Loads a depth image (16-bit PNG with the camera's `depth_scale`, or float32 `.npy` in
    /// metres) and its camera JSON, and checks that they fit each other. Errors name the files.
    pub fn load(depth: &Path, camera: &Path) -> Result<Self> {
        let camera = Camera::load(camera)?;
        let depth_img = DepthImage::load(depth, camera.depth_scale)?;
        let name = depth.display().to_string();
        depth_img.check_fits(&camera, &name)?;
        Ok(Self { depth: depth_img, camera, name })
    }
}

/// A cloud encoded by the completion network.
#[derive(Debug)]
pub struct Encoded {
    /// The input cloud (world frame, metres).
    pub cloud: Vec<Vec3>,
    /// World -> the network's normalised frame (the cloud's bounding box centred, longest side 1).
    pub norm: Normalization,
    /// The latent of the cloud.
    pub latent: Latent,
    /// Time of encoder + quantiser + feature decoder (s).
    pub encode_s: f64,
}

/// A completed object.
#[derive(Debug)]
pub struct Completion {
    /// The encoded input (with the input cloud).
    pub encoded: Encoded,
    /// The completed mesh in the world frame (metres). Empty (no faces) when no probability
    /// is above the threshold: callers that need a surface check [`Completion::is_empty`].
    pub mesh: Mesh,
    /// Implicit-decoder evaluations spent on the mesh.
    pub evaluations: usize,
    /// Time of the mesh extraction (MISE with its decoder calls), s.
    pub mesh_s: f64,
}

impl Completion {
    /// The input cloud (world frame, metres).
    pub fn cloud(&self) -> &[Vec3] {
        &self.encoded.cloud
    }

    /// Whether the completed mesh has no faces.
    pub fn is_empty(&self) -> bool {
        self.mesh.faces.is_empty()
    }
}

/// Options of [`complete_cloud`].
#[derive(Clone, Copy, Debug)]
pub struct CompleteOptions {
    /// Final grid resolution of the mesh extraction (a power-of-two multiple of a 16..31
    /// coarse grid; at least 8).
    pub resolution: usize,
    /// Occupancy probability of the surface, in (0, 1).
    pub threshold: f32,
}

impl Default for CompleteOptions {
    fn default() -> Self {
        Self { resolution: 128, threshold: 0.5 }
    }
}

impl CompleteOptions {
    /// Checks the values (the CLI's parsers check them too; a library caller may not have).
    pub fn validate(&self) -> Result<()> {
        mise_levels(self.resolution)?;
        if !(self.threshold > 0.0 && self.threshold < 1.0) {
            bail!("threshold {} is not a probability strictly between 0 and 1", self.threshold);
        }
        Ok(())
    }
}

/// The segmented object cloud of a depth image (world frame) and the table height under it
/// (the RANSAC plane's world z at the cloud's centre; `None` when the plane is not horizontal).
/// `name` names the image in errors.
pub fn object_cloud(
    depth: &DepthImage,
    camera: &Camera,
    name: &str,
    seed: u64,
) -> Result<(Vec<Vec3>, Option<f32>)> {
    let mut cloud = backproject(depth, camera, name)?;
    if cloud.points.is_empty() {
        bail!("{name}: the depth image has no valid pixel");
    }
    cloud.transform(&camera.world_from_camera);
    let seg = segment_object(&cloud, camera, camera.position(), &SegmentConfig::default(), seed)
        .with_context(|| format!("{name}: segmenting the object"))?;
    if seg.object.points.len() < 10 {
        bail!("{name}: only {} object points left after table removal", seg.object.points.len());
    }
    let c = Aabb::from_points(&seg.object.points).map(|b| b.center()).unwrap_or(Vec3::ZERO);
    let n = seg.plane.normal;
    // On the plane n . p + offset = 0, at (c.x, c.y, z).
    let table_z = (n.z.abs() > 0.7).then(|| -(seg.plane.offset + n.x * c.x + n.y * c.y) / n.z);
    Ok((seg.object.points, table_z))
}

/// Splits `resolution` into MISE's coarse resolution and number of upsampling steps (coarse grid
/// of 16..31 cells, doubled until `resolution`).
pub(crate) fn mise_levels(resolution: usize) -> Result<(usize, u32)> {
    if resolution < 8 {
        bail!("resolution {resolution} is too small (at least 8)");
    }
    if resolution > 1024 {
        bail!("resolution {resolution} is too large (at most 1024)");
    }
    let mut r0 = resolution;
    let mut steps = 0;
    while r0 >= 32 && r0.is_multiple_of(2) {
        r0 /= 2;
        steps += 1;
    }
    Ok((r0, steps))
}

/// Normalises a world-frame object cloud and encodes it to the network's latent.
pub fn encode_cloud(model: &CompletionModel, cloud: Vec<Vec3>) -> Result<Encoded> {
    let bbox = Aabb::from_points(&cloud).context("the object cloud is empty")?;
    let norm = Normalization::from_aabb(&bbox)?;
    let local: Vec<Vec3> = cloud.iter().map(|&p| norm.apply(p)).collect();
    let t = Instant::now();
    let latent = model.encode(&local)?;
    Ok(Encoded { cloud, norm, latent, encode_s: t.elapsed().as_secs_f64() })
}

/// Completes a world-frame object cloud: normalise, encode, extract the mesh in the unit cube of
/// the normalised frame with MISE, map it back to the world. A decoder failure is an error, not
/// an empty region of the mesh.
pub fn complete_cloud(
    model: &CompletionModel,
    cloud: Vec<Vec3>,
    opts: &CompleteOptions,
) -> Result<Completion> {
    opts.validate()?;
    let encoded = encode_cloud(model, cloud)?;
    let t = Instant::now();
    let (r0, steps) = mise_levels(opts.resolution)?;
    let cube = Aabb { min: Vec3::splat(-0.5), max: Vec3::splat(0.5) };
    // MISE takes an infallible function: the first decoder error is kept here (the remaining
    // calls return nothing) and returned once the extraction stops.
    let failure: RefCell<Option<Error>> = RefCell::new(None);
    let decode_s = std::cell::Cell::new(0.0f64);
    let extracted = mise::extract(
        |pts: &[Vec3]| {
            if failure.borrow().is_some() {
                return vec![0.0; pts.len()];
            }
            let t = Instant::now();
            let p = match model.decode(&encoded.latent, pts) {
                Ok(p) => p,
                Err(e) => {
                    *failure.borrow_mut() = Some(e.into());
                    vec![0.0; pts.len()]
                }
            };
            decode_s.set(decode_s.get() + t.elapsed().as_secs_f64());
            p
        },
        cube,
        r0,
        steps,
        opts.threshold,
    );
    if let Some(e) = failure.into_inner() {
        return Err(e).context("decoding the completion");
    }
    let (mut mesh, stats) = extracted?;
    tracing::debug!(
        evaluations = stats.evaluations,
        decode_s = decode_s.get(),
        extract_s = t.elapsed().as_secs_f64(),
        "mesh extraction"
    );
    let world_from_norm: Mat4 = encoded.norm.matrix().inverse();
    mesh.transform(&world_from_norm);
    Ok(Completion { encoded, mesh, evaluations: stats.evaluations, mesh_s: t.elapsed().as_secs_f64() })
}

/// Probabilities on a dense `r^3` grid over the unit cube of the normalised frame (cell centres,
/// x slowest), and the grid's world-frame bounds.
pub fn dense_grid(model: &CompletionModel, c: &Encoded, r: usize) -> Result<(Vec<f32>, Aabb)> {
    if r == 0 {
        bail!("grid resolution 0: need at least 1");
    }
    let mut pts = Vec::with_capacity(r * r * r);
    for i in 0..r {
        for j in 0..r {
            for k in 0..r {
                let f = |x: usize| (x as f32 + 0.5) / r as f32 - 0.5;
                pts.push(Vec3::new(f(i), f(j), f(k)));
            }
        }
    }
    let probs = model.decode(&c.latent, &pts)?;
    let bounds = Aabb { min: c.norm.invert(Vec3::splat(-0.5)), max: c.norm.invert(Vec3::splat(0.5)) };
    Ok((probs, bounds))
}

/// The grasp network's input: the completion's probabilities on a gravity-aligned metric cube
/// centred on the input cloud's bounding box. Cells outside the completion's unit cube (where it
/// was never trained) are empty.
pub fn occupancy_grid(
    model: &CompletionModel,
    c: &Encoded,
    resolution: usize,
    half_extent: f32,
) -> Result<OccupancyGrid> {
    let center = c.norm.invert(Vec3::ZERO).to_array();
    let grid = OccupancyGrid::try_sample(center, half_extent, resolution, |world: &[Vec3]| {
        let local: Vec<Vec3> = world.iter().map(|&p| c.norm.apply(p)).collect();
        let inside: Vec<usize> = (0..local.len()).filter(|&i| local[i].abs().max_element() <= 0.5).collect();
        let pts: Vec<Vec3> = inside.iter().map(|&i| local[i]).collect();
        let probs = model.decode(&c.latent, &pts)?;
        let mut out = vec![0.0f32; world.len()];
        for (&i, p) in inside.iter().zip(probs) {
            out[i] = p;
        }
        Ok::<_, Error>(out)
    })?;
    Ok(grid)
}

/// The bounds of `occupancy.npy` (`grid.json`).
#[derive(serde::Serialize)]
struct GridInfo {
    frame: &'static str,
    min: [f32; 3],
    max: [f32; 3],
    resolution: usize,
    layout: &'static str,
}

/// Writes what `complete` makes into the folder `out` (created): `mesh.ply` (world frame; not
/// when the completion is empty, with a warning), `cloud.ply`, `occupancy.npy` (the dense
/// `r^3` probability grid of [`dense_grid`]), `grid.json` (its bounds) and `timings.json`
/// (`model_load_s` and `cloud_s` as measured by the caller).
pub fn write_outputs(
    model: &CompletionModel,
    c: &Completion,
    r: usize,
    out: &Path,
    (model_load_s, cloud_s): (f64, f64),
) -> Result<()> {
    use shapegrasp_geometry::io::{npy::write_npy, point_cloud::save_point_cloud_ply, save_mesh};
    let (probs, bounds) = dense_grid(model, &c.encoded, r)?;
    std::fs::create_dir_all(out).map_err(|e| shapegrasp_geometry::GeometryError::io(out, e))?;
    if c.is_empty() {
        tracing::warn!("the completion is empty (no probability above the threshold): mesh.ply not written");
    } else {
        save_mesh(&out.join("mesh.ply"), &c.mesh)?;
    }
    save_point_cloud_ply(&out.join("cloud.ply"), c.cloud())?;
    write_npy(&out.join("occupancy.npy"), &[r, r, r], &probs)?;
    let info = GridInfo {
        frame: "world",
        min: bounds.min.to_array(),
        max: bounds.max.to_array(),
        resolution: r,
        layout: "C order [x][y][z]; value i,j,k at min + (i + 0.5) / resolution * (max - min)",
    };
    let timings = serde_json::json!({
        "model_load_s": model_load_s, "cloud_s": cloud_s, "encode_s": c.encoded.encode_s,
        "mesh_s": c.mesh_s, "depth_to_mesh_s": cloud_s + c.encoded.encode_s + c.mesh_s,
        "decoder_evaluations": c.evaluations, "cloud_points": c.cloud().len(), "triangles": c.mesh.faces.len(),
    });
    crate::tools::write_json(&out.join("grid.json"), &info)?;
    crate::tools::write_json(&out.join("timings.json"), &timings)?;
    Ok(())
}

/// A mesh (metres) resting on the table z = 0, rendered by `camera` and passed through `mode`.
/// Returns the simulated depth and the mesh in the world frame.
pub fn simulate_on_table(
    mesh: &Mesh,
    camera: &Camera,
    mode: SensorMode,
    seed: u64,
) -> Result<(DepthImage, Mesh)> {
    let pose = resting_pose(mesh, 0.0)?;
    let mut scene = Scene::new().with_table(0.0);
    scene.add_mesh(mesh, &pose)?;
    let r = render(&scene, camera, &RenderOptions::default());
    let depth = simulate(mode, &r, &scene, camera, &KinectConfig::default(), seed)?;
    Ok((depth, mesh.transformed(&pose)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mise_levels_reach_the_resolution() {
        assert_eq!(mise_levels(128).unwrap(), (16, 3));
        assert_eq!(mise_levels(64).unwrap(), (16, 2));
        assert_eq!(mise_levels(32).unwrap(), (16, 1));
        assert_eq!(mise_levels(24).unwrap(), (24, 0));
        assert_eq!(mise_levels(96).unwrap(), (24, 2));
        assert!(mise_levels(4).is_err());
        assert!(mise_levels(4096).is_err());
    }

    #[test]
    fn options_refuse_what_is_not_a_probability() {
        assert!(CompleteOptions { resolution: 64, threshold: 2.0 }.validate().is_err());
        assert!(CompleteOptions { resolution: 64, threshold: f32::NAN }.validate().is_err());
        assert!(CompleteOptions { resolution: 1, threshold: 0.5 }.validate().is_err());
        assert!(CompleteOptions::default().validate().is_ok());
    }
}
