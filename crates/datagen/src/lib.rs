//! Training-data generation for shapegrasp (Algorithm 1 of Humt, Winkelbauer et al. 2023).
//!
//! Per object: the mesh is made watertight when it is not closed ([`watertight`], the
//! mesh-fusion method), normalised (bounding box centred, longest side
//! 1), its query sets labelled (`geometry::queries`), and V views rendered on the upper hemisphere
//! with the object standing on a table z = 0 at its real size (clean depth, normals, simulated
//! Kinect depth and the camera per view). The layout on disk is described in `docs/DATASET.md`.
//!
//! Safety: each object is written into `DATA/.partial/<id>.<pid>` and renamed to `DATA/<id>` only
//! when complete, so a killed run never leaves a half object and a re-run skips finished ones.
//! Sharding: object `i` of the full list belongs to shard `i % num_shards`.
//!
//! Jobs that cannot mix: `DATA/manifest.json` ([`Manifest`]) records the generating options;
//! a run with other options into the same root is refused with the differing option named
//! (it used to skip every finished object and leave a mixed dataset). A lock file per set of
//! objects (`DATA/.partial/objects-<hash>.lock`, [`ShardLock`]) refuses a second concurrent
//! writer of the same shard, and leftover partial folders are removed only when the process
//! that made them is gone. An empty `.partial/` is removed at the end of a run. The manifest and
//! the lock are generic ([`Manifest::for_job`], [`ShardLock::acquire_ids`]): the facade's
//! `data grasps` and `data grasp-train` use them for their output folders too.
//!
//! Frames: *source* = the mesh file in metres (file coordinates x the collection's scale);
//! *normalised* = `(source - center) * scale` (see [`shapegrasp_geometry::Normalization`]), the
//! frame of `mesh.ply`, `queries.npz` and `surface.npz`; *world* = table plane z = 0, z up, the
//! frame of the cameras. Each view stores `world_from_normalized`, which includes its scale
//! augmentation, so labels move with the object.
#![warn(missing_docs)]

pub mod error;
pub mod read;
pub mod watertight;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rand::RngExt;
use rand::seq::SliceRandom;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::io::npy::NpzBuilder;
use shapegrasp_geometry::io::{atomic_write, load_mesh, save_mesh};
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::queries::{QueryConfig, QuerySet, sample_queries};
use shapegrasp_geometry::{Mesh, Normalization, rng, topology};
use shapegrasp_objects::collection::{Collection, MeshEntry};
use shapegrasp_objects::{Category, MeshOptions, object_seed};
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::depth::save_normals_png;
use shapegrasp_sensor::kinect::{KinectConfig, SensorMode, simulate};
use shapegrasp_sensor::render::{RenderOptions, Scene, render};
use shapegrasp_sensor::views::{ViewSampling, bounding_radius, hemisphere_views, resting_pose};

pub use error::{DatagenError, Result};
pub use watertight::{WatertightOptions, make_watertight};

/// Folder (inside the dataset root) holding objects being written.
pub const PARTIAL_DIR: &str = ".partial";
/// Version of the on-disk layout, stored in every `meta.json`.
pub const FORMAT_VERSION: u32 = 1;
/// Largest relative scale change of the up axis with `scale_aug` (+-20 %).
pub const SCALE_AUG: f32 = 0.2;

/// How to generate each object.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// Views per object.
    pub views: usize,
    /// Scale each view's object along its up axis (world z) by a factor in 1 +- [`SCALE_AUG`].
    pub scale_aug: bool,
    /// Run seed: everything random derives from it and the object index.
    pub seed: u64,
    /// Query sets (normalised frame).
    pub queries: QueryConfig,
    /// The depth camera (its pose is replaced per view).
    pub camera: Camera,
    /// Camera positions.
    pub sampling: ViewSampling,
    /// Meshing of procedural objects.
    pub mesh_options: MeshOptions,
    /// Watertight conversion of meshes that are not closed (step 1).
    pub watertight: WatertightOptions,
    /// How meshes of a collection get their real size.
    pub mesh_size: MeshSize,
    /// How the object is put on the table.
    pub rest: Rest,
}

/// How `data make` puts an object on the table before it renders the views.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Rest {
    /// As it comes to rest in the simulator (crate `shapegrasp-sim`: dropped by its lowest point
    /// onto the table and settled for up to [`REST_LIMIT`] s): the pose a real object lies in,
    /// and the one `eval grasp --sim` plans and grasps on. A hammer lies on its side, an
    /// ellipsoid on its long axis, a cone on its base or its flank.
    #[default]
    Physics,
    /// As the mesh comes, translated down to the table by its lowest point (layouts made
    /// before session 13; `data make --rest lowest-point`).
    LowestPoint,
}

/// Longest simulated time an object may take to come to rest in [`Rest::Physics`] (s); one
/// still moving then is used as it lies, with a warning.
pub const REST_LIMIT: f32 = 6.0;

/// `mesh` (metres) as it lies at rest on the table z = 0 ([`Rest::Physics`]), centred on the
/// vertical axis, with the rigid transform that took it there.
fn rest_on_table(mesh: &Mesh, id: &str) -> Result<(Mesh, Mat4)> {
    let lowest = resting_pose(mesh, 0.0)?;
    let placed = mesh.transformed(&lowest);
    let params = shapegrasp_sim::SimParams::default();
    let sim = |e: shapegrasp_sim::SimError| DatagenError::object(id, format!("settling on the table: {e}"));
    let object = shapegrasp_sim::SimObject::new(&placed, id, &params).map_err(sim)?;
    let (world, pose, rest) =
        shapegrasp_sim::rest_on_table(&placed, &object, &params, REST_LIMIT).map_err(sim)?;
    if rest.at_rest {
        tracing::debug!(object = %id, "at rest after {:.2} s, moved {:.4} m", rest.time, rest.drift);
    } else {
        tracing::warn!(object = %id, "still moving after {REST_LIMIT} s on the table; used as it lies then");
    }
    Ok((world, Mat4::from_rotation_translation(pose.rotation, pose.translation) * lowest))
}

