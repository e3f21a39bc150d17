//! Hand models for shapegrasp: URDF hands with a sidecar JSON, forward kinematics, collision of
//! the hand's links against an object mesh and a table plane, and GraspIt-style finger closing.
//!
//! - [`model`]: [`Hand`] loaded from URDF (+ `hand.json`): links, joints (revolute, prismatic,
//!   fixed, mimic), collision proxies ([`Shape`]: sphere, capsule, box; URDF cylinders become
//!   capsules, meshes an enclosing capsule), contact points, fingers, palm frame, approach axis,
//!   pre-grasp posture.
//! - [`kinematics`]: [`Hand::forward`], [`Hand::forward_into`] (allocation-free) and
//!   [`Hand::forward_batch`] (rayon).
//! - [`collision`]: [`Object`] (mesh + BVH + distance grid), [`Scene`] (object pose, table
//!   height), signed gaps and penetration depth.
//! - [`grid`]: [`DistanceGrid`], the conservative signed-distance grid that serves as the broad
//!   phase: provable bounds, exact queries only near the surface.
//! - [`closing`]: [`Hand::close`]: back off along the approach axis, close the fingers, return
//!   joint angles and [`Contact`]s; [`Hand::close_mode`] with a [`ClosingMode`] (fixed joint
//!   velocity ratios, or level: fingertips at constant height, e.g. along a table).
//! - [`mesh`]: the hand as a triangle mesh at a configuration; [`render`]: PNG pictures.
//!
//! Units: metres and radians. Frames: world (z up, the table is `z = table_z`), each link's URDF
//! frame, the palm frame (grasp poses are its pose in the world), the object frame.
//!
//! ```no_run
//! use shapegrasp_hand::{CloseParams, Hand, Object, Scene};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let hand = Hand::load(std::path::Path::new("hands/dlr_hand2"))?;
//! let sphere = shapegrasp_geometry::primitives::icosphere(0.04, 4);
//! let object = Object::new(&sphere)?;
//! let scene = Scene::new(&object).with_table(-0.04);
//! let palm = hand.pose_facing(shapegrasp_geometry::math::Vec3::ZERO, shapegrasp_geometry::math::Vec3::NEG_Z, 0.0, 0.12);
//! if let Some(g) = hand.close_pregrasp(&scene, &palm, &CloseParams::default())? {
//!     println!("{} contacts, joints {:?}", g.contacts.len(), hand.joint_map(&g.q));
//! }
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod closing;
pub mod collision;
pub mod distance;
pub mod error;
pub mod grid;
pub mod kinematics;
pub mod mesh;
pub mod model;
pub mod render;

pub use closing::{CloseParams, ClosedGrasp, Contact};
pub use collision::{Object, Penetration, Proximity, Scene};
pub use error::{HandError, Result};
pub use grid::{Bound, DistanceGrid};
pub use model::{
    ClosingMode, ContactPoint, Dof, Drive, Finger, Hand, Joint, JointKind, Link, Posture, Shape,
};
