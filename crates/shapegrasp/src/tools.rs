//! The stand-alone tools over the stage crates that the CLI's `mesh`, `render`, `views` and
//! `cloud` commands expose: mesh facts, streamed occupancy labels, Algorithm-1 query sets as an
//! `.npz`, iso-surfaces of a grid, scenes of placed meshes, and procedural object sets.

use std::path::{Path, PathBuf};

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use serde::Serialize;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::NpzBuilder;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::metrics::{ShapeEvalOptions, ShapeMetrics, evaluate_shape};
use shapegrasp_geometry::occupancy::Occupancy;
use shapegrasp_geometry::queries::{QueryConfig, sample_queries_with};
use shapegrasp_geometry::{Aabb, Mesh, mc, topology};
use shapegrasp_objects::{
    Category, IndexEntry, MeshOptions, generate, object_seed, parse_categories, preview,
};
use shapegrasp_sensor::camera::{check_rigid, parse_mat4};
use shapegrasp_sensor::cloud::{PixelCloud, SegmentConfig, backproject, segment_object};
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::{ViewSampling, hemisphere_views, resting_pose};
use shapegrasp_sensor::{Camera, DepthImage};

use crate::error::{Context, Error, Result, bail};

/// Facts about a mesh (`mesh info`). Metres (or the mesh's unit): bounds as [min, max], area
/// m^2, signed volume m^3 (positive for outward faces). `watertight`: every edge has exactly two
/// faces in opposite directions; `closed_volume`: faces pair up on every edge (shells may touch
/// along an edge); `components`: connected by shared vertices.
#[derive(Serialize, Debug, Clone)]
#[allow(missing_docs)]
pub struct MeshInfo {
    pub vertices: usize,
    pub faces: usize,
    pub watertight: bool,
    pub components: usize,
    pub bounds: [[f32; 3]; 2],
    pub area: f64,
    pub volume: f64,
    pub closed_volume: bool,
    pub boundary_edges: usize,
    pub non_manifold_edges: usize,
}

/// The facts of `mesh`.
pub fn mesh_info(mesh: &Mesh) -> MeshInfo {
    let b = mesh.aabb().unwrap_or(Aabb { min: Vec3::ZERO, max: Vec3::ZERO });
    let edges = topology::edge_report(mesh);
    MeshInfo {
        vertices: mesh.vertices.len(),
        faces: mesh.faces.len(),
        watertight: edges.is_watertight(),
        components: topology::component_count(mesh),
        bounds: [b.min.to_array(), b.max.to_array()],
        area: mesh.area(),
        volume: mesh.signed_volume(),
        closed_volume: edges.is_closed_volume(),
        boundary_edges: edges.boundary_edges,
        non_manifold_edges: edges.non_manifold_edges,
    }
}

/// Points labelled per pass, so the label buffer stays small for huge inputs.
const STREAM: usize = 1 << 20;

/// Inside (1) / outside (0) labels of `points` (generalized winding number > 0.5); `name`
/// names the mesh in errors.
pub fn occupancy_labels(mesh: &Mesh, points: &[Vec3], name: &str) -> Result<Vec<u8>> {
    let occ = Occupancy::new(mesh).with_context(|| format!("{name}: cannot build occupancy"))?;
    let mut labels = Vec::with_capacity(points.len());
    let mut buf = vec![false; STREAM.min(points.len())];
    for chunk in points.chunks(STREAM) {
        let out = &mut buf[..chunk.len()];
        occ.contains_into(chunk, out);
        labels.extend(out.iter().map(|&b| b as u8));
    }
    Ok(labels)
}

/// `np.packbits` (big bit order).
pub fn packbits(bits: &[bool]) -> Vec<u8> {
    bits.chunks(8)
        .map(|c| c.iter().enumerate().fold(0u8, |acc, (i, &b)| acc | ((b as u8) << (7 - i))))
        .collect()
}

