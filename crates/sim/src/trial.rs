//! The lift protocol: settle, place, approach, close and squeeze, lift, hold (optionally
//! disturb), and the outcome.

use std::time::Instant;

use rapier3d::prelude::{ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::{Mat4, Pose, Vec3};
use shapegrasp_hand::Hand;
use shapegrasp_planner::format::GraspRecord;

use crate::error::{Result, SimError};
use crate::object::SimObject;
use crate::params::SimParams;
use crate::rig::{HAND, OBJECT, Rig, TABLE, groups};

/// A grasp as the robot executes it (see the execution plan in docs/GRASPS.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Execution {
    /// Palm frame pose in the world where the fingers close.
    pub pose: Pose,
    /// The closed configuration (one value per dof).
    pub joints: Vec<f32>,
    /// The opened configuration the hand approaches with (one value per dof).
    pub pregrasp: Vec<f32>,
    /// Unit direction (world) the palm travels over the last centimetres.
    pub approach: Vec3,
    /// Configurations the closing passes through between `pregrasp` and `joints` (one value
    /// per dof each; empty: the straight joint line).
    pub waypoints: Vec<Vec<f32>>,
    /// How far past `joints` the fingers are driven (rad; `None`: [`SimParams::squeeze`]).
    pub squeeze: Option<f32>,
}

impl Execution {
    /// The execution plan of grasp record `index` for `hand`. Records without a `pregrasp` use
    /// the hand's main pre-grasp posture, without an `approach` the hand's approach axis at the
    /// pose (files written before the execution plan existed).
    pub fn from_record(hand: &Hand, record: &GraspRecord, index: usize) -> Result<Self> {
        let bad = |message: String| SimError::Grasp { index, message };
        let rotation = shapegrasp_geometry::math::Quat::from_array(record.orientation);
        if !(rotation.is_finite() && (rotation.length() - 1.0).abs() < 1e-3) {
            return Err(bad("orientation is not a unit quaternion".into()));
        }
        let pose = Pose::from_parts(Vec3::from_array(record.position), rotation.normalize());
        let joints = hand.config_from_map(&record.joints).map_err(|e| bad(e.to_string()))?;
        let pregrasp = match &record.pregrasp {
            Some(p) => hand.config_from_map(p).map_err(|e| bad(format!("pregrasp: {e}")))?,
            None => hand.pregrasp.clone(),
        };
        let approach = match record.approach {
            Some(a) => Vec3::from_array(a),
            None => hand.approach_world(&pose),
        };
        if !(approach.is_finite() && (approach.length() - 1.0).abs() < 1e-3) {
            return Err(bad("approach is not a unit vector".into()));
        }
        let n = record.waypoints.as_ref().map_or(0, Vec::len);
        let waypoints = record
            .waypoints
            .iter()
            .flatten()
            .enumerate()
            .map(|(k, w)| {
                let named = hand.config_from_map(w).map_err(|e| bad(format!("waypoints[{k}]: {e}")))?;
                // Joints a waypoint leaves out stay on the straight line from the pregrasp to
                // the joints.
                let t = (k + 1) as f32 / (n + 1) as f32;
                Ok(pregrasp
                    .iter()
                    .zip(&joints)
                    .zip(named)
                    .enumerate()
                    .map(
                        |(d, ((a, b), v))| {
                            if w.contains_key(&hand.dofs[d].name) { v } else { a + (b - a) * t }
                        },
                    )
                    .collect())
            })
            .collect::<Result<Vec<Vec<f32>>>>()?;
        let finite = joints.iter().chain(&pregrasp).chain(waypoints.iter().flatten()).all(|v| v.is_finite());
        if !(pose.translation.is_finite() && finite) {
            return Err(bad("a non-finite number".into()));
        }
        use shapegrasp_planner::format::MAX_SQUEEZE;
        let squeeze = record.squeeze;
        if squeeze.is_some_and(|s| !(0.0..=MAX_SQUEEZE).contains(&s)) {
            return Err(bad(format!("squeeze is not in [0, {MAX_SQUEEZE}] rad")));
        }
        Ok(Self { pose, joints, pregrasp, approach: approach.normalize(), waypoints, squeeze })
    }

