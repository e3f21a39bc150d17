//! Collision of hand links against an object mesh and the table plane.
//!
//! Everything is in world coordinates (metres) unless said otherwise. A *gap* is a signed
//! distance: positive = separated by that much, negative = penetrating that deep (an estimate:
//! the deepest sampled point of the link's core inside the object, plus the proxy radius).
//!
//! Spheres and capsules are queried as point / segment distance minus radius: parry3d 0.31's
//! capsule-vs-trimesh distance is wrong at metre scale with centimetre shapes (see
//! `shared/notes/rust-stack.md`; regression test `parry_capsule_trimesh_metre_scale_bug`).

use parry3d::query::{self, ClosestPoints, PointQueryWithLocation};
use parry3d::shape::{Cuboid, TriMesh, TriMeshFlags};
use shapegrasp_geometry::math::{Mat3, Pose, Vec3};
use shapegrasp_geometry::mesh::Mesh;

use crate::error::{HandError, Result};
use crate::grid::{Bound, DistanceGrid};
use crate::model::{Hand, Shape};

/// An object to grasp: its mesh (object frame, metres, outward-oriented faces) with a BVH and
/// pseudo-normals for inside tests.
pub struct Object {
    trimesh: TriMesh,
    /// The same mesh in millimetres: parry3d's cuboid-vs-trimesh distance reads 0 for a true
    /// 2 mm gap at metre scale (like its capsule query), and is right at millimetre scale.
    trimesh_mm: TriMesh,
    oriented: bool,
    /// Centroid of the mesh vertices (object frame).
    pub center: Vec3,
    /// Largest distance from `center` to a vertex (object frame, metres).
    pub radius: f32,
    /// The conservative distance grid (broad phase); `None` for meshes whose inside is not
    /// well defined, which then use the exact queries only.
    grid: Option<DistanceGrid>,
}

impl Object {
    /// Builds the collision object. Fails for an empty mesh or non-finite vertices.
    ///
    /// Inside tests use parry's pseudo-normals when the mesh is manifold enough for them;
    /// otherwise they fall back to the sign of the closest face's normal.
    pub fn new(mesh: &Mesh) -> Result<Self> {
        if mesh.faces.is_empty() || mesh.vertices.is_empty() {
            return Err(HandError::invalid("object mesh", "has no faces"));
        }
        if let Some(i) = mesh.vertices.iter().position(|v| !v.is_finite()) {
            return Err(HandError::invalid("object mesh", format!("vertex {i} is not finite")));
        }
        let (trimesh, oriented) =
            match TriMesh::with_flags(mesh.vertices.clone(), mesh.faces.clone(), TriMeshFlags::ORIENTED) {
                Ok(t) if t.pseudo_normals().is_some() => (t, true),
                _ => (
                    TriMesh::with_flags(mesh.vertices.clone(), mesh.faces.clone(), TriMeshFlags::empty())
                        .map_err(|e| HandError::invalid("object mesh", format!("cannot build BVH: {e}")))?,
                    false,
                ),
            };
        let mm: Vec<Vec3> = mesh.vertices.iter().map(|v| *v * 1000.0).collect();
        let trimesh_mm = TriMesh::with_flags(mm, mesh.faces.clone(), TriMeshFlags::empty())
            .map_err(|e| HandError::invalid("object mesh", format!("cannot build BVH: {e}")))?;
        let center = mesh.vertices.iter().copied().sum::<Vec3>() / mesh.vertices.len() as f32;
        let radius = mesh.vertices.iter().map(|v| (*v - center).length()).fold(0.0, f32::max);
        let mut object = Self { trimesh, trimesh_mm, oriented, center, radius, grid: None };
        object.grid = DistanceGrid::build(mesh, |p, max| object.signed_distance_within(p, max).map(|r| r.0));
        Ok(object)
    }

    /// [`Object::new`] without the distance grid: every query exact (for tests and timings of
    /// the broad phase; results agree with the grid's up to the touch tolerance).
    pub fn new_exact(mesh: &Mesh) -> Result<Self> {
        let mut object = Self::new(mesh)?;
        object.grid = None;
        Ok(object)
    }

    /// The distance grid, if the mesh has one (see [`crate::grid`]).
    pub fn grid(&self) -> Option<&DistanceGrid> {
        self.grid.as_ref()
    }

