//! The reading API for training: one (object, view) -> partial cloud + labelled queries.
//!
//! The partial cloud comes from the view's Kinect depth (`kinect.png`) through the sensor crate's
//! cloud path (back-projection, world frame, table removed by RANSAC). It is then normalised as
//! in the paper: its bounding box centred at the origin and its longest side scaled to 1. The
//! query points of `queries.npz` (normalised object frame) are mapped to the world with the
//! view's `world_from_normalized` (which includes its scale augmentation) and then into the
//! cloud's normalised frame; those inside the unit cube `[-0.5, 0.5]^3` are kept and `n` of
//! them drawn.

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use rand::RngExt;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::{NpyData, read_npz_array};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Aabb, Mesh, Normalization, rng};
use shapegrasp_sensor::cloud::{SegmentConfig, backproject, segment_object};
use shapegrasp_sensor::kinect::{KinectConfig, basic};
use shapegrasp_sensor::{Camera, DepthImage};

use crate::error::{DatagenError, Result};
use crate::{ViewInfo, from_rows, read_meta, read_split, read_view_info, view_dir};

/// One training sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// The partial cloud, in the sample frame (cloud normalised: centred, longest side 1).
    pub cloud: Vec<Vec3>,
    /// Query points, sample frame, all inside `[-0.5, 0.5]^3`.
    pub queries: Vec<Vec3>,
    /// Occupancy of each query (`true` = inside the object).
    pub occupancies: Vec<bool>,
    /// World (metres) -> sample frame.
    pub world_to_sample: Normalization,
}

fn labelled(path: &Path, points: &str, occ: &str) -> Result<(Vec<Vec3>, Vec<bool>)> {
    let ctx = |n: &str| format!("{}:{n}", path.display());
    let p = read_npz_array(path, points)?.to_points(&ctx(points))?;
    let o = match read_npz_array(path, occ)?.data {
        NpyData::U8(v) => v.into_iter().map(|b| b != 0).collect::<Vec<bool>>(),
        _ => return Err(DatagenError::format(path, format!("{occ} must be uint8"))),
    };
    if o.len() != p.len() {
        return Err(DatagenError::format(path, format!("{points} and {occ} differ in length")));
    }
    Ok((p, o))
}

/// Which depth image of a view the input cloud comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum InputDepth {
    /// The Kinect-simulated depth (`kinect.png`): the paper's `kinect` variants.
    #[default]
    Kinect,
    /// The clean depth (`depth.png`) with the sensor crate's `basic` noise (Gaussian + edge
    /// noise), fixed per view: the paper's `basic` variant.
    Basic,
}

impl std::str::FromStr for InputDepth {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "kinect" => Ok(Self::Kinect),
            "basic" => Ok(Self::Basic),
            _ => Err(format!("unknown input depth `{s}` (kinect, basic)")),
        }
    }
}

/// The segmented object cloud of one view, in the world frame (metres).
pub fn view_cloud(object_dir: &Path, view: usize, input: InputDepth) -> Result<Vec<Vec3>> {
    let vdir = view_dir(object_dir, view);
    let camera = Camera::load(&vdir.join("camera.json"))?;
    let (path, depth) = match input {
        InputDepth::Kinect => {
            let p = vdir.join("kinect.png");
            let d = DepthImage::load_png(&p, camera.depth_scale)?;
            (p, d)
        }
        InputDepth::Basic => {
            let p = vdir.join("depth.png");
            let clean = DepthImage::load_png(&p, camera.depth_scale)?;
            let seed = rng::stream(0xba51c, view as u64).random::<u64>();
            (p, basic(&clean, &KinectConfig::default(), seed))
        }
    };
    let mut cloud = backproject(&depth, &camera, &path.display().to_string())?;
    cloud.transform(&camera.world_from_camera);
    // RANSAC seed fixed per view: the same view always gives the same cloud.
    let seg = segment_object(&cloud, &camera, camera.position(), &SegmentConfig::default(), view as u64)?;
    if seg.object.points.is_empty() {
        return Err(DatagenError::format(&path, "no object points after table removal"));
    }
    Ok(seg.object.points)
}

