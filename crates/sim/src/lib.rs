//! Grasps executed in physics (rapier3d): does the grasp lift the object?
//!
//! - [`SimObject`]: a mesh as a rigid body (one convex hull when the mesh fills it, else a
//!   convex decomposition; mass = volume x density, clipped; inertia of the solid mesh). Built
//!   once per mesh and shared by every trial.
//! - The hand (private `rig` module): the URDF + sidecar [`Hand`] as a kinematic palm and
//!   impulse-jointed finger links with position motors (effort limits from the URDF, coupled
//!   joints following their master), gravity-compensated.
//! - [`simulate`]: the protocol of docs/SIM.md: the object settles alone on the table; the
//!   hand is placed backed off along `-approach` at `pregrasp` (collision there:
//!   [`Outcome::InvalidStart`]); it approaches, closes towards `joints` and squeezes beyond,
//!   lifts 15 cm in 1 s and holds 1 s; success when the object rose >= 10 cm and still touches
//!   the hand. Optionally six pushes of the object's weight ([`SimParams::disturb`]).
//! - [`robustness`]: the same grasp under the paper's six +-2 cm object shifts and unshifted;
//!   the share that lifts.
//!
//! Every constant is a field of [`SimParams`] with its default. Units: metres, seconds,
//! kilograms, radians; world z up.
//!
//! ```no_run
//! use shapegrasp_sim::{Execution, Scene, SimObject, SimParams, simulate};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let hand = shapegrasp_hand::Hand::load(std::path::Path::new("hands/dlr_hand2"))?;
//! let mesh = shapegrasp_geometry::io::load_mesh(std::path::Path::new("mug.ply"))?;
//! let grasps = shapegrasp_planner::format::GraspFile::read(std::path::Path::new("grasps.json"))?;
//! let params = SimParams::default();
//! let object = SimObject::new(&mesh, "mug.ply", &params)?;
//! let grasp = Execution::from_record(&hand, &grasps.grasps[0], 0)?;
//! let trial = simulate(&hand, &Scene::new(&object), &grasp, &params)?;
//! println!("{:?}: lifted {:.3} m", trial.outcome, trial.lift);
//! # Ok(()) }
//! ```
#![warn(missing_docs)]

pub mod error;
pub mod object;
pub mod params;
mod rig;
pub mod trial;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_hand::Hand;

pub use error::{Result, SimError};
pub use object::SimObject;
pub use params::SimParams;
pub use trial::{Execution, Outcome, Scene, Settled, Trial, rest_on_table, settle, simulate};

/// The paper's object shifts of the pose-uncertainty check: +-`shift` along x, y and z.
pub fn shifts(shift: f32) -> [Vec3; 6] {
    [Vec3::X * shift, -Vec3::X * shift, Vec3::Y * shift, -Vec3::Y * shift, Vec3::Z * shift, -Vec3::Z * shift]
}

/// A grasp simulated unshifted and under the six shifts of [`shifts`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Robustness {
    /// The unshifted trial, then one per shift in the order of [`shifts`].
    pub trials: Vec<Trial>,
    /// Share of the seven trials that lifted the object.
    pub share: f64,
}

/// Simulates `grasp` unshifted and with the object shifted by each of [`shifts`]`(shift)`
/// (the hand moved by the opposite offset, so the object still stands on the table), in
/// parallel.
pub fn robustness(
    hand: &Hand,
    scene: &Scene,
    grasp: &Execution,
    p: &SimParams,
    shift: f32,
) -> Result<Robustness> {
    let offsets: Vec<Vec3> =
        std::iter::once(Vec3::ZERO).chain(shifts(shift).into_iter().map(|s| -s)).collect();
    let trials = offsets
        .par_iter()
        .map(|&o| simulate(hand, scene, &grasp.shifted(o), p))
        .collect::<Result<Vec<Trial>>>()?;
    let share = trials.iter().filter(|t| t.lifted()).count() as f64 / trials.len() as f64;
    Ok(Robustness { trials, share })
}

/// Simulates every grasp of `grasps` on `scene`, in parallel (results in input order).
pub fn simulate_all(hand: &Hand, scene: &Scene, grasps: &[Execution], p: &SimParams) -> Result<Vec<Trial>> {
    grasps.par_iter().map(|g| simulate(hand, scene, g, p)).collect()
}

/// Counts of outcomes over a set of trials.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Summary {
    /// Trials run.
    pub trials: usize,
    /// Trials that lifted the object (and passed the pushes when asked).
    pub success: usize,
    /// Trials that closed and lifted without the object.
    pub dropped: usize,
    /// Trials whose start was in collision.
    pub invalid_start: usize,
    /// Trials that blew up.
    pub sim_error: usize,
}

impl Summary {
    /// Counts `trials`.
    pub fn of<'a>(trials: impl IntoIterator<Item = &'a Trial>) -> Self {
        let mut s = Self::default();
        for t in trials {
            s.trials += 1;
            match t.outcome {
                Outcome::Success if t.lifted() => s.success += 1,
                Outcome::Success | Outcome::Dropped => s.dropped += 1,
                Outcome::InvalidStart => s.invalid_start += 1,
                Outcome::SimError => s.sim_error += 1,
            }
        }
        s
    }

    /// Share of trials that lifted the object (0 with no trials).
    pub fn success_rate(&self) -> f64 {
        if self.trials == 0 { 0.0 } else { self.success as f64 / self.trials as f64 }
    }
}
