//! `shapegrasp demo`: the whole pipeline on an embedded scene, with the shipped weights.
//!
//! A procedural object (default: a mug) stands on a table; a Kinect-like camera at a robot
//! head's height looks at it; the simulated Kinect depth goes through table removal, shape
//! completion and the two-stage grasp network; since the truth is known, the completion is scored
//! (IoU, Chamfer-L1) and the top grasps are verified on the true mesh (finger closing, epsilon,
//! collision). Everything is written to `--out`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use shapegrasp_geometry::io::point_cloud::save_point_cloud_ply;
use shapegrasp_geometry::io::save_mesh;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::metrics::{ShapeEvalOptions, evaluate_shape};
use shapegrasp_geometry::{Mesh, primitives};
use shapegrasp_hand::render::{Camera as ViewCamera, render, write_png};
use shapegrasp_objects::{Category, MeshOptions, generate};
use shapegrasp_planner::format::GraspRecord;
use shapegrasp_planner::plan::RobustnessParams;
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::depth::save_depth_preview;
use shapegrasp_sensor::kinect::SensorMode;

use crate::cmd::completion::DEFAULT_MODEL as DEFAULT_COMPLETION;
use crate::cmd::grasp::{
    DEFAULT_GRASP_MODEL, DEFAULT_HAND, PipelineOptions, load_models, record_collision_free, record_pose,
    run_pipeline, screening_planner, verify_on,
};
use crate::{pipeline, util};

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
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
    /// Completion model directory.
    #[arg(long, default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// Grasp model directory.
    #[arg(long, default_value = DEFAULT_GRASP_MODEL)]
    model: PathBuf,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Grasps written, and checked on the true mesh for the report.
    #[arg(long, default_value_t = 10)]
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

#[derive(Serialize)]
struct Report {
    object: String,
    seed: u64,
    timings: std::collections::BTreeMap<String, f64>,
    completion: CompletionReport,
    grasps: GraspReport,
}

#[derive(Serialize)]
struct CompletionReport {
    iou: f64,
    chamfer_l1: f64,
    f1: f64,
    cloud_points: usize,
    triangles: usize,
}

#[derive(Serialize)]
struct GraspReport {
    /// Written grasps executed in the simulator on the true mesh, and how many lifted it.
    simulated: usize,
    lifted: usize,
    /// Whether the best written grasp lifted the object.
    top1_lifted: bool,
    predicted: usize,
    verified: usize,
    force_closure_rate: f64,
    collision_free_rate: f64,
    approach_free_rate: f64,
    refined_collision_free_rate: f64,
    mean_epsilon: f64,
    mean_robust_quality: f64,
}

/// The robot-head camera: 0.8 m from the object, 40 degrees above the table, azimuth from the
/// seed.
fn head_camera(target: Vec3, seed: u64) -> Result<Camera> {
    let az = (seed % 8) as f32 * std::f32::consts::FRAC_PI_4 - std::f32::consts::FRAC_PI_2;
    let el = 40f32.to_radians();
    let eye = target + 0.8 * Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    Ok(Camera::kinect_v1(look_at(eye, target, Vec3::Z)?))
}

