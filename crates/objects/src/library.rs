//! The procedural object families: category, random parameters at real sizes, and the shape.
//!
//! Each [`Category`] is a parametric family sampled by [`sample`]: `(category, seed)` always gives
//! the same [`ObjectSpec`], which holds the family's parameters (for the index file) and the
//! shape as a signed distance function ([`Sdf`]). Objects stand in their natural resting pose,
//! z up (the mesher then puts the base on z = 0 and centres x-y).
//!
//! Sizes: the longest side of every object lies in [2 cm, 30 cm] (a test checks it over many
//! seeds); walls, handles and blades are at least [`wall_min`] thick so that the mesher's grid
//! (see [`crate::mesh::MeshOptions`]) resolves them with three voxels or more.

use std::collections::BTreeMap;
use std::f32::consts::PI;

use rand::RngExt;
use serde::{Deserialize, Serialize};
use shapegrasp_geometry::math::{Mat4, Vec2, Vec3};
use shapegrasp_geometry::rng::{self, Rng};

use crate::sdf::{Sdf, revolve_volume};

/// The object families.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Category {
    /// A box with rounded edges.
    Box,
    /// A cylinder / can with bevelled rims.
    Can,
    /// A bottle: revolved random spline body, shoulder, neck and cap.
    Bottle,
    /// A bowl: revolved curved shell on a flat foot.
    Bowl,
    /// A mug: cylindrical shell with a ring handle (smooth union).
    Mug,
    /// A cup or glass: tapered shell with a base.
    Cup,
    /// A plate: wide, shallow revolved shell.
    Plate,
    /// A sphere or ellipsoid.
    Ellipsoid,
    /// A solid cone / frustum, or a hollow funnel with a spout.
    Cone,
    /// A torus (ring).
    Torus,
    /// A bent, tapered capsule (banana-like).
    Banana,
    /// A tool-like composite: hammer, spatula or drill (handle + head, smooth unions).
    Tool,
    /// A superquadric (boxy to pinched shapes).
    Superquadric,
    /// A thin-walled open container of any aspect ratio: a short stacking cup, or a pitcher
    /// with a bulged body and a handle (added 2026-12-24; not in [`Category::V1`]).
    Vessel,
    /// A fruit: pear (two lobes), strawberry (pointed), lemon (pointed ends) or apple (dimpled).
    Fruit,
    /// A thin box (8-40 mm by 5-25 cm): food boxes and boards, which lie flat at rest.
    Slab,
    /// A lid: a shallow domed shell open underneath, with a knob on top.
    Lid,
}

impl Category {
    /// The 13 families of the library before 2026-12-24 (`--categories v1`): the datasets and
    /// object sets made before then cycle through these, and are made again with them.
    pub const V1: [Category; 13] = [
        Self::Box,
        Self::Can,
        Self::Bottle,
        Self::Bowl,
        Self::Mug,
        Self::Cup,
        Self::Plate,
        Self::Ellipsoid,
        Self::Cone,
        Self::Torus,
        Self::Banana,
        Self::Tool,
        Self::Superquadric,
    ];

    /// Every category, in a fixed order: [`Self::V1`], then the families added since
    /// (procedural object `i` of a run is of `families[i % families.len()]`, so the order is
    /// part of every dataset's recipe).
    pub const ALL: [Category; 17] = {
        let added = [Self::Vessel, Self::Fruit, Self::Slab, Self::Lid];
        let mut all = [Self::Box; 17];
        let mut i = 0;
        while i < all.len() {
            all[i] = if i < Self::V1.len() { Self::V1[i] } else { added[i - Self::V1.len()] };
            i += 1;
        }
        all
    };

    /// The category's name (as in file names and the index).
    pub fn name(self) -> &'static str {
        match self {
            Self::Box => "box",
            Self::Can => "can",
            Self::Bottle => "bottle",
            Self::Bowl => "bowl",
            Self::Mug => "mug",
            Self::Cup => "cup",
            Self::Plate => "plate",
            Self::Ellipsoid => "ellipsoid",
            Self::Cone => "cone",
            Self::Torus => "torus",
            Self::Banana => "banana",
            Self::Tool => "tool",
            Self::Superquadric => "superquadric",
            Self::Vessel => "vessel",
            Self::Fruit => "fruit",
            Self::Slab => "slab",
            Self::Lid => "lid",
        }
    }

    /// The category with this name, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }
}

