//! Adapters between datasets (made by `shapegrasp-datagen`) and the learned stages: the
//! completion trainer's example source, planner labels for every object (`data grasps`), and the
//! grasp network's training data (GDATA, `data grasp-train`).
//!
//! They live in the facade rather than in `datagen` because they need the planner, the
//! completion network and the grasp network, which sit further down the pipeline than dataset
//! generation: `datagen` depending on them would turn the crate graph's direction around.
//!
//! Jobs that cannot mix, as `data make`'s (the same code: `shapegrasp_datagen::Manifest` and
//! `ShardLock`): the output folder's `manifest.json` records the options that change an output
//! file, and a resume with other options is refused naming the first differing one; a lock file
//! per shard (`OUT/.partial/objects-<hash>.lock`) refuses a second concurrent writer of the same
//! items; a run first removes the temporary files (`.shapegrasp-tmp-<pid>-*`) that killed runs
//! left in its output folders, also when it has nothing left to write.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use shapegrasp_completion::{CompletionError, Example, ExampleSource};
use shapegrasp_datagen::read::{Dataset, InputDepth, Sample};
use shapegrasp_datagen::{MANIFEST_FILE, Manifest, ShardLock, fnv1a};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_grasp_net::data::EXAMPLES_DIR;
use shapegrasp_grasp_net::{GraspDataset, GraspExample, GraspKind, GraspMeta, OccupancyGrid, PoseSampler};
use shapegrasp_hand::Hand;
use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::plan::{PlanParams, Planner, plan_object};
use shapegrasp_planner::quality::QualityEvaluator;
use shapegrasp_sim::SimParams;

use crate::assets;
use crate::complete::{encode_cloud, occupancy_grid};
use crate::error::{Context, Result, bail};
use crate::eval::Progress;

/// A dataset split as examples for the completion trainer.
pub struct DatasetSource {
    ds: Dataset,
    pairs: Vec<(usize, usize)>,
    queries: usize,
    /// Objects found to have no usable view.
    unusable: std::sync::Mutex<std::collections::HashSet<usize>>,
}

impl DatasetSource {
    /// Opens `split` of `data`; `queries` query points per example.
    pub fn open(
        data: &Path,
        split: &str,
        input: InputDepth,
        max_views: Option<usize>,
        queries: usize,
    ) -> Result<Self> {
        Self::open_many(&[data.to_path_buf()], split, input, max_views, queries)
    }

    /// Opens `split` of several datasets as one ([`Dataset::open_many`]).
    pub fn open_many(
        roots: &[PathBuf],
        split: &str,
        input: InputDepth,
        max_views: Option<usize>,
        queries: usize,
    ) -> Result<Self> {
        let ds = Dataset::open_many(roots, split, input, max_views)?;
        if ds.objects.is_empty() {
            let names: Vec<String> = roots.iter().map(|r| r.display().to_string()).collect();
            bail!("{}: the {split} split has no objects", names.join(", "));
        }
        let pairs = ds.pairs();
        Ok(Self { ds, pairs, queries, unusable: Default::default() })
    }

    /// A sample of object `o` from view `v`, or from its next usable view: a view whose cloud is
    /// unusable (too few points after table removal, no query in its cube) is replaced by the
    /// object's next one, deterministically, so that one bad rendering does not stop a long run.
    fn object_sample(&self, o: usize, v: usize, seed: u64) -> shapegrasp_datagen::Result<Sample> {
        let n = self.ds.objects[o].views.len();
        let mut first_err = None;
        for k in 0..n {
            match self.ds.sample(o, (v + k) % n, self.queries, seed) {
                Ok(s) => return Ok(s),
                Err(e) => {
                    tracing::debug!("{e}; using another view of the object");
                    first_err.get_or_insert(e);
                }
            }
        }
        Err(first_err
            .unwrap_or_else(|| shapegrasp_datagen::DatagenError::object(&self.ds.objects[o].id, "no views")))
    }
}

/// How many examples after an unusable one [`DatasetSource`] tries in its place.
const MAX_REPLACEMENTS: usize = 64;

