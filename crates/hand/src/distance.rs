//! Exact segment-to-mesh closest points over parry3d's BVH.
//!
//! Hand-written because parry3d 0.31's composite-shape queries are both wrong for capsules at
//! metre scale (see `shared/notes/rust-stack.md`) and slow for long segments near a mesh: its
//! `distance` / `closest_points` for a 9 cm segment 1-2 cm from a 5k-triangle sphere measured
//! about 1 ms per call here, because their node bounds do not prune well. This module runs a
//! best-first search with a segment-vs-box lower bound and exact segment-triangle distances
//! (the closed forms of Ericson, *Real-Time Collision Detection*, 5.1.5 and 5.1.9).

use parry3d::bounding_volume::Aabb;
use parry3d::shape::TriMesh;
use shapegrasp_geometry::math::Vec3;

/// Closest point on triangle `abc` to `p`.
pub fn closest_point_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// Closest points `(on_pq, on_rs)` between segments `pq` and `rs`.
pub fn closest_points_segments(p: Vec3, q: Vec3, r: Vec3, s: Vec3) -> (Vec3, Vec3) {
    let d1 = q - p;
    let d2 = s - r;
    let rr = p - r;
    let a = d1.dot(d1);
    let e = d2.dot(d2);
    let f = d2.dot(rr);
    let eps = 1e-12;
    let (t1, t2);
    if a <= eps && e <= eps {
        return (p, r);
    }
    if a <= eps {
        t1 = 0.0;
        t2 = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(rr);
        if e <= eps {
            t2 = 0.0;
            t1 = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s1 = if denom > eps { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut s2 = (b * s1 + f) / e;
            if s2 < 0.0 {
                s2 = 0.0;
                s1 = (-c / a).clamp(0.0, 1.0);
            } else if s2 > 1.0 {
                s2 = 1.0;
                s1 = ((b - c) / a).clamp(0.0, 1.0);
            }
            t1 = s1;
            t2 = s2;
        }
    }
    (p + d1 * t1, r + d2 * t2)
}

/// Closest points `(on_segment, on_triangle)` between segment `pq` and triangle `abc`.
pub fn closest_points_segment_triangle(p: Vec3, q: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, Vec3) {
    // Does the segment cross the triangle? Then the distance is 0 at the crossing.
    let n = (b - a).cross(c - a);
    let dp = n.dot(p - a);
    let dq = n.dot(q - a);
    if dp * dq <= 0.0 && dp != dq {
        let t = dp / (dp - dq);
        let x = p + (q - p) * t;
        let inside = n.dot((b - a).cross(x - a)) >= 0.0
            && n.dot((c - b).cross(x - b)) >= 0.0
            && n.dot((a - c).cross(x - c)) >= 0.0;
        if inside {
            return (x, x);
        }
    }
    // Otherwise the closest pair has an endpoint of the segment or lies on a triangle edge.
    let mut best = (p, closest_point_triangle(p, a, b, c));
    let mut best_d = (best.0 - best.1).length_squared();
    let mut consider = |pair: (Vec3, Vec3)| {
        let d = (pair.0 - pair.1).length_squared();
        if d < best_d {
            best_d = d;
            best = pair;
        }
    };
    consider((q, closest_point_triangle(q, a, b, c)));
    consider(closest_points_segments(p, q, a, b));
    consider(closest_points_segments(p, q, b, c));
    consider(closest_points_segments(p, q, c, a));
    best
}

/// Lower bound of the distance from segment `pq` (with midpoint `m`, half length `h`) to `aabb`.
#[inline]
fn segment_aabb_lower_bound(aabb: &Aabb, p: Vec3, q: Vec3, m: Vec3, h: f32) -> f32 {
    // Bound 1: every point of the segment is within h of its midpoint.
    let b1 = (aabb.mins - m).max(m - aabb.maxs).max(Vec3::ZERO).length() - h;
    // Bound 2: the gap between the segment's own box and the node's box.
    let lo = p.min(q);
    let hi = p.max(q);
    let gap = (aabb.mins - hi).max(lo - aabb.maxs).max(Vec3::ZERO);
    // Bound 3: distance from the box centre to the segment minus the box's half diagonal.
    let c = 0.5 * (aabb.mins + aabb.maxs);
    let b3 = point_segment_distance(c, p, q) - 0.5 * (aabb.maxs - aabb.mins).length();
    b1.max(gap.length()).max(b3)
}

#[inline]
fn point_segment_distance(x: Vec3, p: Vec3, q: Vec3) -> f32 {
    let d = q - p;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 { ((x - p).dot(d) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (x - (p + d * t)).length()
}

/// The closest points `(on_segment, on_mesh, triangle)` between segment `pq` and the mesh's
/// surface, if the distance is below `max_dist` (metres).
///
/// Long segments are split into pieces of at most 1.5 cm searched one after the other with the
/// best distance so far as the bound: the box bound of a short piece prunes far better.
pub fn segment_mesh_closest(mesh: &TriMesh, p: Vec3, q: Vec3, max_dist: f32) -> Option<(Vec3, Vec3, u32)> {
    let len = (q - p).length();
    let n = ((len / 0.015).ceil() as usize).clamp(1, 16);
    let mut best: Option<(Vec3, Vec3, u32)> = None;
    let mut bound = max_dist;
    for i in 0..n {
        let a = p.lerp(q, i as f32 / n as f32);
        let b = p.lerp(q, (i + 1) as f32 / n as f32);
        if let Some(r) = piece_mesh_closest(mesh, a, b, bound) {
            bound = (r.0 - r.1).length();
            best = Some(r);
            if bound <= 0.0 {
                break;
            }
        }
    }
    best
}

fn piece_mesh_closest(mesh: &TriMesh, p: Vec3, q: Vec3, max_dist: f32) -> Option<(Vec3, Vec3, u32)> {
    let m = 0.5 * (p + q);
    let h = 0.5 * (q - p).length();
    mesh.bvh()
        .find_best(
            max_dist,
            |node, _| segment_aabb_lower_bound(&node.aabb(), p, q, m, h),
            |tri, best| {
                let t = mesh.triangle(tri);
                // Cheap reject: the triangle's bounding sphere (about its centroid).
                let c = (t.a + t.b + t.c) / 3.0;
                let r = (t.a - c).length().max((t.b - c).length()).max((t.c - c).length());
                if point_segment_distance(c, p, q) - r >= best {
                    return None;
                }
                let (ps, pt) = closest_points_segment_triangle(p, q, t.a, t.b, t.c);
                Some(((ps - pt).length(), (ps, pt)))
            },
        )
        .map(|(tri, (_, (ps, pt)))| (ps, pt, tri))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_triangle_cases() {
        let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        // Above the interior: the endpoint's projection.
        let (ps, pt) =
            closest_points_segment_triangle(Vec3::new(0.2, 0.2, 0.5), Vec3::new(0.2, 0.2, 2.0), a, b, c);
        assert!(
            (ps - Vec3::new(0.2, 0.2, 0.5)).length() < 1e-6
                && (pt - Vec3::new(0.2, 0.2, 0.0)).length() < 1e-6
        );
        // Crossing the interior: distance 0.
        let (ps, pt) =
            closest_points_segment_triangle(Vec3::new(0.2, 0.2, -1.0), Vec3::new(0.2, 0.2, 1.0), a, b, c);
        assert!((ps - pt).length() < 1e-6);
        // Parallel to and beyond edge bc at distance 1 in the plane offset by 1: sqrt(0.5 + 1).
        let o = Vec3::new(1.0, 1.0, 0.0);
        let (ps, pt) =
            closest_points_segment_triangle(o + Vec3::Z, o + Vec3::Z + Vec3::new(-1.0, 1.0, 0.0), a, b, c);
        let expect = (0.5f32 + 1.0).sqrt();
        assert!(((ps - pt).length() - expect).abs() < 1e-5, "{}", (ps - pt).length());
    }
}
