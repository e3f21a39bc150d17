//! Physical grasp success, the paper's protocol (`eval grasp --sim`): every test object is
//! grasped `rotations` times (default 10), each time turned randomly about the up axis, seen
//! from one random Kinect view; each system's grasps are executed in the simulator on the TRUE
//! mesh. Top-1: the best-ranked grasp lifts the object (the paper's 95.2 % over 660 grasps);
//! top-K: the share of the K best that lift.
//!
//! Also the two simulation helpers the commands share: [`executions`] (the execution plans of a
//! grasp file's best records) and [`rank_by_simulation`] (`plan --sim-robust`).

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::PathBuf;
use std::time::Instant;

use rand::RngExt;
use serde::Serialize;
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_geometry::math::{Mat4, Pose};
use shapegrasp_geometry::{Mesh, rng};
use shapegrasp_hand::Hand;
use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::plan::{PlanParams, plan_object};
use shapegrasp_sensor::Camera;
use shapegrasp_sensor::kinect::SensorMode;
use shapegrasp_sensor::views::{ViewSampling, bounding_radius, hemisphere_views, resting_pose};
use shapegrasp_sim::{
    Execution, Outcome, Scene, SimObject, SimParams, rest_on_table, robustness, simulate_all,
};

use crate::complete::{free_space, object_cloud, simulate_on_table};
use crate::error::{Context, Result, bail};
use crate::eval::Progress;
use crate::{GraspPipeline, PipelineOptions};

/// A system whose grasps are executed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum System {
    /// The grasp network alone, ranked by its predicted quality (the paper's mode), its fingers
    /// closed onto the completed mesh (`grasp`'s default, [`PipelineOptions::close`]).
    Network,
    /// `grasp --close 0`: the network alone with its regressed joints as they come.
    NetworkRaw,
    /// `grasp --verify`: the 10 best predictions closed onto the completed mesh and re-ranked.
    Verify,
    /// `grasp --verify --pool 50`: 50 predictions screened on the completed mesh first.
    VerifyPool,
    /// `grasp --verify --pool 50 --sim-check 10`: as `verify-pool`, then the 10 best verified
    /// grasps executed in the simulator on the COMPLETED mesh and those that lift ranked first
    /// (deployable: it never sees the true shape).
    VerifySim,
    /// `plan` on the true mesh: the label source, an upper bound of what the networks learn.
    Plan,
    /// `plan --sim-robust` on the true mesh: the planner's grasps re-ranked by their quality x
    /// the share of simulated trials under the six +-2 cm shifts that lift.
    PlanSim,
}

impl System {
    /// The system's name in tables and reports.
    pub fn name(self) -> &'static str {
        match self {
            System::Network => "network",
            System::NetworkRaw => "network --close 0",
            System::Verify => "verify",
            System::VerifyPool => "verify-pool",
            System::VerifySim => "verify-pool --sim-check",
            System::Plan => "plan (true mesh)",
            System::PlanSim => "plan --sim-robust (true mesh)",
        }
    }
}

/// Where the test objects come from.
#[derive(Clone, Debug)]
pub enum SimObjects {
    /// A dataset of `data make`: the objects of one split.
    Dataset {
        /// The dataset folder.
        data: PathBuf,
        /// The split.
        split: String,
    },
    /// A folder of meshes in metres (e.g. YCB).
    Meshes(PathBuf),
}

/// Options of [`evaluate`].
#[derive(Clone, Debug)]
pub struct SimEvalOptions {
    /// The objects.
    pub objects: SimObjects,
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
    /// The network systems' [`PipelineOptions::carve_margin`] (the seen free space carved out
    /// of the completion; `None`: not carved).
    pub carve_margin: Option<f32>,
    /// Seed of turns, views, noise, sampling and planning.
    pub seed: u64,
    /// The systems to run (sorted and deduplicated by [`evaluate`]).
    pub systems: Vec<System>,
    /// Simulation settings.
    pub params: SimParams,
}

/// One scene (object, turn) and system.
#[derive(Clone, Debug, Serialize)]
pub struct SimEvalRow {
    /// Object name.
    pub object: String,
    /// Turn number.
    pub rotation: usize,
    /// Turn about the up axis (rad).
    pub angle: f32,
    /// The system.
    pub system: System,
    /// Grasps the system returned (at most top).
    pub grasps: usize,
    /// Whether the best-ranked grasp lifted the object.
    pub top1: bool,
    /// Share of the executed grasps that lifted it.
    pub topk: f64,
    /// Outcomes of the executed grasps, best first.
    pub outcomes: Vec<Outcome>,
    /// Time of the system itself (s; perception and planning, not the simulation).
    pub seconds: f64,
}

