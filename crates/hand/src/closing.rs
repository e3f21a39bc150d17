//! Finger closing from a palm pose (GraspIt's "autograsp"), and contact extraction.
//!
//! 1. Back-off: if any link collides with the object at the start configuration, the hand moves
//!    back against its approach axis (steps, then bisection) until no link penetrates.
//! 2. Closing: each finger's actuated joints move at their closing velocities (coupled joints
//!    follow). When a link touches the object or the table (gap <= the touch tolerance), the
//!    joints that move it stop; joints further out keep going until their own links touch; joints
//!    stop at their limits. Steps are *conservative advancement*: a step never moves any point of
//!    a link farther than the link's current gap, so links do not tunnel into the object and
//!    approach it to within the tolerance.
//! 3. Contacts: every link within the tolerance gives a contact at its closest object point, plus
//!    extra contacts at its sidecar contact points that lie within `contact_point_tolerance` of
//!    the surface.
//!
//! Every gap query goes through [`Hand::link_object_gap`]: the object's distance grid bounds it,
//! and exact queries run only on link pieces that may be within a few millimetres, so decisions
//! are those of the exact queries at a fraction of the cost.
//!
//! Self-collision between fingers is not checked (as the planner does not need it).

use shapegrasp_geometry::math::{Pose, Vec3};

use crate::collision::{Penetration, Scene};
use crate::error::Result;
use crate::model::{ClosingMode, Drive, Hand, JointKind};

/// Parameters of [`Hand::close`]. Distances in metres.
#[derive(Clone, Debug, PartialEq)]
pub struct CloseParams {
    /// A link touches when its gap to the object or table is at most this (default 1 mm).
    pub touch_tolerance: f32,
    /// Longest back-off along the approach axis before giving up (default 0.3 m).
    pub max_backoff: f32,
    /// Back-off step before bisection (default 5 mm).
    pub backoff_step: f32,
    /// A sidecar contact point counts as touching when it is at most this far from the surface
    /// (default 3 mm).
    pub contact_point_tolerance: f32,
    /// A contact is central when a central contact point of its link lies within this of the
    /// link's closest point (default 10 mm).
    pub central_radius: f32,
    /// Gaps beyond this are not computed exactly (a speed cut-off; default 3 cm).
    pub far: f32,
    /// Most conservative-advancement steps per finger (default 400).
    pub max_steps: usize,
    /// Largest joint step of [`ClosingMode::Level`] closing (radians; default 0.05): the tip
    /// follows its level line to second order in this.
    pub level_step: f32,
}

impl Default for CloseParams {
    fn default() -> Self {
        Self {
            touch_tolerance: 1e-3,
            max_backoff: 0.3,
            backoff_step: 5e-3,
            contact_point_tolerance: 3e-3,
            central_radius: 0.01,
            far: 0.03,
            max_steps: 400,
            level_step: 0.05,
        }
    }
}

/// A contact between a hand link and the object (world frame).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact point on the object surface (world, metres).
    pub point: Vec3,
    /// Outward object surface normal at `point` (world, unit).
    pub normal: Vec3,
    /// Index of the touching link ([`Hand::links`]).
    pub link: usize,
    /// The link's finger (`None` for a palm link).
    pub finger: Option<usize>,
    /// Whether the contact is at one of the link's central contact points.
    pub central: bool,
    /// Signed gap at the contact (metres; negative = penetration).
    pub gap: f32,
}

/// The result of closing the hand.
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedGrasp {
    /// Final palm pose in the world (the input moved back by `backoff` along the approach axis).
    pub palm_pose: Pose,
    /// How far the hand was moved back (metres).
    pub backoff: f32,
    /// Final configuration (one value per dof).
    pub q: Vec<f32>,
    /// Contacts with the object.
    pub contacts: Vec<Contact>,
    /// Per finger: whether any of its links touches the object.
    pub finger_contact: Vec<bool>,
    /// Worst penetration at the final configuration.
    pub penetration: Penetration,
    /// Closing steps taken over all fingers (a cost diagnostic).
    pub steps: usize,
    /// The configuration the closing started from (after clamping to the limits): re-closing
    /// from it reproduces the grasp (the robustness check does, on shifted objects).
    pub q_start: Vec<f32>,
    /// How the fingers closed (re-closing uses the same mode).
    pub mode: ClosingMode,
    /// Intermediate configurations of the closing motion, in order, between `q_start` and `q`
    /// (both excluded): the fewest such that the piecewise-linear joint path through them stays
    /// within [`PATH_TOLERANCE`] of the motion the fingers made (empty when the straight line
    /// from `q_start` to `q` does). A robot that drives its joints along this path closes the
    /// way the planner did; level (tabletop) closing needs it, since the straight line dips the
    /// fingertips into the table.
    pub path: Vec<Vec<f32>>,
}

