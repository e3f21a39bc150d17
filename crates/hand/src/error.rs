//! Error type of the hand crate.

use std::path::PathBuf;

/// Result alias of the hand crate.
pub type Result<T, E = HandError> = std::result::Result<T, E>;

/// Everything that can go wrong loading a hand or using it.
///
/// Variants about a file carry its path and, where it applies, the URDF or JSON element, so the
/// message alone says which file is broken and where.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandError {
    /// A file could not be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The URDF is not valid XML / URDF as urdf-rs parses it.
    #[error("{path}: cannot parse URDF: {message}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// The sidecar JSON is malformed.
    #[error("{path}: cannot parse hand sidecar JSON: {message}")]
    Sidecar {
        /// The JSON file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// One element of the URDF or sidecar is inconsistent (unknown link, bad number, cycle ...).
    #[error("{path}: {element}: {message}")]
    Element {
        /// The URDF or sidecar file.
        path: PathBuf,
        /// The element, e.g. `joint "index_j1"` or `fingers[2]`.
        element: String,
        /// What is wrong with it.
        message: String,
    },
    /// A call got a bad argument (wrong configuration length, NaN, empty mesh).
    #[error("{context}: {message}")]
    InvalidInput {
        /// The argument.
        context: String,
        /// What is wrong with it.
        message: String,
    },
    /// An error from the geometry crate (mesh loading, writing a picture).
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
}

impl HandError {
    /// A [`HandError::Element`].
    pub fn element(path: impl Into<PathBuf>, element: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Element { path: path.into(), element: element.into(), message: message.into() }
    }

    /// A [`HandError::InvalidInput`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidInput { context: context.into(), message: message.into() }
    }
}
