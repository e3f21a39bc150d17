//! Triangle meshes of the hand's collision proxies (for pictures and the planner's renders).

use shapegrasp_geometry::math::{Mat4, Pose, Quat, Vec3};
use shapegrasp_geometry::mesh::Mesh;
use shapegrasp_geometry::primitives;

use crate::error::Result;
use crate::model::{Hand, Shape};

/// A mesh of one proxy in its link frame (spheres: icosphere with 2 subdivisions; capsules: a
/// 16-sided cylinder with two such spheres; boxes: 12 triangles).
pub fn shape_mesh(shape: &Shape) -> Mesh {
    match *shape {
        Shape::Sphere { center, radius } => {
            let mut m = primitives::icosphere(radius, 2);
            m.transform(&Mat4::from_translation(center));
            m
        }
        Shape::Capsule { a, b, radius } => {
            let len = (b - a).length();
            let mut m = Mesh::default();
            if len > 1e-6 {
                let mut c = primitives::cylinder(radius, len, 16);
                let rot = Quat::from_rotation_arc(Vec3::Z, (b - a) / len);
                c.transform(&Mat4::from_rotation_translation(rot, 0.5 * (a + b)));
                m.append(&c);
            }
            for e in [a, b] {
                let mut s = primitives::icosphere(radius, 2);
                s.transform(&Mat4::from_translation(e));
                m.append(&s);
            }
            m
        }
        Shape::Box { pose, half_extents } => {
            let mut m = primitives::cuboid(2.0 * half_extents);
            m.transform(&pose_matrix(&pose));
            m
        }
    }
}

/// The 4x4 matrix of a pose.
pub fn pose_matrix(p: &Pose) -> Mat4 {
    Mat4::from_rotation_translation(p.rotation, p.translation)
}

impl Hand {
    /// The hand's collision proxies as one triangle mesh in the world, at configuration `q` and
    /// palm pose `palm_pose`. Also returns, per triangle, the index of its link.
    pub fn mesh_at(&self, q: &[f32], palm_pose: &Pose) -> Result<(Mesh, Vec<u32>)> {
        let poses = self.forward(q, palm_pose)?;
        let mut mesh = Mesh::default();
        let mut link_of_face = Vec::new();
        for (l, link) in self.links.iter().enumerate() {
            let m = pose_matrix(&poses[l]);
            for s in &link.shapes {
                let sm = shape_mesh(s).transformed(&m);
                link_of_face.extend(std::iter::repeat_n(l as u32, sm.faces.len()));
                mesh.append(&sm);
            }
        }
        Ok((mesh, link_of_face))
    }
}
