//! The hand model: links, joints, collision proxies, contact points, fingers; loading from URDF
//! plus the optional sidecar JSON (`hand.json`).
//!
//! Frames and units: metres and radians. Every link has its URDF frame; collision shapes and
//! contact points are stored in it. The *palm frame* is a frame fixed to a palm link (given by
//! the sidecar; the root link's frame without one); grasp poses are the palm frame's pose in the
//! world, and the approach axis is a unit vector in the palm frame (the direction the hand moves
//! when it approaches the object).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};

use crate::error::{HandError, Result};

/// A collision proxy in its link's frame.
///
/// All proxies are convex and simple so that distance queries against an object mesh stay fast:
/// spheres and capsules are handled as point / segment distance minus radius (see the parry3d
/// capsule bug in `shared/notes/rust-stack.md`), boxes through parry's cuboid query.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A ball of `radius` around `center` (link frame, metres).
    Sphere {
        /// Centre in the link frame.
        center: Vec3,
        /// Radius in metres.
        radius: f32,
    },
    /// A sphere-swept segment from `a` to `b` (link frame) with `radius`.
    Capsule {
        /// First end of the core segment.
        a: Vec3,
        /// Second end of the core segment.
        b: Vec3,
        /// Radius in metres.
        radius: f32,
    },
    /// A box with half side lengths `half_extents`, placed by `pose` in the link frame.
    Box {
        /// The box centre and orientation in the link frame.
        pose: Pose,
        /// Half side lengths in metres.
        half_extents: Vec3,
    },
}

impl Shape {
    /// The largest distance from `p` (link frame) to any point of the shape: a bound used to
    /// limit how fast a shape can move when a joint turns about an axis through `p`.
    pub fn max_distance_from(&self, p: Vec3) -> f32 {
        match self {
            Shape::Sphere { center, radius } => (*center - p).length() + radius,
            Shape::Capsule { a, b, radius } => (*a - p).length().max((*b - p).length()) + radius,
            Shape::Box { pose, half_extents } => (pose.translation - p).length() + half_extents.length(),
        }
    }
}

/// A candidate contact point on a link's inner (palmar) surface, in the link frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// Position in the link frame (metres), on the link's collision surface.
    pub position: Vec3,
    /// Whether it is one of the *central* points the pose-uncertainty check uses.
    pub central: bool,
}

/// A link of the hand.
#[derive(Clone, Debug)]
pub struct Link {
    /// The URDF link name.
    pub name: String,
    /// Index of the joint that connects this link to its parent; `None` for the root.
    pub parent_joint: Option<usize>,
    /// Collision proxies in the link frame (may be empty: virtual links).
    pub shapes: Vec<Shape>,
    /// Candidate contact points in the link frame (from the sidecar).
    pub contact_points: Vec<ContactPoint>,
    /// Index of the finger the link belongs to (`None` for palm links, which no actuated joint
    /// moves).
    pub finger: Option<usize>,
    /// Non-fixed joints from the root to this link, root first (indices into [`Hand::joints`]).
    pub chain: Vec<usize>,
}

/// The kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid connection.
    Fixed,
    /// Rotation about the axis (radians).
    Revolute,
    /// Translation along the axis (metres).
    Prismatic,
}

/// How a joint's value is obtained from the configuration vector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// A fixed joint: no value.
    Fixed,
    /// An actuated joint: the value is `q[dof]`.
    Actuated(usize),
    /// A coupled (URDF `<mimic>` or sidecar coupling) joint: `multiplier * q[dof] + offset`.
    Mimic {
        /// The actuated degree of freedom it follows (chains of mimics are resolved).
        dof: usize,
        /// Gear ratio.
        multiplier: f32,
        /// Offset (radians or metres).
        offset: f32,
    },
}

/// A joint of the hand.
#[derive(Clone, Debug)]
pub struct Joint {
    /// The URDF joint name.
    pub name: String,
    /// Revolute, prismatic or fixed (URDF continuous joints are revolute with limits +-pi).
    pub kind: JointKind,
    /// Parent link index.
    pub parent: usize,
    /// Child link index.
    pub child: usize,
    /// Pose of the joint frame in the parent link frame (URDF `<origin>`).
    pub origin: Pose,
    /// Unit axis in the joint frame.
    pub axis: Vec3,
    /// Lower limit (radians or metres).
    pub lower: f32,
    /// Upper limit (radians or metres).
    pub upper: f32,
    /// Largest torque (N m) or force (N) the joint's actuator exerts (URDF `<limit effort>`; 0
    /// when the URDF gives none or a negative or non-finite value). The simulator drives the
    /// joint with at most this.
    pub effort: f32,
    /// Where the joint's value comes from.
    pub drive: Drive,
}

/// An actuated degree of freedom (one entry of a configuration vector `q`).
#[derive(Clone, Debug)]
pub struct Dof {
    /// The URDF name of the actuated joint.
    pub name: String,
    /// Index into [`Hand::joints`].
    pub joint: usize,
    /// Lower limit (radians or metres).
    pub lower: f32,
    /// Upper limit (radians or metres).
    pub upper: f32,
}

/// A finger: a group of links and the closing motion of its actuated joints.
#[derive(Clone, Debug)]
pub struct Finger {
    /// Name (from the sidecar, or the first joint's name when derived).
    pub name: String,
    /// Closing velocity per actuated dof (`(dof, velocity)`, units per unit of closing time;
    /// only their ratios matter). Dofs not listed do not move when the finger closes.
    pub closing: Vec<(usize, f32)>,
    /// The links of the finger, base first (indices into [`Hand::links`]).
    pub links: Vec<usize>,
    /// The fingertip point (sidecar `fingers[].tip`): link index and point in that link's frame
    /// (metres). [`ClosingMode::Level`] keeps it at constant height.
    pub tip: Option<(usize, Vec3)>,
}

