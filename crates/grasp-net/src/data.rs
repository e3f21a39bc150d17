//! The training-data format GDATA and its reader (and a writer, for generators and tests).
//!
//! ```text
//! GDATA/meta.json        {"hand": name, "dof": J, "joint_names": [...], "resolution": R, "half_extent": h}
//! GDATA/examples/*.npz   one per (object, view):
//!   grid          float32 [R, R, R]  occupancy probabilities (index (x*R + y)*R + z, see OccupancyGrid)
//!   center        float32 [3]        grid centre (world, m)
//!   positions     float32 [n, 3]     palm positions (world, m)
//!   orientations  float32 [n, 4]     palm orientations (qx, qy, qz, qw; world)
//!   joints        float32 [n, J]     actuated joint angles (rad, order of meta joint_names)
//!   quality       float32 [n]        robust epsilon (>= 0)
//!   kind          uint8   [n]        0: planner grasp (stages 1 and 2); 1: stage-2 extra pose
//!                                    sampled from stage 1 and labelled at that pose (stage 2 only)
//! ```
//!
//! Every array is checked on reading (shape, type, finiteness, unit quaternions within 1e-3,
//! which are then normalised); errors name the file and the array.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use shapegrasp_geometry::io::npy::{NpyData, NpzBuilder, read_npz_array};
use shapegrasp_geometry::math::{Quat, Vec3};

use crate::error::{GraspNetError, Result};
use crate::grid::OccupancyGrid;

/// File name of the metadata in a GDATA directory (and in a model directory).
pub const META_FILE: &str = "meta.json";
/// Folder of the example files in a GDATA directory.
pub const EXAMPLES_DIR: &str = "examples";

/// `GDATA/meta.json`: the hand and the grid the data were made with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspMeta {
    /// Hand name (its sidecar or URDF robot name).
    pub hand: String,
    /// Number of actuated joints `J`.
    pub dof: usize,
    /// URDF names of the actuated joints, in array order.
    pub joint_names: Vec<String>,
    /// Grid resolution `R`.
    pub resolution: usize,
    /// Grid half extent `h` (m).
    pub half_extent: f32,
    /// Names of the hand's pre-grasp postures the training labels were closed from (the grasp
    /// types the model knows); `None` (older files): all of the hand's postures. Verification
    /// closes a predicted grasp from the nearest of these.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub postures: Option<Vec<String>>,
}

impl GraspMeta {
    /// Checks consistency; `path` names the file in the error.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let bad = |m: String| Err(GraspNetError::corrupt(path, m));
        if self.dof == 0 || self.dof != self.joint_names.len() {
            return bad(format!(
                "dof {} must be > 0 and match the {} joint_names",
                self.dof,
                self.joint_names.len()
            ));
        }
        if self.resolution == 0 {
            return bad("resolution must be > 0".into());
        }
        if !(self.half_extent.is_finite() && self.half_extent > 0.0) {
            return bad(format!("half_extent {} must be finite and > 0", self.half_extent));
        }
        Ok(())
    }

    /// Checks that this model or dataset was made for the hand `hand` whose actuated joints are
    /// `joints` (URDF names): the same name, the same number of joints, and every name in
    /// [`GraspMeta::joint_names`] one of `joints`. `path` (the meta file) names the error.
    /// Without it a joint the hand lacks silently kept its pre-grasp value (issue 19, item 9).
    pub fn check_hand(&self, hand: &str, joints: &[&str], path: &Path) -> Result<()> {
        let bad = |m: String| Err(GraspNetError::corrupt(path, m));
        if self.hand != hand || self.dof != joints.len() {
            return bad(format!(
                "made for hand \"{}\" with {} joints, not \"{hand}\" with {}",
                self.hand,
                self.dof,
                joints.len()
            ));
        }
        if let Some(name) = self.joint_names.iter().find(|n| !joints.contains(&n.as_str())) {
            return bad(format!(
                "joint `{name}` is not a joint of hand \"{hand}\" (its joints: {})",
                joints.join(", ")
            ));
        }
        let mut seen = std::collections::HashSet::new();
        if let Some(name) = self.joint_names.iter().find(|n| !seen.insert(n.as_str())) {
            return bad(format!("joint `{name}` is listed twice in joint_names"));
        }
        Ok(())
    }

    /// Reads and validates a meta file.
    pub fn load(path: &Path) -> Result<Self> {
        let meta: Self = shapegrasp_completion::store::read_json(path, "GDATA metadata")?;
        meta.validate(path)?;
        Ok(meta)
    }
}

