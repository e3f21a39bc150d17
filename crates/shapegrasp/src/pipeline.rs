//! [`GraspPipeline`]: depth image -> cloud -> completion -> grid -> stage 1 -> stage 2 ->
//! ranked grasps, optionally verified on the completed mesh by the analytical planner.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use shapegrasp_completion::CompletionModel;
use shapegrasp_geometry::math::{Pose, Vec3};
use shapegrasp_grasp_net::{GraspMeta, GraspPredictor, PredictedGrasp};
use shapegrasp_hand::Hand;
use shapegrasp_planner::format::{GraspFile, GraspRecord};
use shapegrasp_planner::plan::RobustnessParams;
use shapegrasp_planner::verify::{Candidate, Verified, screen, screening_planner, verify_on};
use shapegrasp_sensor::{Camera, DepthImage, FreeSpace};
use shapegrasp_sim::SimParams;

use crate::assets;
use crate::complete::{self, CompleteOptions, Completion, View};
use crate::error::{Error, Result, bail};

/// Which models and hand to load: a path or a name each; `None`: the shipped default (see
/// [`crate::assets`] for where they are looked for).
#[cfg_attr(feature = "clap", derive(clap::Args))]
#[derive(Clone, Debug, Default)]
pub struct ModelPaths {
    /// Completion model: a directory, or a name looked for in $SHAPEGRASP_HOME/models and the
    /// built-in models (default: the shipped completion-cpu).
    #[cfg_attr(feature = "clap", arg(long, value_name = "MODEL"))]
    pub completion: Option<PathBuf>,
    /// Grasp model: a directory (config.json, meta.json, stage1.bpk, stage2.bpk) or a name, as
    /// --completion (default: the shipped grasp-cpu).
    #[cfg_attr(feature = "clap", arg(long = "model", value_name = "MODEL"))]
    pub grasp: Option<PathBuf>,
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json, a .urdf, or a name
    /// looked for in $SHAPEGRASP_HOME/hands and the built-in hands (default: dlr_hand2).
    #[cfg_attr(feature = "clap", arg(long, value_name = "HAND"))]
    pub hand: Option<PathBuf>,
}

/// The margin of carving the seen free space out of a completion that the `complete` and
/// `eval completion` commands use by default (metres; docs/RESULTS.md, session 15).
pub const DEFAULT_CARVE_MARGIN: f32 = 0.002;

/// Options of a [`GraspPipeline`].
#[derive(Clone, Debug)]
pub struct PipelineOptions {
    /// Which models and hand.
    pub models: ModelPaths,
    /// Final resolution of the mesh extraction (at least 8).
    pub resolution: usize,
    /// Carve the space the depth image proves empty, and the space below the table, out of the
    /// completed mesh the grasps are closed and verified on (and that [`GraspPipeline::complete`]
    /// returns), this many metres short of the observed surface
    /// ([`CompleteOptions::carve_margin`]; [`DEFAULT_CARVE_MARGIN`] is the `complete` command's
    /// default). Default `None`: the network's completion as it is, because carving made better
    /// completions (YCB IoU 43.1 -> 46.7 %) but not grasps that lift more often (58 one-turn
    /// YCB scenes: network 46.6 -> 44.8 %, `--verify --pool 50` 67.2 -> 63.8 %; within the
    /// noise, not better; docs/RESULTS.md, session 15). Needs the depth image: a run from a
    /// cloud alone ([`GraspPipeline::grasp_cloud`]) carves nothing. The grasp network's input
    /// grid is never carved (it was trained on the network's completion).
    pub carve_margin: Option<f32>,
    /// Hand poses sampled from stage 1 (at least 1).
    pub n: usize,
    /// Grasps kept (best predicted quality first; at least 1).
    pub top: usize,
    /// Verify the kept grasps on the completed mesh and write the fingers closed there.
    pub verify: bool,
    /// Without `verify`: close the fingers of this many best kept grasps onto the completed
    /// mesh from each one's pre-grasp posture at the predicted palm pose (backing the palm off
    /// first where the open hand would be inside the shape), and write that closing (pose,
    /// `pregrasp`, `waypoints`, `joints`, contacts) instead of the regressed joints, which
    /// usually reach into the object. The network's order and predicted quality are kept: the
    /// closed grasps first, then the kept grasps beyond this many (regressed joints), then those
    /// of the closed ones whose open hand cannot be freed within 3 cm, that touch with fewer
    /// than two fingers, close deeper than the planner's 1 mm limit or whose approach path is
    /// blocked (as predicted, with quality 0). Default 10 (3-15 ms per grasp on 2 cores,
    /// measured on the demo can and mug, after the completed shape's distance grid); 0: the
    /// regressed joints as they come (`grasp --close 0`). An empty completion leaves the
    /// predictions as they are.
    pub close: usize,
    /// With `verify`: screen this many best predictions on the completed mesh first (epsilon
    /// of the closed fingers) and keep the `top` best of them; 0 or <= `top`: no screening.
    pub pool: usize,
    /// With `verify`: execute this many best verified grasps in the physics simulator on the
    /// completed mesh (above the estimated table) and rank those that lift first (`quality` =
    /// verified quality x 1 or 0, `sim_success` = 1 or 0; the others keep their order after
    /// them); 0: no simulation.
    pub sim_check: usize,
    /// The object's mass when it is known (kg): every grasp's grip (`squeeze`,
    /// docs/GRASPS.md) follows it; `None`: estimated from the completed shape's volume.
    pub mass: Option<f64>,
    /// Seed of pose sampling and the table RANSAC.
    pub seed: u64,
}