impl ExampleSource for DatasetSource {
    fn len(&self) -> usize {
        self.pairs.len()
    }
    fn example(&self, index: usize, seed: u64) -> shapegrasp_completion::Result<Example> {
        // An object none of whose views is usable (a blob of a few millimetres that leaves no
        // point above the table) is replaced by the examples after it, deterministically, and
        // remembered, so that one bad object neither stops a long run nor costs its RANSAC again.
        let len = self.pairs.len();
        let mut first_err = None;
        for j in 0..len.min(MAX_REPLACEMENTS) {
            let (o, v) = self.pairs[(index + j) % len];
            if self.unusable.lock().is_ok_and(|u| u.contains(&o)) {
                continue;
            }
            match self.object_sample(o, v, seed) {
                Ok(s) => {
                    return Ok(Example {
                        cloud: s.cloud,
                        queries: s.queries,
                        labels: s.occupancies.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect(),
                    });
                }
                Err(e) => {
                    let id = &self.ds.objects[o].id;
                    if self.unusable.lock().is_ok_and(|mut u| u.insert(o)) {
                        tracing::warn!("no usable view of {id} ({e}); other objects' views take its place");
                    }
                    first_err.get_or_insert_with(|| format!("no usable view of {id}: {e}"));
                }
            }
        }
        Err(CompletionError::Input(first_err.unwrap_or_else(|| "no usable example".into())))
    }
    fn object_of(&self, index: usize) -> usize {
        self.pairs[index].0
    }
    fn num_objects(&self) -> usize {
        self.ds.objects.len()
    }
    fn class_of(&self, object: usize) -> usize {
        self.ds.objects[object].class
    }
}

/// This process's share of a job: item `i` belongs to shard `i % count`.
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// This process's shard (0-based); object i belongs to shard i % num-shards.
    #[cfg_attr(feature = "clap", arg(long = "shard", default_value_t = 0))]
    pub index: usize,
    /// Number of shards.
    #[cfg_attr(feature = "clap", arg(long = "num-shards", default_value_t = 1, value_parser = crate::args::positive))]
    pub count: usize,
}

impl Default for Shard {
    fn default() -> Self {
        Self { index: 0, count: 1 }
    }
}

impl Shard {
    /// Checks `index < count`.
    pub fn validate(&self) -> Result<()> {
        if self.count == 0 || self.index >= self.count {
            bail!("shard {} of {}: need 0 <= shard < number of shards", self.index, self.count);
        }
        Ok(())
    }

    /// Whether item `i` is this shard's.
    pub fn owns(&self, i: usize) -> bool {
        i % self.count == self.index
    }
}

/// What a labelling job did.
#[derive(Clone, Debug, Default)]
pub struct JobSummary {
    /// Objects labelled now.
    pub done: usize,
    /// Objects found done and skipped (resumed).
    pub skipped: usize,
    /// Planner grasps written (or used) now.
    pub grasps: usize,
    /// Of those, grasps that passed the robustness check (`data grasps` only).
    pub robust: usize,
    /// With `data grasps --sim`: grasps that lifted the object in at least one of their seven
    /// simulated trials.
    pub sim_lifting: usize,
    /// With `data grasps --sim`: the sum over grasps of the share of their trials that lifted
    /// (divide by `grasps` for the mean).
    pub sim_share: f64,
    /// `(object id, reason)` of each failed object, in order.
    pub failures: Vec<(String, String)>,
    /// Temporary files of killed runs removed from the output folder.
    pub cleaned: usize,
    /// Wall time, s.
    pub seconds: f64,
}

/// [`Manifest::job`] of [`label_dataset`].
pub const LABELS_JOB: &str = "data grasps";
/// [`Manifest::job`] of [`make_gdata`].
pub const GDATA_JOB: &str = "data grasp-train";
/// Layout version of the output folders of [`label_dataset`] and [`make_gdata`] (their
/// manifests' `format_version`).
pub const JOB_FORMAT_VERSION: u32 = 1;

/// How a manifest records an input folder made by another job (a dataset, planner labels): the
/// digest of that folder's `manifest.json`, so that a remade input is noticed; a folder without
/// one (made before manifests) by its path.
fn input_record(dir: &Path) -> serde_json::Value {
    match std::fs::read(dir.join(MANIFEST_FILE)) {
        Ok(bytes) => format!("manifest fnv1a {:016x}", fnv1a(&bytes)).into(),
        Err(_) => {
            let path = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
            format!("{} (no manifest)", path.display()).into()
        }
    }
}

