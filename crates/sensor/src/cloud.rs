//! Depth image -> object point cloud: what runs on the robot.
//!
//! 1. [`backproject`] valid pixels with the intrinsics (camera frame) and [`PixelCloud::transform`]
//!    them to the world with `world_from_camera` (training removes camera tilt this way too).
//! 2. [`fit_plane_ransac`]: the table plane (seeded RANSAC with an inlier tolerance, refined by a
//!    least-squares fit of the inliers); the points above it (on the camera's side, beyond the
//!    tolerance) are object candidates.
//! 3. [`largest_cluster`]: connected components (points closer than `cluster_distance` are
//!    linked, through a voxel hash); the largest one with pixels in the region of interest
//!    (default: the central half of the image) is the object.
//! 4. [`remove_statistical_outliers`]: drop points whose mean distance to their k nearest
//!    neighbours (kiddo KD-tree) exceeds the mean by `sor_std_ratio` standard deviations.
//! 5. Bottom recovery: noise and the tolerance eat object points near the table (the bottom of a
//!    bowl). The convex hull of the object points (parry3d), enlarged by `hull_margin` and moved
//!    `hull_drop` towards the table, takes back the table-plane inliers that fall inside it.
//!
//! Empty results (all-zero depth, no plane, nothing above the table, no cluster in the region of
//! interest) are errors, never empty files.

use std::collections::HashMap;
use std::num::NonZero;
use std::path::Path;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::RngExt;
use rayon::prelude::*;
use shapegrasp_geometry::math::{DMat3, DVec3, Mat4, Vec3};
use shapegrasp_geometry::rng;

use crate::camera::Camera;
use crate::depth::DepthImage;
use crate::error::{Result, SensorError};

/// Points with the pixel each came from (`v * width + u`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PixelCloud {
    /// Points, metres (camera or world frame, as the producer says).
    pub points: Vec<Vec3>,
    /// Source pixel index of each point.
    pub pixels: Vec<u32>,
}

impl PixelCloud {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Applies a transform to every point.
    pub fn transform(&mut self, m: &Mat4) {
        self.points.par_iter_mut().for_each(|p| *p = m.transform_point3(*p));
    }

    /// The points selected by `keep` (same order).
    pub fn select(&self, keep: &[bool]) -> PixelCloud {
        let mut out = PixelCloud::default();
        for (i, _) in keep.iter().enumerate().filter(|(_, k)| **k) {
            out.points.push(self.points[i]);
            out.pixels.push(self.pixels[i]);
        }
        out
    }
}

/// Back-projects every pixel with a reading within the camera's depth range
/// (`min_depth..=max_depth`) into the camera frame (OpenCV); readings outside it are no
/// reading (saturated or corrupt pixels such as 65535 in a millimetre PNG are not object
/// points). Fails when the image does not fit the camera or has no reading in range.
pub fn backproject(depth: &DepthImage, camera: &Camera, context: &str) -> Result<PixelCloud> {
    depth.check_fits(camera, context)?;
    let w = camera.width as usize;
    let mut cloud = PixelCloud::default();
    let mut out_of_range = 0usize;
    for (i, &z) in depth.data.iter().enumerate() {
        if camera.depth_in_range(z) {
            cloud.points.push(camera.backproject((i % w) as f32, (i / w) as f32, z));
            cloud.pixels.push(i as u32);
        } else if z > 0.0 {
            out_of_range += 1;
        }
    }
    if out_of_range > 0 {
        tracing::debug!(
            "{context}: {out_of_range} readings outside the camera's depth range {}..{} m dropped",
            camera.min_depth,
            camera.max_depth
        );
    }
    if cloud.is_empty() {
        let message = if out_of_range > 0 {
            format!(
                "depth image has no reading within the camera's range {}..{} m ({out_of_range} readings outside it; set min_depth/max_depth in the camera file if they are real)",
                camera.min_depth, camera.max_depth
            )
        } else {
            "depth image has no valid pixel (all zero or NaN)".to_string()
        };
        return Err(SensorError::empty(context, message));
    }
    Ok(cloud)
}

/// A plane `normal . x + offset = 0` with unit normal; [`Plane::distance`] is signed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vec3,
    /// Offset: `-normal . (a point on the plane)`.
    pub offset: f32,
}

