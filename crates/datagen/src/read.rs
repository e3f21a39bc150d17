//! The reading API for training: one (object, view) -> partial cloud + labelled queries.
//!
//! The partial cloud comes from the view's Kinect depth (`kinect.png`) through the sensor crate's
//! cloud path (back-projection, world frame, table removed by RANSAC). It is then normalised as
//! in the paper: its bounding box centred at the origin and its longest side scaled to 1. The
//! query points of `queries.npz` (normalised object frame) are mapped to the world with the
//! view's `world_from_normalized` (which includes its scale augmentation) and then into the
//! cloud's normalised frame; those inside the unit cube `[-0.5, 0.5]^3` are kept and `n` of
//! them drawn, from the uniform, noisy and ball sets in fixed shares ([`DEFAULT_QUERY_MIX`]).

use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use rand::RngExt;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::io::npy::{NpyData, read_npz_array};
use shapegrasp_geometry::math::{Mat4, Vec3};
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

/// The depth image of one view as the network sees it (`input`), its camera and the image's file.
pub fn view_depth(
    object_dir: &Path,
    view: usize,
    input: InputDepth,
) -> Result<(DepthImage, Camera, PathBuf)> {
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
    Ok((depth, camera, path))
}

/// The segmented object cloud of one view, in the world frame (metres).
pub fn view_cloud(object_dir: &Path, view: usize, input: InputDepth) -> Result<Vec<Vec3>> {
    let (depth, camera, path) = view_depth(object_dir, view, input)?;
    let mut cloud = backproject(&depth, &camera, &path.display().to_string())?;
    cloud.transform(&camera.world_from_camera);
    // RANSAC seed fixed per view: the same view always gives the same cloud.
    let seg = segment_object(&cloud, &camera, camera.position(), &SegmentConfig::default(), view as u64)?;
    if seg.object.points.is_empty() {
        return Err(DatagenError::format(&path, "no object points after table removal"));
    }
    Ok(seg.object.points)
}

/// The labelled query sets of `queries.npz` the reader draws from, in this order.
pub const QUERY_SETS: [&str; 3] = ["uniform", "noisy", "ball"];

/// Shares of the `n` queries of a sample drawn from the uniform, noisy (near-surface) and ball
/// sets, in the order of [`QUERY_SETS`]; they are normalised to sum 1. The default 0.4 / 0.4 /
/// 0.2 keeps the former 1:1 balance of uniform and near-surface points (Occupancy Networks'
/// uniform points plus the surface-noise points of the paper's Algorithm 1) and adds the ball
/// points, which cover the space around the object that the padded cube misses once a view's
/// cloud frame (centred on the visible part only, scaled by its extent) shifts the object.
pub const DEFAULT_QUERY_MIX: [f32; 3] = [0.4, 0.4, 0.2];

/// Ball points kept per radius when reading (the first ones of each radius block; the points of
/// a block are independent draws, so a prefix is an unbiased subsample). At the default 100,000
/// per radius the full ball set would add 6.5 MB per object to the reader's cache; 20,000 per
/// radius (100,000 in all, like the uniform set) add 1.3 MB.
pub const BALL_POINTS_PER_RADIUS: usize = 20_000;

/// Labelled points of one query set, normalised object frame. The reader caches these for every
/// object of a training run (300,000 points an object), so the points are kept in 16-bit fixed
/// point over the set's bounding box: 6 bytes a point instead of 12, and at most half a step off
/// ([`QueryCandidates::max_error`]: the box side / 131,070, about 10 um on a unit box, far finer
/// than the surface a query's label describes). Hand-written: no crate quantises a point set.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct QueryCandidates {
    origin: Vec3,
    step: Vec3,
    quantised: Vec<[u16; 3]>,
    /// Occupancy of each point.
    pub occupancies: Vec<bool>,
}

