//! Every constant of the simulation in one documented struct.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// Settings of a simulated grasp execution. Units: metres, seconds, kilograms, radians,
/// newtons. The defaults are the protocol of docs/SIM.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Time step (default 1/240 s). Fingers are centimetres thick and move at most a few
    /// decimetres per second, so a step moves a link by about a millimetre.
    pub dt: f32,
    /// Solver iterations (substeps) of rapier per step (default 32). Each finger is a chain of
    /// impulse joints whose grip converges only with many: on 12 procedural objects the share
    /// of the planner's grasps that lift was 62 / 72 / 75 / 76 % at 8 / 16 / 32 iterations / 16
    /// at half the step (docs/SIM.md).
    pub solver_iterations: usize,
    /// Gravity (m/s^2, along world -z; default 9.81).
    pub gravity: f32,
    /// Coefficient of friction between hand and object (default 0.6, the DexGraspBench
    /// setting).
    pub friction: f32,
    /// Coefficient of friction between object and table (default 0.5).
    pub table_friction: f32,
    /// Object density (kg/m^3, default 500): mass = mesh volume x density, then clipped to
    /// [`SimParams::min_mass`, `SimParams::max_mass`].
    pub density: f32,
    /// Lightest object (kg, default 0.05).
    pub min_mass: f32,
    /// Heaviest object (kg, default 0.5).
    pub max_mass: f32,
    /// Density of the hand's links (kg/m^3, default 5000: about 0.3 kg per proximal link of the
    /// DLR hand; gravity does not act on the hand). Light links against the object make
    /// rapier's joint chains converge slowly: at 16 iterations 1000 kg/m^3 lifted 54 % of the
    /// planner's grasps, 5000 lifted 72 % and 20000 73 %.
    pub hand_density: f32,
    /// Stiffness of the joint position motors (N m/rad, default 20): with the squeeze below a
    /// closed finger presses with about its effort limit.
    pub stiffness: f32,
    /// Damping of the joint position motors (N m s/rad, default 0.5).
    pub damping: f32,
    /// Effort limit of joints whose URDF gives none (N m, default 5).
    pub default_effort: f32,
    /// How far beyond the grasp's `joints` the fingers are driven, along each finger's closing
    /// direction (rad of its fastest joint, default 0.3): the squeeze that makes the grip press,
    /// for grasps whose execution plan gives none.
    pub squeeze: f32,
    /// Use [`SimParams::squeeze`] even for grasps that give their own (default off).
    pub force_squeeze: bool,
    /// Time the object settles alone on the table before the hand comes (s, default 0.5).
    pub settle_time: f32,
    /// Distance the palm starts backed off along `-approach` (m, default 0.05).
    pub approach_distance: f32,
    /// Time of the approach (s, default 0.3).
    pub approach_time: f32,
    /// Time over which the finger targets move from `pregrasp` to `joints` (s, default 0.5).
    pub close_time: f32,
    /// Time over which the targets move on from `joints` by the squeeze, then held (s, default
    /// 0.3).
    pub squeeze_time: f32,
    /// How high the palm lifts (m, default 0.15).
    pub lift_height: f32,
    /// Time of the lift (s, default 1.0).
    pub lift_time: f32,
    /// Time the lifted object is held still (s, default 1.0).
    pub hold_time: f32,
    /// The object must have risen at least this much at the end (m, default 0.10).
    pub success_lift: f32,
    /// Largest penetration of the hand into the object or the table at the backed-off start
    /// before the trial counts as `invalid_start` (m, default 0.002).
    pub start_tolerance: f32,
    /// After the hold, push the object with its own weight along +x, -x, +y, -y, +z, -z for
    /// [`SimParams::disturb_time`] each (default off).
    pub disturb: bool,
    /// Duration of each disturbance (s, default 1.0).
    pub disturb_time: f32,
    /// A disturbed grasp passes when the object moves less than this in the palm frame (m,
    /// default 0.02).
    pub disturb_limit: f32,
    /// Natural frequency of rapier's soft contacts (Hz, default 300; contacts with the table
    /// twice that). rapier's default of 30 Hz is tuned for game scenes: a finger motor's few
    /// newtons then press centimetres into the object and grasps slide out.
    pub contact_frequency: f32,
    /// rapier's length unit (m, default 0.1): its allowed penetration (0.005 length units)
    /// and contact prediction distance scale with it; at 1 m it would allow 5 mm of overlap on
    /// centimetre fingers.
    pub length_unit: f32,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 1.0 / 240.0,
            solver_iterations: 32,
            gravity: 9.81,
            friction: 0.6,
            table_friction: 0.5,
            density: 500.0,
            min_mass: 0.05,
            max_mass: 0.5,
            hand_density: 5000.0,
            stiffness: 20.0,
            damping: 0.5,
            default_effort: 5.0,
            squeeze: 0.3,
            force_squeeze: false,
            settle_time: 0.5,
            approach_distance: 0.05,
            approach_time: 0.3,
            close_time: 0.5,
            squeeze_time: 0.3,
            lift_height: 0.15,
            lift_time: 1.0,
            hold_time: 1.0,
            success_lift: 0.10,
            start_tolerance: 0.002,
            disturb: false,
            disturb_time: 1.0,
            disturb_limit: 0.02,
            contact_frequency: 300.0,
            length_unit: 0.1,
        }
    }
}

