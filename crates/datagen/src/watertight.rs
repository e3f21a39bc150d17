//! Watertight conversion of meshes that are not closed (most of ShapeNet): the mesh-fusion method
//! (Stutz & Geiger 2018, as used for Occupancy Networks' data), written for this project.
//!
//! 1. The mesh is scaled into the unit cube `[-0.5, 0.5]^3` with a margin of
//!    [`WatertightOptions::margin_voxels`] grid cells on every side (bounding box centred, longest
//!    side `1 - 2 * margin`).
//! 2. Depth maps are rendered from [`WatertightOptions::views`] directions spread uniformly over
//!    the sphere (a Fibonacci lattice: deterministic, no seed). The views are orthographic, with
//!    pixels the size of a grid cell, so every voxel is seen at the same resolution from every
//!    side (mesh-fusion renders perspective views from a sphere around the object; orthographic
//!    views have no near plane and no resolution fall-off). Rendering is a z-buffer rasteriser
//!    written here: a view of a whole mesh costs one pass over its triangles, which is several
//!    times cheaper than one BVH ray per pixel (`shapegrasp_sensor::render`) for the 100 views
//!    at ~400x400 pixels needed per mesh. Each depth map is then eroded by a 3x3 minimum (see
//!    below) and moved towards the camera by [`WatertightOptions::depth_offset_voxels`].
//! 3. Fusion: for every grid sample `p` and view `k`, `f_k(p) = depth_k(pixel(p)) - z_k(p)` is
//!    positive when `p` lies in front of the surface seen by view `k`. A sample is outside when
//!    some view sees it in front of the surface (space carving), so the fused field is
//!    `F(p) = max_k f_k(p)`, truncated to `+-`[`WatertightOptions::truncation_voxels`]. Inside
//!    a closed surface every `f_k` is negative (every ray enters the object before it reaches
//!    `p`); just outside, the view facing the surface measures the distance. As in mesh-fusion's
//!    TSDF, holes smaller than what the views can look through are closed, and regions that no
//!    view can see (sealed cavities) are filled.
//!    - The depth offset thickens open surfaces (a sheet, the walls of a box without lid) into
//!      solids `2 * offset` thick, so that a grid sample falls inside them (offset >= 0.5 cell);
//!      the price is an outward shift of the surface by the offset, 0.6 cells by default
//!      (2.3e-3 of the object's size at 256^3).
//!    - The 3x3 minimum keeps grazing views from carving voxels just inside a surface: at a
//!      silhouette a pixel centre can miss a face that covers most of the pixel.
//! 4. Marching cubes (`shapegrasp_geometry::mc`) of `-F` at level 0, mapped back to the mesh's
//!    frame and scale.
//! 5. meshopt quadric edge-collapse decimation to [`WatertightOptions::decimate_fraction`] of the
//!    triangles (within a relative error bound; retried with gentler targets when a collapse
//!    breaks closedness, as `shapegrasp_objects::mesh` does), then removal of disconnected
//!    components with less than [`WatertightOptions::min_component_area`] of the total area.
//!
//! The result is closed and consistently oriented (outward), or an error says why not.
//! Parallel over views (rendering) and grid slabs (fusion); deterministic for any thread count.

use rayon::prelude::*;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::mc::marching_cubes;
use shapegrasp_geometry::{Aabb, Mesh, topology};
use shapegrasp_objects::mesh::{compact, decimate_closed, split_slivers};

use crate::error::{DatagenError, Result};

/// Settings of [`make_watertight`] (defaults as mesh-fusion: 256^3, 100 views).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WatertightOptions {
    /// Grid samples per axis of the unit cube (16..=1024; default 256).
    pub resolution: usize,
    /// Depth views, spread uniformly over the sphere (default 100).
    pub views: usize,
    /// Empty grid cells kept around the object on every side (default 4; at least
    /// `depth_offset_voxels + 2` is used).
    pub margin_voxels: f32,
    /// Truncation of the fused distance, in grid cells (default 3).
    pub truncation_voxels: f32,
    /// Depth-map offset towards the camera, in grid cells (default 0.6; >= 0.5 closes open
    /// surfaces; the surface moves outwards by this much).
    pub depth_offset_voxels: f32,
    /// Target triangle count after decimation as a fraction of marching cubes' (default 0.05;
    /// 0 or >= 1: no decimation).
    pub decimate_fraction: f32,
    /// Largest decimation error relative to the mesh extent (meshopt's `target_error`; default
    /// 1e-3, a quarter of a cell at 256^3).
    pub decimate_error: f32,
    /// Components with less than this fraction of the total area are removed (default 0.01).
    pub min_component_area: f64,
}

