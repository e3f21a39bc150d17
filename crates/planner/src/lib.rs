//! Grasp quality and the analytical grasp planner of shapegrasp.
//!
//! - [`hull`]: convex hulls in `D` dimensions (quickhull), for the 6-D grasp wrench space.
//! - [`quality`]: contact wrenches with linearised Coulomb friction cones and the Ferrari-Canny
//!   epsilon metric and hull volume, as GraspIt computes them.
//! - [`object`]: mass properties of a closed mesh (centre of mass, radius) that the wrenches use.
//! - [`plan`]: the planner (annealing over palm poses, finger closing via `shapegrasp-hand`,
//!   pose-uncertainty devaluation).
//! - [`verify`]: verification of proposed grasps (e.g. the grasp network's): penetration,
//!   fingers closed from the proposed pose, epsilon, robustness; screening of a pool.
//! - [`mod@format`]: the grasp JSON format (docs/GRASPS.md).
//! - [`grip`]: how firmly a grasp grips (its `squeeze`), from the object's estimated mass.
//!
//! Units are metres and newtons (forces are unit-normal-force primitives); frames are the
//! object's mesh frame unless a function says otherwise.
#![warn(missing_docs)]

pub mod error;
pub mod format;
pub mod grip;
pub mod hull;
pub mod object;
pub mod plan;
pub mod quality;
pub mod verify;

pub use error::{PlannerError, Result};
pub use plan::{ObjectPlan, PlanParams, plan_object};