/// How the fingers move while closing from a pre-grasp posture (sidecar `postures[].closing`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum ClosingMode {
    /// Every finger's actuated joints move at its fixed closing velocities ([`Finger::closing`]).
    #[default]
    Joint,
    /// Tabletop closing: while all of a finger's closing joints move, their velocities are the
    /// fixed ones minus their component that would move the finger's [`Finger::tip`] along
    /// `axis` (palm frame, unit; the posture's approach), re-solved at every step (planar IK of
    /// the flexion joints, with a correction of the drift). The tip then moves at constant
    /// height above a table the approach points at. The finger stops where a joint reaches a
    /// limit on the line; once a link touches (stopping the joints that move it), the others
    /// continue at their fixed velocities.
    Level {
        /// The direction along which the tips keep their coordinate (palm frame, unit).
        axis: Vec3,
    },
}

/// A kinematic hand model with collision proxies, ready for forward kinematics, collision
/// queries and finger closing.
#[derive(Clone, Debug)]
pub struct Hand {
    /// The hand's name (sidecar `name`, else the URDF robot name).
    pub name: String,
    /// Links in topological order: `links[0]` is the root, parents come before children.
    pub links: Vec<Link>,
    /// All joints (fixed ones included); `joints[i].child` has `parent_joint == Some(i)`.
    pub joints: Vec<Joint>,
    /// Actuated degrees of freedom, in URDF order of their joints.
    pub dofs: Vec<Dof>,
    /// Fingers (sidecar `fingers`, else one per root subtree that has actuated joints).
    pub fingers: Vec<Finger>,
    /// Index of the link the palm frame is attached to.
    pub palm_link: usize,
    /// Pose of the palm frame in the palm link's frame.
    pub palm_in_link: Pose,
    /// Pose of the palm frame in the root link's frame (derived; palm links do not move).
    pub palm_in_root: Pose,
    /// Unit approach direction in the palm frame (the hand moves along it towards the object).
    pub approach: Vec3,
    /// A point in the palm frame that the planner places near the object (sidecar
    /// `grasp_center`; the palm frame origin without one).
    pub grasp_center: Vec3,
    /// Pre-grasp (open) posture, one value per dof, within the limits.
    pub pregrasp: Vec<f32>,
    /// Pre-grasp postures a planner may start from: `postures[0]` is the main one (`pregrasp`
    /// with `grasp_center`, named `"open"`), then the sidecar's `postures` in file order (e.g. a
    /// fingertip pinch for objects too small or flat for the open hand).
    pub postures: Vec<Posture>,
    /// Directory the hand was loaded from (mesh file names are relative to it).
    pub source: PathBuf,
}

/// A pre-grasp posture with its own grasp centre (sidecar `postures`).
#[derive(Clone, Debug, PartialEq)]
pub struct Posture {
    /// Name of the posture (`"open"` for the main pre-grasp).
    pub name: String,
    /// Joint values, one per dof, within the limits (radians).
    pub q: Vec<f32>,
    /// Where the planner places the object in the palm frame for this posture (metres), e.g.
    /// between the fingertips of a pinch.
    pub grasp_center: Vec3,
    /// Unit direction (palm frame) along which a planner approaches with this posture (the
    /// hand's `approach` unless the sidecar gives one: e.g. tilted so that a pinch's fingertips
    /// are level when this direction points down). Backing off still uses the hand's `approach`.
    pub approach: Vec3,
    /// How the fingers close from this posture.
    pub closing: ClosingMode,
}

// ---------------------------------------------------------------------------------------------
// Sidecar JSON

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Sidecar {
    name: Option<String>,
    urdf: Option<String>,
    palm: Option<PalmSpec>,
    approach: Option<[f32; 3]>,
    grasp_center: Option<[f32; 3]>,
    #[serde(default)]
    pregrasp: BTreeMap<String, f32>,
    #[serde(default)]
    postures: Vec<PostureSpec>,
    #[serde(default)]
    fingers: Vec<FingerSpec>,
    #[serde(default)]
    couplings: Vec<CouplingSpec>,
    #[serde(default)]
    contact_points: BTreeMap<String, Vec<ContactPointSpec>>,
    #[serde(default)]
    collision_override: BTreeMap<String, Vec<ShapeSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PalmSpec {
    link: String,
    #[serde(default)]
    xyz: [f32; 3],
    #[serde(default)]
    rpy: [f32; 3],
}

/// An extra pre-grasp posture: joints not listed keep their `pregrasp` value; without a
/// `grasp_center`, the main one.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PostureSpec {
    name: String,
    joints: BTreeMap<String, f32>,
    grasp_center: Option<[f32; 3]>,
    approach: Option<[f32; 3]>,
    #[serde(default)]
    closing: ClosingSpec,
}

