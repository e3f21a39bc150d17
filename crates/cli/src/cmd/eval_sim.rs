//! `eval grasp --sim`: the paper's protocol of physical grasp success. Every test object is
//! grasped `rotations` times (default 10), each time turned randomly about the up axis, seen
//! from one random Kinect view; each system's grasps are executed in the simulator on the TRUE
//! mesh. Top-1: the best-ranked grasp lifts the object (the paper's 95.2 % over 660 grasps);
//! top-10: the share of the ten best that lift.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use rand::RngExt;
use serde::Serialize;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::Mat4;
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::plan::{PlanParams, plan_object};
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::views::{ViewSampling, bounding_radius, hemisphere_views, resting_pose};
use shapegrasp_sim::{Scene, SimObject, SimParams, simulate_all};

use shapegrasp::complete::{object_cloud, simulate_on_table};
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions};

use crate::cmd::plan::rank_by_simulation;
use crate::cmd::sim::executions;
use crate::util;

/// A system whose grasps are executed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum System {
    /// The grasp network alone, ranked by its predicted quality (the paper's mode).
    Network,
    /// `grasp --verify`: the 10 best predictions closed onto the completed mesh and re-ranked.
    Verify,
    /// `grasp --verify --pool 50`: 50 predictions screened on the completed mesh first.
    VerifyPool,
    /// `plan` on the true mesh: the label source, an upper bound of what the networks learn.
    Plan,
    /// `plan --sim-robust` on the true mesh: the planner's grasps re-ranked by epsilon x the
    /// share of simulated trials under the six +-2 cm shifts that lift.
    PlanSim,
}

impl System {
    fn name(self) -> &'static str {
        match self {
            System::Network => "network",
            System::Verify => "verify",
            System::VerifyPool => "verify-pool",
            System::Plan => "plan (true mesh)",
            System::PlanSim => "plan --sim-robust (true mesh)",
        }
    }
}

/// What `eval grasp --sim` needs from its flags.
pub struct SimEval<'a> {
    /// The models and the hand.
    pub models: &'a ModelPaths,
    /// A dataset of `data make` (its `split`'s objects), or
    pub data: Option<&'a Path>,
    /// the split of `data`;
    pub split: &'a str,
    /// a folder of meshes in metres.
    pub meshes: Option<&'a Path>,
    /// At most this many objects.
    pub limit: Option<usize>,
    /// Grasps of each object (random turns about the up axis).
    pub rotations: usize,
    /// Poses sampled from stage 1.
    pub n: usize,
    /// Grasps executed per system and scene (top-K).
    pub top: usize,
    /// Screening pool of the `verify-pool` system.
    pub pool: usize,
    /// Mesh extraction resolution of the completion.
    pub resolution: usize,
    /// Seed of turns, views, noise, sampling and planning.
    pub seed: u64,
    /// The systems to run.
    pub systems: Vec<System>,
    /// Simulation settings.
    pub params: SimParams,
    /// JSON report.
    pub out: Option<&'a Path>,
}

/// One scene (object, turn) and system.
#[derive(Serialize)]
struct Row {
    object: String,
    rotation: usize,
    angle: f32,
    system: System,
    /// Grasps the system returned (at most top).
    grasps: usize,
    /// Whether the best-ranked grasp lifted the object.
    top1: bool,
    /// Share of the executed grasps that lifted it.
    topk: f64,
    /// Outcomes of the executed grasps, best first.
    outcomes: Vec<shapegrasp_sim::Outcome>,
    /// Time of the system itself (s; perception and planning, not the simulation).
    seconds: f64,
}

/// An object to evaluate: its name and how to load its mesh (metres).
type ObjectSource = (String, Box<dyn Fn() -> Result<Mesh>>);

/// The object meshes to evaluate.
fn objects(e: &SimEval) -> Result<Vec<ObjectSource>> {
    let mut out: Vec<ObjectSource> = Vec::new();
    if let Some(data) = e.data {
        let ds = std::sync::Arc::new(Dataset::open(data, e.split, InputDepth::Kinect, Some(1))?);
        let n = e.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
        for o in 0..n {
            let ds = ds.clone();
            out.push((ds.objects[o].id.clone(), Box::new(move || Ok(ds.world_mesh(o, 0)?))));
        }
    } else if let Some(dir) = e.meshes {
        let files = shapegrasp::eval::mesh_files(dir, e.limit)?;
        for f in files {
            let name = f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
            out.push((name, Box::new(move || Ok(load_mesh(&f)?))));
        }
    } else {
        bail!("eval grasp --sim needs --data or --meshes");
    }
    Ok(out)
}