/// The query sets of Algorithm 1 for `mesh` (normalised first: bounding box centred, longest
/// side 1) as the `.npz` of `mesh queries`, and the sizes of its uniform, noisy, ball and
/// surface sets. Occupancies are bit-packed like Occupancy Networks unless `unpacked`.
pub fn query_npz(
    mesh: &Mesh,
    config: &QueryConfig,
    seed: u64,
    unpacked: bool,
    name: &str,
) -> Result<(NpzBuilder, [usize; 4])> {
    let mut mesh = mesh.clone();
    let norm = mesh.normalize().with_context(|| format!("{name}: cannot normalise"))?;
    let occ = Occupancy::new(&mesh).with_context(|| format!("{name}: cannot build occupancy"))?;
    let q = sample_queries_with(&mesh, &occ, config, seed)?;
    let mut npz = NpzBuilder::new();
    for (set_name, set) in [("uniform", &q.uniform), ("noisy", &q.noisy), ("ball", &q.balls)] {
        npz.add_points(&format!("{set_name}_points"), &set.points)?;
        let occ_name = format!("{set_name}_occupancies");
        if unpacked {
            let bytes: Vec<u8> = set.occupancies.iter().map(|&b| b as u8).collect();
            npz.add(&occ_name, &[bytes.len()], &bytes)?;
        } else {
            let packed = packbits(&set.occupancies);
            npz.add(&occ_name, &[packed.len()], &packed)?;
        }
    }
    npz.add("noise_sigmas", &[q.noise_sigmas.len()], &q.noise_sigmas)?;
    npz.add("ball_radii", &[q.ball_radii.len()], &q.ball_radii)?;
    npz.add_points("surface_points", &q.surface_points)?;
    npz.add_points("surface_normals", &q.surface_normals)?;
    npz.add("normalization_center", &[3], &norm.center.to_array())?;
    npz.add("normalization_scale", &[1], &[norm.scale])?;
    let sizes = [q.uniform.points.len(), q.noisy.points.len(), q.balls.points.len(), q.surface_points.len()];
    Ok((npz, sizes))
}

/// The iso-surface at `level` of a dense grid (`dims`, C order, x slowest; corner samples at
/// `bounds`), outward-oriented; with `close`, closed where it meets the grid border. A grid that
/// does not cross the level is an error. `name` names the grid in errors.
pub fn iso_surface(
    values: &[f32],
    dims: [usize; 3],
    bounds: Aabb,
    level: f32,
    close: bool,
    name: &str,
) -> Result<Mesh> {
    let mesh = if close {
        let (lo, hi) = values.iter().fold((f32::MAX, f32::MIN), |(l, h), &v| (l.min(v), h.max(v)));
        let fill = level.min(lo) - 1.0 - (hi - lo);
        let (pv, pd, pb) = mc::pad(values, dims, bounds, fill).with_context(|| name.to_string())?;
        mc::marching_cubes(&pv, pd, pb, level)
    } else {
        mc::marching_cubes(values, dims, bounds, level)
    }
    .with_context(|| name.to_string())?;
    if mesh.faces.is_empty() {
        bail!("{name}: the grid does not cross level {level} (no surface)");
    }
    // Zero-area triangles (from samples exactly at the level) are kept: dropping them could open
    // the surface; loaders drop them where needed.
    Ok(mesh)
}

/// Reads a pose file: a JSON 4x4 row-major matrix, or `{"world_from_object": ...}`; it must be
/// rigid.
pub fn load_pose(path: &Path) -> Result<Mat4> {
    let text = std::fs::read_to_string(path).map_err(|e| shapegrasp_geometry::GeometryError::io(path, e))?;
    let value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| Error::invalid(format!("{}: not valid JSON: {e}", path.display())))?;
    let value = value.get("world_from_object").cloned().unwrap_or(value);
    let bad = |e: String| Error::invalid(format!("{}: pose: {e}", path.display()));
    let m = parse_mat4(&value).map_err(bad)?;
    check_rigid(&m).map_err(bad)?;
    Ok(m)
}

/// Meshes placed in a scene: each by its pose file, or without one resting on the table (when
/// there is one, centred on the world z axis) or as it is.
#[derive(Clone, Debug, Default)]
pub struct SceneSpec {
    /// Mesh files (metres).
    pub meshes: Vec<PathBuf>,
    /// Pose files, one per mesh or none.
    pub poses: Vec<PathBuf>,
    /// The table plane's height (world z), if any.
    pub table_z: Option<f32>,
}

/// Loads and places the meshes of `spec`; returns the scene and the bounding box of its meshes
/// (world).
pub fn build_scene(spec: &SceneSpec) -> Result<(Scene, Aabb)> {
    if !spec.poses.is_empty() && spec.poses.len() != spec.meshes.len() {
        bail!("{} poses for {} meshes: give one per mesh or none", spec.poses.len(), spec.meshes.len());
    }
    let mut scene = match spec.table_z {
        Some(z) => Scene::new().with_table(z),
        None => Scene::new(),
    };
    let mut bounds: Option<Aabb> = None;
    for (i, path) in spec.meshes.iter().enumerate() {
        let mesh = load_mesh(path)?;
        let pose = match (spec.poses.get(i), spec.table_z) {
            (Some(p), _) => load_pose(p)?,
            (None, Some(z)) => resting_pose(&mesh, z)?,
            (None, None) => Mat4::IDENTITY,
        };
        let id = scene.add_mesh(&mesh, &pose).with_context(|| path.display().to_string())?;
        let b = scene.object_aabb(id);
        bounds = Some(bounds.map_or(b, |o| Aabb { min: o.min.min(b.min), max: o.max.max(b.max) }));
    }
    let bounds = bounds.context("no mesh in the scene")?;
    Ok((scene, bounds))
}

