//! Shared test scenes: a mug built from primitives (revolved profile plus a torus handle).
#![allow(dead_code)]

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;

/// Revolves a closed (r, z) profile polyline around the z axis. Profile points with r = 0 are
/// shared poles. Faces wind so that a profile walked counter-clockwise in the (r, z) half-plane
/// gives outward normals.
pub fn revolve(profile: &[(f32, f32)], segments: u32) -> Mesh {
    let mut vertices = Vec::new();
    let mut ring_start = Vec::new();
    for &(r, z) in profile {
        ring_start.push(vertices.len() as u32);
        if r == 0.0 {
            vertices.push(Vec3::new(0.0, 0.0, z));
        } else {
            for s in 0..segments {
                let a = std::f32::consts::TAU * s as f32 / segments as f32;
                vertices.push(Vec3::new(r * a.cos(), r * a.sin(), z));
            }
        }
    }
    let idx = |k: usize, s: u32| -> u32 {
        if profile[k].0 == 0.0 { ring_start[k] } else { ring_start[k] + s % segments }
    };
    let mut faces = Vec::new();
    for k in 0..profile.len() - 1 {
        for s in 0..segments {
            let (a, b, c, d) = (idx(k, s), idx(k, s + 1), idx(k + 1, s + 1), idx(k + 1, s));
            for f in [[a, b, c], [a, c, d]] {
                if f[0] != f[1] && f[1] != f[2] && f[0] != f[2] {
                    faces.push(f);
                }
            }
        }
    }
    Mesh::try_new(vertices, faces, "revolve").unwrap()
}

/// A torus in the xz-plane centred at `c`: major radius `big`, tube radius `small`.
pub fn torus_xz(c: Vec3, big: f32, small: f32, n_major: u32, n_minor: u32) -> Mesh {
    let mut vertices = Vec::new();
    for i in 0..n_major {
        let a = std::f32::consts::TAU * i as f32 / n_major as f32;
        let (ca, sa) = (a.cos(), a.sin());
        for j in 0..n_minor {
            let b = std::f32::consts::TAU * j as f32 / n_minor as f32;
            let rr = big + small * b.cos();
            vertices.push(c + Vec3::new(rr * ca, small * b.sin(), rr * sa));
        }
    }
    let mut faces = Vec::new();
    for i in 0..n_major {
        for j in 0..n_minor {
            let v = |i: u32, j: u32| (i % n_major) * n_minor + j % n_minor;
            faces.push([v(i, j), v(i + 1, j), v(i + 1, j + 1)]);
            faces.push([v(i, j), v(i + 1, j + 1), v(i, j + 1)]);
        }
    }
    Mesh::try_new(vertices, faces, "torus").unwrap()
}

/// A mug standing on z = 0: outer radius 4 cm, height 10 cm, 4 mm wall, 6 mm floor, and a
/// ring handle on the +x side from z = 2.5 to 7.5 cm.
pub fn mug() -> Mesh {
    let profile = [(0.0, 0.0), (0.04, 0.0), (0.04, 0.1), (0.036, 0.1), (0.036, 0.006), (0.0, 0.006)];
    let mut m = revolve(&profile, 96);
    m.append(&torus_xz(Vec3::new(0.062, 0.0, 0.05), 0.02, 0.005, 48, 12));
    m
}
