//! The hand as rapier bodies: the palm (and every link fixed to it) one kinematic body moved to
//! a target pose each step, every link behind a revolute joint a dynamic body connected to its
//! parent by an impulse joint with a position motor. Gravity does not act on the hand (its
//! weight is the robot arm's business), so the motors only work against the object.
//!
//! Impulse joints, not a multibody: the stack note (shared/notes/rust-stack.md) measured that
//! a rapier multibody rooted on a kinematic palm does not follow the palm, while impulse-jointed
//! fingers held a squeeze-and-lift.

use rapier3d::prelude::{
    ColliderBuilder, GenericJointBuilder, Group, ImpulseJointHandle, InteractionGroups, InteractionTestMode,
    JointAxesMask, JointAxis, MassProperties, MotorModel, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
    SharedShape,
};
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_hand::{Drive, Hand, JointKind, Shape};

use crate::error::{Result, SimError};
use crate::params::SimParams;

/// Collision group of the hand's colliders.
pub(crate) const HAND: Group = Group::GROUP_1;
/// Collision group of the object.
pub(crate) const OBJECT: Group = Group::GROUP_2;
/// Collision group of the table.
pub(crate) const TABLE: Group = Group::GROUP_3;

/// Interaction groups: member of `member`, colliding with `with`.
pub(crate) fn groups(member: Group, with: Group) -> InteractionGroups {
    InteractionGroups::new(member, with, InteractionTestMode::And)
}

/// A motorised joint of the rig.
#[derive(Clone, Debug)]
pub(crate) struct RigJoint {
    /// The rapier joint.
    pub handle: ImpulseJointHandle,
    /// Index into [`Hand::joints`].
    pub joint: usize,
    /// Parent and child bodies.
    pub bodies: (RigidBodyHandle, RigidBodyHandle),
    /// Joint frames in the parent and child body frames (x = the joint axis).
    pub frames: (Pose, Pose),
    /// How its target is set: `Drive::Actuated(dof)` or `Drive::Mimic`.
    pub drive: Drive,
}

/// The hand built into a [`PhysicsWorld`].
pub(crate) struct Rig {
    /// The kinematic palm body (the root link and every link fixed to it).
    pub palm: RigidBodyHandle,
    /// The motorised joints, parents before children.
    pub joints: Vec<RigJoint>,
    /// Per dof: the rig joint that drives it.
    pub dof_joint: Vec<usize>,
    /// Colliders of the hand, with the link each belongs to.
    pub colliders: Vec<(rapier3d::prelude::ColliderHandle, usize)>,
}

/// The rotation taking the x axis to `axis` (unit): rapier's revolute freedom is about the
/// joint frame's x axis.
fn align_x(axis: Vec3) -> Quat {
    Quat::from_rotation_arc(Vec3::X, axis.normalize())
}

/// Signed angle of a joint's child frame about its parent frame's x axis (radians, (-pi, pi]).
pub(crate) fn joint_angle(parent: &Pose, child: &Pose, frames: &(Pose, Pose)) -> f32 {
    let a = *parent * frames.0;
    let b = *child * frames.1;
    let rel = (a.rotation.inverse() * b.rotation).normalize();
    let (x, w) = if rel.w < 0.0 { (-rel.x, -rel.w) } else { (rel.x, rel.w) };
    2.0 * x.atan2(w)
}

/// A capsule as a chain of balls spaced at most half a radius apart (the surface between two
/// balls dips by at most 3 % of the radius, 0.4 mm on the DLR fingers). Not parry's capsule:
/// its contacts with convex pieces are wrong at metre scale with centimetre shapes, the bug the
/// stack note (shared/notes/rust-stack.md) measured for capsule-vs-trimesh queries; with capsule
/// fingers a power grasp of a can pressed into the can and let it slip out (the test
/// `capsule_contacts_are_wrong_at_metre_scale` keeps the measurement).
pub(crate) fn ball_chain(a: Vec3, b: Vec3, radius: f32) -> SharedShape {
    let n = ((b - a).length() / (0.5 * radius)).ceil().max(1.0) as usize + 1;
    let balls = (0..n)
        .map(|i| {
            let t = i as f32 / (n - 1) as f32;
            (Pose::from_translation(a + (b - a) * t), SharedShape::ball(radius))
        })
        .collect();
    SharedShape::compound(balls)
}