/// How a collection's meshes get their real size (procedural objects are made at real size).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MeshSize {
    /// Meshes with a scale from their URDF, and meshes whose longest side already lies in
    /// [`PLAUSIBLE_SIZE`] (taking file units as metres: a lab's scans), keep their size; any
    /// other mesh (ShapeNet's unit-normalised models, files in millimetres) is scaled uniformly
    /// so that its longest side is drawn uniformly from [`size_range`] of its category, from the
    /// object's seed.
    #[default]
    Auto,
    /// The file's size (times its URDF scale) as it is.
    File,
}

/// Longest sides (m) taken as a real household-object size: 2..30 cm, the range.
pub const PLAUSIBLE_SIZE: (f32, f32) = (0.02, 0.30);

/// The range (m) the longest side of a rescaled mesh of `category` is drawn from: typical sizes
/// for the ShapeNet synsets of graspable household objects (by synset id or name), else
/// 6..30 cm. All lie within [`PLAUSIBLE_SIZE`].
pub fn size_range(category: &str) -> (f32, f32) {
    match category.to_ascii_lowercase().as_str() {
        "02876657" | "bottle" => (0.15, 0.30),
        "02946921" | "can" => (0.08, 0.15),
        "03797390" | "mug" => (0.08, 0.13),
        "02880940" | "bowl" => (0.10, 0.25),
        "03593526" | "jar" => (0.10, 0.25),
        "04401088" | "telephone" | "phone" => (0.10, 0.20),
        "03624134" | "knife" => (0.15, 0.30),
        "04074963" | "remote" | "remote_control" => (0.12, 0.20),
        "02942699" | "camera" => (0.08, 0.15),
        _ => (0.06, 0.30),
    }
}

/// The uniform factor that gives a collection mesh its real size under `policy`, and how it was
/// chosen (for `meta.json`). `extent` is the mesh's bounding-box size after its URDF scale.
pub fn real_size_factor(extent: Vec3, entry: &MeshEntry, policy: MeshSize, seed: u64) -> (f32, String) {
    let longest = extent.max_element();
    if policy == MeshSize::File {
        return (1.0, "file".into());
    }
    if entry.scale != Vec3::ONE {
        return (1.0, "file (URDF scale)".into());
    }
    if (PLAUSIBLE_SIZE.0..=PLAUSIBLE_SIZE.1).contains(&longest) {
        return (1.0, "file (plausible size)".into());
    }
    let (lo, hi) = size_range(&entry.category);
    let target = rng::stream(seed ^ 0x512e, 0).random_range(lo..=hi);
    let how = format!(
        "rescaled: longest side {longest} (file units) -> {target:.4} m, drawn from [{lo}, {hi}] m for category {}",
        entry.category
    );
    (target / longest, how)
}

impl Config {
    /// The paper's setting: 100 views, full query sets, a Kinect v1 at 640x480.
    pub fn full(seed: u64) -> Self {
        Self {
            views: 100,
            scale_aug: false,
            seed,
            queries: QueryConfig::default(),
            camera: Camera::kinect_v1(Mat4::IDENTITY),
            sampling: ViewSampling::default(),
            mesh_options: MeshOptions::default(),
            watertight: WatertightOptions::default(),
            mesh_size: MeshSize::Auto,
            rest: Rest::Physics,
        }
    }

    /// Small settings for tests and previews: 3 views, [`QueryConfig::small`], a 160x120 camera
    /// with the Kinect's field of view, coarser procedural meshes, watertight conversion at 128^3
    /// from 24 views.
    pub fn small(seed: u64) -> Self {
        let mut camera = Camera::kinect_v1(Mat4::IDENTITY);
        camera.width = 160;
        camera.height = 120;
        camera.fx /= 4.0;
        camera.fy /= 4.0;
        camera.cx = 79.5;
        camera.cy = 59.5;
        Self {
            views: 3,
            queries: QueryConfig::small(),
            camera,
            mesh_options: MeshOptions { voxel: 0.003, target_triangles: 1500, ..MeshOptions::default() },
            watertight: WatertightOptions { resolution: 128, views: 24, ..WatertightOptions::default() },
            ..Self::full(seed)
        }
    }
}

/// Where an object's mesh comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// A procedural object (`shapegrasp_objects::generate(category, seed, ..)`).
    Procedural {
        /// Its family.
        category: Category,
        /// Its seed.
        seed: u64,
    },
    /// A mesh file of a collection.
    File(MeshEntry),
}

/// One object of the dataset.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    /// Position in the full object list (decides the shard and the random streams).
    pub index: usize,
    /// Folder name, unique in the dataset.
    pub id: String,
    /// Category name (the split is per category).
    pub category: String,
    /// Where the mesh comes from.
    pub source: Source,
}

/// The full list of `n` procedural objects of `families` (empty: all of [`Category::ALL`]):
/// object `i` is of `families[i % families.len()]` with seed `object_seed(seed, i)`. The
/// datasets made before 2026-12-24 are `families` = [`Category::V1`].
pub fn procedural_jobs(n: usize, seed: u64, families: &[Category]) -> Vec<Job> {
    let families = if families.is_empty() { &Category::ALL[..] } else { families };
    (0..n)
        .map(|i| {
            let category = families[i % families.len()];
            Job {
                index: i,
                id: format!("{}_{i:06}", category.name()),
                category: category.name().to_string(),
                source: Source::Procedural { category, seed: object_seed(seed, i as u64) },
            }
        })
        .collect()
}

