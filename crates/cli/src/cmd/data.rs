//! `shapegrasp data`: training-data generation (`data make`: the `shapegrasp-datagen` crate;
//! `data grasps` and `data grasp-train`: `shapegrasp::data`). All three are resumable and
//! shardable, and fail with a summary when an object failed unless `--keep-going`. All three
//! record their options in the output's `manifest.json` (a resume with others is refused) and
//! lock their shard against a second concurrent writer.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use shapegrasp::data::{LabelOptions, label_dataset};
use shapegrasp::datagen::{Config, Outcome, Rest, collection_jobs, procedural_jobs, run, shard};

use crate::args::{KeepGoing, ShardArgs, failure_policy, job_policy, positive};

/// Dataset commands.
#[derive(Subcommand, Debug)]
pub enum DataCmd {
    /// Generate a dataset (one folder per object; resumable, shardable; see docs/DATASET.md).
    Make(MakeArgs),
    /// Grasp labels for every object of a dataset: its mesh at real size on the table, one
    /// `<id>.json` per object (resumable, shardable; see docs/GRASPS.md).
    Grasps(GraspsArgs),
    /// Training data of the grasp network (GDATA): planner labels on each training object's GT
    /// mesh with the completion network's occupancy grid of its Kinect views as input; with
    /// --sampler, stage-2 extra poses from a trained stage 1 (resumable, shardable).
    GraspTrain(super::grasp::GraspTrainDataArgs),
}

/// Arguments of `data make`.
#[derive(Args, Debug)]
pub struct MakeArgs {
    /// Generate N procedural objects (the --families in turn).
    #[arg(long, value_name = "N", conflicts_with = "meshes", required_unless_present = "meshes")]
    procedural: Option<usize>,
    /// The procedural families, comma-separated, taken in turn (object i is of family i mod
    /// their number): `all` (every family of `shapegrasp objects --help`), `v1` (the 13 of the
    /// library before 2026-12-24: resume the datasets made before then with `--families v1`),
    /// or names (`vessel,fruit,slab,lid`). Recorded in manifest.json unless it is v1.
    /// [default: all]
    #[arg(long, value_name = "LIST")]
    families: Option<String>,
    /// Use the meshes of a collection folder (ShapeNet, URDF folders or plain category folders).
    #[arg(long, value_name = "DIR")]
    meshes: Option<PathBuf>,
    /// Output dataset root.
    #[arg(long, value_name = "DATA")]
    out: PathBuf,
    /// Views per object (default 100; 3 with --small).
    #[arg(long, value_parser = positive)]
    views: Option<usize>,
    /// Scale each view's object along its up axis by up to +-20 % (recorded per view).
    #[arg(long)]
    scale_aug: bool,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    shard: ShardArgs,
    /// Small settings (few query points and views, 160x120 camera), for tests and previews.
    #[arg(long)]
    small: bool,
    /// How each object is put on the table: `physics`, as it comes to rest in the simulator
    /// (a hammer on its side, a cone on its base or its flank; the pose `eval grasp --sim`
    /// grasps in), or `lowest-point`, as the mesh comes, lowered onto the table (datasets made
    /// before this option).
    #[arg(long, value_enum, default_value_t = RestArg::Physics)]
    rest: RestArg,
}

/// The values of `data make --rest`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum RestArg {
    /// Settled in the simulator.
    Physics,
    /// Lowered by the lowest point.
    LowestPoint,
}

/// Arguments of `data grasps`.
#[derive(Args, Debug)]
pub struct GraspsArgs {
    #[command(flatten)]
    o: LabelOptions,
    #[command(flatten)]
    keep: KeepGoing,
}

/// Runs a `data` subcommand.
pub fn run_cmd(c: DataCmd) -> Result<()> {
    match c {
        DataCmd::Make(a) => make(a),
        DataCmd::Grasps(a) => grasps(a),
        DataCmd::GraspTrain(a) => super::grasp::run_data(a),
    }
}

fn make(a: MakeArgs) -> Result<()> {
    let mut config = if a.small { Config::small(a.seed) } else { Config::full(a.seed) };
    if let Some(v) = a.views {
        config.views = v;
    }
    config.scale_aug = a.scale_aug;
    config.rest = match a.rest {
        RestArg::Physics => Rest::Physics,
        RestArg::LowestPoint => Rest::LowestPoint,
    };
    let all = match (&a.procedural, &a.meshes) {
        (Some(n), None) => {
            let list = a.families.as_deref().unwrap_or("all");
            let families = shapegrasp::objects::parse_categories(list)
                .map_err(|e| anyhow::anyhow!("--families {list}: {e}"))?;
            procedural_jobs(*n, a.seed, &families)
        }
        (None, Some(_)) if a.families.is_some() => {
            bail!("--families chooses procedural families: it needs --procedural N, not --meshes")
        }
        (None, Some(dir)) => collection_jobs(dir)?,
        _ => bail!("give exactly one of --procedural N and --meshes DIR"),
    };
    let mine = shard(&all, a.shard.shard.index, a.shard.shard.count)?;
    tracing::info!(
        objects = mine.len(),
        total = all.len(),
        shard = a.shard.shard.index,
        num_shards = a.shard.shard.count,
        views = config.views,
        "generating"
    );
    let pb = crate::util::progress(mine.len() as u64, "objects");
    let start = Instant::now();
    let on_done = |job: &shapegrasp::datagen::Job, o: &Outcome| {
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
        a.shard.shard.index,
        a.shard.shard.count,
        s.done,
        s.views,
        s.skipped,
        s.failures.len(),
        s.cleaned,
        secs,
        s.done as f64 / secs.max(1e-9)
    );
    failure_policy(&s.failures, mine.len(), a.shard.keep.keep_going)
}

fn grasps(a: GraspsArgs) -> Result<()> {
    let pb = crate::util::progress(0, "objects");
    let s = label_dataset(&a.o, &crate::util::tick(&pb))?;
    pb.finish_and_clear();
    let sim = if a.o.sim {
        format!(
            ", {} lift in simulation (mean share of trials {:.2})",
            s.sim_lifting,
            s.sim_share / s.grasps.max(1) as f64
        )
    } else {
        String::new()
    };
    eprintln!(
        "shard {}/{}: {} objects labelled ({} grasps, {} robust{sim}), {} already done, {} failed, {} temporary \
         files of killed runs removed; {:.1} s ({:.2} s/object)",
        a.o.shard.index,
        a.o.shard.count,
        s.done,
        s.grasps,
        s.robust,
        s.skipped,
        s.failures.len(),
        s.cleaned,
        s.seconds,
        s.seconds / s.done.max(1) as f64
    );
    job_policy(&s, a.keep.keep_going)
}