impl Default for WatertightOptions {
    fn default() -> Self {
        Self {
            resolution: 256,
            views: 100,
            margin_voxels: 4.0,
            truncation_voxels: 3.0,
            depth_offset_voxels: 0.6,
            decimate_fraction: 0.05,
            decimate_error: 1e-3,
            min_component_area: 0.01,
        }
    }
}

impl WatertightOptions {
    /// Checks every setting; the message names the first bad one, its value and the allowed
    /// range (it used to print the whole options struct).
    pub fn validate(&self) -> std::result::Result<(), String> {
        let o = self;
        let bad = |name: &str, value: String, need: &str| Err(format!("option {name} = {value}: {need}"));
        if !(16..=1024).contains(&o.resolution) {
            return bad("resolution", o.resolution.to_string(), "must be 16 to 1024");
        }
        if o.views == 0 {
            return bad("views", "0".into(), "must be at least 1");
        }
        if !o.margin_voxels.is_finite() {
            return bad("margin_voxels", o.margin_voxels.to_string(), "must be finite");
        }
        if !(o.truncation_voxels.is_finite() && o.truncation_voxels > 0.0) {
            return bad("truncation_voxels", o.truncation_voxels.to_string(), "must be finite and positive");
        }
        if !(o.depth_offset_voxels.is_finite() && o.depth_offset_voxels >= 0.0) {
            return bad("depth_offset_voxels", o.depth_offset_voxels.to_string(), "must be finite and >= 0");
        }
        if !o.decimate_fraction.is_finite() {
            return bad("decimate_fraction", o.decimate_fraction.to_string(), "must be finite");
        }
        if !(o.decimate_error.is_finite() && o.decimate_error >= 0.0) {
            return bad("decimate_error", o.decimate_error.to_string(), "must be finite and >= 0");
        }
        if !(o.min_component_area.is_finite() && (0.0..1.0).contains(&o.min_component_area)) {
            return bad("min_component_area", o.min_component_area.to_string(), "must be in [0, 1)");
        }
        // The object must fit between the margins: 2 margins below half the grid.
        let margin = o.margin_voxels.max(o.depth_offset_voxels + 2.0);
        if 2.0 * margin >= (o.resolution - 1) as f32 / 2.0 {
            return bad(
                "margin_voxels",
                margin.to_string(),
                &format!("too wide for resolution {} (need 4 x margin < resolution - 1)", o.resolution),
            );
        }
        Ok(())
    }
}

/// The result of [`make_watertight`].
#[derive(Clone, Debug)]
pub struct Watertight {
    /// The closed, outward-oriented mesh, in the input mesh's frame and units.
    pub mesh: Mesh,
    /// Triangles straight out of marching cubes.
    pub raw_triangles: usize,
    /// Whether the decimated mesh was kept (false: off, or every try broke closedness).
    pub decimated: bool,
    /// Small components removed.
    pub removed_components: usize,
    /// Input frame -> unit cube: `unit = (p - center) * scale`.
    pub center: Vec3,
    /// See `center`.
    pub scale: f32,
}

