//! `shapegrasp`: grasp unknown objects with a multi-fingered hand from one depth image.
//!
//! A thin command-line layer: each subcommand parses and checks its flags (clap value parsers
//! refuse unusable numbers), calls the `shapegrasp` facade or a stage crate, and prints or writes
//! the results. The pipeline, verification, evaluation and data logic live in the facade. Errors print one line on stderr naming the file and the problem,
//! and the exit code is non-zero.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod cmd;
mod util;

/// Grasp unknown objects with a multi-fingered hand from one depth image.
///
/// The subcommands follow the pipeline: mesh tools and shape metrics (geometry), rendering and
/// depth-to-cloud (sensor), grasp planning, dataset generation, training, completion, grasp
/// prediction, evaluation. Set RUST_LOG (e.g. RUST_LOG=debug) or -v for more log output.
#[derive(Parser, Debug)]
#[command(name = "shapegrasp", version, about, long_about)]
struct Cli {
    /// More log output (-v: debug, -vv: trace). Logs go to stderr.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,

    /// Less log output: only warnings and errors.
    #[arg(short, long, global = true)]
    quiet: bool,

    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,

    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Mesh tools: info, surface sampling, occupancy labels, query sets, iso-surfaces.
    #[command(subcommand)]
    Mesh(cmd::mesh::MeshCmd),
    /// Render a depth image (and normals) of meshes on an optional table: clean, basic or Kinect.
    Render(cmd::sensor::RenderArgs),
    /// Render N random views on the upper hemisphere around an object: cameras + depth PNGs.
    Views(cmd::sensor::ViewsArgs),
    /// Depth image -> point cloud (world or camera frame), optionally with the table removed.
    Cloud(cmd::sensor::CloudArgs),
    /// Procedural household objects (PLY + index.json + preview PNG); `objects scan` lists a mesh
    /// collection.
    Objects(cmd::objects::ObjectsArgs),
    /// Evaluation: shape metrics of completed meshes.
    #[command(subcommand)]
    Eval(cmd::eval::EvalCmd),
    /// Plan grasps on a mesh (annealing, finger closing, epsilon, robustness check) -> grasp JSON.
    Plan(cmd::plan::PlanArgs),
    /// Training data: `data make` generates a dataset (queries, views; resumable, shardable).
    #[command(subcommand)]
    Data(cmd::data::DataCmd),
    /// Training: `train completion` (VQDIF; resumable, finetuning), `train grasp` (stage 1 or 2).
    #[command(subcommand)]
    Train(cmd::train::TrainCmd),
    /// Depth image + camera -> completed mesh (world frame), occupancy grid, object cloud.
    Complete(cmd::completion::CompleteArgs),
    /// Depth image + camera -> completion -> grasp network -> ranked grasps (grasp JSON, world
    /// frame), optionally verified with the analytical model.
    Grasp(cmd::grasp::GraspArgs),
    /// The whole pipeline on an embedded scene (a procedural object on a table, a Kinect view from
    /// a robot head) with the shipped weights: depth, cloud, completed mesh, grasps, a picture
    /// and a report (timings, completion IoU/Chamfer, verified grasp quality).
    Demo(cmd::demo::DemoArgs),
    /// Execute grasps in physics (rapier3d): settle, approach, close and squeeze, lift 15 cm,
    /// hold; which grasps lift the object (per-grasp results + summary JSON).
    Sim(cmd::sim::SimArgs),
    /// Benchmark of the inference pipeline on the demo scene: median time of every stage.
    #[command(subcommand)]
    Bench(cmd::demo::BenchCmd),
    /// A 3-D scene of grasps as binary glTF (.glb): the hand at the best grasps coloured by
    /// quality, with the object cloud, the completed mesh and the true mesh when given.
    Export(cmd::export::ExportArgs),
    /// Weight files of model directories with their sha256, checked against each meta.json.
    Models(cmd::models::ModelsArgs),
    /// The grasp service: models loaded once, POST /v1/grasp and /v1/complete over HTTP, with
    /// limits, a bounded queue, bearer-token auth and Prometheus metrics (docs/SERVE.md).
    Serve(cmd::serve::ServeArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    util::init_logging(cli.verbose, cli.quiet);
    if let Some(n) = cli.threads {
        // Only fails if a pool already exists, which cannot happen this early.
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    }
    let result = match cli.command {
        Command::Mesh(c) => cmd::mesh::run(c),
        Command::Render(a) => cmd::sensor::run_render(a),
        Command::Views(a) => cmd::sensor::run_views(a),
        Command::Cloud(a) => cmd::sensor::run_cloud(a),
        Command::Objects(a) => cmd::objects::run(a),
        Command::Eval(c) => cmd::eval::run(c),
        Command::Plan(a) => cmd::plan::run(a),
        Command::Data(c) => cmd::data::run_cmd(c),
        Command::Train(c) => cmd::train::run(c),
        Command::Complete(a) => cmd::completion::run_complete(a),
        Command::Grasp(a) => cmd::grasp::run_grasp(a),
        Command::Demo(a) => cmd::demo::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Bench(cmd::demo::BenchCmd::Pipeline(a)) => cmd::demo::run_bench(a),
        Command::Models(a) => cmd::models::run(a),
        Command::Export(a) => cmd::export::run(a),
        Command::Serve(a) => cmd::serve::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