/// Renders `scene` from `camera` through the sensor model `mode`: depth and camera-frame
/// normals.
pub fn sense(scene: &Scene, camera: &Camera, mode: SensorMode, seed: u64) -> Result<(DepthImage, Vec<Vec3>)> {
    let r = render(scene, camera, &RenderOptions::default());
    let depth = simulate(mode, &r, scene, camera, &KinectConfig::default(), seed)?;
    Ok((depth, r.normals))
}

/// Renders `n` views on the upper hemisphere around the meshes of `spec` with the intrinsics of
/// `template` through `mode`, and writes `NNNN.json` (camera) and `NNNN.png` (depth) per view
/// into `out` (created). Each view has its own noise seed derived from `seed`.
pub fn render_views(
    spec: &SceneSpec,
    template: &Camera,
    (n, seed): (usize, u64),
    sampling: &ViewSampling,
    mode: SensorMode,
    out: &Path,
    progress: crate::eval::Progress,
) -> Result<()> {
    let (scene, bounds) = build_scene(spec)?;
    let poses = hemisphere_views(bounds.center(), bounds.half_diagonal(), n, seed, sampling)?;
    std::fs::create_dir_all(out).map_err(|e| shapegrasp_geometry::GeometryError::io(out, e))?;
    for (i, pose) in poses.iter().enumerate() {
        let cam = template.with_pose(*pose);
        // A per-view noise seed, so views differ but stay reproducible.
        let view_seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(i as u64);
        let (depth, _) = sense(&scene, &cam, mode, view_seed)?;
        cam.save(&out.join(format!("{i:04}.json")))?;
        depth.save(&out.join(format!("{i:04}.png")), cam.depth_scale)?;
        progress(i + 1, poses.len());
    }
    Ok(())
}

/// The points of a depth image in the world frame; with `segment`, only the object's (table
/// removed by RANSAC, object cluster, outliers dropped, bottom recovered). `name` names the
/// image in errors.
pub fn depth_cloud(
    depth: &DepthImage,
    camera: &Camera,
    segment: Option<&SegmentConfig>,
    seed: u64,
    name: &str,
) -> Result<PixelCloud> {
    let mut cloud = backproject(depth, camera, name)?;
    cloud.transform(&camera.world_from_camera);
    if let Some(config) = segment {
        let seg = segment_object(&cloud, camera, camera.position(), config, seed)
            .with_context(|| name.to_string())?;
        tracing::info!(
            points = seg.object.len(),
            recovered = seg.recovered,
            outliers = seg.outliers,
            "object segmented"
        );
        cloud = seg.object;
    }
    Ok(cloud)
}

/// `mesh watertight`: `input` made watertight (mesh-fusion) and written to `output`; returns
/// the summary (faces before and after, decimation, removed components, seconds).
pub fn watertight(input: &Path, output: &Path, resolution: usize, views: usize) -> Result<serde_json::Value> {
    use shapegrasp_datagen::watertight::{WatertightOptions, make_watertight};
    let mesh = load_mesh(input)?;
    let opts = WatertightOptions { resolution, views, ..Default::default() };
    let t = std::time::Instant::now();
    let w = make_watertight(&mesh, &opts).with_context(|| input.display().to_string())?;
    let seconds = t.elapsed().as_secs_f64();
    shapegrasp_geometry::io::save_mesh(output, &w.mesh)?;
    Ok(serde_json::json!({
        "input_faces": mesh.faces.len(),
        "raw_triangles": w.raw_triangles,
        "faces": w.mesh.faces.len(),
        "decimated": w.decimated,
        "removed_components": w.removed_components,
        "watertight": topology::is_watertight(&w.mesh),
        "seconds": seconds,
    }))
}

/// `eval shape`: the shape metrics of the mesh file `pred` against `gt` (both in the truth's
/// normalised frame). A prediction without faces (as marching cubes writes when nothing is
/// inside) is scored as the worst case, as ONet does, not refused.
pub fn shape_metrics(pred: &Path, gt: &Path, opts: &ShapeEvalOptions) -> Result<ShapeMetrics> {
    let p = match load_mesh(pred) {
        Err(shapegrasp_geometry::GeometryError::NoFaces { .. }) => Mesh::default(),
        r => r?,
    };
    evaluate_shape(&p, &load_mesh(gt)?, opts)
        .with_context(|| format!("evaluating {} against {}", pred.display(), gt.display()))
}

