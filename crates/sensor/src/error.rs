//! Error type of the sensor crate.

use std::path::PathBuf;

/// Result alias of the sensor crate.
pub type Result<T, E = SensorError> = std::result::Result<T, E>;

/// Everything that can go wrong with cameras, depth images, rendering and point clouds.
///
/// Variants about a file carry its path, so the message alone names the file and the problem.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SensorError {
    /// A file could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error (in the message, not chained as a source, so that the CLI's
        /// one-line message does not repeat it).
        error: std::io::Error,
    },
    /// A camera file is malformed: a field is missing or has a bad value.
    #[error("{path}: camera field `{field}`: {message}")]
    CameraField {
        /// The camera file (or a description of the source).
        path: PathBuf,
        /// The offending field.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A file does not follow its format (JSON syntax, PNG or .npy contents).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A depth image does not fit the camera, or holds bad values.
    #[error("{context}: {message}")]
    InvalidInput {
        /// What the input was (a file, an argument).
        context: String,
        /// What is wrong.
        message: String,
    },
    /// A pipeline step found nothing to work with (no valid pixels, nothing above the table).
    #[error("{context}: {message}")]
    Empty {
        /// Which step or file.
        context: String,
        /// What was empty and why.
        message: String,
    },
    /// An error of the geometry core (mesh I/O, BVH construction, atomic writes).
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
}

impl SensorError {
    /// A [`SensorError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }

    /// A [`SensorError::Format`] for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Format { path: path.into(), message: message.into() }
    }

    /// A [`SensorError::InvalidInput`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidInput { context: context.into(), message: message.into() }
    }

    /// A [`SensorError::Empty`].
    pub fn empty(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Empty { context: context.into(), message: message.into() }
    }
}