/// Converts `mesh` into a closed, consistently oriented mesh close to its outer surface (see the
/// module docs). `mesh` may be open, have flipped faces or several shells; only its triangles'
/// geometry matters.
///
/// # Errors
/// [`DatagenError::Invalid`] for bad options, or a mesh without faces, with non-finite vertices
/// or a zero-size bounding box; [`DatagenError::Invalid`] too when nothing closed results (the
/// mesh has no area the views can see).
pub fn make_watertight(mesh: &Mesh, opts: &WatertightOptions) -> Result<Watertight> {
    check(mesh, opts)?;
    let n = opts.resolution;
    let cell = 1.0 / (n - 1) as f32;
    let margin = opts.margin_voxels.max(opts.depth_offset_voxels + 2.0) * cell;
    let bbox = mesh.aabb().expect("checked: has vertices");
    let center = bbox.center();
    let scale = (1.0 - 2.0 * margin) / bbox.extent().max_element();
    let unit: Vec<Vec3> = mesh.vertices.par_iter().map(|&v| (v - center) * scale).collect();

    // Views: orthographic images of the ball of radius `radius` around the origin, which holds
    // every sample that is not trivially outside.
    let inner = Aabb { min: (bbox.min - center) * scale, max: (bbox.max - center) * scale };
    let pad = (opts.depth_offset_voxels + 1.5) * cell;
    let inner = Aabb { min: inner.min - Vec3::splat(pad), max: inner.max + Vec3::splat(pad) };
    let radius = inner.min.abs().max(inner.max.abs()).length() + 2.0 * cell;
    let width = ((2.0 * radius / cell).ceil() as usize).max(2);
    let pixel = 2.0 * radius / width as f32;
    let offset = opts.depth_offset_voxels * cell;
    // Lateral reach of the conservative rasteriser: a sample's projection lies within 0.71 px of
    // its pixel's centre, and a surface seen edge-on must cover the samples within `offset` of it.
    let lateral = 0.75 + offset / pixel;
    let views: Vec<View> = fibonacci_sphere(opts.views)
        .into_par_iter()
        .map(|dir| {
            let mut v = View::new(dir, radius, width, pixel);
            v.rasterize(&unit, &mesh.faces, lateral, 2.0 * cell);
            v.offset(offset);
            v
        })
        .collect();

    // Fusion, one x-slab of samples per task; the stored value is inside-positive (-F).
    let trunc = opts.truncation_voxels * cell;
    let coord = |i: usize| -0.5 + i as f32 * cell;
    let range = |lo: f32, hi: f32| {
        let a = (((lo + 0.5) / cell).floor().max(0.0)) as usize;
        let b = ((((hi + 0.5) / cell).ceil()) as usize).min(n - 1);
        (a, b)
    };
    let (rx, ry, rz) =
        (range(inner.min.x, inner.max.x), range(inner.min.y, inner.max.y), range(inner.min.z, inner.max.z));
    let mut values = vec![-trunc; n * n * n];
    values.par_chunks_mut(n * n).enumerate().for_each(|(ix, slab)| {
        if ix < rx.0 || ix > rx.1 {
            return;
        }
        let mut row = vec![0f32; rz.1 - rz.0 + 1];
        for iy in ry.0..=ry.1 {
            let base = Vec3::new(coord(ix), coord(iy), coord(rz.0));
            fuse_row(&views, base, cell, trunc, &mut row);
            let out = &mut slab[iy * n + rz.0..=iy * n + rz.1];
            for (o, &f) in out.iter_mut().zip(&row) {
                // Samples at (nearly) zero put several marching-cubes vertices at one position,
                // which meshopt reads as a seam: keep them a thousandth of a cell off.
                let g = -f;
                *o =
                    if g.abs() < 1e-3 * cell { if g >= 0.0 { 1e-3 * cell } else { -1e-3 * cell } } else { g };
            }
        }
    });
    drop(views);

    let cube = Aabb { min: Vec3::splat(-0.5), max: Vec3::splat(0.5) };
    let raw = compact(&marching_cubes(&values, [n; 3], cube, 0.0)?);
    drop(values);
    if raw.faces.is_empty() {
        return Err(invalid("the views saw no surface to close"));
    }
    let raw_triangles = raw.faces.len();
    let (mut out, decimated) = decimate(&raw, opts);
    let removed_components = remove_small_components(&mut out, opts.min_component_area);
    let inv = 1.0 / scale;
    for v in &mut out.vertices {
        *v = *v * inv + center;
    }
    if !split_slivers(&mut out) {
        return Err(invalid("could not remove zero-area triangles"));
    }
    let report = topology::edge_report(&out);
    if !report.is_watertight() {
        return Err(invalid(&format!("the result is not watertight: {report:?}")));
    }
    Ok(Watertight { mesh: out, raw_triangles, decimated, removed_components, center, scale })
}