/// Sidecar `postures[].closing`.
#[derive(Deserialize, Default, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum ClosingSpec {
    #[default]
    Joint,
    Level,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FingerSpec {
    name: String,
    closing: BTreeMap<String, f32>,
    tip: Option<TipSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TipSpec {
    link: String,
    #[serde(default)]
    xyz: [f32; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CouplingSpec {
    joint: String,
    master: String,
    #[serde(default = "one")]
    multiplier: f32,
    #[serde(default)]
    offset: f32,
}

fn one() -> f32 {
    1.0
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactPointSpec {
    xyz: [f32; 3],
    #[serde(default)]
    central: bool,
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
enum ShapeSpec {
    Sphere {
        #[serde(default)]
        xyz: [f32; 3],
        radius: f32,
    },
    Capsule {
        a: [f32; 3],
        b: [f32; 3],
        radius: f32,
    },
    Box {
        #[serde(default)]
        xyz: [f32; 3],
        #[serde(default)]
        rpy: [f32; 3],
        size: [f32; 3],
    },
}

/// The rotation of URDF roll-pitch-yaw angles (fixed axes x, then y, then z).
pub fn rpy_to_quat(rpy: [f32; 3]) -> Quat {
    Quat::from_rotation_z(rpy[2]) * Quat::from_rotation_y(rpy[1]) * Quat::from_rotation_x(rpy[0])
}

fn v3(a: [f32; 3]) -> Vec3 {
    Vec3::from_array(a)
}

fn finite(path: &Path, element: &str, what: &str, vals: &[f64]) -> Result<()> {
    if vals.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(HandError::element(path, element, format!("{what} is not a finite number: {vals:?}")))
    }
}

fn urdf_pose(path: &Path, element: &str, p: &urdf_rs::Pose) -> Result<Pose> {
    finite(path, element, "origin xyz", &p.xyz.0)?;
    finite(path, element, "origin rpy", &p.rpy.0)?;
    let f = |a: [f64; 3]| [a[0] as f32, a[1] as f32, a[2] as f32];
    Ok(Pose::from_parts(v3(f(p.xyz.0)), rpy_to_quat(f(p.rpy.0))))
}

impl Hand {
    /// Loads a hand from `path`: a directory (its `hand.json` sidecar, which names the URDF, or
    /// without one its only `*.urdf` file), a sidecar `.json` file, or a `.urdf` file (no
    /// sidecar; defaults are derived: palm frame = root frame, approach = +z, one finger per
    /// root subtree closing every joint towards its upper limit).
    pub fn load(path: &Path) -> Result<Self> {
        let read =
            |p: &Path| std::fs::read_to_string(p).map_err(|e| HandError::Io { path: p.into(), error: e });
        let (urdf_path, sidecar_path) = if path.is_dir() {
            let sc = path.join("hand.json");
            if sc.exists() {
                (None, Some(sc))
            } else {
                let mut urdfs: Vec<PathBuf> = std::fs::read_dir(path)
                    .map_err(|e| HandError::Io { path: path.into(), error: e })?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
                    .collect();
                if urdfs.len() != 1 {
                    return Err(HandError::invalid(
                        path.display().to_string(),
                        format!(
                            "expected hand.json or exactly one .urdf file, found {} .urdf files",
                            urdfs.len()
                        ),
                    ));
                }
                (urdfs.pop(), None)
            }
        } else if path.extension().is_some_and(|x| x == "json") {
            (None, Some(path.to_path_buf()))
        } else {
            (Some(path.to_path_buf()), None)
        };
        let (sidecar, sidecar_path) = match sidecar_path {
            Some(p) => {
                let text = read(&p)?;
                let sc: Sidecar = serde_json::from_str(&text)
                    .map_err(|e| HandError::Sidecar { path: p.clone(), message: e.to_string() })?;
                (sc, Some(p))
            }
            None => (Sidecar::default(), None),
        };
        let urdf_path = match urdf_path {
            Some(p) => p,
            None => {
                let sp = sidecar_path.as_ref().expect("a sidecar when no urdf was given");
                let name = sidecar.urdf.as_ref().ok_or_else(|| {
                    HandError::element(sp, "urdf", "missing: the sidecar must name its URDF file")
                })?;
                sp.parent().unwrap_or(Path::new(".")).join(name)
            }
        };
        let urdf_text = read(&urdf_path)?;
        let base = urdf_path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::build(&urdf_text, &urdf_path, sidecar, sidecar_path.as_deref().unwrap_or(&urdf_path), &base)
    }

    /// Builds a hand from URDF text and optional sidecar JSON text (for tests and embedded
    /// hands). `base_dir` resolves mesh file names; error messages name `urdf_name` and
    /// `sidecar_name`.
    pub fn from_strings(
        urdf: &str,
        urdf_name: &Path,
        sidecar: Option<(&str, &Path)>,
        base_dir: &Path,
    ) -> Result<Self> {
        let (sc, sc_path) = match sidecar {
            Some((text, p)) => (
                serde_json::from_str(text)
                    .map_err(|e| HandError::Sidecar { path: p.into(), message: e.to_string() })?,
                p,
            ),
            None => (Sidecar::default(), urdf_name),
        };
        Self::build(urdf, urdf_name, sc, sc_path, base_dir)
    }

    fn build(urdf: &str, urdf_path: &Path, sc: Sidecar, sc_path: &Path, base: &Path) -> Result<Self> {
        let robot = urdf_rs::read_from_string(urdf)
            .map_err(|e| HandError::Urdf { path: urdf_path.into(), message: e.to_string() })?;
        let up = urdf_path;
        if robot.links.is_empty() {
            return Err(HandError::element(up, "robot", "has no links"));
        }
        // Links by name.
        let mut by_name: HashMap<&str, usize> = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if by_name.insert(l.name.as_str(), i).is_some() {
                return Err(HandError::element(up, format!("link \"{}\"", l.name), "defined twice"));
            }
        }
        // Parent joint of every URDF link.
        let mut parent_of: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut joint_names: HashMap<&str, usize> = HashMap::new();
        for (ji, j) in robot.joints.iter().enumerate() {
            let el = format!("joint \"{}\"", j.name);
            if joint_names.insert(j.name.as_str(), ji).is_some() {
                return Err(HandError::element(up, el, "defined twice"));
            }
            let p = *by_name.get(j.parent.link.as_str()).ok_or_else(|| {
                HandError::element(up, &el, format!("parent link \"{}\" does not exist", j.parent.link))
            })?;
            let c = *by_name.get(j.child.link.as_str()).ok_or_else(|| {
                HandError::element(up, &el, format!("child link \"{}\" does not exist", j.child.link))
            })?;
            if p == c {
                return Err(HandError::element(up, el, "parent and child are the same link"));
            }
            if parent_of[c].is_some() {
                return Err(HandError::element(
                    up,
                    el,
                    format!("link \"{}\" has two parent joints", j.child.link),
                ));
            }
            parent_of[c] = Some(ji);
        }
        let roots: Vec<usize> = (0..robot.links.len()).filter(|&i| parent_of[i].is_none()).collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&i| robot.links[i].name.as_str()).collect();
            return Err(HandError::element(
                up,
                "robot",
                format!("expected one root link (a link that is no joint's child), found {names:?}"),
            ));
        }
        // Topological order: depth-first from the root, children in URDF order, so that each
        // finger's links (and dofs) are contiguous.
        let mut order = Vec::with_capacity(robot.links.len());
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            order.push(l);
            let first_child = stack.len();
            for j in robot.joints.iter() {
                if by_name[j.parent.link.as_str()] == l {
                    stack.push(by_name[j.child.link.as_str()]);
                }
            }
            stack[first_child..].reverse();
            if order.len() > robot.links.len() {
                break;
            }
        }
        if order.len() != robot.links.len() {
            return Err(HandError::element(
                up,
                "robot",
                "the joints form a cycle or the links are not connected",
            ));
        }
        let mut new_index = vec![0usize; robot.links.len()];
        for (n, &o) in order.iter().enumerate() {
            new_index[o] = n;
        }
        // Joints, in topological order of their child link.
        let mut joints: Vec<Joint> = Vec::with_capacity(robot.joints.len());
        let mut joint_index: HashMap<String, usize> = HashMap::new();
        let mut urdf_mimic: Vec<Option<(String, f32, f32)>> = Vec::new();
        for &o in order.iter().skip(1) {
            let j = &robot.joints[parent_of[o].expect("non-root link has a parent joint")];
            let el = format!("joint \"{}\"", j.name);
            let origin = urdf_pose(up, &el, &j.origin)?;
            finite(up, &el, "axis", &j.axis.xyz.0)?;
            let a = j.axis.xyz.0;
            let axis = Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
            use urdf_rs::JointType as T;
            let kind = match j.joint_type {
                T::Fixed => JointKind::Fixed,
                T::Revolute | T::Continuous => JointKind::Revolute,
                T::Prismatic => JointKind::Prismatic,
                ref t => {
                    return Err(HandError::element(
                        up,
                        el,
                        format!("joint type {t:?} is not supported (revolute, continuous, prismatic, fixed)"),
                    ));
                }
            };
            if kind != JointKind::Fixed && axis.length() < 1e-9 {
                return Err(HandError::element(up, el, "axis has zero length"));
            }
            let (mut lower, mut upper) = (j.limit.lower as f32, j.limit.upper as f32);
            if j.joint_type == T::Continuous
                || (kind == JointKind::Revolute && !(lower.is_finite() && upper.is_finite()))
            {
                lower = lower.max(-std::f32::consts::PI);
                upper = upper.min(std::f32::consts::PI);
                if j.joint_type == T::Continuous {
                    (lower, upper) = (-std::f32::consts::PI, std::f32::consts::PI);
                }
            }
            if lower.is_nan() || upper.is_nan() || lower > upper {
                return Err(HandError::element(up, el, format!("bad limits: lower {lower} > upper {upper}")));
            }
            if kind == JointKind::Prismatic && !(lower.is_finite() && upper.is_finite()) {
                return Err(HandError::element(up, el, "a prismatic joint needs finite limits"));
            }
            urdf_mimic.push(match &j.mimic {
                Some(m) => {
                    let mul = m.multiplier.unwrap_or(1.0);
                    let off = m.offset.unwrap_or(0.0);
                    finite(up, &el, "mimic multiplier/offset", &[mul, off])?;
                    Some((m.joint.clone(), mul as f32, off as f32))
                }
                None => None,
            });
            joint_index.insert(j.name.clone(), joints.len());
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                parent: new_index[by_name[j.parent.link.as_str()]],
                child: new_index[o],
                origin,
                axis: if kind == JointKind::Fixed { Vec3::Z } else { axis.normalize() },
                lower,
                upper,
                effort: if j.limit.effort.is_finite() && j.limit.effort > 0.0 {
                    j.limit.effort as f32
                } else {
                    0.0
                },
                drive: Drive::Fixed,
            });
        }
        // Couplings from the sidecar override URDF mimics.
        for (ci, c) in sc.couplings.iter().enumerate() {
            let el = format!("couplings[{ci}]");
            let ji = *joint_index.get(&c.joint).ok_or_else(|| {
                HandError::element(sc_path, &el, format!("joint \"{}\" is not in the URDF", c.joint))
            })?;
            if !joint_index.contains_key(&c.master) {
                return Err(HandError::element(
                    sc_path,
                    el,
                    format!("master joint \"{}\" is not in the URDF", c.master),
                ));
            }
            if !(c.multiplier.is_finite() && c.offset.is_finite()) {
                return Err(HandError::element(sc_path, el, "multiplier and offset must be finite"));
            }
            urdf_mimic[ji] = Some((c.master.clone(), c.multiplier, c.offset));
        }
        // Actuated dofs: non-fixed joints that mimic nothing.
        let mut dofs = Vec::new();
        for (ji, j) in joints.iter_mut().enumerate() {
            if j.kind != JointKind::Fixed && urdf_mimic[ji].is_none() {
                j.drive = Drive::Actuated(dofs.len());
                dofs.push(Dof { name: j.name.clone(), joint: ji, lower: j.lower, upper: j.upper });
            }
        }
        // Resolve mimic chains to an actuated dof.
        for ji in 0..joints.len() {
            if joints[ji].kind == JointKind::Fixed || urdf_mimic[ji].is_none() {
                continue;
            }
            let (mut mul, mut off) = (1.0f32, 0.0f32);
            let mut cur = ji;
            let mut steps = 0;
            while let Some((master, m, o)) = &urdf_mimic[cur] {
                let el = format!("joint \"{}\"", joints[ji].name);
                let mi = *joint_index.get(master).ok_or_else(|| {
                    HandError::element(up, &el, format!("mimics joint \"{master}\", which does not exist"))
                })?;
                if joints[mi].kind == JointKind::Fixed {
                    return Err(HandError::element(up, &el, format!("mimics the fixed joint \"{master}\"")));
                }
                // value(cur) = m * value(mi) + o
                off += mul * o;
                mul *= m;
                cur = mi;
                steps += 1;
                if steps > joints.len() {
                    return Err(HandError::element(up, el, "mimic joints form a cycle"));
                }
            }
            let Drive::Actuated(dof) = joints[cur].drive else {
                unreachable!("chain ends at an actuated joint")
            };
            joints[ji].drive = Drive::Mimic { dof, multiplier: mul, offset: off };
        }
        // Links.
        let mut links: Vec<Link> = Vec::with_capacity(order.len());
        for (n, &o) in order.iter().enumerate() {
            let l = &robot.links[o];
            let parent_joint = parent_of[o].map(|_| joint_index[&robot.joints[parent_of[o].unwrap()].name]);
            let mut chain = match parent_joint {
                Some(pj) => links[joints[pj].parent].chain.clone(),
                None => Vec::new(),
            };
            if let Some(pj) = parent_joint
                && joints[pj].kind != JointKind::Fixed
            {
                chain.push(pj);
            }
            let shapes = match sc.collision_override.get(&l.name) {
                Some(specs) => specs
                    .iter()
                    .enumerate()
                    .map(|(i, s)| shape_from_spec(sc_path, &format!("collision_override.{}[{i}]", l.name), s))
                    .collect::<Result<Vec<_>>>()?,
                None => {
                    let mut v = Vec::new();
                    for (ci, c) in l.collision.iter().enumerate() {
                        let el = format!("link \"{}\" collision[{ci}]", l.name);
                        v.push(shape_from_urdf(up, &el, c, base)?);
                    }
                    v
                }
            };
            debug_assert_eq!(n, links.len());
            links.push(Link {
                name: l.name.clone(),
                parent_joint,
                shapes,
                contact_points: Vec::new(),
                finger: None,
                chain,
            });
        }
        let link_index: HashMap<String, usize> =
            links.iter().enumerate().map(|(i, l)| (l.name.clone(), i)).collect();
        for name in sc.collision_override.keys() {
            if !link_index.contains_key(name) {
                return Err(HandError::element(
                    sc_path,
                    format!("collision_override.{name}"),
                    "no such link in the URDF",
                ));
            }
        }
        for (name, pts) in &sc.contact_points {
            let li = *link_index.get(name).ok_or_else(|| {
                HandError::element(sc_path, format!("contact_points.{name}"), "no such link in the URDF")
            })?;
            for (i, p) in pts.iter().enumerate() {
                if !p.xyz.iter().all(|v| v.is_finite()) {
                    return Err(HandError::element(
                        sc_path,
                        format!("contact_points.{name}[{i}]"),
                        "xyz is not finite",
                    ));
                }
                links[li].contact_points.push(ContactPoint { position: v3(p.xyz), central: p.central });
            }
        }
        // Palm frame.
        let (palm_link, palm_in_link) = match &sc.palm {
            Some(p) => {
                let li = *link_index.get(&p.link).ok_or_else(|| {
                    HandError::element(
                        sc_path,
                        "palm.link",
                        format!("link \"{}\" is not in the URDF", p.link),
                    )
                })?;
                if !links[li].chain.is_empty() {
                    return Err(HandError::element(
                        sc_path,
                        "palm.link",
                        format!(
                            "link \"{}\" is moved by joints; the palm must be rigid with the root",
                            p.link
                        ),
                    ));
                }
                if !(p.xyz.iter().chain(p.rpy.iter()).all(|v| v.is_finite())) {
                    return Err(HandError::element(sc_path, "palm", "xyz/rpy are not finite"));
                }
                (li, Pose::from_parts(v3(p.xyz), rpy_to_quat(p.rpy)))
            }
            None => (0, Pose::IDENTITY),
        };
        let mut root_to_link = Pose::IDENTITY;
        {
            let mut cur = palm_link;
            while let Some(pj) = links[cur].parent_joint {
                root_to_link = joints[pj].origin * root_to_link;
                cur = joints[pj].parent;
            }
        }
        let palm_in_root = root_to_link * palm_in_link;
        let approach = match sc.approach {
            Some(a) => {
                let a = v3(a);
                if !a.is_finite() || a.length() < 1e-6 {
                    return Err(HandError::element(sc_path, "approach", "must be a finite non-zero vector"));
                }
                a.normalize()
            }
            None => Vec3::Z,
        };
        let grasp_center = match sc.grasp_center {
            Some(g) if g.iter().all(|v| v.is_finite()) => v3(g),
            Some(_) => return Err(HandError::element(sc_path, "grasp_center", "is not finite")),
            None => Vec3::ZERO,
        };
        // Pre-grasp.
        let dof_index: HashMap<&str, usize> =
            dofs.iter().enumerate().map(|(i, d)| (d.name.as_str(), i)).collect();
        let mut pregrasp: Vec<f32> = dofs.iter().map(|d| 0f32.clamp(d.lower, d.upper)).collect();
        for (name, &v) in &sc.pregrasp {
            let di = *dof_index.get(name.as_str()).ok_or_else(|| {
                HandError::element(sc_path, format!("pregrasp.{name}"), "not an actuated joint of the URDF")
            })?;
            if !v.is_finite() {
                return Err(HandError::element(sc_path, format!("pregrasp.{name}"), "not a finite number"));
            }
            pregrasp[di] = v.clamp(dofs[di].lower, dofs[di].upper);
        }
        let mut postures = vec![Posture {
            name: "open".into(),
            q: pregrasp.clone(),
            grasp_center,
            approach,
            closing: ClosingMode::Joint,
        }];
        for (pi, spec) in sc.postures.iter().enumerate() {
            let mut q = pregrasp.clone();
            for (name, &v) in &spec.joints {
                let field = format!("postures[{pi}].joints.{name}");
                let di = *dof_index.get(name.as_str()).ok_or_else(|| {
                    HandError::element(sc_path, field.clone(), "not an actuated joint of the URDF")
                })?;
                if !v.is_finite() {
                    return Err(HandError::element(sc_path, field, "not a finite number"));
                }
                q[di] = v.clamp(dofs[di].lower, dofs[di].upper);
            }
            let center = match spec.grasp_center {
                Some(g) if g.iter().all(|v| v.is_finite()) => v3(g),
                Some(_) => {
                    return Err(HandError::element(
                        sc_path,
                        format!("postures[{pi}].grasp_center"),
                        "is not finite",
                    ));
                }
                None => grasp_center,
            };
            let posture_approach = match spec.approach {
                Some(a) if a.iter().all(|v| v.is_finite()) && v3(a).length() > 1e-6 => v3(a).normalize(),
                Some(_) => {
                    return Err(HandError::element(
                        sc_path,
                        format!("postures[{pi}].approach"),
                        "is not a finite non-zero vector",
                    ));
                }
                None => approach,
            };
            let closing = match spec.closing {
                ClosingSpec::Joint => ClosingMode::Joint,
                ClosingSpec::Level => ClosingMode::Level { axis: posture_approach },
            };
            postures.push(Posture {
                name: spec.name.clone(),
                q,
                grasp_center: center,
                approach: posture_approach,
                closing,
            });
        }
        // Fingers.
        let mut fingers = Vec::new();
        if sc.fingers.is_empty() {
            // One finger per subtree hanging off the rigid palm part, closing towards upper limits.
            for (li, l) in links.iter().enumerate() {
                if l.chain.len() == 1
                    && links[joints[l.chain[0]].parent].chain.is_empty()
                    && l.parent_joint == Some(l.chain[0])
                {
                    let first = l.chain[0];
                    let mut closing = Vec::new();
                    for (ji, j) in joints.iter().enumerate() {
                        if let Drive::Actuated(d) = j.drive
                            && (ji == first || is_descendant(&links, j.child, li))
                        {
                            closing.push((d, 1.0));
                        }
                    }
                    fingers.push(Finger {
                        name: joints[first].name.clone(),
                        closing,
                        links: Vec::new(),
                        tip: None,
                    });
                }
            }
        } else {
            for (fi, f) in sc.fingers.iter().enumerate() {
                let mut closing = Vec::new();
                for (jn, &v) in &f.closing {
                    let di = *dof_index.get(jn.as_str()).ok_or_else(|| {
                        HandError::element(
                            sc_path,
                            format!("fingers[{fi}].closing.{jn}"),
                            "not an actuated joint of the URDF",
                        )
                    })?;
                    if !v.is_finite() {
                        return Err(HandError::element(
                            sc_path,
                            format!("fingers[{fi}].closing.{jn}"),
                            "not a finite number",
                        ));
                    }
                    closing.push((di, v));
                }
                let tip = match &f.tip {
                    None => None,
                    Some(t) => {
                        let field = format!("fingers[{fi}].tip");
                        let li = links.iter().position(|l| l.name == t.link).ok_or_else(|| {
                            HandError::element(sc_path, format!("{field}.link"), "not a link of the URDF")
                        })?;
                        if !t.xyz.iter().all(|v| v.is_finite()) {
                            return Err(HandError::element(sc_path, format!("{field}.xyz"), "is not finite"));
                        }
                        Some((li, v3(t.xyz)))
                    }
                };
                fingers.push(Finger { name: f.name.clone(), closing, links: Vec::new(), tip });
            }
        }
        // A link belongs to the finger of the first actuated dof on its chain.
        for li in 0..links.len() {
            let mut finger = None;
            'outer: for &ji in &links[li].chain {
                let d = match joints[ji].drive {
                    Drive::Actuated(d) | Drive::Mimic { dof: d, .. } => d,
                    Drive::Fixed => continue,
                };
                for (fi, f) in fingers.iter().enumerate() {
                    if f.closing.iter().any(|&(fd, _)| fd == d) || finger_owns_dof(&links, &joints, f, d) {
                        finger = Some(fi);
                        break 'outer;
                    }
                }
            }
            links[li].finger = finger;
            if let Some(fi) = finger {
                fingers[fi].links.push(li);
            }
        }
        for (fi, f) in fingers.iter().enumerate() {
            if let Some((li, _)) = f.tip
                && !f.links.contains(&li)
            {
                return Err(HandError::element(
                    sc_path,
                    format!("fingers[{fi}].tip.link"),
                    "not a link of this finger",
                ));
            }
        }
        for (pi, p) in postures.iter().enumerate().skip(1) {
            if matches!(p.closing, ClosingMode::Level { .. })
                && let Some(f) = fingers.iter().find(|f| f.tip.is_none() && !f.closing.is_empty())
            {
                return Err(HandError::element(
                    sc_path,
                    format!("postures[{}].closing", pi - 1),
                    format!("\"level\" needs a tip for every finger (finger \"{}\" has none)", f.name),
                ));
            }
        }
        Ok(Hand {
            name: sc.name.unwrap_or(robot.name),
            links,
            joints,
            dofs,
            fingers,
            palm_link,
            palm_in_link,
            palm_in_root,
            approach,
            grasp_center,
            pregrasp,
            postures,
            source: base.to_path_buf(),
        })
    }

    /// Number of actuated degrees of freedom (the length of a configuration vector).
    pub fn dof(&self) -> usize {
        self.dofs.len()
    }

    /// Index of the link called `name`.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }

    /// Index of the actuated dof whose joint is called `name`.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dofs.iter().position(|d| d.name == name)
    }

    /// Clamps a configuration to the joint limits, in place.
    pub fn clamp(&self, q: &mut [f32]) {
        for (v, d) in q.iter_mut().zip(&self.dofs) {
            *v = v.clamp(d.lower, d.upper);
        }
    }

    /// Whether every value of `q` is within its limits (with slack `eps`).
    pub fn within_limits(&self, q: &[f32], eps: f32) -> bool {
        q.len() == self.dof()
            && q.iter().zip(&self.dofs).all(|(v, d)| *v >= d.lower - eps && *v <= d.upper + eps)
    }

    /// The value of joint `j` (radians or metres; 0 for fixed joints) for configuration `q`.
    #[inline]
    pub fn joint_value(&self, j: usize, q: &[f32]) -> f32 {
        match self.joints[j].drive {
            Drive::Fixed => 0.0,
            Drive::Actuated(d) => q[d],
            Drive::Mimic { dof, multiplier, offset } => multiplier * q[dof] + offset,
        }
    }

    /// Every non-fixed joint's value by URDF name (mimic joints included), for grasp JSON.
    pub fn joint_map(&self, q: &[f32]) -> BTreeMap<String, f32> {
        (0..self.joints.len())
            .filter(|&j| self.joints[j].kind != JointKind::Fixed)
            .map(|j| (self.joints[j].name.clone(), self.joint_value(j, q)))
            .collect()
    }

    /// A configuration from joint values by name (mimic joints are ignored, missing actuated
    /// joints take the pre-grasp value). Unknown names are an error.
    pub fn config_from_map(&self, map: &BTreeMap<String, f32>) -> Result<Vec<f32>> {
        let mut q = self.pregrasp.clone();
        for (name, &v) in map {
            match self.dof_index(name) {
                Some(d) => q[d] = v,
                None if self.joints.iter().any(|j| &j.name == name) => {}
                None => {
                    return Err(HandError::invalid(
                        "joints",
                        format!("hand \"{}\" has no joint \"{name}\"", self.name),
                    ));
                }
            }
        }
        Ok(q)
    }

    /// The links no actuated joint moves (the palm and what is rigidly attached to it).
    pub fn palm_links(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.links.len()).filter(|&l| self.links[l].chain.is_empty())
    }

    /// Pose of the root link in the world for a palm pose in the world.
    #[inline]
    pub fn root_pose(&self, palm_pose: &Pose) -> Pose {
        *palm_pose * self.palm_in_root.inverse()
    }
}

