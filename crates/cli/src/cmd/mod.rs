//! One module per subcommand group.

pub mod completion;
pub mod data;
pub mod demo;
pub mod eval;
pub mod eval_sim;
pub mod export;
pub mod grasp;
pub mod grasp_heads;
pub mod mesh;
pub mod mesh_labels;
pub mod models;
pub mod objects;
pub mod plan;
pub mod sensor;
pub mod serve;
pub mod sim;
pub mod train;
