//! Grasp quality: the Ferrari-Canny epsilon metric and the grasp-wrench-space volume.
//!
//! As GraspIt computes them (`QualEpsilon`, `QualVolume` with the L1 grasp wrench space): every
//! contact is a frictional point contact whose Coulomb cone is linearised by `edges` force
//! vectors `f = d + mu (cos a t1 + sin a t2)` with unit normal component `d` (into the object)
//! and tangents `t1`, `t2`; each force gives the wrench `(f, (p - c) x f / r)` with `c` the
//! object's centre of mass and `r` its radius ([`MassProperties`]); the grasp wrench space is the
//! convex hull of all these wrenches in 6-D. Epsilon is the distance from the origin to the
//! nearest hull facet when the origin is strictly inside (force closure), else 0. A wrench set
//! that is not full-dimensional (for example two point contacts, which cannot resist torque about
//! the line through them; or any frictionless grasp of a sphere) has no interior: epsilon and
//! volume are 0.

use shapegrasp_geometry::math::{DVec3, Vec3, to_f64};

use crate::error::{PlannerError, Result};
use crate::hull::{HullBuilder, HullShape, dot};
use crate::object::MassProperties;

/// A 6-D wrench: force (3) then torque divided by the object radius (3).
pub type Wrench = [f64; 6];

/// A contact between a finger and the object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// Contact point (m, object/mesh frame).
    pub point: Vec3,
    /// Outward unit surface normal of the object at the point (the finger pushes along
    /// `-normal`).
    pub normal: Vec3,
}

/// The linearised Coulomb friction model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    /// Coefficient of friction (>= 0). 0 gives frictionless contacts (one wrench each).
    pub mu: f64,
    /// Number of cone edges (>= 3 when `mu > 0`).
    pub edges: usize,
}

impl Default for Friction {
    /// mu 0.5 and 8 edges, GraspIt's defaults for rubber on a rigid object.
    fn default() -> Self {
        Self { mu: 0.5, edges: 8 }
    }
}

impl Friction {
    /// Checks the parameters.
    pub fn validate(&self) -> Result<()> {
        if !(self.mu.is_finite() && self.mu >= 0.0) {
            return Err(PlannerError::invalid("friction", format!("mu must be >= 0, got {}", self.mu)));
        }
        if self.mu > 0.0 && self.edges < 3 {
            return Err(PlannerError::invalid(
                "friction",
                format!("a friction cone needs >= 3 edges, got {}", self.edges),
            ));
        }
        Ok(())
    }
}

/// Quality of a grasp.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Quality {
    /// Ferrari-Canny epsilon (L1): radius of the largest origin-centred ball in the grasp wrench
    /// space, in units of the unit-normal-force wrenches; 0 without force closure.
    pub epsilon: f64,
    /// 6-D volume of the grasp wrench space (0 when it is not full-dimensional).
    pub volume: f64,
    /// Lift capacity: the largest pure upward force (world +z, no torque about the centre of
    /// mass) in the grasp wrench space, in the same units as `epsilon` (at least `epsilon`);
    /// how well the grasp carries the object's weight, which a lift asks of it first. 0 without
    /// force closure.
    pub lift: f64,
}

impl Quality {
    /// Whether the grasp is in force closure (epsilon > 0).
    pub fn force_closure(&self) -> bool {
        self.epsilon > 0.0
    }
}

/// Appends the primitive wrenches of `contacts` to `out`.
pub fn contact_wrenches(
    contacts: &[Contact],
    object: &MassProperties,
    friction: &Friction,
    out: &mut Vec<Wrench>,
) -> Result<()> {
    friction.validate()?;
    if !(object.radius.is_finite() && object.radius > 0.0 && object.center_of_mass.is_finite()) {
        return Err(PlannerError::invalid("object", "mass properties must be finite with radius > 0"));
    }
    let inv_r = 1.0 / object.radius;
    for (i, c) in contacts.iter().enumerate() {
        let n = to_f64(c.normal);
        let len = n.length();
        if !(c.point.is_finite() && len.is_finite() && len > 1e-9) {
            return Err(PlannerError::invalid(
                format!("contact {i}"),
                "point and normal must be finite and the normal non-zero",
            ));
        }
        let d = -n / len;
        let r = to_f64(c.point) - object.center_of_mass;
        let push = |f: DVec3, out: &mut Vec<Wrench>| {
            let t = r.cross(f) * inv_r;
            out.push([f.x, f.y, f.z, t.x, t.y, t.z]);
        };
        if friction.mu == 0.0 {
            push(d, out);
            continue;
        }
        let t1 = d.any_orthonormal_vector();
        let t2 = d.cross(t1);
        for k in 0..friction.edges {
            let a = std::f64::consts::TAU * k as f64 / friction.edges as f64;
            push(d + friction.mu * (a.cos() * t1 + a.sin() * t2), out);
        }
    }
    Ok(())
}

