//! shapegrasp as a library: grasp an unknown object with a multi-fingered hand from one depth
//! image (depth -> object cloud -> VQDIF shape completion -> mesh -> two-stage grasp network ->
//! optional verification by the analytical planner).
//!
//! [`GraspPipeline`] loads the models once from typed [`PipelineOptions`] and runs the pipeline
//! per image: [`GraspPipeline::complete`] (depth -> completed mesh), [`GraspPipeline::grasp`]
//! (depth -> ranked grasps, mesh, cloud and named [`Timings`]) and
//! [`GraspPipeline::grasp_cloud`] (from an already segmented cloud). Failures are errors
//! ([`Error`] names the file, object or option), never silently empty results.
//!
//! Around it: [`eval`] (completion metrics, grasp success, stage-2 heads on held-out views),
//! [`data`] (the dataset adapters: completion training examples, planner labels, grasp-network
//! training data), [`train`] (training runs), [`demo`] (the built-in scene and the benchmark),
//! [`tools`] (mesh facts, labels, query sets, iso-surfaces, scenes of placed meshes),
//! and [`assets`] (where models and hands are found: paths, `SHAPEGRASP_HOME`, and the shipped
//! weights built in, so that an installed program works from any directory). The stage crates
//! are re-exported under short names ([`geometry`], [`sensor`], ...), so one dependency is enough.
//!
//! # Example
//!
//! The built-in scene (a mug on a table seen by a simulated Kinect) through the shipped models:
//!
//! ```
//! use shapegrasp::{GraspPipeline, PipelineOptions};
//!
//! let scene = shapegrasp::demo::scene("mug", 0)?;
//! let options = PipelineOptions { n: 100, top: 5, resolution: 32, ..PipelineOptions::default() };
//! let pipeline = GraspPipeline::new(options)?;
//! let run = pipeline.grasp(&scene.depth, &scene.camera)?;
//! assert_eq!(run.grasps.grasps.len(), 5);
//! assert!(run.grasps.grasps.windows(2).all(|w| w[0].quality >= w[1].quality), "best first");
//! assert!(!run.mesh().faces.is_empty() && run.cloud().len() > 100);
//! assert!(run.timings.depth_to_grasps_s() > 0.0);
//! # Ok::<(), shapegrasp::Error>(())
//! ```
#![warn(missing_docs)]

pub mod args;
pub mod assets;
pub mod complete;
pub mod data;
pub mod demo;
pub mod error;
pub mod eval;
pub mod pipeline;
pub mod tools;
pub mod train;

pub use complete::{CompleteOptions, Completion, View};
pub use error::{Error, Result};
pub use pipeline::{DEFAULT_CARVE_MARGIN, GraspPipeline, GraspRun, ModelPaths, PipelineOptions, Timings};

pub use shapegrasp_completion as completion;
pub use shapegrasp_datagen as datagen;
pub use shapegrasp_export as export;
pub use shapegrasp_geometry as geometry;
pub use shapegrasp_grasp_net as grasp_net;
pub use shapegrasp_hand as hand;
pub use shapegrasp_objects as objects;
pub use shapegrasp_planner as planner;
pub use shapegrasp_sensor as sensor;
pub use shapegrasp_sim as sim;