/// Largest distance (radians, Euclidean over all dofs) of the closing motion from the
/// piecewise-linear path through [`ClosedGrasp::path`].
pub const PATH_TOLERANCE: f32 = 0.02;

impl ClosedGrasp {
    /// Whether finger `f` touches the object at a central contact point.
    pub fn finger_touches_central(&self, f: usize) -> bool {
        self.contacts.iter().any(|c| c.finger == Some(f) && c.central)
    }
}

/// Links proven (by the distance grid) to be farther than this many touch tolerances advance
/// on the grid's bound alone; nearer ones are measured exactly.
const NEAR_TOLERANCES: f32 = 3.0;

/// Per-link scratch of [`Hand::close`] (allocated once per call, not per step).
struct Scratch {
    lb: Vec<f32>,
    exact: Vec<f32>,
    speed: Vec<f32>,
    /// Per dof: d(tip height)/d(q) of level closing (zero outside the finger's closing dofs).
    grad: Vec<f32>,
}

impl Hand {
    /// The approach direction in the world for a palm pose.
    pub fn approach_world(&self, palm_pose: &Pose) -> Vec3 {
        palm_pose.rotation * self.approach
    }

    /// Moves the palm back against the approach axis until no link penetrates the object at
    /// configuration `q` (the table is not considered). Returns the free palm pose and the
    /// distance moved, or `None` when nothing within `params.max_backoff` is free.
    pub fn back_off(
        &self,
        scene: &Scene,
        palm_pose: &Pose,
        q: &[f32],
        params: &CloseParams,
    ) -> Result<Option<(Pose, f32)>> {
        self.check_config(q)?;
        let mut poses = vec![Pose::IDENTITY; self.links.len()];
        let back = -self.approach_world(palm_pose);
        let at = |s: f32| Pose::from_parts(palm_pose.translation + back * s, palm_pose.rotation);
        let free = |s: f32, poses: &mut [Pose]| {
            self.forward_into(q, &at(s), poses);
            self.min_object_gap(poses, scene) >= 0.0
        };
        if free(0.0, &mut poses) {
            return Ok(Some((*palm_pose, 0.0)));
        }
        let step = params.backoff_step.max(1e-4);
        let mut lo = 0.0f32;
        let mut hi = None;
        let mut s = step;
        while s <= params.max_backoff + 1e-9 {
            if free(s, &mut poses) {
                hi = Some(s);
                break;
            }
            lo = s;
            s += step;
        }
        let Some(mut hi) = hi else { return Ok(None) };
        while hi - lo > 0.25 * params.touch_tolerance {
            let mid = 0.5 * (lo + hi);
            if free(mid, &mut poses) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Ok(Some((at(hi), hi)))
    }

    /// Smallest signed gap of any link to the object (not the table); `f32::INFINITY` when all
    /// are farther than 0 (only penetrations are measured exactly), a tiny negative value when
    /// the distance grid proves a penetration without measuring it.
    fn min_object_gap(&self, poses: &[Pose], scene: &Scene) -> f32 {
        let mut g = f32::INFINITY;
        for (l, pose) in poses.iter().enumerate() {
            let (gap, _) = self.link_object_gap(l, pose, scene, 0.0, 0.0, true);
            g = g.min(gap);
            if g < 0.0 {
                return g;
            }
        }
        g
    }

    /// Closes the hand from the pre-grasp posture at `palm_pose` (see [`Hand::close`]).
    pub fn close_pregrasp(
        &self,
        scene: &Scene,
        palm_pose: &Pose,
        params: &CloseParams,
    ) -> Result<Option<ClosedGrasp>> {
        self.close(scene, palm_pose, &self.pregrasp, params)
    }

    /// Backs off if needed, then closes every finger from configuration `q_start` (see the
    /// module docs) at the fingers' fixed closing velocities ([`ClosingMode::Joint`]). `None`
    /// when the hand cannot be freed within `params.max_backoff`.
    pub fn close(
        &self,
        scene: &Scene,
        palm_pose: &Pose,
        q_start: &[f32],
        params: &CloseParams,
    ) -> Result<Option<ClosedGrasp>> {
        self.close_mode(scene, palm_pose, q_start, ClosingMode::Joint, params)
    }

    /// [`Hand::close`] with a closing mode (e.g. a [`crate::Posture`]'s).
    pub fn close_mode(
        &self,
        scene: &Scene,
        palm_pose: &Pose,
        q_start: &[f32],
        mode: ClosingMode,
        params: &CloseParams,
    ) -> Result<Option<ClosedGrasp>> {
        self.check_config(q_start)?;
        let mut q = q_start.to_vec();
        self.clamp(&mut q);
        let q_start = q.clone();
        let Some((palm, backoff)) = self.back_off(scene, palm_pose, &q, params)? else { return Ok(None) };
        let mut poses = vec![Pose::IDENTITY; self.links.len()];
        let mut active = vec![false; self.dof()];
        let mut vel = vec![0.0f32; self.dof()];
        let mut steps = 0;
        let mut scratch = Scratch {
            lb: vec![0.0; self.links.len()],
            exact: vec![0.0; self.links.len()],
            speed: vec![0.0; self.links.len()],
            grad: vec![0.0; self.dof()],
        };
        // Per finger: its closing dofs' values at the start and after every step (flat).
        let mut traces: Vec<Vec<f32>> = Vec::with_capacity(self.fingers.len());
        for fi in 0..self.fingers.len() {
            let mut trace = Vec::new();
            steps += self.close_finger(
                fi,
                scene,
                &palm,
                mode,
                &mut q,
                params,
                &mut poses,
                &mut active,
                &mut vel,
                &mut scratch,
                &mut trace,
            );
            let dofs = &self.fingers[fi].closing;
            trace.extend(dofs.iter().map(|&(d, _)| q[d]));
            traces.push(trace);
        }
        let path = self.closing_path(&q_start, &q, &traces);
        self.forward_into(&q, &palm, &mut poses);
        let contacts = self.contacts(&poses, scene, params);
        let mut finger_contact = vec![false; self.fingers.len()];
        for c in &contacts {
            if let Some(f) = c.finger {
                finger_contact[f] = true;
            }
        }
        let penetration = self.penetration(&poses, scene);
        Ok(Some(ClosedGrasp {
            palm_pose: palm,
            backoff,
            q,
            contacts,
            finger_contact,
            penetration,
            steps,
            q_start,
            mode,
            path,
        }))
    }

    /// The closing motion as few waypoints ([`ClosedGrasp::path`]) from per-finger traces of
    /// their closing dofs. The fingers close one after another in the planner but together on a
    /// robot: finger `f` at parameter `s` in [0, 1] is where it was after the share `s` of its
    /// own joint travel, and the hand's motion is all fingers at the same `s`. The sampled
    /// motion is then simplified (Douglas-Peucker in joint space) to within [`PATH_TOLERANCE`].
    fn closing_path(&self, q_start: &[f32], q_end: &[f32], traces: &[Vec<f32>]) -> Vec<Vec<f32>> {
        // Per finger: cumulative joint travel after each trace entry, normalised to [0, 1].
        let mut params: Vec<Vec<f32>> = Vec::with_capacity(traces.len());
        let mut breaks: Vec<f32> = Vec::new();
        for (f, trace) in traces.iter().enumerate() {
            let c = self.fingers[f].closing.len().max(1);
            let entries = trace.chunks_exact(c).collect::<Vec<_>>();
            let mut arc = vec![0.0f32; entries.len()];
            for i in 1..entries.len() {
                let d: f32 = entries[i].iter().zip(entries[i - 1]).map(|(a, b)| (a - b) * (a - b)).sum();
                arc[i] = arc[i - 1] + d.sqrt();
            }
            let total = arc.last().copied().unwrap_or(0.0);
            if total > 0.0 {
                arc.iter_mut().for_each(|a| *a /= total);
                breaks.extend(arc.iter().copied().filter(|&a| a > 0.0 && a < 1.0));
            }
            params.push(arc);
        }
        breaks.sort_by(f32::total_cmp);
        breaks.dedup_by(|a, b| (*a - *b).abs() < 1e-4);
        // The hand's configuration at parameter `s`.
        let at = |s: f32| -> Vec<f32> {
            let mut q = q_start.to_vec();
            for (f, trace) in traces.iter().enumerate() {
                let dofs = &self.fingers[f].closing;
                let c = dofs.len().max(1);
                let arc = &params[f];
                if arc.len() < 2 || arc[arc.len() - 1] <= 0.0 {
                    for &(d, _) in dofs {
                        q[d] = q_end[d];
                    }
                    continue;
                }
                let i = arc.partition_point(|&a| a <= s).clamp(1, arc.len() - 1);
                let (a0, a1) = (arc[i - 1], arc[i]);
                let t = if a1 > a0 { ((s - a0) / (a1 - a0)).clamp(0.0, 1.0) } else { 1.0 };
                for (k, &(d, _)) in dofs.iter().enumerate() {
                    let (v0, v1) = (trace[(i - 1) * c + k], trace[i * c + k]);
                    q[d] = v0 + (v1 - v0) * t;
                }
            }
            q
        };
        let mut samples: Vec<Vec<f32>> = Vec::with_capacity(breaks.len() + 2);
        samples.push(q_start.to_vec());
        samples.extend(breaks.iter().map(|&s| at(s)));
        samples.push(q_end.to_vec());
        let keep = douglas_peucker(&samples, PATH_TOLERANCE);
        keep[1..keep.len() - 1].iter().map(|&i| samples[i].clone()).collect()
    }

    /// Closes finger `fi` in place (conservative advancement). Scratch buffers are passed in so
    /// that the loop does not allocate.
    #[allow(clippy::too_many_arguments)]
    fn close_finger(
        &self,
        fi: usize,
        scene: &Scene,
        palm: &Pose,
        mode: ClosingMode,
        q: &mut [f32],
        params: &CloseParams,
        poses: &mut [Pose],
        active: &mut [bool],
        vel: &mut [f32],
        scratch: &mut Scratch,
        trace: &mut Vec<f32>,
    ) -> usize {
        let finger = &self.fingers[fi];
        trace.extend(finger.closing.iter().map(|&(d, _)| q[d]));
        // Lower bounds of each link's gap, carried between steps: a link is re-measured only
        // when its bound has halved since its last exact query or is within a few tolerances.
        scratch.lb.iter_mut().for_each(|v| *v = f32::NEG_INFINITY);
        active.iter_mut().for_each(|a| *a = false);
        vel.iter_mut().for_each(|v| *v = 0.0);
        scratch.grad.iter_mut().for_each(|g| *g = 0.0);
        for &(d, v) in &finger.closing {
            if v != 0.0 {
                vel[d] = v;
                let dof = &self.dofs[d];
                active[d] = if v > 0.0 { q[d] < dof.upper } else { q[d] > dof.lower };
            }
        }
        let tol = params.touch_tolerance;
        // Level closing: the tip's start height along the axis (world, at the fixed palm pose).
        let level = match (mode, finger.tip) {
            (ClosingMode::Level { axis }, Some(tip)) if finger.closing.len() >= 2 => {
                self.forward_into(q, palm, poses);
                let axis = palm.rotation * axis;
                Some((axis, tip, axis.dot(poses[tip.0].transform_point(tip.1))))
            }
            _ => None,
        };
        let mut level_cc = f32::INFINITY;
        for step in 0..params.max_steps {
            if !active.iter().any(|&a| a) {
                return step;
            }
            self.forward_into(q, palm, poses);
            let level_now = level.is_some() && finger.closing.iter().all(|&(d, v)| v == 0.0 || active[d]);
            if let Some((axis, tip, _)) = level
                && level_now
            {
                match self.level_velocities(finger, poses, axis, tip, vel, &mut scratch.grad) {
                    Some(cc) => level_cc = cc,
                    None => return step,
                }
            } else if level.is_some() {
                scratch.grad.iter_mut().for_each(|g| *g = 0.0);
                for &(d, v) in &finger.closing {
                    vel[d] = v;
                }
            }
            let mut dt = f32::INFINITY;
            let mut moving_any = false;
            for &l in &finger.links {
                let link = &self.links[l];
                // Speed bound of the link's points per unit closing time.
                let mut speed = 0.0f32;
                let mut moving = false;
                for &j in &link.chain {
                    let (d, mul) = match self.joints[j].drive {
                        Drive::Actuated(d) => (d, 1.0),
                        Drive::Mimic { dof, multiplier, .. } => (dof, multiplier),
                        Drive::Fixed => continue,
                    };
                    if !active[d] {
                        continue;
                    }
                    moving = true;
                    let w = (vel[d] * mul).abs();
                    let joint = &self.joints[j];
                    let lever = match joint.kind {
                        JointKind::Revolute => {
                            // Joint origin (on the axis) in the link's frame.
                            let origin_world = (poses[joint.parent] * joint.origin).translation;
                            let p = poses[l].inverse_transform_point(origin_world);
                            link.shapes.iter().map(|s| s.max_distance_from(p)).fold(0.0, f32::max)
                        }
                        _ => 1.0,
                    };
                    speed += w * lever;
                }
                if !moving || link.shapes.is_empty() {
                    continue;
                }
                scratch.speed[l] = speed;
                let gap = if scratch.lb[l] < 0.5 * scratch.exact[l] || scratch.lb[l] < 4.0 * tol {
                    let table = self.link_table_gap(l, &poses[l], scene).min(params.far);
                    // The grid as broad phase: exact only below `near` (contact decisions).
                    let near = NEAR_TOLERANCES * tol;
                    let gap = table.min(self.link_object_gap(l, &poses[l], scene, near, table, false).0);
                    scratch.lb[l] = gap;
                    scratch.exact[l] = gap;
                    gap
                } else {
                    scratch.lb[l]
                };
                if gap <= tol {
                    // Contact: stop every joint that moves this link.
                    for &j in &link.chain {
                        if let Drive::Actuated(d) | Drive::Mimic { dof: d, .. } = self.joints[j].drive {
                            active[d] = false;
                        }
                    }
                    continue;
                }
                moving_any = true;
                if speed > 0.0 {
                    dt = dt.min((gap - 0.5 * tol) / speed);
                }
            }
            if !moving_any {
                return step;
            }
            // Joint limits.
            for d in 0..self.dof() {
                if active[d] && vel[d] != 0.0 {
                    let dof = &self.dofs[d];
                    let t =
                        if vel[d] > 0.0 { (dof.upper - q[d]) / vel[d] } else { (dof.lower - q[d]) / vel[d] };
                    dt = dt.min(t.max(0.0));
                }
            }
            if level.is_some() {
                let vmax = finger.closing.iter().map(|&(d, _)| vel[d].abs()).fold(0.0f32, f32::max);
                if vmax > 0.0 {
                    dt = dt.min(params.level_step / vmax);
                }
            }
            if !dt.is_finite() {
                return step;
            }
            for &l in &finger.links {
                scratch.lb[l] -= scratch.speed[l] * dt;
                scratch.speed[l] = 0.0;
            }
            let mut limit = false;
            for d in 0..self.dof() {
                if active[d] {
                    let dof = &self.dofs[d];
                    q[d] = (q[d] + vel[d] * dt).clamp(dof.lower, dof.upper);
                    if (vel[d] > 0.0 && q[d] >= dof.upper) || (vel[d] < 0.0 && q[d] <= dof.lower) {
                        active[d] = false;
                        limit = true;
                    }
                }
            }
            if let Some((axis, tip, h0)) = level
                && level_now
            {
                // A Newton step along the height gradient takes out the drift of the move.
                self.forward_into(q, palm, poses);
                let h = axis.dot(poses[tip.0].transform_point(tip.1));
                let fix = (h0 - h) / level_cc;
                for &(d, _) in &finger.closing {
                    let dof = &self.dofs[d];
                    q[d] = (q[d] + fix * scratch.grad[d]).clamp(dof.lower, dof.upper);
                }
                if limit {
                    // The level line ends at a joint limit: the finger stops there.
                    return step + 1;
                }
            }
            trace.extend(finger.closing.iter().map(|&(d, _)| q[d]));
        }
        params.max_steps
    }

    /// Level closing ([`ClosingMode::Level`]) of `finger` at link poses `poses`: writes into
    /// `grad` the gradient of the tip height (world `axis`) per closing dof, and into `vel` the
    /// finger's fixed closing velocities minus their component along that gradient, rescaled to
    /// the fixed velocities' largest magnitude. Returns the squared gradient norm, or `None`
    /// when the closing motion is (nearly) all height change (the finger cannot close level).
    fn level_velocities(
        &self,
        finger: &crate::model::Finger,
        poses: &[Pose],
        axis: Vec3,
        tip: (usize, Vec3),
        vel: &mut [f32],
        grad: &mut [f32],
    ) -> Option<f32> {
        let p = poses[tip.0].transform_point(tip.1);
        for &(d, _) in &finger.closing {
            grad[d] = 0.0;
        }
        for &j in &self.links[tip.0].chain {
            let joint = &self.joints[j];
            let (d, mul) = match joint.drive {
                Drive::Actuated(d) => (d, 1.0),
                Drive::Mimic { dof, multiplier, .. } => (dof, multiplier),
                Drive::Fixed => continue,
            };
            if !finger.closing.iter().any(|&(fd, _)| fd == d) {
                continue;
            }
            let frame = poses[joint.parent] * joint.origin;
            let w = frame.rotation * joint.axis;
            let dp = match joint.kind {
                JointKind::Revolute => w.cross(p - frame.translation),
                JointKind::Prismatic => w,
                JointKind::Fixed => continue,
            };
            grad[d] += mul * axis.dot(dp);
        }
        let (mut cc, mut cv, mut vmax) = (0.0f32, 0.0f32, 0.0f32);
        for &(d, v) in &finger.closing {
            cc += grad[d] * grad[d];
            cv += grad[d] * v;
            vmax = vmax.max(v.abs());
        }
        if cc < 1e-12 {
            for &(d, v) in &finger.closing {
                vel[d] = v;
            }
            return Some(f32::INFINITY);
        }
        let mut pmax = 0.0f32;
        for &(d, v) in &finger.closing {
            vel[d] = v - cv / cc * grad[d];
            pmax = pmax.max(vel[d].abs());
        }
        if pmax < 0.1 * vmax {
            return None;
        }
        for &(d, _) in &finger.closing {
            vel[d] *= vmax / pmax;
        }
        Some(cc)
    }

    /// Contacts of the hand (at world link poses `poses`) with the object: see the module docs.
    pub fn contacts(&self, poses: &[Pose], scene: &Scene, params: &CloseParams) -> Vec<Contact> {
        let tol = params.touch_tolerance;
        let mut out = Vec::new();
        for (l, link) in self.links.iter().enumerate() {
            let p = match self.link_object_gap(l, &poses[l], scene, tol, tol, false) {
                (g, _) if g > tol => continue,
                (g, None) if g >= tol => continue,
                (_, Some(p)) => p,
                (_, None) => match self.link_proximity(l, &poses[l], scene, tol) {
                    Some(p) => p,
                    None => continue,
                },
            };
            if p.gap > tol {
                continue;
            }
            let first = out.len();
            let mut central = false;
            for cp in &link.contact_points {
                let w = poses[l].transform_point(cp.position);
                if cp.central && (w - p.on_link).length() <= params.central_radius {
                    central = true;
                }
            }
            out.push(Contact {
                point: p.on_object,
                normal: p.normal,
                link: l,
                finger: link.finger,
                central,
                gap: p.gap,
            });
            for cp in &link.contact_points {
                let w = poses[l].transform_point(cp.position);
                let local = scene.object_pose.inverse_transform_point(w);
                let Some((s, on, n)) =
                    scene.object.signed_distance_within(local, params.contact_point_tolerance)
                else {
                    continue;
                };
                if s > params.contact_point_tolerance {
                    continue;
                }
                let point = scene.object_pose.transform_point(on);
                if cp.central {
                    out[first].central = true;
                }
                // Extra contacts only where they add a distinct point (5 mm apart).
                if out[first..].iter().all(|c| (c.point - point).length() > 5e-3) {
                    out.push(Contact {
                        point,
                        normal: scene.object_pose.rotation * n,
                        link: l,
                        finger: link.finger,
                        central: cp.central,
                        gap: s,
                    });
                }
            }
        }
        out
    }
}

impl Hand {
    /// A palm pose whose approach axis points along `dir` (world, need not be unit) and whose
    /// grasp centre lies `standoff` metres before `target` (i.e. at `target - standoff * dir`),
    /// rotated by `roll` radians about `dir`.
    pub fn pose_facing(&self, target: Vec3, dir: Vec3, roll: f32, standoff: f32) -> Pose {
        self.pose_facing_center(self.grasp_center, target, dir, roll, standoff)
    }

