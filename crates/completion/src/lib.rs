//! VQDIF shape completion (after ShapeFormer's VQDIF, as used by Humt, Winkelbauer et al.,
//! Humanoids 2023), written with burn 0.22.
//!
//! - [`config`]: network configurations (`configs/completion/*.json`, presets `paper`, `cpu`,
//!   `tiny`).
//! - [`model`]: the network [`Vqdif`]; [`grid`]: scatter-mean pooling and trilinear sampling;
//!   [`vq`]: the EMA vector quantiser.
//! - [`train`]: the training core ([`ExampleSource`], [`TrainConfig`], [`train::train`]) with
//!   checkpoints, exact resume, reduce-on-plateau ([`schedule`]) and importance sampling
//!   ([`sampler`]).
//! - [`inference`]: [`CompletionModel`] (`load`, `encode`, `decode`).
//!
//! Coordinates are in the normalised object frame (centred, longest side 1, inside
//! `[-0.5, 0.5]^3`) unless stated otherwise.
#![warn(missing_docs)]

pub mod config;
pub mod device;
pub mod error;
pub mod grid;
mod host;
pub mod inference;
pub mod layers;
pub mod model;
pub mod sampler;
pub mod schedule;
pub mod store;
pub mod train;
pub mod vq;

pub use config::VqdifConfig;
pub use device::DeviceChoice;
pub use error::{CompletionError, Result};
pub use inference::{CompletionModel, Latent};
pub use model::Vqdif;
pub use train::{Example, ExampleSource, TrainConfig};

/// Re-export of burn's device type, so that callers need no burn dependency of their own.
pub use burn::tensor::Device;

/// Number of scalar parameters of a module.
pub fn num_params<M: burn::module::Module>(m: &M) -> usize {
    m.num_params()
}
