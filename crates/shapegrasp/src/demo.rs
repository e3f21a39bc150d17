//! The whole pipeline on a built-in scene, with a known truth: a procedural object (default: a
//! mug) stands on a table; a Kinect-like camera at a robot head's height looks at it; the
//! simulated Kinect depth goes through table removal, shape completion and the two-stage grasp
//! network; the completion is scored against the true mesh (IoU, Chamfer-L1) and the top grasps
//! are checked there (finger closing, epsilon, collision). Also the scene of `bench pipeline`.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Instant;

use serde::Serialize;
use shapegrasp_geometry::math::{Mat4, Vec3};
use shapegrasp_geometry::metrics::{ShapeEvalOptions, ShapeMetrics, evaluate_shape};
use shapegrasp_geometry::{Mesh, primitives};
use shapegrasp_hand::Hand;
use shapegrasp_hand::render::{Camera as ViewCamera, render};
use shapegrasp_objects::{Category, MeshOptions, generate};
use shapegrasp_planner::format::GraspRecord;
use shapegrasp_planner::plan::RobustnessParams;
use shapegrasp_planner::verify::{record_collision_free, record_pose, screening_planner, verify_on};
use shapegrasp_sensor::camera::look_at;
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::{Camera, DepthImage};

use crate::complete::{View, simulate_on_table};
use crate::error::{Context, Result, bail};
use crate::pipeline::{GraspPipeline, GraspRun, ModelPaths, PipelineOptions, candidates};

/// The demo scene: the true object on the table (world frame) and the simulated view of it.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The object's category.
    pub category: Category,
    /// The object mesh resting on the table z = 0 (world, m).
    pub truth: Mesh,
    /// The robot-head camera.
    pub camera: Camera,
    /// Its simulated Kinect depth.
    pub depth: DepthImage,
}

/// The scene of `category` (a name: box, can, bottle, bowl, mug, ...) for `seed`: the object's
/// shape, the camera azimuth and the sensor noise all follow the seed.
pub fn scene(category: &str, seed: u64) -> Result<Scene> {
    let category =
        Category::from_name(category).with_context(|| format!("--object {category}: unknown category"))?;
    let mesh = generate(category, seed, &MeshOptions::default())?.mesh;
    let target = mesh.aabb().context("empty object mesh")?.center();
    let camera = head_camera(Vec3::new(0.0, 0.0, target.z), seed)?;
    let (depth, truth) = simulate_on_table(&mesh, &camera, SensorMode::Kinect, seed)?;
    if depth.valid_count() == 0 {
        bail!("the simulated depth image is empty");
    }
    Ok(Scene { category, truth, camera, depth })
}

/// The robot-head camera: 0.8 m from the object, 40 degrees above the table, azimuth from the
/// seed.
fn head_camera(target: Vec3, seed: u64) -> Result<Camera> {
    let az = (seed % 8) as f32 * std::f32::consts::FRAC_PI_4 - std::f32::consts::FRAC_PI_2;
    let el = 40f32.to_radians();
    let eye = target + 0.8 * Vec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    Ok(Camera::kinect_v1(look_at(eye, target, Vec3::Z)?))
}

/// Options of [`run`] (the `demo` flags).
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Debug)]
pub struct DemoOptions {
    /// Object category of the embedded scene (box, can, bottle, bowl, mug, cup, plate, ellipsoid,
    /// cone, torus, banana, tool, superquadric).
    #[cfg_attr(feature = "clap", arg(long, default_value = "mug"))]
    pub object: String,
    /// Seed of the object's shape, the view, the sensor noise and the grasp sampling.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0))]
    pub seed: u64,
    /// Which models and hand.
    #[cfg_attr(feature = "clap", command(flatten))]
    pub models: ModelPaths,
    /// Hand poses sampled from stage 1.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 1000, value_parser = crate::args::positive))]
    pub n: usize,
    /// Grasps written, and checked on the true mesh for the report.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 10, value_parser = crate::args::positive))]
    pub top: usize,
    /// Best predictions screened on the completed mesh (fingers closed, epsilon) before the
    /// --top best of them are verified and written, as `grasp --verify --pool`; 0: no
    /// screening (the --top best predictions).
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 50))]
    pub pool: usize,
    /// Small settings for tests: 100 poses, 32^3 mesh extraction, few metric points, small
    /// picture.
    #[cfg_attr(feature = "clap", arg(long))]
    pub small: bool,
}