/// An `f32` option as the JSON number of its shortest decimal text (0.18, not
/// 0.18000000715255737).
fn number(x: f32) -> serde_json::Value {
    format!("{x}")
        .parse::<f64>()
        .ok()
        .and_then(serde_json::Number::from_f64)
        .map_or(serde_json::Value::Null, Into::into)
}

/// The options of the hand that change a planner label: its name and a digest of its
/// kinematics, fingers and postures (not of where it was loaded from).
fn hand_options(hand: &Hand, options: &mut BTreeMap<String, serde_json::Value>) {
    let kinematics = format!(
        "{:?}",
        (
            &hand.joints,
            &hand.dofs,
            &hand.fingers,
            &hand.postures,
            &hand.pregrasp,
            hand.palm_link,
            hand.palm_in_link,
            hand.approach,
            hand.grasp_center
        )
    );
    options.insert("hand".into(), hand.name.clone().into());
    options.insert("hand_fnv1a".into(), format!("{:016x}", fnv1a(kinematics.as_bytes())).into());
}

/// Claims the output folder `out` of a resumable job for this process's share `ids`: checks
/// `manifest` against the folder's (writing it into a new folder), takes the shard's lock
/// (held until the returned guard is dropped) and removes the temporary files of killed runs
/// from `out` and `temp_dirs`. Returns the lock and the number of files removed.
fn claim_output<'a>(
    out: &Path,
    manifest: &Manifest,
    ids: impl IntoIterator<Item = &'a str>,
    temp_dirs: &[PathBuf],
) -> Result<(ShardLock, usize)> {
    std::fs::create_dir_all(out)
        .map_err(|e| shapegrasp_geometry::GeometryError::io(out, e))
        .with_context(|| format!("creating {}", out.display()))?;
    manifest.check_or_write(out)?;
    let lock = ShardLock::acquire_ids(out, ids)?;
    let mut cleaned = 0;
    for dir in std::iter::once(out).chain(temp_dirs.iter().map(PathBuf::as_path)) {
        cleaned += shapegrasp_geometry::io::remove_stale_temp_files(dir)?;
    }
    Ok((lock, cleaned))
}

/// A planner label: palm pose (world), joint angles, robust quality.
pub type Label = (Pose, Vec<f32>, f32);

/// The grasps of a `data grasps` file as labels (joints in `hand`'s dof order).
pub fn read_labels(hand: &Hand, file: &Path) -> Result<Vec<Label>> {
    GraspFile::read(file)?
        .grasps
        .iter()
        .map(|r| {
            let q = hand.config_from_map(&r.joints)?;
            let rotation = Quat::from_array(r.orientation).normalize();
            Ok((Pose::from_parts(Vec3::from_array(r.position), rotation), q, r.quality as f32))
        })
        .collect::<Result<_>>()
        .with_context(|| format!("{}: bad grasp labels", file.display()))
}

/// Options of [`label_dataset`] (`data grasps`).
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Debug)]
pub struct LabelOptions {
    /// Dataset root (made by `data make`).
    #[cfg_attr(feature = "clap", arg(long, value_name = "DATA"))]
    pub data: PathBuf,
    /// Output folder: one `<id>.json` per object.
    #[cfg_attr(feature = "clap", arg(long, value_name = "GRASPS"))]
    pub out: PathBuf,
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json, a .urdf, or a name
    /// looked for in $SHAPEGRASP_HOME/hands and the built-in hands (default: dlr_hand2).
    #[cfg_attr(feature = "clap", arg(long, value_name = "HAND"))]
    pub hand: Option<PathBuf>,
    /// Grasps per object.
    #[cfg_attr(feature = "clap", arg(long, alias = "per-object", default_value_t = 10, value_parser = crate::args::positive))]
    pub grasps: usize,
    /// Annealing chains per object (default: 2.4 per requested grasp, at least 8).
    #[cfg_attr(feature = "clap", arg(long, value_parser = crate::args::positive))]
    pub chains: Option<usize>,
    /// Run seed.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub seed: u64,
    /// Physics-checked labels: execute every planner grasp in the simulator (docs/SIM.md,
    /// default settings) unshifted and under the six +-2 cm object shifts; `sim_success` = the
    /// share of the seven trials that lift, `quality` = the planner's quality x that share, grasps
    /// re-sorted.
    /// Grasps that never lift stay in the file with quality 0 (negatives for the quality head).
    /// About 2 s per grasp on 2 cores.
    #[cfg_attr(feature = "clap", arg(long))]
    pub sim: bool,
    /// This process's share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub shard: Shard,
}

