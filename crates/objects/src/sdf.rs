//! Signed distance functions: the primitives and combinators the object families are built from.
//!
//! An [`Sdf`] is a small expression tree, evaluated at points in metres: negative inside, positive
//! outside, zero on the surface. Primitives with a closed-form distance are exact ([`Sdf::Sphere`],
//! [`Sdf::RoundBox`], [`Sdf::Torus`], [`Sdf::Capsule`], [`Sdf::Revolve`], [`Sdf::Arc`] with constant
//! radius); the others ([`Sdf::Ellipsoid`], [`Sdf::Superquadric`], tapered arcs, smooth unions) are
//! bounds with the exact zero set, which is all the mesher needs (it only uses the sign and a
//! linear interpolation of the value across one voxel).
//!
//! Every node also knows a conservative bounding box ([`Sdf::bounds`]), used to size the meshing
//! grid to the object.

use shapegrasp_geometry::Aabb;
use shapegrasp_geometry::math::{Mat4, Vec2, Vec3};

/// A signed distance function (metres; negative inside).
#[derive(Clone, Debug, PartialEq)]
pub enum Sdf {
    /// A ball of `radius` at the origin.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// An axis-aligned ellipsoid with semi-axes `radii`, centred at the origin (bound, exact zero set).
    Ellipsoid {
        /// Semi-axes (m).
        radii: Vec3,
    },
    /// An axis-aligned box with half extents `half`, its edges rounded with `radius`
    /// (`radius <= min(half)`; the outer extent stays `2 * half`).
    RoundBox {
        /// Half extents of the outer box (m).
        half: Vec3,
        /// Edge rounding radius (m).
        radius: f32,
    },
    /// A torus around the z axis: tube of radius `minor` around a circle of radius `major` in z = 0.
    Torus {
        /// Radius of the centre circle (m).
        major: f32,
        /// Radius of the tube (m).
        minor: f32,
    },
    /// All points within `radius` of the segment `a`-`b`.
    Capsule {
        /// First end of the axis (m).
        a: Vec3,
        /// Second end of the axis (m).
        b: Vec3,
        /// Radius (m).
        radius: f32,
    },
    /// The solid of revolution about the z axis of a simple polygon in the (r, z) half-plane
    /// (r >= 0). Edges lying on the axis close the polygon and are not surface. Exact distance.
    Revolve {
        /// Polygon corners (r, z) in metres, in either winding.
        profile: Vec<Vec2>,
    },
    /// A tube around a circular arc in the x-z plane (a bent capsule): centre line
    /// `bend * (sin t, 0, cos t) - (0, 0, bend)` for `t` in `[-half_angle, half_angle]` (so the arc's
    /// middle is at the origin and it bends down towards -z), with radius
    /// `radius * (1 - taper * (t / half_angle)^2)` and round ends.
    Arc {
        /// Radius of the centre line's circle (m).
        bend: f32,
        /// Half the arc's opening angle (rad, < pi).
        half_angle: f32,
        /// Tube radius in the middle (m).
        radius: f32,
        /// Relative thinning towards the ends, in `[0, 1)`.
        taper: f32,
    },
    /// A superquadric `(|x/a|^(2/e2) + |y/b|^(2/e2))^(e2/e1) + |z/c|^(2/e1) <= 1` (radial distance
    /// approximation: exact zero set).
    Superquadric {
        /// Semi-axes a, b, c (m).
        radii: Vec3,
        /// North-south shape exponent (z).
        e1: f32,
        /// East-west shape exponent (x-y).
        e2: f32,
    },
    /// The union of the children (min).
    Union(Vec<Sdf>),
    /// The intersection of the children (max).
    Intersection(Vec<Sdf>),
    /// `a` minus `b`.
    Subtract(Box<Sdf>, Box<Sdf>),
    /// Polynomial smooth union of two shapes with blend width `k` (m): fillets of size about `k`
    /// where they meet.
    SmoothUnion(Box<Sdf>, Box<Sdf>, f32),
    /// The half-space `dot(normal, p) <= offset` (unit `normal`).
    HalfSpace {
        /// Outward unit normal.
        normal: Vec3,
        /// Offset along the normal (m).
        offset: f32,
    },
    /// A child placed by a rigid transform `to_world` (child frame -> world frame).
    Transform {
        /// The shape in its own frame.
        child: Box<Sdf>,
        /// Child frame -> world frame; must be rigid (rotation and translation).
        to_world: Mat4,
        /// World frame -> child frame (the inverse, cached).
        to_child: Mat4,
    },
}

