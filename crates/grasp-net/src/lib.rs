//! The two-stage grasp prediction network (after Humt, Winkelbauer et al., Humanoids 2023),
//! written with burn 0.22.
//!
//! Input: an [`OccupancyGrid`] of the completion network's occupancy probabilities on a
//! gravity-aligned cube (world axes, z up) centred on the object, default 32^3 cells over
//! +-0.18 m.
//!
//! **Pose representation.** A palm pose is its position relative to the grid centre (world
//! axes, m) and its world orientation as ZYZ Euler angles `(phi, cos(theta), psi)`: the direction
//! of the palm z axis in spherical coordinates plus the roll about it (see [`pose`]). Stage 1
//! models the six components autoregressively, each discretised into `bins` equal bins: bins
//! represent multimodal distributions exactly (two grasp families are two peaks, not a blurred
//! mean), and sampling is one batched pass per component. `cos(theta)` instead of `theta` makes
//! equal bins equal volumes of SO(3) (the Haar measure is `dphi dc dpsi`), so the within-bin
//! uniform jitter samples rotations without distortion. Stage 2 sees the pose through continuous
//! features (Fourier features of the position, the rotation matrix), which have no
//! discontinuities.
//!
//! - [`model::PoseModel`] (stage 1): 3-D CNN embedding, six autoregressive heads; trained by
//!   likelihood; `sample` is batched.
//! - [`model::JointModel`] (stage 2): `(o, h) -> K` heads of joints `q_k`, pose correction
//!   `dh_k = (dt, dr)` (translation m, rotation vector rad, applied as `p + dt`,
//!   `exp(dr) * q`), quality `s_k` and logit `l_k`; [`model::multi_head_loss`] trains the head
//!   nearest in joint space; inference takes the largest-logit head.
//! - [`data`]: the training-data format GDATA (reader, writer).
//! - [`train::train`]: training of either stage, with checkpoints, exact resume, metrics log,
//!   reduce-on-plateau and early stopping.
//! - [`GraspPredictor`]: a model directory -> ranked [`PredictedGrasp`]s.
//!
//! **Directories.** Both stages train into the same run directory, which then is the model
//! directory: `config.json`, `meta.json`, `stage1.bpk`, `stage2.bpk` (best weights by
//! validation loss), and per stage `stageN/{train.json, metrics.jsonl, checkpoint/}`. Only the
//! first four files are needed for inference.
#![warn(missing_docs)]

pub mod config;
pub mod data;
pub mod error;
pub mod grid;
pub mod model;
pub mod pose;
pub mod predict;
pub mod train;

pub use config::{GraspNetConfig, GraspTrainConfig, LocalGrid};
pub use data::{GraspDataset, GraspExample, GraspKind, GraspMeta};
pub use error::{GraspNetError, Result};
pub use grid::OccupancyGrid;
pub use predict::{GraspPredictor, ModelBytes, PoseSampler, PredictedGrasp};
pub use train::{Progress, Stage, TrainOutcome, train};

/// Re-export of burn's device type.
pub use burn::tensor::Device;

/// Number of scalar parameters of a module.
pub fn num_params<M: burn::module::Module>(m: &M) -> usize {
    m.num_params()
}