/// The object shift of the physics-checked labels (m): the paper's +-2 cm.
pub const LABEL_SIM_SHIFT: f32 = 0.02;

/// The complete objects of a dataset (folders with a `meta.json`), sorted by id.
fn dataset_objects(data: &Path) -> Result<Vec<String>> {
    let mut ids = Vec::new();
    let read = std::fs::read_dir(data).map_err(|e| shapegrasp_geometry::GeometryError::io(data, e));
    for e in read.with_context(|| format!("reading dataset {}", data.display()))? {
        let e = e.map_err(|e| shapegrasp_geometry::GeometryError::io(data, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') && e.path().join("meta.json").is_file() {
            ids.push(name);
        }
    }
    ids.sort();
    Ok(ids)
}

/// The object's seed: the run seed mixed with a hash of its id (FNV-1a), independent of the
/// object's position in the dataset.
fn object_seed(seed: u64, id: &str) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    for b in id.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The object's mesh in the dataset's world frame (metres, standing on `z = 0`).
fn world_mesh(object_dir: &Path) -> Result<Mesh> {
    let meta = shapegrasp_datagen::read_meta(object_dir)?;
    let mut mesh = load_mesh(&object_dir.join("mesh.ply"))?;
    let source_from_normalized = meta.normalization.matrix().inverse();
    mesh.transform(&source_from_normalized);
    let rest = shapegrasp_sensor::views::resting_pose(&mesh, 0.0)?;
    mesh.transform(&rest);
    Ok(mesh)
}

/// Grasp labels for every object of a dataset made by `data make`.
///
/// Each object's `mesh.ply` (normalised frame) is brought to its real size and placed on the
/// table as the dataset's views place it without `--scale-aug` stretch (bounding box centred on
/// the z axis, base on `z = 0`, the table plane): `world_from_normalized = resting_pose *
/// source_from_normalized`. One grasp JSON per object, `out/<id>.json` (docs/GRASPS.md), in that
/// world frame, written atomically; objects with a file are skipped (resumable); each object's
/// seed is derived from the run seed and its id, so results do not depend on sharding or
/// thread count. A failed object is logged and listed in the summary; the others go on.
/// `out/manifest.json` records the options (hand, grasps, chains, seed, planner, the dataset's
/// manifest): a resume with others is refused, as is a second concurrent run on the same shard.
pub fn label_dataset(o: &LabelOptions, progress: Progress) -> Result<JobSummary> {
    o.shard.validate()?;
    if o.grasps == 0 {
        bail!("grasps = 0: at least one grasp per object");
    }
    let hand = assets::load_hand(o.hand.as_deref())?;
    let params = PlanParams {
        num_grasps: o.grasps,
        chains: o.chains.unwrap_or((o.grasps * 12).div_ceil(5).max(8)),
        ..PlanParams::default()
    };
    let all = dataset_objects(&o.data)?;
    let mine: Vec<&String> =
        all.iter().enumerate().filter(|(i, _)| o.shard.owns(*i)).map(|(_, id)| id).collect();
    let mut options = BTreeMap::from([
        ("dataset".to_string(), input_record(&o.data)),
        ("grasps".to_string(), o.grasps.into()),
        ("chains".to_string(), params.chains.into()),
        ("seed".to_string(), o.seed.into()),
        ("planner".to_string(), format!("{params:?}").into()),
    ]);
    hand_options(&hand, &mut options);
    let sim = SimParams::default();
    if o.sim {
        // Recorded only when on, so that label folders made before the option resume.
        options.insert(
            "sim".to_string(),
            serde_json::json!({"shift": LABEL_SIM_SHIFT, "params": format!("{sim:?}")}),
        );
    }
    let manifest = Manifest::for_job(LABELS_JOB, JOB_FORMAT_VERSION, options);
    let (_lock, cleaned) = claim_output(&o.out, &manifest, mine.iter().map(|id| id.as_str()), &[])?;
    let start = std::time::Instant::now();
    let mut s = JobSummary { cleaned, ..JobSummary::default() };
    for (k, id) in mine.iter().copied().enumerate() {
        let out = o.out.join(format!("{id}.json"));
        if out.is_file() {
            s.skipped += 1;
        } else {
            let dir = o.data.join(id);
            let labelled = world_mesh(&dir).with_context(|| format!("object {id}")).and_then(|mesh| {
                let mut plan = plan_object(&mesh, Some(0.0), &hand, &params, object_seed(o.seed, id))
                    .with_context(|| format!("object {id}: {}", dir.join("mesh.ply").display()))?;
                if o.sim && !plan.file.grasps.is_empty() {
                    crate::eval::sim::rank_by_simulation(
                        &hand,
                        &mesh,
                        id,
                        Some(0.0),
                        &mut plan.file,
                        &sim,
                        LABEL_SIM_SHIFT,
                    )
                    .with_context(|| format!("object {id}: simulating its grasps"))?;
                }
                plan.file.write(&out)?;
                Ok(plan)
            });
            match labelled {
                Ok(plan) => {
                    s.done += 1;
                    s.grasps += plan.grasps.len();
                    s.robust += plan.grasps.iter().filter(|g| g.robust == Some(true)).count();
                    for g in &plan.file.grasps {
                        if let Some(share) = g.sim_success {
                            s.sim_lifting += usize::from(share > 0.0);
                            s.sim_share += share;
                        }
                    }
                }
                Err(e) => {
                    tracing::warn!("failed: {id}: {e}");
                    s.failures.push((id.clone(), e.to_string()));
                }
            }
        }
        progress(k + 1, mine.len());
    }
    s.seconds = start.elapsed().as_secs_f64();
    Ok(s)
}

/// Options of [`make_gdata`] (`data grasp-train`).
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Debug)]
pub struct GdataOptions {
    /// Dataset made by `data make` (its train split is used).
    #[cfg_attr(feature = "clap", arg(long, value_name = "DATA"))]
    pub data: PathBuf,
    /// Completion model whose predictions on each view's Kinect cloud form the network inputs
    /// (default: the shipped completion-cpu).
    #[cfg_attr(feature = "clap", arg(long, value_name = "MODEL"))]
    pub completion: Option<PathBuf>,
    /// Output GDATA folder (meta.json, examples/*.npz).
    #[cfg_attr(feature = "clap", arg(long, value_name = "GDATA"))]
    pub out: PathBuf,
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json, a .urdf, or a name
    /// looked for in $SHAPEGRASP_HOME/hands and the built-in hands (default: dlr_hand2).
    #[cfg_attr(feature = "clap", arg(long, value_name = "HAND"))]
    pub hand: Option<PathBuf>,
    /// Views per object (the first V of the dataset's views).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 2, value_parser = crate::args::positive))]
    pub views: usize,
    /// Planner labels made by `data grasps` (one `<id>.json` per object, in the dataset's world
    /// frame): used instead of planning again, so that inputs from a new completion model are
    /// cheap to remake. Objects without a file are planned (unless --labelled-only).
    #[cfg_attr(feature = "clap", arg(long, value_name = "GRASPS"))]
    pub labels: Option<PathBuf>,
    /// With --labels: use only the objects that have a label file there (e.g. while a `data
    /// grasps --sim` run is still labelling the dataset), so that physics-checked labels are not
    /// mixed with fresh analytic ones. A resume may then take the objects labelled since.
    #[cfg_attr(feature = "clap", arg(long, requires = "labels"))]
    pub labelled_only: bool,
    /// Grasps the planner keeps per object.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 10, value_parser = crate::args::positive))]
    pub grasps: usize,
    /// Annealing chains of the planner.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 24, value_parser = crate::args::positive))]
    pub chains: usize,
    /// Use at most this many objects.
    #[cfg_attr(feature = "clap", arg(long))]
    pub limit: Option<usize>,
    /// Stage-2 extra data: a trained grasp model (or stage-1 run) whose pose samples on each view
    /// are labelled by the planner at that pose (kind 1 grasps).
    #[cfg_attr(feature = "clap", arg(long, value_name = "MODEL"))]
    pub sampler: Option<PathBuf>,
    /// Stage-2 extra poses per view (with --sampler).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 32))]
    pub extra: usize,
    /// Grid resolution of the network input.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 32, value_parser = crate::args::positive))]
    pub resolution: usize,
    /// Half edge of the input cube (m).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.18, value_parser = crate::args::positive_f32))]
    pub half_extent: f32,
    /// Run seed.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub seed: u64,
    /// This process's share.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub shard: Shard,
}