/// Labelled query candidates of an object (`queries.npz`: uniform and noisy sets), normalised
/// object frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QueryCandidates {
    /// Points (normalised object frame).
    pub points: Vec<Vec3>,
    /// Occupancy of each point.
    pub occupancies: Vec<bool>,
}

/// Reads the uniform and noisy query sets of an object.
pub fn query_candidates(object_dir: &Path) -> Result<QueryCandidates> {
    let qpath = object_dir.join("queries.npz");
    let mut c = QueryCandidates::default();
    for (p, o) in [("uniform_points", "uniform_occupancies"), ("noisy_points", "noisy_occupancies")] {
        let (pts, occ) = labelled(&qpath, p, o)?;
        c.points.extend(pts);
        c.occupancies.extend(occ);
    }
    Ok(c)
}

/// Builds a sample from a world-frame cloud and the object's query candidates: normalises the
/// cloud, maps the candidates through the view's `world_from_normalized` into the sample frame,
/// keeps those in the unit cube and draws `n` of them from `seed`.
pub fn assemble(
    world_cloud: &[Vec3],
    candidates: &QueryCandidates,
    world_from_normalized: &[[f32; 4]; 4],
    n: usize,
    seed: u64,
    context: &Path,
) -> Result<Sample> {
    let bbox = Aabb::from_points(world_cloud)
        .ok_or_else(|| DatagenError::format(context, "no object points after table removal"))?;
    let norm = Normalization::from_aabb(&bbox)?;
    let cloud: Vec<Vec3> = world_cloud.iter().map(|&p| norm.apply(p)).collect();
    let to_sample = norm.matrix() * from_rows(world_from_normalized);
    let mut cand = Vec::new();
    let mut cand_occ = Vec::new();
    for (&q, &l) in candidates.points.iter().zip(&candidates.occupancies) {
        let s = to_sample.transform_point3(q);
        if s.abs().max_element() <= 0.5 {
            cand.push(s);
            cand_occ.push(l);
        }
    }
    if cand.is_empty() {
        return Err(DatagenError::format(context, "no query point falls in the sample's unit cube"));
    }
    let mut r = rng::seeded(seed);
    let idx: Vec<usize> = if cand.len() >= n {
        rand::seq::index::sample(&mut r, cand.len(), n).into_vec()
    } else {
        (0..n).map(|_| r.random_range(0..cand.len())).collect()
    };
    Ok(Sample {
        cloud,
        queries: idx.iter().map(|&i| cand[i]).collect(),
        occupancies: idx.iter().map(|&i| cand_occ[i]).collect(),
        world_to_sample: norm,
    })
}

/// Reads sample (`object_dir`, `view`) from the Kinect depth with `n` queries drawn (with
/// replacement only if fewer are in the cube) from `seed`. Training uses [`Dataset`], which
/// caches clouds and query sets.
pub fn sample(object_dir: &Path, view: usize, n: usize, seed: u64) -> Result<Sample> {
    let info = read_view_info(&view_dir(object_dir, view))?;
    let cloud = view_cloud(object_dir, view, InputDepth::Kinect)?;
    let cand = query_candidates(object_dir)?;
    let seed = rng::stream(seed, view as u64).random::<u64>();
    assemble(&cloud, &cand, &info.world_from_normalized, n, seed, &object_dir.join("queries.npz"))
}

/// One object of a [`Dataset`].
#[derive(Debug)]
pub struct DatasetObject {
    /// Object id (folder name).
    pub id: String,
    /// Object folder.
    pub dir: PathBuf,
    /// Category name.
    pub category: String,
    /// Category index (into [`Dataset::categories`]).
    pub class: usize,
    /// Per-view records.
    pub views: Vec<ViewInfo>,
    queries: OnceLock<Arc<QueryCandidates>>,
    clouds: Vec<OnceLock<Arc<Vec<Vec3>>>>,
}

/// One split of a dataset made by `data make`, read lazily and cached in memory: each view's
/// segmented cloud is computed once, each object's query sets read once (about 2.6 MB per
/// object at the default counts), so that training epochs do not repeat the RANSAC and the
/// npz decoding.
#[derive(Debug)]
pub struct Dataset {
    /// Dataset root.
    pub root: PathBuf,
    /// The objects of the split, in `split.json` order.
    pub objects: Vec<DatasetObject>,
    /// Category names (sorted); [`DatasetObject::class`] indexes them.
    pub categories: Vec<String>,
    /// Which depth image the clouds come from.
    pub input: InputDepth,
}

