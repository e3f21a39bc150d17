//! `shapegrasp plan`: the analytical grasp planner on one mesh.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use shapegrasp::assets;
use shapegrasp::eval::sim::rank_by_simulation;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_planner::grip::Grip;
use shapegrasp_planner::plan::{PlanParams, Planner, RankBy, RobustnessParams};
use shapegrasp_planner::quality::Friction;

use crate::args::{HandArgs, finite, fraction, non_negative, positive, positive_f64};

/// Arguments of `plan`.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The object mesh (PLY, OBJ, STL or OFF), metres, in the world frame.
    #[arg(long)]
    mesh: PathBuf,
    #[command(flatten)]
    hand: HandArgs,
    /// Number of grasps to return.
    #[arg(long = "n", default_value_t = 10, value_parser = positive)]
    n: usize,
    /// Table height (world z, metres). Default: the mesh's lowest point (the object stands on
    /// the table).
    #[arg(long, allow_hyphen_values = true, value_parser = finite)]
    table_z: Option<f32>,
    /// Plan without a table.
    #[arg(long, conflicts_with = "table_z")]
    no_table: bool,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Annealing chains (default: 2.4 per requested grasp, at least 8).
    #[arg(long, value_parser = positive)]
    chains: Option<usize>,
    /// Annealing steps per chain.
    #[arg(long, default_value_t = 12, value_parser = positive)]
    steps: usize,
    /// Further rounds of --chains chains while fewer than --n distinct grasps are found (objects
    /// whose grasps are rare: a plate's rim, a flat tool); 0: one round.
    #[arg(long, default_value_t = 3)]
    extra_rounds: usize,
    /// Coefficient of friction.
    #[arg(long, default_value_t = 0.5, value_parser = positive_f64)]
    mu: f64,
    /// Object shift of the robustness check (metres; 0 disables the check).
    #[arg(long, default_value_t = 0.02, value_parser = non_negative)]
    shift: f32,
    /// Joint-change threshold of the robustness check (degrees).
    #[arg(long, default_value_t = 23.0, value_parser = non_negative)]
    max_joint_change: f32,
    /// Quality factor of grasps that fail the robustness check.
    #[arg(long, default_value_t = 0.3, value_parser = fraction)]
    devaluation: f64,
    /// What orders the grasps (before the robustness devaluation): `lift`, the grasp's lift
    /// capacity (the largest upward force its contacts can apply with no torque, per unit normal
    /// force: how well it carries the object's weight; measured to rank what holds in physics
    /// better, docs/RESULTS.md), or `epsilon`, the paper's Ferrari-Canny quality.
    #[arg(long, value_enum, default_value_t = RankArg::Lift)]
    rank_by: RankArg,
    /// Distinct grasps the search hands to the final scoring per grasp written: the final order
    /// (--rank-by) picks the --n best of --n x this many.
    #[arg(long, default_value_t = 2, value_parser = positive)]
    rerank_pool: usize,
    /// Rank by simulated robustness: execute every planned grasp in the simulator on the mesh,
    /// unshifted and under the six object shifts of --sim-shift, and multiply its quality
    /// (--rank-by) by the share of those trials that lift the object (written as `sim_success`).
    #[arg(long)]
    sim_robust: bool,
    /// Object shift of --sim-robust (metres).
    #[arg(long, default_value_t = 0.02)]
    sim_shift: f32,
    /// The object's mass (kg), when known: the grip (`squeeze` of each grasp, docs/GRASPS.md)
    /// follows it instead of the mass estimated from the mesh volume at 500 kg/m^3.
    #[arg(long, value_parser = positive_f64)]
    mass: Option<f64>,
    /// Write no `squeeze` (the executor then grips with its own default).
    #[arg(long, conflicts_with = "mass")]
    no_grip: bool,
    /// Output grasp JSON (docs/GRASPS.md).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    sim: crate::cmd::sim::SimFlags,
}

/// The values of `plan --rank-by`.
#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum RankArg {
    /// Lift capacity of the grasp wrench space.
    Lift,
    /// Ferrari-Canny epsilon.
    Epsilon,
}

impl From<RankArg> for RankBy {
    fn from(r: RankArg) -> Self {
        match r {
            RankArg::Lift => RankBy::Lift,
            RankArg::Epsilon => RankBy::Epsilon,
        }
    }
}

/// Runs `plan`.
pub fn run(a: PlanArgs) -> Result<()> {
    let mesh = load_mesh(&a.mesh)?;
    let hand = assets::load_hand(a.hand.hand.as_deref())?;
    let table_z = if a.no_table {
        None
    } else {
        Some(a.table_z.unwrap_or_else(|| mesh.aabb().map_or(0.0, |b| b.min.z)))
    };
    let params = PlanParams {
        num_grasps: a.n,
        chains: a.chains.unwrap_or((a.n * 12).div_ceil(5).max(8)),
        steps: a.steps,
        extra_rounds: a.extra_rounds,
        friction: Friction { mu: a.mu, ..Friction::default() },
        robustness: (a.shift > 0.0).then_some(RobustnessParams {
            shift: a.shift,
            max_joint_change: a.max_joint_change.to_radians(),
            factor: a.devaluation,
        }),
        grip: (!a.no_grip).then(|| Grip { mass: a.mass, ..Grip::default() }),
        rank_by: a.rank_by.into(),
        rerank_pool: a.rerank_pool,
        ..PlanParams::default()
    };
    let planner =
        Planner::new(&hand, &mesh, table_z, params).with_context(|| a.mesh.display().to_string())?;
    let t = Instant::now();
    let (grasps, stats) = planner.plan(a.seed).with_context(|| a.mesh.display().to_string())?;
    let mut file = planner.to_file(&grasps);
    if a.sim_robust {
        let params = a.sim.params()?;
        if !(a.sim_shift.is_finite() && (0.0..=0.1).contains(&a.sim_shift)) {
            bail!("--sim-shift must be in [0, 0.1] m, got {}", a.sim_shift);
        }
        let t = Instant::now();
        rank_by_simulation(
            &hand,
            &mesh,
            &a.mesh.display().to_string(),
            table_z,
            &mut file,
            &params,
            a.sim_shift,
        )?;
        tracing::info!(
            seconds = t.elapsed().as_secs_f32(),
            "simulated robustness of {} grasps",
            file.grasps.len()
        );
    }
    file.write(&a.out)?;
    let closure = grasps.iter().filter(|g| g.epsilon > 0.0).count();
    let robust = grasps.iter().filter(|g| g.robust == Some(true)).count();
    tracing::info!(
        grasps = grasps.len(),
        force_closure = closure,
        robust,
        best_quality = grasps.first().map_or(0.0, |g| g.quality),
        evaluations = stats.evaluations,
        seconds = t.elapsed().as_secs_f32(),
        "wrote {}",
        a.out.display()
    );
    Ok(())
}
