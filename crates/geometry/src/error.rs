//! Error type of the geometry crate.

use std::path::PathBuf;

/// Result alias of the geometry crate.
pub type Result<T, E = GeometryError> = std::result::Result<T, E>;

/// Everything that can go wrong reading, writing or processing geometry.
///
/// Variants that concern a file carry its path, so that the message alone tells the user which
/// file is broken and how.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GeometryError {
    /// The file could not be opened, read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The file's contents do not follow its format.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong, with a line or byte position where known.
        message: String,
    },
    /// The file's extension names no supported format.
    #[error("{path}: unsupported format (expected one of {expected})")]
    UnsupportedFormat {
        /// The file.
        path: PathBuf,
        /// The supported extensions.
        expected: &'static str,
    },
    /// A mesh has no (non-degenerate) faces.
    #[error("{path}: mesh has no faces")]
    NoFaces {
        /// The file, or a description of the source.
        path: PathBuf,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("{path}: vertex {index} has a non-finite coordinate")]
    NonFiniteVertex {
        /// The file.
        path: PathBuf,
        /// Index of the vertex.
        index: usize,
    },
    /// A vertex coordinate lies outside `+-`[`crate::mesh::MAX_COORDINATE`].
    #[error(
        "{path}: vertex {index} has coordinate {value:e}, outside the supported range +-{max:e} (metres); rescale the mesh"
    )]
    CoordinateOutOfRange {
        /// The file.
        path: PathBuf,
        /// Index of the vertex.
        index: usize,
        /// The offending coordinate.
        value: f32,
        /// The limit, [`crate::mesh::MAX_COORDINATE`].
        max: f32,
    },
    /// A face refers to a vertex that does not exist.
    #[error("{path}: face {face} refers to vertex {index}, but there are only {vertex_count} vertices")]
    IndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// Index of the face.
        face: usize,
        /// The offending vertex index.
        index: i64,
        /// Number of vertices in the mesh.
        vertex_count: usize,
    },
    /// An input array or argument is malformed (wrong shape, non-finite values, bad bounds).
    #[error("{context}: {message}")]
    InvalidInput {
        /// What the input was (a file, an argument name).
        context: String,
        /// What is wrong with it.
        message: String,
    },
}

impl GeometryError {
    /// An [`GeometryError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }

    /// A [`GeometryError::Parse`] for `path`.
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self::Parse { path: path.into(), message: message.into() }
    }

    /// An [`GeometryError::InvalidInput`].
    pub fn invalid(context: impl Into<String>, message: impl Into<String>) -> Self {
        Self::InvalidInput { context: context.into(), message: message.into() }
    }
}
