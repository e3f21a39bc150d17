//! Depth sensing for shapegrasp.
//!
//! The network is trained on simulated depth and run on real depth, so this crate holds both
//! sides of the sensor:
//!
//! - [`camera`]: the pinhole [`Camera`] (OpenCV frame: x right, y down, z forward) and its JSON
//!   file format;
//! - [`depth`]: [`DepthImage`] (metres, 0 = no reading) with 16-bit PNG / float32 `.npy` I/O and
//!   colour-mapped pictures;
//! - [`render`]: ray-cast z-depth and camera-frame normals of meshes on an optional table;
//! - [`views`]: random camera poses on the upper hemisphere around an object;
//! - [`kinect`]: the Kinect v1 structured-light simulation (as Blensor models it) and the
//!   `basic` noise model;
//! - [`freespace`]: the space a depth image proves empty (a completion must leave it empty);
//! - [`cloud`]: depth image -> world-frame point cloud -> table removal (RANSAC), bottom
//!   recovery, object cluster, outlier removal.
//!
//! Units are metres and radians unless a name says otherwise (`_deg`, `_px`). World z is up.
#![warn(missing_docs)]

pub mod camera;
pub mod cloud;
pub mod depth;
pub mod error;
pub mod freespace;
pub mod kinect;
pub mod render;
pub mod views;

pub use camera::Camera;
pub use depth::DepthImage;
pub use error::{Result, SensorError};
pub use freespace::FreeSpace;