/// The completion against the truth.
#[derive(Serialize, Clone, Debug)]
pub struct CompletionReport {
    /// Volumetric IoU.
    pub iou: f64,
    /// Chamfer-L1 (normalised frame of the truth).
    pub chamfer_l1: f64,
    /// Surface F1.
    pub f1: f64,
    /// Points of the segmented cloud.
    pub cloud_points: usize,
    /// Triangles of the completed mesh.
    pub triangles: usize,
}

/// The top grasps checked on the true mesh.
#[derive(Serialize, Clone, Debug)]
pub struct GraspReport {
    /// Written grasps executed in the simulator on the true mesh.
    pub simulated: usize,
    /// How many of them lifted it.
    pub lifted: usize,
    /// Whether the best written grasp lifted the object.
    pub top1_lifted: bool,
    /// Poses sampled.
    pub predicted: usize,
    /// Grasps checked.
    pub verified: usize,
    /// Fraction in force closure on the truth (fingers closed from the predicted pose).
    pub force_closure_rate: f64,
    /// Fraction whose predicted configuration is collision-free.
    pub collision_free_rate: f64,
    /// Fraction whose open-hand approach is collision-free.
    pub approach_free_rate: f64,
    /// Fraction of the written grasps (closed onto the completion) collision-free on the truth.
    pub refined_collision_free_rate: f64,
    /// Mean epsilon.
    pub mean_epsilon: f64,
    /// Mean robust quality.
    pub mean_robust_quality: f64,
}

/// `report.json` of the demo.
#[derive(Serialize, Clone, Debug)]
pub struct Report {
    /// `"mug (seed 0)"`.
    pub object: String,
    /// The seed.
    pub seed: u64,
    /// Stage timings of the pipeline.
    pub timings: BTreeMap<String, f64>,
    /// The completion.
    pub completion: CompletionReport,
    /// The grasps.
    pub grasps: GraspReport,
}

/// Everything the demo made.
pub struct Demo {
    /// The scene.
    pub scene: Scene,
    /// The pipeline's run (timings include the model load).
    pub run: GraspRun,
    /// The hand.
    pub hand: Hand,
    /// The completion's shape metrics against the truth.
    pub metrics: ShapeMetrics,
    /// The report.
    pub report: Report,
    /// Time of scoring and checking on the truth, s.
    pub eval_s: f64,
    /// `scene.png`: up to four panels side by side (RGB, `picture_size`).
    pub picture: Vec<u8>,
    /// Width and height of `picture`.
    pub picture_size: (u32, u32),
    /// Time of the picture, s.
    pub picture_s: f64,
    /// Mass of the simulated object (kg) and the friction coefficient of the simulation.
    pub sim_object: (f32, f32),
    /// Time of the simulation, s.
    pub sim_s: f64,
}