impl std::fmt::Display for Category {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One sampled object: its family, parameters and shape.
#[derive(Clone, Debug)]
pub struct ObjectSpec {
    /// The family.
    pub category: Category,
    /// The variant within the family (e.g. "hammer", "funnel", "sphere"); the category name when
    /// the family has one form.
    pub variant: &'static str,
    /// The seed it was sampled with.
    pub seed: u64,
    /// The sampled parameters (metres, radians or unitless exponents), by name.
    pub params: BTreeMap<String, f64>,
    /// The shape (metres, z up).
    pub sdf: Sdf,
    /// The thinnest feature (wall, blade, tube) in metres: the mesher needs voxels well below it.
    pub min_feature: f32,
    /// The enclosed volume in closed form (m^3), for the families that have one.
    pub exact_volume: Option<f64>,
}

/// The smallest wall, blade or tube thickness (m) used for an object whose longest side is
/// `longest` (m): 2 mm, or three voxels of the finest grid the mesher uses at that size.
pub fn wall_min(longest: f32) -> f32 {
    (3.0 * longest / crate::mesh::MAX_CELLS as f32).max(0.002)
}

/// The seed of object `index` of a run with seed `run_seed` (a SplitMix64 mix, so neighbouring
/// indices and seeds give unrelated objects).
pub fn object_seed(run_seed: u64, index: u64) -> u64 {
    splitmix(run_seed ^ splitmix(index.wrapping_add(0x5851_f42d_4c95_7f2d)))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Samples an object of `category` with `seed` (deterministic).
pub fn sample(category: Category, seed: u64) -> ObjectSpec {
    let mut s = Sampler { rng: rng::seeded(seed ^ (category as u64) << 56), params: BTreeMap::new() };
    let (variant, sdf, min_feature, exact_volume) = match category {
        Category::Box => s.rbox(),
        Category::Can => s.can(),
        Category::Bottle => s.bottle(),
        Category::Bowl => s.bowl(),
        Category::Mug => s.mug(),
        Category::Cup => s.cup(),
        Category::Plate => s.plate(),
        Category::Ellipsoid => s.ellipsoid(),
        Category::Cone => s.cone(),
        Category::Torus => s.torus(),
        Category::Banana => s.banana(),
        Category::Tool => s.tool(),
        Category::Superquadric => s.superquadric(),
        Category::Vessel => s.vessel(),
        Category::Fruit => s.fruit(),
        Category::Slab => s.slab(),
        Category::Lid => s.lid(),
    };
    ObjectSpec { category, variant, seed, params: s.params, sdf, min_feature, exact_volume }
}

type Built = (&'static str, Sdf, f32, Option<f64>);

struct Sampler {
    rng: Rng,
    params: BTreeMap<String, f64>,
}

/// A closed (r, z) profile for a revolved solid, from a list of outline points (duplicates of
/// consecutive points removed).
fn profile(points: Vec<Vec2>) -> Vec<Vec2> {
    let mut out: Vec<Vec2> = Vec::with_capacity(points.len());
    for p in points {
        if out.last().is_none_or(|q| (*q - p).length() > 1e-7) {
            out.push(p);
        }
    }
    if out.len() > 1 && (out[0] - out[out.len() - 1]).length() <= 1e-7 {
        out.pop();
    }
    out
}

/// A revolved shell: outer wall `r_out(z)` for z in [0, h], inner wall `r_in(z)` for z in
/// [base, h], open at the top (flat rim), closed by a base of thickness `base`.
fn shell_profile(
    r_out: impl Fn(f32) -> f32,
    r_in: impl Fn(f32) -> f32,
    h: f32,
    base: f32,
    n: usize,
) -> Vec<Vec2> {
    let mut pts = vec![Vec2::new(0.0, 0.0)];
    for i in 0..=n {
        let z = h * i as f32 / n as f32;
        pts.push(Vec2::new(r_out(z), z));
    }
    for i in (0..=n).rev() {
        let z = base + (h - base) * i as f32 / n as f32;
        pts.push(Vec2::new(r_in(z), z));
    }
    pts.push(Vec2::new(0.0, base));
    profile(pts)
}

/// The volume of a box of sides `size` with edges rounded by `r` (the box shrunk by `r`, swept by
/// a ball of radius `r`).
fn round_box_volume(size: Vec3, r: f32) -> f64 {
    let [a, b, c] = (size - Vec3::splat(2.0 * r)).to_array().map(|x| x as f64);
    let rr = r as f64;
    let pi = std::f64::consts::PI;
    a * b * c + 2.0 * rr * (a * b + b * c + c * a) + pi * rr * rr * (a + b + c) + 4.0 / 3.0 * pi * rr.powi(3)
}

/// A solid of revolution of height `h` with radius `radius(z / h)` (zero at both ends), its
/// axis points `d_base` above the bottom and `d_top` below the top (dimples).
fn revolved_fruit(
    variant: &'static str,
    h: f32,
    d_base: f32,
    d_top: f32,
    radius: impl Fn(f32) -> f32,
) -> Built {
    let n = 48;
    let mut pts = vec![Vec2::new(0.0, d_base)];
    let mut widest = 0.0f32;
    for i in 1..n {
        let s = i as f32 / n as f32;
        let r = radius(s);
        widest = widest.max(r);
        pts.push(Vec2::new(r, h * s));
    }
    pts.push(Vec2::new(0.0, h - d_top));
    let (sdf, v) = revolve(profile(pts));
    (variant, sdf, (2.0 * widest).min(h), Some(v))
}

fn revolve(profile: Vec<Vec2>) -> (Sdf, f64) {
    let v = revolve_volume(&profile);
    (Sdf::Revolve { profile }, v)
}

impl Sampler {
    fn u(&mut self, name: &str, lo: f32, hi: f32) -> f32 {
        let v = if hi > lo { self.rng.random_range(lo..hi) } else { lo };
        self.params.insert(name.to_string(), v as f64);
        v
    }

    /// Log-uniform in [lo, hi] (small sizes as likely as large ones, relatively).
    fn lu(&mut self, name: &str, lo: f32, hi: f32) -> f32 {
        let v = (self.rng.random_range(lo.ln()..hi.ln())).exp();
        self.params.insert(name.to_string(), v as f64);
        v
    }

    fn set(&mut self, name: &str, v: f32) -> f32 {
        self.params.insert(name.to_string(), v as f64);
        v
    }

    fn rbox(&mut self) -> Built {
        let size = Vec3::new(
            self.lu("size_x", 0.02, 0.28),
            self.lu("size_y", 0.02, 0.28),
            self.lu("size_z", 0.02, 0.25),
        );
        let r = self.u("rounding", 0.0005, (0.2 * size.min_element()).min(0.006));
        (
            "box",
            Sdf::RoundBox { half: 0.5 * size, radius: r },
            size.min_element(),
            Some(round_box_volume(size, r)),
        )
    }

    fn can(&mut self) -> Built {
        let r = self.u("radius", 0.015, 0.06);
        let h = self.u("height", 0.03, 0.25);
        let b = self.u("bevel", 0.001, (0.004f32).min(0.2 * r).min(0.2 * h));
        let (sdf, v) = revolve(profile(vec![
            Vec2::new(0.0, 0.0),
            Vec2::new(r - b, 0.0),
            Vec2::new(r, b),
            Vec2::new(r, h - b),
            Vec2::new(r - b, h),
            Vec2::new(0.0, h),
        ]));
        ("can", sdf, (2.0 * r).min(h), Some(v))
    }

    fn bottle(&mut self) -> Built {
        let r = self.u("body_radius", 0.02, 0.05);
        let h = self.u("height", 0.12, 0.3);
        let body = self.u("body_fraction", 0.45, 0.65) * h;
        let shoulder = self.u("shoulder_fraction", 0.12, 0.25) * h;
        let rn = (self.rng.random_range(0.25f32..0.45) * r).max(0.008);
        self.set("neck_radius", rn);
        let rc = self.u("cap_radius", 1.05 * rn, 1.25 * rn);
        let hc = self.u("cap_height", 0.012, 0.025);
        let bevel = 0.2 * rc.min(0.01);
        // Random spline body: Catmull-Rom through radii at evenly spaced heights.
        let n_ctrl = 5;
        let ctrl: Vec<f32> = (0..n_ctrl)
            .map(|i| {
                let w = if i == 0 || i == n_ctrl - 1 { 0.0 } else { self.rng.random_range(-0.08f32..0.08) };
                self.set(&format!("body_wiggle_{i}"), w);
                r * (1.0 + w)
            })
            .collect();
        let catmull = |t: f32| -> f32 {
            let x = t * (n_ctrl - 1) as f32;
            let i = (x.floor() as usize).min(n_ctrl - 2);
            let u = x - i as f32;
            let p = |k: isize| ctrl[(i as isize + k).clamp(0, n_ctrl as isize - 1) as usize];
            let (p0, p1, p2, p3) = (p(-1), p(0), p(1), p(2));
            0.5 * ((2.0 * p1)
                + (-p0 + p2) * u
                + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u * u
                + (-p0 + 3.0 * p1 - 3.0 * p2 + p3) * u * u * u)
        };
        let base_bevel = 0.1 * r;
        let mut pts = vec![Vec2::new(0.0, 0.0), Vec2::new(r - base_bevel, 0.0)];
        for i in 0..=24 {
            let z = base_bevel + (body - base_bevel) * i as f32 / 24.0;
            pts.push(Vec2::new(catmull(i as f32 / 24.0), z));
        }
        for i in 1..=16 {
            let s = i as f32 / 16.0;
            let z = body + shoulder * s;
            pts.push(Vec2::new(rn + (r - rn) * 0.5 * (1.0 + (PI * s).cos()), z));
        }
        let neck_top = h - hc;
        pts.push(Vec2::new(rn, neck_top));
        pts.push(Vec2::new(rc, neck_top));
        pts.push(Vec2::new(rc, h - bevel));
        pts.push(Vec2::new(rc - bevel, h));
        pts.push(Vec2::new(0.0, h));
        let (sdf, v) = revolve(profile(pts));
        ("bottle", sdf, 2.0 * rn, Some(v))
    }

    /// A curved shell: outer wall `rb + (rt - rb) * (z / h)^p`; the inner wall is the outer one
    /// moved in by `t` and up by `tb`, so the wall is at least `min(t, tb)` thick everywhere (the
    /// shift projected on the wall's normal, `t cos a + tb sin a`, is never less).
    fn curved_shell(&mut self, rt: f32, rb: f32, h: f32, p: f32, t: f32, tb: f32) -> (Sdf, f64) {
        let out = move |z: f32| rb + (rt - rb) * (z / h).clamp(0.0, 1.0).powf(p);
        revolve(shell_profile(out, move |z| out(z - tb) - t, h, tb, 32))
    }

    fn bowl(&mut self) -> Built {
        let rt = self.u("top_radius", 0.05, 0.13);
        let h = self.u("height", 0.35 * rt, 0.6 * rt).max(0.03);
        self.set("height", h);
        let rb = self.u("base_radius", 0.35 * rt, 0.6 * rt);
        let p = self.u("curvature_exponent", 0.45, 0.8);
        let wm = wall_min(2.0 * rt);
        let t = self.u("wall", wm, 1.5 * wm);
        let tb = self.u("base_thickness", t, 2.0 * t);
        let (sdf, v) = self.curved_shell(rt, rb, h, p, t, tb);
        ("bowl", sdf, t.min(tb), Some(v))
    }

    fn plate(&mut self) -> Built {
        let rt = self.u("radius", 0.06, 0.14);
        let h = self.u("height", 0.012, 0.03);
        let rb = self.u("base_radius", 0.4 * rt, 0.65 * rt);
        let p = self.u("curvature_exponent", 0.6, 1.5);
        let wm = wall_min(2.0 * rt);
        let t = self.u("wall", wm, 1.3 * wm);
        let tb = self.u("base_thickness", t, 1.3 * t).min(0.5 * h);
        self.set("base_thickness", tb);
        let (sdf, v) = self.curved_shell(rt, rb, h, p, t, tb);
        ("plate", sdf, t.min(tb), Some(v))
    }

    fn cup(&mut self) -> Built {
        let rb = self.u("base_radius", 0.022, 0.04);
        let rt = self.u("top_radius", rb, 1.45 * rb);
        let h = self.u("height", 0.06, 0.16);
        let wm = wall_min(h.max(2.0 * rt));
        let t = self.u("wall", wm, 1.6 * wm);
        let tb = self.u("base_thickness", t, 4.0 * t);
        let out = move |z: f32| rb + (rt - rb) * z / h;
        let (sdf, v) = revolve(shell_profile(out, move |z| out(z) - t, h, tb, 1));
        ("cup", sdf, t, Some(v))
    }

    fn mug(&mut self) -> Built {
        let r = self.u("radius", 0.03, 0.05);
        let h = self.u("height", 0.07, 0.12);
        let wm = wall_min(h.max(2.0 * r + 0.06));
        let t = self.u("wall", wm, 1.5 * wm);
        let tb = self.u("base_thickness", t, 2.0 * t);
        let body = Sdf::Revolve { profile: shell_profile(|_| r, |_| r - t, h, tb, 1) };
        // Handle: a torus tube in the x-z plane centred on the wall, cut inside the wall so that it
        // never reaches the cavity. The cut face lies inside the wall where rh^2 < r t - t^2 / 4.
        let rh_max = 0.9 * (r * t - 0.25 * t * t).sqrt();
        let rh = self.u("handle_tube_radius", wm.min(rh_max), rh_max.min(0.008).max(wm));
        let ring_max = 0.45 * h - rh;
        let ring = self.u("handle_ring_radius", 0.6 * ring_max, ring_max);
        let zc = self.u("handle_height", tb + ring + rh, h - ring - rh - 0.002);
        let torus = Sdf::placed(
            Sdf::Torus { major: ring, minor: rh },
            Mat4::from_translation(Vec3::new(r, 0.0, zc)) * Mat4::from_rotation_x(0.5 * PI),
        );
        let handle =
            Sdf::Intersection(vec![torus, Sdf::HalfSpace { normal: Vec3::NEG_X, offset: -(r - 0.5 * t) }]);
        ("mug", Sdf::smooth_union(body, handle, 0.5 * t), t.min(2.0 * rh), None)
    }

    fn ellipsoid(&mut self) -> Built {
        let sphere = self.rng.random_bool(0.25);
        let radii = if sphere {
            Vec3::splat(self.lu("radius", 0.012, 0.12))
        } else {
            Vec3::new(
                self.lu("radius_x", 0.012, 0.12),
                self.lu("radius_y", 0.012, 0.12),
                self.lu("radius_z", 0.012, 0.1),
            )
        };
        let v = 4.0 / 3.0 * std::f64::consts::PI * radii.x as f64 * radii.y as f64 * radii.z as f64;
        let sdf = if sphere { Sdf::Sphere { radius: radii.x } } else { Sdf::Ellipsoid { radii } };
        (if sphere { "sphere" } else { "ellipsoid" }, sdf, 2.0 * radii.min_element(), Some(v))
    }

    fn cone(&mut self) -> Built {
        if self.rng.random_bool(0.5) {
            let r = self.u("base_radius", 0.02, 0.08);
            let h = self.u("height", 0.03, 0.2);
            let rt = self.u("top_radius", 0.0, 0.3 * r);
            let (sdf, v) = revolve(profile(vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(r, 0.0),
                Vec2::new(rt, h),
                Vec2::new(0.0, h),
            ]));
            ("cone", sdf, (2.0 * r).min(h), Some(v))
        } else {
            // Funnel: spout tube, then a cone widening to the rim; open at both ends (genus 1).
            let r = self.u("rim_radius", 0.04, 0.09);
            let h = self.u("cone_height", 0.6 * r, 1.3 * r);
            let wm = wall_min((2.0 * r).max(h + 0.08));
            let tp = self.u("wall", wm, 1.5 * wm);
            let rs0 = self.u("spout_inner_radius", 0.005, 0.012);
            // The inner cone is the outer one moved in by t horizontally; t is chosen so that the
            // wall measured across the cone is tp (with margin: rs0 < rs).
            let t = tp * (h * h + (r - rs0) * (r - rs0)).sqrt() / h;
            let rs = rs0 + t;
            let hs = self.u("spout_length", 0.02, 0.08);
            let (sdf, v) = revolve(profile(vec![
                Vec2::new(rs0, 0.0),
                Vec2::new(rs, 0.0),
                Vec2::new(rs, hs),
                Vec2::new(r, hs + h),
                Vec2::new(r - t, hs + h),
                Vec2::new(rs0, hs),
            ]));
            ("funnel", sdf, tp, Some(v))
        }
    }

    fn torus(&mut self) -> Built {
        let major = self.u("major_radius", 0.02, 0.1);
        let minor = self.u("minor_radius", (0.2 * major).max(0.005), 0.45 * major);
        let v = 2.0 * std::f64::consts::PI.powi(2) * major as f64 * (minor as f64).powi(2);
        ("torus", Sdf::Torus { major, minor }, 2.0 * minor, Some(v))
    }

    fn banana(&mut self) -> Built {
        let radius = self.u("radius", 0.012, 0.025);
        let bend = self.u("bend_radius", 0.06, 0.2);
        let half_angle = self.u("half_angle", 0.35, 0.9).min(0.135 / bend);
        self.set("half_angle", half_angle);
        let taper =
            if self.rng.random_bool(0.2) { self.set("taper", 0.0) } else { self.u("taper", 0.0, 0.5) };
        let v = (taper == 0.0).then(|| {
            let r = radius as f64;
            std::f64::consts::PI * r * r * (2.0 * bend * half_angle) as f64
                + 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
        });
        // Turned over so that it lies on its convex side, like a banana on a table.
        let sdf = Sdf::placed(Sdf::Arc { bend, half_angle, radius, taper }, Mat4::from_rotation_x(PI));
        ("banana", sdf, 2.0 * radius * (1.0 - taper), v)
    }

    fn tool(&mut self) -> Built {
        match self.rng.random_range(0..3u32) {
            0 => {
                let len = self.u("handle_length", 0.18, 0.26);
                let rh = self.u("handle_radius", 0.01, 0.016);
                let head = Vec3::new(
                    self.u("head_half_x", 0.012, 0.02),
                    self.u("head_half_y", 0.04, 0.07),
                    self.u("head_half_z", 0.012, 0.02),
                );
                let handle = Sdf::Capsule { a: Vec3::ZERO, b: Vec3::new(len, 0.0, 0.0), radius: rh };
                let head_sdf = Sdf::translated(
                    Sdf::RoundBox { half: head, radius: 0.004 },
                    Vec3::new(len - 0.5 * head.x, 0.0, 0.0),
                );
                ("hammer", Sdf::smooth_union(handle, head_sdf, 0.006), 2.0 * rh.min(head.x), None)
            }
            1 => {
                let len = self.u("handle_length", 0.12, 0.17);
                let rh = self.u("handle_radius", 0.008, 0.013);
                let blade =
                    Vec3::new(self.u("blade_half_x", 0.03, 0.05), self.u("blade_half_y", 0.025, 0.045), 0.0);
                let wm = wall_min(len + 2.0 * blade.x + rh);
                let thick = self.u("blade_thickness", wm, 1.4 * wm);
                let blade = Vec3::new(blade.x, blade.y, 0.5 * thick);
                let handle = Sdf::Capsule { a: Vec3::ZERO, b: Vec3::new(len, 0.0, 0.0), radius: rh };
                let blade_sdf = Sdf::translated(
                    Sdf::RoundBox { half: blade, radius: 0.45 * thick },
                    Vec3::new(len + blade.x - 0.5 * rh, 0.0, 0.0),
                );
                ("spatula", Sdf::smooth_union(handle, blade_sdf, 0.01), thick, None)
            }
            _ => {
                let body = Vec3::new(
                    self.u("body_half_x", 0.07, 0.1),
                    self.u("body_half_y", 0.025, 0.035),
                    self.u("body_half_z", 0.03, 0.045),
                );
                let chuck_len = self.u("chuck_length", 0.03, 0.05);
                let chuck_r = self.u("chuck_radius", 0.01, 0.016);
                let grip_len = self.u("grip_length", 0.08, 0.12);
                let grip_r = self.u("grip_radius", 0.016, 0.022);
                let bat = Vec3::new(
                    self.u("battery_half_x", 0.04, 0.055),
                    self.u("battery_half_y", 0.03, 0.04),
                    self.u("battery_half_z", 0.015, 0.025),
                );
                let body_sdf = Sdf::RoundBox { half: body, radius: 0.012 };
                let chuck = Sdf::Capsule {
                    a: Vec3::new(body.x - 0.01, 0.0, 0.2 * body.z),
                    b: Vec3::new(body.x + chuck_len, 0.0, 0.2 * body.z),
                    radius: chuck_r,
                };
                let grip_top = Vec3::new(-0.3 * body.x, 0.0, 0.0);
                let grip_bottom = Vec3::new(-0.45 * body.x, 0.0, -body.z - grip_len);
                let grip = Sdf::Capsule { a: grip_top, b: grip_bottom, radius: grip_r };
                let battery = Sdf::translated(
                    Sdf::RoundBox { half: bat, radius: 0.008 },
                    grip_bottom - Vec3::new(0.0, 0.0, 0.5 * bat.z),
                );
                let sdf = Sdf::smooth_union(
                    Sdf::smooth_union(Sdf::smooth_union(body_sdf, chuck, 0.006), grip, 0.012),
                    battery,
                    0.01,
                );
                ("drill", sdf, 2.0 * chuck_r.min(bat.z), None)
            }
        }
    }

    fn vessel(&mut self) -> Built {
        if self.rng.random_bool(0.5) {
            // A short, wide cup or beaker: the thin-walled shape the cup family (6-16 cm tall)
            // does not make.
            let rb = self.u("base_radius", 0.02, 0.05);
            let rt = self.u("top_radius", 1.05 * rb, 1.35 * rb);
            let h = self.u("height", 0.6 * rt, 1.6 * rt).max(0.025);
            self.set("height", h);
            let wm = wall_min(h.max(2.0 * rt));
            let t = self.u("wall", wm, 1.3 * wm);
            let tb = self.u("base_thickness", t, 2.0 * t);
            let out = move |z: f32| rb + (rt - rb) * z / h;
            let (sdf, v) = revolve(shell_profile(out, move |z| out(z) - t, h, tb, 1));
            // The wall moved in horizontally by t is t cos(slope) thick across.
            let across = t / (1.0 + ((rt - rb) / h).powi(2)).sqrt();
            ("stacking_cup", sdf, across.min(tb), Some(v))
        } else {
            self.pitcher()
        }
    }

    /// A pitcher: a belly widening from the base and narrowing to a straight upper wall, which
    /// carries a ring handle (on a straight wall, so that the handle's cut ends lie inside the
    /// wall as the mug's do).
    fn pitcher(&mut self) -> Built {
        let h = self.u("height", 0.14, 0.24);
        let ru = self.u("upper_radius", 0.035, 0.06);
        let rm = self.u("belly_radius", 1.05 * ru, 1.3 * ru);
        let rb = self.u("base_radius", 0.75 * rm, 0.95 * rm);
        let zm = self.u("belly_height", 0.2 * h, 0.3 * h);
        let za = self.u("straight_from", 0.45 * h, 0.55 * h);
        // Cosine steps between the control radii: smooth, and never past them.
        let out = move |z: f32| -> f32 {
            let step = |a: f32, b: f32, s: f32| a + (b - a) * 0.5 * (1.0 - (PI * s.clamp(0.0, 1.0)).cos());
            if z <= zm {
                step(rb, rm, z / zm)
            } else if z <= za {
                step(rm, ru, (z - zm) / (za - zm))
            } else {
                ru
            }
        };
        let wm = wall_min(h.max(2.0 * rm + 0.06));
        let t = self.u("wall", wm, 1.4 * wm);
        let tb = self.u("base_thickness", t, 2.0 * t);
        // Steepest slope of the outer wall (numerically: the inner wall is moved in horizontally).
        let slope = (0..256)
            .map(|i| {
                let (z0, z1) = (h * i as f32 / 256.0, h * (i + 1) as f32 / 256.0);
                ((out(z1) - out(z0)) / (z1 - z0)).abs()
            })
            .fold(0.0f32, f32::max);
        let body = Sdf::Revolve { profile: shell_profile(out, move |z| out(z) - t, h, tb, 48) };
        let rh_max = 0.9 * (ru * t - 0.25 * t * t).sqrt();
        let rh = self.u("handle_tube_radius", wm.min(rh_max), rh_max.min(0.009).max(wm));
        let span = h - za;
        let ring_max = 0.45 * span - rh;
        let ring = self.u("handle_ring_radius", 0.6 * ring_max, ring_max);
        let zc = self.u("handle_height", za + ring + rh + 0.002, h - ring - rh - 0.004);
        let torus = Sdf::placed(
            Sdf::Torus { major: ring, minor: rh },
            Mat4::from_translation(Vec3::new(ru, 0.0, zc)) * Mat4::from_rotation_x(0.5 * PI),
        );
        let handle =
            Sdf::Intersection(vec![torus, Sdf::HalfSpace { normal: Vec3::NEG_X, offset: -(ru - 0.5 * t) }]);
        let across = t / (1.0 + slope * slope).sqrt();
        ("pitcher", Sdf::smooth_union(body, handle, 0.5 * t), across.min(2.0 * rh).min(tb), None)
    }

    fn fruit(&mut self) -> Built {
        match self.rng.random_range(0..4u32) {
            0 => {
                // Pear: a large lower lobe and a smaller upper one, smoothly joined.
                let r1 = self.u("lower_radius", 0.025, 0.04);
                let r2 = self.u("upper_radius", 0.55 * r1, 0.75 * r1);
                let d = self.u("lobe_distance", 1.0 * r1, 1.4 * r1);
                let lower = Sdf::translated(Sdf::Sphere { radius: r1 }, Vec3::new(0.0, 0.0, r1));
                let upper = Sdf::translated(Sdf::Sphere { radius: r2 }, Vec3::new(0.0, 0.0, r1 + d));
                ("pear", Sdf::smooth_union(lower, upper, 0.6 * r2), 2.0 * r2, None)
            }
            1 => {
                // Strawberry: pointed below, round above.
                let h = self.u("height", 0.03, 0.055);
                let r = self.u("radius", 0.4 * h, 0.55 * h);
                let p = self.u("tip_exponent", 0.55, 0.8);
                revolved_fruit("strawberry", h, 0.0, 0.0, move |s| {
                    r * (0.5 * PI * s).sin().powf(p) * (1.0 - s.powi(6)).max(0.0).powf(0.35)
                })
            }
            2 => {
                // Lemon: pointed at both ends.
                let h = self.u("length", 0.06, 0.09);
                let r = self.u("radius", 0.33 * h, 0.42 * h);
                let p = self.u("end_exponent", 0.6, 0.8);
                revolved_fruit("lemon", h, 0.0, 0.0, move |s| r * (PI * s).sin().powf(p))
            }
            _ => {
                // Apple: round, with a dimple at the stem and at the base.
                let h = self.u("height", 0.05, 0.09);
                let r = self.u("radius", 0.5 * h, 0.6 * h);
                let d_base = self.u("base_dimple", 0.05 * h, 0.12 * h);
                let d_top = self.u("top_dimple", 0.08 * h, 0.15 * h);
                let p = self.u("roundness_exponent", 0.4, 0.55);
                revolved_fruit("apple", h, d_base, d_top, move |s| r * (PI * s).sin().powf(p))
            }
        }
    }

    fn slab(&mut self) -> Built {
        let t = self.lu("thickness", 0.008, 0.04);
        let a = self.u("length", 0.05, 0.25);
        let b = self.u("width", 0.05, a);
        let r = self.u("rounding", 0.0005, (0.2 * t).min(0.004));
        // Lying flat, or (one in three) standing on a long edge, as boxes are put on a table.
        let standing = self.rng.random_bool(1.0 / 3.0);
        self.set("standing", if standing { 1.0 } else { 0.0 });
        let size = if standing { Vec3::new(t, a, b) } else { Vec3::new(a, b, t) };
        ("slab", Sdf::RoundBox { half: 0.5 * size, radius: r }, t, Some(round_box_volume(size, r)))
    }

    fn lid(&mut self) -> Built {
        let rr = self.u("radius", 0.06, 0.14);
        let h = self.u("dome_height", 0.15 * rr, 0.3 * rr).max(0.012);
        self.set("dome_height", h);
        let p = self.u("dome_exponent", 0.5, 1.0);
        let wm = wall_min(2.0 * rr);
        let t = self.u("wall", wm, 1.4 * wm);
        let rk = self.u("knob_radius", 0.008, 0.016);
        let hk = self.u("knob_height", 0.012, 0.025);
        let dome = move |r: f32| h * (1.0 - (r / rr).powi(2)).max(0.0).powf(p);
        // The inner surface is the outer one moved in by t and down by t (at least t thick
        // across, as in `curved_shell`), cut by the rim's plane z = 0 at `r0`.
        let r0 = rr * (1.0 - (t / h).powf(1.0 / p)).max(0.0).sqrt() - t;
        let n = 40;
        let mut pts = vec![Vec2::new(0.0, h + hk), Vec2::new(rk, h + hk), Vec2::new(rk, dome(rk))];
        for i in 1..=n {
            // Denser towards the rim, where the dome is steep.
            let u = i as f32 / n as f32;
            let r = rk + (rr - rk) * (1.0 - (1.0 - u).powi(2));
            pts.push(Vec2::new(r, dome(r)));
        }
        pts.push(Vec2::new(r0, 0.0));
        for i in (0..n).rev() {
            let r = r0 * i as f32 / n as f32;
            pts.push(Vec2::new(r, (dome(r + t) - t).max(0.0)));
        }
        let (sdf, v) = revolve(profile(pts));
        ("lid", sdf, t.min(2.0 * rk), Some(v))
    }

    fn superquadric(&mut self) -> Built {
        let radii = Vec3::new(
            self.lu("radius_x", 0.015, 0.1),
            self.lu("radius_y", 0.015, 0.1),
            self.lu("radius_z", 0.015, 0.1),
        );
        let e1 = self.u("e1", 0.25, 1.6);
        let e2 = self.u("e2", 0.25, 1.6);
        ("superquadric", Sdf::Superquadric { radii, e1, e2 }, 2.0 * radii.min_element(), None)
    }
}