impl Plane {
    /// Signed distance of `p` (positive on the normal's side), metres.
    #[inline]
    pub fn distance(&self, p: Vec3) -> f32 {
        self.normal.dot(p) + self.offset
    }

    /// The plane through three points; `None` if they are (nearly) collinear.
    pub fn through(a: Vec3, b: Vec3, c: Vec3) -> Option<Self> {
        let n = (b - a).cross(c - a);
        let len = n.length();
        if len.is_nan() || len <= 1e-12 {
            return None;
        }
        let normal = n / len;
        Some(Self { normal, offset: -normal.dot(a) })
    }

    /// The same plane with the normal turned towards `p`.
    pub fn facing(self, p: Vec3) -> Self {
        if self.distance(p) < 0.0 { Self { normal: -self.normal, offset: -self.offset } } else { self }
    }
}

/// Parameters of [`fit_plane_ransac`] and [`segment_object`]. Lengths in metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentConfig {
    /// Distance from the plane within which a point belongs to the table. Default 0.008.
    pub plane_tolerance: f32,
    /// RANSAC hypotheses. Default 300.
    pub ransac_iterations: usize,
    /// Points scored per hypothesis (a fixed seeded subset; the final fit uses all). Default 20000.
    pub ransac_sample: usize,
    /// If set, only planes whose normal is within this angle (degrees) of world +z count as
    /// table (the segmentation frame must then be the world frame). Default `None`.
    pub max_tilt_deg: Option<f32>,
    /// Points closer than this are connected (same cluster). Default 0.04: the Kinect window
    /// erodes thin rims and the projector shadow of a handle cuts stripes, which leaves gaps of
    /// 2-4 cm inside one object (a rendered mug split in two at 2 cm in 3 of 5 views). Lower it
    /// for cluttered scenes.
    pub cluster_distance: f32,
    /// The object cluster must have points in this pixel box `[u0, v0, u1, v1)` (exclusive end);
    /// `None`: the central half of the image (a quarter of its area).
    pub roi: Option<[u32; 4]>,
    /// Neighbours for statistical outlier removal; 0 turns it off. Default 8.
    pub sor_neighbours: usize,
    /// Outlier threshold in standard deviations of the mean neighbour distance. Default 3.0.
    pub sor_std_ratio: f32,
    /// Points whose mean neighbour distance is below this are never outliers. Default 0.01 (a
    /// surface seen edge-on is sampled sparsely, yet belongs to the object).
    pub sor_min_distance: f32,
    /// Enlargement of the convex hull for bottom recovery. Default 0.0005 (the hull of noisy
    /// points is already enlarged by the noise; every millimetre adds a ring of table points).
    pub hull_margin: f32,
    /// How far the hull moves towards the table for bottom recovery; `None` (default): the plane
    /// tolerance, which brings the lowest object points (just above the tolerance) down to the
    /// plane without sweeping the slanted hull faces (e.g. under a handle) over the table.
    pub hull_drop: Option<f32>,
    /// Fewest points an object may have. Default 20.
    pub min_object_points: usize,
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self {
            plane_tolerance: 0.008,
            ransac_iterations: 300,
            ransac_sample: 20_000,
            max_tilt_deg: None,
            cluster_distance: 0.04,
            roi: None,
            sor_neighbours: 8,
            sor_std_ratio: 3.0,
            sor_min_distance: 0.01,
            hull_margin: 0.0005,
            hull_drop: None,
            min_object_points: 20,
        }
    }
}