impl Sdf {
    /// `child` placed by the rigid transform `to_world`.
    pub fn placed(child: Sdf, to_world: Mat4) -> Self {
        Self::Transform { child: Box::new(child), to_world, to_child: to_world.inverse() }
    }

    /// `child` translated by `t`.
    pub fn translated(child: Sdf, t: Vec3) -> Self {
        Self::placed(child, Mat4::from_translation(t))
    }

    /// Smooth union of `a` and `b` with blend width `k`.
    pub fn smooth_union(a: Sdf, b: Sdf, k: f32) -> Self {
        Self::SmoothUnion(Box::new(a), Box::new(b), k)
    }

    /// `a` minus `b`.
    pub fn subtract(a: Sdf, b: Sdf) -> Self {
        Self::Subtract(Box::new(a), Box::new(b))
    }

    /// The signed distance at `p` (metres).
    pub fn eval(&self, p: Vec3) -> f32 {
        match self {
            Self::Sphere { radius } => p.length() - radius,
            Self::Ellipsoid { radii } => {
                // Quilez's bound: exact on the surface, sign exact everywhere.
                let k0 = (p / *radii).length();
                if k0 < 1e-12 {
                    return -radii.min_element();
                }
                let k1 = (p / (*radii * *radii)).length();
                k0 * (k0 - 1.0) / k1
            }
            Self::RoundBox { half, radius } => {
                let q = p.abs() - (*half - Vec3::splat(*radius));
                q.max(Vec3::ZERO).length() + q.max_element().min(0.0) - radius
            }
            Self::Torus { major, minor } => {
                let q = Vec2::new(Vec2::new(p.x, p.y).length() - major, p.z);
                q.length() - minor
            }
            Self::Capsule { a, b, radius } => segment_distance(p, *a, *b) - radius,
            Self::Revolve { profile } => {
                polygon_distance(profile, Vec2::new(Vec2::new(p.x, p.y).length(), p.z))
            }
            Self::Arc { bend, half_angle, radius, taper } => {
                // Arc centre at (0, 0, -bend); angle measured from +z towards +x.
                let q = Vec2::new(p.x, p.z + bend);
                let t = q.x.atan2(q.y).clamp(-half_angle, *half_angle);
                let c = Vec2::new(bend * t.sin(), bend * t.cos());
                let planar = q - c;
                let d = (planar.length_squared() + p.y * p.y).sqrt();
                let u = t / half_angle;
                d - radius * (1.0 - taper * u * u)
            }
            Self::Superquadric { radii, e1, e2 } => superquadric_distance(p, *radii, *e1, *e2),
            Self::Union(children) => children.iter().map(|c| c.eval(p)).fold(f32::INFINITY, f32::min),
            Self::Intersection(children) => {
                children.iter().map(|c| c.eval(p)).fold(f32::NEG_INFINITY, f32::max)
            }
            Self::Subtract(a, b) => a.eval(p).max(-b.eval(p)),
            Self::SmoothUnion(a, b, k) => {
                let (da, db) = (a.eval(p), b.eval(p));
                let h = (k - (da - db).abs()).max(0.0) / k;
                da.min(db) - h * h * k * 0.25
            }
            Self::HalfSpace { normal, offset } => normal.dot(p) - offset,
            Self::Transform { child, to_child, .. } => child.eval(to_child.transform_point3(p)),
        }
    }