    /// The parry3d mesh (object frame).
    pub fn trimesh(&self) -> &TriMesh {
        &self.trimesh
    }

    /// Signed distance of `p` (object frame): negative inside. Returns the closest surface point
    /// and the outward surface normal there.
    pub fn signed_distance(&self, p: Vec3) -> (f32, Vec3, Vec3) {
        self.signed_distance_within(p, f32::MAX).unwrap_or((f32::INFINITY, p, Vec3::Z))
    }

    /// [`Object::signed_distance`] when the surface is within `max_dist` of `p`, else `None`
    /// (a bounded BVH search: much faster for nearby points).
    pub fn signed_distance_within(&self, p: Vec3, max_dist: f32) -> Option<(f32, Vec3, Vec3)> {
        let (proj, (tri, _loc)) =
            self.trimesh.project_local_point_and_get_location_with_max_dist(p, false, max_dist)?;
        let t = self.trimesh.triangle(tri);
        let face_n = (t.b - t.a).cross(t.c - t.a).normalize_or(Vec3::Z);
        let v = p - proj.point;
        let d = v.length();
        let inside = if self.oriented { proj.is_inside } else { v.dot(face_n) < 0.0 };
        // The outward normal: along the offset when it is well defined (edges and vertices
        // included), else the face's.
        let n = if d > 1e-6 { if inside { -v / d } else { v / d } } else { face_n };
        Some((if inside { -d } else { d }, proj.point, n))
    }

    /// The unit normal of the mesh face closest to `p` when that face is within `max_dist`
    /// (object frame; `None` when nothing is, or the face is degenerate).
    pub fn face_normal_within(&self, p: Vec3, max_dist: f32) -> Option<Vec3> {
        let (_, (tri, _)) =
            self.trimesh.project_local_point_and_get_location_with_max_dist(p, false, max_dist)?;
        let t = self.trimesh.triangle(tri);
        let n = (t.b - t.a).cross(t.c - t.a).normalize_or_zero();
        (n != Vec3::ZERO).then_some(n)
    }

    /// Whether `p` (object frame) is inside the object (an unbounded search, but free outside
    /// the bounding box).
    pub fn contains(&self, p: Vec3) -> bool {
        let b = self.trimesh.local_aabb();
        if p.cmplt(b.mins).any() || p.cmpgt(b.maxs).any() {
            return false;
        }
        if let Some(inside) = self.grid.as_ref().and_then(|g| g.inside(p)) {
            return inside;
        }
        self.signed_distance(p).0 < 0.0
    }
}

/// What the hand collides with: an object (with its world pose) and optionally a table plane.
#[derive(Clone, Copy)]
pub struct Scene<'a> {
    /// The object.
    pub object: &'a Object,
    /// The object frame's pose in the world.
    pub object_pose: Pose,
    /// Height of the table plane `z = table_z` (world, z up), if there is one.
    pub table_z: Option<f32>,
}

impl<'a> Scene<'a> {
    /// An object at the world origin, no table.
    pub fn new(object: &'a Object) -> Self {
        Self { object, object_pose: Pose::IDENTITY, table_z: None }
    }

    /// The same scene with the object at `pose`.
    pub fn with_object_pose(mut self, pose: Pose) -> Self {
        self.object_pose = pose;
        self
    }

    /// The same scene with a table at height `z`.
    pub fn with_table(mut self, z: f32) -> Self {
        self.table_z = Some(z);
        self
    }
}

/// The closest approach of a link (or one proxy) to the object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// Signed gap in metres (negative = penetration depth estimate).
    pub gap: f32,
    /// Closest point on the link's surface (world).
    pub on_link: Vec3,
    /// Closest point on the object's surface (world).
    pub on_object: Vec3,
    /// Outward object surface normal at `on_object` (world, unit).
    pub normal: Vec3,
}