    /// The same grasp with the palm moved by `offset` (world): an object shifted by `-offset`.
    pub fn shifted(&self, offset: Vec3) -> Self {
        let mut e = self.clone();
        e.pose.translation += offset;
        e
    }
}

/// How a simulated grasp ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The object rose at least [`SimParams::success_lift`] and still touches the hand.
    Success,
    /// The hand closed and lifted, but the object stayed behind or fell out.
    Dropped,
    /// The opened hand at the backed-off start already penetrates the object or the table.
    InvalidStart,
    /// The simulation became non-finite or blew up (counted, never a panic).
    SimError,
}

/// The result of one simulated grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// How it ended.
    pub outcome: Outcome,
    /// Rise of the object's centre of mass from its settled pose to the end of the hold (m).
    pub lift: f32,
    /// Motion of the object's centre of mass in the palm frame from the end of the squeeze to
    /// the end of the hold (m): how much it slipped.
    pub slip: f32,
    /// Hand links touching the object at the end.
    pub contacts: usize,
    /// Deepest penetration of the hand into object or table at the backed-off start (m).
    pub start_penetration: f32,
    /// Motion of the object while it settled alone on the table (m).
    pub settle_drift: f32,
    /// Motion of the object's centre of mass from its settled place to the end of the squeeze
    /// (m): large when the closing fingers pushed it away instead of enclosing it.
    #[serde(default)]
    pub close_motion: f32,
    /// With [`SimParams::disturb`]: whether the object stayed within
    /// [`SimParams::disturb_limit`] of its held place under all six pushes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturb_passed: Option<bool>,
    /// With [`SimParams::disturb`]: the largest motion of the object in the palm frame under
    /// the pushes (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturb_motion: Option<f32>,
    /// The joint configuration measured at the end of the squeeze (per dof, radians).
    pub closed: Vec<f32>,
    /// Simulated time (s).
    pub sim_time: f32,
    /// Wall time (s).
    pub wall_time: f32,
}

impl Trial {
    /// Whether the grasp held (and, when disturbed, passed the pushes).
    pub fn lifted(&self) -> bool {
        self.outcome == Outcome::Success && self.disturb_passed != Some(false)
    }
}

/// The object and the table, prepared once per object pose.
#[derive(Clone)]
pub struct Scene<'a> {
    /// The object (collision shape and mass in the mesh frame).
    pub object: &'a SimObject,
    /// The object's pose in the world (the mesh frame's).
    pub object_pose: Pose,
    /// Height of the table top (world z).
    pub table_z: f32,
}

impl<'a> Scene<'a> {
    /// The object as its mesh stands, on a table at the mesh's lowest point.
    pub fn new(object: &'a SimObject) -> Self {
        Self { object, object_pose: Pose::IDENTITY, table_z: object.bottom }
    }
}

/// The world of a trial before the hand arrives: table and settled object.
struct Stage {
    world: PhysicsWorld,
    object: RigidBodyHandle,
    object_collider: ColliderHandle,
    table_collider: ColliderHandle,
    steps: usize,
}

fn smooth(s: f32) -> f32 {
    let s = s.clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// How the object came to rest on the table when simulated alone ([`settle`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settled {
    /// The object's pose at rest (world; the mesh frame's, as [`Scene::object_pose`]).
    pub pose: Pose,
    /// Simulated time until it was at rest, or the limit when it never was (s).
    pub time: f32,
    /// Whether it came to rest within the limit.
    pub at_rest: bool,
    /// Motion of its centre of mass from the scene's pose to the rest pose (m).
    pub drift: f32,
}

/// Motion of the centre of mass over [`REST_HOLD`] below which the object is at rest (m).
pub const REST_MOTION: f32 = 1e-3;
/// Turn over [`REST_HOLD`] below which the object is at rest (rad; about 1 degree).
pub const REST_TURN: f32 = 0.02;
/// Window over which the object must have stayed (nearly) where it was to be at rest (s).
pub const REST_HOLD: f32 = 0.25;
/// Shortest time [`settle`] lets the object fall before it may call it at rest (s).
pub const REST_MIN_TIME: f32 = 1.0;
/// Linear damping of the object while it settles in [`settle`] (1/s).
pub const SETTLE_LINEAR_DAMPING: f32 = 2.0;
/// Angular damping of the object while it settles in [`settle`] (1/s).
pub const SETTLE_ANGULAR_DAMPING: f32 = 4.0;