/// Fits the dominant plane by RANSAC (seeded; hypotheses scored in parallel on a fixed subset,
/// the best refined by least squares on all its inliers). Fails with fewer than 3 points or when
/// no hypothesis (within the tilt limit) has 3 inliers.
pub fn fit_plane_ransac(points: &[Vec3], config: &SegmentConfig, seed: u64) -> Result<Plane> {
    let n = points.len();
    if n < 3 {
        return Err(SensorError::empty("table plane", format!("{n} points: need at least 3 for a plane")));
    }
    let tol = config.plane_tolerance;
    let mut r = rng::seeded(seed);
    let subset: Vec<Vec3> = if n <= config.ransac_sample {
        points.to_vec()
    } else {
        (0..config.ransac_sample).map(|_| points[r.random_range(0..n)]).collect()
    };
    let cos_tilt = config.max_tilt_deg.map(|t| t.to_radians().cos());
    let allowed = |p: &Plane| cos_tilt.is_none_or(|c| p.normal.z.abs() >= c);
    let hypotheses: Vec<Plane> = (0..config.ransac_iterations.max(1))
        .filter_map(|_| {
            let [a, b, c] = [0; 3].map(|_| points[r.random_range(0..n)]);
            Plane::through(a, b, c).filter(allowed)
        })
        .collect();
    let score = |p: &Plane| subset.iter().filter(|&&q| p.distance(q).abs() <= tol).count();
    let best = hypotheses
        .par_iter()
        .enumerate()
        .map(|(i, p)| (score(p), std::cmp::Reverse(i)))
        .max()
        .map(|(s, std::cmp::Reverse(i))| (s, hypotheses[i]));
    let Some((count, mut plane)) = best.filter(|(s, _)| *s >= 3) else {
        return Err(SensorError::empty("table plane", "RANSAC found no plane (within the tilt limit)"));
    };
    tracing::debug!(count, "RANSAC best hypothesis");
    // Two rounds of least-squares refinement on the inliers of the current plane.
    for _ in 0..2 {
        let inliers: Vec<Vec3> = points.iter().copied().filter(|&q| plane.distance(q).abs() <= tol).collect();
        match fit_plane_lsq(&inliers) {
            Some(p) if allowed(&p) => plane = p.facing(plane.normal * 1e3 - plane.normal * plane.offset),
            _ => break,
        }
    }
    Ok(plane)
}

/// Least-squares plane of points (smallest principal axis of their covariance), `None` for
/// fewer than 3 points or a degenerate set.
pub fn fit_plane_lsq(points: &[Vec3]) -> Option<Plane> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().map(|p| p.as_dvec3()).sum::<DVec3>() / points.len() as f64;
    let mut cov = [[0f64; 3]; 3];
    for p in points {
        let d = p.as_dvec3() - mean;
        let d = [d.x, d.y, d.z];
        for i in 0..3 {
            for j in 0..3 {
                cov[i][j] += d[i] * d[j];
            }
        }
    }
    let (vals, vecs) = symmetric_eigen(DMat3::from_cols_array_2d(&cov));
    let k = (0..3).min_by(|&a, &b| vals[a].total_cmp(&vals[b]))?;
    let normal = vecs.col(k).normalize_or_zero().as_vec3();
    (normal != Vec3::ZERO).then(|| Plane { normal, offset: -normal.dot(mean.as_vec3()) })
}

/// Eigen decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations: eigenvalues and
/// the matrix whose columns are the eigenvectors. (Hand-written: glam has no eigen solver and a
/// linear-algebra crate for one 3x3 matrix is not worth the dependency.)
fn symmetric_eigen(m: DMat3) -> ([f64; 3], DMat3) {
    let mut a = m.to_cols_array_2d();
    let mut v = DMat3::IDENTITY.to_cols_array_2d();
    for _ in 0..50 {
        let off = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
        if off < 1e-30 {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (ap, aq) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * ap[k] - s * aq[k];
                a[q][k] = s * ap[k] + c * aq[k];
            }
            // `v` is stored column-major: v[col][row]; eigenvectors are its columns.
            let (vp, vq) = (v[p], v[q]);
            for k in 0..3 {
                v[p][k] = c * vp[k] - s * vq[k];
                v[q][k] = s * vp[k] + c * vq[k];
            }
        }
    }
    ([a[0][0], a[1][1], a[2][2]], DMat3::from_cols_array_2d(&v))
}

