//! `shapegrasp sim`: execute grasps in physics (crate `shapegrasp-sim`) and tell which lift
//! the object; the simulation flags shared by `sim`, `eval grasp --sim`, `plan --sim-robust`
//! and `demo`.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;
use shapegrasp::eval::sim::executions;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_planner::format::GraspFile;
use shapegrasp_sim::{Robustness, Scene, SimObject, SimParams, Summary, Trial};

use crate::util;

/// The simulator's settings as flags (every constant of [`SimParams`], with its default).
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Simulation")]
pub struct SimFlags {
    /// Coefficient of friction between hand and object.
    #[arg(long = "sim-friction", default_value_t = SimParams::default().friction)]
    pub friction: f32,
    /// Coefficient of friction between object and table.
    #[arg(long = "sim-table-friction", default_value_t = SimParams::default().table_friction)]
    pub table_friction: f32,
    /// Object density (kg/m^3); mass = volume x density, clipped to [--sim-min-mass, --sim-max-mass].
    #[arg(long = "sim-density", default_value_t = SimParams::default().density)]
    pub density: f32,
    /// Lightest simulated object (kg).
    #[arg(long = "sim-min-mass", default_value_t = SimParams::default().min_mass)]
    pub min_mass: f32,
    /// Heaviest simulated object (kg).
    #[arg(long = "sim-max-mass", default_value_t = SimParams::default().max_mass)]
    pub max_mass: f32,
    /// Density of the hand's links (kg/m^3; gravity does not act on the hand).
    #[arg(long = "sim-hand-density", default_value_t = SimParams::default().hand_density)]
    pub hand_density: f32,
    /// Joint motor stiffness (N m/rad).
    #[arg(long = "sim-stiffness", default_value_t = SimParams::default().stiffness)]
    pub stiffness: f32,
    /// Joint motor damping (N m s/rad).
    #[arg(long = "sim-damping", default_value_t = SimParams::default().damping)]
    pub damping: f32,
    /// Effort limit of joints whose URDF gives none (N m).
    #[arg(long = "sim-default-effort", default_value_t = SimParams::default().default_effort)]
    pub default_effort: f32,
    /// How far beyond the grasp's joints the fingers are driven (rad of each finger's fastest
    /// closing joint), for grasps whose file gives no `squeeze` of their own.
    #[arg(long = "sim-squeeze", default_value_t = SimParams::default().squeeze)]
    pub squeeze: f32,
    /// Use --sim-squeeze for every grasp, also those whose file gives a `squeeze`.
    #[arg(long = "sim-force-squeeze")]
    pub force_squeeze: bool,
    /// Time step (s).
    #[arg(long = "sim-dt", default_value_t = SimParams::default().dt)]
    pub dt: f32,
    /// Solver iterations per step.
    #[arg(long = "sim-iterations", default_value_t = SimParams::default().solver_iterations)]
    pub solver_iterations: usize,
    /// Gravity (m/s^2).
    #[arg(long = "sim-gravity", default_value_t = SimParams::default().gravity)]
    pub gravity: f32,
    /// Time the object settles alone before the hand comes (s).
    #[arg(long = "sim-settle-time", default_value_t = SimParams::default().settle_time)]
    pub settle_time: f32,
    /// Start distance of the palm, backed off along -approach (m).
    #[arg(long = "sim-approach-distance", default_value_t = SimParams::default().approach_distance)]
    pub approach_distance: f32,
    /// Duration of the approach (s).
    #[arg(long = "sim-approach-time", default_value_t = SimParams::default().approach_time)]
    pub approach_time: f32,
    /// Time the finger targets take from pregrasp to the grasp's joints (s).
    #[arg(long = "sim-close-time", default_value_t = SimParams::default().close_time)]
    pub close_time: f32,
    /// Time the finger targets take on to the squeeze (s).
    #[arg(long = "sim-squeeze-time", default_value_t = SimParams::default().squeeze_time)]
    pub squeeze_time: f32,
    /// Lift height of the palm (m).
    #[arg(long = "sim-lift-height", default_value_t = SimParams::default().lift_height)]
    pub lift_height: f32,
    /// Duration of the lift (s).
    #[arg(long = "sim-lift-time", default_value_t = SimParams::default().lift_time)]
    pub lift_time: f32,
    /// Duration of the hold after the lift (s).
    #[arg(long = "sim-hold-time", default_value_t = SimParams::default().hold_time)]
    pub hold_time: f32,
    /// Least rise of the object for a success (m).
    #[arg(long = "sim-success-lift", default_value_t = SimParams::default().success_lift)]
    pub success_lift: f32,
    /// Largest penetration of the open hand into object or table at the start (m); deeper is
    /// an invalid start.
    #[arg(long = "sim-start-tolerance", default_value_t = SimParams::default().start_tolerance)]
    pub start_tolerance: f32,
    /// After the hold, push the object with its weight along +-x, +-y, +-z (1 s each); a grasp
    /// then succeeds only when the object moves less than --sim-disturb-limit in the palm frame.
    #[arg(long)]
    pub disturb: bool,
    /// Duration of each push (s).
    #[arg(long = "sim-disturb-time", default_value_t = SimParams::default().disturb_time)]
    pub disturb_time: f32,
    /// Largest motion of the object in the palm under the pushes (m).
    #[arg(long = "sim-disturb-limit", default_value_t = SimParams::default().disturb_limit)]
    pub disturb_limit: f32,
    /// Natural frequency of the soft contacts (Hz; contacts with the table twice that).
    #[arg(long = "sim-contact-frequency", default_value_t = SimParams::default().contact_frequency)]
    pub contact_frequency: f32,
    /// rapier's length unit (m): its allowed overlap is 0.5 % of it.
    #[arg(long = "sim-length-unit", default_value_t = SimParams::default().length_unit)]
    pub length_unit: f32,
}

