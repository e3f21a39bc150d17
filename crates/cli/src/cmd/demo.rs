//! `shapegrasp demo` (the whole pipeline on a built-in scene, with the shipped weights) and
//! `shapegrasp bench pipeline` (see `shapegrasp::demo`). Everything the demo makes is written
//! to `--out`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shapegrasp::demo::{DemoOptions, bench, run as run_demo, scene};
use shapegrasp::{GraspPipeline, PipelineOptions};

use crate::args::{HandArgs, ModelArgs, positive, resolution};

/// Arguments of `demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Object category of the embedded scene (box, can, bottle, bowl, mug, cup, plate, ellipsoid,
    /// cone, torus, banana, tool, superquadric).
    #[arg(long, default_value = "mug")]
    object: String,
    /// Seed of the object's shape, the view, the sensor noise and the grasp sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    hand: HandArgs,
    #[command(flatten)]
    models: ModelArgs,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000, value_parser = positive)]
    n: usize,
    /// Grasps written, and checked on the true mesh for the report.
    #[arg(long, default_value_t = 10, value_parser = positive)]
    top: usize,
    /// Best predictions screened on the completed mesh (fingers closed, epsilon) before the
    /// --top best of them are verified and written, as `grasp --verify --pool`; 0: no
    /// screening (the --top best predictions).
    #[arg(long, default_value_t = 50)]
    pool: usize,
    /// Small settings for tests: 100 poses, 32^3 mesh extraction, few metric points, small
    /// picture.
    #[arg(long)]
    small: bool,
}

/// Runs `demo`.
pub fn run(a: DemoArgs) -> Result<()> {
    let o = DemoOptions {
        object: a.object,
        seed: a.seed,
        models: a.models.paths(&a.hand),
        n: a.n,
        top: a.top,
        pool: a.pool,
        small: a.small,
    };
    let d = run_demo(&o)?;
    d.write(&a.out)?;
    print!("{}", d.summary(&a.out, &o));
    Ok(())
}

/// Benchmarks.
#[derive(clap::Subcommand, Debug)]
pub enum BenchCmd {
    /// Depth image -> cloud -> completion -> mesh -> grid -> 1000 grasps, timed per stage.
    Pipeline(BenchArgs),
}

/// Arguments of `bench pipeline`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Timed runs (after one warm-up run).
    #[arg(long, default_value_t = 5, value_parser = positive)]
    runs: usize,
    /// Object category of the scene.
    #[arg(long, default_value = "mug")]
    object: String,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000, value_parser = positive)]
    n: usize,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 64, value_parser = resolution)]
    resolution: usize,
    #[command(flatten)]
    models: ModelArgs,
    #[command(flatten)]
    hand: HandArgs,
}

/// Runs `bench pipeline`: the demo scene's depth image -> mesh + ranked grasps, `runs` times;
/// prints the median and min of every stage (the speed targets: depth -> mesh <= 0.3 s, depth
/// -> mesh + 1000 grasps <= 0.5 s on 2 cores).
pub fn run_bench(a: BenchArgs) -> Result<()> {
    let s = scene(&a.object, 0)?;
    let pipeline = GraspPipeline::new(PipelineOptions {
        models: a.models.paths(&a.hand),
        n: a.n,
        top: 100,
        resolution: a.resolution,
        ..PipelineOptions::default()
    })?;
    let all = bench(&pipeline, &s, a.runs)?;
    println!(
        "bench pipeline: {} scene, {} poses, mesh resolution {}, {} runs, {} rayon threads",
        s.category.name(),
        a.n,
        a.resolution,
        a.runs,
        rayon::current_num_threads()
    );
    for (k, mut v) in all {
        v.sort_by(f64::total_cmp);
        println!("  {k:>20}: median {:.4} s, min {:.4} s", v[v.len() / 2], v[0]);
    }
    Ok(())
}
