//! Analytic closed meshes, outward-oriented, centred at the origin: test fixtures and scene parts.

use std::collections::HashMap;

use crate::math::Vec3;
use crate::mesh::Mesh;

/// An axis-aligned box with side lengths `size`, centred at the origin (12 triangles).
pub fn cuboid(size: Vec3) -> Mesh {
    let h = 0.5 * size;
    let vertices = (0..8)
        .map(|i| {
            Vec3::new(
                if i & 1 != 0 { h.x } else { -h.x },
                if i & 2 != 0 { h.y } else { -h.y },
                if i & 4 != 0 { h.z } else { -h.z },
            )
        })
        .collect();
    // Each quad is listed counter-clockwise seen from outside.
    let quads: [[u32; 4]; 6] = [
        [0, 2, 3, 1], // -z
        [4, 5, 7, 6], // +z
        [0, 1, 5, 4], // -y
        [2, 6, 7, 3], // +y
        [0, 4, 6, 2], // -x
        [1, 3, 7, 5], // +x
    ];
    let faces = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
    Mesh { vertices, faces }
}

/// An icosphere of `radius`: an icosahedron subdivided `subdivisions` times, vertices projected
/// on the sphere (20 * 4^subdivisions triangles; 5 gives 20,480).
pub fn icosphere(radius: f32, subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut vertices: Vec<Vec3> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&[x, y, z]| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut midpoint = |a: u32, b: u32, vertices: &mut Vec<Vec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *mid.entry(key).or_insert_with(|| {
                vertices.push((0.5 * (vertices[a as usize] + vertices[b as usize])).normalize());
                vertices.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for &[a, b, c] in &faces {
            let ab = midpoint(a, b, &mut vertices);
            let bc = midpoint(b, c, &mut vertices);
            let ca = midpoint(c, a, &mut vertices);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    for v in &mut vertices {
        *v *= radius;
    }
    Mesh { vertices, faces }
}

/// A closed cylinder along z, centred at the origin, with `segments` around (flat caps).
pub fn cylinder(radius: f32, height: f32, segments: u32) -> Mesh {
    let n = segments.max(3);
    let h = 0.5 * height;
    let mut vertices = Vec::with_capacity(2 * n as usize + 2);
    for i in 0..n {
        let a = std::f32::consts::TAU * i as f32 / n as f32;
        let (s, c) = a.sin_cos();
        vertices.push(Vec3::new(radius * c, radius * s, -h));
        vertices.push(Vec3::new(radius * c, radius * s, h));
    }
    let bottom = vertices.len() as u32;
    vertices.push(Vec3::new(0.0, 0.0, -h));
    vertices.push(Vec3::new(0.0, 0.0, h));
    let top = bottom + 1;
    let mut faces = Vec::with_capacity(4 * n as usize);
    for i in 0..n {
        let j = (i + 1) % n;
        let (b0, t0, b1, t1) = (2 * i, 2 * i + 1, 2 * j, 2 * j + 1);
        faces.push([b0, b1, t1]);
        faces.push([b0, t1, t0]);
        faces.push([bottom, b1, b0]);
        faces.push([top, t0, t1]);
    }
    Mesh { vertices, faces }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn primitives_are_outward_and_measured() {
        let c = cuboid(Vec3::new(1.0, 2.0, 3.0));
        assert!((c.signed_volume() - 6.0).abs() < 1e-5);
        let s = icosphere(0.5, 5);
        assert_eq!(s.faces.len(), 20 * 4usize.pow(5));
        let v = s.signed_volume();
        assert!((v - 4.0 / 3.0 * PI * 0.125).abs() / v < 2e-3, "{v}");
        let cy = cylinder(1.0, 2.0, 256);
        assert!((cy.signed_volume() - 2.0 * PI).abs() / (2.0 * PI) < 1e-3);
        for m in [&c, &s, &cy] {
            for f in 0..m.faces.len() {
                let [a, b, cc] = m.triangle(f);
                let n = (b - a).cross(cc - a);
                // Outward: normal points away from the centre for these convex shapes.
                assert!(n.dot((a + b + cc) / 3.0) > 0.0);
            }
        }
    }
}