/// Where a labelled grasp comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspKind {
    /// The analytical planner's grasp (stages 1 and 2).
    Planner = 0,
    /// A pose sampled from stage 1, labelled at that pose (stage 2 only).
    Sampled = 1,
}

/// One GDATA example: a view's grid and the labelled grasps of its object.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspExample {
    /// The input grid.
    pub grid: OccupancyGrid,
    /// Palm positions (world, m).
    pub positions: Vec<Vec3>,
    /// Palm orientations (world, unit).
    pub orientations: Vec<Quat>,
    /// Joint angles, `n * J` row-major (rad).
    pub joints: Vec<f32>,
    /// Robust quality of each grasp (>= 0).
    pub quality: Vec<f32>,
    /// Kind of each grasp.
    pub kind: Vec<GraspKind>,
}

impl GraspExample {
    /// Number of grasps.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the example has no grasps.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Joint angles of grasp `i`.
    pub fn joints_of(&self, i: usize, dof: usize) -> &[f32] {
        &self.joints[i * dof..(i + 1) * dof]
    }

    /// Writes the example as an `.npz` file (atomically). Errors on inconsistent sizes.
    pub fn write(&self, path: &Path, dof: usize) -> Result<()> {
        let n = self.len();
        if self.orientations.len() != n
            || self.joints.len() != n * dof
            || self.quality.len() != n
            || self.kind.len() != n
        {
            return Err(GraspNetError::Input(format!(
                "{}: grasp arrays of different lengths",
                path.display()
            )));
        }
        self.grid.validate(&path.display().to_string())?;
        let r = self.grid.resolution;
        let mut z = NpzBuilder::new();
        z.add("grid", &[r, r, r], &self.grid.values)?;
        z.add("center", &[3], &self.grid.center)?;
        z.add_points("positions", &self.positions)?;
        let q: Vec<f32> = self.orientations.iter().flat_map(|q| q.to_array()).collect();
        z.add("orientations", &[n, 4], &q)?;
        z.add("joints", &[n, dof], &self.joints)?;
        z.add("quality", &[n], &self.quality)?;
        let k: Vec<u8> = self.kind.iter().map(|&k| k as u8).collect();
        z.add("kind", &[n], &k)?;
        z.write(path)?;
        Ok(())
    }

    /// Reads and validates an example file against `meta`.
    pub fn read(path: &Path, meta: &GraspMeta) -> Result<Self> {
        let bad = |m: String| GraspNetError::corrupt(path, m);
        let ctx = |name: &str| format!("{} (array '{name}')", path.display());
        let floats = |name: &str, shape: &[Option<usize>]| -> Result<(Vec<f32>, Vec<usize>)> {
            let a = read_npz_array(path, name)?;
            let ok = a.shape.len() == shape.len()
                && a.shape.iter().zip(shape).all(|(&s, w)| w.is_none_or(|w| w == s));
            if !ok {
                let want: Vec<String> =
                    shape.iter().map(|w| w.map_or("n".into(), |w| w.to_string())).collect();
                return Err(bad(format!(
                    "array '{name}' has shape {:?}, expected [{}]",
                    a.shape,
                    want.join(", ")
                )));
            }
            Ok((a.to_f32(&ctx(name))?, a.shape))
        };
        let r = meta.resolution;
        let (values, _) = floats("grid", &[Some(r), Some(r), Some(r)])?;
        let (center, _) = floats("center", &[Some(3)])?;
        let grid = OccupancyGrid {
            resolution: r,
            center: [center[0], center[1], center[2]],
            half_extent: meta.half_extent,
            values,
        };
        grid.validate("array 'grid'").map_err(|e| bad(e.to_string()))?;
        let (pos, shape) = floats("positions", &[None, Some(3)])?;
        let n = shape[0];
        let (quat, _) = floats("orientations", &[Some(n), Some(4)])?;
        let (joints, _) = floats("joints", &[Some(n), Some(meta.dof)])?;
        let (quality, _) = floats("quality", &[Some(n)])?;
        if let Some(i) = quality.iter().position(|&q| q < 0.0) {
            return Err(bad(format!("array 'quality': grasp {i} has negative quality {}", quality[i])));
        }
        let k = read_npz_array(path, "kind")?;
        let kind = match (&k.data, k.shape.as_slice()) {
            (NpyData::U8(v), [m]) if *m == n => v
                .iter()
                .enumerate()
                .map(|(i, &x)| match x {
                    0 => Ok(GraspKind::Planner),
                    1 => Ok(GraspKind::Sampled),
                    _ => Err(bad(format!("array 'kind': grasp {i} has kind {x} (0 or 1 expected)"))),
                })
                .collect::<Result<Vec<_>>>()?,
            _ => {
                return Err(bad(format!(
                    "array 'kind' must be uint8 of shape [{n}], found {} {:?}",
                    k.dtype().name(),
                    k.shape
                )));
            }
        };
        let positions = pos.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
        let mut orientations = Vec::with_capacity(n);
        for (i, c) in quat.chunks_exact(4).enumerate() {
            let q = Quat::from_xyzw(c[0], c[1], c[2], c[3]);
            if (q.length() - 1.0).abs() > 1e-3 {
                return Err(bad(format!("array 'orientations': grasp {i} is not a unit quaternion ({c:?})")));
            }
            orientations.push(q.normalize());
        }
        Ok(Self { grid, positions, orientations, joints, quality, kind })
    }
}