/// Signed gap between one proxy placed at `link_pose` (world) and the object, or `None` when
/// the proxy is farther than `max_dist` from the object surface (a fast reject).
pub fn shape_object_proximity(
    shape: &Shape,
    link_pose: &Pose,
    scene: &Scene,
    max_dist: f32,
) -> Option<Proximity> {
    // Work in the object frame.
    let to_obj = scene.object_pose.inverse() * *link_pose;
    let obj = scene.object;
    let out = |gap: f32, on_link: Vec3, on_object: Vec3, normal: Vec3| Proximity {
        gap,
        on_link: scene.object_pose.transform_point(on_link),
        on_object: scene.object_pose.transform_point(on_object),
        normal: scene.object_pose.rotation * normal,
    };
    match *shape {
        Shape::Sphere { center, radius } => {
            let c = to_obj.transform_point(center);
            let (s, p, n) = match obj.signed_distance_within(c, max_dist + radius) {
                Some(r) => r,
                // Far from the surface: outside, or deep inside.
                None if obj.contains(c) => obj.signed_distance(c),
                None => return None,
            };
            if s - radius > max_dist {
                return None;
            }
            let dir = if s.abs() > 1e-7 { (c - p) / s } else { n };
            Some(out(s - radius, c - dir * radius, p, n))
        }
        Shape::Capsule { a, b, radius } => {
            let (a, b) = (to_obj.transform_point(a), to_obj.transform_point(b));
            let closest = crate::distance::segment_mesh_closest(&obj.trimesh, a, b, max_dist + radius);
            let res = match closest {
                None => ClosestPoints::Disjoint,
                Some((ps, po, _)) if (ps - po).length_squared() < 1e-14 => ClosestPoints::Intersecting,
                Some((ps, po, _)) => ClosestPoints::WithinMargin(ps, po),
            };
            match res {
                ClosestPoints::Disjoint => {
                    let mid = 0.5 * (a + b);
                    if !obj.contains(mid) {
                        return None;
                    }
                    let depth = deepest_on_segment(obj, a, b);
                    let (_, p, n) = obj.signed_distance(mid);
                    Some(out(-depth - radius, mid, p, n))
                }
                ClosestPoints::WithinMargin(ps, po) => {
                    // The segment does not cross the surface: it is wholly outside or inside.
                    let d0 = (ps - po).length();
                    let (s, p, n) = obj
                        .signed_distance_within(ps, d0 * 1.01 + 1e-5)
                        .unwrap_or_else(|| obj.signed_distance(ps));
                    if s >= 0.0 {
                        let d = (ps - po).length();
                        let dir = if d > 1e-7 { (ps - po) / d } else { n };
                        Some(out(d - radius, ps - dir * radius, po, dir_or(n, dir)))
                    } else {
                        let depth = deepest_on_segment(obj, a, b).max(-s);
                        Some(out(-depth - radius, ps, p, n))
                    }
                }
                ClosestPoints::Intersecting => {
                    // The core crosses the surface at `x`: the contact is on the crossed face
                    // (not at the surface point nearest the core's midpoint, which can lie on
                    // another face: a fingertip near a box's bottom edge got the bottom's normal).
                    let depth = deepest_on_segment(obj, a, b);
                    let (x, tri) = closest.map(|(ps, _, t)| (ps, t)).expect("intersecting");
                    let t = obj.trimesh.triangle(tri);
                    let n = (t.b - t.a).cross(t.c - t.a).normalize_or(Vec3::Z);
                    Some(out(-depth - radius, x, x, n))
                }
            }
        }
        Shape::Box { pose, half_extents } => {
            let bp = to_obj * pose;
            let cub = Cuboid::new(half_extents * 1000.0);
            let bp_mm = Pose::from_parts(bp.translation * 1000.0, bp.rotation);
            let res = if max_dist <= 0.0 {
                // Only penetrations are wanted: an intersection test (AABB overlaps and a
                // separating-axis test per triangle) is far cheaper than a distance query.
                if query::intersection_test(&bp_mm, &cub, &Pose::IDENTITY, &obj.trimesh_mm)
                    .is_ok_and(|i| i.intersecting)
                {
                    ClosestPoints::Intersecting
                } else {
                    ClosestPoints::Disjoint
                }
            } else if max_dist <= 5e-3 {
                // A small margin (contacts): reject with an intersection test of the box grown
                // by the margin, then one margin-bounded closest-points query.
                let grown = Cuboid::new((half_extents + Vec3::splat(max_dist)) * 1000.0);
                if query::intersection_test(&bp_mm, &grown, &Pose::IDENTITY, &obj.trimesh_mm)
                    .is_ok_and(|i| i.intersecting)
                {
                    query::closest_points(&bp_mm, &cub, &Pose::IDENTITY, &obj.trimesh_mm, max_dist * 1000.0)
                        .unwrap_or(ClosestPoints::Disjoint)
                } else {
                    ClosestPoints::Disjoint
                }
            } else {
                tight_closest_points(&bp_mm, &cub, &obj.trimesh_mm, max_dist * 1000.0)
            };
            let res = match res {
                ClosestPoints::WithinMargin(a, b) => ClosestPoints::WithinMargin(a * 1e-3, b * 1e-3),
                r => r,
            };
            match res {
                ClosestPoints::Disjoint => {
                    if !obj.contains(bp.translation) {
                        return None;
                    }
                    let depth = deepest_in_box(obj, &bp, half_extents);
                    let (_, p, n) = obj.signed_distance(bp.translation);
                    Some(out(-depth, bp.translation, p, n))
                }
                ClosestPoints::WithinMargin(pb, po) => {
                    let (s, _, n) = obj.signed_distance(bp.translation);
                    let d = (pb - po).length();
                    if s >= 0.0 || s.abs() < d {
                        let dir = if d > 1e-7 { (pb - po) / d } else { n };
                        Some(out(d, pb, po, dir))
                    } else {
                        // The whole box is inside the object.
                        let depth = deepest_in_box(obj, &bp, half_extents);
                        Some(out(-depth, pb, po, n))
                    }
                }
                ClosestPoints::Intersecting => {
                    let depth = deepest_in_box(obj, &bp, half_extents);
                    let (_, p, n) = obj.signed_distance(bp.translation);
                    Some(out(-depth.max(1e-6), bp.translation, p, n))
                }
            }
        }
    }
}

