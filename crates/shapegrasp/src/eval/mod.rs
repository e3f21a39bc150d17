//! Evaluations: the cases (held-out views of a dataset split, or of a folder of meshes seen by
//! simulated Kinect views) and the metrics of completion ([`completion`]), grasp success
//! ([`grasp`]), stage 2 at labelled poses ([`heads`]) and physical grasp success in the
//! simulator, the paper's protocol ([`sim`]).
//!
//! Each evaluation returns its rows and summary; printing is the caller's. An object whose
//! views cannot be made (too few points after table removal) is skipped with a warning and
//! counted, so that a caller can decide whether a partial evaluation is acceptable.

pub mod completion;
pub mod grasp;
pub mod heads;
pub mod sim;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::views::{ViewSampling, bounding_radius, hemisphere_views, resting_pose};
use shapegrasp_sensor::{Camera, DepthImage};

use crate::complete::{object_cloud, simulate_on_table};
use crate::error::{Context, Result, bail};

/// Called after each object with (objects done, objects in all), e.g. to draw a progress bar.
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// One evaluation view: the object's segmented cloud and its true mesh (world frame).
pub struct EvalCase {
    /// Object name.
    pub name: String,
    /// View number.
    pub view: usize,
    /// Segmented object cloud (world, m).
    pub cloud: Vec<Vec3>,
    /// Table height under the object (world z), if known.
    pub table_z: Option<f32>,
    /// True mesh (world, m).
    pub gt: Mesh,
    /// The depth image the cloud came from (metres) and its camera.
    pub depth: DepthImage,
    /// The camera of [`EvalCase::depth`].
    pub camera: Camera,
}

/// The views of one evaluation object, loaded on demand.
pub type Case = Box<dyn Fn() -> Result<Vec<EvalCase>> + Send + Sync>;

/// Where the evaluation views come from.
#[derive(Clone, Debug)]
pub enum CaseSource {
    /// A dataset made by `data make`: the first `views` Kinect views of each object of `split`.
    Dataset {
        /// The dataset root.
        data: PathBuf,
        /// The split (`train`, `val`, `test`).
        split: String,
    },
    /// A folder of meshes in metres (e.g. YCB): each on a table, `views` random
    /// upper-hemisphere Kinect views.
    Meshes(PathBuf),
}

impl CaseSource {
    /// The dataset or folder (for reports).
    pub fn path(&self) -> &Path {
        match self {
            CaseSource::Dataset { data, .. } => data,
            CaseSource::Meshes(dir) => dir,
        }
    }
}

/// Which views to evaluate.
#[derive(Clone, Debug)]
pub struct CaseOptions {
    /// Where the views come from.
    pub source: CaseSource,
    /// Views per object.
    pub views: usize,
    /// At most this many objects.
    pub limit: Option<usize>,
    /// Seed of the rendered views and their noise.
    pub seed: u64,
}

/// Mean and standard deviation.
#[derive(Serialize, Clone, Copy, Debug, Default)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population).
    pub std: f64,
}

/// Mean and standard deviation of the finite values (NaN when there is none).
pub fn stat(v: impl Iterator<Item = f64>) -> Stat {
    let v: Vec<f64> = v.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return Stat { mean: f64::NAN, std: f64::NAN };
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    Stat { mean: m, std: var.sqrt() }
}

/// Builds the evaluation cases (one per object; views loaded when the case is called).
pub fn eval_cases(o: &CaseOptions) -> Result<Vec<Case>> {
    if o.views == 0 {
        bail!("views = 0: at least one view per object");
    }
    let mut cases: Vec<Case> = Vec::new();
    match &o.source {
        CaseSource::Dataset { data, split } => {
            let ds = Arc::new(Dataset::open(data, split, InputDepth::Kinect, Some(o.views))?);
            let n = o.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
            for obj in 0..n {
                let ds = ds.clone();
                cases.push(Box::new(move || {
                    (0..ds.objects[obj].views.len())
                        .map(|v| {
                            let (depth, camera, _) = shapegrasp_datagen::read::view_depth(
                                &ds.objects[obj].dir,
                                v,
                                InputDepth::Kinect,
                            )?;
                            Ok(EvalCase {
                                name: ds.objects[obj].id.clone(),
                                view: v,
                                cloud: ds.cloud(obj, v)?.as_ref().clone(),
                                table_z: Some(ds.objects[obj].views[v].table_z),
                                gt: ds.world_mesh(obj, v)?,
                                depth,
                                camera,
                            })
                        })
                        .collect()
                }));
            }
        }
        CaseSource::Meshes(dir) => {
            let files = mesh_files(dir, o.limit)?;
            let (views, seed) = (o.views, o.seed);
            for (oi, f) in files.into_iter().enumerate() {
                cases.push(Box::new(move || mesh_views(f.as_path(), oi, views, seed)));
            }
        }
    }
    Ok(cases)
}

/// The mesh files (PLY, OBJ, STL, OFF) of folder `dir`, sorted by name, at most `limit`; an
/// error when there is none.
pub fn mesh_files(dir: &Path, limit: Option<usize>) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| shapegrasp_geometry::GeometryError::io(dir, e))
        .with_context(|| format!("{}: cannot list", dir.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref(),
                Some("ply" | "obj" | "stl" | "off")
            )
        })
        .collect();
    files.sort();
    if let Some(l) = limit {
        files.truncate(l);
    }
    if files.is_empty() {
        bail!("{}: no mesh files (ply, obj, stl, off)", dir.display());
    }
    Ok(files)
}

/// The `views` simulated Kinect views of the mesh file `f` (object `oi`) on a table.
fn mesh_views(f: &Path, oi: usize, views: usize, seed: u64) -> Result<Vec<EvalCase>> {
    // The mesh is loaded and placed once; each view renders the same scene.
    let mesh = load_mesh(f)?;
    let name = f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let pose = resting_pose(&mesh, 0.0)?;
    let target =
        pose.transform_point3(mesh.aabb().with_context(|| format!("{}: empty mesh", f.display()))?.center());
    let obj_seed = rand::Rng::next_u64(&mut rng::stream(seed, oi as u64));
    let radius = bounding_radius(&mesh);
    let poses = hemisphere_views(target, radius, views, obj_seed, &ViewSampling::default())?;
    poses
        .into_iter()
        .enumerate()
        .map(|(v, cam_pose)| {
            let camera = Camera::kinect_v1(cam_pose);
            let (depth, world) = simulate_on_table(&mesh, &camera, SensorMode::Kinect, obj_seed ^ v as u64)?;
            let what = format!("{} view {v}", f.display());
            let (cloud, table_z) = object_cloud(&depth, &camera, &what, v as u64)?;
            Ok(EvalCase { name: name.clone(), view: v, cloud, table_z, gt: world, depth, camera })
        })
        .collect()
}

/// Loads each object's views and calls `f` on every view; an object whose views cannot be
/// made (e.g. too few points after table removal) is skipped with a warning. An error of `f`
/// stops the evaluation. Returns the number of skipped objects.
pub fn for_each_case(
    cases: &[Case],
    progress: Progress,
    mut f: impl FnMut(EvalCase) -> Result<()>,
) -> Result<usize> {
    let mut skipped = 0;
    for (i, case) in cases.iter().enumerate() {
        match case() {
            Ok(views) => views.into_iter().try_for_each(&mut f)?,
            Err(e) => {
                tracing::warn!("skipped: {e}");
                skipped += 1;
            }
        }
        progress(i + 1, cases.len());
    }
    Ok(skipped)
}
