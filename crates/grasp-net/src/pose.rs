//! The palm pose representation of stage 1: six scalar components, each discretised into bins.
//!
//! Components, in autoregressive order:
//! 0..3: palm position relative to the grid centre, world axes (m), each in `[-r, r]`
//! (`r` = [`GraspNetConfig::position_range`](crate::GraspNetConfig::position_range));
//! 3: `phi` in `[-pi, pi)`, 4: `c = cos(theta)` in `[-1, 1]`, 5: `psi` in `[-pi, pi)`, the ZYZ
//! Euler angles of the palm orientation `R = Rz(phi) Ry(theta) Rz(psi)` (world frame). `(phi,
//! theta)` is the direction of the palm z axis (`R e_z`) in spherical coordinates, `psi` the roll
//! about it.
//!
//! Why ZYZ with `cos(theta)`: the Haar (uniform) measure of SO(3) in these coordinates is
//! `dphi dc dpsi`, so equal-width bins in `(phi, c, psi)` have equal rotation volume and uniform
//! jitter inside a bin is exactly uniform over that piece of SO(3): a categorical distribution per
//! component is a piecewise-constant density over rotations without distortion. The coordinates
//! are singular only at `c = +-1` (palm z straight up or down), where just `phi + psi` matters; the
//! autoregressive model handles that (any `phi`, then the matching `psi`).

use shapegrasp_geometry::math::{Mat3, Quat, Vec3};

/// Number of pose components.
pub const COMPONENTS: usize = 6;

const PI: f32 = std::f32::consts::PI;

/// A palm pose relative to the grid: position relative to the grid centre (world axes, m) and
/// orientation in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelPose {
    /// Palm position minus the grid centre (m, world axes).
    pub position: Vec3,
    /// Palm orientation in the world (unit quaternion).
    pub orientation: Quat,
}

impl RelPose {
    /// The six components `[x, y, z, phi, cos(theta), psi]` (see the module doc).
    pub fn components(&self) -> [f32; COMPONENTS] {
        let r = Mat3::from_quat(self.orientation.normalize());
        let a = r.z_axis;
        let c = a.z.clamp(-1.0, 1.0);
        // At the poles (palm z exactly up or down) phi is undefined: take 0, psi carries the roll.
        let phi = if a.x * a.x + a.y * a.y < 1e-12 { 0.0 } else { a.y.atan2(a.x) };
        let theta = c.acos();
        // Rz(psi) = (Rz(phi) Ry(theta))^T R; its x column is (cos psi, sin psi, 0).
        let m = Mat3::from_rotation_y(-theta) * Mat3::from_rotation_z(-phi) * r;
        let psi = m.x_axis.y.atan2(m.x_axis.x);
        let p = self.position;
        [p.x, p.y, p.z, phi, c, psi]
    }

    /// The pose of components `[x, y, z, phi, cos(theta), psi]`.
    pub fn from_components(v: &[f32; COMPONENTS]) -> Self {
        let theta = v[4].clamp(-1.0, 1.0).acos();
        let orientation =
            (Quat::from_rotation_z(v[3]) * Quat::from_rotation_y(theta) * Quat::from_rotation_z(v[5]))
                .normalize();
        Self { position: Vec3::new(v[0], v[1], v[2]), orientation }
    }

    /// This pose corrected by `dh = (dt, dr)`: position `p + dt` (m), orientation
    /// `exp(dr) * q` (`dr` a rotation vector in world axes, rad).
    pub fn corrected(&self, dt: Vec3, dr: Vec3) -> Self {
        Self {
            position: self.position + dt,
            orientation: (Quat::from_scaled_axis(dr) * self.orientation).normalize(),
        }
    }
}

/// Value range `[lo, hi)` of component `i` for position range `r` (m).
pub fn component_range(i: usize, r: f32) -> (f32, f32) {
    match i {
        0..=2 => (-r, r),
        4 => (-1.0, 1.0),
        _ => (-PI, PI),
    }
}

/// The bin (of `bins` equal bins over the component's range) holding value `v`; values outside
/// the range fall into the first or last bin.
pub fn bin_of(i: usize, v: f32, r: f32, bins: usize) -> usize {
    let (lo, hi) = component_range(i, r);
    let t = ((v - lo) / (hi - lo) * bins as f32).floor();
    (t.max(0.0) as usize).min(bins - 1)
}