impl SimFlags {
    /// The settings, validated.
    pub fn params(&self) -> Result<SimParams> {
        let p = SimParams {
            dt: self.dt,
            solver_iterations: self.solver_iterations,
            gravity: self.gravity,
            friction: self.friction,
            table_friction: self.table_friction,
            density: self.density,
            min_mass: self.min_mass,
            max_mass: self.max_mass,
            hand_density: self.hand_density,
            stiffness: self.stiffness,
            damping: self.damping,
            default_effort: self.default_effort,
            squeeze: self.squeeze,
            force_squeeze: self.force_squeeze,
            settle_time: self.settle_time,
            approach_distance: self.approach_distance,
            approach_time: self.approach_time,
            close_time: self.close_time,
            squeeze_time: self.squeeze_time,
            lift_height: self.lift_height,
            lift_time: self.lift_time,
            hold_time: self.hold_time,
            success_lift: self.success_lift,
            start_tolerance: self.start_tolerance,
            disturb: self.disturb,
            disturb_time: self.disturb_time,
            disturb_limit: self.disturb_limit,
            contact_frequency: self.contact_frequency,
            length_unit: self.length_unit,
        };
        p.validate()?;
        Ok(p)
    }
}

/// Arguments of `sim`.
#[derive(Args, Debug)]
pub struct SimArgs {
    /// The object mesh (PLY, OBJ, STL or OFF), metres, world frame, standing on the table.
    #[arg(long)]
    mesh: PathBuf,
    /// Grasp JSON (docs/GRASPS.md); grasps without an execution plan use the hand's main
    /// pre-grasp posture and approach axis.
    #[arg(long)]
    grasps: PathBuf,
    #[command(flatten)]
    hand: crate::args::HandArgs,
    /// Simulate the K best grasps of the file (default: all).
    #[arg(long)]
    top: Option<usize>,
    /// Table height (world z). Default: the mesh's lowest point.
    #[arg(long, allow_hyphen_values = true)]
    table_z: Option<f32>,
    /// Also simulate each grasp under the paper's six object shifts of this size (m) and report
    /// the share that lifts (0: off).
    #[arg(long, default_value_t = 0.0)]
    robust_shift: f32,
    /// Write the per-grasp results and the summary here (JSON).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    sim: SimFlags,
}

