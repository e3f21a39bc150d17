//! The facade's error type: every stage crate's error, bad options, and context added on the
//! way up (which file, which object, which view), so that one line says what failed where.

use std::fmt::Display;

use shapegrasp_completion::CompletionError;
use shapegrasp_datagen::DatagenError;
use shapegrasp_geometry::GeometryError;
use shapegrasp_grasp_net::GraspNetError;
use shapegrasp_hand::HandError;
use shapegrasp_objects::ObjectsError;
use shapegrasp_planner::PlannerError;
use shapegrasp_sensor::SensorError;

/// Result alias of the facade.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the pipeline, the evaluations and the data adapters.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option or an input is unusable (a resolution below 8, an empty completion where
    /// grasps must be verified); the message names it and says what is wrong.
    #[error("{0}")]
    Invalid(String),
    /// A model or hand was found nowhere; `looked` lists every place tried, in order.
    #[error("{what} not found; looked in: {}", looked.join(", "))]
    NotFound {
        /// What was looked for (e.g. `completion model "completion-cpu"`).
        what: String,
        /// The places tried.
        looked: Vec<String>,
    },
    /// An error with what was being done when it happened. (The field is not named `source`:
    /// its message is already part of this one, and a chain walker such as anyhow's `{:#}`
    /// would print it twice.)
    #[error("{context}: {error}")]
    Context {
        /// What was being done (names the file, object or view).
        context: String,
        /// The error.
        error: Box<Error>,
    },
    /// Shape completion.
    #[error(transparent)]
    Completion(#[from] CompletionError),
    /// The grasp network.
    #[error(transparent)]
    GraspNet(#[from] GraspNetError),
    /// The grasp planner and verification.
    #[error(transparent)]
    Planner(#[from] PlannerError),
    /// The hand model.
    #[error(transparent)]
    Hand(#[from] HandError),
    /// Depth images, cameras, segmentation.
    #[error(transparent)]
    Sensor(#[from] SensorError),
    /// Meshes, files, metrics.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// Datasets.
    #[error(transparent)]
    Datagen(#[from] DatagenError),
    /// Procedural objects.
    #[error(transparent)]
    Objects(#[from] ObjectsError),
    /// The physics simulation.
    #[error(transparent)]
    Sim(#[from] shapegrasp_sim::SimError),
    /// glTF scene export.
    #[error(transparent)]
    Export(#[from] shapegrasp_export::ExportError),
}

impl Error {
    /// An [`Error::Invalid`].
    pub fn invalid(message: impl Display) -> Self {
        Self::Invalid(message.to_string())
    }
}

/// Adds context to errors, as `anyhow::Context` does, keeping the typed error underneath.
pub trait Context<T> {
    /// Wraps the error (or a `None`) with `context`.
    fn context(self, context: impl Display) -> Result<T>;
    /// Wraps the error (or a `None`) with the context `f` makes (only on failure).
    fn with_context<D: Display>(self, f: impl FnOnce() -> D) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Display) -> Result<T> {
        self.map_err(|e| Error::Context { context: context.to_string(), error: Box::new(e.into()) })
    }
    fn with_context<D: Display>(self, f: impl FnOnce() -> D) -> Result<T> {
        self.map_err(|e| Error::Context { context: f().to_string(), error: Box::new(e.into()) })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, context: impl Display) -> Result<T> {
        self.ok_or_else(|| Error::invalid(context))
    }
    fn with_context<D: Display>(self, f: impl FnOnce() -> D) -> Result<T> {
        self.ok_or_else(|| Error::invalid(f()))
    }
}

/// Returns early with an [`Error::Invalid`] made by `format!`.
macro_rules! bail {
    ($($t:tt)*) => { return Err($crate::error::Error::invalid(format!($($t)*))) };
}
pub(crate) use bail;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn context_reads_as_one_line_outermost_first() {
        let e: Result<()> = Err(Error::invalid("no valid pixel")).context("d.png").context("grasping");
        assert_eq!(e.unwrap_err().to_string(), "grasping: d.png: no valid pixel");
        let nf = Error::NotFound { what: "hand \"x\"".into(), looked: vec!["a".into(), "b".into()] };
        assert_eq!(nf.to_string(), "hand \"x\" not found; looked in: a, b");
    }
}
