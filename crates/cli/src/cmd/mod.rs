//! One module per subcommand group.

pub mod mesh;
pub mod objects;