fn example_path(out: &Path, id: &str, view: usize, extra: bool) -> PathBuf {
    let suffix = if extra { "_s2" } else { "" };
    out.join(EXAMPLES_DIR).join(format!("{id}_v{view:04}{suffix}.npz"))
}

/// The grasp network's training data: planner labels on each training object's true mesh with
/// the completion network's occupancy grid of its Kinect views as input; with a sampler, stage-2
/// extra poses. Resumable (objects with all their examples are skipped) and shardable; a failed
/// object is logged and listed in the summary. `out/manifest.json` records the options
/// (completion weights, hand, views, labels, sampler, grid, seed, planner, the dataset's
/// manifest): a resume with others is refused, as is a second concurrent run on the same shard.
pub fn make_gdata(o: &GdataOptions, progress: Progress) -> Result<JobSummary> {
    o.shard.validate()?;
    if o.views == 0 || o.grasps == 0 || o.resolution < 2 {
        bail!(
            "views {}, grasps {}, resolution {}: need at least 1, 1 and 2",
            o.views,
            o.grasps,
            o.resolution
        );
    }
    let hand = assets::load_hand(o.hand.as_deref())?;
    let model = assets::load_completion(o.completion.as_deref())?;
    let completion_sha256 = assets::completion_weights_sha256(o.completion.as_deref())?;
    let sampler = match &o.sampler {
        Some(p) => {
            Some(PoseSampler::load(p).with_context(|| format!("loading pose sampler {}", p.display()))?)
        }
        None => None,
    };
    let ds = Dataset::open(&o.data, "train", InputDepth::Kinect, Some(o.views))?;
    let meta = GraspMeta {
        hand: hand.name.clone(),
        dof: hand.dof(),
        joint_names: hand.dofs.iter().map(|d| d.name.clone()).collect(),
        resolution: o.resolution,
        half_extent: o.half_extent,
        // The labels are closed from the hand's postures as loaded now (`data grasps` with the
        // same hand).
        postures: Some(hand.postures.iter().map(|p| p.name.clone()).collect()),
    };
    let n = o.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
    let params = PlanParams { num_grasps: o.grasps, chains: o.chains, ..PlanParams::default() };
    let labelled = |i: usize| match (&o.labels, o.labelled_only) {
        (Some(dir), true) => dir.join(format!("{}.json", ds.objects[i].id)).is_file(),
        _ => true,
    };
    if o.labelled_only && o.labels.is_none() {
        bail!("labelled_only needs labels: the folder of `data grasps` files to choose objects by");
    }
    let mine: Vec<usize> = (0..n).filter(|&i| o.shard.owns(i) && labelled(i)).collect();
    // `limit`, `labelled_only` and the shard choose objects, they do not change an object's
    // examples (its seed is its index in the dataset): not recorded, so that a resume may take
    // more objects.
    let sampler_sha256 = match &o.sampler {
        Some(p) => {
            shapegrasp_completion::store::file_sha256(&p.join(shapegrasp_grasp_net::predict::STAGE1_FILE))?
                .into()
        }
        None => serde_json::Value::Null,
    };
    let mut options = BTreeMap::from([
        ("dataset".to_string(), input_record(&o.data)),
        ("completion_sha256".to_string(), completion_sha256.into()),
        ("views".to_string(), o.views.into()),
        ("labels".to_string(), o.labels.as_deref().map_or(serde_json::Value::Null, input_record)),
        ("grasps".to_string(), o.grasps.into()),
        ("chains".to_string(), o.chains.into()),
        ("sampler_sha256".to_string(), sampler_sha256),
        ("extra".to_string(), if o.sampler.is_some() { o.extra.into() } else { serde_json::Value::Null }),
        ("resolution".to_string(), o.resolution.into()),
        ("half_extent".to_string(), number(o.half_extent)),
        ("seed".to_string(), o.seed.into()),
        ("planner".to_string(), format!("{params:?}").into()),
    ]);
    hand_options(&hand, &mut options);
    let manifest = Manifest::for_job(GDATA_JOB, JOB_FORMAT_VERSION, options);
    let ids = mine.iter().map(|&i| ds.objects[i].id.as_str());
    let (_lock, cleaned) = claim_output(&o.out, &manifest, ids, &[o.out.join(EXAMPLES_DIR)])?;
    GraspDataset::create(&o.out, &meta)?;
    let ctx = Labelling { ds: &ds, hand: &hand, model: &model, sampler: sampler.as_ref(), params, meta, o };
    let start = std::time::Instant::now();
    let mut s = JobSummary { cleaned, ..JobSummary::default() };
    for (k, &obj) in mine.iter().enumerate() {
        let id = &ds.objects[obj].id;
        let done = (0..ds.objects[obj].views.len()).all(|v| {
            example_path(&o.out, id, v, false).exists()
                && (sampler.is_none() || example_path(&o.out, id, v, true).exists())
        });
        if done {
            s.skipped += 1;
        } else {
            let oseed = rand::Rng::next_u64(&mut rng::stream(o.seed, obj as u64));
            match ctx.label_object(obj, oseed) {
                Ok(k) => {
                    s.done += 1;
                    s.grasps += k;
                }
                Err(e) => {
                    tracing::warn!(object = %id, "skipped: {e}");
                    s.failures.push((id.clone(), e.to_string()));
                }
            }
        }
        progress(k + 1, mine.len());
    }
    s.seconds = start.elapsed().as_secs_f64();
    Ok(s)
}

