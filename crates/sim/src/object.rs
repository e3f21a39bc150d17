//! The object as a rigid body: a convex collision shape (one hull, or a convex decomposition
//! when the mesh does not fill its hull), mass and inertia from the mesh itself.

use parry3d::mass_properties::MassProperties;
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::VHACDParameters;
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;

use crate::error::{Result, SimError};
use crate::params::SimParams;

/// A mesh ready to be simulated, built once and shared by every trial on it (the collision
/// shape is reference-counted, so cloning a `SimObject` is cheap).
#[derive(Clone)]
pub struct SimObject {
    /// Name for messages (usually the mesh file).
    pub name: String,
    /// The collision shape in the mesh frame: a convex hull, or a compound of convex pieces.
    pub shape: SharedShape,
    /// Number of convex pieces of `shape`.
    pub pieces: usize,
    /// Volume of the mesh (m^3).
    pub volume: f64,
    /// Volume of the mesh over the volume of its convex hull (1 for a convex object).
    pub fill: f64,
    /// Mass properties in the mesh frame (mass from the density, clipped; inertia of the
    /// solid mesh at that mass).
    pub mass: MassProperties,
    /// Lowest point of the mesh (world z of the table it stands on).
    pub bottom: f32,
}

/// A mesh whose volume is at least this share of its hull's is simulated as the hull: one
/// convex piece is exact for boxes, cans and balls, and several times cheaper than the pieces
/// of a decomposition.
pub const SINGLE_HULL_FILL: f64 = 0.9;

/// The convex hull of points that are already a hull's vertices, snapped to a 10 um grid and
/// deduplicated. Why: parry's polyhedron construction fails on some large, nearly coplanar
/// point sets (a marching-cubes cone of 97,604 vertices, whose flat discs hold thousands of
/// points within float rounding of one plane), while the hull of the hull's own vertices,
/// with near-duplicates merged, builds; 10 um is far below the simulator's contact tolerance.
fn robust_hull(hull_vertices: &[shapegrasp_geometry::math::Vec3]) -> Option<SharedShape> {
    const SNAP: f32 = 1e-5;
    let mut cells: Vec<[i64; 3]> =
        hull_vertices.iter().map(|p| (*p / SNAP).round().as_i64vec3().to_array()).collect();
    cells.sort_unstable();
    cells.dedup();
    let points: Vec<_> = cells
        .iter()
        .map(|c| shapegrasp_geometry::math::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) * SNAP)
        .collect();
    tracing::debug!(points = points.len(), "convex hull retried on the snapped hull vertices");
    SharedShape::convex_hull(&points)
}

impl SimObject {
    /// Prepares `mesh` (world frame, metres, closed and outward-oriented) with the density and
    /// mass limits of `params`. `name` is used in messages.
    pub fn new(mesh: &Mesh, name: &str, params: &SimParams) -> Result<Self> {
        let bad = |message: String| SimError::Object { name: name.to_string(), message };
        if mesh.faces.is_empty() {
            return Err(bad("the mesh has no triangles".into()));
        }
        if !mesh.vertices.iter().all(|v| v.is_finite()) {
            return Err(bad("the mesh has a non-finite vertex".into()));
        }
        let aabb = mesh.aabb().ok_or_else(|| bad("the mesh has no vertices".into()))?;
        let extent = aabb.extent().max_element();
        if !(1e-3..=2.0).contains(&extent) {
            return Err(bad(format!(
                "its largest side is {extent} m; objects of 1 mm to 2 m can be simulated"
            )));
        }
        let volume = mesh.signed_volume();
        if volume.is_nan() || volume <= 0.0 {
            return Err(bad(format!(
                "its signed volume is {volume:e} m^3: the mesh must be closed with outward faces"
            )));
        }
        let (hull_v, hull_i) = parry3d::transformation::convex_hull(&mesh.vertices);
        let hull = Mesh { vertices: hull_v, faces: hull_i };
        let hull_volume = hull.signed_volume();
        let fill = if hull_volume > 0.0 { (volume / hull_volume).min(1.0) } else { 1.0 };
        let shape = if fill >= SINGLE_HULL_FILL {
            SharedShape::convex_hull(&mesh.vertices)
                .or_else(|| robust_hull(&hull.vertices))
                .ok_or_else(|| bad("its convex hull is degenerate".into()))?
        } else {
            // Resolution 64 voxels along the longest side (parry's default) resolves a mug's
            // handle and a bowl's wall of a few millimetres on YCB-sized objects.
            let vp = VHACDParameters { resolution: 64, concavity: 0.01, ..VHACDParameters::default() };
            SharedShape::convex_decomposition_with_params(&mesh.vertices, &mesh.faces, &vp)
        };
        let pieces = shape.as_compound().map_or(1, |c| c.shapes().len());
        if pieces == 0 {
            return Err(bad("its convex decomposition is empty".into()));
        }
        // The solid mesh's own inertia at unit density, rescaled to the clipped mass: the hull
        // pieces only collide, they do not decide how the object swings.
        let mut mass = MassProperties::from_trimesh(1.0, &mesh.vertices, &mesh.faces);
        let m = (volume as f32 * params.density).clamp(params.min_mass, params.max_mass);
        if !(mass.mass() > 0.0 && mass.local_com.is_finite()) {
            return Err(bad("its mass properties are degenerate".into()));
        }
        mass.set_mass(m, true);
        Ok(Self { name: name.to_string(), shape, pieces, volume, fill, mass, bottom: aabb.min.z })
    }