impl QueryCandidates {
    /// The set of `points` (finite; the reader refuses others) and their `occupancies` (one
    /// each).
    pub fn new(points: &[Vec3], mut occupancies: Vec<bool>) -> Self {
        debug_assert_eq!(points.len(), occupancies.len());
        // The ball set's labels come subsampled by `retain`, which keeps the full capacity.
        occupancies.shrink_to_fit();
        let Some(first) = points.first() else { return Self { occupancies, ..Self::default() } };
        let (lo, hi) = points.iter().fold((*first, *first), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        let step = (hi - lo) / 65535.0;
        // A flat extent (all points equal in x, say) has step 0: every point at the origin there.
        let inv = Vec3::select(step.cmpgt(Vec3::ZERO), step.recip(), Vec3::ZERO);
        let quantised = points
            .iter()
            .map(|&p| {
                ((p - lo) * inv).round().clamp(Vec3::ZERO, Vec3::splat(65535.0)).to_array().map(|c| c as u16)
            })
            .collect();
        Self { origin: lo, step, quantised, occupancies }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.quantised.len()
    }

    /// Whether the set has no point.
    pub fn is_empty(&self) -> bool {
        self.quantised.is_empty()
    }

    /// Point `i` (normalised object frame), within [`Self::max_error`] of the point given.
    pub fn point(&self, i: usize) -> Vec3 {
        self.dequantise(self.quantised[i])
    }

    /// The points, in order.
    pub fn points(&self) -> impl ExactSizeIterator<Item = Vec3> + '_ {
        self.quantised.iter().map(|&q| self.dequantise(q))
    }

    /// Bytes of heap the set holds (points and labels).
    pub fn heap_bytes(&self) -> usize {
        self.quantised.capacity() * std::mem::size_of::<[u16; 3]>() + self.occupancies.capacity()
    }

    /// The largest distance per coordinate between a stored point and the one given (half a
    /// quantisation step, plus f32 rounding).
    pub fn max_error(&self) -> f32 {
        0.5 * self.step.max_element()
            + 4.0 * f32::EPSILON * (self.origin.abs() + 65535.0 * self.step).max_element()
    }

    /// The points mapped by the affine `m` (`m` applied to [`Self::points`], with the
    /// dequantisation folded into it: one matrix-vector product a point).
    pub fn transformed(&self, m: &Mat4) -> impl ExactSizeIterator<Item = Vec3> + '_ {
        let folded = self.folded(m);
        self.quantised.iter().map(move |&q| folded.transform_point3(as_vec(q)))
    }

    /// `m` after the dequantisation: maps [`Self::quantised_point`] as `m` maps the point.
    fn folded(&self, m: &Mat4) -> Mat4 {
        *m * Mat4::from_translation(self.origin) * Mat4::from_scale(self.step)
    }

    /// Point `i` in its quantised coordinates (0..=65535 per axis), for [`Self::folded`].
    fn quantised_point(&self, i: usize) -> Vec3 {
        as_vec(self.quantised[i])
    }

    fn dequantise(&self, q: [u16; 3]) -> Vec3 {
        self.origin + self.step * as_vec(q)
    }
}

fn as_vec(q: [u16; 3]) -> Vec3 {
    Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32)
}

