//! The reading API for training: one (object, view) -> partial cloud + labelled queries.
//!
//! The partial cloud comes from the view's Kinect depth (`kinect.png`) through the sensor crate's
//! cloud path (back-projection, world frame, table removed by RANSAC). It is then normalised as
//! in the paper: its bounding box centred at the origin and its longest side scaled to 1. The
//! query points of `queries.npz` (normalised object frame) are mapped to the world with the
//! view's `world_from_normalized` (which includes its scale augmentation) and then into the
//! cloud's normalised frame; those inside the unit cube `[-0.5, 0.5]^3` are kept and `n` of
//! them drawn.

use std::path::Path;

use rand::RngExt;
use shapegrasp_geometry::io::npy::{NpyData, read_npz_array};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{Aabb, Normalization, rng};
use shapegrasp_sensor::cloud::{SegmentConfig, backproject, segment_object};
use shapegrasp_sensor::{Camera, DepthImage};

use crate::error::{DatagenError, Result};
use crate::{from_rows, read_view_info, view_dir};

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

/// Reads sample (`object_dir`, `view`) with `n` queries drawn (with replacement only if fewer are
/// in the cube) from `seed`.
pub fn sample(object_dir: &Path, view: usize, n: usize, seed: u64) -> Result<Sample> {
    let vdir = view_dir(object_dir, view);
    let camera = Camera::load(&vdir.join("camera.json"))?;
    let info = read_view_info(&vdir)?;
    let kinect = vdir.join("kinect.png");
    let depth = DepthImage::load_png(&kinect, camera.depth_scale)?;
    let mut cloud = backproject(&depth, &camera, &kinect.display().to_string())?;
    cloud.transform(&camera.world_from_camera);
    let seg = segment_object(&cloud, &camera, camera.position(), &SegmentConfig::default(), seed)?;
    let points = seg.object.points;
    let bbox = Aabb::from_points(&points)
        .ok_or_else(|| DatagenError::format(&kinect, "no object points after table removal"))?;
    let norm = Normalization::from_aabb(&bbox)?;
    let cloud: Vec<Vec3> = points.iter().map(|&p| norm.apply(p)).collect();

    let qpath = object_dir.join("queries.npz");
    let to_world = from_rows(&info.world_from_normalized);
    let mut cand = Vec::new();
    let mut cand_occ = Vec::new();
    for (p, o) in [("uniform_points", "uniform_occupancies"), ("noisy_points", "noisy_occupancies")] {
        let (pts, occ) = labelled(&qpath, p, o)?;
        for (q, l) in pts.into_iter().zip(occ) {
            let s = norm.apply(to_world.transform_point3(q));
            if s.abs().max_element() <= 0.5 {
                cand.push(s);
                cand_occ.push(l);
            }
        }
    }
    if cand.is_empty() {
        return Err(DatagenError::format(&qpath, "no query point falls in the sample's unit cube"));
    }
    let mut r = rng::stream(seed, view as u64);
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
