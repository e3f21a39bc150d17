//! The lift protocol: settle, place, approach, close and squeeze, lift, hold (optionally
//! disturb), and the outcome.

use std::time::Instant;

use rapier3d::prelude::{ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle};
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::math::{Pose, Vec3};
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
        if !(pose.translation.is_finite() && joints.iter().chain(&pregrasp).all(|v| v.is_finite())) {
            return Err(bad("a non-finite number".into()));
        }
        Ok(Self { pose, joints, pregrasp, approach: approach.normalize() })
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

fn stage(scene: &Scene, p: &SimParams) -> Stage {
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
    let steps = p.steps(p.settle_time);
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
    // Close towards the grasp's joints, then squeeze beyond them.
    let squeeze = squeezed(hand, &grasp.joints, p.squeeze);
    let n = p.steps(p.close_time);
    for i in 1..=n {
        let targets = lerp(&pregrasp, &grasp.joints, smooth(i as f32 / n as f32));
        step_or_fail!(&grasp.pose, &targets);
    }
    let n = p.steps(p.squeeze_time);
    for i in 1..=n {
        let targets = lerp(&grasp.joints, &squeeze, smooth(i as f32 / n as f32));
        step_or_fail!(&grasp.pose, &targets);
    }
    trial.closed = rig.configuration(world);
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