/// The result of [`evaluate`].
#[derive(Clone, Debug)]
pub struct SimEvaluation {
    /// The systems run, sorted.
    pub systems: Vec<System>,
    /// One row per evaluated scene and system.
    pub rows: Vec<SimEvalRow>,
    /// Objects and scenes that could not be evaluated (`name` or `name turn k`).
    pub skipped: Vec<String>,
}

/// The execution plans of the first `top` records of `file`, for `hand` (which must be the
/// file's hand).
pub fn executions(hand: &Hand, file: &GraspFile, top: usize) -> Result<Vec<Execution>> {
    if file.hand != hand.name {
        bail!("the grasps are for hand \"{}\", the hand given is \"{}\"", file.hand, hand.name);
    }
    file.grasps.iter().take(top).enumerate().map(|(i, r)| Ok(Execution::from_record(hand, r, i)?)).collect()
}

/// Re-ranks `file`'s grasps (planned on `mesh`, world frame, table at `table_z`) by simulated
/// robustness: each grasp executed unshifted and under the six object shifts of `shift`;
/// `sim_success` = the share that lifts, `quality` = the planner's quality x that share (lift
/// capacity x robustness factor by default: see docs/GRASPS.md, "Physics-checked labels", for
/// the ablation behind it); stable order among equals, so ties keep the planner's ranking.
pub fn rank_by_simulation(
    hand: &Hand,
    mesh: &Mesh,
    name: &str,
    table_z: Option<f32>,
    file: &mut GraspFile,
    params: &SimParams,
    shift: f32,
) -> Result<()> {
    let object = SimObject::new(mesh, name, params)?;
    let mut scene = Scene::new(&object);
    if let Some(z) = table_z {
        scene.table_z = z;
    }
    for (i, g) in file.grasps.iter_mut().enumerate() {
        let e = Execution::from_record(hand, g, i)?;
        let r = robustness(hand, &scene, &e, params, shift)?;
        g.sim_success = Some(r.share);
        g.quality *= r.share;
    }
    file.grasps.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    Ok(())
}

/// An object to evaluate: its name and how to load its mesh (metres).
type ObjectSource = (String, Box<dyn Fn() -> Result<Mesh>>);

/// The object meshes to evaluate.
fn objects(o: &SimEvalOptions) -> Result<Vec<ObjectSource>> {
    let mut out: Vec<ObjectSource> = Vec::new();
    match &o.objects {
        SimObjects::Dataset { data, split } => {
            let ds = std::sync::Arc::new(Dataset::open(data, split, InputDepth::Kinect, Some(1))?);
            let n = o.limit.map_or(ds.objects.len(), |l| l.min(ds.objects.len()));
            for i in 0..n {
                let ds = ds.clone();
                out.push((ds.objects[i].id.clone(), Box::new(move || Ok(ds.world_mesh(i, 0)?))));
            }
        }
        SimObjects::Meshes(dir) => {
            for f in crate::eval::mesh_files(dir, o.limit)? {
                let name = f.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
                out.push((name, Box::new(move || Ok(load_mesh(&f)?))));
            }
        }
    }
    Ok(out)
}

/// Longest simulated time an evaluated object may take to come to rest (s).
pub const SETTLE_LIMIT: f32 = 6.0;

/// `placed` (standing on the table z = 0 by its lowest point; `object` prepared from it) as it
/// lies once at rest ([`rest_on_table`]), moved back onto the vertical axis and the table (the rest pose
/// may have rolled away or sunk by the contact tolerance): the mesh in the world and the pose
/// of `placed`'s frame that gives it, for [`Scene::object_pose`]. An object that never comes to
/// rest within [`SETTLE_LIMIT`] is used where it is then, with a warning.
pub fn at_rest(placed: &Mesh, object: &SimObject, params: &SimParams) -> Result<(Mesh, Pose)> {
    let (world, pose, rest) = rest_on_table(placed, object, params, SETTLE_LIMIT)?;
    tracing::debug!(
        "{}: at rest after {:.2} s, moved {:.4} m{}",
        object.name,
        rest.time,
        rest.drift,
        if rest.at_rest { "" } else { " (still moving)" }
    );
    if !rest.at_rest {
        tracing::warn!(
            "{}: still moving after {SETTLE_LIMIT} s on the table; used as it lies then",
            object.name
        );
    }
    Ok((world, pose))
}