/// `mesh` turned by `angle` about the vertical through its bounding-box centre.
fn turned(mesh: &Mesh, angle: f32) -> Result<Mesh> {
    let c = mesh.aabb().context("empty mesh")?.center();
    let m = Mat4::from_translation(c) * Mat4::from_rotation_z(angle) * Mat4::from_translation(-c);
    Ok(mesh.transformed(&m))
}

/// Runs the protocol and prints the per-object and overall tables.
pub fn run(e: SimEval) -> Result<()> {
    if e.rotations == 0 || e.top == 0 || e.systems.is_empty() {
        bail!("--rotations, --top and --systems must not be empty or zero");
    }
    e.params.validate()?;
    let pipeline =
        GraspPipeline::new(PipelineOptions { models: e.models.clone(), ..PipelineOptions::default() })?;
    let hand = pipeline.hand();
    let objs = objects(&e)?;
    let mut systems = e.systems.clone();
    systems.sort();
    systems.dedup();
    let mut rows: Vec<Row> = Vec::new();
    let mut skipped = Vec::new();
    let pb = util::progress((objs.len() * e.rotations) as u64, "simulating grasps");
    for (oi, (name, load)) in objs.iter().enumerate() {
        let mesh = match load() {
            Ok(m) => m,
            Err(err) => {
                tracing::warn!("{name}: skipped: {err:#}");
                skipped.push(name.clone());
                pb.inc(e.rotations as u64);
                continue;
            }
        };
        for k in 0..e.rotations {
            pb.inc(1);
            let mut r = rng::stream(e.seed, (oi * 1000 + k) as u64);
            let angle = r.random::<f32>() * std::f32::consts::TAU;
            let scene_seed: u64 = r.random();
            let scene = (|| -> Result<_> {
                let rotated = turned(&mesh, angle)?;
                let pose = resting_pose(&rotated, 0.0)?;
                let target = pose.transform_point3(rotated.aabb().context("empty mesh")?.center());
                let cams = hemisphere_views(
                    target,
                    bounding_radius(&rotated),
                    1,
                    scene_seed,
                    &ViewSampling::default(),
                )?;
                let camera = Camera::kinect_v1(cams[0]);
                let (depth, world) = simulate_on_table(&rotated, &camera, SensorMode::Kinect, scene_seed)?;
                let what = format!("{name} turn {k}");
                let (cloud, table_z) = object_cloud(&depth, &camera, &what, scene_seed)?;
                Ok((world, cloud, table_z))
            })();
            let (world, cloud, table_z) = match scene {
                Ok(s) => s,
                Err(err) => {
                    tracing::warn!("{name} turn {k}: skipped: {err:#}");
                    skipped.push(format!("{name} turn {k}"));
                    continue;
                }
            };
            // One failing scene (a degenerate mesh for the simulator, an empty completion under
            // --verify) is reported and skipped; the others still count.
            let scene_rows = (|| -> Result<Vec<Row>> {
                let mut out = Vec::new();
                let object = SimObject::new(&world, name, &e.params)?;
                let sim_scene = Scene::new(&object);
                for &system in &systems {
                    let t = Instant::now();
                    let file: GraspFile = match system {
                        System::Plan | System::PlanSim => {
                            let params = PlanParams {
                                num_grasps: e.top,
                                chains: (e.top * 12).div_ceil(5).max(8),
                                ..PlanParams::default()
                            };
                            let mut file = plan_object(&world, Some(0.0), hand, &params, scene_seed)
                                .with_context(|| format!("planning on {name}"))?
                                .file;
                            if system == System::PlanSim {
                                rank_by_simulation(
                                    hand,
                                    &world,
                                    name,
                                    Some(0.0),
                                    &mut file,
                                    &e.params,
                                    0.02,
                                )?;
                            }
                            file
                        }
                        _ => {
                            let opts = PipelineOptions {
                                n: e.n,
                                top: e.top,
                                verify: system != System::Network,
                                pool: if system == System::VerifyPool { e.pool } else { 0 },
                                resolution: e.resolution,
                                seed: scene_seed,
                                ..PipelineOptions::default()
                            };
                            pipeline.grasp_cloud_with(cloud.clone(), table_z, &opts)?.grasps
                        }
                    };
                    let seconds = t.elapsed().as_secs_f64();
                    let grasps = executions(hand, &file, e.top)?;
                    let trials = simulate_all(hand, &sim_scene, &grasps, &e.params)?;
                    let lifted = trials.iter().filter(|t| t.lifted()).count();
                    out.push(Row {
                        object: name.clone(),
                        rotation: k,
                        angle,
                        system,
                        grasps: trials.len(),
                        top1: trials.first().is_some_and(|t| t.lifted()),
                        topk: if trials.is_empty() { 0.0 } else { lifted as f64 / trials.len() as f64 },
                        outcomes: trials.iter().map(|t| t.outcome).collect(),
                        seconds,
                    });
                }
                Ok(out)
            })();
            match scene_rows {
                Ok(r) => rows.extend(r),
                Err(err) => {
                    tracing::warn!("{name} turn {k}: skipped: {err:#}");
                    skipped.push(format!("{name} turn {k}"));
                }
            }
        }
    }
    pb.finish_and_clear();
    if rows.is_empty() {
        bail!("no scene could be evaluated ({} skipped)", skipped.len());
    }
    // Per object and overall, per system: top-1 and top-K success.
    let mut per_object: BTreeMap<(String, System), (usize, usize, f64)> = BTreeMap::new();
    for r in &rows {
        let e = per_object.entry((r.object.clone(), r.system)).or_default();
        e.0 += 1;
        e.1 += r.top1 as usize;
        e.2 += r.topk;
    }
    let names: Vec<String> = {
        let mut v: Vec<String> = rows.iter().map(|r| r.object.clone()).collect();
        v.dedup();
        v
    };
    let head: Vec<String> = systems.iter().map(|s| format!("{} top-1 | top-{}", s.name(), e.top)).collect();
    println!("| object | {} |", head.join(" | "));
    println!("|---|{}", "---|---|".repeat(systems.len()));
    for n in &names {
        let cells: Vec<String> = systems
            .iter()
            .map(|&s| match per_object.get(&(n.clone(), s)) {
                Some(&(c, t1, tk)) => format!("{}/{} | {:.0} %", t1, c, 100.0 * tk / c as f64),
                None => "- | -".into(),
            })
            .collect();
        println!("| {n} | {} |", cells.join(" | "));
    }
    let mut summary = serde_json::Map::new();
    let mut cells = Vec::new();
    for &s in &systems {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.system == s).collect();
        let n = rs.len().max(1) as f64;
        let top1 = rs.iter().filter(|r| r.top1).count() as f64 / n;
        let topk = rs.iter().map(|r| r.topk).sum::<f64>() / n;
        let secs = rs.iter().map(|r| r.seconds).sum::<f64>() / n;
        cells.push(format!("**{:.1} %** | {:.1} %", 100.0 * top1, 100.0 * topk));
        summary.insert(
            s.name().to_string(),
            serde_json::json!({"scenes": rs.len(), "top1": top1, "topk": topk, "seconds_per_scene": secs}),
        );
    }
    println!("| **all ({} scenes)** | {} |", rows.len() / systems.len(), cells.join(" | "));
    println!(
        "{} objects x {} turns, one Kinect view each, top {} executed on the true meshes ({} skipped)",
        names.len(),
        e.rotations,
        e.top,
        skipped.len()
    );
    if let Some(out) = e.out {
        let report = serde_json::json!({
            "summary": summary, "rotations": e.rotations, "top": e.top, "pool": e.pool, "poses": e.n,
            "seed": e.seed, "skipped": skipped, "params": e.params, "rows": rows,
        });
        util::write_json(&report, Some(out))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::math::Vec3;

    #[test]
    fn turning_keeps_the_box_centre_and_turns_about_z() {
        let m = shapegrasp_geometry::primitives::cuboid(Vec3::new(0.2, 0.1, 0.05))
            .transformed(&Mat4::from_translation(Vec3::new(0.3, -0.1, 0.025)));
        let t = turned(&m, std::f32::consts::FRAC_PI_2).unwrap();
        let (a, b) = (m.aabb().unwrap(), t.aabb().unwrap());
        assert!((a.center() - b.center()).length() < 1e-5);
        assert!((b.extent() - Vec3::new(0.1, 0.2, 0.05)).length() < 1e-5, "{:?}", b.extent());
    }
}