/// Reads the uniform, noisy and ball query sets of an object, in the order of [`QUERY_SETS`];
/// of the ball set only the first [`BALL_POINTS_PER_RADIUS`] points of each radius.
pub fn query_candidates(object_dir: &Path) -> Result<[QueryCandidates; 3]> {
    let qpath = object_dir.join("queries.npz");
    let mut sets: [(Vec<Vec3>, Vec<bool>); 3] = Default::default();
    for (set, name) in sets.iter_mut().zip(QUERY_SETS) {
        *set = labelled(&qpath, &format!("{name}_points"), &format!("{name}_occupancies"))?;
    }
    let radii = match read_npz_array(&qpath, "ball_radii")?.data {
        NpyData::F32(r) => r.len(),
        _ => return Err(DatagenError::format(&qpath, "ball_radii must be float32")),
    };
    let (ball_points, ball_occupancies) = &mut sets[2];
    if radii == 0 || !ball_points.len().is_multiple_of(radii) {
        return Err(DatagenError::format(
            &qpath,
            format!("{} ball points do not split into {radii} radius blocks", ball_points.len()),
        ));
    }
    let per = ball_points.len() / radii;
    if per > BALL_POINTS_PER_RADIUS {
        let keep = |i: usize| i % per < BALL_POINTS_PER_RADIUS;
        let mut i = 0;
        ball_points.retain(|_| (keep(i), i += 1).0);
        i = 0;
        ball_occupancies.retain(|_| (keep(i), i += 1).0);
    }
    Ok(sets.map(|(points, occupancies)| QueryCandidates::new(&points, occupancies)))
}

/// How many of `n` queries each set gives: `mix` (normalised) times `n`, rounded so the counts
/// sum to `n` (largest remainders first); a set with no candidate gets 0 and its share goes to
/// the others. `available[k]` is the number of candidates of set `k`.
pub fn query_counts(n: usize, mix: &[f32; 3], available: &[usize; 3]) -> [usize; 3] {
    let w: Vec<f64> =
        mix.iter().zip(available).map(|(&m, &a)| if a > 0 { m.max(0.0) as f64 } else { 0.0 }).collect();
    let sum: f64 = w.iter().sum();
    if sum <= 0.0 {
        // No weighted set has candidates: draw from whatever has any, in proportion to its size.
        let total: usize = available.iter().sum();
        if total == 0 {
            return [0; 3];
        }
        let w2: Vec<f64> = available.iter().map(|&a| a as f64).collect();
        return apportion(n, &w2, total as f64);
    }
    apportion(n, &w, sum)
}

fn apportion(n: usize, w: &[f64], sum: f64) -> [usize; 3] {
    let exact: Vec<f64> = w.iter().map(|x| x / sum * n as f64).collect();
    let mut counts = [0usize; 3];
    for k in 0..3 {
        counts[k] = exact[k].floor() as usize;
    }
    let mut rest = n - counts.iter().sum::<usize>();
    let mut order: Vec<usize> = (0..3).filter(|&k| w[k] > 0.0).collect();
    order.sort_by(|&a, &b| {
        (exact[b] - exact[b].floor()).total_cmp(&(exact[a] - exact[a].floor())).then(a.cmp(&b))
    });
    for &k in order.iter().cycle() {
        if rest == 0 {
            break;
        }
        counts[k] += 1;
        rest -= 1;
    }
    counts
}

