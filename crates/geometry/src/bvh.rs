//! Ray casts, closest points and distances against a mesh, through parry3d's BVH.

use parry3d::query::{PointQuery, Ray, RayCast};
use parry3d::shape::{FeatureId, TriMesh, TriMeshFlags};

use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::Mesh;

/// A ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// Distance along the ray (in units of the direction's length).
    pub t: f32,
    /// Geometric normal of the hit triangle, facing the ray origin's side as parry reports it.
    pub normal: Vec3,
    /// Index of the hit triangle.
    pub face: u32,
}

/// The closest surface point to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The point on the surface.
    pub point: Vec3,
    /// Distance to it.
    pub distance: f32,
    /// Index of the triangle it lies on, when parry reports it.
    pub face: Option<u32>,
}

/// A bounding-volume hierarchy over a mesh's triangles (parry3d's `TriMesh`).
pub struct Bvh {
    trimesh: TriMesh,
}

impl Bvh {
    /// Builds the hierarchy. Fails for a mesh parry cannot take (no triangles).
    pub fn new(mesh: &Mesh) -> Result<Self> {
        let trimesh = TriMesh::with_flags(mesh.vertices.clone(), mesh.faces.clone(), TriMeshFlags::empty())
            .map_err(|e| GeometryError::invalid("mesh", format!("cannot build BVH: {e}")))?;
        Ok(Self { trimesh })
    }

    /// The underlying parry3d shape (for queries not wrapped here).
    pub fn trimesh(&self) -> &TriMesh {
        &self.trimesh
    }

    /// First hit of the ray `origin + t * dir`, `0 <= t <= max_t`, on either side of a triangle.
    pub fn cast_ray(&self, origin: Vec3, dir: Vec3, max_t: f32) -> Option<RayHit> {
        let ray = Ray::new(origin, dir);
        self.trimesh.cast_local_ray_and_get_normal(&ray, max_t, false).map(|hit| RayHit {
            t: hit.time_of_impact,
            normal: hit.normal,
            face: match hit.feature {
                FeatureId::Face(f) => f % self.trimesh.indices().len() as u32,
                _ => u32::MAX,
            },
        })
    }

    /// The closest point on the surface to `p`.
    pub fn closest_point(&self, p: Vec3) -> ClosestPoint {
        let (proj, feature) = self.trimesh.project_local_point_and_get_feature(p);
        let face = match feature {
            FeatureId::Face(f) => Some(f % self.trimesh.indices().len() as u32),
            _ => None,
        };
        ClosestPoint { point: proj.point, distance: (proj.point - p).length(), face }
    }

    /// Unsigned distance from `p` to the surface.
    pub fn distance(&self, p: Vec3) -> f32 {
        self.closest_point(p).distance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives;

    #[test]
    fn box_ray_and_distance() {
        let bvh = Bvh::new(&primitives::cuboid(Vec3::splat(1.0))).unwrap();
        let hit = bvh.cast_ray(Vec3::new(0.1, 0.2, 5.0), Vec3::NEG_Z, 100.0).unwrap();
        assert!((hit.t - 4.5).abs() < 1e-5);
        assert!((hit.normal - Vec3::Z).length() < 1e-5);
        assert!(bvh.cast_ray(Vec3::new(2.0, 0.0, 5.0), Vec3::NEG_Z, 100.0).is_none());
        assert!((bvh.distance(Vec3::new(0.0, 0.0, 2.0)) - 1.5).abs() < 1e-5);
        // From inside, the closest point is on the surface too (the mesh is not solid here).
        assert!((bvh.distance(Vec3::new(0.0, 0.0, 0.3)) - 0.2).abs() < 1e-5);
    }
}