impl Default for PipelineOptions {
    /// The `grasp` command's defaults.
    fn default() -> Self {
        Self {
            models: ModelPaths::default(),
            resolution: 64,
            carve_margin: None,
            n: 1000,
            top: 100,
            verify: false,
            close: 10,
            pool: 0,
            sim_check: 0,
            mass: None,
            seed: 0,
        }
    }
}

impl PipelineOptions {
    /// Checks the values; the message names the option.
    pub fn validate(&self) -> Result<()> {
        // The resolution and the carving margin.
        CompleteOptions {
            resolution: self.resolution,
            carve_margin: self.carve_margin,
            ..Default::default()
        }
        .validate()?;
        if self.n == 0 {
            bail!("n = 0: at least one pose must be sampled");
        }
        if self.top == 0 {
            bail!("top = 0: at least one grasp must be kept");
        }
        if self.sim_check > 0 && !self.verify {
            bail!("sim_check = {} needs verify: only verified grasps are simulated", self.sim_check);
        }
        if let Some(m) = self.mass
            && !(m.is_finite() && m > 0.0)
        {
            bail!("mass = {m}: the object's mass must be a positive number of kilograms");
        }
        Ok(())
    }
}

/// Wall time of each stage, in seconds. Stages that did not run are `None` (and absent from
/// [`Timings::to_map`], the `timings` of the grasp JSON).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timings {
    /// Loading the models (when the pipeline was built by [`GraspPipeline::new`]).
    pub model_load_s: Option<f64>,
    /// Back-projection, table removal and object segmentation (0 from a cloud).
    pub cloud_s: f64,
    /// Encoder + quantiser + feature decoder.
    pub encode_s: f64,
    /// Multi-resolution iso-surface extraction (implicit decoder calls included).
    pub mesh_s: f64,
    /// The grasp network's input grid.
    pub grid_s: Option<f64>,
    /// Both stages of the grasp network.
    pub grasp_network_s: Option<f64>,
    /// The planner on the completed mesh (distance grid), for `verify` or `close`.
    pub verify_setup_s: Option<f64>,
    /// Closing the kept grasps' fingers onto the completed mesh ([`PipelineOptions::close`]).
    pub close_s: Option<f64>,
    /// Screening the pool.
    pub screen_s: Option<f64>,
    /// Verifying the kept grasps.
    pub verify_s: Option<f64>,
    /// Simulating the best verified grasps on the completed mesh (`sim_check`).
    pub sim_check_s: Option<f64>,
}

