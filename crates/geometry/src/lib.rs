//! Geometry core of shapegrasp.
//!
//! Everything else in the pipeline (sensor simulation, training data, the completion network, the
//! grasp planner, evaluation) stands on this crate:
//!
//! - [`math`]: the one import point for vector types (glam, as parry3d uses it).
//! - [`mesh`]: the indexed triangle [`Mesh`], its measures and the normalisation used project-wide.
//! - [`primitives`]: analytic meshes (box, sphere) for tests and scenes.
//! - [`bvh`]: ray casts, closest points and distances through parry3d's BVH.
//! - [`occupancy`]: inside/outside labels by the fast generalized winding number.
//! - [`queries`]: labelled query points for training and evaluation (Algorithm 1).
//! - [`mc`]: marching cubes (dense grid -> watertight, outward-oriented mesh).
//! - [`mise`]: multi-resolution iso-surface extraction of implicit functions (ONet MISE).
//! - [`metrics`]: shape metrics (volumetric IoU/F1, Chamfer-L1, F-score, normal consistency).
//! - [`io`]: mesh loading/saving (PLY, OBJ, STL, OFF), `.npy`/`.npz` arrays, and the atomic
//!   file writing shared by every crate that writes outputs.
//! - [`topology`]: watertightness, boundary edges, connected components.
//! - [`sample`]: seeded area-weighted surface sampling.
//! - [`queries`]: labelled query points for training and evaluation (Algorithm 1).
//!
//! Units are metres unless a function says "normalised frame" (bounding box centred at the origin,
//! longest side 1; see [`mesh::Normalization`]).
#![warn(missing_docs)]

pub mod bvh;
pub mod error;
pub mod io;
pub mod math;
pub mod mc;
pub mod mesh;
pub mod metrics;
pub mod mise;
pub mod nn;
pub mod occupancy;
pub mod primitives;
pub mod queries;
pub mod rng;
pub mod sample;
pub mod topology;

pub use bvh::Bvh;
pub use error::{GeometryError, Result};
pub use mesh::{Aabb, Mesh, Normalization};
pub use occupancy::Occupancy;
