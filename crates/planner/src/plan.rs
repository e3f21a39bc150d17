//! The analytical grasp planner: stochastic search over palm poses, finger closing, epsilon
//! quality, and the pose-uncertainty devaluation of Humt, Winkelbauer et al. (2023).
//!
//! 1. **Candidates** from the object surface: an area-weighted random surface point, the palm
//!    approaching along the inward normal tilted by up to `approach_jitter`, a random roll about
//!    the approach axis, the hand's grasp centre a random depth (up to `max_depth` object radii)
//!    behind the point ([`Hand::pose_facing`]), from where closing backs the hand off to first
//!    contact. Hands with extra pre-grasp postures ([`Hand::postures`], e.g. the DLR hand's
//!    fingertip pinch and tabletop postures for objects low on the table) start the first half
//!    of the chains from the postures in turn (chain `i` from posture `i % postures`), the
//!    other half (`adaptive_share`) from the postures in proportion to the force-closure states
//!    the first half found; on a table, extra postures approach from above with the hand held
//!    just above the table (`Planner::candidate_from_above` (private)), level-closing ones
//!    straight down, half of them across the object's narrow horizontal axis.
//! 2. **Search**: `chains` independent simulated-annealing chains (GraspIt's planner, shortened):
//!    each step perturbs the palm pose (a translation and a rotation about the grasp centre,
//!    scaled by the temperature), closes the fingers from the pre-grasp posture (the hand backs
//!    off along its approach axis when it collides; [`Hand::close`]) and scores the contacts: the
//!    epsilon of a coarser friction pyramid (`search_edges`) when in force closure, else a small
//!    negative energy that rewards fingers in contact. Metropolis acceptance. Poses whose hand
//!    penetrates the object or the table deeper than `max_penetration` are rejected.
//! 3. **Selection**: all force-closure states of all chains, best first, greedily kept when their
//!    pose distance ([`pose_distance`]) to every kept one is at least `min_pose_distance`; at
//!    most `num_grasps x rerank_pool`.
//! 4. **Scoring**: epsilon, wrench-space volume and lift capacity ([`Quality::lift`]) with the
//!    full friction model, then the robustness check ([`RobustnessParams`]): shift the object by
//!    `+-shift` along each world axis, re-close from the grasp's palm pose (backing off as
//!    needed) and require every joint to stay within `max_joint_change` and every finger that
//!    touched to touch again at a central contact point; a failure multiplies the quality by
//!    `factor`. The quality before that factor is the lift capacity ([`RankBy::Lift`], the
//!    default) or epsilon ([`RankBy::Epsilon`]); the best `num_grasps` are kept.
//!
//! Why lift capacity ranks: on 154 procedural tuning objects executed in the simulator (docs/
//! RESULTS.md, session 13), the share of grasps that lift rose steadily with it (41 % below 0.1,
//! 85 % at 0.2-0.3, 95 % from 0.4) while epsilon, the robustness check and the sharpness of the
//! surface under the contacts barely separated holding from dropping grasps. Epsilon is what
//! the search climbs (it has to reach force closure first) and stays in every record.
//!
//! Chains and final checks run in parallel (rayon); chain `i` draws from
//! `rng::stream(seed, i)`, so results do not depend on the thread count.

use std::cell::OnceCell;

use rand::RngExt;
use rayon::prelude::*;
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_geometry::rng;
use shapegrasp_geometry::sample::SurfaceSampler;
use shapegrasp_hand::{CloseParams, ClosedGrasp, ClosingMode, Hand, Object, Scene};

use crate::error::{PlannerError, Result};
use crate::format::{ContactRecord, GraspFile, GraspRecord};
use crate::grip::Grip;
use crate::object::MassProperties;
use crate::quality::{Contact, Friction, Quality, QualityEvaluator};

/// Parameters of the pose-uncertainty devaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustnessParams {
    /// Object shift along each world axis, both signs (m; default 0.02).
    pub shift: f32,
    /// Largest allowed change of any joint after re-closing (radians; default 23 degrees).
    pub max_joint_change: f32,
    /// Quality factor of a grasp that fails the check (default 0.3).
    pub factor: f64,
}

impl Default for RobustnessParams {
    fn default() -> Self {
        Self { shift: 0.02, max_joint_change: 23f32.to_radians(), factor: 0.3 }
    }
}

/// Closing-motion samples of `Planner::lift_above_table` (private) after the start posture.
pub const LIFT_SWEEP_STEPS: usize = 5;
/// Step of the fastest joint per sample of `Planner::lift_above_table` (private) (radians).
pub const LIFT_SWEEP_STEP: f32 = 0.1;

/// Parameters of the planner. Distances in metres, angles in radians.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanParams {
    /// Grasps to return (K; default 10).
    pub num_grasps: usize,
    /// Annealing chains (default 24).
    pub chains: usize,
    /// Steps per chain after the initial candidate (default 12).
    pub steps: usize,
    /// Initial temperature in epsilon units (default 0.05) and per-step cooling factor (0.8).
    pub temperature: f64,
    /// Per-step cooling factor of the temperature.
    pub cooling: f64,
    /// Translation step (standard deviation per axis at the initial temperature; 0.01 m).
    pub step_translation: f32,
    /// Rotation step (standard deviation of the angle at the initial temperature; 0.2 rad).
    pub step_rotation: f32,
    /// Largest tilt of the approach from the inward normal for candidates (0.35 rad).
    pub approach_jitter: f32,
    /// Candidates put the grasp centre up to this fraction of the object radius *inside* the
    /// surface along the approach (uniformly at random; default 1.0): closing then backs the hand
    /// off until it is free, which approaches the object until first contact (GraspIt's
    /// approach-to-contact).
    pub max_depth: f32,
    /// Two kept grasps differ by at least this [`pose_distance`] (0.015).
    pub min_pose_distance: f32,
    /// Metres per radian in [`pose_distance`] (0.03).
    pub rotation_weight: f32,
    /// Deepest allowed penetration of the hand into the object or table (0.001 m).
    pub max_penetration: f32,
    /// Extra pre-grasp postures ([`Hand::postures`] after the first) on a table start with the
    /// hand this far above it (0.005 m; see `Planner::candidate_from_above` (private)).
    pub table_clearance: f32,
    /// The same for postures with level closing ([`ClosingMode::Level`]; 0.002 m): their tips
    /// keep this height while they close, so it is the lowest contact height.
    pub level_clearance: f32,
    /// Largest tilt of a level posture's approach from straight down, in candidates and
    /// (standard deviation) in search steps, which otherwise only turn it about the vertical
    /// (0.05 rad: a 17 cm wide tabletop pinch stays level within 9 mm).
    pub level_tilt: f32,
    /// Share of a level posture's candidates turned about the vertical so that its fingertips
    /// close across the object's narrow horizontal side ([`narrow_horizontal_axis`]; 0.5); the
    /// others get a random roll.
    pub narrow_share: f32,
    /// Share of the chains run after the others, given to the postures in proportion to the
    /// force-closure states the first ones found (0.5; e.g. objects flat on a table get no
    /// chains of a power pre-grasp that cannot hold them). 0: every posture in turn.
    pub adaptive_share: f32,
    /// Friction model of the final epsilon.
    pub friction: Friction,
    /// Friction cone edges during the search (4: a quarter of the hull work of 8).
    pub search_edges: usize,
    /// The robustness check; `None` skips it (quality = epsilon).
    pub robustness: Option<RobustnessParams>,
    /// Finger closing.
    pub close: CloseParams,
    /// Further rounds of `chains` chains while fewer than `num_grasps` distinct grasps are
    /// found (default 3; 0: one round only).
    pub extra_rounds: usize,
    /// How far the palm travels along the approach before the fingers close, in the execution
    /// plan of docs/GRASPS.md (0.05 m): a kept grasp's open hand must be free of the object
    /// and the table at every centimetre of that path. 0: not checked.
    pub approach_distance: f32,
    /// Penetration into the object or the table the open hand may have on its approach path
    /// (0.002 m, the simulator's `start_tolerance`).
    pub approach_tolerance: f32,
    /// The grip written into each grasp's execution plan (`squeeze`, from the object's
    /// estimated mass); `None`: no squeeze written (the executor's default).
    pub grip: Option<Grip>,
    /// What orders the scored grasps (the quality before the robustness factor).
    pub rank_by: RankBy,
    /// Distinct grasps selected and scored per grasp kept (default 2): the search's order
    /// (epsilon) is not the final one, so the final order picks from a larger set.
    pub rerank_pool: usize,
}

