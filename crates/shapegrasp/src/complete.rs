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
use shapegrasp_sensor::{Camera, DepthImage, FreeSpace};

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
    /// The space the depth image proves empty (and the space below the table), carved out of
    /// the completion by [`Encoded::probabilities`]; `None`: nothing carved.
    pub free: Option<FreeSpace>,
}

impl Encoded {
    /// Occupancy probabilities of points in the normalised frame: the network's, and 0 where
    /// [`Encoded::free`] proves the space empty.
    pub fn probabilities(&self, model: &CompletionModel, local: &[Vec3]) -> Result<Vec<f32>> {
        let mut p = model.decode(&self.latent, local)?;
        if let Some(free) = &self.free {
            for (pi, &q) in p.iter_mut().zip(local) {
                if free.is_free(self.norm.invert(q)) {
                    *pi = 0.0;
                }
            }
        }
        Ok(p)
    }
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
    /// Carve the space the depth image proves empty, and the space below the table, out of the
    /// completion, this many metres short of the observed surface ([`FreeSpace`]); `None`: the
    /// network's completion as it is.
    pub carve_margin: Option<f32>,
}

impl Default for CompleteOptions {
    fn default() -> Self {
        Self { resolution: 128, threshold: 0.5, carve_margin: None }
    }
}

impl CompleteOptions {
    /// Checks the values (the CLI's parsers check them too; a library caller may not have).
    pub fn validate(&self) -> Result<()> {
        mise_levels(self.resolution)?;
        if !(self.threshold > 0.0 && self.threshold < 1.0) {
            bail!("threshold {} is not a probability strictly between 0 and 1", self.threshold);
        }
        if let Some(m) = self.carve_margin
            && !(m.is_finite() && (0.0..=1.0).contains(&m))
        {
            bail!("carve margin {m} m is not a length between 0 and 1 m");
        }
        Ok(())
    }

    /// The free space of a view to carve with these options ([`free_space`] of
    /// [`CompleteOptions::carve_margin`]).
    pub fn free_space(
        &self,
        depth: &DepthImage,
        camera: &Camera,
        table_z: Option<f32>,
        name: &str,
    ) -> Result<Option<FreeSpace>> {
        free_space(self.carve_margin, depth, camera, table_z, name)
    }
}

/// The free space of a view (and below the table) to carve out of its completion, `margin`
/// metres short of the observed surface: `None` when `margin` is `None`. `name` names the view
/// in errors.
pub fn free_space(
    margin: Option<f32>,
    depth: &DepthImage,
    camera: &Camera,
    table_z: Option<f32>,
    name: &str,
) -> Result<Option<FreeSpace>> {
    let Some(margin) = margin else { return Ok(None) };
    Ok(Some(FreeSpace::new(depth, camera, margin, name)?.with_table(table_z)))
}

impl CompleteOptions {}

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
    Ok(Encoded { cloud, norm, latent, encode_s: t.elapsed().as_secs_f64(), free: None })
}

/// Completes a world-frame object cloud: normalise, encode, extract the mesh in the unit cube of
/// the normalised frame with MISE, map it back to the world. A decoder failure is an error, not
/// an empty region of the mesh.
pub fn complete_cloud(
    model: &CompletionModel,
    cloud: Vec<Vec3>,
    opts: &CompleteOptions,
) -> Result<Completion> {
    complete_cloud_in(model, cloud, None, opts)
}

/// As [`complete_cloud`], with the free space of the view carved out of the completion
/// ([`Encoded::probabilities`]); `free` `None` carves nothing.
pub fn complete_cloud_in(
    model: &CompletionModel,
    cloud: Vec<Vec3>,
    free: Option<FreeSpace>,
    opts: &CompleteOptions,
) -> Result<Completion> {
    opts.validate()?;
    let mut encoded = encode_cloud(model, cloud)?;
    let t = Instant::now();
    let carving = free.is_some();
    encoded.free = free.map(|mut f| {
        // Not closer to the seen surface than one extraction cell: the iso-surface cannot be
        // placed more finely, and a thin object (a lid, a plate) would otherwise lose the one
        // cell of occupancy its completion has behind the seen surface.
        f.widen_margin(1.0 / opts.resolution as f32 / encoded.norm.scale);
        f
    });
    let (mut mesh, mut evaluations) = extract(model, &encoded, opts)?;
    if carving && mesh.faces.is_empty() {
        // Carving removed everything: the network's completion does not reach behind the seen
        // surface at all, and the seen surface alone is no solid. The network's completion as
        // it is is the better answer (said, not silent).
        tracing::warn!(
            "carving the seen free space emptied the completion; using the network's completion as it is"
        );
        encoded.free = None;
        (mesh, evaluations) = extract(model, &encoded, opts)?;
    }
    let world_from_norm: Mat4 = encoded.norm.matrix().inverse();
    mesh.transform(&world_from_norm);
    Ok(Completion { encoded, mesh, evaluations, mesh_s: t.elapsed().as_secs_f64() })
}

