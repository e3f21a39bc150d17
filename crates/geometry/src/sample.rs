//! Area-weighted random sampling of a mesh surface.
//!
//! Samples are drawn in fixed chunks of [`CHUNK`]; chunk `c` uses [`rng::stream`]`(seed, c)`, so
//! the result depends only on the mesh, `n` and `seed`, never on the number of threads.

use rand::RngExt;
use rayon::prelude::*;

use crate::error::{GeometryError, Result};
use crate::math::{DVec3, Vec3, to_f64};
use crate::mesh::Mesh;
use crate::rng;

/// Samples per random stream (and per parallel task).
pub const CHUNK: usize = 4096;

/// Points sampled on a surface, with the unit normal and index of the face each lies on.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceSamples {
    /// Positions, in the mesh's frame and unit.
    pub points: Vec<Vec3>,
    /// Unit normals of the faces the points lie on (outward for an outward-oriented mesh).
    pub normals: Vec<Vec3>,
    /// Index of the face each point was drawn from.
    pub faces: Vec<u32>,
}

/// Draws `n` points uniformly by area from the surface of `mesh` (each face chosen with
/// probability proportional to its area, then a uniform point on it), with face normals.
/// Deterministic for a seed and independent of thread count.
///
/// Fails for a mesh whose total area is zero or not finite.
pub fn sample_surface(mesh: &Mesh, n: usize, seed: u64) -> Result<SurfaceSamples> {
    let sampler = SurfaceSampler::new(mesh)?;
    let mut out =
        SurfaceSamples { points: vec![Vec3::ZERO; n], normals: vec![Vec3::ZERO; n], faces: vec![0; n] };
    out.points
        .par_chunks_mut(CHUNK)
        .zip(out.normals.par_chunks_mut(CHUNK))
        .zip(out.faces.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(chunk, ((pts, nrm), fcs))| {
            let mut rng = rng::stream(seed, chunk as u64);
            for ((p, nr), fi) in pts.iter_mut().zip(nrm.iter_mut()).zip(fcs.iter_mut()) {
                (*p, *nr, *fi) = sampler.draw(mesh, &mut rng);
            }
        });
    Ok(out)
}

/// Area-weighted draws of single surface points from a caller's generator (for searches that
/// interleave sampling with other random choices). Built once per mesh; [`sample_surface`] is
/// the batched, seeded form of the same draw.
pub struct SurfaceSampler {
    /// Cumulative doubled face areas (f64) for inverse-CDF face selection.
    cdf: Vec<f64>,
    /// Unit face normals.
    normals: Vec<Vec3>,
}

impl SurfaceSampler {
    /// Prepares sampling of `mesh`; fails for a surface of zero or non-finite area.
    pub fn new(mesh: &Mesh) -> Result<Self> {
        let doubled: Vec<f64> = (0..mesh.faces.len())
            .into_par_iter()
            .map(|f| {
                let [a, b, c] = mesh.triangle(f).map(to_f64);
                (b - a).cross(c - a).length()
            })
            .collect();
        let mut cdf = Vec::with_capacity(doubled.len());
        let mut total = 0.0;
        for a in doubled {
            total += a;
            cdf.push(total);
        }
        if !(total.is_finite() && total > 0.0) {
            return Err(GeometryError::invalid(
                "mesh",
                format!("cannot sample a surface of area {}", 0.5 * total),
            ));
        }
        let normals = (0..mesh.faces.len()).into_par_iter().map(|f| mesh.face_normal(f)).collect();
        Ok(Self { cdf, normals })
    }