    /// The centre of mass in the mesh frame.
    pub fn center_of_mass(&self) -> Vec3 {
        self.mass.local_com
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::primitives;

    #[test]
    fn a_cone_whose_hull_parry_cannot_build_at_once_is_simulated_as_its_hull() {
        // Object 723 of `data make --procedural 1000 --seed 15`: a truncated cone whose mesh
        // kept its 195,204 marching-cubes triangles (its decimation failed then; it no longer
        // does, so the undecimated mesh is asked for here); parry's hull of its 97,604 vertices
        // fails, so making that object failed.
        use shapegrasp_objects::{Category, MeshOptions, generate, object_seed};
        let raw = MeshOptions { target_triangles: 0, ..MeshOptions::default() };
        let g = generate(Category::Cone, object_seed(15, 723), &raw).unwrap();
        assert!(SharedShape::convex_hull(&g.mesh.vertices).is_none(), "parry builds this hull now");
        assert!(g.mesh.faces.len() > 100_000, "{}", g.mesh.faces.len());
        let o = SimObject::new(&g.mesh, "cone_000723", &SimParams::default()).unwrap();
        assert_eq!(o.pieces, 1);
        // Its volume is the frustum's, pi h / 3 (R^2 + R r + r^2), within the meshing error.
        let p = &g.spec.params;
        let (r0, r1, h) = (p["base_radius"], p["top_radius"], p["height"]);
        let v = std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1);
        assert!((o.volume - v).abs() < 0.01 * v, "{} vs {v}", o.volume);
        // The hull it collides with is the cone's: its support along +z is the top, along x the base.
        use parry3d::shape::SupportMap;
        let hull = o.shape.as_convex_polyhedron().unwrap();
        let (top, side) = (hull.local_support_point(Vec3::Z), hull.local_support_point(Vec3::X));
        assert!((top.z - g.mesh.aabb().unwrap().max.z).abs() < 1e-4, "{top}");
        assert!((side.x as f64 - r0).abs() < 2e-3, "{side} vs {r0}");
    }

    #[test]
    fn box_mass_and_inertia_are_analytic() {
        // 10 x 6 x 4 cm at 500 kg/m^3: 0.12 kg, I_xx = m (b^2 + c^2) / 12.
        let size = Vec3::new(0.10, 0.06, 0.04);
        let mesh = primitives::cuboid(size);
        let o = SimObject::new(&mesh, "box", &SimParams::default()).unwrap();
        let m = 0.10 * 0.06 * 0.04 * 500.0;
        assert!((o.mass.mass() - m).abs() < 1e-6, "{}", o.mass.mass());
        assert_eq!(o.pieces, 1);
        assert!((o.fill - 1.0).abs() < 1e-6);
        let i = o.mass.reconstruct_inertia_matrix();
        let want = [
            m * (0.06f32.powi(2) + 0.04f32.powi(2)) / 12.0,
            m * (0.10f32.powi(2) + 0.04f32.powi(2)) / 12.0,
            m * (0.10f32.powi(2) + 0.06f32.powi(2)) / 12.0,
        ];
        for (k, w) in want.iter().enumerate() {
            let got = i.col(k)[k];
            assert!((got - w).abs() < 1e-3 * w, "axis {k}: {got} vs {w}");
        }
        assert!(o.center_of_mass().length() < 1e-6);
    }

    #[test]
    fn mass_is_clipped_and_bad_meshes_are_named() {
        // A 30 cm cube would weigh 13.5 kg: clipped to 0.5 kg.
        let big = primitives::cuboid(Vec3::splat(0.3));
        let o = SimObject::new(&big, "big", &SimParams::default()).unwrap();
        assert!((o.mass.mass() - 0.5).abs() < 1e-6);
        let mut inside_out = primitives::cuboid(Vec3::splat(0.05));
        inside_out.flip();
        let e = SimObject::new(&inside_out, "flipped.ply", &SimParams::default()).err().unwrap();
        assert!(e.to_string().contains("flipped.ply") && e.to_string().contains("outward"), "{e}");
        let huge = primitives::cuboid(Vec3::splat(5.0));
        assert!(SimObject::new(&huge, "huge", &SimParams::default()).is_err());
        let empty = Mesh { vertices: vec![], faces: vec![] };
        assert!(SimObject::new(&empty, "empty", &SimParams::default()).is_err());
    }
}
