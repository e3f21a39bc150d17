//! One module per subcommand group.

pub mod mesh;
pub mod sensor;
pub mod mesh_labels;
pub mod objects;
