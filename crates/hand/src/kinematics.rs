//! Forward kinematics on glam types, single and batched.
//!
//! The `k` crate would pin an old nalgebra and urdf-rs (see `shared/notes/rust-stack.md`), and a
//! tree of revolute/prismatic joints is a few lines on glam, so it is written here.

use rayon::prelude::*;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};

use crate::error::{HandError, Result};
use crate::model::{Hand, JointKind};

impl Hand {
    /// Checks that `q` has one finite value per dof.
    pub fn check_config(&self, q: &[f32]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(HandError::invalid(
                "configuration",
                format!("hand \"{}\" has {} dofs, got {} values", self.name, self.dof(), q.len()),
            ));
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(HandError::invalid(
                "configuration",
                format!("value {i} ({}) is not finite", self.dofs[i].name),
            ));
        }
        Ok(())
    }

    /// The motion of joint `j` at value `v`: the child link frame in the joint frame.
    #[inline]
    pub fn joint_motion(&self, j: usize, v: f32) -> Pose {
        let joint = &self.joints[j];
        match joint.kind {
            JointKind::Fixed => Pose::IDENTITY,
            JointKind::Revolute => Pose::from_parts(Default::default(), Quat::from_axis_angle(joint.axis, v)),
            JointKind::Prismatic => Pose::from_translation(joint.axis * v),
        }
    }

    /// World poses of every link for configuration `q` (one value per dof, not checked: see
    /// [`Hand::check_config`]) and the palm frame's world pose `palm_pose`. `out` has one entry
    /// per link ([`Hand::links`] order). Allocation-free.
    pub fn forward_into(&self, q: &[f32], palm_pose: &Pose, out: &mut [Pose]) {
        debug_assert_eq!(out.len(), self.links.len());
        debug_assert_eq!(q.len(), self.dof());
        out[0] = self.root_pose(palm_pose);
        for (j, joint) in self.joints.iter().enumerate() {
            let parent = out[joint.parent];
            out[joint.child] = parent * joint.origin * self.joint_motion(j, self.joint_value(j, q));
        }
    }

    /// World poses of every link (see [`Hand::forward_into`]); checks `q`.
    pub fn forward(&self, q: &[f32], palm_pose: &Pose) -> Result<Vec<Pose>> {
        self.check_config(q)?;
        let mut out = vec![Pose::IDENTITY; self.links.len()];
        self.forward_into(q, palm_pose, &mut out);
        Ok(out)
    }

    /// The palm-frame box `(min, max)` (m) that the fingers sweep: the finger links' origins,
    /// contact points and tips over the pre-grasp postures and 512 configurations spread
    /// uniformly within the joint limits (a Kronecker sequence, so the box is a property of
    /// the hand, with no random draw).
    /// `None` for a hand without finger links. Grasp networks sample the object's shape in it.
    pub fn finger_workspace(&self) -> Option<(Vec3, Vec3)> {
        let mut configs: Vec<Vec<f32>> = vec![self.pregrasp.clone()];
        configs.extend(self.postures.iter().map(|p| p.q.clone()));
        // Fractional parts of k * sqrt(p_d) (p_d the d-th prime: irrational, independent steps)
        // fill the unit cube evenly in every dimension; the two corners come first.
        let primes = (2u64..).filter(|n| (2..*n).take_while(|d| d * d <= *n).all(|d| n % d != 0));
        let alpha: Vec<f64> = primes.take(self.dof()).map(|p| (p as f64).sqrt().fract()).collect();
        configs.push(self.dofs.iter().map(|d| d.lower).collect());
        configs.push(self.dofs.iter().map(|d| d.upper).collect());
        configs.extend((1..=512).map(|k| {
            self.dofs
                .iter()
                .zip(&alpha)
                .map(|(d, a)| d.lower + (d.upper - d.lower) * (k as f64 * a).fract() as f32)
                .collect()
        }));
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let mut poses = vec![Pose::IDENTITY; self.links.len()];
        for q in &configs {
            self.forward_into(q, &Pose::IDENTITY, &mut poses);
            for (link, pose) in self.links.iter().zip(&poses) {
                if link.finger.is_none() {
                    continue;
                }
                for p in std::iter::once(Vec3::ZERO).chain(link.contact_points.iter().map(|c| c.position)) {
                    let w = pose.transform_point(p);
                    (lo, hi) = (lo.min(w), hi.max(w));
                }
            }
            for (l, t) in self.fingers.iter().filter_map(|f| f.tip) {
                let w = poses[l].transform_point(t);
                (lo, hi) = (lo.min(w), hi.max(w));
            }
        }
        lo.x.is_finite().then_some((lo, hi))
    }

    /// Batched forward kinematics: `qs` holds `n` configurations back to back (`n * dof()`
    /// values), `palm_poses` one palm pose per configuration, or a single one shared by all.
    /// Returns `n * links.len()` poses, configuration-major. Parallel over configurations.
    pub fn forward_batch(&self, qs: &[f32], palm_poses: &[Pose]) -> Result<Vec<Pose>> {
        let d = self.dof().max(1);
        if self.dof() == 0 || !qs.len().is_multiple_of(d) {
            return Err(HandError::invalid(
                "configurations",
                format!("length {} is not a multiple of {} dofs", qs.len(), self.dof()),
            ));
        }
        let n = qs.len() / d;
        if palm_poses.len() != n && palm_poses.len() != 1 {
            return Err(HandError::invalid(
                "palm poses",
                format!("expected 1 or {n} poses, got {}", palm_poses.len()),
            ));
        }
        if let Some(i) = qs.iter().position(|v| !v.is_finite()) {
            return Err(HandError::invalid("configurations", format!("value {i} is not finite")));
        }
        let nl = self.links.len();
        let mut out = vec![Pose::IDENTITY; n * nl];
        out.par_chunks_mut(nl).enumerate().for_each(|(i, chunk)| {
            let pose = if palm_poses.len() == 1 { &palm_poses[0] } else { &palm_poses[i] };
            self.forward_into(&qs[i * d..(i + 1) * d], pose, chunk);
        });
        Ok(out)
    }
}
