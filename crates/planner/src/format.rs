//! The grasp JSON format: the project's public exchange format for grasps (see docs/GRASPS.md).
//!
//! ```json
//! {"hand": "dlr_hand2", "frame": "world", "grasps": [{
//!   "position": [x, y, z], "orientation": [qx, qy, qz, qw],
//!   "joints": {"urdf_joint_name": radians},
//!   "pregrasp": {"urdf_joint_name": radians}, "approach": [ax, ay, az],
//!   "waypoints": [{"urdf_joint_name": radians}], "squeeze": 0.15,
//!   "epsilon": 0.12, "quality": 0.12, "volume": 0.003, "robust": true,
//!   "contacts": [{"point": [x, y, z], "normal": [nx, ny, nz], "link": "name", "central": true}]}]}
//! ```
//!
//! Grasps are sorted best first (by `quality`). `position`/`orientation` are the palm frame's
//! pose in the world (metres, unit quaternion); contact normals are the outward object surface
//! normals. `volume` and `robust` are optional (writers that do not compute them leave them out).
//!
//! The execution plan: `pregrasp` is the opened hand the robot approaches with (the posture the
//! fingers closed from, at the same palm pose), `approach` the unit direction (world) the palm
//! travels over the last centimetres, `waypoints` the finger configurations the closing passes
//! through on its way to `joints`. Executing a grasp: palm at `position`/`orientation` backed
//! off along `-approach`, fingers at `pregrasp`; move along `approach` to the pose; drive the
//! fingers through `waypoints` towards `joints` and on by `squeeze` (the grip); lift. All are
//! optional on read, so files written before they existed still load (readers then use the
//! hand's main pre-grasp posture, its approach axis and their own grip).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{PlannerError, Result};

/// The largest `squeeze` a grasp file may ask for (rad): beyond it a finger would be driven
/// far through the object it holds.
pub const MAX_SQUEEZE: f32 = 1.0;

/// A grasp file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspFile {
    /// Name of the hand (its sidecar or URDF robot name).
    pub hand: String,
    /// Frame of every pose and point; always `"world"`.
    pub frame: String,
    /// The grasps, best first.
    pub grasps: Vec<GraspRecord>,
    /// Wall time of each stage of the run that made the file, in seconds (optional; the `grasp`
    /// command writes it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timings: Option<BTreeMap<String, f64>>,
}

/// One grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspRecord {
    /// Palm frame origin in the world (m).
    pub position: [f32; 3],
    /// Palm frame orientation in the world, quaternion `[qx, qy, qz, qw]`.
    pub orientation: [f32; 4],
    /// Joint angles by URDF joint name (radians; mimic joints included).
    pub joints: BTreeMap<String, f32>,
    /// The opened posture the hand approaches with, by URDF joint name (radians; mimic joints
    /// included): the posture the fingers close from at this palm pose (optional on read).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pregrasp: Option<BTreeMap<String, f32>>,
    /// Unit direction (world frame) the palm travels over the last centimetres before the
    /// fingers close (optional on read).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<[f32; 3]>,
    /// Intermediate finger configurations of the closing motion from `pregrasp` to `joints`,
    /// in order, by URDF joint name (optional; absent or empty: the straight joint line). The
    /// planner writes the fewest that keep the piecewise-linear joint path within 0.02 rad of
    /// the motion it closed along; its tabletop closing, which keeps the fingertips at constant
    /// height above the table, needs them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub waypoints: Option<Vec<BTreeMap<String, f32>>>,
    /// How firmly to grip (optional): how far past `joints` the fingers are driven once they
    /// have closed, in radians of each finger's fastest joint along its closing direction.
    /// Position-controlled fingers press with about stiffness x this, up to their effort
    /// limits. The planner chooses it from the object's estimated mass (docs/GRASPS.md):
    /// light, small objects want a gentle grip that does not squirt them out of a pinch,
    /// heavy ones a firm grip. Absent: the executor's default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub squeeze: Option<f32>,
    /// Ferrari-Canny epsilon of the contacts (0 without force closure).
    pub epsilon: f64,
    /// The ranking quality, best first: the planner's base quality (lift capacity by default,
    /// epsilon with `--rank-by epsilon`) times the devaluation factor when the pose-uncertainty
    /// check failed; times `sim_success` when the writer simulated the grasp (docs/GRASPS.md).
    pub quality: f64,
    /// Grasp wrench space volume (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volume: Option<f64>,
    /// Lift capacity of the contacts (optional): the largest pure upward force in the grasp
    /// wrench space, in units of the summed contact normal forces (0 without force closure).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lift: Option<f64>,
    /// Whether the pose-uncertainty check passed (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robust: Option<bool>,
    /// Simulated success (optional): the share of physics trials of this grasp (unshifted and
    /// under the six +-2 cm object shifts) that lifted the object, when a writer simulated it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sim_success: Option<f64>,
    /// Contacts with the object.
    pub contacts: Vec<ContactRecord>,
}