    /// A box that contains the whole solid (metres); `None` for an unbounded shape (a half-space).
    pub fn bounds(&self) -> Option<Aabb> {
        match self {
            Self::Sphere { radius } => Some(cube(Vec3::splat(*radius))),
            Self::Ellipsoid { radii } => Some(cube(*radii)),
            Self::RoundBox { half, .. } => Some(cube(*half)),
            Self::Torus { major, minor } => Some(cube(Vec3::new(major + minor, major + minor, *minor))),
            Self::Capsule { a, b, radius } => {
                Some(Aabb { min: a.min(*b) - Vec3::splat(*radius), max: a.max(*b) + Vec3::splat(*radius) })
            }
            Self::Revolve { profile } => {
                let r = profile.iter().map(|q| q.x).fold(0.0, f32::max);
                let (lo, hi) = profile
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), q| (l.min(q.y), h.max(q.y)));
                Some(Aabb { min: Vec3::new(-r, -r, lo), max: Vec3::new(r, r, hi) })
            }
            Self::Arc { bend, half_angle, radius, .. } => {
                // Sample the centre line densely; pad by the largest radius.
                let mut pts = Vec::with_capacity(65);
                for i in 0..=64 {
                    let t = -half_angle + 2.0 * half_angle * i as f32 / 64.0;
                    pts.push(Vec3::new(bend * t.sin(), 0.0, bend * t.cos() - bend));
                }
                let b = Aabb::from_points(&pts)?;
                // The sampled chord can miss at most bend * (1 - cos(step / 2)) of the arc.
                let step = 2.0 * half_angle / 64.0;
                let pad = radius + bend * (1.0 - (0.5 * step).cos()) + 1e-6;
                Some(Aabb { min: b.min - Vec3::splat(pad), max: b.max + Vec3::splat(pad) })
            }
            Self::Superquadric { radii, .. } => Some(cube(*radii)),
            Self::Union(children) => {
                children.iter().map(|c| c.bounds()).try_fold(None::<Aabb>, |acc, b| {
                    let b = b?;
                    Some(Some(match acc {
                        None => b,
                        Some(a) => Aabb { min: a.min.min(b.min), max: a.max.max(b.max) },
                    }))
                })?
            }
            Self::Intersection(children) => {
                let mut out: Option<Aabb> = None;
                for b in children.iter().filter_map(|c| c.bounds()) {
                    out = Some(match out {
                        None => b,
                        Some(a) => Aabb { min: a.min.max(b.min), max: a.max.min(b.max) },
                    });
                }
                out
            }
            Self::Subtract(a, _) => a.bounds(),
            Self::SmoothUnion(a, b, k) => {
                let (a, b) = (a.bounds()?, b.bounds()?);
                // A smooth union adds at most k/4 of material outside both shapes.
                let pad = Vec3::splat(0.25 * k);
                Some(Aabb { min: a.min.min(b.min) - pad, max: a.max.max(b.max) + pad })
            }
            Self::HalfSpace { .. } => None,
            Self::Transform { child, to_world, .. } => {
                let b = child.bounds()?;
                let corners: Vec<Vec3> = (0..8)
                    .map(|i| {
                        let c = Vec3::new(
                            if i & 1 == 0 { b.min.x } else { b.max.x },
                            if i & 2 == 0 { b.min.y } else { b.max.y },
                            if i & 4 == 0 { b.min.z } else { b.max.z },
                        );
                        to_world.transform_point3(c)
                    })
                    .collect();
                Aabb::from_points(&corners)
            }
        }
    }
}

fn cube(half: Vec3) -> Aabb {
    Aabb { min: -half, max: half }
}