/// One grasp's simulation in the `sim` report.
#[derive(Serialize)]
struct Row {
    /// Index of the grasp in its file.
    index: usize,
    #[serde(flatten)]
    trial: Trial,
    /// Share of the unshifted and six shifted trials that lift (with --robust-shift).
    #[serde(skip_serializing_if = "Option::is_none")]
    robust_share: Option<f64>,
}

/// Runs `sim`.
/// Motion of the object settling alone above which `sim` warns that the mesh does not rest as
/// it stands (m).
const REST_WARNING: f32 = 5e-3;

pub fn run(a: SimArgs) -> Result<()> {
    let p = a.sim.params()?;
    if !(a.robust_shift.is_finite() && (0.0..=0.1).contains(&a.robust_shift)) {
        bail!("--robust-shift must be in [0, 0.1] m, got {}", a.robust_shift);
    }
    let mesh = load_mesh(&a.mesh)?;
    let hand = shapegrasp::assets::load_hand(a.hand.hand.as_deref())?;
    let file = GraspFile::read(&a.grasps)?;
    let grasps = executions(&hand, &file, a.top.unwrap_or(usize::MAX))
        .with_context(|| a.grasps.display().to_string())?;
    if grasps.is_empty() {
        bail!("{}: no grasps to simulate", a.grasps.display());
    }
    let t = Instant::now();
    let object = SimObject::new(&mesh, &a.mesh.display().to_string(), &p)?;
    let prepare_s = t.elapsed().as_secs_f64();
    let mut scene = Scene::new(&object);
    if let Some(z) = a.table_z {
        scene.table_z = z;
    }
    // The grasps were made for the mesh as it stands; say so when it does not rest that way.
    let rest = shapegrasp_sim::settle(&scene, &p, 6.0)?;
    if rest.drift > REST_WARNING {
        tracing::warn!(
            "{}: alone on the table the object moves {:.1} cm before it comes to rest (it tips or \
             rolls); grasps planned for the mesh as it stands may fail for that reason alone",
            a.mesh.display(),
            100.0 * rest.drift
        );
    }
    let t = Instant::now();
    let trials = shapegrasp_sim::simulate_all(&hand, &scene, &grasps, &p)?;
    let robust: Vec<Option<Robustness>> = if a.robust_shift > 0.0 {
        grasps
            .iter()
            .map(|g| shapegrasp_sim::robustness(&hand, &scene, g, &p, a.robust_shift).map(Some))
            .collect::<shapegrasp_sim::Result<_>>()?
    } else {
        vec![None; grasps.len()]
    };
    let sim_s = t.elapsed().as_secs_f64();
    let summary = Summary::of(&trials);
    let rows: Vec<Row> = trials
        .into_iter()
        .zip(robust)
        .enumerate()
        .map(|(index, (trial, r))| Row { index, trial, robust_share: r.map(|r| r.share) })
        .collect();
    for r in &rows {
        println!(
            "grasp {:>3}: {:<13} lift {:>6.3} m  slip {:.4} m  {} links touching{}",
            r.index,
            format!("{:?}", r.trial.outcome),
            r.trial.lift,
            r.trial.slip,
            r.trial.contacts,
            r.robust_share.map_or(String::new(), |s| format!("  robust {:.0} %", 100.0 * s))
        );
    }
    println!(
        "{} of {} grasps lift the object ({} dropped, {} invalid start, {} simulation errors); \
         object {:.3} kg, {} convex piece(s); {:.2} s",
        summary.success,
        summary.trials,
        summary.dropped,
        summary.invalid_start,
        summary.sim_error,
        object.mass.mass(),
        object.pieces,
        sim_s
    );
    let report = serde_json::json!({
        "summary": summary,
        "object": {"mesh": a.mesh.display().to_string(), "mass": object.mass.mass(), "pieces": object.pieces,
                   "fill": object.fill, "prepare_s": prepare_s, "rest_drift": rest.drift, "at_rest": rest.at_rest},
        "params": p,
        "grasps": rows,
        "seconds": sim_s,
    });
    util::write_json(&report, Some(&a.out))?;
    Ok(())
}