/// Labels connected components: points closer than `distance` are linked. Returns one label
/// per point (labels `0..count`, numbered by first appearance) and the component sizes.
///
/// Points are hashed into cubic cells of side `distance / sqrt(3)`, so all points of a cell are
/// linked to each other; union-find then runs over cells, and two neighbouring cells (up to two
/// cells apart) are compared point by point only while they are still in different components,
/// stopping at the first close pair. This keeps dense clouds near linear in the point count.
pub fn connected_components(points: &[Vec3], distance: f32) -> (Vec<u32>, Vec<usize>) {
    let n = points.len();
    let side = (distance / 3f32.sqrt()).max(1e-6);
    let key =
        |p: Vec3| ((p.x / side).floor() as i32, (p.y / side).floor() as i32, (p.z / side).floor() as i32);
    let mut cell_of_key: HashMap<(i32, i32, i32), u32> = HashMap::new();
    let mut cells: Vec<((i32, i32, i32), Vec<u32>)> = Vec::new();
    let mut cell_of_point = Vec::with_capacity(n);
    for (i, &p) in points.iter().enumerate() {
        let k = key(p);
        let c = *cell_of_key.entry(k).or_insert_with(|| {
            cells.push((k, Vec::new()));
            (cells.len() - 1) as u32
        });
        cells[c as usize].1.push(i as u32);
        cell_of_point.push(c);
    }
    let mut parent: Vec<u32> = (0..cells.len() as u32).collect();
    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    let d2 = distance * distance;
    for ci in 0..cells.len() {
        let (x, y, z) = cells[ci].0;
        for dx in -2..=2 {
            for dy in -2..=2 {
                for dz in -2..=2 {
                    // Each unordered pair of cells once.
                    if (dx, dy, dz) <= (0, 0, 0) {
                        continue;
                    }
                    let Some(&cj) = cell_of_key.get(&(x + dx, y + dy, z + dz)) else { continue };
                    let (a, b) = (find(&mut parent, ci as u32), find(&mut parent, cj));
                    if a == b {
                        continue;
                    }
                    let (pi, pj) = (&cells[ci].1, &cells[cj as usize].1);
                    let linked = pi.iter().any(|&i| {
                        let p = points[i as usize];
                        pj.iter().any(|&j| points[j as usize].distance_squared(p) <= d2)
                    });
                    if linked {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
    }
    let mut label_of_root: HashMap<u32, u32> = HashMap::new();
    let mut sizes = Vec::new();
    let labels = cell_of_point
        .iter()
        .map(|&c| {
            let root = find(&mut parent, c);
            let next = label_of_root.len() as u32;
            let l = *label_of_root.entry(root).or_insert(next);
            if l as usize == sizes.len() {
                sizes.push(0);
            }
            sizes[l as usize] += 1;
            l
        })
        .collect();
    (labels, sizes)
}

/// The region of interest `[u0, v0, u1, v1)`: the given one, or the central half of the image.
pub fn roi_or_default(roi: Option<[u32; 4]>, camera: &Camera) -> [u32; 4] {
    roi.unwrap_or([camera.width / 4, camera.height / 4, camera.width * 3 / 4, camera.height * 3 / 4])
}

/// The largest connected component with at least one point from a pixel in `roi`.
pub fn largest_cluster(
    cloud: &PixelCloud,
    camera: &Camera,
    distance: f32,
    roi: [u32; 4],
) -> Result<PixelCloud> {
    let (labels, sizes) = connected_components(&cloud.points, distance);
    let w = camera.width;
    let mut in_roi = vec![false; sizes.len()];
    for (&l, &px) in labels.iter().zip(&cloud.pixels) {
        let (u, v) = (px % w, px / w);
        if u >= roi[0] && u < roi[2] && v >= roi[1] && v < roi[3] {
            in_roi[l as usize] = true;
        }
    }
    let best = (0..sizes.len()).filter(|&l| in_roi[l]).max_by_key(|&l| (sizes[l], std::cmp::Reverse(l)));
    let Some(best) = best else {
        return Err(SensorError::empty(
            "object cluster",
            format!("no point above the table lies in the region of interest {roi:?} (u0, v0, u1, v1)"),
        ));
    };
    let keep: Vec<bool> = labels.iter().map(|&l| l as usize == best).collect();
    Ok(cloud.select(&keep))
}

/// Statistical outlier removal: keeps points whose mean distance to their `k` nearest
/// neighbours is at most the mean of that quantity plus `std_ratio` standard deviations, or at
/// most `min_distance` (metres; so that a clean cloud, whose spacing varies only with depth and
/// obliqueness, loses nothing). Returns the keep mask.
pub fn remove_statistical_outliers(
    points: &[Vec3],
    k: usize,
    std_ratio: f32,
    min_distance: f32,
) -> Vec<bool> {
    if k == 0 || points.len() <= k + 1 {
        return vec![true; points.len()];
    }
    let entries: Vec<[f32; 3]> = points.iter().map(|p| p.to_array()).collect();
    let tree: ImmutableKdTree<f32, 3> =
        ImmutableKdTree::new_from_slice(&entries).expect("fewer than 2^32 points");
    let nk = NonZero::new(k + 1).expect("k + 1 > 0");
    let mean_d: Vec<f64> = entries
        .par_iter()
        .map(|q| {
            let nn = tree.query(q).nearest_n::<SquaredEuclidean<f32>>(nk).execute();
            // The nearest is the point itself (distance 0).
            let s: f64 = nn.iter().map(|r| (r.distance as f64).sqrt()).sum();
            s / k as f64
        })
        .collect();
    let n = mean_d.len() as f64;
    let mu = mean_d.iter().sum::<f64>() / n;
    let sd = (mean_d.iter().map(|d| (d - mu).powi(2)).sum::<f64>() / n).sqrt();
    let limit = (mu + std_ratio as f64 * sd).max(min_distance as f64);
    mean_d.iter().map(|&d| d <= limit).collect()
}

/// Half-spaces `n . x <= n . a` of a convex hull (outward unit normals and a point per face).
fn hull_halfspaces(points: &[Vec3]) -> Option<Vec<(Vec3, f32)>> {
    let (verts, faces) = parry3d::transformation::try_convex_hull(points).ok()?;
    if faces.len() < 4 {
        return None;
    }
    let centroid = verts.iter().copied().sum::<Vec3>() / verts.len() as f32;
    let planes: Vec<(Vec3, f32)> = faces
        .iter()
        .filter_map(|f| {
            let [a, b, c] = f.map(|i| verts[i as usize]);
            let p = Plane::through(a, b, c)?;
            // Outward: the centroid lies on the negative side.
            let p =
                if p.distance(centroid) > 0.0 { Plane { normal: -p.normal, offset: -p.offset } } else { p };
            Some((p.normal, -p.offset))
        })
        .collect();
    (planes.len() >= 4).then_some(planes)
}

/// Result of [`segment_object`].
#[derive(Clone, Debug)]
pub struct Segmentation {
    /// The object's points (segmentation frame) with their pixels.
    pub object: PixelCloud,
    /// The table plane, normal towards the camera.
    pub plane: Plane,
    /// How many of the object's points the bottom recovery put back.
    pub recovered: usize,
    /// How many points statistical outlier removal dropped.
    pub outliers: usize,
}

/// Removes the table and keeps the object: plane fit, points above, object cluster, outlier
/// removal, bottom recovery (see the module docs). `cloud` is in any frame where
/// `camera_position` is the camera centre (the world frame for [`SegmentConfig::max_tilt_deg`]).
pub fn segment_object(
    cloud: &PixelCloud,
    camera: &Camera,
    camera_position: Vec3,
    config: &SegmentConfig,
    seed: u64,
) -> Result<Segmentation> {
    let plane = fit_plane_ransac(&cloud.points, config, seed)?.facing(camera_position);
    let tol = config.plane_tolerance;
    let dist: Vec<f32> = cloud.points.par_iter().map(|&p| plane.distance(p)).collect();
    let above = cloud.select(&dist.iter().map(|&d| d > tol).collect::<Vec<_>>());
    if above.len() < config.min_object_points {
        return Err(SensorError::empty(
            "table removal",
            format!("only {} points above the table plane (need {})", above.len(), config.min_object_points),
        ));
    }
    let roi = roi_or_default(config.roi, camera);
    let cluster = largest_cluster(&above, camera, config.cluster_distance, roi)?;
    let keep = remove_statistical_outliers(
        &cluster.points,
        config.sor_neighbours,
        config.sor_std_ratio,
        config.sor_min_distance,
    );
    let outliers = keep.iter().filter(|k| !**k).count();
    let mut object = cluster.select(&keep);
    if object.len() < config.min_object_points {
        return Err(SensorError::empty(
            "object cluster",
            format!(
                "object has {} points after outlier removal (need {})",
                object.len(),
                config.min_object_points
            ),
        ));
    }
    let mut recovered = 0;
    if let Some(halfspaces) = hull_halfspaces(&object.points) {
        // A point p is inside the hull moved by -drop * n iff p + drop * n is inside the hull.
        let shift = plane.normal * config.hull_drop.unwrap_or(tol);
        let margin = config.hull_margin;
        for (i, &p) in cloud.points.iter().enumerate() {
            if dist[i].abs() > tol {
                continue;
            }
            let q = p + shift;
            if halfspaces.iter().all(|&(n, d)| n.dot(q) <= d + margin) {
                object.points.push(p);
                object.pixels.push(cloud.pixels[i]);
                recovered += 1;
            }
        }
    } else {
        tracing::warn!("object points are degenerate (flat); no bottom recovery");
    }
    Ok(Segmentation { object, plane, recovered, outliers })
}

/// Saves points by extension: `.ply` (binary little-endian, float x y z) or `.npy` (float32,
/// shape (N, 3)). Fails for an empty cloud (an empty file would hide the failure).
pub fn save_points(path: &Path, points: &[Vec3]) -> Result<()> {
    if points.is_empty() {
        return Err(SensorError::empty(path.display().to_string(), "refusing to write an empty point cloud"));
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "ply" => Ok(shapegrasp_geometry::io::point_cloud::save_point_cloud_ply(path, points)?),
        "npy" => Ok(shapegrasp_geometry::io::npy::write_points(path, points)?),
        _ => Err(SensorError::format(path, "unsupported point cloud format (expected .ply or .npy)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_finds_plane_normal() {
        let mut pts = Vec::new();
        let n = Vec3::new(0.2, -0.3, 0.9).normalize();
        let (a, b) = (n.any_orthonormal_pair().0, n.any_orthonormal_pair().1);
        for i in 0..20 {
            for j in 0..20 {
                pts.push(a * i as f32 * 0.01 + b * j as f32 * 0.013 + n * 0.5);
            }
        }
        let p = fit_plane_lsq(&pts).unwrap();
        assert!(p.normal.dot(n).abs() > 1.0 - 1e-6);
        assert!(pts.iter().all(|&q| p.distance(q).abs() < 1e-5));
    }

    #[test]
    fn ransac_ignores_off_plane_points_and_is_seeded() {
        let mut r = rng::seeded(3);
        let mut pts: Vec<Vec3> = (0..3000)
            .map(|_| Vec3::new(r.random::<f32>(), r.random::<f32>(), 0.1 + 0.002 * (r.random::<f32>() - 0.5)))
            .collect();
        pts.extend((0..1000).map(|_| Vec3::new(r.random(), r.random(), 0.3 + r.random::<f32>())));
        let cfg = SegmentConfig::default();
        let p = fit_plane_ransac(&pts, &cfg, 1).unwrap().facing(Vec3::new(0.0, 0.0, 5.0));
        assert!((p.normal - Vec3::Z).length() < 1e-2, "{:?}", p);
        assert!((p.offset + 0.1).abs() < 1e-3);
        assert_eq!(p, fit_plane_ransac(&pts, &cfg, 1).unwrap().facing(Vec3::new(0.0, 0.0, 5.0)));
        assert!(fit_plane_ransac(&pts[..2], &cfg, 1).is_err());
    }

    #[test]
    fn components_and_outliers() {
        // Two lines of points 5 mm apart, 5 cm from each other, plus one far point.
        let mut pts: Vec<Vec3> = (0..40).map(|i| Vec3::new(i as f32 * 0.005, 0.0, 0.0)).collect();
        pts.extend((0..10).map(|i| Vec3::new(i as f32 * 0.005, 0.05, 0.0)));
        pts.push(Vec3::new(0.1, 0.5, 0.0));
        let (labels, sizes) = connected_components(&pts, 0.006);
        assert_eq!(sizes, vec![40, 10, 1]);
        assert!(labels[..40].iter().all(|&l| l == 0) && labels[40..50].iter().all(|&l| l == 1));
        let keep = remove_statistical_outliers(&pts, 4, 2.0, 0.0);
        assert!(!keep[50]);
        assert!(keep[..50].iter().all(|&k| k));
    }
}