/// `mesh` turned by `angle` about the vertical through its bounding-box centre.
pub fn turned(mesh: &Mesh, angle: f32) -> Result<Mesh> {
    let c = mesh.aabb().context("empty mesh")?.center();
    let m = Mat4::from_translation(c) * Mat4::from_rotation_z(angle) * Mat4::from_translation(-c);
    Ok(mesh.transformed(&m))
}

/// Runs the protocol with `pipeline`'s models and hand. `progress` is called after every scene
/// (object turn). A scene that cannot be made or evaluated (too few points, a degenerate mesh
/// for the simulator, an empty completion under verification) is skipped and listed; an
/// evaluation where nothing could be evaluated is an error.
pub fn evaluate(pipeline: &GraspPipeline, o: &SimEvalOptions, progress: Progress) -> Result<SimEvaluation> {
    if o.rotations == 0 || o.top == 0 || o.systems.is_empty() {
        bail!("--rotations, --top and --systems must not be empty or zero");
    }
    o.params.validate()?;
    let hand = pipeline.hand();
    let objs = objects(o)?;
    let mut systems = o.systems.clone();
    systems.sort();
    systems.dedup();
    let mut rows: Vec<SimEvalRow> = Vec::new();
    let mut skipped = Vec::new();
    let total = objs.len() * o.rotations;
    let mut done = 0;
    for (oi, (name, load)) in objs.iter().enumerate() {
        let mesh = match load() {
            Ok(m) => m,
            Err(err) => {
                tracing::warn!("{name}: skipped: {err}");
                skipped.push(name.clone());
                for _ in 0..o.rotations {
                    done += 1;
                    progress(done, total);
                }
                continue;
            }
        };
        for k in 0..o.rotations {
            done += 1;
            progress(done, total);
            let mut r = rng::stream(o.seed, (oi * 1000 + k) as u64);
            let angle = r.random::<f32>() * std::f32::consts::TAU;
            let scene_seed: u64 = r.random();
            let scene = (|| -> Result<_> {
                let rotated = turned(&mesh, angle)?;
                let placed = rotated.transformed(&resting_pose(&rotated, 0.0)?);
                // The object the camera sees, the planner plans on and the hand meets is the one
                // at rest: put on the table by its lowest point it may still tip or roll.
                let object = SimObject::new(&placed, name, &o.params)?;
                let (world, object_pose) = at_rest(&placed, &object, &o.params)?;
                let target = world.aabb().context("empty mesh")?.center();
                let cams = hemisphere_views(
                    target,
                    bounding_radius(&world),
                    1,
                    scene_seed,
                    &ViewSampling::default(),
                )?;
                let camera = Camera::kinect_v1(cams[0]);
                let (depth, _) = simulate_on_table(&world, &camera, SensorMode::Kinect, scene_seed)?;
                let what = format!("{name} turn {k}");
                let (cloud, table_z) = object_cloud(&depth, &camera, &what, scene_seed)?;
                let free = free_space(o.carve_margin, &depth, &camera, table_z, &what)?;
                Ok((world, object, object_pose, cloud, table_z, free))
            })();
            let (world, object, object_pose, cloud, table_z, free) = match scene {
                Ok(s) => s,
                Err(err) => {
                    tracing::warn!("{name} turn {k}: skipped: {err}");
                    skipped.push(format!("{name} turn {k}"));
                    continue;
                }
            };
            let scene_rows = (|| -> Result<Vec<SimEvalRow>> {
                let mut out = Vec::new();
                let sim_scene = Scene { object_pose, ..Scene::new(&object) };
                for &system in &systems {
                    let t = Instant::now();
                    let file: GraspFile = match system {
                        System::Plan | System::PlanSim => {
                            let params = PlanParams {
                                num_grasps: o.top,
                                chains: (o.top * 12).div_ceil(5).max(8),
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
                                    &o.params,
                                    0.02,
                                )?;
                            }
                            file
                        }
                        _ => {
                            let opts = PipelineOptions {
                                n: o.n,
                                top: o.top,
                                verify: !matches!(system, System::Network | System::NetworkRaw),
                                close: if system == System::NetworkRaw { 0 } else { o.top },
                                pool: if matches!(system, System::VerifyPool | System::VerifySim) {
                                    o.pool
                                } else {
                                    0
                                },
                                sim_check: if system == System::VerifySim { o.top } else { 0 },
                                resolution: o.resolution,
                                carve_margin: o.carve_margin,
                                seed: scene_seed,
                                ..PipelineOptions::default()
                            };
                            pipeline.grasp_cloud_in(cloud.clone(), table_z, free.clone(), &opts)?.grasps
                        }
                    };
                    let seconds = t.elapsed().as_secs_f64();
                    let grasps = executions(hand, &file, o.top)?;
                    let trials = simulate_all(hand, &sim_scene, &grasps, &o.params)?;
                    let lifted = trials.iter().filter(|t| t.lifted()).count();
                    out.push(SimEvalRow {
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
                    tracing::warn!("{name} turn {k}: skipped: {err}");
                    skipped.push(format!("{name} turn {k}"));
                }
            }
        }
    }
    if rows.is_empty() {
        bail!("no scene could be evaluated ({} skipped)", skipped.len());
    }
    Ok(SimEvaluation { systems, rows, skipped })
}

impl SimEvaluation {
    /// The objects in the order they were evaluated.
    pub fn objects(&self) -> Vec<String> {
        let mut v: Vec<String> = self.rows.iter().map(|r| r.object.clone()).collect();
        v.dedup();
        v
    }

    /// Per system: `scenes`, `top1` and `topk` success rates and `seconds_per_scene`.
    pub fn summary(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut summary = serde_json::Map::new();
        for &s in &self.systems {
            let (top1, topk, secs, n) = self.rates(s);
            summary.insert(
                s.name().to_string(),
                serde_json::json!({"scenes": n, "top1": top1, "topk": topk, "seconds_per_scene": secs}),
            );
        }
        summary
    }

    fn rates(&self, s: System) -> (f64, f64, f64, usize) {
        let rs: Vec<&SimEvalRow> = self.rows.iter().filter(|r| r.system == s).collect();
        let n = rs.len().max(1) as f64;
        let top1 = rs.iter().filter(|r| r.top1).count() as f64 / n;
        let topk = rs.iter().map(|r| r.topk).sum::<f64>() / n;
        let secs = rs.iter().map(|r| r.seconds).sum::<f64>() / n;
        (top1, topk, secs, rs.len())
    }

    /// The Markdown table of per-object and overall top-1 and top-K success, and a line that
    /// says what was run.
    pub fn table(&self, o: &SimEvalOptions) -> String {
        let mut w = String::new();
        let mut per_object: BTreeMap<(String, System), (usize, usize, f64)> = BTreeMap::new();
        for r in &self.rows {
            let e = per_object.entry((r.object.clone(), r.system)).or_default();
            e.0 += 1;
            e.1 += r.top1 as usize;
            e.2 += r.topk;
        }
        let names = self.objects();
        let head: Vec<String> =
            self.systems.iter().map(|s| format!("{} top-1 | top-{}", s.name(), o.top)).collect();
        let _ = writeln!(w, "| object | {} |", head.join(" | "));
        let _ = writeln!(w, "|---|{}", "---|---|".repeat(self.systems.len()));
        for n in &names {
            let cells: Vec<String> = self
                .systems
                .iter()
                .map(|&s| match per_object.get(&(n.clone(), s)) {
                    Some(&(c, t1, tk)) => format!("{}/{} | {:.0} %", t1, c, 100.0 * tk / c as f64),
                    None => "- | -".into(),
                })
                .collect();
            let _ = writeln!(w, "| {n} | {} |", cells.join(" | "));
        }
        let cells: Vec<String> = self
            .systems
            .iter()
            .map(|&s| {
                let (top1, topk, _, _) = self.rates(s);
                format!("**{:.1} %** | {:.1} %", 100.0 * top1, 100.0 * topk)
            })
            .collect();
        let _ = writeln!(
            w,
            "| **all ({} scenes)** | {} |",
            self.rows.len() / self.systems.len(),
            cells.join(" | ")
        );
        let _ = writeln!(
            w,
            "{} objects x {} turns, one Kinect view each, top {} executed on the true meshes ({} skipped)",
            names.len(),
            o.rotations,
            o.top,
            self.skipped.len()
        );
        w
    }

    /// The JSON report `eval grasp --sim --out` writes.
    pub fn report(&self, o: &SimEvalOptions) -> serde_json::Value {
        serde_json::json!({
            "summary": self.summary(), "rotations": o.rotations, "top": o.top, "pool": o.pool, "poses": o.n,
            "seed": o.seed, "skipped": self.skipped, "params": o.params, "rows": self.rows,
        })
    }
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