impl Timings {
    /// Depth image -> mesh.
    pub fn depth_to_mesh_s(&self) -> f64 {
        self.cloud_s + self.encode_s + self.mesh_s
    }

    /// Depth image -> mesh + ranked grasps, with the default closing of the fingers onto the
    /// completed mesh when it ran (its planner set-up included), without verification and model
    /// loading.
    pub fn depth_to_grasps_s(&self) -> f64 {
        let close = self.close_s.map_or(0.0, |c| c + self.verify_setup_s.unwrap_or(0.0));
        self.cloud_s
            + self.encode_s
            + self.grasp_network_s.unwrap_or(0.0)
            + self.grid_s.unwrap_or(0.0)
            + self.mesh_s
            + close
    }

    /// The stages that ran by key (`cloud_s`, ..., `depth_to_grasps_s`), as the grasp JSON
    /// and the `grasp` command print them.
    pub fn to_map(&self) -> BTreeMap<String, f64> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: Option<f64>| {
            if let Some(v) = v {
                m.insert(k.to_string(), v);
            }
        };
        put("model_load_s", self.model_load_s);
        put("cloud_s", Some(self.cloud_s));
        put("encode_s", Some(self.encode_s));
        put("mesh_s", Some(self.mesh_s));
        put("grid_s", self.grid_s);
        put("grasp_network_s", self.grasp_network_s);
        put("verify_setup_s", self.verify_setup_s);
        put("close_s", self.close_s);
        put("screen_s", self.screen_s);
        put("verify_s", self.verify_s);
        put("sim_check_s", self.sim_check_s);
        put("depth_to_grasps_s", self.grasp_network_s.map(|_| self.depth_to_grasps_s()));
        m
    }
}

/// Everything one run of the grasp pipeline produced.
#[derive(Debug)]
pub struct GraspRun {
    /// The completion: input cloud (`completion.cloud()`) and completed mesh (world frame).
    pub completion: Completion,
    /// The predictions, in the order of `grasps.grasps` (best predicted quality first; with
    /// verification, best verified quality first).
    pub predicted: Vec<PredictedGrasp>,
    /// The grasp file (world frame; with verification the fingers closed onto the completed
    /// mesh).
    pub grasps: GraspFile,
    /// Verification of each kept grasp on the completed mesh (empty without `verify`).
    pub verified: Vec<Verified>,
    /// Stage timings.
    pub timings: Timings,
}

impl GraspRun {
    /// The completed mesh (world frame).
    pub fn mesh(&self) -> &shapegrasp_geometry::Mesh {
        &self.completion.mesh
    }

    /// The segmented object cloud (world frame).
    pub fn cloud(&self) -> &[Vec3] {
        self.completion.cloud()
    }
}

/// The whole pipeline with its models loaded once: call [`GraspPipeline::grasp`] per image.
pub struct GraspPipeline {
    completion: CompletionModel,
    predictor: GraspPredictor,
    hand: Hand,
    options: PipelineOptions,
    load_s: Option<f64>,
}

impl GraspPipeline {
    /// Validates `options` and loads the models and the hand they name.
    pub fn new(options: PipelineOptions) -> Result<Self> {
        options.validate()?;
        let t = Instant::now();
        let completion = assets::load_completion(options.models.completion.as_deref())?;
        let hand = assets::load_hand(options.models.hand.as_deref())?;
        let predictor = assets::load_grasp(options.models.grasp.as_deref(), &hand)?;
        let load_s = Some(t.elapsed().as_secs_f64());
        Ok(Self { completion, predictor, hand, options, load_s })
    }

    /// A pipeline over models loaded elsewhere (`options.models` is ignored).
    pub fn from_parts(
        completion: CompletionModel,
        predictor: GraspPredictor,
        hand: Hand,
        options: PipelineOptions,
    ) -> Result<Self> {
        options.validate()?;
        let joints: Vec<&str> = hand.dofs.iter().map(|d| d.name.as_str()).collect();
        predictor.meta().check_hand(&hand.name, &joints, std::path::Path::new("grasp model meta.json"))?;
        Ok(Self { completion, predictor, hand, options, load_s: None })
    }