impl Dataset {
    /// Opens split `split` (`train` or `val`) of the dataset at `root`, reading every object's
    /// `meta.json` and view records. `max_views` limits the views used per object.
    pub fn open(root: &Path, split: &str, input: InputDepth, max_views: Option<usize>) -> Result<Self> {
        let sp = read_split(root)?;
        let ids = match split {
            "train" => sp.train,
            "val" => sp.val,
            _ => {
                return Err(DatagenError::format(
                    root.join("split.json"),
                    format!("unknown split `{split}` (train, val)"),
                ));
            }
        };
        // Objects of the split that are not generated yet (a dataset still being made, or a
        // shard that has not run) are skipped with a warning, so training can start early.
        let total = ids.len();
        let ids: Vec<String> = ids.into_iter().filter(|id| crate::is_complete(root, id)).collect();
        if ids.len() < total {
            tracing::warn!(
                root = %root.display(),
                split,
                missing = total - ids.len(),
                total,
                "objects of the split are not generated; using the others"
            );
        }
        let mut objects = Vec::with_capacity(ids.len());
        for id in ids {
            let dir = root.join(&id);
            let meta = read_meta(&dir)?;
            let n = max_views.map_or(meta.views, |m| m.min(meta.views));
            let views = (0..n).map(|v| read_view_info(&view_dir(&dir, v))).collect::<Result<Vec<_>>>()?;
            objects.push(DatasetObject {
                id,
                dir,
                category: meta.category,
                class: 0,
                clouds: (0..views.len()).map(|_| OnceLock::new()).collect(),
                views,
                queries: OnceLock::new(),
            });
        }
        let mut categories: Vec<String> = objects.iter().map(|o| o.category.clone()).collect();
        categories.sort();
        categories.dedup();
        for o in &mut objects {
            o.class = categories.binary_search(&o.category).unwrap_or(0);
        }
        Ok(Self { root: root.to_path_buf(), objects, categories, input })
    }

    /// Total number of (object, view) pairs.
    pub fn num_views(&self) -> usize {
        self.objects.iter().map(|o| o.views.len()).sum()
    }

    /// All (object, view) pairs, objects in order.
    pub fn pairs(&self) -> Vec<(usize, usize)> {
        let mut v = Vec::with_capacity(self.num_views());
        for (i, o) in self.objects.iter().enumerate() {
            v.extend((0..o.views.len()).map(|k| (i, k)));
        }
        v
    }

    /// The cached world-frame cloud of a view.
    pub fn cloud(&self, object: usize, view: usize) -> Result<Arc<Vec<Vec3>>> {
        let o = &self.objects[object];
        let slot = &o.clouds[view];
        if let Some(c) = slot.get() {
            return Ok(c.clone());
        }
        let c = Arc::new(view_cloud(&o.dir, view, self.input)?);
        Ok(slot.get_or_init(|| c).clone())
    }

    /// The cached query candidates of an object.
    pub fn candidates(&self, object: usize) -> Result<Arc<QueryCandidates>> {
        let o = &self.objects[object];
        if let Some(c) = o.queries.get() {
            return Ok(c.clone());
        }
        let c = Arc::new(query_candidates(&o.dir)?);
        Ok(o.queries.get_or_init(|| c).clone())
    }

    /// A training sample of (object, view) with `n` queries drawn from `seed`.
    pub fn sample(&self, object: usize, view: usize, n: usize, seed: u64) -> Result<Sample> {
        let cloud = self.cloud(object, view)?;
        let cand = self.candidates(object)?;
        let o = &self.objects[object];
        assemble(&cloud, &cand, &o.views[view].world_from_normalized, n, seed, &o.dir.join("queries.npz"))
    }

    /// The ground-truth mesh of (object, view) in the world frame (metres, on the table, with the
    /// view's scale augmentation).
    pub fn world_mesh(&self, object: usize, view: usize) -> Result<Mesh> {
        let o = &self.objects[object];
        let mut mesh = load_mesh(&o.dir.join("mesh.ply"))?;
        mesh.transform(&from_rows(&o.views[view].world_from_normalized));
        Ok(mesh)
    }
}