impl Rig {
    /// Builds `hand` at configuration `q` (one value per dof) with its palm frame at
    /// `palm_pose` into `world`.
    pub fn build(
        world: &mut PhysicsWorld,
        hand: &Hand,
        q: &[f32],
        palm_pose: &Pose,
        p: &SimParams,
    ) -> Result<Self> {
        let bad = |message: String| SimError::Hand { name: hand.name.clone(), message };
        if q.len() != hand.dof() {
            return Err(bad(format!("configuration has {} values, the hand {} dofs", q.len(), hand.dof())));
        }
        let poses = hand.forward(q, palm_pose).map_err(|e| bad(e.to_string()))?;
        let palm = world.insert_body(
            RigidBodyBuilder::kinematic_position_based().pose(poses[0]).can_sleep(false).ccd_enabled(false),
        );
        let mut links: Vec<(RigidBodyHandle, Pose)> = Vec::with_capacity(hand.links.len());
        let mut joints = Vec::new();
        let mut dof_joint = vec![usize::MAX; hand.dof()];
        links.push((palm, Pose::IDENTITY));
        for (l, link) in hand.links.iter().enumerate().skip(1) {
            let j = link.parent_joint.expect("non-root links have a parent joint");
            let joint = &hand.joints[j];
            let (parent_body, parent_offset) = links[joint.parent];
            match joint.kind {
                JointKind::Fixed => links.push((parent_body, parent_offset * joint.origin)),
                JointKind::Prismatic => {
                    return Err(bad(format!(
                        "joint \"{}\" is prismatic; the simulator drives revolute joints only",
                        joint.name
                    )));
                }
                JointKind::Revolute => {
                    let mut builder = RigidBodyBuilder::dynamic()
                        .pose(poses[l])
                        .gravity_scale(0.0)
                        .can_sleep(false)
                        .angular_damping(0.5);
                    if link.shapes.is_empty() {
                        // A virtual link has no collider to take its mass from: 10 g, so that
                        // the joint chain through it stays solvable.
                        builder = builder.additional_mass_properties(MassProperties::new(
                            Vec3::ZERO,
                            0.01,
                            Vec3::splat(1e-6),
                        ));
                    }
                    let body = world.insert_body(builder);
                    let r = align_x(joint.axis);
                    let frames = (
                        parent_offset * joint.origin * Pose::from_parts(Vec3::ZERO, r),
                        Pose::from_parts(Vec3::ZERO, r),
                    );
                    let effort = if joint.effort > 0.0 { joint.effort } else { p.default_effort };
                    let target = hand.joint_value(j, q);
                    let data = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                        .local_frame1(frames.0)
                        .local_frame2(frames.1)
                        .limits(JointAxis::AngX, [joint.lower, joint.upper])
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .motor_position(JointAxis::AngX, target, p.stiffness, p.damping)
                        .motor_max_force(JointAxis::AngX, effort)
                        .contacts_enabled(false)
                        .build();
                    let handle = world.insert_impulse_joint(parent_body, body, data);
                    if let Drive::Actuated(d) = joint.drive {
                        dof_joint[d] = joints.len();
                    }
                    joints.push(RigJoint {
                        handle,
                        joint: j,
                        bodies: (parent_body, body),
                        frames,
                        drive: joint.drive,
                    });
                    links.push((body, Pose::IDENTITY));
                }
            }
        }
        if let Some(d) = dof_joint.iter().position(|&i| i == usize::MAX) {
            return Err(bad(format!("dof \"{}\" has no revolute joint", hand.dofs[d].name)));
        }
        let mut colliders = Vec::new();
        let hand_groups = groups(HAND, OBJECT | TABLE);
        for (l, link) in hand.links.iter().enumerate() {
            let (body, offset) = links[l];
            for s in &link.shapes {
                let builder = match s {
                    Shape::Sphere { center, radius } => {
                        ColliderBuilder::ball(*radius).position(offset * Pose::from_translation(*center))
                    }
                    Shape::Capsule { a, b, radius } => {
                        ColliderBuilder::new(ball_chain(*a, *b, *radius)).position(offset)
                    }
                    Shape::Box { pose, half_extents } => {
                        ColliderBuilder::cuboid(half_extents.x, half_extents.y, half_extents.z)
                            .position(offset * *pose)
                    }
                };
                let c = builder
                    .density(if body == palm { 0.0 } else { p.hand_density })
                    .friction(p.friction)
                    .collision_groups(hand_groups)
                    .build();
                colliders.push((world.insert_collider(c, Some(body)), l));
            }
        }
        Ok(Self { palm, joints, dof_joint, colliders })
    }