/// The iso-surface of [`Encoded::probabilities`] in the unit cube of the normalised frame
/// (MISE), and the decoder evaluations it took. A decoder failure is an error, not an empty
/// region of the mesh.
fn extract(model: &CompletionModel, encoded: &Encoded, opts: &CompleteOptions) -> Result<(Mesh, usize)> {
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
            let p = match encoded.probabilities(model, pts) {
                Ok(p) => p,
                Err(e) => {
                    *failure.borrow_mut() = Some(e);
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
    let (mesh, stats) = extracted?;
    tracing::debug!(
        evaluations = stats.evaluations,
        decode_s = decode_s.get(),
        extract_s = t.elapsed().as_secs_f64(),
        "mesh extraction"
    );
    Ok((mesh, stats.evaluations))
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
    let probs = c.probabilities(model, &pts)?;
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

    /// Carving removes what the completion puts into the space the camera sees as empty, and
    /// keeps the object: recall against the true mesh stays, precision does not drop.
    #[test]
    fn carving_empties_the_seen_free_space_and_keeps_the_object() {
        let model = crate::assets::load_completion(None).unwrap();
        for category in ["mug", "bowl", "box"] {
            let s = crate::demo::scene(category, 3).unwrap();
            let (cloud, table_z) = object_cloud(&s.depth, &s.camera, "scene", 0).unwrap();
            let plain_opts = CompleteOptions { resolution: 64, ..Default::default() };
            let opts = CompleteOptions { carve_margin: Some(0.002), ..plain_opts };
            let free = opts.free_space(&s.depth, &s.camera, table_z, "scene").unwrap();
            let plain = complete_cloud(&model, cloud.clone(), &plain_opts).unwrap();
            let carved = complete_cloud_in(&model, cloud, free, &opts).unwrap();
            // A vertex of the carved surface lies within one extraction cell of a non-free
            // sample: judged with the margin plus a cell (1/64 of the normalised cube).
            let cell = 1.0 / 64.0 / plain.encoded.norm.scale;
            let strict =
                FreeSpace::new(&s.depth, &s.camera, 0.002 + cell, "scene").unwrap().with_table(table_z);
            let inside_free = |m: &Mesh| m.vertices.iter().filter(|&&v| strict.is_free(v)).count();
            let (p, c) = (inside_free(&plain.mesh), inside_free(&carved.mesh));
            // Not zero: a vertex sits between a carved and a kept sample, and at silhouettes the
            // nearest reading jumps between neighbouring pixels (measured with the session-16
            // weights: mug 188 -> 23, bowl 252 -> 48, box 76 -> 3 of ~15-24k vertices; the
            // session-15 weights entered the free space more: 368, 407, 761).
            assert!(p >= 50, "{category}: the plain completion hardly enters the seen free space ({p})");
            assert!(c * 4 < p, "{category}: {c} carved vertices in free space (plain: {p})");
            assert!(!carved.is_empty(), "{category}: carving removed everything");
            let eval = shapegrasp_geometry::metrics::ShapeEvalOptions {
                n_points: 5_000,
                n_volume: 50_000,
                ..Default::default()
            };
            let score = |m: &Mesh| shapegrasp_geometry::metrics::evaluate_shape(m, &s.truth, &eval).unwrap();
            let (sp, sc) = (score(&plain.mesh), score(&carved.mesh));
            assert!(sc.recall >= sp.recall - 0.01, "{category}: recall {} -> {}", sp.recall, sc.recall);
            assert!(
                sc.precision >= sp.precision - 0.005,
                "{category}: precision {} -> {}",
                sp.precision,
                sc.precision
            );
        }
    }

    /// A free space that carves everything (an image reading 10 m everywhere) falls back to the
    /// network's completion instead of an empty mesh.
    #[test]
    fn carving_that_empties_the_completion_falls_back_to_the_network() {
        let model = crate::assets::load_completion(None).unwrap();
        let s = crate::demo::scene("can", 1).unwrap();
        let (cloud, table_z) = object_cloud(&s.depth, &s.camera, "scene", 0).unwrap();
        let mut far = s.depth.clone();
        far.data.iter_mut().for_each(|d| *d = 10.0);
        let opts = CompleteOptions { resolution: 32, carve_margin: Some(0.0), ..Default::default() };
        let free = opts.free_space(&far, &s.camera, table_z, "far").unwrap();
        let c = complete_cloud_in(&model, cloud.clone(), free, &opts).unwrap();
        let plain = complete_cloud(&model, cloud, &opts).unwrap();
        assert!(!c.is_empty() && c.encoded.free.is_none());
        assert_eq!(c.mesh.faces.len(), plain.mesh.faces.len());
    }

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
        let o = |resolution, threshold, carve_margin| CompleteOptions { resolution, threshold, carve_margin };
        assert!(o(64, 2.0, None).validate().is_err());
        assert!(o(64, f32::NAN, None).validate().is_err());
        assert!(o(1, 0.5, None).validate().is_err());
        assert!(o(64, 0.5, Some(0.01)).validate().is_ok());
        for m in [-0.01, f32::NAN, f32::INFINITY, 2.0] {
            assert!(o(64, 0.5, Some(m)).validate().is_err(), "{m}");
        }
        assert!(CompleteOptions::default().validate().is_ok());
    }
}
