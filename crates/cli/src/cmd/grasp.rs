//! Grasp prediction commands: `data grasp-train` (training data for the grasp network),
//! `train grasp`, `grasp` (depth image -> ranked grasps) and `eval grasp`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use shapegrasp::data::{GdataOptions, make_gdata};
use shapegrasp::eval::grasp::{GraspEvalOptions, evaluate};
use shapegrasp::grasp_net::Stage;
use shapegrasp::train::{GraspTrainOverrides, grasp_train_config, train_grasp};
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions, View};

use crate::args::{GraspCarveArgs, HandArgs, KeepGoing, job_policy, positive, resolution};
use crate::cmd::completion::{CaseArgs, skipped_policy};
use crate::cmd::eval_sim::{SimObjects, System};
use crate::cmd::sim::SimFlags;
use crate::util;
use shapegrasp::eval::sim::SimEvalOptions;

/// Arguments of `data grasp-train`.
#[derive(Args, Debug)]
pub struct GraspTrainDataArgs {
    #[command(flatten)]
    o: GdataOptions,
    #[command(flatten)]
    keep: KeepGoing,
}

/// Runs `data grasp-train`.
pub fn run_data(a: GraspTrainDataArgs) -> Result<()> {
    let (o, pb) = (&a.o, util::progress(0, "objects"));
    let s = make_gdata(o, &util::tick(&pb))?;
    pb.finish_and_clear();
    println!(
        "shard {}/{}: {} objects labelled ({} planner grasps), {} already done, {} failed, {} temporary files \
         of killed runs removed; {:.1} s",
        o.shard.index,
        o.shard.count,
        s.done,
        s.grasps,
        s.skipped,
        s.failures.len(),
        s.cleaned,
        s.seconds
    );
    job_policy(&s, a.keep.keep_going)
}

/// Arguments of `train grasp`.
#[derive(Args, Debug)]
pub struct TrainGraspArgs {
    /// GDATA folder made by `data grasp-train`.
    #[arg(long, value_name = "GDATA")]
    data: PathBuf,
    /// Which stage to train: 1 (pose likelihood) or 2 (joints, correction, quality; multi-head).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=2))]
    stage: u32,
    /// Training configuration: a preset (cpu, tiny) or a JSON file (configs/grasp/*.json).
    #[arg(long, default_value = "cpu")]
    config: String,
    /// Run directory; both stages train into the same one, which then is the model directory.
    #[arg(long, value_name = "RUN")]
    out: PathBuf,
    /// Continue the stage from its latest checkpoint.
    #[arg(long)]
    resume: bool,
    /// Maximum number of epochs (overrides the configuration).
    #[arg(long)]
    epochs: Option<usize>,
    /// Steps per epoch (overrides the configuration).
    #[arg(long, value_parser = positive)]
    steps_per_epoch: Option<usize>,
    /// Stage-2 heads (overrides the configuration; 1 for the single-head ablation).
    #[arg(long, value_parser = positive)]
    heads: Option<usize>,
    /// Seed (overrides the configuration).
    #[arg(long)]
    seed: Option<u64>,
    /// Stage 2 also sees the occupancy on an N^3 lattice in the palm frame over the box the
    /// fingers sweep (computed from --hand); 0: off. A configuration setting, so give the same
    /// value to both stages of a run (stage 1 ignores it).
    #[arg(long, default_value_t = 0)]
    local_points: usize,
    /// The hand the GDATA was labelled with (for --local-points; its name and joints must match
    /// the GDATA's meta.json).
    #[command(flatten)]
    hand: HandArgs,
    /// Where the network trains: cpu (burn's Flex backend, always built) or wgpu (the best GPU
    /// wgpu finds; needs a build with `--features wgpu`, see tools/gpu/train-paper.sh). A run
    /// may resume on another device.
    #[arg(long, default_value = "cpu", value_parser = ["cpu", "wgpu"])]
    device: String,
}

/// Runs `train grasp`.
pub fn run_train(a: TrainGraspArgs) -> Result<()> {
    let stage = Stage::from_number(a.stage).context("--stage must be 1 or 2")?;
    // Before the data is read: a build without the backend is refused at once.
    let device: shapegrasp::completion::DeviceChoice = a.device.parse()?;
    device.device()?;
    let overrides = GraspTrainOverrides {
        config: a.config,
        epochs: a.epochs,
        steps_per_epoch: a.steps_per_epoch,
        heads: a.heads,
        seed: a.seed,
        local_points: a.local_points,
        hand: a.hand.hand,
    };
    let cfg = grasp_train_config(&a.data, &overrides)?;
    let pb = util::progress(0, "epoch");
    let mut last = 0;
    let outcome = train_grasp(&a.data, stage, &cfg, &a.out, a.resume, device, &mut |p| {
        if p.epoch != last {
            last = p.epoch;
            pb.reset();
            pb.set_length(p.steps as u64);
            pb.set_message(format!("stage {} epoch {}", a.stage, p.epoch));
        }
        pb.set_position(p.step as u64);
    })?;
    pb.finish_and_clear();
    if let Some(m) = outcome.state.history.last() {
        tracing::info!(stage = a.stage, epochs = outcome.state.epoch, metrics = ?m, "training finished");
    }
    Ok(())
}

