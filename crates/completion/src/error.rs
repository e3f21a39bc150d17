//! The error type of the completion crate.

use std::path::PathBuf;

/// Errors of model construction, training, checkpointing and inference.
#[derive(Debug, thiserror::Error)]
pub enum CompletionError {
    /// A file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file exists but its content is unusable (malformed JSON, corrupt weights, ...).
    #[error("{path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
    /// A required file of a model or run directory is missing.
    #[error("{path}: missing ({what})")]
    Missing {
        /// The file that should exist.
        path: PathBuf,
        /// What the file is for.
        what: String,
    },
    /// A configuration is inconsistent.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Bad input data (empty cloud, non-finite coordinates, wrong sizes).
    #[error("invalid input: {0}")]
    Input(String),
    /// An error of the geometry core (atomic writes).
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
}

/// The result type of this crate.
pub type Result<T> = std::result::Result<T, CompletionError>;

impl CompletionError {
    /// An [`CompletionError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }

    /// A [`CompletionError::Corrupt`] for `path`.
    pub fn corrupt(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Self::Corrupt { path: path.into(), message: message.to_string() }
    }
}
