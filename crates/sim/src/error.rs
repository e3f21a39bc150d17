//! Errors of the simulator.

use std::path::PathBuf;

/// What can go wrong before a simulation runs (a trial that blows up is an outcome,
/// [`crate::Outcome::SimError`], not an error).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("simulation settings: {0}")]
    Params(String),
    /// The object mesh cannot be simulated.
    #[error("object {name}: {message}")]
    Object {
        /// The mesh's name (file) for messages.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A grasp cannot be executed with this hand.
    #[error("grasp {index}: {message}")]
    Grasp {
        /// Index of the grasp in its file.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// The hand cannot be built as bodies and joints.
    #[error("hand {name}: {message}")]
    Hand {
        /// The hand's name.
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, SimError>;