/// Lets `scene`'s object fall and rock on the table alone until it has stayed in place
/// ([`REST_MOTION`], [`REST_TURN`]) for two windows of [`REST_HOLD`], at least [`REST_MIN_TIME`]
/// (at most `max_time` simulated seconds) and returns where it lies.
///
/// A mesh put on the table by its lowest point is not always lying stably (an ellipsoid on its
/// long axis, a bottle on a rounded base, a ball that rolls): the object a camera sees and a
/// planner plans on must be the one at rest, or the grasp is made for a pose the object has
/// already left when the hand arrives. Evaluations call this first and put the scene's object in
/// the returned pose; the trial's own settle phase then only confirms it.
pub fn settle(scene: &Scene, p: &SimParams, max_time: f32) -> Result<Settled> {
    p.validate()?;
    if !(max_time.is_finite() && max_time >= 0.0) {
        return Err(SimError::Params(format!("settle time must be finite and >= 0, not {max_time}")));
    }
    let mut st = stage_with(scene, p, 0);
    // Rapier has no rolling resistance: a ball or an ellipsoid on its side would rock and roll
    // for many seconds where a real one stops in a few. Damping the object while it looks for
    // its rest (never in a trial) stands in for it; it slows the fall but not where it ends.
    if let Some(b) = st.world.bodies.get_mut(st.object) {
        b.set_linear_damping(SETTLE_LINEAR_DAMPING);
        b.set_angular_damping(SETTLE_ANGULAR_DAMPING);
    }
    let local_com = scene.object.mass.local_com;
    let com0 = scene.object_pose * local_com;
    let (max_steps, window) = (p.steps(max_time), p.steps(REST_HOLD).max(1));
    // Still = moved less than REST_MOTION and turned less than REST_TURN over the last window.
    // Positions, not speeds: the solver's contact jitter keeps a resting body's velocity at a
    // few cm/s and a few tenths of rad/s while it goes nowhere.
    let (mut steps, mut still, mut at_rest) = (0usize, 0usize, false);
    let mut last = *st.world.bodies[st.object].position();
    while steps < max_steps {
        st.world.step();
        steps += 1;
        if !sane(&st.world) {
            return Err(SimError::Object {
                name: scene.object.name.clone(),
                message: "the object blew up while settling on the table".into(),
            });
        }
        if steps % window == 0 {
            let now = *st.world.bodies[st.object].position();
            let moved = (now * local_com - last * local_com).length();
            let turned = now.rotation.angle_between(last.rotation);
            tracing::trace!(
                "settling {:.2} s: moved {moved:.4} m, turned {turned:.4} rad",
                steps as f32 * p.dt
            );
            last = now;
            // Two still windows after REST_MIN_TIME: a body balanced where it cannot stay
            // (an ellipsoid on its end) starts tipping slowly.
            still = if moved < REST_MOTION && turned < REST_TURN { still + 1 } else { 0 };
            if still >= 2 && steps as f32 * p.dt >= REST_MIN_TIME {
                at_rest = true;
                break;
            }
        }
    }
    let pose = *st.world.bodies[st.object].position();
    let drift = (pose * local_com - com0).length();
    Ok(Settled { pose, time: steps as f32 * p.dt, at_rest, drift })
}

