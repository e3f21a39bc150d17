//! `eval grasp --sim`: the paper's protocol of physical grasp success
//! (`shapegrasp::eval::sim`): options -> evaluation -> tables and the JSON report.

use std::path::Path;

use anyhow::Result;
use shapegrasp::eval::sim::{SimEvalOptions, evaluate};
pub use shapegrasp::eval::sim::{SimObjects, System};
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions};

use crate::util;

/// Runs the protocol with `models` and prints the per-object and overall tables; the JSON
/// report goes to `out`.
pub fn run(models: &ModelPaths, o: &SimEvalOptions, out: Option<&Path>) -> Result<()> {
    util::check_outputs(out)?;
    let pipeline =
        GraspPipeline::new(PipelineOptions { models: models.clone(), ..PipelineOptions::default() })?;
    let pb = util::progress(0, "simulating grasps");
    let report = evaluate(&pipeline, o, &util::tick(&pb))?;
    pb.finish_and_clear();
    print!("{}", report.table(o));
    if let Some(out) = out {
        util::write_json(&report.report(o), Some(out))?;
    }
    Ok(())
}
