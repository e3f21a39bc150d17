//! `shapegrasp data`: training-data generation (see the `shapegrasp-datagen` crate).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use shapegrasp_datagen::{Config, Outcome, collection_jobs, procedural_jobs, run, shard};

/// Dataset commands.
#[derive(Subcommand, Debug)]
pub enum DataCmd {
    /// Generate a dataset (one folder per object; resumable, shardable; see docs/DATASET.md).
    Make(MakeArgs),
    /// Grasp labels for every object of a dataset (resumable, shardable; see docs/GRASPS.md).
    Grasps(super::data_grasps::GraspsArgs),
}

/// Arguments of `data make`.
#[derive(Args, Debug)]
pub struct MakeArgs {
    /// Generate N procedural objects (categories in turn).
    #[arg(long, value_name = "N", conflicts_with = "meshes", required_unless_present = "meshes")]
    procedural: Option<usize>,
    /// Use the meshes of a collection folder (ShapeNet, URDF folders or plain category folders).
    #[arg(long, value_name = "DIR")]
    meshes: Option<PathBuf>,
    /// Output dataset root.
    #[arg(long, value_name = "DATA")]
    out: PathBuf,
    /// Views per object (default 100; 3 with --small).
    #[arg(long)]
    views: Option<usize>,
    /// Scale each view's object along its up axis by up to +-20 % (recorded per view).
    #[arg(long)]
    scale_aug: bool,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// This process's shard (0-based); object i belongs to shard i % num-shards.
    #[arg(long, default_value_t = 0)]
    shard: usize,
    /// Number of shards.
    #[arg(long, default_value_t = 1)]
    num_shards: usize,
    /// Small settings (few query points and views, 160x120 camera), for tests and previews.
    #[arg(long)]
    small: bool,
}

/// Runs a `data` subcommand.
pub fn run_cmd(c: DataCmd) -> Result<()> {
    match c {
        DataCmd::Make(a) => make(a),
        DataCmd::Grasps(a) => super::data_grasps::run(a),
    }
}

fn make(a: MakeArgs) -> Result<()> {
    let mut config = if a.small { Config::small(a.seed) } else { Config::full(a.seed) };
    if let Some(v) = a.views {
        config.views = v;
    }
    config.scale_aug = a.scale_aug;
    let all = match (&a.procedural, &a.meshes) {
        (Some(n), None) => procedural_jobs(*n, a.seed),
        (None, Some(dir)) => collection_jobs(dir)?,
        _ => bail!("give exactly one of --procedural N and --meshes DIR"),
    };
    let mine = shard(&all, a.shard, a.num_shards)?;
    tracing::info!(
        objects = mine.len(),
        total = all.len(),
        shard = a.shard,
        num_shards = a.num_shards,
        views = config.views,
        "generating"
    );
    let pb = crate::util::progress(mine.len() as u64, "objects");
    let start = Instant::now();
    let on_done = |job: &shapegrasp_datagen::Job, o: &Outcome| {
        if let Outcome::Failed(r) = o {
            pb.println(format!("failed: {}: {r}", job.id));
        }
        pb.inc(1);
    };
    let s = run(&all, &mine, &a.out, &config, &on_done)?;
    pb.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "shard {}/{}: {} objects written ({} views), {} already complete, {} failed, {} partial folders \
         cleaned; {:.1} s ({:.2} objects/s)",
        a.shard,
        a.num_shards,
        s.done,
        s.views,
        s.skipped,
        s.failures.len(),
        s.cleaned,
        secs,
        s.done as f64 / secs.max(1e-9)
    );
    for (id, reason) in &s.failures {
        eprintln!("  failed {id}: {reason}");
    }
    Ok(())
}
