//! The inference pipeline shared by `complete`, `grasp`, `demo` and the evaluations: depth image
//! -> segmented object cloud (world frame) -> normalised cloud -> VQDIF latent -> mesh (MISE) in
//! the world frame.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use shapegrasp_completion::{CompletionModel, Latent};
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::{Aabb, Mesh, Normalization, mise};
use shapegrasp_sensor::cloud::{SegmentConfig, backproject, segment_object};
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::resting_pose;
use shapegrasp_sensor::{Camera, DepthImage};

/// Wall time of each stage, in seconds.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Timings {
    /// Back-projection, table removal and object segmentation.
    pub cloud_s: f64,
    /// Encoder + quantiser + feature decoder.
    pub encode_s: f64,
    /// Multi-resolution iso-surface extraction (implicit decoder calls included).
    pub mesh_s: f64,
}

/// A cloud encoded by the completion network.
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
pub struct Completion {
    /// The encoded input.
    pub encoded: Encoded,
    /// The completed mesh in the world frame (metres); may be empty when nothing is occupied.
    pub mesh: Mesh,
    /// Implicit-decoder evaluations spent on the mesh.
    pub evaluations: usize,
    /// Stage timings.
    pub timings: Timings,
}

/// Options of [`complete_cloud`].
#[derive(Clone, Copy, Debug)]
pub struct CompleteOptions {
    /// Final grid resolution of the mesh extraction (a power-of-two multiple of the coarse grid).
    pub resolution: usize,
    /// Occupancy probability of the surface.
    pub threshold: f32,
}

impl Default for CompleteOptions {
    fn default() -> Self {
        Self { resolution: 128, threshold: 0.5 }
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
fn mise_levels(resolution: usize) -> Result<(usize, u32)> {
    if resolution < 8 {
        bail!("resolution {resolution} is too small (at least 8)");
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
    let bbox = Aabb::from_points(&cloud).context("empty cloud")?;
    let norm = Normalization::from_aabb(&bbox)?;
    let local: Vec<Vec3> = cloud.iter().map(|&p| norm.apply(p)).collect();
    let t = Instant::now();
    let latent = model.encode(&local)?;
    Ok(Encoded { cloud, norm, latent, encode_s: t.elapsed().as_secs_f64() })
}

/// Completes a world-frame object cloud: normalise, encode, extract the mesh in the unit cube of
/// the normalised frame with MISE, map it back to the world.
pub fn complete_cloud(
    model: &CompletionModel,
    cloud: Vec<Vec3>,
    opts: &CompleteOptions,
) -> Result<Completion> {
    let encoded = encode_cloud(model, cloud)?;
    let t = Instant::now();
    let (r0, steps) = mise_levels(opts.resolution)?;
    let cube = Aabb { min: Vec3::splat(-0.5), max: Vec3::splat(0.5) };
    // MISE wants an infallible function: the points it asks for are grid points, always finite.
    let decode_s = std::cell::Cell::new(0.0f64);
    let (mut mesh, stats) = mise::extract(
        |pts: &[Vec3]| {
            let t = Instant::now();
            let p = model.decode(&encoded.latent, pts).unwrap_or_else(|_| vec![0.0; pts.len()]);
            decode_s.set(decode_s.get() + t.elapsed().as_secs_f64());
            p
        },
        cube,
        r0,
        steps,
        opts.threshold,
    )?;
    tracing::debug!(
        evaluations = stats.evaluations,
        decode_s = decode_s.get(),
        extract_s = t.elapsed().as_secs_f64(),
        "mesh extraction"
    );
    let world_from_norm: Mat4 = encoded.norm.matrix().inverse();
    mesh.transform(&world_from_norm);
    let timings = Timings { cloud_s: 0.0, encode_s: encoded.encode_s, mesh_s: t.elapsed().as_secs_f64() };
    Ok(Completion { encoded, mesh, evaluations: stats.evaluations, timings })
}

/// Probabilities on a dense `r^3` grid over the unit cube of the normalised frame (cell centres,
/// x slowest), and the grid's world-frame bounds.
pub fn dense_grid(model: &CompletionModel, c: &Encoded, r: usize) -> Result<(Vec<f32>, Aabb)> {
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

/// Loads a depth image (PNG or npy) and its camera. Errors name the files.
pub fn load_view(depth: &Path, camera: &Path) -> Result<(DepthImage, Camera)> {
    let camera = Camera::load(camera)?;
    let depth_img = DepthImage::load(depth, camera.depth_scale)?;
    depth_img.check_fits(&camera, &depth.display().to_string())?;
    Ok((depth_img, camera))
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
    }
}
