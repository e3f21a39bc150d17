//! Mass properties of the grasped object, as the wrench computation needs them.

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{DVec3, to_f64};

use crate::error::{PlannerError, Result};

/// Mass properties of an object of uniform density (mesh frame, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProperties {
    /// Centre of mass (m). Torques are taken about it.
    pub center_of_mass: DVec3,
    /// Enclosed volume (m^3); 0 when the mesh is not closed and the surface centroid was used.
    pub volume: f64,
    /// Largest distance from the centre of mass to the surface (m): GraspIt's `maxRadius`, which
    /// torques are divided by so that forces and torques are comparable.
    pub radius: f64,
}

impl MassProperties {
    /// The mass properties of a mesh. The centre of mass of a closed, outward-oriented mesh
    /// follows from the divergence theorem (signed tetrahedra from the bounding-box centre); when
    /// the enclosed volume is not positive (an open or inverted mesh) the area-weighted surface
    /// centroid is used instead and `volume` is 0. `source` names the mesh for error messages.
    pub fn of_mesh(mesh: &Mesh, source: &str) -> Result<Self> {
        let bounds = mesh.aabb().ok_or_else(|| PlannerError::invalid(source, "mesh has no vertices"))?;
        if mesh.faces.is_empty() {
            return Err(PlannerError::invalid(source, "mesh has no faces"));
        }
        if mesh.vertices.iter().any(|v| !v.is_finite()) {
            return Err(PlannerError::invalid(source, "mesh has a non-finite vertex"));
        }
        let origin = to_f64(bounds.center());
        let corner = to_f64(bounds.min) - origin;
        let (mut volume, mut moment, mut corner_volume) = (0.0, DVec3::ZERO, 0.0);
        let (mut area, mut area_moment) = (0.0, DVec3::ZERO);
        for f in 0..mesh.faces.len() {
            let [a, b, c] = mesh.triangle(f).map(|v| to_f64(v) - origin);
            let v = a.dot(b.cross(c)) / 6.0;
            volume += v;
            corner_volume += (a - corner).dot((b - corner).cross(c - corner)) / 6.0;
            moment += v * (a + b + c) / 4.0;
            let s = 0.5 * (b - a).cross(c - a).length();
            area += s;
            area_moment += s * (a + b + c) / 3.0;
        }
        let box_volume = to_f64(bounds.extent()).element_product();
        // The divergence theorem gives the same volume from any origin only for a closed surface:
        // a mesh whose volume changes (by > 1 %) when taken from a box corner is open.
        let closed = (volume - corner_volume).abs() <= 1e-2 * volume.abs();
        let (center, volume) = if closed && volume > 1e-6 * box_volume.max(f64::MIN_POSITIVE) {
            (origin + moment / volume, volume)
        } else if area > 0.0 {
            tracing::warn!(source, "mesh encloses no positive volume: using the surface centroid");
            (origin + area_moment / area, 0.0)
        } else {
            return Err(PlannerError::invalid(source, "mesh has zero area"));
        };
        let radius = mesh.vertices.iter().map(|&v| (to_f64(v) - center).length()).fold(0.0, f64::max);
        if radius <= 0.0 {
            return Err(PlannerError::invalid(source, "mesh has no extent"));
        }
        Ok(Self { center_of_mass: center, volume, radius })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::math::{Mat4, Vec3};
    use shapegrasp_geometry::primitives;

    #[test]
    fn box_and_sphere() {
        let mut m = primitives::cuboid(Vec3::new(0.2, 0.1, 0.04));
        m.transform(&Mat4::from_translation(Vec3::new(0.5, -0.3, 0.1)));
        let p = MassProperties::of_mesh(&m, "box").unwrap();
        assert!((p.center_of_mass - DVec3::new(0.5, -0.3, 0.1)).length() < 1e-7);
        assert!((p.volume - 0.2 * 0.1 * 0.04).abs() < 1e-9);
        let half_diag = (0.1f64 * 0.1 + 0.05 * 0.05 + 0.02 * 0.02).sqrt();
        assert!((p.radius - half_diag).abs() < 1e-6);
        let s = primitives::icosphere(0.05, 3);
        let p = MassProperties::of_mesh(&s, "sphere").unwrap();
        assert!(p.center_of_mass.length() < 1e-7);
        assert!((p.radius - 0.05).abs() < 1e-6);
    }

    #[test]
    fn centre_of_mass_is_not_the_box_centre() {
        // A tetrahedron's centroid is the mean of its corners, not its bounding-box centre.
        let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
        let m = Mesh { vertices: v, faces: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]] };
        let p = MassProperties::of_mesh(&m, "tet").unwrap();
        assert!((p.center_of_mass - DVec3::splat(0.25)).length() < 1e-7);
        assert!((p.volume - 1.0 / 6.0).abs() < 1e-7);
    }

    #[test]
    fn open_mesh_uses_surface_centroid_and_bad_input_errors() {
        let mut m = primitives::cuboid(Vec3::splat(1.0));
        m.faces.truncate(2); // only the -z face
        let p = MassProperties::of_mesh(&m, "open").unwrap();
        assert_eq!(p.volume, 0.0);
        assert!((p.center_of_mass - DVec3::new(0.0, 0.0, -0.5)).length() < 1e-7);
        let mut bad = primitives::cuboid(Vec3::splat(1.0));
        bad.vertices[0].x = f32::NAN;
        let err = MassProperties::of_mesh(&bad, "broken.ply").unwrap_err().to_string();
        assert!(err.contains("broken.ply"), "{err}");
        assert!(MassProperties::of_mesh(&Mesh::default(), "empty").is_err());
    }
}