    /// The options.
    pub fn options(&self) -> &PipelineOptions {
        &self.options
    }

    /// The options, to change per run (they are validated again on each run).
    pub fn options_mut(&mut self) -> &mut PipelineOptions {
        &mut self.options
    }

    /// The hand.
    pub fn hand(&self) -> &Hand {
        &self.hand
    }

    /// The completion model.
    pub fn completion_model(&self) -> &CompletionModel {
        &self.completion
    }

    /// The grasp model.
    pub fn predictor(&self) -> &GraspPredictor {
        &self.predictor
    }

    /// Time spent loading the models in [`GraspPipeline::new`], s.
    pub fn model_load_s(&self) -> Option<f64> {
        self.load_s
    }

    /// Depth image -> completed mesh (no grasps), at the options' resolution and threshold 0.5.
    pub fn complete(&self, depth: &DepthImage, camera: &Camera) -> Result<(Completion, Timings)> {
        self.complete_view(&View { depth: depth.clone(), camera: *camera, name: "depth image".into() })
    }

    /// As [`GraspPipeline::complete`], errors naming `view.name`.
    pub fn complete_view(&self, view: &View) -> Result<(Completion, Timings)> {
        self.options.validate()?;
        let t = Instant::now();
        let (cloud, table_z) =
            complete::object_cloud(&view.depth, &view.camera, &view.name, self.options.seed)?;
        let opts = self.complete_options(&self.options);
        let free = opts.free_space(&view.depth, &view.camera, table_z, &view.name)?;
        let cloud_s = t.elapsed().as_secs_f64();
        let c = complete::complete_cloud_in(&self.completion, cloud, free, &opts)?;
        let timings = Timings {
            model_load_s: self.load_s,
            cloud_s,
            encode_s: c.encoded.encode_s,
            mesh_s: c.mesh_s,
            ..Timings::default()
        };
        Ok((c, timings))
    }

    fn complete_options(&self, opts: &PipelineOptions) -> CompleteOptions {
        CompleteOptions { resolution: opts.resolution, carve_margin: opts.carve_margin, ..Default::default() }
    }

    /// Depth image -> cloud -> completion -> grid -> stage 1 -> stage 2 -> ranked grasps
    /// (verified on the completed mesh with `options.verify`).
    pub fn grasp(&self, depth: &DepthImage, camera: &Camera) -> Result<GraspRun> {
        self.grasp_view(&View { depth: depth.clone(), camera: *camera, name: "depth image".into() })
    }

    /// As [`GraspPipeline::grasp`], errors naming `view.name`.
    pub fn grasp_view(&self, view: &View) -> Result<GraspRun> {
        self.options.validate()?;
        let t = Instant::now();
        let (cloud, table_z) =
            complete::object_cloud(&view.depth, &view.camera, &view.name, self.options.seed)?;
        let free =
            complete::free_space(self.options.carve_margin, &view.depth, &view.camera, table_z, &view.name)?;
        let cloud_s = t.elapsed().as_secs_f64();
        let mut run = self.grasp_cloud_in(cloud, table_z, free, &self.options)?;
        run.timings.cloud_s = cloud_s;
        run.grasps.timings = Some(run.timings.to_map());
        Ok(run)
    }

    /// The pipeline from a segmented object cloud (world frame, metres) and the table height
    /// under it (world z; `None`: no table).
    pub fn grasp_cloud(&self, cloud: Vec<Vec3>, table_z: Option<f32>) -> Result<GraspRun> {
        self.grasp_cloud_with(cloud, table_z, &self.options)
    }

    /// As [`GraspPipeline::grasp_cloud`] with other options (their `models` are ignored).
    pub fn grasp_cloud_with(
        &self,
        cloud: Vec<Vec3>,
        table_z: Option<f32>,
        opts: &PipelineOptions,
    ) -> Result<GraspRun> {
        self.grasp_cloud_in(cloud, table_z, None, opts)
    }