fn invalid(message: &str) -> DatagenError {
    DatagenError::Invalid { context: "watertight conversion".into(), message: message.into() }
}

fn check(mesh: &Mesh, o: &WatertightOptions) -> Result<()> {
    if mesh.faces.is_empty() {
        return Err(invalid("mesh has no faces"));
    }
    if let Some(i) = mesh.vertices.iter().position(|v| !v.is_finite()) {
        return Err(invalid(&format!("vertex {i} is not finite")));
    }
    if let Some(f) = mesh.faces.iter().position(|f| f.iter().any(|&i| i as usize >= mesh.vertices.len())) {
        return Err(invalid(&format!("face {f} refers to a missing vertex")));
    }
    let ext = mesh.aabb().map_or(0.0, |b| b.extent().max_element());
    if !(ext.is_finite() && ext > 0.0) {
        return Err(invalid("mesh has a zero-size bounding box"));
    }
    o.validate().map_err(|m| invalid(&m))?;
    Ok(())
}

/// `n` unit directions spread uniformly over the sphere (Fibonacci lattice).
pub fn fibonacci_sphere(n: usize) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
        })
        .collect()
}

/// An orthographic depth view looking along `-dir` at the ball of radius `radius`.
struct View {
    /// Towards the camera.
    dir: Vec3,
    u: Vec3,
    v: Vec3,
    radius: f32,
    width: usize,
    inv_pixel: f32,
    /// Distance from the image plane (at `dir . p = radius`) to the first surface, per pixel
    /// (row-major, `v` rows); infinite where nothing is hit.
    depth: Vec<f32>,
}

impl View {
    fn new(dir: Vec3, radius: f32, width: usize, pixel: f32) -> Self {
        let (u, v) = dir.any_orthonormal_pair();
        Self { dir, u, v, radius, width, inv_pixel: 1.0 / pixel, depth: vec![f32::INFINITY; width * width] }
    }

    /// Continuous image coordinates (pixel units; pixel `i` spans `[i, i + 1)`) and depth of `p`.
    #[inline]
    fn project(&self, p: Vec3) -> (f32, f32, f32) {
        (
            (p.dot(self.u) + self.radius) * self.inv_pixel,
            (p.dot(self.v) + self.radius) * self.inv_pixel,
            self.radius - p.dot(self.dir),
        )
    }

