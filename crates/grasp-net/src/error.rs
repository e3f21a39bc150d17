//! The error type of the grasp-net crate.

use std::path::PathBuf;

use shapegrasp_completion::CompletionError;

/// Errors of data reading, model construction, training and inference.
#[derive(Debug, thiserror::Error)]
pub enum GraspNetError {
    /// A file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file exists but its content is unusable (malformed JSON, wrong array shape, NaN, ...).
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A configuration is inconsistent.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Bad input (empty or non-finite grid, wrong sizes, no training examples).
    #[error("invalid input: {0}")]
    Input(String),
    /// An error of the shared weight / JSON store (names the file).
    #[error(transparent)]
    Store(#[from] CompletionError),
    /// An error of the geometry core (npz reading, atomic writes; names the file).
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, GraspNetError>;

impl GraspNetError {
    /// A [`GraspNetError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }

    /// A [`GraspNetError::Corrupt`] for `path`.
    pub fn corrupt(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::Corrupt { path: path.into(), message: message.to_string() }
    }
}