/// Arguments of `grasp`.
#[derive(Args, Debug)]
pub struct GraspArgs {
    /// Depth image (16-bit PNG with the camera's depth_scale, or float32 .npy in metres).
    #[arg(long)]
    depth: PathBuf,
    /// Camera JSON (intrinsics and world_from_camera pose).
    #[arg(long)]
    camera: PathBuf,
    #[command(flatten)]
    models: ModelPaths,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000, value_parser = positive)]
    n: usize,
    /// Grasps written (best predicted quality first).
    #[arg(long, default_value_t = 100, value_parser = positive)]
    top: usize,
    /// Verify and refine the written grasps with the analytical model on the completed mesh:
    /// the fingers are closed from the predicted pose (from the pre-grasp posture nearest the
    /// predicted joints), and the written grasp is that closed one (pose, joints, contacts,
    /// epsilon, +-2 cm robust quality) instead of the regressed joints, ranked by that quality.
    /// An empty completion is an error then.
    #[arg(long)]
    verify: bool,
    /// Without --verify: close the fingers of this many best grasps onto the completed mesh
    /// from each one's pre-grasp posture at the predicted palm pose (the palm backed off first
    /// where the open hand would be inside the shape), so that their `joints` touch the surface
    /// instead of reaching into it as the regressed ones usually do. The network's order and
    /// quality are kept; grasps that cannot be closed so (no free start within 3 cm of back-off,
    /// fewer than two fingers touching, closing deeper than 1 mm, approach blocked) follow all
    /// others with their regressed joints and quality 0. 3-15 ms per grasp
    /// on 2 cores (demo can and mug), after the completed shape's distance grid (0.05-0.15 s). 0: the
    /// regressed joints as they come.
    #[arg(long, default_value_t = 10)]
    close: usize,
    /// With --verify: first screen this many best predictions on the completed mesh (fingers
    /// closed, epsilon, no robustness check) and verify the --top best of them (0 or <= --top:
    /// verify the --top best predictions only). With the shipped models 50 raises the
    /// force-closure rate of the top 10 on the true meshes from about 29 to 50 % (YCB) and 47
    /// to 71 % (procedural validation objects), for about 0.2 s per 10 screened grasps on 2
    /// cores. Ignored without --verify.
    #[arg(long, default_value_t = 0)]
    pool: usize,
    /// With --verify: execute this many best verified grasps in the physics simulator
    /// (rapier3d, docs/SIM.md defaults) on the completed mesh above the estimated table, and
    /// rank those that lift first (their `sim_success` 1, the failed ones' 0 and quality 0).
    /// Costs about 0.5 s to prepare the completed shape plus 0.15 s per grasp on 2 cores.
    /// 0: no simulation. Needs --verify.
    #[arg(long, default_value_t = 0, requires = "verify")]
    sim_check: usize,
    /// The object's mass (kg), when known: every grasp's grip (`squeeze`, docs/GRASPS.md)
    /// follows it instead of the mass estimated from the completed shape at 500 kg/m^3.
    #[arg(long, value_parser = crate::args::positive_f64)]
    mass: Option<f64>,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 64, value_parser = resolution)]
    resolution: usize,
    #[command(flatten)]
    carve: GraspCarveArgs,
    /// Seed of pose sampling and table RANSAC.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output grasp JSON (world frame).
    #[arg(long)]
    out: PathBuf,
    /// Also write the completed mesh (world frame) here; an empty completion is an error then.
    #[arg(long)]
    mesh_out: Option<PathBuf>,
    /// Also write a 3-D scene as binary glTF here (.glb): the object cloud, the completed mesh
    /// and the hand at the --glb-top best grasps, coloured by quality (red to green); opens in
    /// any glTF viewer, Blender or three.js. An empty completion is an error then.
    #[arg(long, value_name = "GLB")]
    glb: Option<PathBuf>,
    /// With --glb: how many of the best grasps to draw.
    #[arg(long, default_value_t = 10, value_parser = positive)]
    glb_top: usize,
}