/// Builds a sample from a world-frame cloud and the object's query sets: normalises the cloud,
/// maps each set through the view's `world_from_normalized` into the sample frame, keeps the
/// points in the unit cube and draws [`query_counts`] of `n` with `mix` from each set (without
/// replacement, unless a set has fewer points in the cube than its share), from `seed`. The
/// queries are returned set by set (uniform, noisy, ball).
pub fn assemble(
    world_cloud: &[Vec3],
    sets: &[QueryCandidates; 3],
    world_from_normalized: &[[f32; 4]; 4],
    n: usize,
    mix: &[f32; 3],
    seed: u64,
    context: &Path,
) -> Result<Sample> {
    let bbox = Aabb::from_points(world_cloud)
        .ok_or_else(|| DatagenError::format(context, "no object points after table removal"))?;
    let norm = Normalization::from_aabb(&bbox)?;
    let cloud: Vec<Vec3> = world_cloud.iter().map(|&p| norm.apply(p)).collect();
    let to_sample = norm.matrix() * from_rows(world_from_normalized);
    if let Some((queries, occupancies)) = draw_by_rejection(sets, &to_sample, n, mix, &mut rng::seeded(seed))
    {
        return Ok(Sample { cloud, queries, occupancies, world_to_sample: norm });
    }
    // A set with few or no points in the cube: every point mapped, the counts from what is in.
    let in_cube: Vec<Vec<(Vec3, bool)>> = sets
        .iter()
        .map(|set| {
            set.transformed(&to_sample)
                .zip(set.occupancies.iter().copied())
                .filter(|(s, _)| s.abs().max_element() <= 0.5)
                .collect()
        })
        .collect();
    let available = [in_cube[0].len(), in_cube[1].len(), in_cube[2].len()];
    if available.iter().all(|&a| a == 0) {
        return Err(DatagenError::format(context, "no query point falls in the sample's unit cube"));
    }
    let counts = query_counts(n, mix, &available);
    let mut r = rng::seeded(seed);
    let (mut queries, mut occupancies) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for (cand, &k) in in_cube.iter().zip(&counts) {
        let idx: Vec<usize> = if cand.len() >= k {
            rand::seq::index::sample(&mut r, cand.len(), k).into_vec()
        } else {
            (0..k).map(|_| r.random_range(0..cand.len())).collect()
        };
        for i in idx {
            queries.push(cand[i].0);
            occupancies.push(cand[i].1);
        }
    }
    Ok(Sample { cloud, queries, occupancies, world_to_sample: norm })
}

/// The queries of [`assemble`] drawn without mapping every candidate: distinct indices of each
/// set at random, kept when their point maps into the unit cube, until the set's share is
/// reached. The kept ones are a uniform sample without replacement of the set's points in the
/// cube, as the exhaustive path draws, at the cost of the share over the acceptance rate
/// instead of the whole set (the sets hold 100,000 points and a share is ~800; mapping all
/// 300,000 took 8-12 ms a sample, `cargo bench --bench read`, and 4.8 MB of buffers). `None`
/// when a set yields fewer than one point in 64 tries (few or none of its points in the cube):
/// then the shares depend on what is in the cube, and [`assemble`] maps every point.
fn draw_by_rejection(
    sets: &[QueryCandidates; 3],
    to_sample: &Mat4,
    n: usize,
    mix: &[f32; 3],
    r: &mut rng::Rng,
) -> Option<(Vec<Vec3>, Vec<bool>)> {
    let counts = query_counts(n, mix, &[sets[0].len(), sets[1].len(), sets[2].len()]);
    let (mut queries, mut occupancies) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for (set, &k) in sets.iter().zip(&counts) {
        if k == 0 {
            continue;
        }
        let folded = set.folded(to_sample);
        let mut tried = vec![0u64; set.len().div_ceil(64)];
        let (mut got, mut budget) = (0, 64 * k + 256);
        while got < k {
            budget = budget.checked_sub(1)?;
            let i = r.random_range(0..set.len());
            let (word, bit) = (i / 64, 1u64 << (i % 64));
            if tried[word] & bit != 0 {
                continue;
            }
            tried[word] |= bit;
            let p = folded.transform_point3(set.quantised_point(i));
            if p.abs().max_element() <= 0.5 {
                queries.push(p);
                occupancies.push(set.occupancies[i]);
                got += 1;
            }
        }
    }
    Some((queries, occupancies))
}

/// Reads sample (`object_dir`, `view`) from the Kinect depth with `n` queries mixed from the
/// three sets as [`DEFAULT_QUERY_MIX`] (see [`assemble`]) from `seed`. Training uses
/// [`Dataset`], which caches clouds and query sets.
pub fn sample(object_dir: &Path, view: usize, n: usize, seed: u64) -> Result<Sample> {
    let info = read_view_info(&view_dir(object_dir, view))?;
    let cloud = view_cloud(object_dir, view, InputDepth::Kinect)?;
    let cand = query_candidates(object_dir)?;
    let seed = rng::stream(seed, view as u64).random::<u64>();
    let ctx = object_dir.join("queries.npz");
    assemble(&cloud, &cand, &info.world_from_normalized, n, &DEFAULT_QUERY_MIX, seed, &ctx)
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
    /// Where the object came from (`meta.json`'s `source`: `procedural:<category>:<seed>` or
    /// the mesh file).
    pub source: String,
    /// Category index (into [`Dataset::categories`]).
    pub class: usize,
    /// Per-view records.
    pub views: Vec<ViewInfo>,
    queries: OnceLock<Arc<[QueryCandidates; 3]>>,
    clouds: Vec<OnceLock<Arc<Vec<Vec3>>>>,
}