    /// As [`GraspPipeline::grasp_cloud_with`], with the free space of the view the cloud came
    /// from carved out of the completed mesh (`None`: nothing carved; see
    /// [`PipelineOptions::carve_margin`] and [`CompleteOptions::free_space`]).
    pub fn grasp_cloud_in(
        &self,
        cloud: Vec<Vec3>,
        table_z: Option<f32>,
        free: Option<FreeSpace>,
        opts: &PipelineOptions,
    ) -> Result<GraspRun> {
        opts.validate()?;
        let hand = &self.hand;
        let complete_options = self.complete_options(opts);
        let known = self.predictor.meta().postures.as_deref();
        let c = complete::complete_cloud_in(&self.completion, cloud, free, &complete_options)?;
        let mut timings = Timings {
            model_load_s: self.load_s,
            encode_s: c.encoded.encode_s,
            mesh_s: c.mesh_s,
            ..Timings::default()
        };
        let t = Instant::now();
        let cfg = self.predictor.config();
        let grid = complete::occupancy_grid(&self.completion, &c.encoded, cfg.resolution, cfg.half_extent)?;
        timings.grid_s = Some(t.elapsed().as_secs_f64());
        let t = Instant::now();
        let mut predicted = self.predictor.predict(&grid, opts.n, opts.seed)?;
        timings.grasp_network_s = Some(t.elapsed().as_secs_f64());
        if opts.verify && c.is_empty() {
            // Unverified grasps written as if verified would be a silent failure.
            return Err(Error::invalid(
                "the completed mesh is empty (no occupancy probability above 0.5): there is no surface to \
                 verify the grasps on (run without verification, or with another completion model)",
            ));
        }
        let planner = if opts.verify || (opts.close > 0 && !c.is_empty()) {
            let t = Instant::now();
            let p = screening_planner(hand, &c.mesh, table_z)?;
            timings.verify_setup_s = Some(t.elapsed().as_secs_f64());
            Some(p)
        } else {
            None
        };
        if let Some(planner) = planner.as_ref().filter(|_| opts.verify && opts.pool > opts.top) {
            let t = Instant::now();
            predicted.truncate(opts.pool);
            let kept = screen(planner, hand, &candidates(&predicted), opts.top, known)?;
            predicted = kept.into_iter().map(|i| predicted[i].clone()).collect();
            timings.screen_s = Some(t.elapsed().as_secs_f64());
        }
        predicted.truncate(opts.top);
        let meta = self.predictor.meta();
        let postures = shapegrasp_planner::verify::known_postures(hand, known);
        // The grip from the known mass or the completed shape's volume, as the planner chooses
        // it; set on every record once they are final (verified ones come from the screening
        // planner, which does not know the mass).
        let grip = shapegrasp_planner::grip::Grip { mass: opts.mass, ..Default::default() };
        let volume = shapegrasp_planner::object::MassProperties::of_mesh(&c.mesh, "completed mesh")
            .map_or(0.0, |m| m.volume);
        let squeeze = grip.squeeze(volume);
        let mut records: Vec<GraspRecord> =
            predicted.iter().map(|g| record_of(hand, meta, g, table_z, &postures, squeeze)).collect();
        let mut verified = Vec::new();
        if let Some(planner) = planner.as_ref().filter(|_| !opts.verify) {
            let t = Instant::now();
            let order = close_onto(planner, hand, &predicted, &mut records, opts.close, known)?;
            records = order.iter().map(|&i| records[i].clone()).collect();
            predicted = order.iter().map(|&i| predicted[i].clone()).collect();
            timings.close_s = Some(t.elapsed().as_secs_f64());
        }
        if let Some(planner) = planner.as_ref().filter(|_| opts.verify) {
            let t = Instant::now();
            let v =
                verify_on(planner, hand, &candidates(&predicted), Some(&RobustnessParams::default()), known)?;
            // The verified grasp replaces the prediction: its pose (after any back-off), joints
            // (closed onto the completed surface), epsilon, robust quality and contacts belong
            // together, and its joints do not reach into the completed shape as the regressed
            // ones usually do. A hand that could not be freed, or closes deeper than the planner's
            // 1 mm limit, keeps the prediction and scores 0. Re-ranked by the verified robust
            // quality (the file is sorted best first).
            for (rec, (ver, closed)) in records.iter_mut().zip(&v) {
                match closed {
                    Some(cl) if ver.admissible => {
                        *rec = cl.clone();
                        // Its open hand would hit the completed shape or the table on the
                        // approach: kept (it is a real closing) but ranked last.
                        if !ver.path_free {
                            rec.quality = 0.0;
                        }
                    }
                    _ => (rec.epsilon, rec.quality) = (0.0, 0.0),
                }
            }
            let mut order: Vec<usize> = (0..records.len()).collect();
            order.sort_by(|&x, &y| records[y].quality.total_cmp(&records[x].quality));
            records = order.iter().map(|&i| records[i].clone()).collect();
            predicted = order.iter().map(|&i| predicted[i].clone()).collect();
            verified = order.iter().map(|&i| v[i].0.clone()).collect();
            timings.verify_s = Some(t.elapsed().as_secs_f64());
        }
        for r in &mut records {
            r.squeeze = squeeze;
        }
        if opts.sim_check > 0 {
            let t = Instant::now();
            let order = sim_check(hand, &c.mesh, table_z, &mut records, opts.sim_check)?;
            records = order.iter().map(|&i| records[i].clone()).collect();
            predicted = order.iter().map(|&i| predicted[i].clone()).collect();
            verified = order.iter().map(|&i| verified[i].clone()).collect();
            timings.sim_check_s = Some(t.elapsed().as_secs_f64());
        }
        let grasps =
            GraspFile { hand: hand.name.clone(), frame: "world".into(), grasps: records, timings: None };
        Ok(GraspRun { completion: c, predicted, grasps, verified, timings })
    }
}