/// What labelling one object needs.
struct Labelling<'a> {
    ds: &'a Dataset,
    hand: &'a Hand,
    model: &'a shapegrasp_completion::CompletionModel,
    sampler: Option<&'a PoseSampler>,
    params: PlanParams,
    meta: GraspMeta,
    o: &'a GdataOptions,
}

impl Labelling<'_> {
    /// Labels the views of object `o`; returns the number of planner grasps.
    fn label_object(&self, o: usize, seed: u64) -> Result<usize> {
        let (ds, hand, meta) = (self.ds, self.hand, &self.meta);
        let obj = &ds.objects[o];
        // Views of one object share its pose unless the dataset is scale-augmented: one world mesh,
        // one planner and one set of labels per distinct scale.
        let mut scales: Vec<f32> = obj.views.iter().map(|v| v.scale_z).collect();
        scales.sort_by(f32::total_cmp);
        scales.dedup();
        let mut planner_grasps = 0;
        for scale in scales {
            let views: Vec<usize> = (0..obj.views.len()).filter(|&v| obj.views[v].scale_z == scale).collect();
            let mesh = ds.world_mesh(o, views[0])?;
            let planner = Planner::new(hand, &mesh, Some(obj.views[views[0]].table_z), self.params.clone())?;
            let file =
                self.o.labels.as_ref().map(|d| d.join(format!("{}.json", obj.id))).filter(|f| f.is_file());
            let labels: Vec<Label> = match file {
                // `data grasps` labels the unaugmented pose only.
                Some(f) if scale == 1.0 => read_labels(hand, &f)?,
                _ => planner
                    .plan(seed)?
                    .0
                    .iter()
                    .map(|g| (g.closed.palm_pose, g.closed.q.clone(), g.quality as f32))
                    .collect(),
            };
            tracing::debug!(object = %obj.id, grasps = labels.len(), "planned");
            if labels.is_empty() {
                bail!("the planner found no force-closure grasp");
            }
            planner_grasps += labels.len();
            for v in views {
                let enc = encode_cloud(self.model, ds.cloud(o, v)?.as_ref().clone())?;
                let grid = occupancy_grid(self.model, &enc, meta.resolution, meta.half_extent)?;
                let ex = example_of(
                    grid.clone(),
                    labels.iter().map(|(p, q, s)| (*p, q.clone(), *s, GraspKind::Planner)),
                );
                ex.write(&example_path(&self.o.out, &obj.id, v, false), meta.dof)?;
                if let Some(sampler) = self.sampler {
                    let poses = sampler.sample(&grid, self.o.extra, seed ^ (v as u64) << 32)?;
                    let mut eval = QualityEvaluator::new(self.params.friction);
                    let mut extra = Vec::new();
                    for pose in poses {
                        if let Some(closed) = planner.close_at(&pose)? {
                            let g = planner.score(closed, &mut eval)?;
                            extra.push((
                                g.closed.palm_pose,
                                g.closed.q.clone(),
                                g.quality as f32,
                                GraspKind::Sampled,
                            ));
                        }
                    }
                    example_of(grid, extra.into_iter())
                        .write(&example_path(&self.o.out, &obj.id, v, true), meta.dof)?;
                }
            }
        }
        Ok(planner_grasps)
    }
}