fn is_descendant(links: &[Link], l: usize, ancestor_link: usize) -> bool {
    // `l` is a descendant of `ancestor_link` when the ancestor's chain is a prefix of l's and
    // l's chain passes through the ancestor's parent joint.
    let a = &links[ancestor_link];
    match a.parent_joint {
        Some(pj) => links[l].chain.contains(&pj) || l == ancestor_link,
        None => true,
    }
}

fn finger_owns_dof(links: &[Link], joints: &[Joint], f: &Finger, d: usize) -> bool {
    // A dof that the finger does not close (an abduction) still belongs to the finger when one of
    // the finger's closing joints lies below it.
    let Some(dj) = joints.iter().position(|j| j.drive == Drive::Actuated(d)) else { return false };
    f.closing.iter().any(|&(cd, _)| {
        joints
            .iter()
            .position(|j| j.drive == Drive::Actuated(cd))
            .is_some_and(|cj| links[joints[cj].child].chain.contains(&dj))
    })
}

fn shape_from_spec(path: &Path, el: &str, s: &ShapeSpec) -> Result<Shape> {
    let bad = |m: &str| HandError::element(path, el, m.to_string());
    let ok = |vals: &[f32]| vals.iter().all(|v| v.is_finite());
    match *s {
        ShapeSpec::Sphere { xyz, radius } => {
            if !(ok(&xyz) && radius.is_finite() && radius > 0.0) {
                return Err(bad("sphere needs finite xyz and a positive radius"));
            }
            Ok(Shape::Sphere { center: v3(xyz), radius })
        }
        ShapeSpec::Capsule { a, b, radius } => {
            if !(ok(&a) && ok(&b) && radius.is_finite() && radius > 0.0) {
                return Err(bad("capsule needs finite ends and a positive radius"));
            }
            Ok(Shape::Capsule { a: v3(a), b: v3(b), radius })
        }
        ShapeSpec::Box { xyz, rpy, size } => {
            if !ok(&xyz) || !ok(&rpy) || !size.iter().all(|v| v.is_finite() && *v > 0.0) {
                return Err(bad("box needs finite xyz/rpy and positive sizes"));
            }
            Ok(Shape::Box { pose: Pose::from_parts(v3(xyz), rpy_to_quat(rpy)), half_extents: 0.5 * v3(size) })
        }
    }
}