/// The distinct families of the procedural jobs among `jobs`, in order of first appearance.
fn procedural_families(jobs: &[Job]) -> Vec<Category> {
    let mut out = Vec::new();
    for j in jobs {
        if let Source::Procedural { category, .. } = j.source
            && !out.contains(&category)
        {
            out.push(category);
        }
    }
    out
}

/// The full list of a mesh collection (see `shapegrasp_objects::collection`), in its
/// deterministic order; ids are `<category>_<id>` made file-name safe and unique.
pub fn collection_jobs(dir: &Path) -> Result<Vec<Job>> {
    let entries = Collection::scan(dir)?;
    let mut seen = BTreeMap::<String, usize>::new();
    Ok(entries
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            let base = format!("{}_{}", safe_name(&e.category), safe_name(&e.id));
            let k = seen.entry(base.clone()).or_insert(0);
            let id = if *k == 0 { base } else { format!("{base}_{k}") };
            *k += 1;
            Job { index: i, id, category: e.category.clone(), source: Source::File(e) }
        })
        .collect())
}

fn safe_name(s: &str) -> String {
    let t: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' }).collect();
    if t.is_empty() { "_".into() } else { t }
}

/// Which shard of `num_shards` object `index` belongs to.
pub fn shard_of(index: usize, num_shards: usize) -> usize {
    index % num_shards.max(1)
}

/// The objects of shard `shard` of `num_shards`. Fails for `shard >= num_shards` or 0 shards.
pub fn shard(jobs: &[Job], shard: usize, num_shards: usize) -> Result<Vec<Job>> {
    if num_shards == 0 || shard >= num_shards {
        return Err(DatagenError::Invalid {
            context: "shard".into(),
            message: format!("shard {shard} of {num_shards}: need 0 <= shard < num_shards"),
        });
    }
    Ok(jobs.iter().filter(|j| shard_of(j.index, num_shards) == shard).cloned().collect())
}

/// The train/val split (`split.json`).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    /// Training object ids, sorted.
    pub train: Vec<String>,
    /// Validation object ids, sorted.
    pub val: Vec<String>,
}

/// Splits 90/10 per category, deterministically from `seed` and the full list (every shard
/// computes the same split). Each category gets `round(n / 10)` validation objects.
pub fn split(jobs: &[Job], seed: u64) -> Split {
    let mut by_cat = BTreeMap::<&str, Vec<&str>>::new();
    for j in jobs {
        by_cat.entry(&j.category).or_default().push(&j.id);
    }
    let mut out = Split::default();
    for (k, (_, mut ids)) in by_cat.into_iter().enumerate() {
        ids.sort_unstable();
        ids.shuffle(&mut rng::stream(seed ^ 0x5b11_7000, k as u64));
        let n_val = (ids.len() as f64 * 0.1).round() as usize;
        out.val.extend(ids[..n_val].iter().map(|s| s.to_string()));
        out.train.extend(ids[n_val..].iter().map(|s| s.to_string()));
    }
    out.train.sort();
    out.val.sort();
    out
}

/// What `meta.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// Layout version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// The object id (folder name).
    pub id: String,
    /// Category name.
    pub category: String,
    /// `procedural:<category>:<seed>` or the mesh file's path.
    pub source: String,
    /// Per-axis factor applied to the file's coordinates to get metres (1 for procedural): the
    /// URDF scale times the real-size factor (see [`MeshSize`]); with a ShapeNet model's up-axis
    /// turn, per file axis (see `source_from_file`).
    pub scale: [f32; 3],
    /// Source (metres) -> normalised frame.
    pub normalization: Normalization,
    /// The same as a row-major 4x4 matrix.
    pub normalized_from_source: [[f32; 4]; 4],
    /// Bounding-box sides in metres.
    pub size_m: [f32; 3],
    /// Enclosed volume, m^3.
    pub volume_m3: f64,
    /// Triangles of `mesh.ply`.
    pub triangles: usize,
    /// Number of views.
    pub views: usize,
    /// Seed of this object's random streams.
    pub seed: u64,
    /// Whether views are scale-augmented.
    pub scale_aug: bool,
    /// How the real size was chosen (`procedural (real size)`, `file ...` or `rescaled: ...`,
    /// see [`MeshSize`]); empty in datasets made before it was recorded.
    #[serde(default)]
    pub size_source: String,
    /// Mesh file -> source frame (metres), row-major 4x4: the URDF scale, for ShapeNet models the
    /// y-up -> z-up rotation ([`z_up_from_y_up`]), and the real-size factor. Identity for
    /// procedural objects and in datasets made before it was recorded.
    #[serde(default = "identity_rows")]
    pub source_from_file: [[f32; 4]; 4],
}

/// The per-view record added to `camera.json` beside the camera fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewInfo {
    /// View number.
    pub view: usize,
    /// Scale of the object along world z in this view (1 without augmentation).
    pub scale_z: f32,
    /// Normalised frame -> world (row-major; includes `scale_z`): where the query points lie.
    pub world_from_normalized: [[f32; 4]; 4],
    /// Table height (world z, metres).
    pub table_z: f32,
}

/// How one object ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Written now, with this many views.
    Done {
        /// Views written.
        views: usize,
    },
    /// Already complete on disk: skipped.
    Skipped,
    /// Could not be generated; the reason.
    Failed(String),
}