/// Longest back-off of the palm along its approach that [`PipelineOptions::close`] accepts (m):
/// the network's pose is meant to be at the object, so a prediction whose open hand is more than
/// 3 cm inside the completed shape is a bad one, not one to move out of the way.
pub const CLOSE_MAX_BACKOFF: f32 = 0.03;

/// The network's grasps with their fingers closed by `planner` (on the completed mesh) from the
/// pre-grasp posture nearest each prediction, at its palm pose ([`PipelineOptions::close`]):
/// each record of an executable closing takes its pose, `pregrasp`, `waypoints`, `joints` and
/// contacts (unscored: epsilon 0, as before), and keeps the predicted quality; only the first
/// `k` are closed. Returns the order: the closed ones, then those beyond `k` (as predicted),
/// then the failed closings (no free start within [`CLOSE_MAX_BACKOFF`], fewer than two fingers
/// touching, too deep, blocked approach; left as predicted with quality 0), each group in
/// predicted order.
fn close_onto(
    planner: &shapegrasp_planner::plan::Planner,
    hand: &Hand,
    predicted: &[PredictedGrasp],
    records: &mut [GraspRecord],
    k: usize,
    known: Option<&[String]>,
) -> Result<Vec<usize>> {
    let k = k.min(records.len());
    let v = shapegrasp_planner::verify::close_on(
        planner,
        hand,
        &candidates(&predicted[..k]),
        known,
        CLOSE_MAX_BACKOFF,
    )?;
    // 0: closed, 1: not tried, 2: failed.
    let mut group = vec![1u8; records.len()];
    for (i, (rec, closed)) in records.iter_mut().zip(v).enumerate() {
        group[i] = 2;
        if let Some(mut cl) = closed {
            cl.quality = rec.quality;
            cl.squeeze = rec.squeeze;
            *rec = cl;
            group[i] = 0;
        }
    }
    // Failed closings score 0 (as a failed verification), or the lowest predicted quality when
    // that is below 0, so that the file stays sorted best first.
    let floor = records.iter().map(|r| r.quality).fold(0.0f64, f64::min);
    for (rec, _) in records.iter_mut().zip(&group).filter(|(_, g)| **g == 2) {
        rec.quality = floor;
    }
    let mut order: Vec<usize> = (0..records.len()).collect();
    order.sort_by_key(|&i| group[i]);
    Ok(order)
}

