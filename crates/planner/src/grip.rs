//! How firmly a planned grasp grips: the `squeeze` of its execution plan, from the object's
//! estimated mass.
//!
//! A position-controlled finger driven `squeeze` radians past the configuration where it
//! touches presses with about its motor stiffness times that, up to its effort limit. A heavy
//! object needs the press (friction has to carry its weight); a light, small one does not, and
//! a hard press on a fingertip pinch of a small object squirts it out sideways, since the
//! fingers never press exactly against each other. The planner knows the object's volume, not
//! its mass, so the mass is estimated with an assumed density, clipped to the range of
//! household objects, and the squeeze grows linearly with it between two masses.

use serde::{Deserialize, Serialize};

use crate::error::{PlannerError, Result};
use crate::format::MAX_SQUEEZE;

/// The grip rule (docs/GRASPS.md, "Grip"). The defaults were chosen on procedural objects in
/// the simulator (docs/RESULTS.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Grip {
    /// Density assumed for the mass estimate (kg/m^3, default 500, the simulator's).
    pub density: f64,
    /// Lightest estimated mass (kg, default 0.05).
    pub min_mass: f64,
    /// Heaviest estimated mass (kg, default 0.5).
    pub max_mass: f64,
    /// Squeeze at and below `light_mass` (rad, default 0.1).
    pub light_squeeze: f32,
    /// Squeeze at and above `heavy_mass` (rad, default 0.3).
    pub heavy_squeeze: f32,
    /// Mass up to which the light squeeze is used (kg, default 0.06).
    pub light_mass: f64,
    /// Mass from which the heavy squeeze is used (kg, default 0.2).
    pub heavy_mass: f64,
    /// The object's mass when it is known (kg; default `None`: estimated from the volume).
    pub mass: Option<f64>,
}

impl Default for Grip {
    fn default() -> Self {
        Self {
            density: 500.0,
            min_mass: 0.05,
            max_mass: 0.5,
            light_squeeze: 0.1,
            heavy_squeeze: 0.3,
            light_mass: 0.06,
            heavy_mass: 0.2,
            mass: None,
        }
    }
}

impl Grip {
    /// Checks that the rule is finite and ordered.
    pub fn validate(&self) -> Result<()> {
        let ok = [self.density, self.min_mass, self.max_mass, self.light_mass, self.heavy_mass]
            .iter()
            .chain(&self.mass)
            .all(|x| x.is_finite() && *x >= 0.0)
            && self.min_mass <= self.max_mass
            && self.light_mass <= self.heavy_mass
            && [self.light_squeeze, self.heavy_squeeze].iter().all(|s| (0.0..=MAX_SQUEEZE).contains(s));
        if ok {
            Ok(())
        } else {
            Err(PlannerError::invalid(
                "grip parameters",
                format!(
                    "densities and masses must be finite and >= 0 (min <= max, light <= heavy), \
                     squeezes in [0, {MAX_SQUEEZE}] rad"
                ),
            ))
        }
    }

    /// The estimated mass of an object of `volume` m^3 (kg, clipped).
    pub fn mass(&self, volume: f64) -> f64 {
        (volume * self.density).clamp(self.min_mass, self.max_mass)
    }

    /// The squeeze for an object of `volume` m^3 (or of the known [`Grip::mass`]); `None`
    /// when neither is known (volume 0 or not finite: an open mesh), so that the executor uses
    /// its own default.
    pub fn squeeze(&self, volume: f64) -> Option<f32> {
        if let Some(m) = self.mass {
            return Some(self.squeeze_for_mass(m));
        }
        if !(volume.is_finite() && volume > 0.0) {
            return None;
        }
        Some(self.squeeze_for_mass(self.mass(volume)))
    }

    /// The squeeze for an object of mass `m` (kg).
    pub fn squeeze_for_mass(&self, m: f64) -> f32 {
        let span = self.heavy_mass - self.light_mass;
        let t = if span <= 0.0 {
            f64::from(u8::from(m >= self.heavy_mass))
        } else {
            ((m - self.light_mass) / span).clamp(0.0, 1.0)
        };
        self.light_squeeze + (self.heavy_squeeze - self.light_squeeze) * t as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeeze_grows_with_the_estimated_mass() {
        let g = Grip::default();
        g.validate().unwrap();
        // A 16 mm cube (2 g at 500 kg/m^3, clipped to 50 g): the light grip.
        assert_eq!(g.mass(0.016f64.powi(3)), 0.05);
        assert_eq!(g.squeeze(0.016f64.powi(3)), Some(0.1));
        // Halfway between 60 g and 200 g (0.26 l): halfway between the squeezes.
        let half = 0.13 / 500.0;
        assert!((g.squeeze(half).unwrap() - 0.2).abs() < 1e-6);
        // A 1 l box (0.5 kg): the firm grip; an open mesh: no opinion.
        assert_eq!(g.squeeze(1e-3), Some(0.3));
        assert_eq!(g.squeeze(0.0), None);
        assert_eq!(g.squeeze(f64::NAN), None);
        // A step rule where the two masses coincide.
        let step = Grip { light_mass: 0.1, heavy_mass: 0.1, ..Grip::default() };
        assert_eq!(step.squeeze(0.09 / 500.0), Some(0.1));
        assert_eq!(step.squeeze(0.11 / 500.0), Some(0.3));
        // A known mass replaces the estimate, also for an open mesh.
        let known = Grip { mass: Some(0.4), ..Grip::default() };
        assert_eq!((known.squeeze(1e-6), known.squeeze(0.0)), (Some(0.3), Some(0.3)));
        assert!(Grip { light_squeeze: -0.1, ..Grip::default() }.validate().is_err());
        assert!(Grip { mass: Some(f64::NAN), ..Grip::default() }.validate().is_err());
        assert!(Grip { light_mass: 0.3, ..Grip::default() }.validate().is_err());
    }
}