impl SimParams {
    /// Checks that every setting is finite and in range.
    pub fn validate(&self) -> Result<()> {
        let positive = [
            ("dt", self.dt),
            ("density", self.density),
            ("hand_density", self.hand_density),
            ("max_mass", self.max_mass),
            ("length_unit", self.length_unit),
            ("contact_frequency", self.contact_frequency),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(SimError::Params(format!("{name} must be finite and > 0, got {v}")));
            }
        }
        let non_negative = [
            ("gravity", self.gravity),
            ("friction", self.friction),
            ("table_friction", self.table_friction),
            ("min_mass", self.min_mass),
            ("stiffness", self.stiffness),
            ("damping", self.damping),
            ("default_effort", self.default_effort),
            ("squeeze", self.squeeze),
            ("settle_time", self.settle_time),
            ("approach_distance", self.approach_distance),
            ("approach_time", self.approach_time),
            ("close_time", self.close_time),
            ("squeeze_time", self.squeeze_time),
            ("lift_height", self.lift_height),
            ("lift_time", self.lift_time),
            ("hold_time", self.hold_time),
            ("success_lift", self.success_lift),
            ("start_tolerance", self.start_tolerance),
            ("disturb_time", self.disturb_time),
            ("disturb_limit", self.disturb_limit),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::Params(format!("{name} must be finite and >= 0, got {v}")));
            }
        }
        if self.min_mass > self.max_mass {
            return Err(SimError::Params(format!(
                "min_mass {} exceeds max_mass {}",
                self.min_mass, self.max_mass
            )));
        }
        if self.solver_iterations == 0 || self.solver_iterations > 1000 {
            return Err(SimError::Params(format!(
                "solver_iterations must be in 1..=1000, got {}",
                self.solver_iterations
            )));
        }
        if self.dt > 0.05 {
            return Err(SimError::Params(format!("dt {} s is too coarse (at most 0.05 s)", self.dt)));
        }
        Ok(())
    }

    /// Steps of a phase of `seconds` (at least one when `seconds > 0`).
    pub(crate) fn steps(&self, seconds: f32) -> usize {
        if seconds <= 0.0 { 0 } else { (seconds / self.dt).ceil().max(1.0) as usize }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        SimParams::default().validate().unwrap();
        let e = SimParams { friction: f32::NAN, ..SimParams::default() }.validate().unwrap_err();
        assert!(e.to_string().contains("friction"), "{e}");
        let e = SimParams { min_mass: 1.0, ..SimParams::default() }.validate().unwrap_err();
        assert!(e.to_string().contains("min_mass"), "{e}");
        let e = SimParams { dt: 0.0, ..SimParams::default() }.validate().unwrap_err();
        assert!(e.to_string().contains("dt"), "{e}");
        assert_eq!(SimParams::default().steps(1.0), 240);
        assert_eq!(SimParams::default().steps(0.0), 0);
    }
}