    /// Conservative z-buffer rasterisation of the triangles (both sides), into two buffers:
    /// - strict: triangles covering the pixel centre, at `z(c) - |grad z| * R0` (R0 = 0.75 px: a
    ///   lower bound of the depth anywhere a sample inside the pixel can project);
    /// - halo: triangles within `r` pixels of the centre, at `max(z_min, z(q) - |grad z| * r)`
    ///   with `q` the triangle's point nearest to the centre, so that an edge-on triangle (a
    ///   wall seen from its side, which no pixel centre may hit) covers a strip `2 r` wide at
    ///   its nearest depth.
    ///
    /// A pixel takes the strict depth, unless the halo is nearer by more than `tau` (an edge-on
    /// wall or a silhouette in front of what the centre sees) or nothing covers the centre; so
    /// halos of the neighbours on one smooth surface do not lower it.
    fn rasterize(&mut self, vertices: &[Vec3], faces: &[[u32; 3]], r: f32, tau: f32) {
        const R0: f32 = 0.75;
        let mut halo = vec![f32::INFINITY; self.depth.len()];
        let w = self.width as i64;
        let proj: Vec<Vec3> = vertices
            .iter()
            .map(|&p| {
                let (x, y, z) = self.project(p);
                Vec3::new(x, y, z)
            })
            .collect();
        let r2 = r * r;
        for f in faces {
            let [a, b, c] = f.map(|i| proj[i as usize]);
            let z_min = a.z.min(b.z).min(c.z);
            let area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
            // Depth plane z = z0 + gx x + gy y (unless edge-on: then only z_min is used).
            let flat = area.abs() > 1e-6;
            let (gx, gy) = if flat {
                (
                    ((b.z - a.z) * (c.y - a.y) - (c.z - a.z) * (b.y - a.y)) / area,
                    ((c.z - a.z) * (b.x - a.x) - (b.z - a.z) * (c.x - a.x)) / area,
                )
            } else {
                (0.0, 0.0)
            };
            let slope = (gx * gx + gy * gy).sqrt() * r;
            let slope0 = (gx * gx + gy * gy).sqrt() * R0;
            let x0 = (a.x.min(b.x).min(c.x) - 0.5 - r).ceil().max(0.0) as i64;
            let x1 = ((a.x.max(b.x).max(c.x) - 0.5 + r).floor() as i64).min(w - 1);
            let y0 = (a.y.min(b.y).min(c.y) - 0.5 - r).ceil().max(0.0) as i64;
            let y1 = ((a.y.max(b.y).max(c.y) - 0.5 + r).floor() as i64).min(w - 1);
            for y in y0..=y1 {
                let py = y as f32 + 0.5;
                for x in x0..=x1 {
                    let px = x as f32 + 0.5;
                    let inside = flat && {
                        let s = area.signum();
                        let e0 = s * ((b.x - px) * (c.y - py) - (b.y - py) * (c.x - px));
                        let e1 = s * ((c.x - px) * (a.y - py) - (c.y - py) * (a.x - px));
                        let e2 = s * ((a.x - px) * (b.y - py) - (a.y - py) * (b.x - px));
                        e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0
                    };
                    let q = if inside {
                        Some((px, py))
                    } else {
                        // Nearest point on the edges, if within r.
                        let mut best = (r2, None);
                        for (p0, p1) in [(a, b), (b, c), (c, a)] {
                            let (ex, ey) = (p1.x - p0.x, p1.y - p0.y);
                            let l2 = ex * ex + ey * ey;
                            let t = if l2 > 0.0 {
                                (((px - p0.x) * ex + (py - p0.y) * ey) / l2).clamp(0.0, 1.0)
                            } else {
                                0.0
                            };
                            let (qx, qy) = (p0.x + t * ex, p0.y + t * ey);
                            let d2 = (qx - px) * (qx - px) + (qy - py) * (qy - py);
                            if d2 <= best.0 {
                                best = (d2, Some((qx, qy)));
                            }
                        }
                        best.1
                    };
                    let k = (y * w + x) as usize;
                    if inside {
                        let z = (a.z + gx * (px - a.x) + gy * (py - a.y) - slope0).max(z_min);
                        if z < self.depth[k] {
                            self.depth[k] = z;
                        }
                    }
                    let Some((qx, qy)) = q else { continue };
                    let z = if flat {
                        (a.z + gx * (qx - a.x) + gy * (qy - a.y) - slope).max(z_min)
                    } else {
                        z_min
                    };
                    if z < halo[k] {
                        halo[k] = z;
                    }
                }
            }
        }
        for (d, &h) in self.depth.iter_mut().zip(&halo) {
            if h < *d - tau {
                *d = h;
            }
        }
    }

    /// Moves the depth map towards the camera by `offset`.
    fn offset(&mut self, offset: f32) {
        for d in &mut self.depth {
            *d -= offset;
        }
    }
}

/// Fused field `max_k f_k` (outside positive, truncated at `trunc`) of the samples
/// `base + i * cell * z`, `i < row.len()`.
fn fuse_row(views: &[View], base: Vec3, cell: f32, trunc: f32, row: &mut [f32]) {
    row.fill(-trunc);
    let mut open = row.len();
    for view in views {
        let (x0, y0, z0) = view.project(base);
        let step = Vec3::Z * cell;
        let (dx, dy) = (step.dot(view.u) * view.inv_pixel, step.dot(view.v) * view.inv_pixel);
        let dz = -step.dot(view.dir);
        let w = view.width as i64;
        for (i, f) in row.iter_mut().enumerate() {
            if *f >= trunc {
                continue;
            }
            let t = i as f32;
            let (px, py) = ((x0 + t * dx).floor() as i64, (y0 + t * dy).floor() as i64);
            // Inside the ball every sample projects into the image; clamp against rounding.
            let k = (py.clamp(0, w - 1) * w + px.clamp(0, w - 1)) as usize;
            let s = view.depth[k] - (z0 + t * dz);
            if s > *f {
                *f = s.min(trunc);
                if *f >= trunc {
                    open -= 1;
                }
            }
        }
        if open == 0 {
            break;
        }
    }
}

