//! `eval grasp --sim`: the paper's protocol of physical grasp success
//! (`shapegrasp::eval::sim`): flags -> options -> evaluation -> tables and the JSON report.

use std::path::Path;

use anyhow::Result;
pub use shapegrasp::eval::sim::System;
use shapegrasp::eval::sim::{SimEvalOptions, SimObjects, evaluate};
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions};
use shapegrasp_sim::SimParams;

use crate::util;

/// What `eval grasp --sim` needs from its flags.
pub struct SimEval<'a> {
    /// The models and the hand.
    pub models: &'a ModelPaths,
    /// A dataset of `data make` (its `split`'s objects), or
    pub data: Option<&'a Path>,
    /// the split of `data`;
    pub split: &'a str,
    /// a folder of meshes in metres.
    pub meshes: Option<&'a Path>,
    /// At most this many objects.
    pub limit: Option<usize>,
    /// Grasps of each object (random turns about the up axis).
    pub rotations: usize,
    /// Poses sampled from stage 1.
    pub n: usize,
    /// Grasps executed per system and scene (top-K).
    pub top: usize,
    /// Screening pool of the `verify-pool` system.
    pub pool: usize,
    /// Mesh extraction resolution of the completion.
    pub resolution: usize,
    /// Seed of turns, views, noise, sampling and planning.
    pub seed: u64,
    /// The systems to run.
    pub systems: Vec<System>,
    /// Simulation settings.
    pub params: SimParams,
    /// JSON report.
    pub out: Option<&'a Path>,
}

/// Runs the protocol and prints the per-object and overall tables.
pub fn run(e: SimEval) -> Result<()> {
    let objects = match (e.data, e.meshes) {
        (Some(data), _) => SimObjects::Dataset { data: data.into(), split: e.split.into() },
        (None, Some(dir)) => SimObjects::Meshes(dir.into()),
        (None, None) => anyhow::bail!("eval grasp --sim needs --data or --meshes"),
    };
    let o = SimEvalOptions {
        objects,
        limit: e.limit,
        rotations: e.rotations,
        n: e.n,
        top: e.top,
        pool: e.pool,
        resolution: e.resolution,
        seed: e.seed,
        systems: e.systems,
        params: e.params,
    };
    util::check_outputs(e.out)?;
    let pipeline =
        GraspPipeline::new(PipelineOptions { models: e.models.clone(), ..PipelineOptions::default() })?;
    let pb = util::progress(0, "simulating grasps");
    let report = evaluate(&pipeline, &o, &util::tick(&pb))?;
    pb.finish_and_clear();
    print!("{}", report.table(&o));
    if let Some(out) = e.out {
        util::write_json(&report.report(&o), Some(out))?;
    }
    Ok(())
}