/// Value at fraction `u` in `[0, 1)` of bin `b` of component `i` (`u = 0.5`: the bin centre).
pub fn bin_value(i: usize, b: usize, u: f32, r: f32, bins: usize) -> f32 {
    let (lo, hi) = component_range(i, r);
    lo + (b as f32 + u) / bins as f32 * (hi - lo)
}

/// Number of input features one component contributes (see [`push_features`]).
pub fn features_per_component(fourier: usize) -> usize {
    1 + 2 * fourier
}

/// Appends the features of component `i` with value `v`: the value normalised to `[-1, 1]`
/// (`u`), then `sin(pi k u), cos(pi k u)` for `k = 1..=fourier` (for the angles these are
/// `sin(k phi)`, ..., so periodic components get periodic features).
pub fn push_features(out: &mut Vec<f32>, i: usize, v: f32, r: f32, fourier: usize) {
    let (lo, hi) = component_range(i, r);
    let u = 2.0 * (v - lo) / (hi - lo) - 1.0;
    out.push(u);
    for k in 1..=fourier {
        let a = PI * k as f32 * u;
        out.push(a.sin());
        out.push(a.cos());
    }
}

/// Number of stage-2 pose input features (see [`push_stage2_features`]).
pub fn stage2_features(fourier: usize) -> usize {
    3 * features_per_component(fourier) + 9
}

/// Appends stage 2's features of a pose: the position components' features as
/// [`push_features`], then the rotation matrix (9 entries, column-major): continuous and unique,
/// unlike the Euler angles.
pub fn push_stage2_features(out: &mut Vec<f32>, pose: &RelPose, r: f32, fourier: usize) {
    for (i, v) in pose.position.to_array().into_iter().enumerate() {
        push_features(out, i, v, r, fourier);
    }
    out.extend_from_slice(&Mat3::from_quat(pose.orientation).to_cols_array());
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn components_round_trip_random_rotations() {
        let mut rng = shapegrasp_geometry::rng::seeded(3);
        for _ in 0..500 {
            let axis = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if axis.length() < 1e-3 {
                continue;
            }
            let q = Quat::from_axis_angle(axis.normalize(), rng.random_range(-3.1..3.1));
            let p = RelPose { position: Vec3::new(0.1, -0.05, 0.2), orientation: q };
            let c = p.components();
            assert!((-PI..=PI).contains(&c[3]) && (-1.0..=1.0).contains(&c[4]) && (-PI..=PI).contains(&c[5]));
            let back = RelPose::from_components(&c);
            assert!(back.orientation.dot(q).abs() > 1.0 - 1e-5, "{q:?} -> {c:?} -> {:?}", back.orientation);
            assert_eq!(back.position, p.position);
        }
        // Palm z straight down: the rotation survives the singular coordinates.
        let q = Quat::from_rotation_x(PI) * Quat::from_rotation_z(0.7);
        let back = RelPose::from_components(&RelPose { position: Vec3::ZERO, orientation: q }.components());
        assert!(back.orientation.dot(q).abs() > 1.0 - 1e-5);
    }

    #[test]
    fn bins_cover_the_ranges() {
        assert_eq!(bin_of(0, -0.3, 0.3, 60), 0);
        assert_eq!(bin_of(0, 0.0, 0.3, 60), 30);
        assert_eq!(bin_of(0, 0.2999, 0.3, 60), 59);
        assert_eq!(bin_of(0, 5.0, 0.3, 60), 59);
        assert_eq!(bin_of(4, -2.0, 0.3, 8), 0);
        assert!((bin_value(3, 0, 0.0, 0.3, 4) + PI).abs() < 1e-6);
        assert!((bin_value(4, 3, 0.5, 0.3, 4) - 0.75).abs() < 1e-6);
        for b in 0..16 {
            assert_eq!(bin_of(5, bin_value(5, b, 0.5, 0.3, 16), 0.3, 16), b);
        }
        let mut f = Vec::new();
        push_features(&mut f, 3, PI / 2.0, 0.3, 2);
        let want = [0.5, 1.0, 0.0, 0.0, -1.0];
        for (a, b) in f.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{f:?}");
        }
    }

    #[test]
    fn correction_composes_on_the_left() {
        let p = RelPose { position: Vec3::new(0.0, 0.0, 0.1), orientation: Quat::from_rotation_x(0.3) };
        let c = p.corrected(Vec3::new(0.01, 0.0, 0.0), Vec3::new(-0.3, 0.0, 0.0));
        assert!((c.position - Vec3::new(0.01, 0.0, 0.1)).length() < 1e-7);
        assert!(c.orientation.dot(Quat::IDENTITY).abs() > 1.0 - 1e-6);
    }
}