/// A contact of a grasp.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactRecord {
    /// Contact point on the object surface (world, m).
    pub point: [f32; 3],
    /// Outward unit surface normal of the object (world).
    pub normal: [f32; 3],
    /// URDF name of the touching link.
    pub link: String,
    /// Whether the contact is at a central contact point of the link.
    pub central: bool,
}

impl GraspFile {
    /// Checks what serde cannot: the frame, finite numbers, unit quaternions, sorted grasps.
    /// `source` names the file for messages.
    pub fn validate(&self, source: &str) -> Result<()> {
        if self.frame != "world" {
            return Err(PlannerError::invalid(
                source,
                format!("frame must be \"world\", got {:?}", self.frame),
            ));
        }
        for (i, g) in self.grasps.iter().enumerate() {
            let finite = g.position.iter().chain(&g.orientation).all(|x| x.is_finite())
                && g.joints.values().all(|x| x.is_finite())
                && g.pregrasp.iter().flat_map(|p| p.values()).all(|x| x.is_finite())
                && g.approach.iter().flatten().all(|x| x.is_finite())
                && g.squeeze.is_none_or(f32::is_finite)
                && g.waypoints.iter().flatten().flat_map(|w| w.values()).all(|x| x.is_finite())
                && g.epsilon.is_finite()
                && g.quality.is_finite()
                && g.contacts.iter().all(|c| c.point.iter().chain(&c.normal).all(|x| x.is_finite()));
            if !finite {
                return Err(PlannerError::invalid(source, format!("grasp {i} has a non-finite number")));
            }
            let n: f32 = g.orientation.iter().map(|x| x * x).sum();
            if (n.sqrt() - 1.0).abs() > 1e-3 {
                return Err(PlannerError::invalid(
                    source,
                    format!("grasp {i}: orientation is not a unit quaternion"),
                ));
            }
            if g.sim_success.is_some_and(|s| !(0.0..=1.0).contains(&s)) {
                return Err(PlannerError::invalid(
                    source,
                    format!("grasp {i}: sim_success is not in [0, 1]"),
                ));
            }
            if g.squeeze.is_some_and(|s| !(0.0..=MAX_SQUEEZE).contains(&s)) {
                return Err(PlannerError::invalid(
                    source,
                    format!("grasp {i}: squeeze is not in [0, {MAX_SQUEEZE}] rad"),
                ));
            }
            if let Some(a) = g.approach {
                let n: f32 = a.iter().map(|x| x * x).sum();
                if (n.sqrt() - 1.0).abs() > 1e-3 {
                    return Err(PlannerError::invalid(
                        source,
                        format!("grasp {i}: approach is not a unit vector"),
                    ));
                }
            }
            if i > 0 && self.grasps[i - 1].quality < g.quality {
                return Err(PlannerError::invalid(
                    source,
                    format!("grasp {i}: grasps are not sorted best first"),
                ));
            }
        }
        Ok(())
    }