/// Closest points between a shape and a mesh within `max_dist`, in two passes: parry's
/// `distance` (a best-first BVH search that prunes well), then `closest_points` with a margin
/// just above that distance. A single `closest_points` call with a centimetre margin visits every
/// triangle within the margin and measured ~1 ms near a 5k-triangle sphere (used for boxes only;
/// segments go through [`crate::distance`]).
fn tight_closest_points(
    pose: &Pose,
    shape: &dyn parry3d::shape::Shape,
    mesh: &TriMesh,
    max_dist: f32,
) -> ClosestPoints {
    let Ok(d) = query::distance(pose, shape, &Pose::IDENTITY, mesh) else { return ClosestPoints::Disjoint };
    let d = d.distance;
    if d > max_dist {
        return ClosestPoints::Disjoint;
    }
    if d <= 0.0 {
        return ClosestPoints::Intersecting;
    }
    query::closest_points(pose, shape, &Pose::IDENTITY, mesh, d * 1.0001 + 1e-6)
        .unwrap_or(ClosestPoints::Disjoint)
}

fn dir_or(n: Vec3, dir: Vec3) -> Vec3 {
    if dir.is_finite() && dir.length_squared() > 0.5 { dir } else { n }
}

/// Depth of the deepest of 9 samples along the segment inside the object (0 when none is).
fn deepest_on_segment(obj: &Object, a: Vec3, b: Vec3) -> f32 {
    (0..=8)
        .map(|i| {
            let p = a.lerp(b, i as f32 / 8.0);
            if obj.contains(p) { -obj.signed_distance(p).0 } else { 0.0 }
        })
        .fold(0.0, f32::max)
}

/// Depth estimate of a box in the object: the deepest of its centre, corners and face centres.
fn deepest_in_box(obj: &Object, pose: &Pose, h: Vec3) -> f32 {
    let mut best = 0.0f32;
    for i in 0..27 {
        let s = Vec3::new((i % 3) as f32 - 1.0, ((i / 3) % 3) as f32 - 1.0, (i / 9) as f32 - 1.0);
        let p = pose.transform_point(s * h);
        if obj.contains(p) {
            best = best.max(-obj.signed_distance(p).0);
        }
    }
    best
}