/// What a planned grasp's quality is, before the robustness devaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RankBy {
    /// The lift capacity of the grasp wrench space ([`Quality::lift`]): how well the grasp
    /// carries the object's weight (see the module docs for why this is the default).
    #[default]
    Lift,
    /// Ferrari-Canny epsilon, the paper's quality.
    Epsilon,
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            num_grasps: 10,
            chains: 24,
            steps: 12,
            temperature: 0.05,
            cooling: 0.8,
            step_translation: 0.01,
            step_rotation: 0.2,
            approach_jitter: 0.35,
            max_depth: 1.0,
            min_pose_distance: 0.015,
            rotation_weight: 0.03,
            max_penetration: 1e-3,
            table_clearance: 5e-3,
            level_clearance: 2e-3,
            level_tilt: 0.05,
            narrow_share: 0.5,
            adaptive_share: 0.5,
            friction: Friction::default(),
            search_edges: 4,
            robustness: Some(RobustnessParams::default()),
            close: CloseParams::default(),
            extra_rounds: 3,
            approach_distance: 0.05,
            approach_tolerance: 2e-3,
            grip: Some(Grip::default()),
            rank_by: RankBy::default(),
            rerank_pool: 2,
        }
    }
}

impl PlanParams {
    fn validate(&self) -> Result<()> {
        self.friction.validate()?;
        Friction { mu: self.friction.mu, edges: self.search_edges }.validate()?;
        let bad = |m: &str| Err(PlannerError::invalid("plan parameters", m.to_string()));
        if self.num_grasps == 0 || self.chains == 0 || self.rerank_pool == 0 {
            return bad("num_grasps, chains and rerank_pool must be positive");
        }
        let all_finite = [
            self.step_translation,
            self.step_rotation,
            self.approach_jitter,
            self.max_depth,
            self.min_pose_distance,
            self.rotation_weight,
            self.max_penetration,
            self.table_clearance,
            self.level_clearance,
            self.level_tilt,
            self.narrow_share,
            self.adaptive_share,
            self.approach_distance,
            self.approach_tolerance,
        ]
        .iter()
        .all(|x| x.is_finite() && *x >= 0.0);
        if !(all_finite && self.temperature > 0.0 && self.cooling > 0.0 && self.cooling <= 1.0) {
            return bad("steps, distances and temperatures must be finite and >= 0, cooling in (0, 1]");
        }
        if self.narrow_share > 1.0 || self.adaptive_share > 1.0 {
            return bad("narrow_share and adaptive_share must be in [0, 1]");
        }
        if let Some(g) = &self.grip {
            g.validate()?;
        }
        if let Some(r) = &self.robustness
            && !(r.shift.is_finite() && r.max_joint_change > 0.0 && (0.0..=1.0).contains(&r.factor))
        {
            return bad("robustness: shift finite, max_joint_change > 0, factor in [0, 1]");
        }
        Ok(())
    }
}

/// A planned grasp.
#[derive(Clone, Debug)]
pub struct PlannedGrasp {
    /// The closed hand: palm pose (world), joint values, contacts, penetration.
    pub closed: ClosedGrasp,
    /// Epsilon with the full friction model.
    pub epsilon: f64,
    /// Grasp wrench space volume.
    pub volume: f64,
    /// Lift capacity of the grasp wrench space ([`Quality::lift`]).
    pub lift: f64,

    /// Robust quality: [`PlanParams::rank_by`] (lift capacity or epsilon), devalued by the
    /// robustness factor when the check failed.
    pub quality: f64,
    /// Whether the robustness check passed (`None` when it was skipped).
    pub robust: Option<bool>,
    /// Which shifts failed (`[+x, -x, +y, -y, +z, -z]`), empty when skipped.
    pub failed_shifts: Vec<bool>,
    /// The pre-grasp posture the grasp closed from (index into [`Hand::postures`]).
    pub posture: usize,
}

/// One shift of the robustness check.
#[derive(Clone, Debug, PartialEq)]
pub struct ShiftCheck {
    /// The object shift (world, m).
    pub shift: Vec3,
    /// Whether the hand could be freed and closed again.
    pub freed: bool,
    /// Largest change of any joint from the original configuration (radians).
    pub max_joint_change: f32,
    /// The dof with that change.
    pub worst_dof: Option<usize>,
    /// Fingers that touched before but no longer touch at a central contact point.
    pub lost_fingers: Vec<usize>,
    /// Per finger: whether it touches the object after the shift (at any point).
    pub touching: Vec<bool>,
    /// The configuration after re-closing (empty when the hand could not be freed).
    pub q: Vec<f32>,
}