fn shape_from_urdf(path: &Path, el: &str, c: &urdf_rs::Collision, base: &Path) -> Result<Shape> {
    let pose = urdf_pose(path, el, &c.origin)?;
    let positive = |what: &str, v: f64| -> Result<f32> {
        if v.is_finite() && v > 0.0 {
            Ok(v as f32)
        } else {
            Err(HandError::element(path, el, format!("{what} must be a positive number, got {v}")))
        }
    };
    use urdf_rs::Geometry as G;
    Ok(match &c.geometry {
        G::Box { size } => Shape::Box {
            pose,
            half_extents: 0.5
                * Vec3::new(
                    positive("box size", size.0[0])?,
                    positive("box size", size.0[1])?,
                    positive("box size", size.0[2])?,
                ),
        },
        G::Sphere { radius } => {
            Shape::Sphere { center: pose.translation, radius: positive("sphere radius", *radius)? }
        }
        G::Capsule { radius, length } | G::Cylinder { radius, length } => {
            // A cylinder is approximated by the capsule of the same radius whose core spans the
            // cylinder's length minus its radius at each end (the caps bulge out by at most
            // 0.29 r at the rim's corner, which stays inside the cylinder's bounding box).
            let r = positive("radius", *radius)?;
            let len = positive("length", *length)?;
            let half =
                if matches!(c.geometry, G::Cylinder { .. }) { (0.5 * len - r).max(0.0) } else { 0.5 * len };
            Shape::Capsule {
                a: pose.transform_point(Vec3::new(0.0, 0.0, -half)),
                b: pose.transform_point(Vec3::new(0.0, 0.0, half)),
                radius: r,
            }
        }
        G::Mesh { filename, scale } => {
            let file = base.join(filename.strip_prefix("package://").unwrap_or(filename));
            let mesh = shapegrasp_geometry::io::load_mesh(&file).map_err(|e| {
                HandError::element(path, el, format!("cannot load collision mesh {} ({e}); give the link a collision_override in the sidecar", file.display()))
            })?;
            let s = scale
                .as_ref()
                .map(|s| Vec3::new(s.0[0] as f32, s.0[1] as f32, s.0[2] as f32))
                .unwrap_or(Vec3::ONE);
            let pts: Vec<Vec3> = mesh.vertices.iter().map(|&v| pose.transform_point(v * s)).collect();
            fit_capsule(&pts).ok_or_else(|| {
                HandError::element(
                    path,
                    el,
                    format!("collision mesh {} has no finite vertices", file.display()),
                )
            })?
        }
    })
}

