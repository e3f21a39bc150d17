//! One home for the math types of the project.
//!
//! shapegrasp uses glam (the types parry3d 0.31 is built on). Other crates import vectors from
//! here, never from glam or parry3d directly, so a change of backend is a change of one file.

pub use glam::{DMat3, DMat4, DQuat, DVec3, Mat3, Mat4, Quat, Vec2, Vec3, Vec4};

/// A rigid transform (rotation then translation), as parry3d represents poses.
pub type Pose = parry3d::math::Pose;

/// Converts a single-precision vector to double precision.
#[inline]
pub fn to_f64(v: Vec3) -> DVec3 {
    DVec3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// Converts a double-precision vector to single precision.
#[inline]
pub fn to_f32(v: DVec3) -> Vec3 {
    Vec3::new(v.x as f32, v.y as f32, v.z as f32)
}