impl Demo {
    /// The 3-D scene: the object cloud, the completed mesh, the true mesh and the hand at
    /// every written grasp, coloured by quality (see [`crate::export`]).
    pub fn scene_3d(&self) -> shapegrasp_export::ResultScene<'_> {
        shapegrasp_export::ResultScene {
            cloud: Some(self.run.cloud()),
            completion: Some(self.run.mesh()),
            truth: Some(&self.scene.truth),
            grasps: Some((&self.hand, &self.run.grasps)),
            top: self.run.grasps.grasps.len(),
        }
    }

    /// Writes [`Demo::scene_3d`] to `path` as binary glTF, atomically.
    pub fn write_glb(&self, path: &std::path::Path) -> Result<()> {
        Ok(self.scene_3d().write(path)?)
    }

    /// Writes the demo's files into the folder `out` (created): depth.png, depth_preview.png,
    /// camera.json, gt_mesh.ply, cloud.ply, mesh.ply, grasps.json, scene.png, scene.glb,
    /// report.json.
    pub fn write(&self, out: &std::path::Path) -> Result<()> {
        use shapegrasp_geometry::io::{point_cloud::save_point_cloud_ply, save_mesh};
        let (s, c) = (&self.scene, &self.run.completion);
        std::fs::create_dir_all(out).map_err(|e| shapegrasp_geometry::GeometryError::io(out, e))?;
        s.depth.save_png(&out.join("depth.png"), s.camera.depth_scale)?;
        shapegrasp_sensor::depth::save_depth_preview(&out.join("depth_preview.png"), &s.depth, None)?;
        s.camera.save(&out.join("camera.json"))?;
        save_mesh(&out.join("gt_mesh.ply"), &s.truth)?;
        save_point_cloud_ply(&out.join("cloud.ply"), c.cloud())?;
        // The pipeline refuses an empty completion when verifying, so the mesh has faces.
        save_mesh(&out.join("mesh.ply"), &c.mesh)?;
        crate::tools::write_json(&out.join("grasps.json"), &self.run.grasps)?;
        shapegrasp_hand::render::write_png(
            &out.join("scene.png"),
            &self.picture,
            self.picture_size.0,
            self.picture_size.1,
        )?;
        self.write_glb(&out.join("scene.glb"))?;
        crate::tools::write_json(&out.join("report.json"), &self.report)
    }

    /// What `demo` prints: timings, the completion against the truth, the grasps checked
    /// there, and the files written to `out`.
    pub fn summary(&self, out: &std::path::Path, o: &DemoOptions) -> String {
        let mut w = String::new();
        let (tm, m, r, s, c) =
            (&self.run.timings, &self.metrics, &self.report.grasps, &self.scene, &self.run.completion);
        let n = r.predicted;
        let _ = writeln!(
            w,
            "shapegrasp demo: a {} on a table, Kinect view from a robot head -> {}",
            s.category.name(),
            out.display()
        );
        let _ = writeln!(
            w,
            "  timings: cloud {:.3} s, encode {:.3} s, mesh {:.3} s, grid {:.3} s, grasp network ({} poses) {:.3} s \
         = depth -> mesh + grasps {:.3} s (model load {:.3} s; scoring {:.2} s, picture {:.2} s)",
            tm.cloud_s,
            tm.encode_s,
            tm.mesh_s,
            tm.grid_s.unwrap_or(0.0),
            n,
            tm.grasp_network_s.unwrap_or(0.0),
            tm.depth_to_grasps_s(),
            tm.model_load_s.unwrap_or(0.0),
            self.eval_s,
            self.picture_s
        );
        let _ = writeln!(
            w,
            "  on the completed mesh: planner setup {:.3} s, {} best predictions screened {:.3} s, top {} verified \
         (fingers closed, epsilon, +-2 cm robustness) {:.3} s",
            tm.verify_setup_s.unwrap_or(0.0),
            o.pool.min(n),
            tm.screen_s.unwrap_or(0.0),
            o.top.max(1),
            tm.verify_s.unwrap_or(0.0)
        );
        let _ = writeln!(
            w,
            "  completion vs truth: IoU {:.1} %, Chamfer-L1 {:.4} (x10 {:.3}), F1 {:.1} % ({} cloud points)",
            100.0 * m.iou,
            m.chamfer_l1,
            10.0 * m.chamfer_l1,
            100.0 * m.surface_f1,
            c.cloud().len()
        );
        let _ = writeln!(
            w,
            "  top {} grasps on the true mesh: force closure {:.0} %, predicted fingers collision-free {:.0} %, \
         open-hand approach collision-free {:.0} %, written grasps (fingers closed onto the completed mesh) \
         collision-free {:.0} %, mean epsilon {:.3}, mean robust quality {:.3}",
            r.verified,
            100.0 * r.force_closure_rate,
            100.0 * r.collision_free_rate,
            100.0 * r.approach_free_rate,
            100.0 * r.refined_collision_free_rate,
            r.mean_epsilon,
            r.mean_robust_quality
        );
        let _ = writeln!(
            w,
            "  in physics (rapier3d, true mesh, {:.2} kg, friction {}): {} of the {} written grasps lift the {} \
             (best-ranked grasp: {}) [{:.2} s]",
            self.sim_object.0,
            self.sim_object.1,
            r.lifted,
            r.simulated,
            s.category.name(),
            if r.top1_lifted { "lifts it" } else { "drops it" },
            self.sim_s
        );
        let _ = writeln!(
            w,
            "  wrote depth.png, depth_preview.png, camera.json, cloud.ply, mesh.ply, gt_mesh.ply, grasps.json, \
         scene.png, scene.glb (3-D: cloud, meshes, hands), report.json"
        );
        w
    }
}

