//! `shapegrasp train ...`: the training commands.

use anyhow::Result;
use clap::Subcommand;

/// Training subcommands.
#[derive(Subcommand, Debug)]
pub enum TrainCmd {
    /// Train the VQDIF completion network on a dataset made by `data make` (checkpoints every
    /// epoch; `--resume` continues exactly; `--finetune RUN` continues a trained model with
    /// hard-example mining).
    Completion(crate::cmd::completion::TrainCompletionArgs),
    /// Train one stage of the grasp network on GDATA made by `data grasp-train` (stage 1: pose
    /// likelihood; stage 2: multi-head joints, pose correction, quality). Both stages train into
    /// the same run directory, which then is the model directory.
    Grasp(crate::cmd::grasp::TrainGraspArgs),
}

/// Runs a train subcommand.
pub fn run(c: TrainCmd) -> Result<()> {
    match c {
        TrainCmd::Completion(a) => crate::cmd::completion::run_train(a),
        TrainCmd::Grasp(a) => crate::cmd::grasp::run_train(a),
    }
}