/// The result of a run over some objects.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Objects written now.
    pub done: usize,
    /// Objects found complete and skipped.
    pub skipped: usize,
    /// Views written now.
    pub views: usize,
    /// `(id, reason)` of each failed object, in list order.
    pub failures: Vec<(String, String)>,
    /// Leftover partial folders removed.
    pub cleaned: usize,
}

fn rows(m: &Mat4) -> [[f32; 4]; 4] {
    [0, 1, 2, 3].map(|r| m.row(r).to_array())
}

/// Parses a row-major 4x4 matrix.
pub fn from_rows(r: &[[f32; 4]; 4]) -> Mat4 {
    Mat4::from_cols_array_2d(r).transpose()
}

fn io<T>(path: &Path, r: std::io::Result<T>) -> Result<T> {
    r.map_err(|e| DatagenError::io(path, e))
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).expect("plain data serialises");
    atomic_write(path, |w| {
        w.write_all(text.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(())
}

/// Whether `DATA/<id>` is a complete object (it exists only after the final rename).
pub fn is_complete(out: &Path, id: &str) -> bool {
    out.join(id).join("meta.json").is_file()
}

/// Removes leftover partial folders of the given objects (from a killed run). Only these ids'
/// folders are touched, so shards running at the same time in one root do not disturb each
/// other, and only those whose writing process (`<id>.<pid>`) is gone: a live run's folder is
/// never removed (two runs on one shard used to delete each other's work in progress).
pub fn clean_partials(out: &Path, jobs: &[Job]) -> Result<usize> {
    let dir = out.join(PARTIAL_DIR);
    let Ok(read) = std::fs::read_dir(&dir) else { return Ok(0) };
    let ids: std::collections::HashSet<&str> = jobs.iter().map(|j| j.id.as_str()).collect();
    let mut n = 0;
    for entry in read {
        let entry = io(&dir, entry)?;
        let name = entry.file_name().to_string_lossy().to_string();
        let (id, pid) =
            name.rsplit_once('.').map_or((name.as_str(), None), |(a, p)| (a, p.parse::<u32>().ok()));
        let alive = pid.is_some_and(|p| p != std::process::id() && shapegrasp_geometry::io::process_alive(p));
        if ids.contains(id) && !alive && entry.file_type().is_ok_and(|t| t.is_dir()) {
            io(&entry.path(), std::fs::remove_dir_all(entry.path()))?;
            n += 1;
        }
    }
    Ok(n)
}

/// The options a job's output folder was made with (`OUT/manifest.json`): every value that
/// changes the bytes of an item. Written by `data make` (a dataset root, [`Manifest::new`]) and,
/// through [`Manifest::for_job`], by the other resumable jobs (`data grasps`, `data
/// grasp-train`), so that a resume with other options is refused instead of mixing outputs.
/// Nested settings are recorded by their `Debug` text, which names every field and value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The command that made the folder ([`DATA_MAKE_JOB`] when absent: manifests written
    /// before the field existed were all `data make`'s).
    #[serde(default = "data_make_job")]
    pub job: String,
    /// Layout version of the job's output ([`FORMAT_VERSION`] for `data make`).
    pub format_version: u32,
    /// Option name -> value, in name order.
    pub options: BTreeMap<String, serde_json::Value>,
}

/// Name of the manifest file in a dataset root (or another job's output folder).
pub const MANIFEST_FILE: &str = "manifest.json";

/// [`Manifest::job`] of `data make`.
pub const DATA_MAKE_JOB: &str = "data make";

fn data_make_job() -> String {
    DATA_MAKE_JOB.to_string()
}

impl Manifest {
    /// The manifest of generating `all_jobs` with `config` (`data make`).
    pub fn new(all_jobs: &[Job], config: &Config) -> Self {
        let debug = |v: &dyn std::fmt::Debug| serde_json::Value::String(format!("{v:?}"));
        let mut options = BTreeMap::from([
            ("objects".to_string(), all_jobs.len().into()),
            ("object_ids_fnv1a".to_string(), ids_digest(all_jobs.iter().map(|j| j.id.as_str())).into()),
            ("seed".to_string(), config.seed.into()),
            ("views".to_string(), config.views.into()),
            ("scale_aug".to_string(), config.scale_aug.into()),
            ("camera".to_string(), config.camera.to_json()),
            ("queries".to_string(), debug(&config.queries)),
            ("sampling".to_string(), debug(&config.sampling)),
            ("mesh_options".to_string(), debug(&config.mesh_options)),
            ("watertight".to_string(), debug(&config.watertight)),
            ("mesh_size".to_string(), debug(&config.mesh_size)),
            ("rest".to_string(), debug(&config.rest)),
        ]);
        // The families a procedural run cycles through, recorded when they are not the 13 of
        // the library before 2026-12-24, so that those datasets' manifests stay as they were
        // and a resume with other families is refused by name (the ids would differ too).
        let families = procedural_families(all_jobs);
        if !families.is_empty() && families[..] != Category::V1[..families.len().min(Category::V1.len())] {
            options.insert(
                "families".to_string(),
                serde_json::Value::String(families.iter().map(|c| c.name()).collect::<Vec<_>>().join(",")),
            );
        }
        Self::for_job(DATA_MAKE_JOB, FORMAT_VERSION, options)
    }

    /// The manifest of another job (`job`: its command, e.g. `data grasps`) writing layout
    /// `format_version` with `options`.
    pub fn for_job(job: &str, format_version: u32, options: BTreeMap<String, serde_json::Value>) -> Self {
        Self { job: job.to_string(), format_version, options }
    }

    /// Writes the manifest into `out`, or, when one is there, checks that it is the same: a
    /// difference is an error naming the first differing option with both values (or the job
    /// that made the folder, when another one did). A root that already holds objects but no
    /// manifest (made before manifests) gets one.
    pub fn check_or_write(&self, out: &Path) -> Result<()> {
        let path = out.join(MANIFEST_FILE);
        if !path.exists() {
            return write_json(&path, self);
        }
        let text = io(&path, std::fs::read_to_string(&path))?;
        let old: Manifest = serde_json::from_str(&text)
            .map_err(|e| DatagenError::format(&path, format!("bad manifest: {e}")))?;
        if old.job != self.job {
            return Err(DatagenError::format(
                &path,
                format!("this folder was made by `{}`, not `{}`: choose another --out", old.job, self.job),
            ));
        }
        if old.format_version != self.format_version {
            return Err(DatagenError::format(
                &path,
                format!(
                    "dataset has layout version {}, this program writes {}",
                    old.format_version, self.format_version
                ),
            ));
        }
        let keys: std::collections::BTreeSet<&String> =
            old.options.keys().chain(self.options.keys()).collect();
        for k in keys {
            let (a, b) = (old.options.get(k), self.options.get(k));
            if a != b {
                let show =
                    |v: Option<&serde_json::Value>| v.map_or("(absent)".to_string(), |v| v.to_string());
                return Err(DatagenError::format(
                    &path,
                    format!(
                        "the dataset was made with option `{k}` = {}, this run has {}: resume with the same options or choose another --out",
                        show(a),
                        show(b)
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// FNV-1a of `bytes` (a stable digest for names and manifests, not for security).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The digest of a list of ids, in order ([`fnv1a`] of the ids, one a line, as 16 hex digits):
/// the `object_ids_fnv1a` of a manifest and the name of a shard's lock.
pub fn ids_digest<'a>(ids: impl IntoIterator<Item = &'a str>) -> String {
    let mut text = String::new();
    for id in ids {
        text.push_str(id);
        text.push('\n');
    }
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// An exclusive lock on one set of items (a shard) of an output folder (a dataset root, or the
/// folder of `data grasps` / `data grasp-train`): the file `OUT/.partial/objects-<hash of the
/// ids>.lock` holding the owner's process id, created with `O_EXCL` and removed when dropped
/// (with `.partial/` when it is then empty). A lock left by a killed process (its id no longer
/// alive) is taken over.
#[derive(Debug)]
pub struct ShardLock {
    path: PathBuf,
}

impl ShardLock {
    /// Takes the lock of `jobs` in `out`; an error naming the lock file and the owner when a
    /// live process holds it.
    pub fn acquire(out: &Path, jobs: &[Job]) -> Result<Self> {
        Self::acquire_ids(out, jobs.iter().map(|j| j.id.as_str()))
    }

    /// The lock file of the items `ids` (a shard's, in order) in the output folder `out`.
    pub fn path_of<'a>(out: &Path, ids: impl IntoIterator<Item = &'a str>) -> PathBuf {
        out.join(PARTIAL_DIR).join(format!("objects-{}.lock", ids_digest(ids)))
    }

    /// Takes the lock of the items `ids` (a shard of any job: objects of `data make`, grasp
    /// files of `data grasps`, examples of `data grasp-train`) in the output folder `out`
    /// ([`ShardLock::path_of`]); an error naming the lock file and the owner when a live
    /// process holds it.
    pub fn acquire_ids<'a>(out: &Path, ids: impl IntoIterator<Item = &'a str>) -> Result<Self> {
        let path = Self::path_of(out, ids);
        let dir = out.join(PARTIAL_DIR);
        io(&dir, std::fs::create_dir_all(&dir))?;
        for _ in 0..2 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    use std::io::Write;
                    io(&path, writeln!(f, "{}", std::process::id()))?;
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let owner =
                        std::fs::read_to_string(&path).ok().and_then(|t| t.trim().parse::<u32>().ok());
                    match owner {
                        Some(pid)
                            if pid == std::process::id() || shapegrasp_geometry::io::process_alive(pid) =>
                        {
                            return Err(DatagenError::format(
                                &path,
                                format!(
                                    "another run (process {pid}) is writing these objects; wait for it to end (delete the lock only if that process is gone)"
                                ),
                            ));
                        }
                        // Dead owner (killed run) or a lock cut off before its id was written.
                        _ => {
                            tracing::info!("{}: taking over the lock of a run that is gone", path.display());
                            match std::fs::remove_file(&path) {
                                Ok(()) => {}
                                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                                Err(e) => return Err(DatagenError::io(&path, e)),
                            }
                        }
                    }
                }
                Err(e) => return Err(DatagenError::io(&path, e)),
            }
        }
        Err(DatagenError::format(&path, "could not take the lock (another run keeps taking it)"))
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for ShardLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        // The last run out removes the then empty `.partial/` (fails harmlessly otherwise).
        if let Some(dir) = self.path.parent() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// Generates `jobs` (in parallel) into `out`, skipping complete objects; `on_done` is called
/// after each object (for a progress bar). Writes `split.json` of `all_jobs` too. Refuses a
/// root made with other options ([`Manifest`]) and a second concurrent run on the same objects
/// ([`ShardLock`]).
pub fn run(
    all_jobs: &[Job],
    jobs: &[Job],
    out: &Path,
    config: &Config,
    on_done: &(dyn Fn(&Job, &Outcome) + Sync),
) -> Result<Summary> {
    io(out, std::fs::create_dir_all(out))?;
    Manifest::new(all_jobs, config).check_or_write(out)?;
    let _lock = ShardLock::acquire(out, jobs)?;
    write_json(&out.join("split.json"), &split(all_jobs, config.seed))?;
    let cleaned = clean_partials(out, jobs)?;
    let views = AtomicUsize::new(0);
    let outcomes: Vec<Outcome> = jobs
        .par_iter()
        .map(|job| {
            let outcome = if is_complete(out, &job.id) {
                Outcome::Skipped
            } else {
                match make_object(job, out, config) {
                    Ok(n) => {
                        views.fetch_add(n, Ordering::Relaxed);
                        Outcome::Done { views: n }
                    }
                    Err(e) => {
                        tracing::warn!("{e}");
                        Outcome::Failed(e.to_string())
                    }
                }
            };
            on_done(job, &outcome);
            outcome
        })
        .collect();
    let mut s = Summary { cleaned, views: views.into_inner(), ..Summary::default() };
    for (job, o) in jobs.iter().zip(outcomes) {
        match o {
            Outcome::Done { .. } => s.done += 1,
            Outcome::Skipped => s.skipped += 1,
            Outcome::Failed(r) => s.failures.push((job.id.clone(), r)),
        }
    }
    Ok(s)
}

/// Whether a collection mesh is a ShapeNet model (`model.obj` of v1, `models/model_normalized.obj`
/// of v2): those are y-up and are turned z-up before use.
pub fn is_shapenet_model(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let parent = path.parent().and_then(|p| p.file_name()).and_then(|n| n.to_str()).unwrap_or("");
    name == "model.obj" || (name == "model_normalized.obj" && parent == "models")
}

/// The rotation that turns a y-up mesh z-up (+90 degrees about x: y -> z, z -> -y).
pub fn z_up_from_y_up() -> Mat4 {
    Mat4::from_rotation_x(std::f32::consts::FRAC_PI_2)
}

fn identity_rows() -> [[f32; 4]; 4] {
    rows(&Mat4::IDENTITY)
}

/// The object's mesh in metres, its source description, `source_from_file` (URDF scale,
/// ShapeNet up axis, real-size factor), seed, and how its size was chosen.
fn load_object(job: &Job, config: &Config) -> Result<(Mesh, String, Mat4, u64, String)> {
    let obj_seed = object_seed(config.seed, job.index as u64);
    match &job.source {
        Source::Procedural { category, seed } => {
            let g = shapegrasp_objects::generate(*category, *seed, &config.mesh_options)?;
            let source = format!("procedural:{}:{seed}", category.name());
            Ok((g.mesh, source, Mat4::IDENTITY, *seed, "procedural (real size)".into()))
        }
        Source::File(e) => {
            let mut mesh = load_mesh(&e.path)?;
            let mut from_file = Mat4::from_scale(e.scale);
            if is_shapenet_model(&e.path) {
                from_file = z_up_from_y_up() * from_file;
            }
            if from_file != Mat4::IDENTITY {
                mesh.transform(&from_file);
            }
            let extent = mesh.aabb().map(|b| b.extent()).unwrap_or(Vec3::ZERO);
            if !(extent.is_finite() && extent.max_element() > 0.0) {
                return Err(DatagenError::object(
                    &job.id,
                    format!("{}: degenerate bounding box {extent}", e.path.display()),
                ));
            }
            let (factor, how) = real_size_factor(extent, e, config.mesh_size, obj_seed);
            if factor != 1.0 {
                mesh.transform(&Mat4::from_scale(Vec3::splat(factor)));
                from_file = Mat4::from_scale(Vec3::splat(factor)) * from_file;
            }
            Ok((mesh, e.path.display().to_string(), from_file, obj_seed, how))
        }
    }
}

/// Wall-clock seconds spent per stage of one object (see [`make_object_timed`]); the view
/// stages are summed over all views.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Loading or generating the mesh.
    pub load: f64,
    /// Closedness check, watertight conversion (when not closed), normalising.
    pub watertight: f64,
    /// Settling the object on the table in the simulator ([`Rest::Physics`]).
    pub rest: f64,
    /// Writing `mesh.ply`.
    pub mesh_write: f64,
    /// Drawing and labelling the query sets and surface samples.
    pub queries: f64,
    /// Writing `queries.npz` and `surface.npz`.
    pub npz_write: f64,
    /// Building the scenes (BVHs) of the views.
    pub scene: f64,
    /// Ray-cast depth and normals.
    pub render: f64,
    /// The Kinect simulation.
    pub kinect: f64,
    /// Encoding and writing the three PNGs of each view.
    pub png: f64,
    /// Writing `camera.json` files and `meta.json`, the final rename.
    pub json: f64,
}

impl StageTimes {
    /// Sum of all stages (s).
    pub fn total(&self) -> f64 {
        self.load
            + self.watertight
            + self.rest
            + self.mesh_write
            + self.queries
            + self.npz_write
            + self.scene
            + self.render
            + self.kinect
            + self.png
            + self.json
    }

    /// `(name, seconds)` of each stage, in pipeline order.
    pub fn stages(&self) -> [(&'static str, f64); 11] {
        [
            ("load", self.load),
            ("watertight+normalise", self.watertight),
            ("rest on the table", self.rest),
            ("mesh.ply", self.mesh_write),
            ("queries", self.queries),
            ("npz write", self.npz_write),
            ("scene/BVH", self.scene),
            ("render depth+normals", self.render),
            ("kinect", self.kinect),
            ("png encode+write", self.png),
            ("json+rename", self.json),
        ]
    }
}

/// Seconds of wall-clock time since the first call in this process (the default clock of
/// [`make_object_timed`]).
pub fn wall_seconds() -> f64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_secs_f64()
}

/// A stopwatch over a clock function (seconds).
struct Clock {
    now: fn() -> f64,
    last: f64,
}

impl Clock {
    fn start(now: fn() -> f64) -> Self {
        Self { now, last: now() }
    }

    /// Adds the seconds since the last lap to `acc`.
    fn lap(&mut self, acc: &mut f64) {
        let t = (self.now)();
        *acc += t - self.last;
        self.last = t;
    }

    fn restart(&mut self) {
        self.last = (self.now)();
    }
}

/// Generates one object into `out/<id>` (via a partial folder and a rename); returns the views
/// written.
pub fn make_object(job: &Job, out: &Path, config: &Config) -> Result<usize> {
    make_object_timed(job, out, config, wall_seconds).map(|(views, _)| views)
}

/// [`make_object`] that also returns the time spent per stage, read from `clock` (seconds;
/// [`wall_seconds`], or a CPU-time clock of the calling thread to measure on a loaded machine).
pub fn make_object_timed(
    job: &Job,
    out: &Path,
    config: &Config,
    clock: fn() -> f64,
) -> Result<(usize, StageTimes)> {
    let mut times = StageTimes::default();
    let mut clock = Clock::start(clock);
    let (mut mesh, source, mut source_from_file, seed, size_source) = load_object(job, config)?;
    // Per-axis scale of file units (the transform is a rotation times a diagonal scale).
    let scale = Vec3::new(
        source_from_file.x_axis.truncate().length(),
        source_from_file.y_axis.truncate().length(),
        source_from_file.z_axis.truncate().length(),
    );
    clock.lap(&mut times.load);
    let report = topology::edge_report(&mesh);
    if !report.is_closed_volume() {
        // Step 1: make watertight (meshes that are already closed are used as they are).
        let t = std::time::Instant::now();
        let w = make_watertight(&mesh, &config.watertight).map_err(|e| {
            DatagenError::object(&job.id, format!("{source}: watertight conversion failed: {e}"))
        })?;
        tracing::info!(
            object = %job.id,
            "not closed ({} boundary, {} unbalanced edges): made watertight, {} triangles, {:.2} s",
            report.boundary_edges,
            report.unbalanced_edges,
            w.mesh.faces.len(),
            t.elapsed().as_secs_f64()
        );
        mesh = w.mesh;
    }
    let volume = mesh.signed_volume();
    if volume.is_nan() || volume <= 0.0 {
        return Err(DatagenError::object(
            &job.id,
            format!("{source}: enclosed volume {volume} is not positive"),
        ));
    }
    clock.lap(&mut times.watertight);
    if config.rest == Rest::Physics {
        // The settled mesh becomes the source: normalisation, views and the labels of `data
        // grasps` (which read it back through `source_from_file` and the normalisation) all see
        // the object as it lies.
        let (rested, world_from_source) = rest_on_table(&mesh, &job.id)?;
        mesh = rested;
        source_from_file = world_from_source * source_from_file;
    }
    clock.lap(&mut times.rest);
    let norm = mesh.normalization()?;
    let mut normalized = mesh.clone();
    normalized.normalize()?;
    // Rounding in the transform can make nearly collinear triangles (decimation lines vertices
    // up on flat faces) exactly collinear; the loader drops those, which would open mesh.ply.
    if !shapegrasp_objects::mesh::split_slivers(&mut normalized) {
        return Err(DatagenError::object(
            &job.id,
            format!("{source}: zero-area triangles remain after normalising"),
        ));
    }

    let tmp = out.join(PARTIAL_DIR).join(format!("{}.{}", job.id, std::process::id()));
    if tmp.exists() {
        io(&tmp, std::fs::remove_dir_all(&tmp))?;
    }
    io(&tmp, std::fs::create_dir_all(tmp.join("views")))?;
    clock.lap(&mut times.watertight);
    let written = write_object(job, &tmp, config, &mesh, &normalized, norm, seed, &mut times, clock.now);
    clock.restart();
    let result = written.and_then(|views| {
        let meta = Meta {
            format_version: FORMAT_VERSION,
            id: job.id.clone(),
            category: job.category.clone(),
            source: source.clone(),
            scale: scale.to_array(),
            normalization: norm,
            normalized_from_source: rows(&norm.matrix()),
            size_m: mesh.aabb().map(|b| b.extent().to_array()).unwrap_or_default(),
            volume_m3: volume,
            triangles: normalized.faces.len(),
            views,
            seed,
            scale_aug: config.scale_aug,
            size_source: size_source.clone(),
            source_from_file: rows(&source_from_file),
        };
        // meta.json last: its presence marks a complete object.
        write_json(&tmp.join("meta.json"), &meta)?;
        let dest = out.join(&job.id);
        match std::fs::rename(&tmp, &dest) {
            Ok(()) => Ok(views),
            // Another process finished the same object first: keep its copy.
            Err(_) if is_complete(out, &job.id) => Ok(views),
            Err(e) => Err(DatagenError::io(&dest, e)),
        }
    });
    if result.is_err() || tmp.exists() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    clock.lap(&mut times.json);
    tracing::debug!(object = %job.id, ?times, "stage times (s)");
    result.map(|views| (views, times))
}

fn write_queries(dir: &Path, q: &QuerySet) -> Result<()> {
    let occ = |o: &[bool]| o.iter().map(|&b| b as u8).collect::<Vec<u8>>();
    let mut b = NpzBuilder::new();
    b.add_points("uniform_points", &q.uniform.points)?;
    b.add("uniform_occupancies", &[q.uniform.points.len()], &occ(&q.uniform.occupancies))?;
    b.add_points("noisy_points", &q.noisy.points)?;
    b.add("noisy_occupancies", &[q.noisy.points.len()], &occ(&q.noisy.occupancies))?;
    b.add("noise_sigmas", &[q.noise_sigmas.len()], &q.noise_sigmas)?;
    b.add_points("ball_points", &q.balls.points)?;
    b.add("ball_occupancies", &[q.balls.points.len()], &occ(&q.balls.occupancies))?;
    b.add("ball_radii", &[q.ball_radii.len()], &q.ball_radii)?;
    b.write(&dir.join("queries.npz"))?;
    let mut s = NpzBuilder::new();
    s.add_points("points", &q.surface_points)?;
    s.add_points("normals", &q.surface_normals)?;
    s.write(&dir.join("surface.npz"))?;
    Ok(())
}

/// The per-view scale factor along z: `1 + SCALE_AUG * u`, u uniform in [-1, 1].
pub fn view_scale(seed: u64, view: usize, scale_aug: bool) -> f32 {
    if !scale_aug {
        return 1.0;
    }
    let mut r = rng::stream(seed ^ 0x5ca1e, view as u64);
    1.0 + SCALE_AUG * r.random_range(-1.0f32..=1.0)
}

#[allow(clippy::too_many_arguments)]
fn write_object(
    job: &Job,
    dir: &Path,
    config: &Config,
    mesh: &Mesh,
    normalized: &Mesh,
    norm: Normalization,
    seed: u64,
    times: &mut StageTimes,
    now: fn() -> f64,
) -> Result<usize> {
    let mut clock = Clock::start(now);
    save_mesh(&dir.join("mesh.ply"), normalized)?;
    clock.lap(&mut times.mesh_write);
    let q = sample_queries(normalized, &config.queries, seed)?;
    clock.lap(&mut times.queries);
    write_queries(dir, &q)?;
    clock.lap(&mut times.npz_write);

    let table_z = 0.0;
    let rest = resting_pose(mesh, table_z)?;
    let target = mesh.aabb().map(|b| rest.transform_point3(b.center())).unwrap_or(Vec3::ZERO);
    let poses = hemisphere_views(target, bounding_radius(mesh), config.views, seed, &config.sampling)?;
    let source_from_normalized = norm.matrix().inverse();
    let kinect = KinectConfig::default();
    let mut base_scene: Option<Scene> = None;
    for (i, pose) in poses.iter().enumerate() {
        let s = view_scale(seed, i, config.scale_aug);
        let stretch = Mat4::from_scale(Vec3::new(1.0, 1.0, s));
        let scaled = mesh.transformed(&stretch);
        let world_from_source = resting_pose(&scaled, table_z)? * stretch;
        let own_scene;
        let scene = if s == 1.0 {
            if base_scene.is_none() {
                let mut sc = Scene::new().with_table(table_z);
                sc.add_mesh(mesh, &world_from_source)?;
                base_scene = Some(sc);
            }
            base_scene.as_ref().expect("just built")
        } else {
            let mut sc = Scene::new().with_table(table_z);
            sc.add_mesh(mesh, &world_from_source)?;
            own_scene = sc;
            &own_scene
        };
        clock.lap(&mut times.scene);
        let cam = config.camera.with_pose(*pose);
        let r = render(scene, &cam, &RenderOptions::default());
        clock.lap(&mut times.render);
        let noise_seed = rng::stream(seed ^ 0x4b1, i as u64).random::<u64>();
        let depth = simulate(SensorMode::Kinect, &r, scene, &cam, &kinect, noise_seed)?;
        clock.lap(&mut times.kinect);
        let vdir = dir.join("views").join(format!("{i:04}"));
        io(&vdir, std::fs::create_dir_all(&vdir))?;
        let info = ViewInfo {
            view: i,
            scale_z: s,
            world_from_normalized: rows(&(world_from_source * source_from_normalized)),
            table_z,
        };
        let mut json = cam.to_json();
        if let (Some(obj), serde_json::Value::Object(extra)) =
            (json.as_object_mut(), serde_json::to_value(&info).expect("plain data"))
        {
            obj.extend(extra);
        }
        write_json(&vdir.join("camera.json"), &json)?;
        clock.lap(&mut times.json);
        r.depth.save_png(&vdir.join("depth.png"), cam.depth_scale)?;
        save_normals_png(&vdir.join("normals.png"), cam.width, cam.height, &r.normals)?;
        depth.save_png(&vdir.join("kinect.png"), cam.depth_scale)?;
        clock.lap(&mut times.png);
        tracing::trace!(object = %job.id, view = i, "view written");
    }
    Ok(poses.len())
}

/// Reads a dataset's `split.json`.
pub fn read_split(root: &Path) -> Result<Split> {
    let path = root.join("split.json");
    let text = io(&path, std::fs::read_to_string(&path))?;
    serde_json::from_str(&text).map_err(|e| DatagenError::format(&path, format!("bad split.json: {e}")))
}

/// Reads an object's `meta.json`.
pub fn read_meta(object_dir: &Path) -> Result<Meta> {
    let path = object_dir.join("meta.json");
    let text = io(&path, std::fs::read_to_string(&path))?;
    serde_json::from_str(&text).map_err(|e| DatagenError::format(&path, format!("bad meta.json: {e}")))
}

/// Reads the [`ViewInfo`] part of a view's `camera.json`.
pub fn read_view_info(view_dir: &Path) -> Result<ViewInfo> {
    let path = view_dir.join("camera.json");
    let text = io(&path, std::fs::read_to_string(&path))?;
    serde_json::from_str(&text).map_err(|e| DatagenError::format(&path, format!("bad view record: {e}")))
}

/// The folder of view `view` of an object.
pub fn view_dir(object_dir: &Path, view: usize) -> PathBuf {
    object_dir.join("views").join(format!("{view:04}"))
}