    /// Reads and validates a grasp file.
    pub fn read(path: &Path) -> Result<Self> {
        let file = || path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| PlannerError::File { path: path.into(), message: e.to_string() })?;
        let g: GraspFile = serde_json::from_str(&text).map_err(|e| PlannerError::File {
            path: path.into(),
            message: format!("malformed grasp JSON: {e}"),
        })?;
        g.validate(&file())?;
        Ok(g)
    }

    /// Writes the file atomically (pretty JSON).
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| PlannerError::File { path: path.into(), message: e.to_string() })?;
        shapegrasp_geometry::io::atomic_write(path, |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(b"\n")
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> GraspFile {
        GraspFile {
            timings: None,
            hand: "h".into(),
            frame: "world".into(),
            grasps: vec![GraspRecord {
                position: [0.1, 0.2, 0.3],
                orientation: [0.0, 0.0, 0.0, 1.0],
                joints: [("j1".to_string(), 0.5f32)].into_iter().collect(),
                pregrasp: Some([("j1".to_string(), 0.1f32)].into_iter().collect()),
                approach: Some([0.0, 0.0, -1.0]),
                waypoints: Some(vec![[("j1".to_string(), 0.3f32)].into_iter().collect()]),
                squeeze: Some(0.15),
                epsilon: 0.2,
                quality: 0.06,
                volume: Some(1e-3),
                lift: Some(0.3),
                robust: Some(false),
                sim_success: Some(0.5),
                contacts: vec![ContactRecord {
                    point: [0.0, 0.0, 0.0],
                    normal: [0.0, 0.0, 1.0],
                    link: "tip".into(),
                    central: true,
                }],
            }],
        }
    }

    #[test]
    fn round_trip_and_validation() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.json");
        let g = sample();
        g.write(&p).unwrap();
        assert_eq!(GraspFile::read(&p).unwrap(), g);
        // The minimal form of the issue (no optional fields) parses.
        let text = r#"{"hand":"h","frame":"world","grasps":[{"position":[0,0,0],"orientation":[0,0,0,1],
            "joints":{},"epsilon":0.1,"quality":0.1,"contacts":[]}]}"#;
        std::fs::write(&p, text).unwrap();
        let old = GraspFile::read(&p).unwrap();
        assert_eq!(old.grasps[0].volume, None);
        assert_eq!((old.grasps[0].pregrasp.as_ref(), old.grasps[0].approach), (None, None));
        assert_eq!(old.grasps[0].squeeze, None);
        std::fs::write(&p, "{\"hand\": 1").unwrap();
        let e = GraspFile::read(&p).unwrap_err().to_string();
        assert!(e.contains("g.json") && e.contains("malformed"), "{e}");
        let mut bad = sample();
        bad.grasps[0].orientation = [0.0, 0.0, 0.0, 2.0];
        assert!(bad.validate("x").is_err());
        let mut bad = sample();
        bad.grasps[0].approach = Some([0.0, 0.0, -2.0]);
        assert!(bad.validate("x").unwrap_err().to_string().contains("approach"));
        let mut bad = sample();
        bad.grasps[0].pregrasp.as_mut().unwrap().insert("j1".into(), f32::NAN);
        assert!(bad.validate("x").unwrap_err().to_string().contains("non-finite"));
        let mut bad = sample();
        bad.grasps[0].squeeze = Some(-0.1);
        assert!(bad.validate("x").unwrap_err().to_string().contains("squeeze"));
        let mut bad = sample();
        bad.frame = "object".into();
        assert!(bad.validate("x").is_err());
        let mut two = sample();
        let mut second = two.grasps[0].clone();
        second.quality = 1.0;
        two.grasps.push(second);
        assert!(two.validate("x").unwrap_err().to_string().contains("sorted"));
    }
}