/// The capsule along the longest axis of the points' bounding box that contains them all: the
/// approximating primitive of a mesh collision shape.
pub fn fit_capsule(points: &[Vec3]) -> Option<Shape> {
    let b = shapegrasp_geometry::Aabb::from_points(points)?;
    let c = b.center();
    let e = b.extent();
    let axis = if e.x >= e.y && e.x >= e.z {
        Vec3::X
    } else if e.y >= e.z {
        Vec3::Y
    } else {
        Vec3::Z
    };
    // Radius: the largest distance from the axis line; then shorten the core so that every point
    // is within the radius of the segment.
    let radius = points
        .iter()
        .map(|p| (*p - c).reject_from_normalized(axis).length())
        .fold(0.0f32, f32::max)
        .max(1e-4);
    let mut t_lo = f32::INFINITY;
    let mut t_hi = f32::NEG_INFINITY;
    for p in points {
        let d = *p - c;
        let t = d.dot(axis);
        let r2 = d.reject_from_normalized(axis).length_squared();
        let reach = (radius * radius - r2).max(0.0).sqrt();
        t_lo = t_lo.min(t + reach);
        t_hi = t_hi.max(t - reach);
    }
    let (t0, t1) = if t_lo <= t_hi { (t_lo, t_hi) } else { (0.5 * (t_lo + t_hi), 0.5 * (t_lo + t_hi)) };
    Some(Shape::Capsule { a: c + t0 * axis, b: c + t1 * axis, radius })
}