impl ShiftCheck {
    /// Whether the shift passes the check.
    pub fn passed(&self, rp: &RobustnessParams) -> bool {
        self.freed && self.max_joint_change < rp.max_joint_change && self.lost_fingers.is_empty()
    }
}

/// Counters of one planner run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanStats {
    /// Hand closings in the search.
    pub evaluations: usize,
    /// Search states in force closure (within the penetration limit).
    pub force_closure_states: usize,
    /// Grasps robustness-checked.
    pub checked: usize,
    /// Chains run in the extra rounds ([`PlanParams::extra_rounds`]).
    pub extra_chains: usize,
}

/// Distance between palm poses: translation distance plus `rotation_weight` times the rotation
/// angle (m).
pub fn pose_distance(a: &Pose, b: &Pose, rotation_weight: f32) -> f32 {
    let dq = (a.rotation.inverse() * b.rotation).normalize();
    let angle = 2.0 * dq.w.abs().min(1.0).acos();
    (a.translation - b.translation).length() + rotation_weight * angle
}

/// Pre-grasp posture `q` at palm pose `pose` with every finger that would reach through the
/// table at `table_z` pre-closed along its closing motion (steps of 0.05 rad of the fastest
/// joint) until its links clear the table by `clearance` (see [`Planner::preshape`]). Needs no
/// object, so a grasp predicted without a mesh gets the same opened hand the planner closes
/// from. `None` table: `q` unchanged.
pub fn preshape_over_table(
    hand: &Hand,
    q: &[f32],
    pose: &Pose,
    table_z: Option<f32>,
    clearance: f32,
) -> Vec<f32> {
    let mut q = q.to_vec();
    let Some(z) = table_z else { return q };
    let mut poses = vec![Pose::IDENTITY; hand.links.len()];
    for finger in &hand.fingers {
        let vmax = finger.closing.iter().map(|&(_, v)| v.abs()).fold(0.0f32, f32::max);
        if vmax <= 0.0 {
            continue;
        }
        for _ in 0..64 {
            hand.forward_into(&q, pose, &mut poses);
            let low = finger
                .links
                .iter()
                .flat_map(|&l| hand.links[l].shapes.iter().map(move |s| (s, l)))
                .map(|(s, l)| shapegrasp_hand::collision::shape_table_gap(s, &poses[l], z))
                .fold(f32::INFINITY, f32::min);
            if low >= clearance {
                break;
            }
            let mut moved = false;
            for &(d, v) in &finger.closing {
                let dof = &hand.dofs[d];
                let next = (q[d] + 0.05 * v / vmax).clamp(dof.lower, dof.upper);
                moved |= next != q[d];
                q[d] = next;
            }
            if !moved {
                break;
            }
        }
    }
    q
}

/// The quality of a contact set, with a wrench hull that rounding breaks even on joggled input
/// (rare: nearly degenerate wrench sets) scored as no force closure instead of ending the plan.
fn quality_or_zero(q: Result<Quality>) -> Result<Quality> {
    match q {
        Err(PlannerError::Hull(e)) => {
            tracing::debug!(%e, "wrench hull failed: scored as no force closure");
            Ok(Quality::default())
        }
        other => other,
    }
}

/// A standard normal sample (Box-Muller).
fn gauss(r: &mut rng::Rng) -> f32 {
    let u1 = r.random::<f32>().max(1e-12);
    let u2 = r.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

fn random_unit(r: &mut rng::Rng) -> Vec3 {
    loop {
        let v = Vec3::new(gauss(r), gauss(r), gauss(r));
        if v.length_squared() > 1e-6 {
            return v.normalize();
        }
    }
}

/// One evaluated search state.
#[derive(Clone)]
struct State {
    /// The palm pose before closing (what the search moves).
    pose: Pose,
    /// Index into [`Hand::postures`].
    posture: usize,
    score: f64,
    closed: Option<ClosedGrasp>,
    /// [`Planner::approach_is_free`] of `closed`, worked out once when a selection first asks
    /// (the extra rounds select again from all states found so far).
    approach_free: OnceCell<bool>,
}

/// Distance from a contact at which [`Planner::contact_sharpness`] looks at the surface (m):
/// about the radius of a DLR fingertip.
pub const SHARPNESS_RADIUS: f32 = 0.006;
/// Directions around a contact that [`Planner::contact_sharpness`] looks in.
pub const SHARPNESS_SAMPLES: usize = 8;

/// The planner for one hand, one object and one table.
pub struct Planner<'a> {
    hand: &'a Hand,
    mesh: &'a Mesh,
    object: Object,
    mass: MassProperties,
    table_z: Option<f32>,
    /// Highest world z of the object (m).
    top_z: f32,
    surface: SurfaceSampler,
    /// The object's narrow horizontal direction (world, unit; [`narrow_horizontal_axis`]).
    narrow: Vec3,
    /// Per posture: the principal direction of its fingertips across its approach (palm frame).
    tip_spread: Vec<Vec3>,
    /// The parameters.
    pub params: PlanParams,
}

/// The postures of `n` more chains (chain indices from `offset`): in proportion to `found`
/// (force-closure states per posture so far), by largest remainder, ties to the lower posture;
/// in turn (`(offset + k) % postures`) when nothing was found.
fn allocate_chains(found: &[usize], n: usize, offset: usize) -> Vec<usize> {
    let np = found.len().max(1);
    let sum: usize = found.iter().sum();
    if sum == 0 {
        return (0..n).map(|k| (offset + k) % np).collect();
    }
    let quota: Vec<f64> = found.iter().map(|&f| n as f64 * f as f64 / sum as f64).collect();
    let mut count: Vec<usize> = quota.iter().map(|q| q.floor() as usize).collect();
    let mut order: Vec<usize> = (0..np).collect();
    order.sort_by(|&a, &b| (quota[b] - quota[b].floor()).total_cmp(&(quota[a] - quota[a].floor())));
    let mut left = n - count.iter().sum::<usize>();
    for &p in order.iter().cycle() {
        if left == 0 {
            break;
        }
        count[p] += 1;
        left -= 1;
    }
    // Interleaved (p0, p1, p0, ...) so that chain indices mix postures.
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        for (p, c) in count.iter_mut().enumerate() {
            if *c > 0 {
                out.push(p);
                *c -= 1;
            }
        }
    }
    out
}

/// Noise of the turn that aligns a level candidate's tips with the object's narrow side (rad).
const NARROW_JITTER: f32 = 0.15;