/// A GDATA directory: its metadata and example files (sorted by name).
#[derive(Debug, Clone)]
pub struct GraspDataset {
    /// The directory.
    pub root: PathBuf,
    /// `meta.json`.
    pub meta: GraspMeta,
    /// The example files, sorted.
    pub files: Vec<PathBuf>,
}

impl GraspDataset {
    /// Opens a GDATA directory (reads `meta.json`, lists `examples/*.npz`). Errors when either
    /// is missing or there are no examples.
    pub fn open(root: &Path) -> Result<Self> {
        let meta = GraspMeta::load(&root.join(META_FILE))?;
        let dir = root.join(EXAMPLES_DIR);
        let entries = std::fs::read_dir(&dir).map_err(|e| GraspNetError::io(&dir, e))?;
        let mut files = Vec::new();
        for e in entries {
            let e = e.map_err(|e| GraspNetError::io(&dir, e))?;
            let p = e.path();
            if p.extension().is_some_and(|x| x == "npz") {
                files.push(p);
            }
        }
        files.sort();
        if files.is_empty() {
            return Err(GraspNetError::Input(format!("{}: no .npz examples", dir.display())));
        }
        Ok(Self { root: root.to_path_buf(), meta, files })
    }

    /// Reads example `i`.
    pub fn example(&self, i: usize) -> Result<GraspExample> {
        GraspExample::read(&self.files[i], &self.meta)
    }

    /// Writes `meta.json` of a new GDATA directory `root` (atomically, creating `root/examples`).
    pub fn create(root: &Path, meta: &GraspMeta) -> Result<()> {
        meta.validate(&root.join(META_FILE))?;
        let ex = root.join(EXAMPLES_DIR);
        std::fs::create_dir_all(&ex).map_err(|e| GraspNetError::io(&ex, e))?;
        shapegrasp_completion::store::write_json(&root.join(META_FILE), meta)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta(joints: &[&str]) -> GraspMeta {
        GraspMeta {
            hand: "h".into(),
            dof: joints.len(),
            joint_names: joints.iter().map(|j| j.to_string()).collect(),
            resolution: 8,
            half_extent: 0.1,
            postures: None,
        }
    }

    /// Issue 19, item 9: a model naming a joint the hand lacks was accepted and the joint kept
    /// its pre-grasp value; now refused with the joint and the meta file named.
    #[test]
    fn check_hand_refuses_unknown_joints() {
        let path = Path::new("model/meta.json");
        let hand = ["a", "b", "c"];
        assert!(meta(&["c", "a", "b"]).check_hand("h", &hand, path).is_ok());
        let e = meta(&["a", "bb", "c"]).check_hand("h", &hand, path).unwrap_err().to_string();
        assert_eq!(e, "model/meta.json: joint `bb` is not a joint of hand \"h\" (its joints: a, b, c)");
        let e = meta(&["a", "a", "c"]).check_hand("h", &hand, path).unwrap_err().to_string();
        assert_eq!(e, "model/meta.json: joint `a` is listed twice in joint_names");
        let e = meta(&["a", "b"]).check_hand("h", &hand, path).unwrap_err().to_string();
        assert_eq!(e, "model/meta.json: made for hand \"h\" with 2 joints, not \"h\" with 3");
        assert!(meta(&["a", "b", "c"]).check_hand("other", &hand, path).is_err());
    }
}