    /// [`Hand::pose_facing`] with another grasp centre (palm frame, metres), e.g. a
    /// [`crate::Posture`]'s.
    pub fn pose_facing_center(
        &self,
        grasp_center: Vec3,
        target: Vec3,
        dir: Vec3,
        roll: f32,
        standoff: f32,
    ) -> Pose {
        self.pose_facing_posture(grasp_center, self.approach, target, dir, roll, standoff)
    }

    /// [`Hand::pose_facing`] with another grasp centre and approach axis (both palm frame; the
    /// axis unit), e.g. a [`crate::Posture`]'s: the palm is turned so that `approach` points
    /// along `dir`.
    pub fn pose_facing_posture(
        &self,
        grasp_center: Vec3,
        approach: Vec3,
        target: Vec3,
        dir: Vec3,
        roll: f32,
        standoff: f32,
    ) -> Pose {
        let dir = dir.normalize_or(Vec3::NEG_Z);
        let rot = shapegrasp_geometry::math::Quat::from_axis_angle(dir, roll)
            * shapegrasp_geometry::math::Quat::from_rotation_arc(approach, dir);
        let center = target - standoff * dir;
        Pose::from_parts(center - rot * grasp_center, rot)
    }
}

/// Indices of `points` kept by Douglas-Peucker simplification: the first and the last, and
/// recursively the farthest point from the chord of a stretch while it is farther than `tol`
/// (Euclidean distance to the segment). Hand-written: a few lines over joint vectors of any
/// length, which the geometry crates' 2-D/3-D simplifiers do not take.
pub(crate) fn douglas_peucker(points: &[Vec<f32>], tol: f32) -> Vec<usize> {
    if points.len() <= 2 {
        return (0..points.len()).collect();
    }
    let mut keep = vec![false; points.len()];
    keep[0] = true;
    keep[points.len() - 1] = true;
    let mut stack = vec![(0usize, points.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (pa, pb) = (&points[a], &points[b]);
        let ab: Vec<f32> = pb.iter().zip(pa).map(|(x, y)| x - y).collect();
        let ab2: f32 = ab.iter().map(|x| x * x).sum();
        let mut worst = (0.0f32, a);
        for (i, p) in points.iter().enumerate().take(b).skip(a + 1) {
            let ap: Vec<f32> = p.iter().zip(pa).map(|(x, y)| x - y).collect();
            let t = if ab2 > 0.0 {
                (ap.iter().zip(&ab).map(|(x, y)| x * y).sum::<f32>() / ab2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d2: f32 = ap.iter().zip(&ab).map(|(x, y)| (x - t * y) * (x - t * y)).sum();
            if d2 > worst.0 {
                worst = (d2, i);
            }
        }
        if worst.0.sqrt() > tol {
            keep[worst.1] = true;
            stack.push((a, worst.1));
            stack.push((worst.1, b));
        }
    }
    (0..points.len()).filter(|&i| keep[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::douglas_peucker;

    #[test]
    fn douglas_peucker_keeps_corners_and_drops_collinear_points() {
        let line: Vec<Vec<f32>> = (0..=10).map(|i| vec![i as f32 * 0.1, i as f32 * 0.05]).collect();
        assert_eq!(douglas_peucker(&line, 0.01), vec![0, 10]);
        // An L: the corner stays, the points along both legs go.
        let mut l: Vec<Vec<f32>> = (0..=5).map(|i| vec![i as f32 * 0.1, 0.0]).collect();
        l.extend((1..=5).map(|i| vec![0.5, i as f32 * 0.1]));
        assert_eq!(douglas_peucker(&l, 0.01), vec![0, 5, 10]);
        // Within tolerance of the chord: dropped; beyond: kept.
        let bump = vec![vec![0.0, 0.0], vec![0.5, 0.015], vec![1.0, 0.0]];
        assert_eq!(douglas_peucker(&bump, 0.02), vec![0, 2]);
        assert_eq!(douglas_peucker(&bump, 0.01), vec![0, 1, 2]);
        // Degenerate: repeated points, fewer than three.
        let same = vec![vec![0.3, 0.3]; 4];
        assert_eq!(douglas_peucker(&same, 0.01), vec![0, 3]);
        assert_eq!(douglas_peucker(&same[..1], 0.01), vec![0]);
        assert!(douglas_peucker(&[], 0.01).is_empty());
    }
}