/// Distance from `p` to the segment `a`-`b`.
pub fn segment_distance(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 { ((p - a).dot(ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + t * ab)).length()
}

/// Signed distance from `q = (r, z)` to a simple polygon in the (r, z) half-plane: distance to the
/// edges that do not lie on the axis, negative inside (crossing-number test over all edges).
///
/// For a point at radius r the closest point of the revolved surface lies in the same meridian
/// half-plane (a point on the opposite side at r' is at least as far as its mirror), so this is
/// the exact distance of the solid of revolution.
pub fn polygon_distance(profile: &[Vec2], q: Vec2) -> f32 {
    let n = profile.len();
    let mut d2 = f32::INFINITY;
    let mut inside = false;
    for i in 0..n {
        let a = profile[i];
        let b = profile[(i + 1) % n];
        // Crossing number with a ray towards +r.
        if (a.y > q.y) != (b.y > q.y) {
            let r_cross = a.x + (q.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if q.x < r_cross {
                inside = !inside;
            }
        }
        if a.x == 0.0 && b.x == 0.0 {
            continue; // on the axis: interior of the solid, not surface
        }
        // Box lower bound first: most edges are far and skip the projection.
        let lo = a.min(b);
        let hi = a.max(b);
        let gap = (lo - q).max(q - hi).max(Vec2::ZERO);
        if gap.length_squared() >= d2 {
            continue;
        }
        let e = b - a;
        let len2 = e.length_squared();
        let t = if len2 > 0.0 { ((q - a).dot(e) / len2).clamp(0.0, 1.0) } else { 0.0 };
        d2 = d2.min((q - (a + t * e)).length_squared());
    }
    let d = d2.sqrt();
    if inside { -d } else { d }
}

/// Volume (m^3) of the solid of revolution of a simple polygon in the (r, z) half-plane about the
/// z axis, by Pappus's theorem: `2 pi * area * centroid radius`, in closed form per edge.
pub fn revolve_volume(profile: &[Vec2]) -> f64 {
    // Sum over edges of the signed integral of r^2 dz * pi (disc method), exact for straight edges:
    // pi * integral r^2 dz along (a -> b) = pi * (b.z - a.z) * (a.r^2 + a.r b.r + b.r^2) / 3.
    let n = profile.len();
    let mut v = 0.0f64;
    for i in 0..n {
        let a = profile[i].as_dvec2();
        let b = profile[(i + 1) % n].as_dvec2();
        v += (b.y - a.y) * (a.x * a.x + a.x * b.x + b.x * b.x) / 3.0;
    }
    (std::f64::consts::PI * v).abs()
}

/// The radial distance approximation of a superquadric: `|p| - r_s(p / |p|)`, with `r_s` the
/// surface's distance from the centre along the ray through `p` (the inside-outside function is
/// homogeneous, so `r_s = |p| / F(p)^(e1 / 2)`).
fn superquadric_distance(p: Vec3, radii: Vec3, e1: f32, e2: f32) -> f32 {
    let len = p.length();
    if len < 1e-9 {
        return -radii.min_element();
    }
    // Evaluate F on the unit direction for range safety (F is homogeneous of degree 2 / e1).
    let d = (p / len) / radii;
    let d = d.abs().max(Vec3::splat(1e-30));
    let xy = d.x.powf(2.0 / e2) + d.y.powf(2.0 / e2);
    let f = xy.powf(e2 / e1) + d.z.powf(2.0 / e1);
    let rs = 1.0 / f.powf(0.5 * e1);
    len - rs
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::rng;
    use std::f64::consts::PI;

    use rand::RngExt;

    /// Monte Carlo volume of `{sdf < 0}` within its bounds, with its standard error (m^3).
    pub(crate) fn mc_volume(sdf: &Sdf, n: usize, seed: u64) -> (f64, f64) {
        let b = sdf.bounds().unwrap();
        let mut r = rng::seeded(seed);
        let e = b.extent();
        let mut hits = 0usize;
        for _ in 0..n {
            let p = b.min + Vec3::new(r.random::<f32>(), r.random::<f32>(), r.random::<f32>()) * e;
            if sdf.eval(p) < 0.0 {
                hits += 1;
            }
        }
        let box_v = (e.x as f64) * (e.y as f64) * (e.z as f64);
        let frac = hits as f64 / n as f64;
        (frac * box_v, box_v * (frac * (1.0 - frac) / n as f64).sqrt())
    }

    fn check_volume(sdf: &Sdf, expected: f64, what: &str) {
        let (v, se) = mc_volume(sdf, 400_000, 7);
        assert!((v - expected).abs() < 4.0 * se + 1e-3 * expected, "{what}: MC {v} vs {expected} (se {se})");
    }

    #[test]
    fn monte_carlo_volumes_match_formulas() {
        check_volume(&Sdf::Sphere { radius: 0.05 }, 4.0 / 3.0 * PI * 0.05f64.powi(3), "sphere");
        check_volume(
            &Sdf::Ellipsoid { radii: Vec3::new(0.03, 0.05, 0.08) },
            4.0 / 3.0 * PI * 0.03 * 0.05 * 0.08,
            "ellipsoid",
        );
        // Rounded box: inner box a b c grown by r: abc + 2r(ab+bc+ca) + pi r^2 (a+b+c) + 4/3 pi r^3.
        let (half, r) = (Vec3::new(0.04, 0.025, 0.01), 0.004f32);
        let [a, b, c] = (2.0 * (half - Vec3::splat(r))).to_array().map(|x| x as f64);
        let rr = r as f64;
        let v = a * b * c
            + 2.0 * rr * (a * b + b * c + c * a)
            + PI * rr * rr * (a + b + c)
            + 4.0 / 3.0 * PI * rr.powi(3);
        check_volume(&Sdf::RoundBox { half, radius: r }, v, "round box");
        check_volume(
            &Sdf::Torus { major: 0.05, minor: 0.012 },
            2.0 * PI * PI * 0.05 * 0.012f64.powi(2),
            "torus",
        );
        check_volume(
            &Sdf::Capsule { a: Vec3::new(-0.03, 0.0, 0.01), b: Vec3::new(0.04, 0.02, 0.0), radius: 0.01 },
            PI * 1e-4 * (0.07f64.powi(2) + 0.02f64.powi(2) + 0.01f64.powi(2)).sqrt() + 4.0 / 3.0 * PI * 1e-6,
            "capsule",
        );
        // Constant-radius arc: pi r^2 * (bend * angle) + 4/3 pi r^3.
        let (bend, ha, rad) = (0.08f32, 0.7f32, 0.015f32);
        check_volume(
            &Sdf::Arc { bend, half_angle: ha, radius: rad, taper: 0.0 },
            PI * (rad as f64).powi(2) * (bend * 2.0 * ha) as f64 + 4.0 / 3.0 * PI * (rad as f64).powi(3),
            "arc",
        );
        // Superquadric with e1 = e2 = 1 is the ellipsoid; e1 = e2 = 2 the octahedron (4/3 abc).
        let radii = Vec3::new(0.03, 0.04, 0.05);
        check_volume(&Sdf::Superquadric { radii, e1: 1.0, e2: 1.0 }, 4.0 / 3.0 * PI * 6e-5, "sq sphere");
        check_volume(&Sdf::Superquadric { radii, e1: 2.0, e2: 2.0 }, 4.0 / 3.0 * 6e-5, "sq octahedron");
    }

    #[test]
    fn revolve_matches_pappus_and_cylinder() {
        // A hollow cup: cylinder R = 4 cm, H = 10 cm, wall 3 mm, base 5 mm.
        let (r, h, t, tb) = (0.04f32, 0.1f32, 0.003f32, 0.005f32);
        let cup = vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(r, 0.0),
            Vec2::new(r, h),
            Vec2::new(r - t, h),
            Vec2::new(r - t, tb),
            Vec2::new(0.0, tb),
        ];
        let rr = r as f64;
        let ri = (r - t) as f64;
        let expected = PI * rr * rr * h as f64 - PI * ri * ri * (h - tb) as f64;
        assert!((revolve_volume(&cup) - expected).abs() < 1e-6 * expected);
        check_volume(&Sdf::Revolve { profile: cup.clone() }, expected, "cup");
        // Exact distances: on the axis inside the base, and outside the rim.
        let s = Sdf::Revolve { profile: cup };
        assert!((s.eval(Vec3::new(0.0, 0.0, 0.002)) + 0.002).abs() < 1e-6);
        assert!((s.eval(Vec3::new(0.0, 0.0, 0.05)) - (r - t)).abs() < 1e-6, "cavity centre");
        assert!((s.eval(Vec3::new(0.0, 0.05, 0.05)) - 0.01).abs() < 1e-6);
        // An annulus (funnel-like tube) never touching the axis.
        let tube =
            vec![Vec2::new(0.01, 0.0), Vec2::new(0.02, 0.0), Vec2::new(0.02, 0.05), Vec2::new(0.01, 0.05)];
        let v = PI * (0.02f64.powi(2) - 0.01f64.powi(2)) * 0.05;
        assert!((revolve_volume(&tube) - v).abs() < 1e-6 * v);
        check_volume(&Sdf::Revolve { profile: tube }, v, "tube");
    }

    #[test]
    fn combinators_and_transforms() {
        let a = Sdf::Sphere { radius: 0.02 };
        let moved = Sdf::translated(a.clone(), Vec3::new(0.1, 0.0, 0.0));
        assert!((moved.eval(Vec3::new(0.1, 0.0, 0.0)) + 0.02).abs() < 1e-6);
        let b = moved.bounds().unwrap();
        assert!((b.min - Vec3::new(0.08, -0.02, -0.02)).length() < 1e-6);
        // Two disjoint balls: union volume is the sum; the smooth union adds a little only.
        let u = Sdf::Union(vec![a.clone(), moved.clone()]);
        let ball = 4.0 / 3.0 * PI * 0.02f64.powi(3);
        check_volume(&u, 2.0 * ball, "union");
        // Subtracting a half-space-free shape: a ball minus the same ball is empty.
        let empty = Sdf::subtract(a.clone(), a.clone());
        assert!(empty.eval(Vec3::ZERO) >= 0.0);
        // Smooth union of overlapping balls is at least the union and is never deeper than k/4.
        let c = Sdf::translated(a.clone(), Vec3::new(0.03, 0.0, 0.0));
        let su = Sdf::smooth_union(a.clone(), c.clone(), 0.01);
        let p = Vec3::new(0.015, 0.02, 0.0);
        let plain = a.eval(p).min(c.eval(p));
        assert!(su.eval(p) <= plain && su.eval(p) >= plain - 0.0025);
        // Rotation: a capsule along x rotated 90 degrees about z lies along y.
        let cap = Sdf::Capsule { a: Vec3::new(-0.05, 0.0, 0.0), b: Vec3::new(0.05, 0.0, 0.0), radius: 0.01 };
        let rot = Sdf::placed(cap, Mat4::from_rotation_z(std::f32::consts::FRAC_PI_2));
        assert!(rot.eval(Vec3::new(0.0, 0.05, 0.0)) < -0.009);
        let rb = rot.bounds().unwrap();
        assert!((rb.extent() - Vec3::new(0.02, 0.12, 0.02)).abs().max_element() < 1e-5);
    }
}