/// Bounds the gap between one proxy placed at `link_pose` (world) and the object against `cut`
/// with the object's distance grid ([`DistanceGrid`]; refined towards `target`). Without a
/// grid: [`Bound::Unknown`].
pub fn shape_object_bound(shape: &Shape, link_pose: &Pose, scene: &Scene, cut: f32, target: f32) -> Bound {
    let Some(grid) = scene.object.grid.as_ref() else { return Bound::Unknown };
    let to_obj = scene.object_pose.inverse() * *link_pose;
    match *shape {
        Shape::Sphere { center, radius } => grid.ball_bound(to_obj.transform_point(center), radius, cut),
        Shape::Capsule { a, b, radius } => {
            grid.segment_bound(to_obj.transform_point(a), to_obj.transform_point(b), radius, cut, target)
        }
        Shape::Box { pose, half_extents } => grid.box_bound(&(to_obj * pose), half_extents, cut, target),
    }
}

/// Half length of the capsule pieces and half diagonal of the box pieces that
/// [`shape_object_gap`] measures exactly (metres).
const EXACT_PIECE: f32 = 4e-3;
const EXACT_BOX_PIECE: f32 = 3e-3;

/// The gap between one proxy placed at `link_pose` (world) and the object, with the distance
/// grid as broad phase ([`DistanceGrid::segment_gap`]): a lower bound that is exact, with the
/// closest points, whenever the gap is below `cut`; refined towards `target` elsewhere. With
/// `stop_below` it returns as soon as the gap is proven below `cut` (then an upper bound).
/// Without a grid: the exact [`shape_object_proximity`] within `max(cut, target)`.
pub fn shape_object_gap(
    shape: &Shape,
    link_pose: &Pose,
    scene: &Scene,
    cut: f32,
    target: f32,
    stop_below: bool,
) -> (f32, Option<Proximity>) {
    let obj = scene.object;
    let Some(grid) = obj.grid.as_ref() else {
        let reach = cut.max(target);
        return match shape_object_proximity(shape, link_pose, scene, reach) {
            Some(p) => (p.gap, Some(p)),
            None => (reach, None),
        };
    };
    let to_obj = scene.object_pose.inverse() * *link_pose;
    let world = |p: Proximity| Proximity {
        gap: p.gap,
        on_link: scene.object_pose.transform_point(p.on_link),
        on_object: scene.object_pose.transform_point(p.on_object),
        normal: scene.object_pose.rotation * p.normal,
    };
    let (gap, w) = match *shape {
        Shape::Sphere { .. } => {
            return match shape_object_proximity(shape, link_pose, scene, cut.max(target)) {
                Some(p) => (p.gap, Some(p)),
                None => (cut.max(target), None),
            };
        }
        Shape::Capsule { a, b, radius } => grid.segment_gap(
            to_obj.transform_point(a),
            to_obj.transform_point(b),
            radius,
            cut,
            target,
            EXACT_PIECE,
            stop_below,
            |p, q, limit| capsule_piece_gap(obj, p, q, radius, limit),
        ),
        Shape::Box { pose, half_extents } => grid.box_gap(
            &(to_obj * pose),
            half_extents,
            cut,
            target,
            EXACT_BOX_PIECE,
            stop_below,
            |bp, he, limit| box_piece_gap(obj, bp, he, limit),
        ),
    };
    (gap, w.map(world))
}

/// Exact gap (object frame) of the capsule piece `p`-`q` with `radius` when below `limit`, with
/// its closest points; else `(limit, None)`.
fn capsule_piece_gap(obj: &Object, p: Vec3, q: Vec3, radius: f32, limit: f32) -> (f32, Option<Proximity>) {
    let Some((ps, po, tri)) = crate::distance::segment_mesh_closest(&obj.trimesh, p, q, limit + radius)
    else {
        return (limit, None);
    };
    let d = (ps - po).length();
    let (s, _, n) =
        obj.signed_distance_within(ps, d * 1.01 + 1e-5).unwrap_or_else(|| obj.signed_distance(ps));
    if d > 1e-7 && s >= 0.0 {
        let dir = (ps - po) / d;
        let gap = d - radius;
        (gap, Some(Proximity { gap, on_link: ps - dir * radius, on_object: po, normal: dir_or(n, dir) }))
    } else if d <= 1e-7 {
        // The core crosses the surface (penetrating by at least the radius): the crossed face's
        // normal (see shape_object_proximity).
        let t = obj.trimesh.triangle(tri);
        let normal = (t.b - t.a).cross(t.c - t.a).normalize_or(n);
        (-radius, Some(Proximity { gap: -radius, on_link: ps, on_object: po, normal }))
    } else {
        // The core piece lies inside: a penetration depth, without a contact witness (its
        // nearest surface point may be on another face than the contact; callers that need
        // one use the whole-link query, see shape_object_proximity).
        (-d - radius, None)
    }
}

