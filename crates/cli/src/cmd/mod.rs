//! One module per subcommand group.

pub mod eval;
pub mod mesh;
pub mod mesh_labels;
pub mod objects;
pub mod plan;
pub mod data;
pub mod mesh;
pub mod mesh_labels;
pub mod objects;
pub mod sensor;
