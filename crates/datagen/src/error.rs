//! The error type of the dataset generator.

use std::path::PathBuf;

/// Errors of dataset generation and reading; each names the object or file and the problem.
#[derive(Debug, thiserror::Error)]
pub enum DatagenError {
    /// A file or folder operation failed.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file of the dataset is malformed.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An object cannot be turned into training data (bad mesh, open mesh, ...).
    #[error("object {object}: {message}")]
    Object {
        /// The object id.
        object: String,
        /// What is wrong.
        message: String,
    },
    /// A bad argument.
    #[error("{context}: {message}")]
    Invalid {
        /// What was checked.
        context: String,
        /// What is wrong.
        message: String,
    },
    /// From the geometry core.
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
    /// From the sensor crate.
    #[error(transparent)]
    Sensor(#[from] shapegrasp_sensor::SensorError),
    /// From the object library.
    #[error(transparent)]
    Objects(#[from] shapegrasp_objects::ObjectsError),
}

impl DatagenError {
    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }

    /// A malformed file.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Format { path: path.into(), message: message.into() }
    }

    /// An object that cannot be processed.
    pub fn object(object: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Object { object: object.into(), message: message.into() }
    }
}

/// Result with [`DatagenError`].
pub type Result<T> = std::result::Result<T, DatagenError>;