/// Epsilon and volume of the convex hull of a wrench set (see the module docs).
pub fn wrench_space_quality(builder: &mut HullBuilder<6>, wrenches: &[Wrench]) -> Result<Quality> {
    match builder.build(wrenches)? {
        HullShape::Flat { .. } => Ok(Quality::default()),
        HullShape::Full(hull) => {
            let depth = hull.depth(&[0.0; 6]);
            let epsilon = if depth > hull.tolerance() { depth } else { 0.0 };
            // Ray from the origin along +z: the first facet it leaves through.
            let lift = if epsilon > 0.0 {
                hull.facets()
                    .iter()
                    .filter(|f| f.normal[2] > 1e-12)
                    .map(|f| f.offset / f.normal[2])
                    .fold(f64::INFINITY, f64::min)
            } else {
                0.0
            };
            Ok(Quality { epsilon, volume: hull.volume(), lift: if lift.is_finite() { lift } else { 0.0 } })
        }
    }
}

/// Exact epsilon by brute force, without any hull (an independent check of the quickhull): when the origin is inside
/// the wrench hull W, the polar polytope P = {u : u . w_i <= 1 for all i} is bounded, its
/// vertices are the solutions of D-subsets of the constraints that satisfy all the others,
/// and the farthest vertex of P from the origin is at 1 / epsilon (a facet of W at distance
/// e with normal n is the vertex n / e of P). Enumerates all D-subsets: C(n, D) small solves,
/// for verifying [`wrench_space_quality`] on small sets only. Meaningful only when the origin is
/// strictly inside the hull (otherwise P is unbounded and the value is not epsilon).
pub fn brute_force_epsilon<const D: usize>(w: &[[f64; D]]) -> f64 {
    let n = w.len();
    let mut idx: Vec<usize> = (0..D).collect();
    let mut far = 0.0f64;
    loop {
        let mut a = [[0.0; D]; D];
        let mut b = [1.0; D];
        for (r, &i) in idx.iter().enumerate() {
            a[r] = w[i];
        }
        // Gaussian elimination with partial pivoting.
        let mut ok = true;
        for c in 0..D {
            let p = (c..D).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs())).unwrap();
            if a[p][c].abs() < 1e-10 {
                ok = false;
                break;
            }
            a.swap(p, c);
            b.swap(p, c);
            let (pivot, pb) = (a[c], b[c]);
            for (row, rb) in a.iter_mut().zip(b.iter_mut()).skip(c + 1) {
                let f = row[c] / pivot[c];
                for (x, p) in row.iter_mut().zip(&pivot).skip(c) {
                    *x -= f * p;
                }
                *rb -= f * pb;
            }
        }
        if ok {
            let mut u = [0.0; D];
            for r in (0..D).rev() {
                let s: f64 = (r + 1..D).map(|k| a[r][k] * u[k]).sum();
                u[r] = (b[r] - s) / a[r][r];
            }
            if w.iter().all(|x| dot(&u, x) <= 1.0 + 1e-9) {
                far = far.max(dot(&u, &u).sqrt());
            }
        }
        // Next combination.
        let mut k = D;
        while k > 0 && idx[k - 1] == n - D + k - 1 {
            k -= 1;
        }
        if k == 0 {
            break;
        }
        idx[k - 1] += 1;
        for j in k..D {
            idx[j] = idx[j - 1] + 1;
        }
    }
    1.0 / far
}

/// Scores grasps with reusable buffers (keep one per thread; scoring then does not allocate once
/// the buffers have grown).
#[derive(Debug, Default)]
pub struct QualityEvaluator {
    /// The friction model.
    pub friction: Friction,
    builder: HullBuilder<6>,
    wrenches: Vec<Wrench>,
}

impl QualityEvaluator {
    /// An evaluator with the given friction model.
    pub fn new(friction: Friction) -> Self {
        Self { friction, builder: HullBuilder::new(), wrenches: Vec::new() }
    }