/// Exact gap (object frame) of the box piece at `bp` with half extents `he` when below `limit`;
/// else `(limit, None)`. Triangles near the piece come from the BVH (box overlap), each tested
/// with parry3d's cuboid-triangle queries in millimetres (see [`Object`]): a whole-mesh query
/// measured ~18 us even for millimetre pieces, this a few.
fn box_piece_gap(obj: &Object, bp: &Pose, he: Vec3, limit: f32) -> (f32, Option<Proximity>) {
    let rot = Mat3::from_quat(bp.rotation);
    let reach = rot.x_axis.abs() * he.x
        + rot.y_axis.abs() * he.y
        + rot.z_axis.abs() * he.z
        + Vec3::splat(limit.max(0.0));
    let aabb = parry3d::bounding_volume::Aabb::new(bp.translation - reach, bp.translation + reach);
    let cub = Cuboid::new(he * 1000.0);
    let bp_mm = Pose::from_parts(bp.translation * 1000.0, bp.rotation);
    let mut best = limit.max(0.0);
    let mut witness = None;
    for tri in obj.trimesh.bvh().intersect_aabb(&aabb) {
        let t = obj.trimesh.triangle(tri);
        let t_mm = parry3d::shape::Triangle::new(t.a * 1000.0, t.b * 1000.0, t.c * 1000.0);
        if limit <= 0.0 {
            if query::intersection_test(&bp_mm, &cub, &Pose::IDENTITY, &t_mm).is_ok_and(|i| i.intersecting) {
                return (-1e-6, None);
            }
            continue;
        }
        match query::closest_points(&bp_mm, &cub, &Pose::IDENTITY, &t_mm, best * 1000.0) {
            Ok(ClosestPoints::Intersecting) => return (-1e-6, None),
            Ok(ClosestPoints::WithinMargin(pb, po)) => {
                let (pb, po) = (pb * 1e-3, po * 1e-3);
                let d = (pb - po).length();
                if d < best || witness.is_none() && d <= best {
                    best = d;
                    let face_n = (t.b - t.a).cross(t.c - t.a).normalize_or(Vec3::Z);
                    let dir = if d > 1e-7 { (pb - po) / d } else { face_n };
                    witness = Some(Proximity { gap: d, on_link: pb, on_object: po, normal: dir });
                }
            }
            _ => {}
        }
    }
    if witness.is_none() && obj.contains(bp.translation) {
        return (-1e-6, None);
    }
    match witness {
        Some(w) => (best, Some(w)),
        None => (limit, None),
    }
}

/// Signed gap of one proxy above the table plane `z = table_z` (world); negative = below.
pub fn shape_table_gap(shape: &Shape, link_pose: &Pose, table_z: f32) -> f32 {
    match *shape {
        Shape::Sphere { center, radius } => link_pose.transform_point(center).z - radius - table_z,
        Shape::Capsule { a, b, radius } => {
            link_pose.transform_point(a).z.min(link_pose.transform_point(b).z) - radius - table_z
        }
        Shape::Box { pose, half_extents } => {
            let p = *link_pose * pose;
            let ex = p.rotation * Vec3::X;
            let ey = p.rotation * Vec3::Y;
            let ez = p.rotation * Vec3::Z;
            let reach =
                ex.z.abs() * half_extents.x + ey.z.abs() * half_extents.y + ez.z.abs() * half_extents.z;
            p.translation.z - reach - table_z
        }
    }
}

/// The worst penetration of a hand configuration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Penetration {
    /// Deepest penetration into the object over all links (metres, >= 0).
    pub object: f32,
    /// Deepest penetration below the table over all links (metres, >= 0).
    pub table: f32,
    /// The link with the deepest object penetration, if any penetrates.
    pub object_link: Option<usize>,
}

