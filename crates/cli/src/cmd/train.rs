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
}

/// Runs a train subcommand.
pub fn run(c: TrainCmd) -> Result<()> {
    match c {
        TrainCmd::Completion(a) => crate::cmd::completion::run_train(a),
    }
}
