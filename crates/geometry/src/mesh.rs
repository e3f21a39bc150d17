//! The indexed triangle mesh and the project's normalisation.

use serde::{Deserialize, Serialize};

use crate::error::{GeometryError, Result};
use crate::math::{DVec3, Mat4, Vec3, to_f64};

/// An axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Aabb {
    /// The box of a set of points; `None` when empty.
    pub fn from_points(points: &[Vec3]) -> Option<Self> {
        let first = *points.first()?;
        let (min, max) = points.iter().fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p)));
        Some(Self { min, max })
    }

    /// Centre of the box.
    pub fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Side lengths.
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// Half the diagonal: the radius of the sphere about the centre that holds the box.
    pub fn half_diagonal(&self) -> f32 {
        0.5 * self.extent().length()
    }

    /// Whether `p` lies in the closed box.
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }
}

/// Largest magnitude of a mesh coordinate (metres, or the unit of the file): 1000 km.
///
/// Why a limit at all: the occupancy's solid angles multiply three coordinate differences, and
/// f32 overflows past about 3e38, i.e. for coordinates past about 1e12; there the labels turned
/// silently wrong, and grids sized from the extent overflowed their cell counts. 1e6 keeps every
/// product of up to three differences far from overflow (8e18) while allowing any real object
/// in metres, millimetres or micrometres. [`Mesh::try_new`] (hence every loader) refuses more.
pub const MAX_COORDINATE: f32 = 1e6;

/// An indexed triangle mesh: vertices in metres (or the normalised frame) and counter-clockwise
/// faces (outward normals by the right-hand rule for a correctly oriented closed mesh).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Vec3>,
    /// Triangles as vertex indices.
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    /// A mesh from vertices and faces, checked: at least one face, finite vertices within
    /// `+-`[`MAX_COORDINATE`], indices in range. `source` names where the data came from, for error messages.
    pub fn try_new(vertices: Vec<Vec3>, faces: Vec<[u32; 3]>, source: &str) -> Result<Self> {
        if faces.is_empty() {
            return Err(GeometryError::NoFaces { path: source.into() });
        }
        if let Some(index) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(GeometryError::NonFiniteVertex { path: source.into(), index });
        }
        let too_far = |v: &Vec3| v.abs().max_element() > MAX_COORDINATE;
        if let Some(index) = vertices.iter().position(too_far) {
            let value = vertices[index]
                .to_array()
                .into_iter()
                .fold(0f32, |a, x| if x.abs() > a.abs() { x } else { a });
            return Err(GeometryError::CoordinateOutOfRange {
                path: source.into(),
                index,
                value,
                max: MAX_COORDINATE,
            });
        }
        let n = vertices.len();
        for (fi, f) in faces.iter().enumerate() {
            if let Some(&i) = f.iter().find(|&&i| i as usize >= n) {
                return Err(GeometryError::IndexOutOfRange {
                    path: source.into(),
                    face: fi,
                    index: i as i64,
                    vertex_count: n,
                });
            }
        }
        Ok(Self { vertices, faces })
    }

    /// The three corners of face `f`.
    #[inline]
    pub fn triangle(&self, f: usize) -> [Vec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.vertices[a as usize], self.vertices[b as usize], self.vertices[c as usize]]
    }

    /// Bounding box of the vertices referenced or not; `None` for a mesh without vertices.
    pub fn aabb(&self) -> Option<Aabb> {
        Aabb::from_points(&self.vertices)
    }

    /// Total surface area (m^2), accumulated in f64.
    pub fn area(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.triangle(f).map(to_f64);
                0.5 * (b - a).cross(c - a).length()
            })
            .sum()
    }

    /// Signed enclosed volume (m^3) by the divergence theorem; positive for a closed mesh with
    /// outward-facing triangles. Computed relative to the box centre for accuracy.
    pub fn signed_volume(&self) -> f64 {
        let c = self.aabb().map(|b| to_f64(b.center())).unwrap_or(DVec3::ZERO);
        (0..self.faces.len())
            .map(|f| {
                let [a, b, d] = self.triangle(f).map(|v| to_f64(v) - c);
                a.dot(b.cross(d)) / 6.0
            })
            .sum()
    }

    /// Unit normal of face `f` (zero for a degenerate face).
    pub fn face_normal(&self, f: usize) -> Vec3 {
        let [a, b, c] = self.triangle(f);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// Applies an affine transform to every vertex. A transform with negative determinant also
    /// flips every face so the mesh stays outward-oriented.
    pub fn transform(&mut self, m: &Mat4) {
        for v in &mut self.vertices {
            *v = m.transform_point3(*v);
        }
        if m.determinant() < 0.0 {
            for f in &mut self.faces {
                f.swap(1, 2);
            }
        }
    }

    /// A transformed copy.
    pub fn transformed(&self, m: &Mat4) -> Self {
        let mut out = self.clone();
        out.transform(m);
        out
    }

    /// Reverses the orientation of every face.
    pub fn flip(&mut self) {
        for f in &mut self.faces {
            f.swap(1, 2);
        }
    }

    /// Appends another mesh (a scene made of several shells).
    pub fn append(&mut self, other: &Mesh) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.faces.extend(other.faces.iter().map(|f| f.map(|i| i + off)));
    }

    /// The normalisation of this mesh (see [`Normalization`]).
    pub fn normalization(&self) -> Result<Normalization> {
        let b = self
            .aabb()
            .ok_or_else(|| GeometryError::invalid("mesh", "cannot normalise a mesh without vertices"))?;
        Normalization::from_aabb(&b)
    }

    /// Normalises the mesh in place and returns the transform that was applied.
    pub fn normalize(&mut self) -> Result<Normalization> {
        let n = self.normalization()?;
        for v in &mut self.vertices {
            *v = n.apply(*v);
        }
        Ok(n)
    }
}

