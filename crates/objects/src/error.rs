//! Error type of the objects crate.

use std::path::PathBuf;

/// Result alias of the objects crate.
pub type Result<T, E = ObjectsError> = std::result::Result<T, E>;

/// Everything that can go wrong making objects or reading mesh collections.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ObjectsError {
    /// A geometry-core error (meshing, file I/O).
    #[error(transparent)]
    Geometry(#[from] shapegrasp_geometry::GeometryError),
    /// A file or folder could not be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A URDF could not be read or names no usable mesh scale.
    #[error("{path}: {message}")]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The folder holds the YCB test objects, which must never be used for training.
    #[error(
        "{path}: this is the YCB test set (ycb_16k_ply); it is for evaluation only and must not be used for training (pass the evaluation override to read it anyway)"
    )]
    TestSetRefused {
        /// The refused folder.
        path: PathBuf,
    },
    /// A collection folder holds no meshes.
    #[error(
        "{path}: no meshes found (expected ShapeNet synset/model/model.obj, NNN/NNN.urdf, or category sub-folders of .obj/.ply/.stl/.off files)"
    )]
    EmptyCollection {
        /// The folder.
        path: PathBuf,
    },
    /// An unknown category name.
    #[error("unknown object category '{name}' (known: {known})")]
    UnknownCategory {
        /// The name given.
        name: String,
        /// The known names, comma-separated.
        known: String,
    },
    /// A shape or argument that cannot be processed.
    #[error("{0}")]
    Invalid(String),
}

impl ObjectsError {
    /// An [`ObjectsError::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), error: source }
    }
}