    /// The measured angle of rig joint `i`.
    pub fn angle(&self, world: &PhysicsWorld, i: usize) -> f32 {
        let j = &self.joints[i];
        joint_angle(world.bodies[j.bodies.0].position(), world.bodies[j.bodies.1].position(), &j.frames)
    }

    /// The measured configuration (one value per dof).
    pub fn configuration(&self, world: &PhysicsWorld) -> Vec<f32> {
        self.dof_joint.iter().map(|&i| self.angle(world, i)).collect()
    }

    /// Sets the motor targets: actuated joints to `targets` (per dof), coupled joints to their
    /// multiple of the measured angle of their master (a mechanical coupling follows where the
    /// master is, not where it is told to go).
    pub fn drive(&self, world: &mut PhysicsWorld, hand: &Hand, targets: &[f32], p: &SimParams) {
        for i in 0..self.joints.len() {
            let target = match self.joints[i].drive {
                Drive::Actuated(d) => targets[d],
                Drive::Mimic { dof, multiplier, offset } => {
                    multiplier * self.angle(world, self.dof_joint[dof]) + offset
                }
                Drive::Fixed => continue,
            };
            let j = &hand.joints[self.joints[i].joint];
            let target = target.clamp(j.lower, j.upper);
            if let Some(joint) = world.impulse_joints.get_mut(self.joints[i].handle, false) {
                joint.data.set_motor_position(JointAxis::AngX, target, p.stiffness, p.damping);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::query::contact;

    /// A DLR distal segment (radius 1.1 cm, 4.6 cm long) beside the convex hull of a can
    /// (radius 3.3 cm): the ball chain measures gaps and penetrations to 0.1 mm; parry's
    /// capsule reads 2 mm of penetration as 0.23 mm of separation (measured 2026-12-18,
    /// parry3d 0.31.1). When that assertion fails, parry is fixed and capsules may return.
    #[test]
    fn capsule_contacts_are_wrong_at_metre_scale() {
        let r = 0.011;
        let can = shapegrasp_geometry::primitives::cylinder(0.033, 0.16, 48);
        let hull = SharedShape::convex_hull(&can.vertices).unwrap();
        let dist = |s: &SharedShape| {
            contact(&Pose::IDENTITY, s.as_ref(), &Pose::IDENTITY, hull.as_ref(), 0.01)
                .unwrap()
                .map(|c| c.dist)
        };
        for gap in [0.002f32, 0.0, -0.002, -0.005] {
            let x = 0.033 + r + gap;
            let (a, b) = (Vec3::new(x, 0.0, -0.023), Vec3::new(x, 0.0, 0.023));
            let chain = dist(&ball_chain(a, b, r)).unwrap();
            assert!((chain - gap).abs() < 1e-4, "ball chain reads {chain} for {gap}");
            if gap == -0.002 {
                let capsule = dist(&SharedShape::capsule(a, b, r)).unwrap();
                assert!(capsule > 0.0, "parry's capsule contact is fixed ({capsule} for {gap})");
            }
        }
    }
}