impl Hand {
    /// Closest approach of link `link` (at world pose `link_pose`) to the object over all its
    /// proxies, or `None` when all are farther than `max_dist` (or it has none).
    pub fn link_proximity(
        &self,
        link: usize,
        link_pose: &Pose,
        scene: &Scene,
        max_dist: f32,
    ) -> Option<Proximity> {
        let mut best: Option<Proximity> = None;
        for s in &self.links[link].shapes {
            let lim = best.map_or(max_dist, |b| b.gap.min(max_dist));
            if let Some(p) = shape_object_proximity(s, link_pose, scene, lim)
                && best.is_none_or(|b| p.gap < b.gap)
            {
                best = Some(p);
            }
        }
        best
    }

    /// Bounds the gap between link `link` (at world pose `link_pose`) and the object against
    /// `cut` (see [`shape_object_bound`]); a link without proxies is `Above(inf)`.
    pub fn link_object_bound(
        &self,
        link: usize,
        link_pose: &Pose,
        scene: &Scene,
        cut: f32,
        target: f32,
    ) -> Bound {
        let mut b = Bound::Above(f32::INFINITY);
        for s in &self.links[link].shapes {
            b = b.min(shape_object_bound(s, link_pose, scene, cut, target));
            if b == Bound::Below {
                break;
            }
        }
        b
    }

    /// The gap between link `link` (at world pose `link_pose`) and the object over all its
    /// proxies (see [`shape_object_gap`]): exact with the closest points below `cut`, a lower
    /// bound refined towards `target` above; `(inf, None)` for a link without proxies.
    pub fn link_object_gap(
        &self,
        link: usize,
        link_pose: &Pose,
        scene: &Scene,
        cut: f32,
        target: f32,
        stop_below: bool,
    ) -> (f32, Option<Proximity>) {
        let mut best = (f32::INFINITY, None);
        for s in &self.links[link].shapes {
            let g = shape_object_gap(s, link_pose, scene, cut, target.min(best.0), stop_below);
            if g.0 < best.0 {
                best = g;
                if stop_below && best.0 < cut {
                    break;
                }
            }
        }
        best
    }

    /// Signed gap of link `link` above the table (`f32::INFINITY` without table or proxies).
    pub fn link_table_gap(&self, link: usize, link_pose: &Pose, scene: &Scene) -> f32 {
        match scene.table_z {
            Some(z) => self.links[link]
                .shapes
                .iter()
                .map(|s| shape_table_gap(s, link_pose, z))
                .fold(f32::INFINITY, f32::min),
            None => f32::INFINITY,
        }
    }

    /// Smallest signed gap between any of `links` and the object or table (`f32::INFINITY` when
    /// nothing is within `max_dist`). `poses` are the world link poses from forward kinematics.
    pub fn min_gap(
        &self,
        links: impl IntoIterator<Item = usize>,
        poses: &[Pose],
        scene: &Scene,
        max_dist: f32,
    ) -> f32 {
        let mut g = f32::INFINITY;
        for l in links {
            g = g.min(self.link_table_gap(l, &poses[l], scene));
            if let Some(p) = self.link_proximity(l, &poses[l], scene, max_dist.min(g)) {
                g = g.min(p.gap);
            }
        }
        g
    }

    /// Whether any link penetrates the object or the table deeper than `tolerance` (metres).
    pub fn collides(&self, poses: &[Pose], scene: &Scene, tolerance: f32) -> bool {
        self.min_gap(0..self.links.len(), poses, scene, 0.0) < -tolerance
    }

    /// The worst object and table penetration of the hand at world link poses `poses`.
    pub fn penetration(&self, poses: &[Pose], scene: &Scene) -> Penetration {
        let mut pen = Penetration::default();
        for (l, pose) in poses.iter().enumerate() {
            pen.table = pen.table.max(-self.link_table_gap(l, pose, scene));
            if self.link_object_gap(l, pose, scene, 0.0, 0.0, true).0 >= 0.0 {
                continue;
            }
            if let Some(p) = self.link_proximity(l, pose, scene, 0.0)
                && -p.gap > pen.object
            {
                pen.object = -p.gap;
                pen.object_link = Some(l);
            }
        }
        pen.table = pen.table.max(0.0);
        pen
    }
}