    /// One uniform point on the surface of `mesh` (the mesh this sampler was built for): the
    /// point, its face's unit normal and the face index.
    pub fn draw(&self, mesh: &Mesh, rng: &mut rng::Rng) -> (Vec3, Vec3, u32) {
        let total = *self.cdf.last().expect("new() rejects meshes without area");
        let u = rng.random::<f64>() * total;
        // First face whose cumulative area exceeds u (zero-area faces are never chosen).
        let f = self.cdf.partition_point(|&c| c <= u).min(self.cdf.len() - 1);
        let [a, b, c] = mesh.triangle(f).map(to_f64);
        let (r1, r2) = (rng.random::<f64>().sqrt(), rng.random::<f64>());
        let q: DVec3 = a * (1.0 - r1) + b * (r1 * (1.0 - r2)) + c * (r1 * r2);
        (crate::math::to_f32(q), self.normals[f], f as u32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat4;
    use crate::primitives;

    #[test]
    fn sphere_samples_lie_on_faces_and_average_to_centre() {
        let centre = Vec3::new(0.3, -0.2, 1.0);
        let m = primitives::icosphere(0.05, 3).transformed(&Mat4::from_translation(centre));
        let n = 100_000;
        let s = sample_surface(&m, n, 7).unwrap();
        assert_eq!((s.points.len(), s.normals.len(), s.faces.len()), (n, n, n));
        let mut mean = DVec3::ZERO;
        for i in 0..n {
            let [a, b, c] = m.triangle(s.faces[i] as usize);
            let p = s.points[i];
            let nrm = s.normals[i];
            assert!((nrm.length() - 1.0).abs() < 1e-5 && nrm.dot(p - centre) > 0.0);
            // On the face's plane and inside the triangle (barycentric >= 0).
            assert!((p - a).dot(nrm).abs() < 1e-6, "{i}: off the plane");
            let tri = (b - a).cross(c - a).dot(nrm);
            for (v, w) in [(a, b), (b, c), (c, a)] {
                assert!((w - v).cross(p - v).dot(nrm) / tri > -1e-4, "{i}: outside its face");
            }
            // Between the inscribed radius of the facets and the sphere radius.
            let r = (p - centre).length();
            assert!(r <= 0.05 + 1e-6 && r > 0.047, "{r}");
            mean += to_f64(p);
        }
        mean /= n as f64;
        // Per-coordinate sd of the mean: r / sqrt(3 n) = 9e-5 m; allow 5 sd.
        assert!((mean - to_f64(centre)).abs().max_element() < 4.6e-4, "{mean:?}");
    }

    #[test]
    fn counts_per_face_follow_area() {
        // 12 triangles with three different areas (sides 0.1 x 0.06 x 0.04 m).
        let m = primitives::cuboid(Vec3::new(0.1, 0.06, 0.04));
        let n = 120_000;
        let s = sample_surface(&m, n, 42).unwrap();
        let mut counts = vec![0usize; m.faces.len()];
        for &f in &s.faces {
            counts[f as usize] += 1;
        }
        let total = m.area();
        let chi2 = |expected: &dyn Fn(usize) -> f64| -> f64 {
            (0..m.faces.len()).map(|f| (counts[f] as f64 - expected(f)).powi(2) / expected(f)).sum()
        };
        let by_area = chi2(&|f| {
            let [a, b, c] = m.triangle(f).map(to_f64);
            n as f64 * 0.5 * (b - a).cross(c - a).length() / total
        });
        // 11 degrees of freedom: P(chi2 > 31.3) = 0.001.
        assert!(by_area < 31.3, "chi2 = {by_area}, counts {counts:?}");
        // The same test rejects uniform-per-face sampling by far.
        let uniform = chi2(&|_| n as f64 / 12.0);
        assert!(uniform > 1000.0, "{uniform}");
    }

    #[test]
    fn deterministic_and_thread_independent() {
        let m = primitives::icosphere(1.0, 2);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let four = rayon::ThreadPoolBuilder::new().num_threads(4).build().unwrap();
        let n = 3 * CHUNK + 17;
        let a = one.install(|| sample_surface(&m, n, 5).unwrap());
        let b = four.install(|| sample_surface(&m, n, 5).unwrap());
        assert_eq!(a, b);
        let c = sample_surface(&m, n, 6).unwrap();
        assert_ne!(a.points, c.points);
        // A prefix of a longer run is the shorter run (chunks are fixed).
        let d = sample_surface(&m, CHUNK, 5).unwrap();
        assert_eq!(d.points[..], a.points[..CHUNK]);
        assert!(sample_surface(&m, 0, 5).unwrap().points.is_empty());
    }

    #[test]
    fn zero_area_mesh_is_an_error() {
        let m = Mesh::try_new(vec![Vec3::ZERO, Vec3::X, Vec3::X * 2.0], vec![[0, 1, 2]], "t").unwrap();
        assert!(sample_surface(&m, 10, 0).is_err());
    }
}