/// One split of a dataset made by `data make`, read lazily and cached in memory: each view's
/// segmented cloud is computed once, each object's query sets read once (2.1 MB per object at
/// the default counts, 100,000 uniform, 100,000 noisy and 100,000 ball points, in 16-bit fixed
/// point: [`QueryCandidates`]; 3.9 MB as f32), so that training epochs do not repeat the RANSAC
/// and the npz decoding. `cargo bench -p shapegrasp-datagen --bench read` measures it.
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
    /// Shares of the uniform, noisy and ball sets in each sample's queries
    /// ([`DEFAULT_QUERY_MIX`] unless changed).
    pub query_mix: [f32; 3],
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
                source: meta.source,
                class: 0,
                clouds: (0..views.len()).map(|_| OnceLock::new()).collect(),
                views,
                queries: OnceLock::new(),
            });
        }
        Ok(Self::with_classes(root.to_path_buf(), objects, input))
    }

    /// The dataset of `objects`, their categories sorted and each object's class set to its
    /// category's index.
    fn with_classes(root: PathBuf, mut objects: Vec<DatasetObject>, input: InputDepth) -> Self {
        let mut categories: Vec<String> = objects.iter().map(|o| o.category.clone()).collect();
        categories.sort();
        categories.dedup();
        for o in &mut objects {
            o.class = categories.binary_search(&o.category).unwrap_or(0);
        }
        Self { root, objects, categories, input, query_mix: DEFAULT_QUERY_MIX }
    }

    /// Opens split `split` of several datasets as one (`train completion --data A --data B`):
    /// the objects of every root in the order given, categories merged by name. Refused when a
    /// root is given twice or two roots hold the same object (the same `source`: a copied or
    /// regenerated dataset, which would weigh its objects twice and could put one object in
    /// both train and val), naming both roots. Equal ids of different objects are fine (two
    /// procedural datasets of other seeds both have a `box_000000`).
    pub fn open_many(
        roots: &[PathBuf],
        split: &str,
        input: InputDepth,
        max_views: Option<usize>,
    ) -> Result<Self> {
        let Some(first) = roots.first() else {
            return Err(DatagenError::Invalid {
                context: format!("{split} split"),
                message: "no dataset root given".into(),
            });
        };
        let mut seen: std::collections::HashMap<String, PathBuf> = std::collections::HashMap::new();
        let mut objects = Vec::new();
        for (k, root) in roots.iter().enumerate() {
            if roots[..k].contains(root) {
                return Err(DatagenError::Invalid {
                    context: root.display().to_string(),
                    message: "dataset root given twice".into(),
                });
            }
            let ds = Self::open(root, split, input, max_views)?;
            for o in ds.objects {
                if let Some(other) = seen.insert(o.source.clone(), root.clone()) {
                    return Err(DatagenError::Invalid {
                        context: root.display().to_string(),
                        message: format!(
                            "object `{}` (source {}) is also in {}: datasets trained on together must not share objects",
                            o.id,
                            o.source,
                            other.display()
                        ),
                    });
                }
                objects.push(o);
            }
        }
        Ok(Self::with_classes(first.clone(), objects, input))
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

    /// The cached query sets of an object (uniform, noisy, ball).
    pub fn candidates(&self, object: usize) -> Result<Arc<[QueryCandidates; 3]>> {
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
        let ctx = o.dir.join("queries.npz");
        assemble(&cloud, &cand, &o.views[view].world_from_normalized, n, &self.query_mix, seed, &ctx)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn query_counts_follow_the_mix_and_sum_to_n() {
        // 0.4 * 2048 = 819.2 twice, 0.2 * 2048 = 409.6: the one left over goes to the balls.
        assert_eq!(query_counts(2048, &DEFAULT_QUERY_MIX, &[10, 10, 10]), [819, 819, 410]);
        assert_eq!(query_counts(10, &[1.0, 1.0, 1.0], &[5, 5, 5]), [4, 3, 3]);
        // An empty set's share goes to the others in proportion.
        assert_eq!(query_counts(2048, &DEFAULT_QUERY_MIX, &[10, 10, 0]), [1024, 1024, 0]);
        assert_eq!(query_counts(100, &DEFAULT_QUERY_MIX, &[0, 3, 7]), [0, 67, 33]);
        // Weighted sets all empty: the rest in proportion to their size.
        assert_eq!(query_counts(9, &[1.0, 0.0, 0.0], &[0, 1, 2]), [0, 3, 6]);
        assert_eq!(query_counts(9, &DEFAULT_QUERY_MIX, &[0, 0, 0]), [0, 0, 0]);
    }

    /// A cloud whose bounding box is the unit cube, seen with `world_from_normalized` the
    /// identity: the sample frame is the world frame.
    fn unit_cube_view() -> (Vec<Vec3>, [[f32; 4]; 4]) {
        let cloud =
            (0..8).map(|k| Vec3::new((k & 1) as f32, (k >> 1 & 1) as f32, (k >> 2) as f32) - 0.5).collect();
        (cloud, [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    }

    fn raw_set(x: f32, n: usize) -> Vec<Vec3> {
        (0..n).map(|i| Vec3::new(x, (i as f32 / n as f32) - 0.5, 0.1)).collect()
    }

    fn set(x: f32, label: bool, n: usize) -> QueryCandidates {
        QueryCandidates::new(&raw_set(x, n), vec![label; n])
    }

    #[test]
    fn assemble_mixes_the_three_sets_and_crops_to_the_cube() {
        let (cloud, identity) = unit_cube_view();
        // Sets told apart by x; half of the balls lie outside the cube (x = 0.7).
        let balls = [raw_set(0.3, 500), raw_set(0.7, 500)].concat();
        let balls = QueryCandidates::new(&balls, [vec![true; 500], vec![false; 500]].concat());
        let sets = [set(-0.3, true, 1000), set(0.0, false, 1000), balls];
        let ctx = Path::new("test");
        let s = assemble(&cloud, &sets, &identity, 100, &DEFAULT_QUERY_MIX, 3, ctx).unwrap();
        assert_eq!(s.queries.len(), 100);
        // (x is kept exactly where a set is flat in x; the balls' x is 1/65535 of 0.4 apart.)
        let count = |x: f32| s.queries.iter().filter(|q| (q.x - x).abs() < 1e-5).count();
        assert_eq!((count(-0.3), count(0.0), count(0.3), count(0.7)), (40, 40, 20, 0));
        for (q, &l) in s.queries.iter().zip(&s.occupancies) {
            assert_eq!(l, q.x.abs() > 0.1, "{q}");
        }
        // Without replacement: no query drawn twice when the sets are large enough.
        let mut ys: Vec<(i32, i32)> =
            s.queries.iter().map(|q| ((q.x * 10.0).round() as i32, (q.y * 1e4).round() as i32)).collect();
        ys.sort_unstable();
        ys.dedup();
        assert_eq!(ys.len(), 100);
        // Deterministic from the seed, different for another seed.
        assert_eq!(s, assemble(&cloud, &sets, &identity, 100, &DEFAULT_QUERY_MIX, 3, ctx).unwrap());
        assert_ne!(
            s.queries,
            assemble(&cloud, &sets, &identity, 100, &DEFAULT_QUERY_MIX, 4, ctx).unwrap().queries
        );
        // A set with nothing in the cube gives its share to the others.
        let far = [set(-0.3, true, 1000), set(0.0, false, 1000), set(0.9, true, 10)];
        let s = assemble(&cloud, &far, &identity, 100, &DEFAULT_QUERY_MIX, 3, ctx).unwrap();
        let count = |x: f32| s.queries.iter().filter(|q| (q.x - x).abs() < 1e-6).count();
        assert_eq!((count(-0.3), count(0.0), count(0.9)), (50, 50, 0));
    }

    /// The fast draw of `assemble` (distinct random indices kept when in the cube) samples the
    /// points in the cube uniformly without replacement, as the exhaustive path does: over 3,000
    /// samples every in-cube point is drawn about equally often and no other point ever.
    #[test]
    fn queries_are_drawn_uniformly_from_the_points_in_the_cube() {
        let (cloud, identity) = unit_cube_view();
        // 1,000 points on a line, 396 of them in the cube (x <= 0.5).
        let pts: Vec<Vec3> =
            (0..1000).map(|i| Vec3::new(-0.45 + 2.4 * (i as f32 + 0.5) / 1000.0, 0.0, 0.1)).collect();
        let inside = pts.iter().filter(|p| p.x <= 0.5).count();
        assert_eq!(inside, 396);
        let set = QueryCandidates::new(&pts, vec![true; 1000]);
        let sets = [set, QueryCandidates::default(), QueryCandidates::default()];
        let (samples, n) = (3000, 50);
        let mut hits = std::collections::HashMap::<i64, usize>::new();
        for seed in 0..samples {
            let s = assemble(&cloud, &sets, &identity, n, &[1.0, 0.0, 0.0], seed, Path::new("t")).unwrap();
            assert_eq!(s.queries.len(), n);
            let mut keys: Vec<i64> = s.queries.iter().map(|q| ((q.x + 0.45) * 1e4).round() as i64).collect();
            assert!(s.queries.iter().all(|q| q.abs().max_element() <= 0.5));
            keys.sort_unstable();
            keys.dedup();
            assert_eq!(keys.len(), n, "seed {seed}: a point drawn twice");
            for k in keys {
                *hits.entry(k).or_default() += 1;
            }
        }
        assert_eq!(hits.len(), inside, "every point in the cube is drawn, no other");
        let expected = (samples as usize * n) as f64 / inside as f64;
        let chi2: f64 = hits.values().map(|&h| (h as f64 - expected).powi(2) / expected).sum();
        // Chi-square with 395 degrees of freedom (for draws without replacement it runs a little
        // lower): far from the 395 +- 4 x 28 band only when the draw favours some points.
        assert!(chi2 < 395.0 + 4.0 * 28.1, "chi2 {chi2}");
        assert!(hits.values().all(|&h| (h as f64 - expected).abs() < 6.0 * expected.sqrt()), "{hits:?}");
    }

    /// Random sets (seeded), flat sets and single points come back within `max_error`, which
    /// stays about 1/131,070 of the set's extent; the empty set is empty.
    #[test]
    fn quantised_query_points_stay_within_half_a_step() {
        let mut r = rng::seeded(11);
        for trial in 0..50 {
            let n = r.random_range(1..2000);
            let scale = 10f32.powf(r.random_range(-3.0..1.0));
            let flat_z = trial % 5 == 0;
            let pts: Vec<Vec3> = (0..n)
                .map(|_| {
                    let p = Vec3::new(r.random::<f32>(), r.random::<f32>(), r.random::<f32>()) - 0.3;
                    if flat_z { Vec3::new(p.x, p.y, 0.25) * scale } else { p * scale }
                })
                .collect();
            let occ: Vec<bool> = (0..n).map(|i| i % 2 == 0).collect();
            let q = QueryCandidates::new(&pts, occ.clone());
            assert_eq!((q.len(), &q.occupancies), (n, &occ));
            assert!(q.max_error() <= 1.0001 * scale / 131_070.0 + 1e-6 * scale, "{trial}: {}", q.max_error());
            for (i, (a, b)) in pts.iter().zip(q.points()).enumerate() {
                assert!((*a - b).abs().max_element() <= q.max_error(), "{trial}/{i}: {a} -> {b}");
                assert_eq!(q.point(i), b);
                if flat_z {
                    assert_eq!(b.z, a.z);
                }
            }
        }
        // The folded transform equals transforming the stored points.
        let q =
            QueryCandidates::new(&[Vec3::new(-0.4, 0.1, 0.3), Vec3::new(0.5, -0.2, 0.0)], vec![true, false]);
        let m = Mat4::from_scale_rotation_translation(
            Vec3::splat(1.7),
            shapegrasp_geometry::math::Quat::from_rotation_z(0.6),
            Vec3::new(0.2, -0.1, 0.05),
        );
        for (a, b) in q.points().zip(q.transformed(&m)) {
            assert!((m.transform_point3(a) - b).abs().max_element() < 1e-6, "{a} -> {b}");
        }
        let empty = QueryCandidates::new(&[], Vec::new());
        assert!(empty.is_empty() && empty.points().next().is_none());
    }

    #[test]
    fn ball_sets_are_read_and_capped_per_radius() {
        use shapegrasp_geometry::io::npy::NpzBuilder;
        let dir = tempfile::tempdir().unwrap();
        let per = BALL_POINTS_PER_RADIUS + 7;
        // Ball point i of radius block k lies at (k, i, 0).
        let balls: Vec<Vec3> =
            (0..2).flat_map(|k| (0..per).map(move |i| Vec3::new(k as f32, i as f32, 0.0))).collect();
        let occ: Vec<u8> = (0..balls.len()).map(|i| i.is_multiple_of(3) as u8).collect();
        let mut b = NpzBuilder::new();
        b.add_points("uniform_points", &[Vec3::ZERO; 4]).unwrap();
        b.add("uniform_occupancies", &[4], &[1u8, 0, 1, 0]).unwrap();
        b.add_points("noisy_points", &[Vec3::ONE; 2]).unwrap();
        b.add("noisy_occupancies", &[2], &[0u8, 1]).unwrap();
        b.add_points("ball_points", &balls).unwrap();
        b.add("ball_occupancies", &[balls.len()], &occ).unwrap();
        b.add("ball_radii", &[2], &[0.5f32, 0.9]).unwrap();
        b.write(&dir.path().join("queries.npz")).unwrap();
        let [u, n, ball] = query_candidates(dir.path()).unwrap();
        assert_eq!(n.points().collect::<Vec<_>>(), vec![Vec3::ONE; 2]);
        assert_eq!(
            (u.len(), u.points().collect::<Vec<_>>(), u.occupancies, n.occupancies),
            (4, vec![Vec3::ZERO; 4], vec![true, false, true, false], vec![false, true])
        );
        assert_eq!(ball.len(), 2 * BALL_POINTS_PER_RADIUS);
        // Quantised over x in [0, 1], y in [0, 19,999]: within half a step of the point given.
        assert!(ball.max_error() < 0.17 && ball.max_error() > 0.15, "{}", ball.max_error());
        for (j, (p, &l)) in ball.points().zip(&ball.occupancies).enumerate() {
            let (k, i) = (j / BALL_POINTS_PER_RADIUS, j % BALL_POINTS_PER_RADIUS);
            let d = (p - Vec3::new(k as f32, i as f32, 0.0)).abs().max_element();
            assert!(d <= ball.max_error(), "{j}: {p} is {d} off");
            assert_eq!(l, (k * per + i).is_multiple_of(3));
        }
    }
}