/// A GDATA example: the grid and its labelled grasps (quality clamped at 0).
fn example_of(
    grid: OccupancyGrid,
    grasps: impl Iterator<Item = (Pose, Vec<f32>, f32, GraspKind)>,
) -> GraspExample {
    let mut ex = GraspExample {
        grid,
        positions: Vec::new(),
        orientations: Vec::new(),
        joints: Vec::new(),
        quality: Vec::new(),
        kind: Vec::new(),
    };
    for (p, q, s, k) in grasps {
        ex.positions.push(p.translation);
        ex.orientations.push(p.rotation.normalize());
        ex.joints.extend(q);
        ex.quality.push(s.max(0.0));
        ex.kind.push(k);
    }
    ex
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_object_without_a_usable_view_is_replaced_by_the_next_examples() {
        use shapegrasp_completion::ExampleSource;
        let tmp = tempfile::tempdir().unwrap();
        let mut cfg = shapegrasp_datagen::Config::small(3);
        cfg.views = 2;
        let jobs = shapegrasp_datagen::procedural_jobs(3, 3, &[]);
        shapegrasp_datagen::run(&jobs, &jobs, tmp.path(), &cfg, &|_, _| {}).unwrap();
        let open = || DatasetSource::open(tmp.path(), "train", InputDepth::Kinect, None, 64).unwrap();
        let good = open();
        assert_eq!((good.len(), good.ds.objects.len()), (6, 3));
        // The first object of the split is seen by nothing: both its Kinect images read no depth.
        let bad = &good.ds.objects[0];
        assert_eq!((good.pairs[0], good.pairs[1], good.pairs[2]), ((0, 0), (0, 1), (1, 0)));
        let want = good.example(2, 7).unwrap();
        for v in 0..2 {
            let png = shapegrasp_datagen::view_dir(&bad.dir, v).join("kinect.png");
            let camera = shapegrasp_sensor::Camera::load(&png.with_file_name("camera.json")).unwrap();
            let d = shapegrasp_sensor::DepthImage::load_png(&png, camera.depth_scale).unwrap();
            shapegrasp_sensor::DepthImage::empty(d.width, d.height)
                .save_png(&png, camera.depth_scale)
                .unwrap();
        }
        let src = open();
        // Its examples (0 and 1) become the next usable one's (example 2: the next object's first
        // view), and the object is remembered as unusable; the others are unchanged.
        for i in [0, 1] {
            let got = src.example(i, 7).unwrap();
            assert_eq!((got.cloud.len(), &got.queries), (want.cloud.len(), &want.queries), "example {i}");
        }
        assert!(src.unusable.lock().unwrap().contains(&0));
        assert_eq!(src.example(2, 7).unwrap().queries, want.queries);
        // A source of nothing but unusable objects fails with the object named.
        let only = DatasetSource { pairs: vec![(0, 0), (0, 1)], ..open() };
        let e = only.example(0, 7).unwrap_err().to_string();
        assert!(e.contains(&good.ds.objects[0].id), "{e}");
    }

    #[test]
    fn object_seeds_differ_by_id_and_run_seed() {
        assert_eq!(object_seed(3, "box_0001"), object_seed(3, "box_0001"));
        assert_ne!(object_seed(3, "box_0001"), object_seed(3, "box_0002"));
        assert_ne!(object_seed(3, "box_0001"), object_seed(4, "box_0001"));
    }

    #[test]
    fn shards_split_the_items() {
        assert!(Shard { index: 2, count: 2 }.validate().is_err());
        assert!(Shard { index: 0, count: 0 }.validate().is_err());
        let s = Shard { index: 1, count: 3 };
        assert_eq!((0..7).filter(|&i| s.owns(i)).collect::<Vec<_>>(), vec![1, 4]);
    }
}