/// Writes `value` as pretty JSON (with a final newline) to `path`, atomically.
pub fn write_json<T: Serialize>(path: &std::path::Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| crate::Error::invalid(format!("{}: {e}", path.display())))?;
    Ok(shapegrasp_geometry::io::atomic_write(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?)
}

/// Options of [`make_objects`] (`objects`).
#[derive(Clone, Debug)]
pub struct ObjectsOptions {
    /// Number of objects; categories take turns (object i has category i mod #categories).
    pub n: usize,
    /// Run seed; object i gets seed `object_seed(seed, i)`.
    pub seed: u64,
    /// Output folder: `NNNN_<category>.ply` and `index.json`.
    pub out: PathBuf,
    /// Comma-separated categories (empty: all).
    pub categories: String,
    /// Target triangles per mesh after decimation (0: keep the marching-cubes mesh).
    pub triangles: usize,
    /// Also render a picture of the first objects (up to 4 rows of `preview_cols`) here.
    pub preview: Option<PathBuf>,
    /// Columns of the preview grid.
    pub preview_cols: usize,
    /// Edge of one preview tile in pixels.
    pub preview_tile: u32,
}

#[derive(Serialize)]
struct Index<'a> {
    seed: u64,
    categories: Vec<&'static str>,
    objects: &'a [IndexEntry],
}

/// Generates procedural objects in parallel into `o.out` (meshes, `index.json` of those that
/// worked, optional preview). Returns the number written and a line per failed object.
pub fn make_objects(o: &ObjectsOptions, progress: crate::eval::Progress) -> Result<(usize, Vec<String>)> {
    if o.n == 0 {
        bail!("n = 0: at least one object");
    }
    let cats = parse_categories(&o.categories)?;
    if o.preview.is_some() {
        // Before any object is written: a bad layout must leave nothing behind.
        preview::check_layout(o.preview_cols.max(1), o.preview_tile)
            .with_context(|| "--preview-tile / --preview-cols".to_string())?;
    }
    std::fs::create_dir_all(&o.out).map_err(|e| shapegrasp_geometry::GeometryError::io(&o.out, e))?;
    let opts = MeshOptions { target_triangles: o.triangles, ..MeshOptions::default() };
    let done = AtomicUsize::new(0);
    let results: Vec<_> = (0..o.n)
        .into_par_iter()
        .map(|i| {
            let category = cats[i % cats.len()];
            let seed = object_seed(o.seed, i as u64);
            let file = format!("{i:04}_{category}.ply");
            let r = generate(category, seed, &opts).map_err(Error::from).and_then(|g| {
                shapegrasp_geometry::io::save_mesh(&o.out.join(&file), &g.mesh)?;
                Ok(g)
            });
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, o.n);
            r.map(|g| (IndexEntry::new(&g, file), g))
                .map_err(|e| format!("object {i} ({category}, seed {seed}) failed: {e}"))
        })
        .collect();
    let failures: Vec<String> = results.iter().filter_map(|r| r.as_ref().err().cloned()).collect();
    let made: Vec<_> = results.into_iter().flatten().collect();
    let entries: Vec<IndexEntry> = made.iter().map(|(e, _)| e.clone()).collect();
    let index =
        Index { seed: o.seed, categories: cats.iter().map(|c| c.name()).collect(), objects: &entries };
    write_json(&o.out.join("index.json"), &index)?;
    if let Some(png) = &o.preview {
        let cols = o.preview_cols.max(1);
        let items: Vec<_> = made
            .iter()
            .take(4 * cols)
            .map(|(_, g)| {
                let k = Category::ALL.iter().position(|c| *c == g.spec.category).unwrap_or(0);
                (&g.mesh, preview::palette(k))
            })
            .collect();
        if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| shapegrasp_geometry::GeometryError::io(dir, e))?;
        }
        preview::save_png(&preview::render_grid(&items, cols, o.preview_tile)?, png)?;
        tracing::info!("preview of {} objects: {}", items.len(), png.display());
    }
    Ok((entries.len(), failures))
}

#[cfg(test)]
mod tests {
    use super::packbits;

    #[test]
    fn packbits_matches_numpy() {
        // np.packbits([1,0,1,1,0,0,0,0, 1]) == [176, 128]
        let bits = [true, false, true, true, false, false, false, false, true];
        assert_eq!(packbits(&bits), vec![176, 128]);
        assert!(packbits(&[]).is_empty());
    }
}
