//! Error type of the planner crate.

use std::path::PathBuf;

/// Result alias of the planner crate.
pub type Result<T, E = PlannerError> = std::result::Result<T, E>;

/// Everything that can go wrong scoring or planning grasps.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlannerError {
    /// An input value is malformed (NaN, zero normal, bad parameter); `context` names it.
    #[error("{context}: {message}")]
    InvalidInput {
        /// What the input was (a file, an argument, a contact).
        context: String,
        /// What is wrong with it.
        message: String,
    },
    /// The wrench-space hull failed.
    #[error(transparent)]
    Hull(#[from] crate::hull::HullError),
    /// A geometry operation (mesh, BVH, file) failed.
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

impl PlannerError {
    /// A [`PlannerError::InvalidInput`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidInput { context: context.into(), message: message.into() }
    }
}