/// `placed` (a mesh standing on the table z = 0 by its lowest point, `object` prepared from it)
/// as it lies once at rest ([`settle`] for up to `max_time` s), moved back onto the vertical
/// axis through the world origin and down onto the table (the rest pose may have rolled away or
/// sunk by the contact tolerance): the mesh in the world, the pose of `placed`'s frame that
/// gives it (for [`Scene::object_pose`]), and the settling record (`at_rest` false when it was
/// still moving at `max_time`: the caller decides whether that is acceptable).
pub fn rest_on_table(
    placed: &Mesh,
    object: &SimObject,
    params: &SimParams,
    max_time: f32,
) -> Result<(Mesh, Pose, Settled)> {
    let rest = settle(&Scene::new(object), params, max_time)?;
    let mut world =
        placed.transformed(&Mat4::from_rotation_translation(rest.pose.rotation, rest.pose.translation));
    let b = world.aabb().ok_or_else(|| SimError::Object {
        name: object.name.clone(),
        message: "the mesh has no vertices".into(),
    })?;
    let back = Vec3::new(-b.center().x, -b.center().y, -b.min.z);
    world.transform(&Mat4::from_translation(back));
    let pose = Pose::from_parts(rest.pose.translation + back, rest.pose.rotation);
    Ok((world, pose, rest))
}

fn stage(scene: &Scene, p: &SimParams) -> Stage {
    stage_with(scene, p, p.steps(p.settle_time))
}

/// The table and the object, stepped `steps` times before the hand comes.
fn stage_with(scene: &Scene, p: &SimParams, steps: usize) -> Stage {
    let mut world = PhysicsWorld::new();
    world.gravity = Vec3::new(0.0, 0.0, -p.gravity);
    let ip = &mut world.integration_parameters;
    ip.dt = p.dt;
    ip.num_solver_iterations = p.solver_iterations;
    ip.length_unit = p.length_unit;
    ip.contact_softness.natural_frequency = p.contact_frequency;
    ip.static_contact_softness.natural_frequency = 2.0 * p.contact_frequency;
    // A 2 m x 2 m slab whose top is the table plane.
    let (_, table_collider) = world.insert(
        RigidBodyBuilder::fixed().translation(Vec3::new(
            scene.object_pose.translation.x,
            scene.object_pose.translation.y,
            scene.table_z - 0.05,
        )),
        ColliderBuilder::cuboid(1.0, 1.0, 0.05)
            .friction(p.table_friction)
            .collision_groups(groups(TABLE, HAND | OBJECT)),
    );
    let object = world.insert_body(
        RigidBodyBuilder::dynamic()
            .pose(scene.object_pose)
            .additional_mass_properties(scene.object.mass)
            .can_sleep(false),
    );
    // Friction 1 combined by product with the hand's and the table's coefficients (rapier's
    // default rule is the average): the object's contacts then have exactly those.
    let object_collider = world.insert_collider(
        ColliderBuilder::new(scene.object.shape.clone())
            .density(0.0)
            .friction(1.0)
            .friction_combine_rule(rapier3d::prelude::CoefficientCombineRule::Multiply)
            .collision_groups(groups(OBJECT, HAND | TABLE)),
        Some(object),
    );
    for _ in 0..steps {
        world.step();
    }
    Stage { world, object, object_collider, table_collider, steps }
}

/// Whether every body of the world is finite and slower than a blow-up.
fn sane(world: &PhysicsWorld) -> bool {
    world.bodies.iter().all(|(_, b)| {
        let t = b.translation();
        t.is_finite() && t.length() < 1e3 && b.linvel().length() < 100.0 && b.rotation().is_finite()
    })
}

/// Deepest penetration of any hand collider into the object or the table (m; 0 when none).
fn start_penetration(world: &PhysicsWorld, rig: &Rig, stage: &Stage) -> f32 {
    let mut worst = 0.0f32;
    for &(h, _) in &rig.colliders {
        let c = &world.colliders[h];
        let body = c.parent().map(|b| *world.bodies[b].position()).unwrap_or(Pose::IDENTITY);
        let pos = body * c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY);
        for other in [stage.object_collider, stage.table_collider] {
            let o = &world.colliders[other];
            if let Ok(Some(contact)) = parry3d::query::contact(&pos, c.shape(), o.position(), o.shape(), 0.0)
            {
                worst = worst.max(-contact.dist);
            }
        }
    }
    worst
}

/// Hand links in active contact with the object.
fn touching_links(world: &PhysicsWorld, rig: &Rig, object: ColliderHandle) -> usize {
    let mut links: Vec<usize> = rig
        .colliders
        .iter()
        .filter(|&&(h, _)| {
            world.narrow_phase.contact_pair(h, object).is_some_and(|p| p.has_any_active_contact())
        })
        .map(|&(_, l)| l)
        .collect();
    links.sort_unstable();
    links.dedup();
    links.len()
}

