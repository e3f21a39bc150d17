//! One module per subcommand group.

pub mod mesh;
pub mod plan;
pub mod sensor;