/// The normalisation used by the whole project: the bounding box is centred at the origin and its
/// longest side scaled to 1. `normalised = (metres - center) * scale`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    /// Bounding-box centre of the original mesh (metres).
    pub center: Vec3,
    /// Scale factor: 1 / longest side of the original bounding box.
    pub scale: f32,
}

impl Normalization {
    /// The normalisation of a bounding box. Fails for a box with no extent.
    pub fn from_aabb(b: &Aabb) -> Result<Self> {
        let side = b.extent().max_element();
        if !(side.is_finite() && side > 0.0) {
            return Err(GeometryError::invalid(
                "mesh",
                format!("cannot normalise: bounding box has longest side {side}"),
            ));
        }
        Ok(Self { center: b.center(), scale: 1.0 / side })
    }

    /// Identity normalisation.
    pub const IDENTITY: Self = Self { center: Vec3::ZERO, scale: 1.0 };

    /// Metres -> normalised frame.
    #[inline]
    pub fn apply(&self, p: Vec3) -> Vec3 {
        (p - self.center) * self.scale
    }

    /// Normalised frame -> metres.
    #[inline]
    pub fn invert(&self, p: Vec3) -> Vec3 {
        p / self.scale + self.center
    }

    /// The transform as a matrix (metres -> normalised).
    pub fn matrix(&self) -> Mat4 {
        Mat4::from_scale(Vec3::splat(self.scale)) * Mat4::from_translation(-self.center)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    #[test]
    fn try_new_rejects_bad_meshes() {
        let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y];
        assert!(matches!(Mesh::try_new(v.clone(), vec![], "t"), Err(GeometryError::NoFaces { .. })));
        assert!(matches!(
            Mesh::try_new(v.clone(), vec![[0, 1, 3]], "t"),
            Err(GeometryError::IndexOutOfRange { index: 3, .. })
        ));
        let bad = vec![Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::Y];
        assert!(matches!(
            Mesh::try_new(bad, vec![[0, 1, 2]], "t"),
            Err(GeometryError::NonFiniteVertex { index: 1, .. })
        ));
        assert!(Mesh::try_new(v, vec![[0, 1, 2]], "t").is_ok());
    }

    /// Issue 19, items 1 and 3: a cube scaled to 1e30 (or 1e13) is refused with the file and
    /// the coordinate named, while one at the limit is still accepted.
    #[test]
    fn try_new_refuses_huge_coordinates() {
        let cube = primitives::cuboid(Vec3::splat(2.0));
        for scale in [1e30f32, 1e13, -2e6] {
            let v: Vec<Vec3> = cube.vertices.iter().map(|&p| p * scale).collect();
            let e = Mesh::try_new(v, cube.faces.clone(), "huge.ply").unwrap_err();
            assert!(matches!(e, GeometryError::CoordinateOutOfRange { index: 0, .. }), "{e}");
            let msg = e.to_string();
            assert!(msg.starts_with("huge.ply: vertex 0 has coordinate "), "{msg}");
            assert!(msg.contains("outside the supported range +-1e6"), "{msg}");
        }
        let v: Vec<Vec3> = cube.vertices.iter().map(|&p| p * MAX_COORDINATE).collect();
        assert!(Mesh::try_new(v, cube.faces.clone(), "t").is_ok());
    }

    #[test]
    fn box_measures_and_normalisation() {
        let mut m = primitives::cuboid(Vec3::new(0.2, 0.1, 0.05));
        m.transform(&Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0)));
        assert!((m.area() - 2.0 * (0.02 + 0.01 + 0.005)).abs() < 1e-6);
        assert!((m.signed_volume() - 0.001).abs() < 1e-8);
        let n = m.normalize().unwrap();
        assert!((n.scale - 5.0).abs() < 1e-5);
        let b = m.aabb().unwrap();
        assert!((b.extent() - Vec3::new(1.0, 0.5, 0.25)).abs().max_element() < 1e-5);
        assert!(b.center().length() < 1e-5);
        let p = Vec3::new(1.1, 2.0, 3.0);
        assert!((n.invert(n.apply(p)) - p).length() < 1e-5);
        assert!((n.matrix().transform_point3(p) - n.apply(p)).length() < 1e-5);
    }

    #[test]
    fn mirror_keeps_orientation() {
        let m = primitives::cuboid(Vec3::splat(1.0));
        let mirrored = m.transformed(&Mat4::from_scale(Vec3::new(-1.0, 1.0, 1.0)));
        assert!((mirrored.signed_volume() - 1.0).abs() < 1e-6);
    }
}