    /// The quality of a grasp with these contacts on an object with these mass properties.
    pub fn evaluate(&mut self, contacts: &[Contact], object: &MassProperties) -> Result<Quality> {
        self.wrenches.clear();
        contact_wrenches(contacts, object, &self.friction, &mut self.wrenches)?;
        wrench_space_quality(&mut self.builder, &self.wrenches)
    }
}

/// The quality of a grasp (a convenience over [`QualityEvaluator`]).
pub fn grasp_quality(contacts: &[Contact], object: &MassProperties, friction: Friction) -> Result<Quality> {
    QualityEvaluator::new(friction).evaluate(contacts, object)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::math::{Mat4, Quat};
    use shapegrasp_geometry::primitives;

    const R: f32 = 0.05;

    fn sphere() -> MassProperties {
        MassProperties::of_mesh(&primitives::icosphere(R, 4), "sphere").unwrap()
    }

    /// Contacts on a sphere of radius R at the given unit directions (outward normals).
    fn on_sphere(dirs: &[Vec3]) -> Vec<Contact> {
        dirs.iter().map(|d| Contact { point: R * d.normalize(), normal: d.normalize() }).collect()
    }

    fn wrenches(contacts: &[Contact], object: &MassProperties, friction: Friction) -> Vec<Wrench> {
        let mut w = Vec::new();
        contact_wrenches(contacts, object, &friction, &mut w).unwrap();
        w
    }

    #[test]
    fn two_opposed_frictional_contacts_resist_no_torque_about_their_line() {
        // Both cones are about the x axis through the centre, so no wrench has a torque about x:
        // the set is 5-dimensional and there is no force closure in 6-D (GraspIt reports the
        // same: its hull is not full-dimensional).
        let obj = sphere();
        let c = on_sphere(&[Vec3::X, Vec3::NEG_X]);
        let w = wrenches(&c, &obj, Friction::default());
        assert_eq!(w.len(), 16);
        assert!(w.iter().all(|x| x[3].abs() < 1e-12));
        assert!(matches!(HullBuilder::new().build(&w).unwrap(), HullShape::Flat { rank: 5 }));
        let q = grasp_quality(&c, &obj, Friction::default()).unwrap();
        assert_eq!(q, Quality { epsilon: 0.0, volume: 0.0, lift: 0.0 });
    }

    #[test]
    fn two_opposed_contacts_are_force_closure_in_their_5d_subspace() {
        // Dropping the torque about the contact line, the 16 wrenches are
        // (-+1, mu cos a, mu sin a, -+mu sin a, +-mu cos a) up to the order of coordinates. By the
        // symmetry (fx -> -fx with the torque flipped) the nearest facet normal is
        // u = (0, cos b, sin b, 0, 0): h(u) = mu max_a cos(a - b) which for 8 edges is smallest at
        // b = pi/8 with mu cos(pi/8). So in 5-D the epsilon is positive and at most mu cos(pi/8);
        // its value is checked against the support-function sampler.
        let obj = sphere();
        let c = on_sphere(&[Vec3::X, Vec3::NEG_X]);
        let w: Vec<[f64; 5]> =
            wrenches(&c, &obj, Friction::default()).iter().map(|x| [x[0], x[1], x[2], x[4], x[5]]).collect();
        let HullShape::Full(h) = HullBuilder::<5>::new().build(&w).unwrap() else { panic!("flat") };
        let eps5 = h.depth(&[0.0; 5]);
        assert!(eps5 > 0.0 && eps5 <= 0.5 * (std::f64::consts::PI / 8.0).cos() + 1e-12, "{eps5}");
        let brute = brute_force_epsilon(&w);
        assert!((brute - eps5).abs() < 1e-9, "brute force {brute}, hull {eps5}");
    }

    #[test]
    fn frictionless_grasps_of_a_sphere_have_no_closure() {
        let obj = sphere();
        let f = Friction { mu: 0.0, edges: 8 };
        let two = on_sphere(&[Vec3::X, Vec3::NEG_X]);
        assert_eq!(grasp_quality(&two, &obj, f).unwrap().epsilon, 0.0);
        // Seven contacts all around: the normals pass through the centre, no torque at all.
        let seven = on_sphere(&[Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z, Vec3::ONE]);
        let w = wrenches(&seven, &obj, f);
        assert_eq!(w.len(), 7);
        assert!(matches!(HullBuilder::new().build(&w).unwrap(), HullShape::Flat { rank: 3 }));
        assert_eq!(grasp_quality(&seven, &obj, f).unwrap().epsilon, 0.0);
    }

    fn tetrahedral() -> Vec<Vec3> {
        vec![
            Vec3::new(1.0, 1.0, 1.0),
            Vec3::new(1.0, -1.0, -1.0),
            Vec3::new(-1.0, 1.0, -1.0),
            Vec3::new(-1.0, -1.0, 1.0),
        ]
    }

    fn equatorial(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|k| {
                let a = std::f32::consts::TAU * k as f32 / n as f32;
                Vec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect()
    }

    #[test]
    fn symmetric_three_and_four_contact_grasps_match_brute_force() {
        let obj = sphere();
        for (name, dirs) in [("3 equatorial", equatorial(3)), ("4 tetrahedral", tetrahedral())] {
            let c = on_sphere(&dirs);
            let q = grasp_quality(&c, &obj, Friction::default()).unwrap();
            assert!(q.epsilon > 0.0 && q.volume > 0.0, "{name}: {q:?}");
            let w = wrenches(&c, &obj, Friction::default());
            let brute = brute_force_epsilon(&w);
            assert!((brute - q.epsilon).abs() < 1e-9, "{name}: brute force {brute}, hull {}", q.epsilon);
        }
        // Four tetrahedral contacts are better than three in a plane; more friction helps.
        let e3 = grasp_quality(&on_sphere(&equatorial(3)), &obj, Friction::default()).unwrap().epsilon;
        let e4 = grasp_quality(&on_sphere(&tetrahedral()), &obj, Friction::default()).unwrap().epsilon;
        assert!(e4 > e3, "{e4} {e3}");
        let e4_mu1 =
            grasp_quality(&on_sphere(&tetrahedral()), &obj, Friction { mu: 1.0, edges: 8 }).unwrap().epsilon;
        assert!(e4_mu1 > e4);
    }

    #[test]
    fn frictionless_twelve_contact_box_grasp_matches_brute_force() {
        // Unit cube (radius sqrt(3)/2), frictionless: one contact at each face centre (forces, no
        // torque) and one offset by 0.3 along the next axis on each face, so that opposite faces
        // give opposite torques: 12 wrenches in force closure.
        let m = primitives::cuboid(Vec3::ONE);
        let obj = MassProperties::of_mesh(&m, "cube").unwrap();
        let mut c = Vec::new();
        for axis in 0..3 {
            for s in [1.0f32, -1.0] {
                let mut n = Vec3::ZERO;
                n[axis] = s;
                let mut off = Vec3::ZERO;
                off[(axis + 1) % 3] = 0.3;
                c.push(Contact { point: 0.5 * n, normal: n });
                c.push(Contact { point: 0.5 * n + off, normal: n });
            }
        }
        let f = Friction { mu: 0.0, edges: 0 };
        let q = grasp_quality(&c, &obj, f).unwrap();
        let w = wrenches(&c, &obj, f);
        assert!(q.epsilon > 0.0, "{q:?}");
        let brute = brute_force_epsilon(&w);
        assert!((brute - q.epsilon).abs() < 1e-9, "brute force {brute}, hull {}", q.epsilon);
    }

    #[test]
    fn quality_is_invariant_to_object_translation() {
        let mesh = primitives::icosphere(R, 4);
        let obj = MassProperties::of_mesh(&mesh, "sphere").unwrap();
        let c = on_sphere(&tetrahedral());
        let q = grasp_quality(&c, &obj, Friction::default()).unwrap();
        let t = Vec3::new(0.4, -0.2, 0.9);
        let moved = MassProperties::of_mesh(&mesh.transformed(&Mat4::from_translation(t)), "moved").unwrap();
        let cm: Vec<Contact> = c.iter().map(|k| Contact { point: k.point + t, normal: k.normal }).collect();
        let qm = grasp_quality(&cm, &moved, Friction::default()).unwrap();
        // f32 vertices at 1 m carry ~1e-7 m rounding, 2e-6 of the 5 cm radius.
        assert!((q.epsilon - qm.epsilon).abs() < 1e-5 * q.epsilon, "{q:?} {qm:?}");
        assert!((q.volume - qm.volume).abs() < 1e-4 * q.volume, "{q:?} {qm:?}");
        // A rotation changes only how the 8-edge pyramids sit in the round cones (their tangent
        // axes are picked per normal), which bounds the change by the pyramid's inner/outer
        // ratio cos(pi/8).
        let m = Mat4::from_rotation_translation(
            Quat::from_axis_angle(Vec3::new(0.3, -1.1, 0.7).normalize(), 1.3),
            t,
        );
        let rotated = MassProperties::of_mesh(&mesh.transformed(&m), "rotated").unwrap();
        let cr: Vec<Contact> = c
            .iter()
            .map(|k| Contact { point: m.transform_point3(k.point), normal: m.transform_vector3(k.normal) })
            .collect();
        let qr = grasp_quality(&cr, &rotated, Friction::default()).unwrap();
        let ratio = qr.epsilon / q.epsilon;
        let bound = (std::f64::consts::PI / 8.0).cos();
        assert!(ratio > bound && ratio < 1.0 / bound, "{q:?} {qr:?}");
        // Torques are about the centre of mass: moving it alone changes the value.
        let shifted =
            MassProperties { center_of_mass: obj.center_of_mass + DVec3::new(0.02, 0.0, 0.0), ..obj };
        let qs = grasp_quality(&c, &shifted, Friction::default()).unwrap();
        assert!((qs.epsilon - q.epsilon).abs() > 1e-3, "{qs:?} {q:?}");
    }

    #[test]
    fn random_grasps_match_brute_force() {
        use rand::RngExt;
        let obj = sphere();
        let mut rng = shapegrasp_geometry::rng::seeded(21);
        let mut closures = 0;
        for trial in 0..6 {
            let dirs: Vec<Vec3> = (0..3 + trial % 2)
                .map(|_| {
                    Vec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    )
                })
                .collect();
            let c = on_sphere(&dirs);
            let q = grasp_quality(&c, &obj, Friction::default()).unwrap();
            if q.force_closure() {
                closures += 1;
                let brute = brute_force_epsilon(&wrenches(&c, &obj, Friction::default()));
                assert!((brute - q.epsilon).abs() < 1e-9, "trial {trial}: brute force {brute}, hull {q:?}");
            }
        }
        assert!(closures >= 2, "only {closures} random grasps in closure: the test checks too little");
    }

    #[test]
    fn axis_aligned_box_pinch_matches_brute_force() {
        // Regression: a three-finger pinch of a thin box with face-aligned normals gives a wrench
        // set full of exact coplanarities, on which the first hull (coplanar facets not
        // replaced, 1e-10 tolerance) was silently non-convex and reported no force closure.
        let m = primitives::cuboid(Vec3::new(0.10, 0.016, 0.10));
        let obj = MassProperties::of_mesh(&m, "thin box").unwrap();
        let c = [
            Contact { point: Vec3::new(0.0, 0.008, 0.001), normal: Vec3::Y },
            Contact { point: Vec3::new(0.0, 0.008, 0.006), normal: Vec3::Y },
            Contact { point: Vec3::new(0.0, 0.006, -0.05), normal: Vec3::NEG_Z },
            Contact { point: Vec3::new(-0.0346, -0.008, -0.003), normal: Vec3::NEG_Y },
            Contact { point: Vec3::new(0.0346, -0.008, -0.003), normal: Vec3::NEG_Y },
        ];
        let q = grasp_quality(&c, &obj, Friction::default()).unwrap();
        let brute = brute_force_epsilon(&wrenches(&c, &obj, Friction::default()));
        assert!(q.epsilon > 0.0, "{q:?}");
        // Joggling may move facets by up to ~1e-5 of the wrench scale.
        assert!((brute - q.epsilon).abs() < 1e-5, "brute force {brute}, hull {q:?}");
    }

    #[test]
    fn lift_capacity_is_friction_for_side_contacts_and_one_with_support_from_below() {
        // Four contacts on two opposite faces of a cube: the upward force per unit normal force
        // is the friction, mu (cone edges up to pi/8 off vertical: at least mu cos(pi/8)).
        let m = primitives::cuboid(Vec3::splat(0.1));
        let obj = MassProperties::of_mesh(&m, "cube").unwrap();
        let mut c = vec![
            Contact { point: Vec3::new(0.05, 0.02, 0.02), normal: Vec3::X },
            Contact { point: Vec3::new(0.05, -0.02, -0.02), normal: Vec3::X },
            Contact { point: Vec3::new(-0.05, 0.02, -0.02), normal: Vec3::NEG_X },
            Contact { point: Vec3::new(-0.05, -0.02, 0.02), normal: Vec3::NEG_X },
        ];
        let f = Friction::default();
        let q = grasp_quality(&c, &obj, f).unwrap();
        assert!(q.force_closure(), "{q:?}");
        let lo = f.mu * (std::f64::consts::PI / f.edges as f64).cos();
        assert!(q.lift >= lo - 1e-9 && q.lift <= f.mu + 1e-9, "{q:?}");
        assert!(q.lift >= q.epsilon);
        // A contact under the centre of mass carries the weight with its full normal force.
        c.push(Contact { point: Vec3::new(0.0, 0.0, -0.05), normal: Vec3::NEG_Z });
        let q = grasp_quality(&c, &obj, f).unwrap();
        assert!((q.lift - 1.0).abs() < 1e-6, "{q:?}");
        // Without force closure there is no lift capacity.
        let q = grasp_quality(&c[..2], &obj, f).unwrap();
        assert_eq!(q.lift, 0.0);
    }

    /// `n` random contacts on the sphere or on the faces of a box, thumb-like ones opposite the
    /// others (as the DLR hand closes), with the object's mass properties.
    fn random_grasp(rng: &mut shapegrasp_geometry::rng::Rng, n: usize, on_box: bool) -> Vec<Contact> {
        use rand::RngExt;
        let half = Vec3::new(0.04, 0.025, 0.06);
        (0..n)
            .map(|k| {
                let side = if k % 3 == 0 { -1.0 } else { 1.0 };
                let d = Vec3::new(
                    side * rng.random_range(0.3..1.0f32),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                )
                .normalize();
                if !on_box {
                    return Contact { point: R * d, normal: d };
                }
                let axis = if d.x.abs() > 0.6 {
                    0
                } else if d.y.abs() > d.z.abs() {
                    1
                } else {
                    2
                };
                let mut normal = Vec3::ZERO;
                normal[axis] = d[axis].signum();
                let mut p = d * half;
                p[axis] = normal[axis] * half[axis];
                Contact { point: p, normal }
            })
            .collect()
    }

    #[test]
    fn fast_planes_match_the_gram_schmidt_reference() {
        // The O(D) facet planes of the cone step (hull.rs, `cone_plane`) against the reference
        // path that builds every plane by Gram-Schmidt: same epsilon and volume to 1e-9 relative
        // on grasps like the ones verification scores (6-13 contacts, 48-104 wrenches).
        let sphere = sphere();
        let cube = MassProperties::of_mesh(&primitives::cuboid(Vec3::new(0.08, 0.05, 0.12)), "box").unwrap();
        let mut rng = shapegrasp_geometry::rng::seeded(77);
        let (mut fast, mut slow) = (HullBuilder::new(), HullBuilder::reference());
        let mut closures = 0;
        for trial in 0..16 {
            let on_box = trial % 2 == 1;
            let c = random_grasp(&mut rng, 6 + trial % 8, on_box);
            let w = wrenches(&c, if on_box { &cube } else { &sphere }, Friction::default());
            let a = wrench_space_quality(&mut fast, &w).unwrap();
            let b = wrench_space_quality(&mut slow, &w).unwrap();
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs());
            assert!(
                close(a.epsilon, b.epsilon) && close(a.volume, b.volume),
                "trial {trial}: {a:?} vs {b:?}"
            );
            assert!(b.volume > 0.0, "trial {trial}: flat");
            closures += a.force_closure() as usize;
        }
        assert!(closures >= 6, "only {closures} grasps in closure: the test checks too little");
        // The comparison is not vacuous: nearly all planes took the fast path.
        assert!(slow.fast_planes == 0 && slow.slow_planes > 0);
        assert!(
            fast.fast_planes > 20 * fast.slow_planes,
            "{} fast, {} slow",
            fast.fast_planes,
            fast.slow_planes
        );
    }

    #[test]
    fn bad_inputs_are_errors() {
        let obj = sphere();
        let bad = [Contact { point: Vec3::X, normal: Vec3::ZERO }];
        assert!(grasp_quality(&bad, &obj, Friction::default()).is_err());
        let nan = [Contact { point: Vec3::new(f32::NAN, 0.0, 0.0), normal: Vec3::X }];
        assert!(grasp_quality(&nan, &obj, Friction::default()).is_err());
        assert!(grasp_quality(&[], &obj, Friction { mu: -1.0, edges: 8 }).is_err());
        assert!(grasp_quality(&[], &obj, Friction { mu: 0.5, edges: 2 }).is_err());
        assert_eq!(grasp_quality(&[], &obj, Friction::default()).unwrap().epsilon, 0.0);
    }
}