/// Executes the `k` best of `records` (verified, sorted best first) in the simulator on `mesh`
/// (the completed shape, world frame) standing on the table at `table_z` (the mesh's lowest
/// point without one), with the default [`SimParams`]. Each simulated record gets
/// `sim_success` 1 or 0 and `quality` times that; returns the order that sorts them by quality
/// again (stable: lifted grasps keep their verified order, unsimulated ones follow them, failed
/// ones come last). Records with quality 0 are not simulated (they fail verification).
pub fn sim_check(
    hand: &Hand,
    mesh: &shapegrasp_geometry::Mesh,
    table_z: Option<f32>,
    records: &mut [GraspRecord],
    k: usize,
) -> Result<Vec<usize>> {
    use shapegrasp_sim::{Execution, Scene, SimObject, simulate_all};
    let params = SimParams::default();
    let object = SimObject::new(mesh, "completed mesh", &params)?;
    let mut scene = Scene::new(&object);
    if let Some(z) = table_z {
        // The estimated table, not the completion's lowest point: a completion reaching below
        // the table would otherwise lower the table under the real object's fingertips.
        scene.table_z = z;
    }
    let chosen: Vec<usize> = (0..records.len().min(k)).filter(|&i| records[i].quality > 0.0).collect();
    let plans = chosen
        .iter()
        .map(|&i| Execution::from_record(hand, &records[i], i))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let trials = simulate_all(hand, &scene, &plans, &params)?;
    for (&i, t) in chosen.iter().zip(&trials) {
        let lifted = if t.lifted() { 1.0 } else { 0.0 };
        records[i].sim_success = Some(lifted);
        records[i].quality *= lifted;
    }
    let mut order: Vec<usize> = (0..records.len()).collect();
    order.sort_by(|&x, &y| records[y].quality.total_cmp(&records[x].quality));
    Ok(order)
}

/// Predictions as the planner's verification candidates (palm pose, joints).
pub fn candidates(predicted: &[PredictedGrasp]) -> Vec<Candidate<'_>> {
    predicted.iter().map(|g| (g.pose(), g.joints.as_slice())).collect()
}

/// The palm poses of predictions.
pub fn poses(predicted: &[PredictedGrasp]) -> Vec<Pose> {
    predicted.iter().map(PredictedGrasp::pose).collect()
}

/// A predicted grasp as a grasp-file record (predicted joints and quality; `epsilon` 0 and no
/// contacts until verified). Joints the model does not predict keep the hand's pre-grasp value.
/// Its execution plan: the pre-grasp posture among `known` nearest the predicted joints,
/// pre-shaped over the table (`table_z`) as the planner would close from it, and the hand's
/// approach axis at the predicted pose; its grip `squeeze` (see [`shapegrasp_planner::grip`]).
pub fn record_of(
    hand: &Hand,
    meta: &GraspMeta,
    g: &PredictedGrasp,
    table_z: Option<f32>,
    known: &[usize],
    squeeze: Option<f32>,
) -> GraspRecord {
    let mut q = hand.pregrasp.clone();
    for (name, v) in meta.joint_names.iter().zip(&g.joints) {
        if let Some(i) = hand.dof_index(name) {
            q[i] = *v;
        }
    }
    hand.clamp(&mut q);
    let pose = g.pose();
    let posture = &hand.postures[shapegrasp_planner::verify::nearest_posture_among(hand, &q, known)];
    let clearance = 2.0 * shapegrasp_planner::plan::PlanParams::default().close.touch_tolerance;
    let open = shapegrasp_planner::plan::preshape_over_table(hand, &posture.q, &pose, table_z, clearance);
    GraspRecord {
        position: g.position.to_array(),
        orientation: g.orientation.normalize().to_array(),
        joints: hand.joint_map(&q).into_iter().collect(),
        pregrasp: Some(hand.joint_map(&open).into_iter().collect()),
        approach: Some(hand.approach_world(&pose).normalize().to_array()),
        waypoints: None,
        squeeze,
        epsilon: 0.0,
        quality: g.quality as f64,
        volume: None,
        lift: None,
        robust: None,
        sim_success: None,
        contacts: Vec::new(),
    }
}
