//! `shapegrasp demo` (the whole pipeline on a built-in scene, with the shipped weights) and
//! `shapegrasp bench pipeline` (see `shapegrasp::demo`). Everything the demo makes is written
//! to `--out`.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use shapegrasp::demo::{DemoOptions, bench, run as run_demo, scene};
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions};

use crate::args::{positive, resolution};

/// Arguments of `demo`.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "out/demo")]
    out: PathBuf,
    /// Also write the 3-D scene (binary glTF: cloud, completed and true meshes, the hand at every
    /// written grasp coloured by quality) here; it is always written as OUT/scene.glb.
    #[arg(long, value_name = "GLB")]
    glb: Option<PathBuf>,
    #[command(flatten)]
    o: DemoOptions,
}

/// Runs `demo`.
pub fn run(a: DemoArgs) -> Result<()> {
    if let Some(g) = &a.glb {
        crate::util::check_outputs([g.as_path()])?;
    }
    let d = run_demo(&a.o)?;
    d.write(&a.out)?;
    if let Some(g) = &a.glb {
        d.write_glb(g)?;
        println!("  wrote {}", g.display());
    }
    print!("{}", d.summary(&a.out, &a.o));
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
    models: ModelPaths,
}

/// Runs `bench pipeline`: the demo scene's depth image -> mesh + ranked grasps, `runs` times;
/// prints the median and min of every stage (the speed targets: depth -> mesh <= 0.3 s, depth
/// -> mesh + 1000 grasps <= 0.5 s on 2 cores).
pub fn run_bench(a: BenchArgs) -> Result<()> {
    let s = scene(&a.object, 0)?;
    let pipeline = GraspPipeline::new(PipelineOptions {
        models: a.models.clone(),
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