/// A piecewise-linear joint path through knots, timed by joint travel (each stretch takes the
/// share of the time its length has of the whole).
struct JointPath {
    knots: Vec<Vec<f32>>,
    /// Cumulative length at each knot, normalised to [0, 1].
    arc: Vec<f32>,
}

impl JointPath {
    fn new(start: &[f32], via: &[Vec<f32>], end: &[f32]) -> Self {
        let mut knots = Vec::with_capacity(via.len() + 2);
        knots.push(start.to_vec());
        knots.extend(via.iter().cloned());
        knots.push(end.to_vec());
        let mut arc = vec![0.0f32; knots.len()];
        for i in 1..knots.len() {
            let d: f32 = knots[i].iter().zip(&knots[i - 1]).map(|(a, b)| (a - b) * (a - b)).sum();
            arc[i] = arc[i - 1] + d.sqrt();
        }
        let total = arc[knots.len() - 1];
        for a in &mut arc {
            *a = if total > 0.0 { *a / total } else { 1.0 };
        }
        Self { knots, arc }
    }

    /// The configuration at parameter `s` in [0, 1].
    fn at(&self, s: f32) -> Vec<f32> {
        let i = self.arc.partition_point(|&a| a < s).clamp(1, self.knots.len() - 1);
        let (a0, a1) = (self.arc[i - 1], self.arc[i]);
        let t = if a1 > a0 { ((s - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 1.0 };
        self.knots[i - 1].iter().zip(&self.knots[i]).map(|(x, y)| x + (y - x) * t).collect()
    }
}

/// A debug line of the hand's contact forces on the object (per touching link: name and force
/// in the world, N), for `RUST_LOG=shapegrasp_sim=debug` traces of why a grasp drops.
fn contact_forces(world: &PhysicsWorld, rig: &Rig, hand: &Hand, object: ColliderHandle, dt: f32) -> String {
    let mut total = Vec3::ZERO;
    let mut parts = Vec::new();
    for &(h, l) in &rig.colliders {
        if let Some(pair) = world.narrow_phase.contact_pair(h, object)
            && pair.has_any_active_contact()
        {
            // Rapier's impulse pushes collider1 away from collider2: orient it onto the object.
            let sign = if pair.collider1 == object { -1.0 } else { 1.0 };
            let f = pair.total_impulse() * (sign / dt);
            total += f;
            parts.push(format!("{} [{:.1} {:.1} {:.1}]", hand.links[l].name, f.x, f.y, f.z));
        }
    }
    format!("total [{:.2} {:.2} {:.2}] N; {}", total.x, total.y, total.z, parts.join(", "))
}

/// Per-dof targets `joints` moved on by `squeeze` along each finger's closing direction.
fn squeezed(hand: &Hand, joints: &[f32], squeeze: f32) -> Vec<f32> {
    let mut q = joints.to_vec();
    for f in &hand.fingers {
        let vmax = f.closing.iter().map(|&(_, v)| v.abs()).fold(0.0f32, f32::max);
        if vmax <= 0.0 {
            continue;
        }
        for &(d, v) in &f.closing {
            q[d] += squeeze * v / vmax;
        }
    }
    hand.clamp(&mut q);
    q
}

/// Executes `grasp` with `hand` on `scene` under the protocol of `p` (docs/SIM.md).
/// Deterministic: the same inputs give the same trial.
pub fn simulate(hand: &Hand, scene: &Scene, grasp: &Execution, p: &SimParams) -> Result<Trial> {
    p.validate()?;
    if grasp.joints.len() != hand.dof() || grasp.pregrasp.len() != hand.dof() {
        return Err(SimError::Hand {
            name: hand.name.clone(),
            message: format!("a grasp needs {} joint values", hand.dof()),
        });
    }
    let t0 = Instant::now();
    let mut st = stage(scene, p);
    let settled = *st.world.bodies[st.object].position();
    let com = |w: &PhysicsWorld, b: RigidBodyHandle| w.bodies[b].center_of_mass();
    let com0 = com(&st.world, st.object);
    let settle_drift = (settled.translation - scene.object_pose.translation).length();
    let start =
        Pose::from_parts(grasp.pose.translation - grasp.approach * p.approach_distance, grasp.pose.rotation);
    let mut pregrasp = grasp.pregrasp.clone();
    hand.clamp(&mut pregrasp);
    let rig = Rig::build(&mut st.world, hand, &pregrasp, &start, p)?;
    let mut trial = Trial {
        outcome: Outcome::InvalidStart,
        lift: 0.0,
        slip: 0.0,
        contacts: 0,
        start_penetration: start_penetration(&st.world, &rig, &st),
        settle_drift,
        close_motion: 0.0,
        disturb_passed: None,
        disturb_motion: None,
        closed: Vec::new(),
        sim_time: 0.0,
        wall_time: 0.0,
    };
    let mut steps = st.steps;
    let finish = |mut t: Trial, steps: usize| {
        t.sim_time = steps as f32 * p.dt;
        t.wall_time = t0.elapsed().as_secs_f32();
        Ok(t)
    };
    if !sane(&st.world) {
        trial.outcome = Outcome::SimError;
        return finish(trial, steps);
    }
    if trial.start_penetration > p.start_tolerance {
        return finish(trial, steps);
    }
    let root_of = |palm: &Pose| hand.root_pose(palm);
    let world = &mut st.world;
    // One step with the palm commanded to `palm` and the fingers to `targets`.
    let mut step = |world: &mut PhysicsWorld, palm: &Pose, targets: &[f32]| -> bool {
        if let Some(b) = world.bodies.get_mut(rig.palm) {
            b.set_next_kinematic_position(root_of(palm));
        }
        rig.drive(world, hand, targets, p);
        world.step();
        steps += 1;
        sane(world)
    };
    // A step that blew up ends the trial as `sim_error`.
    macro_rules! step_or_fail {
        ($palm:expr, $targets:expr) => {
            if !step(world, $palm, $targets) {
                trial.outcome = Outcome::SimError;
                return finish(trial, steps);
            }
        };
    }
    let lerp = |a: &[f32], b: &[f32], s: f32| -> Vec<f32> {
        a.iter().zip(b).map(|(x, y)| x + (y - x) * s).collect()
    };
    // Approach.
    let n = p.steps(p.approach_time);
    for i in 1..=n {
        let s = smooth(i as f32 / n as f32);
        let palm = Pose::from_parts(start.translation.lerp(grasp.pose.translation, s), grasp.pose.rotation);
        step_or_fail!(&palm, &pregrasp);
    }
    if tracing::enabled!(tracing::Level::DEBUG) {
        tracing::debug!(
            "approached: object moved {:.4} m; {}",
            (com(world, st.object) - com0).length(),
            contact_forces(world, &rig, hand, st.object_collider, p.dt)
        );
    }
    // Close towards the grasp's joints through its waypoints, then squeeze beyond them.
    let amount = match grasp.squeeze {
        Some(s) if !p.force_squeeze => s,
        _ => p.squeeze,
    };
    let squeeze = squeezed(hand, &grasp.joints, amount);
    let path = JointPath::new(&pregrasp, &grasp.waypoints, &grasp.joints);
    let n = p.steps(p.close_time);
    for i in 1..=n {
        let targets = path.at(smooth(i as f32 / n as f32));
        step_or_fail!(&grasp.pose, &targets);
    }
    if tracing::enabled!(tracing::Level::DEBUG) {
        tracing::debug!(
            "closed to the grasp's joints: {:?}; object moved {:.4} m; {}",
            rig.configuration(world),
            (com(world, st.object) - com0).length(),
            contact_forces(world, &rig, hand, st.object_collider, p.dt)
        );
    }
    let n = p.steps(p.squeeze_time);
    for i in 1..=n {
        let targets = lerp(&grasp.joints, &squeeze, smooth(i as f32 / n as f32));
        step_or_fail!(&grasp.pose, &targets);
    }
    trial.closed = rig.configuration(world);
    trial.close_motion = (com(world, st.object) - com0).length();
    if tracing::enabled!(tracing::Level::DEBUG) {
        tracing::debug!(
            "squeezed: closed {:?}; object moved {:.4} m; {}",
            trial.closed,
            trial.close_motion,
            contact_forces(world, &rig, hand, st.object_collider, p.dt)
        );
    }
    let in_palm = |w: &PhysicsWorld| -> Vec3 {
        let palm = *w.bodies[rig.palm].position();
        palm.inverse_transform_point(com(w, st.object))
    };
    let held0 = in_palm(world);
    // Lift, then hold.
    let n = p.steps(p.lift_time);
    for i in 1..=n {
        let up = Vec3::Z * p.lift_height * smooth(i as f32 / n as f32);
        let palm = Pose::from_parts(grasp.pose.translation + up, grasp.pose.rotation);
        step_or_fail!(&palm, &squeeze);
        if i % (n / 4).max(1) == 0 && tracing::enabled!(tracing::Level::DEBUG) {
            tracing::debug!(
                "lift {:.0} %: object rose {:.4} m; {}",
                100.0 * i as f32 / n as f32,
                com(world, st.object).z - com0.z,
                contact_forces(world, &rig, hand, st.object_collider, p.dt)
            );
        }
    }
    let top = Pose::from_parts(grasp.pose.translation + Vec3::Z * p.lift_height, grasp.pose.rotation);
    for _ in 0..p.steps(p.hold_time) {
        step_or_fail!(&top, &squeeze);
    }
    let held = in_palm(world);
    trial.slip = (held - held0).length();
    trial.lift = com(world, st.object).z - com0.z;
    trial.contacts = touching_links(world, &rig, st.object_collider);
    trial.outcome =
        if trial.lift >= p.success_lift && trial.contacts > 0 { Outcome::Success } else { Outcome::Dropped };
    if p.disturb && trial.outcome == Outcome::Success {
        let weight = scene.object.mass.mass() * p.gravity.max(1e-3);
        let mut worst = 0.0f32;
        for dir in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
            for _ in 0..p.steps(p.disturb_time) {
                if let Some(b) = world.bodies.get_mut(st.object) {
                    b.reset_forces(true);
                    b.add_force(dir * weight, true);
                }
                step_or_fail!(&top, &squeeze);
                worst = worst.max((in_palm(world) - held).length());
            }
        }
        if let Some(b) = world.bodies.get_mut(st.object) {
            b.reset_forces(true);
        }
        let still = touching_links(world, &rig, st.object_collider) > 0;
        trial.disturb_motion = Some(worst);
        trial.disturb_passed = Some(worst < p.disturb_limit && still);
    }
    finish(trial, steps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_path_passes_its_knots_timed_by_travel() {
        let p = JointPath::new(&[0.0, 0.0], &[vec![1.0, 0.0]], &[1.0, 3.0]);
        // Lengths 1 and 3: the waypoint is reached at a quarter of the time.
        assert_eq!(p.at(0.0), vec![0.0, 0.0]);
        assert_eq!(p.at(0.125), vec![0.5, 0.0]);
        assert_eq!(p.at(0.25), vec![1.0, 0.0]);
        assert_eq!(p.at(0.5), vec![1.0, 1.0]);
        assert_eq!(p.at(1.0), vec![1.0, 3.0]);
        // No waypoints: the straight line; no motion at all: the end.
        let line = JointPath::new(&[0.0], &[], &[2.0]);
        assert_eq!(line.at(0.5), vec![1.0]);
        let still = JointPath::new(&[0.5], &[vec![0.5]], &[0.5]);
        assert_eq!(still.at(0.3), vec![0.5]);
    }

    #[test]
    fn smooth_is_monotone_from_0_to_1() {
        assert_eq!(smooth(0.0), 0.0);
        assert_eq!(smooth(1.0), 1.0);
        assert_eq!(smooth(2.0), 1.0);
        let mut last = 0.0;
        for i in 1..=10 {
            let s = smooth(i as f32 / 10.0);
            assert!(s > last);
            last = s;
        }
        assert!((smooth(0.5) - 0.5).abs() < 1e-6);
    }
}