/// meshopt quadric decimation towards `decimate_fraction` of the triangles, keeping the result
/// only if it stays watertight ([`decimate_closed`]: collapses across the thin caps of
/// thickened open surfaces can join the two sides of a wall into non-manifold edges, whose
/// vertices are then locked and the decimation redone), else the undecimated mesh.
fn decimate(raw: &Mesh, opts: &WatertightOptions) -> (Mesh, bool) {
    if !(opts.decimate_fraction > 0.0 && opts.decimate_fraction < 1.0) {
        return (raw.clone(), false);
    }
    let target = ((raw.faces.len() as f64 * opts.decimate_fraction as f64).round() as usize).max(4);
    match decimate_closed(raw, target, opts.decimate_error) {
        Some(m) => (m, true),
        None => (raw.clone(), false),
    }
}

/// Removes connected components with less than `min_fraction` of the total area; returns how
/// many were removed.
fn remove_small_components(mesh: &mut Mesh, min_fraction: f64) -> usize {
    let comps = topology::connected_components(mesh);
    if comps.count <= 1 {
        return 0;
    }
    let mut area = vec![0f64; comps.count];
    for (f, &l) in comps.face_labels.iter().enumerate() {
        let [a, b, c] = mesh.triangle(f);
        area[l as usize] += 0.5 * (b - a).cross(c - a).length() as f64;
    }
    let total: f64 = area.iter().sum();
    let keep: Vec<bool> = area.iter().map(|&a| a >= min_fraction * total).collect();
    let removed = keep.iter().filter(|&&k| !k).count();
    if removed > 0 {
        let faces = mesh
            .faces
            .iter()
            .zip(&comps.face_labels)
            .filter(|(_, l)| keep[**l as usize])
            .map(|(f, _)| *f)
            .collect();
        *mesh = compact(&Mesh { vertices: std::mem::take(&mut mesh.vertices), faces });
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::Bvh;
    use shapegrasp_geometry::math::Mat4;
    use shapegrasp_geometry::primitives;
    use shapegrasp_geometry::sample::sample_surface;

    /// Symmetric mean point-to-surface distance (Chamfer-L1 without the sampling floor of
    /// point-to-point Chamfer) of `a` and `b`, in `gt`'s normalised frame (longest side 1).
    fn chamfer_unit(a: &Mesh, gt: &Mesh, n: usize) -> f64 {
        let m = gt.normalization().unwrap().matrix();
        let (a, gt) = (a.transformed(&m), gt.transformed(&m));
        let one = |from: &Mesh, to: &Mesh| {
            let bvh = Bvh::new(to).unwrap();
            let s = sample_surface(from, n, 7).unwrap();
            s.points.par_iter().map(|&p| bvh.distance(p) as f64).sum::<f64>() / n as f64
        };
        0.5 * (one(&a, &gt) + one(&gt, &a))
    }

    fn fast() -> WatertightOptions {
        // Test-time settings: 160^3 and 24 views instead of 256^3 and 100.
        WatertightOptions { resolution: 160, views: 24, ..Default::default() }
    }

    #[test]
    fn views_cover_the_sphere_evenly() {
        let d = fibonacci_sphere(100);
        assert!(d.iter().all(|v| (v.length() - 1.0).abs() < 1e-5));
        let mean: Vec3 = d.iter().copied().sum::<Vec3>() / 100.0;
        assert!(mean.length() < 0.02, "{mean}");
        // Every direction has a view within ~20 degrees.
        for t in fibonacci_sphere(997) {
            let best = d.iter().map(|v| v.dot(t)).fold(-1.0f32, f32::max);
            assert!(best > 20f32.to_radians().cos(), "{t}");
        }
    }

    #[test]
    fn cube_with_a_missing_face_comes_out_closed() {
        let cube = primitives::cuboid(Vec3::new(0.2, 0.15, 0.1))
            .transformed(&Mat4::from_translation(Vec3::new(0.3, -0.2, 0.05)));
        // Remove the two triangles of the +z face.
        let mut open = cube.clone();
        open.faces.retain(|&f| !f.iter().all(|&i| cube.vertices[i as usize].z > 0.099));
        assert_eq!(open.faces.len(), 10);
        assert!(!topology::edge_report(&open).is_closed());
        let w = make_watertight(&open, &fast()).unwrap();
        let r = topology::edge_report(&w.mesh);
        assert!(r.is_watertight(), "{r:?}");
        assert!(w.mesh.signed_volume() > 0.0);
        // Decimation stops well before 5 % here: the thin walls' rims get locked (see `decimate`).
        assert!(
            w.decimated && w.mesh.faces.len() < w.raw_triangles / 2,
            "{} of {}",
            w.mesh.faces.len(),
            w.raw_triangles
        );
        let cd = chamfer_unit(&w.mesh, &open, 20_000);
        eprintln!("open box: {} of {} triangles, Chamfer-L1 {cd}", w.mesh.faces.len(), w.raw_triangles);
        assert!(cd < 0.005, "Chamfer-L1 {cd}");
        // An open box becomes a thin-walled solid: its volume is far below the cube's.
        assert!(w.mesh.signed_volume() < 0.3 * cube.signed_volume(), "{}", w.mesh.signed_volume());
    }

    #[test]
    fn flipped_normals_and_a_second_small_shell() {
        // A closed sphere with half its faces flipped, plus a tiny far-away speck.
        let mut m = primitives::icosphere(0.05, 4);
        for f in m.faces.iter_mut().step_by(2) {
            f.swap(1, 2);
        }
        let orig = m.clone();
        let speck =
            primitives::cuboid(Vec3::splat(0.002)).transformed(&Mat4::from_translation(Vec3::splat(0.04)));
        m.append(&speck);
        let w = make_watertight(&m, &fast()).unwrap();
        assert!(topology::edge_report(&w.mesh).is_watertight());
        assert_eq!((topology::component_count(&w.mesh), w.removed_components), (1, 1));
        let cd = chamfer_unit(&w.mesh, &orig, 20_000);
        eprintln!("sphere: {} of {} triangles, Chamfer-L1 {cd}", w.mesh.faces.len(), w.raw_triangles);
        assert!(cd < 0.005, "Chamfer-L1 {cd}");
        let vol = 4.0 / 3.0 * std::f64::consts::PI * 0.05f64.powi(3);
        assert!((w.mesh.signed_volume() / vol - 1.0).abs() < 0.05, "{}", w.mesh.signed_volume());
    }

    #[test]
    fn bad_input_is_an_error() {
        let o = WatertightOptions::default();
        assert!(make_watertight(&Mesh::default(), &o).is_err());
        let nan = Mesh { vertices: vec![Vec3::NAN, Vec3::ONE, Vec3::ZERO], faces: vec![[0, 1, 2]] };
        assert!(make_watertight(&nan, &o).is_err());
        let cube = primitives::cuboid(Vec3::ONE);
        assert!(make_watertight(&cube, &WatertightOptions { resolution: 8, ..o }).is_err());
        assert!(make_watertight(&cube, &WatertightOptions { views: 0, ..o }).is_err());
    }

    /// Issue 19, item 14: `--resolution 1` was answered with a dump of the options struct; the
    /// message now names the option, its value and the allowed range.
    #[test]
    fn bad_options_are_named() {
        let o = WatertightOptions::default();
        let cube = primitives::cuboid(Vec3::ONE);
        let msg = |w: WatertightOptions| make_watertight(&cube, &w).unwrap_err().to_string();
        assert_eq!(
            msg(WatertightOptions { resolution: 1, ..o }),
            "watertight conversion: option resolution = 1: must be 16 to 1024"
        );
        assert_eq!(
            msg(WatertightOptions { truncation_voxels: f32::NAN, ..o }),
            "watertight conversion: option truncation_voxels = NaN: must be finite and positive"
        );
        assert_eq!(
            msg(WatertightOptions { resolution: 16, margin_voxels: 4.0, ..o }),
            "watertight conversion: option margin_voxels = 4: too wide for resolution 16 (need 4 x margin < resolution - 1)"
        );
        assert!(o.validate().is_ok());
    }
}