/// The minor principal axis of the mesh's vertices projected on the horizontal plane (world,
/// unit; x for an isotropic or empty mesh): the direction in which an elongated object lying on
/// the table is narrow.
pub fn narrow_horizontal_axis(mesh: &Mesh) -> Vec3 {
    let n = mesh.vertices.len().max(1) as f64;
    let (mut mx, mut my) = (0.0f64, 0.0f64);
    for v in &mesh.vertices {
        mx += v.x as f64;
        my += v.y as f64;
    }
    let (mx, my) = (mx / n, my / n);
    let (mut sxx, mut sxy, mut syy) = (0.0f64, 0.0f64, 0.0f64);
    for v in &mesh.vertices {
        let (dx, dy) = (v.x as f64 - mx, v.y as f64 - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    // The eigenvector of the smaller eigenvalue of [[sxx, sxy], [sxy, syy]] is at angle
    // theta + pi/2, theta = atan2(2 sxy, sxx - syy) / 2 being the major axis.
    let theta = 0.5 * (2.0 * sxy).atan2(sxx - syy) + std::f64::consts::FRAC_PI_2;
    if !theta.is_finite() {
        return Vec3::X;
    }
    Vec3::new(theta.cos() as f32, theta.sin() as f32, 0.0)
}

/// The principal direction of a posture's fingertips ([`shapegrasp_hand::Finger::tip`]) in the
/// plane across its approach (palm frame, unit; the approach's any orthonormal vector for hands
/// without tips).
fn tip_spread(hand: &Hand, posture: &shapegrasp_hand::Posture) -> Vec3 {
    let fallback = posture.approach.any_orthonormal_vector();
    let Ok(poses) = hand.forward(&posture.q, &Pose::IDENTITY) else { return fallback };
    let a = posture.approach;
    let tips: Vec<Vec3> = hand
        .fingers
        .iter()
        .filter_map(|f| f.tip.map(|(l, t)| poses[l].transform_point(t)))
        .map(|p| p - a * p.dot(a))
        .collect();
    if tips.len() < 2 {
        return fallback;
    }
    let mean = tips.iter().copied().sum::<Vec3>() / tips.len() as f32;
    // Power iteration on the 3x3 scatter matrix (rank <= 2: the points lie across `a`).
    let scatter = |v: Vec3| tips.iter().map(|p| (*p - mean) * (*p - mean).dot(v)).sum::<Vec3>();
    let mut v = (tips[tips.len() - 1] - tips[0]).normalize_or(fallback);
    for _ in 0..32 {
        v = scatter(v).normalize_or(fallback);
    }
    v
}

impl<'a> Planner<'a> {
    /// A planner for `mesh` (world frame, metres) resting above a table at height `table_z`
    /// (world z; `None`: no table).
    pub fn new(hand: &'a Hand, mesh: &'a Mesh, table_z: Option<f32>, params: PlanParams) -> Result<Self> {
        params.validate()?;
        if let Some(z) = table_z
            && !z.is_finite()
        {
            return Err(PlannerError::invalid("table_z", "must be finite"));
        }
        let object = Object::new(mesh).map_err(|e| PlannerError::invalid("object mesh", e.to_string()))?;
        let mass = MassProperties::of_mesh(mesh, "object mesh")?;
        let surface =
            SurfaceSampler::new(mesh).map_err(|e| PlannerError::invalid("object mesh", e.to_string()))?;
        let top_z = mesh.aabb().map_or(0.0, |b| b.max.z);
        let narrow = narrow_horizontal_axis(mesh);
        let tip_spread = hand.postures.iter().map(|p| tip_spread(hand, p)).collect();
        Ok(Self { hand, mesh, object, mass, table_z, top_z, surface, narrow, tip_spread, params })
    }

    /// The object's mass properties.
    pub fn mass(&self) -> &MassProperties {
        &self.mass
    }

    fn scene(&self, shift: Vec3) -> Scene<'_> {
        let s = Scene::new(&self.object).with_object_pose(Pose::from_translation(shift));
        match self.table_z {
            Some(z) => s.with_table(z),
            None => s,
        }
    }

    /// Penetration of the hand at configuration `q` and palm pose `pose` (world) into the unshifted
    /// object and the table (e.g. to check a predicted grasp as it is, without re-closing).
    pub fn penetration_at(&self, q: &[f32], pose: &Pose) -> Result<shapegrasp_hand::Penetration> {
        let links =
            self.hand.forward(q, pose).map_err(|e| PlannerError::invalid("configuration", e.to_string()))?;
        Ok(self.hand.penetration(&links, &self.scene(Vec3::ZERO)))
    }

    /// Closes the hand from its pre-grasp posture at palm pose `pose` (world) on the unshifted
    /// object (backing off first when it collides); `None` when it cannot be freed.
    pub fn close_at(&self, pose: &Pose) -> Result<Option<ClosedGrasp>> {
        self.close_at_posture(pose, 0)
    }

    /// [`Planner::close_at`] from pre-grasp posture `posture` ([`Hand::postures`]; an index out
    /// of range is an error).
    pub fn close_at_posture(&self, pose: &Pose, posture: usize) -> Result<Option<ClosedGrasp>> {
        if posture >= self.hand.postures.len() {
            return Err(PlannerError::invalid("posture", format!("{posture} out of range")));
        }
        self.close(&self.scene(Vec3::ZERO), pose, posture)
    }

    fn close(&self, scene: &Scene, pose: &Pose, posture: usize) -> Result<Option<ClosedGrasp>> {
        let q = self.preshape_posture(pose, posture);
        self.hand
            .close_mode(scene, pose, &q, self.hand.postures[posture].closing, &self.params.close)
            .map_err(|e| PlannerError::invalid("finger closing", e.to_string()))
    }

    /// The start posture at palm pose `pose`: the pre-grasp posture, with every finger that
    /// would reach through the table pre-closed along its closing motion (steps of 0.05 rad of
    /// the fastest joint) until it clears the table. The DLR hand's opened thumb points 16 cm
    /// along the approach: from above, every object lower than that had the thumb through the
    /// table. Depends on the palm pose and the table only (not on the object), so the robustness
    /// check re-closes from the same posture.
    pub fn preshape(&self, pose: &Pose) -> Vec<f32> {
        self.preshape_posture(pose, 0)
    }

    /// [`Planner::preshape`] from pre-grasp posture `posture` (index into [`Hand::postures`],
    /// which must be in range).
    pub fn preshape_posture(&self, pose: &Pose, posture: usize) -> Vec<f32> {
        preshape_over_table(
            self.hand,
            &self.hand.postures[posture].q,
            pose,
            self.table_z,
            2.0 * self.params.close.touch_tolerance,
        )
    }

    /// Contacts of a closed grasp in the object frame (= world; the object is not moved).
    fn contacts(closed: &ClosedGrasp, out: &mut Vec<Contact>) {
        out.clear();
        out.extend(closed.contacts.iter().map(|c| Contact { point: c.point, normal: c.normal }));
    }

    /// The search's cheaper contact set: each link's closest contact only (the hand crate lists
    /// it first, before the link's extra contact-point contacts), about a third of the wrenches.
    fn primary_contacts(closed: &ClosedGrasp, out: &mut Vec<Contact>) {
        out.clear();
        let mut last = None;
        for c in &closed.contacts {
            if last != Some(c.link) {
                out.push(Contact { point: c.point, normal: c.normal });
                last = Some(c.link);
            }
        }
    }

    /// Whether a closed hand stays within the planner's penetration limit
    /// ([`PlanParams::max_penetration`]) into the object and the table, as its own grasps must.
    pub fn admissible(&self, closed: &ClosedGrasp) -> bool {
        closed.penetration.object <= self.params.max_penetration
            && closed.penetration.table <= self.params.max_penetration
    }

    /// Closes at `pose` and scores it for the search.
    fn evaluate(
        &self,
        pose: Pose,
        posture: usize,
        eval: &mut QualityEvaluator,
        buf: &mut Vec<Contact>,
    ) -> Result<State> {
        let scene = self.scene(Vec3::ZERO);
        let Some(closed) = self.close(&scene, &pose, posture)? else {
            return Ok(State { pose, posture, score: -1.0, closed: None, approach_free: OnceCell::new() });
        };
        if !self.admissible(&closed) {
            return Ok(State { pose, posture, score: -1.0, closed: None, approach_free: OnceCell::new() });
        }
        let touching = closed.finger_contact.iter().filter(|&&t| t).count();
        let nf = closed.finger_contact.len().max(1);
        let mut score = 0.1 * (touching as f64 / nf as f64 - 1.0) - 0.01;
        if touching >= 2 {
            // The links' closest contacts first (a third of the hull work); all contacts when
            // those alone are not in force closure (few links touching, e.g. fingertip grasps).
            Self::primary_contacts(&closed, buf);
            let mut q = quality_or_zero(eval.evaluate(buf, &self.mass))?;
            if !q.force_closure() && buf.len() < closed.contacts.len() {
                Self::contacts(&closed, buf);
                q = quality_or_zero(eval.evaluate(buf, &self.mass))?;
            }
            if q.force_closure() {
                score = q.epsilon;
            }
        }
        Ok(State { pose, posture, score, closed: Some(closed), approach_free: OnceCell::new() })
    }

    /// A candidate palm pose (see the module docs). With a table, up to 16 draws are made until
    /// the open hand clears the table both at the pose and with its grasp centre at the surface
    /// point (closing backs it off between the two): approaches from below the table or whose
    /// thumb would dig into it are not worth a closing.
    ///
    /// Extra postures (`posture > 0`, e.g. a fingertip pinch for objects that are small next to
    /// the hand) on a table approach from above instead (`Planner::candidate_from_above` (private)).
    fn candidate(&self, r: &mut rng::Rng, posture: usize) -> Pose {
        let center = self.hand.postures[posture].grasp_center;
        if posture > 0
            && let Some(z) = self.table_z
        {
            return self.candidate_from_above(r, posture, z);
        }
        let mut poses = vec![Pose::IDENTITY; self.hand.links.len()];
        let mut pose = Pose::IDENTITY;
        for _ in 0..16 {
            let (p, n, _) = self.surface.draw(self.mesh, r);
            let inward = -n;
            let tilt = self.params.approach_jitter * r.random::<f32>().sqrt();
            let axis = inward.any_orthonormal_vector();
            let axis = Quat::from_axis_angle(inward, std::f32::consts::TAU * r.random::<f32>()) * axis;
            let dir = Quat::from_axis_angle(axis, tilt) * inward;
            let roll = std::f32::consts::TAU * r.random::<f32>();
            let depth = self.params.max_depth * self.mass.radius as f32 * r.random::<f32>();
            pose = self.hand.pose_facing_center(center, p, dir, roll, -depth);
            let Some(z) = self.table_z else { return pose };
            let clear = |pose: &Pose, poses: &mut [Pose]| {
                self.hand.forward_into(&self.preshape_posture(pose, posture), pose, poses);
                let scene = Scene::new(&self.object).with_table(z);
                (0..poses.len())
                    .all(|l| self.hand.link_table_gap(l, &poses[l], &scene) >= -self.params.max_penetration)
            };
            let at_surface = self.hand.pose_facing_center(center, p, dir, roll, 0.0);
            if clear(&pose, &mut poses) && (posture > 0 || clear(&at_surface, &mut poses)) {
                return pose;
            }
        }
        pose
    }

    /// A candidate of an extra posture on a table: from above (the approach tilted from straight
    /// down by up to `approach_jitter`, random roll), the grasp centre above the centre of mass
    /// (offset horizontally by a normal sample of 0.2 object radii per axis) at the object's top,
    /// then lifted until the hand clears the table (`Planner::lift_above_table` (private)): the fingertips
    /// close around the object just above the table.
    fn candidate_from_above(&self, r: &mut rng::Rng, posture: usize, table_z: f32) -> Pose {
        let mut poses = vec![Pose::IDENTITY; self.hand.links.len()];
        let (center, approach) =
            (self.hand.postures[posture].grasp_center, self.hand.postures[posture].approach);
        let jitter =
            if self.level_on_table(posture) { self.params.level_tilt } else { self.params.approach_jitter };
        let tilt = jitter * r.random::<f32>().sqrt();
        let axis = Quat::from_rotation_z(std::f32::consts::TAU * r.random::<f32>()) * Vec3::X;
        let dir = Quat::from_axis_angle(axis, tilt) * Vec3::NEG_Z;
        let roll = std::f32::consts::TAU * r.random::<f32>();
        let com = self.mass.center_of_mass.as_vec3();
        let spread = 0.2 * self.mass.radius as f32;
        let target = Vec3::new(com.x + spread * gauss(r), com.y + spread * gauss(r), self.top_z);
        let mut pose = self.hand.pose_facing_posture(center, approach, target, dir, roll, 0.0);
        if self.level_on_table(posture) && r.random::<f32>() < self.params.narrow_share {
            // Turn about the vertical so that the tips close across the object's narrow side.
            let w = pose.rotation * self.tip_spread[posture];
            let n = self.narrow;
            let angle = (w.x * n.y - w.y * n.x).atan2(w.x * n.x + w.y * n.y) + NARROW_JITTER * gauss(r);
            let turn = Quat::from_rotation_z(angle);
            let c = pose.transform_point(center);
            let rotation = (turn * pose.rotation).normalize();
            pose = Pose::from_parts(c - rotation * center, rotation);
        }
        self.lift_above_table(pose, posture, table_z, &mut poses)
    }

    /// `pose` moved up or down (world z) so that the hand at posture `posture`, and along the
    /// first [`LIFT_SWEEP_STEPS`] x [`LIFT_SWEEP_STEP`] radians of its closing motion, clears the
    /// table at `table_z` by `table_clearance`: the fingertips then close around the object just
    /// above the table. (Without the sweep, fingertips that dip while closing touch the table
    /// first and stop, short of the object.)
    fn lift_above_table(&self, pose: Pose, posture: usize, table_z: f32, poses: &mut [Pose]) -> Pose {
        let scene = Scene::new(&self.object).with_table(table_z);
        let mut gap = f32::INFINITY;
        let mut q = self.hand.postures[posture].q.clone();
        // Level closing keeps the tips at their start height: the start posture is the sweep.
        let (sweep, want) = match self.hand.postures[posture].closing {
            ClosingMode::Joint => (LIFT_SWEEP_STEPS, self.params.table_clearance),
            ClosingMode::Level { .. } => (0, self.params.level_clearance),
        };
        for k in 0..=sweep {
            if k > 0 {
                for finger in &self.hand.fingers {
                    let vmax = finger.closing.iter().map(|&(_, v)| v.abs()).fold(0.0f32, f32::max);
                    if vmax <= 0.0 {
                        continue;
                    }
                    for &(d, v) in &finger.closing {
                        let dof = &self.hand.dofs[d];
                        q[d] = (q[d] + LIFT_SWEEP_STEP * v / vmax).clamp(dof.lower, dof.upper);
                    }
                }
            }
            self.hand.forward_into(&q, &pose, poses);
            for (l, p) in poses.iter().enumerate() {
                gap = gap.min(self.hand.link_table_gap(l, p, &scene));
            }
        }
        Pose::from_parts(pose.translation + Vec3::Z * (want - gap), pose.rotation)
    }

    /// Whether posture `posture` closes level ([`ClosingMode::Level`]) above a table.
    fn level_on_table(&self, posture: usize) -> bool {
        self.table_z.is_some() && matches!(self.hand.postures[posture].closing, ClosingMode::Level { .. })
    }

    fn perturb(&self, pose: &Pose, posture: usize, scale: f32, r: &mut rng::Rng) -> Pose {
        let grasp_center = self.hand.postures[posture].grasp_center;
        let center = pose.transform_point(grasp_center);
        let dt = self.params.step_translation * scale * Vec3::new(gauss(r), gauss(r), gauss(r));
        let dq = if self.level_on_table(posture) {
            // Level tips stay level: turn about the vertical, tilt only by `level_tilt`.
            let tilt = Quat::from_axis_angle(random_unit(r), self.params.level_tilt * scale * gauss(r));
            tilt * Quat::from_rotation_z(self.params.step_rotation * scale * gauss(r))
        } else {
            Quat::from_axis_angle(random_unit(r), self.params.step_rotation * scale * gauss(r))
        };
        let rotation = (dq * pose.rotation).normalize();
        let new_center = center + dt;
        Pose::from_parts(new_center - rotation * grasp_center, rotation)
    }

    /// One annealing chain; returns every admissible force-closure state it visited. Chain
    /// `index` (its random stream) starts from posture `posture` ([`Hand::postures`]) and keeps
    /// it.
    fn chain(&self, seed: u64, index: usize, posture: usize) -> Result<(Vec<State>, usize)> {
        let mut r = rng::stream(seed, index as u64);
        let mut eval =
            QualityEvaluator::new(Friction { mu: self.params.friction.mu, edges: self.params.search_edges });
        let mut buf = Vec::new();
        let mut out = Vec::new();
        let mut poses = vec![Pose::IDENTITY; self.hand.links.len()];
        let mut cur = self.evaluate(self.candidate(&mut r, posture), posture, &mut eval, &mut buf)?;
        let mut evaluations = 1;
        // Infeasible start (cannot be freed or penetrates): try a few fresh candidates.
        for _ in 0..3 {
            if cur.closed.is_some() {
                break;
            }
            cur = self.evaluate(self.candidate(&mut r, posture), posture, &mut eval, &mut buf)?;
            evaluations += 1;
        }
        if cur.score > 0.0 {
            out.push(cur.clone());
        }
        let mut t = self.params.temperature;
        for _ in 0..self.params.steps {
            let scale = (t / self.params.temperature).sqrt().max(0.2) as f32;
            let mut pose = self.perturb(&cur.pose, posture, scale, &mut r);
            if posture > 0
                && let Some(z) = self.table_z
            {
                pose = self.lift_above_table(pose, posture, z, &mut poses);
            }
            let next = self.evaluate(pose, posture, &mut eval, &mut buf)?;
            evaluations += 1;
            if next.score > 0.0 {
                out.push(next.clone());
            }
            let accept = next.score >= cur.score || r.random::<f64>() < ((next.score - cur.score) / t).exp();
            if accept && next.closed.is_some() {
                cur = next;
            }
            t *= self.params.cooling;
        }
        Ok((out, evaluations))
    }

    /// The robustness check of a closed grasp: per shift, whether it failed.
    pub fn robustness_failures(&self, closed: &ClosedGrasp, rp: &RobustnessParams) -> Result<Vec<bool>> {
        Ok(self.robustness_checks(closed, rp)?.iter().map(|c| !c.passed(rp)).collect())
    }

    /// The six shifts of the robustness check (`[+x, -x, +y, -y, +z, -z]`) with what each found.
    pub fn robustness_checks(&self, closed: &ClosedGrasp, rp: &RobustnessParams) -> Result<Vec<ShiftCheck>> {
        let mut out = Vec::with_capacity(6);
        // The dofs of the fingers that hold the object: a finger that missed it may swing freely.
        let mut held = vec![false; self.hand.dof()];
        for (f, finger) in self.hand.fingers.iter().enumerate() {
            if closed.finger_contact[f] {
                for &(d, _) in &finger.closing {
                    held[d] = true;
                }
            }
        }
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut shift = Vec3::ZERO;
                shift[axis] = sign * rp.shift;
                let scene = self.scene(shift);
                // Re-closed from the grasp's own start posture at its (backed-off) palm pose.
                let again = self
                    .hand
                    .close_mode(&scene, &closed.palm_pose, &closed.q_start, closed.mode, &self.params.close)
                    .map_err(|e| PlannerError::invalid("finger closing", e.to_string()))?;
                let check = match again {
                    None => ShiftCheck {
                        shift,
                        freed: false,
                        max_joint_change: 0.0,
                        worst_dof: None,
                        lost_fingers: vec![],
                        touching: vec![],
                        q: vec![],
                    },
                    Some(again) => {
                        let (mut worst, mut worst_dof) = (0.0f32, None);
                        for (d, (a, b)) in again.q.iter().zip(&closed.q).enumerate() {
                            if held[d] && (a - b).abs() > worst {
                                worst = (a - b).abs();
                                worst_dof = Some(d);
                            }
                        }
                        let lost_fingers = (0..closed.finger_contact.len())
                            .filter(|&f| {
                                if closed.finger_touches_central(f) {
                                    !again.finger_touches_central(f)
                                } else {
                                    closed.finger_contact[f] && !again.finger_contact[f]
                                }
                            })
                            .collect();
                        ShiftCheck {
                            shift,
                            freed: true,
                            max_joint_change: worst,
                            worst_dof,
                            lost_fingers,
                            touching: again.finger_contact.clone(),
                            q: again.q.clone(),
                        }
                    }
                };
                tracing::debug!(?check, "robustness shift");
                out.push(check);
            }
        }
        Ok(out)
    }

    /// How sharp the surface is under a contact at `point` with outward normal `normal`: the
    /// largest angle (radians) between `normal` and the face normals of the surface a finger
    /// radius ([`SHARPNESS_RADIUS`]) away from the contact in its tangent plane. 0 on a flat
    /// patch; pi/2 at the edge of a box; atan(6 / (r + 6)) on a cylinder of r mm radius. A
    /// diagnostic (`examples/sim_diagnose` prints the largest of a grasp's contacts): the
    /// hypothesis that fingertips roll off sharp contacts did not hold on the procedural tuning
    /// objects (grasps on sharp contacts lifted as often as the others, docs/RESULTS.md), so the
    /// ranking does not use it.
    pub fn contact_sharpness(&self, point: Vec3, normal: Vec3) -> f32 {
        let t1 = normal.any_orthonormal_vector();
        let t2 = normal.cross(t1);
        let mut worst = 0.0f32;
        for k in 0..SHARPNESS_SAMPLES {
            let a = std::f32::consts::TAU * k as f32 / SHARPNESS_SAMPLES as f32;
            // Pushed out along the normal by the radius, so that the projection reaches round
            // a convex edge onto the next face instead of back onto the contact's own.
            let p = point + SHARPNESS_RADIUS * (a.cos() * t1 + a.sin() * t2 + normal);
            if let Some(n) = self.object.face_normal_within(p, 4.0 * SHARPNESS_RADIUS) {
                worst = worst.max(n.dot(normal).clamp(-1.0, 1.0).acos());
            }
        }
        worst
    }

    /// The quality of a grasp before the robustness factor ([`PlanParams::rank_by`]).
    pub fn base_quality(&self, epsilon: f64, lift: f64) -> f64 {
        match self.params.rank_by {
            RankBy::Lift => lift,
            RankBy::Epsilon => epsilon,
        }
    }

    /// Scores a closed grasp with the full friction model and the robustness check.
    pub fn score(&self, closed: ClosedGrasp, eval: &mut QualityEvaluator) -> Result<PlannedGrasp> {
        self.score_posture(closed, 0, eval)
    }

    /// [`Planner::score`] of a grasp closed from posture `posture` (recorded in the result).
    pub fn score_posture(
        &self,
        closed: ClosedGrasp,
        posture: usize,
        eval: &mut QualityEvaluator,
    ) -> Result<PlannedGrasp> {
        let mut buf = Vec::new();
        Self::contacts(&closed, &mut buf);
        let q = quality_or_zero(eval.evaluate(&buf, &self.mass))?;
        let (robust, failed_shifts) = match &self.params.robustness {
            None => (None, Vec::new()),
            Some(rp) => {
                let failed = self.robustness_failures(&closed, rp)?;
                (Some(!failed.iter().any(|&f| f)), failed)
            }
        };
        let factor = match (robust, &self.params.robustness) {
            (Some(false), Some(rp)) => rp.factor,
            _ => 1.0,
        };
        let quality = self.base_quality(q.epsilon, q.lift) * factor;
        Ok(PlannedGrasp {
            closed,
            epsilon: q.epsilon,
            volume: q.volume,
            lift: q.lift,
            quality,
            robust,
            failed_shifts,
            posture,
        })
    }

    /// Plans up to `num_grasps` distinct force-closure grasps, best (robust quality) first.
    pub fn plan(&self, seed: u64) -> Result<(Vec<PlannedGrasp>, PlanStats)> {
        // Phase 1: the first `1 - adaptive_share` of the chains, postures in turn.
        let np = self.hand.postures.len();
        let total = self.params.chains;
        let first = if np > 1 {
            total - ((total as f32 * self.params.adaptive_share) as usize).min(total - np.min(total))
        } else {
            total
        };
        let mut chains: Vec<(Vec<State>, usize)> =
            (0..first).into_par_iter().map(|i| self.chain(seed, i, i % np)).collect::<Result<_>>()?;
        // Phase 2: the rest to the postures by their share of phase 1's force-closure states
        // (largest remainder; in turn when phase 1 found none).
        let mut found = vec![0usize; np];
        for (states, _) in &chains {
            for st in states {
                found[st.posture] += 1;
            }
        }
        let postures = allocate_chains(&found, total - first, first);
        let more: Vec<(Vec<State>, usize)> = postures
            .into_par_iter()
            .enumerate()
            .map(|(k, p)| self.chain(seed, first + k, p))
            .collect::<Result<_>>()?;
        chains.extend(more);
        let mut stats = PlanStats::default();
        let mut states: Vec<State> = Vec::new();
        for (s, n) in chains {
            stats.evaluations += n;
            states.extend(s);
        }
        let mut picked = self.select(&states);
        // Objects whose grasps are rare (a plate's rim, a flat tool) get more rounds of chains,
        // in proportion to what each posture found so far, until enough distinct grasps are
        // found or the rounds are spent: the common object pays nothing for them.
        let mut next = total;
        for _ in 0..self.params.extra_rounds {
            if picked.len() >= self.params.num_grasps {
                break;
            }
            let mut found = vec![0usize; np];
            for st in &states {
                found[st.posture] += 1;
            }
            let postures = allocate_chains(&found, total, next);
            let more: Vec<(Vec<State>, usize)> = postures
                .into_par_iter()
                .enumerate()
                .map(|(k, p)| self.chain(seed, next + k, p))
                .collect::<Result<_>>()?;
            next += total;
            stats.extra_chains += total;
            for (s, n) in more {
                stats.evaluations += n;
                states.extend(s);
            }
            picked = self.select(&states);
        }
        stats.force_closure_states = states.len();
        stats.checked = picked.len();
        let mut grasps: Vec<PlannedGrasp> = picked
            .into_par_iter()
            .map_init(
                || QualityEvaluator::new(self.params.friction),
                |eval, (c, p)| self.score_posture(c, p, eval),
            )
            .collect::<Result<_>>()?;
        // Stable: equal qualities keep the search's order.
        grasps.sort_by(|a, b| b.quality.total_cmp(&a.quality));
        grasps.truncate(self.params.num_grasps);
        Ok((grasps, stats))
    }

    /// The best force-closure states of `states`, greedily kept when their palm poses are at
    /// least `min_pose_distance` from every one kept before, up to `num_grasps x rerank_pool`.
    fn select(&self, states: &[State]) -> Vec<(ClosedGrasp, usize)> {
        let mut order: Vec<&State> = states.iter().collect();
        // Stable sort: ties keep chain order, so the result is deterministic.
        order.sort_by(|a, b| b.score.total_cmp(&a.score));
        let mut picked: Vec<(ClosedGrasp, usize)> = Vec::new();
        for s in order {
            let Some(closed) = &s.closed else { continue };
            let far = picked.iter().all(|(p, _)| {
                pose_distance(&p.palm_pose, &closed.palm_pose, self.params.rotation_weight)
                    >= self.params.min_pose_distance
            });
            if far && *s.approach_free.get_or_init(|| self.approach_is_free(closed)) {
                picked.push((closed.clone(), s.posture));
                if picked.len() == self.params.num_grasps * self.params.rerank_pool {
                    break;
                }
            }
        }
        picked
    }

    /// Whether the open hand (`closed.q_start`) is free of the object and the table, within
    /// `approach_tolerance`, at every centimetre of the approach path from `approach_distance`
    /// back along the approach to the palm pose: a robot executing the grasp (docs/GRASPS.md)
    /// starts there and moves the open hand in. A start in the table or a path through the
    /// object fails in execution however well the closed hand holds; the closing itself only
    /// guarantees the last pose.
    pub fn approach_is_free(&self, closed: &ClosedGrasp) -> bool {
        let d = self.params.approach_distance;
        if d <= 0.0 {
            return true;
        }
        let dir = self.hand.approach_world(&closed.palm_pose);
        let n = (d / 0.01).ceil().max(1.0) as usize;
        (1..=n).all(|k| {
            let back = d * k as f32 / n as f32;
            let pose = Pose::from_parts(closed.palm_pose.translation - dir * back, closed.palm_pose.rotation);
            self.penetration_at(&closed.q_start, &pose).is_ok_and(|p| {
                p.object <= self.params.approach_tolerance && p.table <= self.params.approach_tolerance
            })
        })
    }

    /// The grasps as the project's JSON format.
    pub fn to_file(&self, grasps: &[PlannedGrasp]) -> GraspFile {
        let squeeze = self.params.grip.as_ref().and_then(|g| g.squeeze(self.mass.volume));
        GraspFile {
            timings: None,
            hand: self.hand.name.clone(),
            frame: "world".into(),
            grasps: grasps
                .iter()
                .map(|g| {
                    let p = &g.closed.palm_pose;
                    GraspRecord {
                        position: p.translation.to_array(),
                        orientation: p.rotation.normalize().to_array(),
                        joints: self.hand.joint_map(&g.closed.q).into_iter().collect(),
                        pregrasp: Some(self.hand.joint_map(&g.closed.q_start).into_iter().collect()),
                        approach: Some(self.hand.approach_world(p).normalize().to_array()),
                        waypoints: (!g.closed.path.is_empty()).then(|| {
                            g.closed
                                .path
                                .iter()
                                .map(|q| self.hand.joint_map(q).into_iter().collect())
                                .collect()
                        }),
                        squeeze,
                        epsilon: g.epsilon,
                        quality: g.quality,
                        volume: Some(g.volume),
                        lift: Some(g.lift),
                        robust: g.robust,
                        sim_success: None,
                        contacts: g
                            .closed
                            .contacts
                            .iter()
                            .map(|c| ContactRecord {
                                point: c.point.to_array(),
                                normal: c.normal.to_array(),
                                link: self.hand.links[c.link].name.clone(),
                                central: c.central,
                            })
                            .collect(),
                    }
                })
                .collect(),
        }
    }
}