/// Runs `grasp`.
pub fn run_grasp(a: GraspArgs) -> Result<()> {
    // Every output is checked before any work, and written only when all of them can be.
    util::check_outputs(
        std::iter::once(a.out.as_path()).chain(a.mesh_out.as_deref()).chain(a.glb.as_deref()),
    )?;
    let pipeline = GraspPipeline::new(PipelineOptions {
        models: a.models.clone(),
        n: a.n,
        top: a.top,
        verify: a.verify,
        close: a.close,
        pool: a.pool,
        sim_check: a.sim_check,
        mass: a.mass,
        resolution: a.resolution,
        carve_margin: a.carve.carve_margin,
        seed: a.seed,
    })?;
    let view = View::load(&a.depth, &a.camera)?;
    let run = pipeline.grasp_view(&view)?;
    run.grasps.validate(&a.out.display().to_string())?;
    if let Some(m) = &a.mesh_out {
        if run.completion.is_empty() {
            anyhow::bail!("the completion is empty (no probability above 0.5): no mesh for {}", m.display());
        }
        shapegrasp::geometry::io::save_mesh(m, run.mesh())?;
    }
    if let Some(path) = &a.glb {
        if run.completion.is_empty() {
            anyhow::bail!(
                "the completion is empty (no probability above 0.5): no mesh for {}",
                path.display()
            );
        }
        let scene = shapegrasp::export::ResultScene {
            cloud: Some(run.cloud()),
            completion: Some(run.mesh()),
            truth: None,
            grasps: Some((pipeline.hand(), &run.grasps)),
            top: a.glb_top,
        };
        scene.write(path).with_context(|| format!("writing {}", path.display()))?;
    }
    util::write_json(&run.grasps, Some(&a.out))?;
    let line: Vec<String> = run.timings.to_map().iter().map(|(k, v)| format!("{k} {v:.3}")).collect();
    println!("{} grasps -> {}; {}", run.grasps.grasps.len(), a.out.display(), line.join(", "));
    if !run.verified.is_empty() {
        let n = run.verified.len() as f64;
        let fc = run.verified.iter().filter(|v| v.epsilon > 0.0).count() as f64 / n;
        let free = run.verified.iter().filter(|v| v.collision_free).count() as f64 / n;
        println!(
            "verified on the completed mesh: force closure {:.0} %, collision-free {:.0} %",
            100.0 * fc,
            100.0 * free
        );
    }
    Ok(())
}

/// Arguments of `eval grasp`.
#[derive(Args, Debug)]
pub struct EvalGraspArgs {
    #[command(flatten)]
    models: ModelPaths,
    #[command(flatten)]
    cases: CaseArgs,
    /// Views per object.
    #[arg(long, default_value_t = 1, value_parser = positive)]
    views: usize,
    /// Poses sampled from stage 1 per view.
    #[arg(long, default_value_t = 1000, value_parser = positive)]
    n: usize,
    /// Best predicted grasps checked on the true mesh per view.
    #[arg(long, default_value_t = 10, value_parser = positive)]
    top: usize,
    /// Screen this many best predictions on the completed mesh first (as `grasp --verify
    /// --pool`) and check the --top best of them (0: the --top best predictions).
    #[arg(long, default_value_t = 0)]
    pool: usize,
    /// Mesh extraction resolution of the completion.
    #[arg(long, default_value_t = 64, value_parser = resolution)]
    resolution: usize,
    /// With --sim: the network systems' carving of the seen free space (as `grasp`).
    #[command(flatten)]
    carve: GraspCarveArgs,
    /// Seed of views, noise and sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the report (summary and per-view rows) as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The paper's protocol in physics instead: each object grasped --rotations times, turned
    /// randomly about the up axis, one Kinect view each; the --top best grasps of every
    /// --systems system executed in the simulator on the true mesh; top-1 and top-K success per
    /// object and overall (--views is ignored; --pool is the verify-pool system's pool).
    #[arg(long)]
    sim: bool,
    /// With --sim: grasps of each object, each with a random turn about the up axis.
    #[arg(long, default_value_t = 10)]
    rotations: usize,
    /// With --sim: the systems to execute (comma-separated).
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [System::Network, System::Verify, System::VerifyPool, System::Plan])]
    systems: Vec<System>,
    #[command(flatten)]
    sim_flags: SimFlags,
}

/// Runs `eval grasp`.
pub fn run_eval(a: EvalGraspArgs) -> Result<()> {
    if a.sim {
        let (data, split, meshes, limit) = a.cases.parts();
        let objects = match (data, meshes) {
            (Some(data), _) => SimObjects::Dataset { data: data.into(), split: split.into() },
            (None, Some(dir)) => SimObjects::Meshes(dir.into()),
            (None, None) => anyhow::bail!("eval grasp --sim needs --data or --meshes"),
        };
        let o = SimEvalOptions {
            objects,
            limit,
            rotations: a.rotations,
            n: a.n,
            top: a.top,
            pool: if a.pool == 0 { 50 } else { a.pool },
            resolution: a.resolution,
            carve_margin: a.carve.carve_margin,
            seed: a.seed,
            systems: a.systems.clone(),
            params: a.sim_flags.params()?,
        };
        return crate::cmd::eval_sim::run(&a.models, &o, a.out.as_deref());
    }
    util::check_outputs(a.out.as_deref())?;
    let pipeline = GraspPipeline::new(PipelineOptions { models: a.models.clone(), ..Default::default() })?;
    let o = GraspEvalOptions {
        cases: a.cases.options(a.views, a.seed),
        n: a.n,
        top: a.top,
        pool: a.pool,
        resolution: a.resolution,
        seed: a.seed,
    };
    let pb = util::progress(0, "evaluating");
    let e = evaluate(&pipeline, &o, &util::tick(&pb))?;
    pb.finish_and_clear();
    println!("{}", e.table(&o));
    if let Some(out) = &a.out {
        util::write_json(&serde_json::json!({"summary": e.summary(&o), "rows": e.rows}), Some(out))?;
    }
    skipped_policy(e.skipped, a.cases.keep_going)
}
