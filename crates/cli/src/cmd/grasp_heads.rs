//! `eval heads`: stage 2 alone at the planner's labelled poses, to compare grasp models (see
//! `shapegrasp::eval::heads` for the pose sets and what is measured).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shapegrasp::assets;
use shapegrasp::eval::heads::{HeadsOptions, evaluate};
use shapegrasp::grasp_net::GraspPredictor;

use crate::args::HandArgs;
use crate::util;

/// Arguments of `eval heads`.
#[derive(Args, Debug)]
pub struct EvalHeadsArgs {
    /// Grasp models to compare (repeat the flag); the first one defines the ambiguous poses.
    #[arg(long = "model", value_name = "MODEL", required = true)]
    models: Vec<PathBuf>,
    /// Completion model that makes the input grids (default: the shipped completion-cpu).
    #[arg(long, value_name = "MODEL")]
    completion: Option<PathBuf>,
    #[command(flatten)]
    hand: HandArgs,
    #[command(flatten)]
    o: HeadsOptions,
    /// Write the report as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `eval heads`.
pub fn run(a: EvalHeadsArgs) -> Result<()> {
    util::check_outputs(a.out.as_deref())?;
    let hand = assets::load_hand(a.hand.hand.as_deref())?;
    let completion = assets::load_completion(a.completion.as_deref())?;
    let models: Vec<GraspPredictor> =
        a.models.iter().map(|m| assets::load_grasp(Some(m), &hand)).collect::<shapegrasp::Result<_>>()?;
    let o = &a.o;
    let pb = util::progress(0, "objects");
    let e = evaluate(&completion, &hand, &models, o, &util::tick(&pb))?;
    pb.finish_and_clear();
    let names: Vec<(String, usize)> =
        models.iter().zip(&a.models).map(|(m, p)| (p.display().to_string(), m.config().heads)).collect();
    print!("{}", e.tables(o, &names));
    if let Some(out) = &a.out {
        util::write_json(&e.report(o, &names), Some(out))?;
    }
    Ok(())
}