/// The result of [`plan_object`].
#[derive(Clone, Debug)]
pub struct ObjectPlan {
    /// The grasps in the project's JSON format (world frame), best first.
    pub file: GraspFile,
    /// The grasps with their closing details, in the same order.
    pub grasps: Vec<PlannedGrasp>,
    /// Counters of the search.
    pub stats: PlanStats,
}

/// Plans up to `params.num_grasps` grasps of `hand` on one object: `mesh` in the world frame
/// (metres, outward faces; at real size, standing on the table), the table plane at world
/// `z = table_z` (`None`: no table). Deterministic for a seed, independent of the thread count.
pub fn plan_object(
    mesh: &Mesh,
    table_z: Option<f32>,
    hand: &Hand,
    params: &PlanParams,
    seed: u64,
) -> Result<ObjectPlan> {
    let planner = Planner::new(hand, mesh, table_z, params.clone())?;
    let (grasps, stats) = planner.plan(seed)?;
    Ok(ObjectPlan { file: planner.to_file(&grasps), grasps, stats })
}

#[cfg(test)]
mod tests {
    use super::allocate_chains;

    #[test]
    fn chains_follow_the_force_closure_found() {
        // In proportion: 12 chains for 0 / 3 / 9 states.
        let a = allocate_chains(&[0, 3, 9], 12, 12);
        assert_eq!((0..3).map(|p| a.iter().filter(|&&x| x == p).count()).collect::<Vec<_>>(), [0, 3, 9]);
        // Largest remainder, ties to the lower posture, interleaved.
        assert_eq!(allocate_chains(&[1, 1, 1], 4, 0), [0, 1, 2, 0]);
        assert_eq!(allocate_chains(&[1, 2], 4, 0), [0, 1, 1, 1]);
        // Nothing found: in turn, continuing the chain indices.
        assert_eq!(allocate_chains(&[0, 0, 0], 5, 13), [1, 2, 0, 1, 2]);
        assert!(allocate_chains(&[4, 0], 0, 3).is_empty());
    }
}