/// Runs `demo`.
pub fn run(a: DemoArgs) -> Result<()> {
    let category =
        Category::from_name(&a.object).with_context(|| format!("--object {}: unknown category", a.object))?;
    let t = Instant::now();
    let (cm, gm, hand) = load_models(&a.completion, &a.model, &a.hand)?;
    let load_s = t.elapsed().as_secs_f64();
    let object = generate(category, a.seed, &MeshOptions::default())?;
    let mesh = object.mesh;
    let target = mesh.aabb().context("empty object mesh")?.center();
    let camera = head_camera(Vec3::new(0.0, 0.0, target.z), a.seed)?;
    let (depth, gt) = pipeline::simulate_on_table(&mesh, &camera, SensorMode::Kinect, a.seed)?;
    if depth.valid_count() == 0 {
        bail!("the simulated depth image is empty");
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    depth.save_png(&a.out.join("depth.png"), camera.depth_scale)?;
    save_depth_preview(&a.out.join("depth_preview.png"), &depth, None)?;
    camera.save(&a.out.join("camera.json"))?;
    save_mesh(&a.out.join("gt_mesh.ply"), &gt)?;

    // 64^3 as `complete`: the same accuracy as 128^3 with this model (docs/RESULTS.md) and a
    // quarter of the triangles for the grasp verification to close fingers on.
    let (n, resolution) = if a.small { (100, 32) } else { (a.n, 64) };
    let opts = PipelineOptions { n, top: a.top.max(1), verify: true, pool: a.pool, resolution, seed: a.seed };
    let mut run = run_pipeline(&depth, &camera, "demo depth", &cm, &gm, &hand, &opts)?;
    run.timings.insert("model_load_s".into(), load_s);
    run.file.timings = Some(run.timings.clone());
    let c = &run.completion;
    save_point_cloud_ply(&a.out.join("cloud.ply"), &c.encoded.cloud)?;
    if !c.mesh.faces.is_empty() {
        save_mesh(&a.out.join("mesh.ply"), &c.mesh)?;
    }
    util::write_json(&run.file, Some(&a.out.join("grasps.json")))?;

    let t = Instant::now();
    let eval = if a.small {
        ShapeEvalOptions { n_points: 5_000, n_volume: 50_000, ..Default::default() }
    } else {
        ShapeEvalOptions { n_points: 50_000, n_volume: 300_000, ..Default::default() }
    };
    let m = evaluate_shape(&c.mesh, &gt, &eval).context("scoring the completion")?;
    let truth = screening_planner(&hand, &gt, Some(0.0))?;
    let robust = RobustnessParams::default();
    let checks = verify_on(&truth, &hand, &run.predicted, Some(&robust), gm.meta().postures.as_deref())?;
    let written_free: Vec<bool> =
        run.file.grasps.iter().map(|r| record_collision_free(&hand, &truth, r)).collect::<Result<_>>()?;
    let eval_s = t.elapsed().as_secs_f64();
    // The written grasps executed in physics on the true mesh (default simulation settings).
    let t = Instant::now();
    let sim_params = shapegrasp_sim::SimParams::default();
    let sim_object = shapegrasp_sim::SimObject::new(&gt, "demo object", &sim_params)?;
    let executions = crate::cmd::sim::executions(&hand, &run.file, run.file.grasps.len())?;
    let trials = shapegrasp_sim::simulate_all(
        &hand,
        &shapegrasp_sim::Scene::new(&sim_object),
        &executions,
        &sim_params,
    )?;
    let sim_s = t.elapsed().as_secs_f64();
    let lifted = trials.iter().filter(|t| t.lifted()).count();
    let k = checks.len().max(1) as f64;
    let grasps = GraspReport {
        simulated: trials.len(),
        lifted,
        top1_lifted: trials.first().is_some_and(|t| t.lifted()),
        predicted: n,
        verified: checks.len(),
        force_closure_rate: checks.iter().filter(|(v, _)| v.epsilon > 0.0).count() as f64 / k,
        collision_free_rate: checks.iter().filter(|(v, _)| v.collision_free).count() as f64 / k,
        approach_free_rate: checks.iter().filter(|(v, _)| v.approach_free).count() as f64 / k,
        refined_collision_free_rate: written_free.iter().filter(|&&f| f).count() as f64 / k,
        mean_epsilon: checks.iter().map(|(v, _)| v.epsilon).sum::<f64>() / k,
        mean_robust_quality: checks.iter().map(|(v, _)| v.quality).sum::<f64>() / k,
    };

    let t = Instant::now();
    let (w, h) = if a.small { (160, 120) } else { (480, 360) };
    scene_picture(&a, &hand, &gt, &run.file.grasps, w, h)?;
    let picture_s = t.elapsed().as_secs_f64();

    let report = Report {
        object: format!("{} (seed {})", category.name(), a.seed),
        seed: a.seed,
        timings: run.timings.clone(),
        completion: CompletionReport {
            iou: m.iou,
            chamfer_l1: m.chamfer_l1,
            f1: m.surface_f1,
            cloud_points: c.encoded.cloud.len(),
            triangles: c.mesh.faces.len(),
        },
        grasps,
    };
    util::write_json(&report, Some(&a.out.join("report.json")))?;
    let tm = &run.timings;
    let g = |k: &str| tm.get(k).copied().unwrap_or(0.0);
    println!(
        "shapegrasp demo: a {} on a table, Kinect view from a robot head -> {}",
        category.name(),
        a.out.display()
    );
    println!(
        "  timings: cloud {:.3} s, encode {:.3} s, mesh {:.3} s, grid {:.3} s, grasp network ({} poses) {:.3} s \
         = depth -> mesh + grasps {:.3} s (model load {:.3} s; scoring {:.2} s, picture {:.2} s)",
        g("cloud_s"),
        g("encode_s"),
        g("mesh_s"),
        g("grid_s"),
        n,
        g("grasp_network_s"),
        g("depth_to_grasps_s"),
        load_s,
        eval_s,
        picture_s
    );
    println!(
        "  on the completed mesh: planner setup {:.3} s, {} best predictions screened {:.3} s, top {} verified \
         (fingers closed, epsilon, +-2 cm robustness) {:.3} s",
        g("verify_setup_s"),
        a.pool.min(n),
        g("screen_s"),
        a.top.max(1),
        g("verify_s")
    );
    println!(
        "  completion vs truth: IoU {:.1} %, Chamfer-L1 {:.4} (x10 {:.3}), F1 {:.1} % ({} cloud points)",
        100.0 * m.iou,
        m.chamfer_l1,
        10.0 * m.chamfer_l1,
        100.0 * m.surface_f1,
        c.encoded.cloud.len()
    );
    println!(
        "  top {} grasps on the true mesh: force closure {:.0} %, predicted fingers collision-free {:.0} %, \
         open-hand approach collision-free {:.0} %, written grasps (fingers closed onto the completed mesh) \
         collision-free {:.0} %, mean epsilon {:.3}, mean robust quality {:.3}",
        report.grasps.verified,
        100.0 * report.grasps.force_closure_rate,
        100.0 * report.grasps.collision_free_rate,
        100.0 * report.grasps.approach_free_rate,
        100.0 * report.grasps.refined_collision_free_rate,
        report.grasps.mean_epsilon,
        report.grasps.mean_robust_quality
    );
    println!(
        "  in physics (rapier3d, true mesh, {:.2} kg, friction {}): {} of the {} written grasps lift the {} \
         (best-ranked grasp: {}) [{:.2} s]",
        sim_object.mass.mass(),
        sim_params.friction,
        lifted,
        trials.len(),
        category.name(),
        if report.grasps.top1_lifted { "lifts it" } else { "drops it" },
        sim_s
    );
    println!(
        "  wrote depth.png, depth_preview.png, camera.json, cloud.ply, mesh.ply, gt_mesh.ply, grasps.json, \
         scene.png, report.json"
    );
    Ok(())
}

/// `scene.png`: up to four panels, each the true object on the table with the hand at one of the
/// best written grasps (joints closed onto the completed mesh, at their pose).
fn scene_picture(
    a: &DemoArgs,
    hand: &shapegrasp_hand::Hand,
    gt: &Mesh,
    grasps: &[GraspRecord],
    w: u32,
    h: u32,
) -> Result<()> {
    let b = gt.aabb().context("empty mesh")?;
    let mut table = primitives::cuboid(Vec3::new(0.4, 0.4, 0.02));
    table.transform(&Mat4::from_translation(Vec3::new(b.center().x, b.center().y, -0.01)));
    let panels = grasps.len().clamp(1, 4);
    let mut image = vec![0u8; (w * h * 3) as usize * panels];
    let row = (w * 3) as usize;
    for (p, g) in grasps.iter().take(panels).enumerate() {
        let q = hand.config_from_map(&g.joints)?;
        let (hm, _) = hand.mesh_at(&q, &record_pose(g))?;
        let parts = [(gt, [200, 170, 120]), (&table, [150, 150, 160]), (&hm, [70, 110, 200])];
        let lo = b.min.min(hm.aabb().map(|x| x.min).unwrap_or(b.min));
        let hi = b.max.max(hm.aabb().map(|x| x.max).unwrap_or(b.max));
        let cam = ViewCamera::framing(lo, hi, Vec3::new(1.0, -0.8, 0.7), Vec3::Z);
        let rgb = render(&parts, &cam, w, h)?;
        // Panels side by side: copy row by row into the wide image.
        for y in 0..h as usize {
            let dst = y * row * panels + p * row;
            image[dst..dst + row].copy_from_slice(&rgb[y * row..(y + 1) * row]);
        }
    }
    write_png(&a.out.join("scene.png"), &image, w * panels as u32, h)?;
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
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Object category of the scene.
    #[arg(long, default_value = "mug")]
    object: String,
    /// Hand poses sampled from stage 1.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Mesh extraction resolution.
    #[arg(long, default_value_t = 64)]
    resolution: usize,
    /// Completion model directory.
    #[arg(long, default_value = DEFAULT_COMPLETION)]
    completion: PathBuf,
    /// Grasp model directory.
    #[arg(long, default_value = DEFAULT_GRASP_MODEL)]
    model: PathBuf,
    /// The hand.
    #[arg(long, default_value = DEFAULT_HAND)]
    hand: PathBuf,
}

/// Runs `bench pipeline`: the demo scene's depth image -> mesh + ranked grasps, `runs` times;
/// prints the median and min of every stage (the speed targets: depth -> mesh <= 0.3 s, depth
/// -> mesh + 1000 grasps <= 0.5 s on 2 cores).
pub fn run_bench(a: BenchArgs) -> Result<()> {
    let category =
        Category::from_name(&a.object).with_context(|| format!("--object {}: unknown category", a.object))?;
    let (cm, gm, hand) = load_models(&a.completion, &a.model, &a.hand)?;
    let mesh = generate(category, 0, &MeshOptions::default())?.mesh;
    let target = mesh.aabb().context("empty object mesh")?.center();
    let camera = head_camera(Vec3::new(0.0, 0.0, target.z), 0)?;
    let (depth, _) = pipeline::simulate_on_table(&mesh, &camera, SensorMode::Kinect, 0)?;
    let opts =
        PipelineOptions { n: a.n, top: 100, verify: false, pool: 0, resolution: a.resolution, seed: 0 };
    let mut all: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    for i in 0..=a.runs {
        let run = run_pipeline(&depth, &camera, "bench depth", &cm, &gm, &hand, &opts)?;
        if i == 0 {
            continue; // warm-up
        }
        let t = &run.timings;
        let to_mesh = t["cloud_s"] + t["encode_s"] + t["mesh_s"];
        all.entry("depth_to_mesh_s".into()).or_default().push(to_mesh);
        for (k, v) in run.timings {
            all.entry(k).or_default().push(v);
        }
    }
    println!(
        "bench pipeline: {} scene, {} poses, mesh resolution {}, {} runs, {} rayon threads",
        category.name(),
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