/// Runs the demo: scene, pipeline with verification, scoring on the truth, picture.
pub fn run(o: &DemoOptions) -> Result<Demo> {
    let scene = scene(&o.object, o.seed)?;
    // 64^3 as `complete`: the same accuracy as 128^3 with this model (docs/RESULTS.md) and a
    // quarter of the triangles for the grasp verification to close fingers on.
    let (n, resolution) = if o.small { (100, 32) } else { (o.n, 64) };
    let opts = PipelineOptions {
        models: o.models.clone(),
        n,
        top: o.top.max(1),
        verify: true,
        close: 0,
        pool: o.pool,
        sim_check: 0,
        mass: None,
        resolution,
        carve_margin: None,
        seed: o.seed,
    };
    let pipeline = GraspPipeline::new(opts)?;
    let view = View { depth: scene.depth.clone(), camera: scene.camera, name: "demo depth".into() };
    let run = pipeline.grasp_view(&view)?;
    let hand = pipeline.hand();
    let t = Instant::now();
    let eval = if o.small {
        ShapeEvalOptions { n_points: 5_000, n_volume: 50_000, ..Default::default() }
    } else {
        ShapeEvalOptions { n_points: 50_000, n_volume: 300_000, ..Default::default() }
    };
    let m = evaluate_shape(&run.completion.mesh, &scene.truth, &eval).context("scoring the completion")?;
    let truth = screening_planner(hand, &scene.truth, Some(0.0))?;
    let robust = RobustnessParams::default();
    let known = pipeline.predictor().meta().postures.as_deref();
    let checks = verify_on(&truth, hand, &candidates(&run.predicted), Some(&robust), known)?;
    let written_free: Vec<bool> =
        run.grasps.grasps.iter().map(|r| record_collision_free(hand, &truth, r)).collect::<Result<_, _>>()?;
    let eval_s = t.elapsed().as_secs_f64();
    // The written grasps executed in physics on the true mesh (default simulation settings).
    let t = Instant::now();
    let sim_params = shapegrasp_sim::SimParams::default();
    let sim_object = shapegrasp_sim::SimObject::new(&scene.truth, "demo object", &sim_params)?;
    let executions: Vec<shapegrasp_sim::Execution> = (run.grasps.grasps.iter().enumerate())
        .map(|(i, r)| shapegrasp_sim::Execution::from_record(hand, r, i))
        .collect::<Result<_, _>>()?;
    let trials = shapegrasp_sim::simulate_all(
        hand,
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
    let (w, h) = if o.small { (160, 120) } else { (480, 360) };
    let (picture, panels) = scene_picture(hand, &scene.truth, &run.grasps.grasps, w, h)?;
    let picture_s = t.elapsed().as_secs_f64();
    let c = &run.completion;
    let report = Report {
        object: format!("{} (seed {})", scene.category.name(), o.seed),
        seed: o.seed,
        timings: run.timings.to_map(),
        completion: CompletionReport {
            iou: m.iou,
            chamfer_l1: m.chamfer_l1,
            f1: m.surface_f1,
            cloud_points: c.cloud().len(),
            triangles: c.mesh.faces.len(),
        },
        grasps,
    };
    let hand = hand.clone();
    Ok(Demo {
        scene,
        run,
        hand,
        metrics: m,
        report,
        eval_s,
        picture,
        picture_size: (w * panels, h),
        picture_s,
        sim_object: (sim_object.mass.mass(), sim_params.friction),
        sim_s,
    })
}

/// Up to four panels side by side, each the true object on the table with the hand at one of
/// the best written grasps (joints closed onto the completed mesh, at their pose). Returns the
/// RGB image and the number of panels.
fn scene_picture(hand: &Hand, gt: &Mesh, grasps: &[GraspRecord], w: u32, h: u32) -> Result<(Vec<u8>, u32)> {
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
    Ok((image, panels as u32))
}

/// The pipeline on `scene`'s depth image `runs` times after one warm-up run: every stage's
/// times (`depth_to_mesh_s` and the keys of [`crate::Timings::to_map`] without the model load).
pub fn bench(pipeline: &GraspPipeline, scene: &Scene, runs: usize) -> Result<BTreeMap<String, Vec<f64>>> {
    let view = View { depth: scene.depth.clone(), camera: scene.camera, name: "bench depth".into() };
    let mut all: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for i in 0..=runs {
        let run = pipeline.grasp_view(&view)?;
        if i == 0 {
            continue; // warm-up
        }
        all.entry("depth_to_mesh_s".into()).or_default().push(run.timings.depth_to_mesh_s());
        let mut m = run.timings.to_map();
        m.remove("model_load_s");
        for (k, v) in m {
            all.entry(k).or_default().push(v);
        }
    }
    Ok(all)
}
