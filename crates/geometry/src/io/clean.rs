//! Mesh cleaning applied on load: exact duplicate vertices merged, degenerate faces and
//! unreferenced vertices dropped. Nothing is moved: positions stay bit-identical.

use std::collections::HashMap;

use crate::math::{Vec3, to_f64};
use crate::mesh::Mesh;

/// What [`clean`] changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct CleanReport {
    /// Vertices removed because another vertex had exactly the same position.
    pub merged_vertices: usize,
    /// Faces removed because they repeat a vertex (after merging) or have zero area.
    pub degenerate_faces: usize,
    /// Vertices removed because no face uses them.
    pub unreferenced_vertices: usize,
}

/// Merges vertices with bit-identical positions (`-0.0` equals `0.0`), keeping the first
/// occurrence; returns how many were removed. Face order and orientation are kept.
pub fn merge_duplicate_vertices(mesh: &mut Mesh) -> usize {
    let key = |v: Vec3| (v + Vec3::ZERO).to_array().map(f32::to_bits);
    let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(mesh.vertices.len());
    let mut remap = Vec::with_capacity(mesh.vertices.len());
    let mut kept = Vec::with_capacity(mesh.vertices.len());
    for &v in &mesh.vertices {
        let next = kept.len() as u32;
        let id = *first.entry(key(v)).or_insert(next);
        if id == next {
            kept.push(v);
        }
        remap.push(id);
    }
    let removed = mesh.vertices.len() - kept.len();
    if removed > 0 {
        mesh.vertices = kept;
        for f in &mut mesh.faces {
            *f = f.map(|i| remap[i as usize]);
        }
    }
    removed
}

/// Whether face `f` repeats a vertex or has exactly zero area (collinear corners, in f64).
pub fn is_degenerate(mesh: &Mesh, f: [u32; 3]) -> bool {
    let [a, b, c] = f;
    if a == b || b == c || a == c {
        return true;
    }
    let [pa, pb, pc] = f.map(|i| to_f64(mesh.vertices[i as usize]));
    (pb - pa).cross(pc - pa) == crate::math::DVec3::ZERO
}

/// Drops faces that repeat a vertex or have zero area; returns how many.
pub fn drop_degenerate_faces(mesh: &mut Mesh) -> usize {
    let before = mesh.faces.len();
    let faces = std::mem::take(&mut mesh.faces);
    mesh.faces = faces.into_iter().filter(|&f| !is_degenerate(mesh, f)).collect();
    before - mesh.faces.len()
}

/// Drops vertices no face uses (they would distort bounds and normalisation); returns how many.
pub fn drop_unreferenced_vertices(mesh: &mut Mesh) -> usize {
    let mut used = vec![false; mesh.vertices.len()];
    for f in &mesh.faces {
        for &i in f {
            used[i as usize] = true;
        }
    }
    let removed = used.iter().filter(|&&u| !u).count();
    if removed == 0 {
        return 0;
    }
    let mut remap = vec![u32::MAX; mesh.vertices.len()];
    let mut kept = Vec::with_capacity(mesh.vertices.len() - removed);
    for (i, &v) in mesh.vertices.iter().enumerate() {
        if used[i] {
            remap[i] = kept.len() as u32;
            kept.push(v);
        }
    }
    mesh.vertices = kept;
    for f in &mut mesh.faces {
        *f = f.map(|i| remap[i as usize]);
    }
    removed
}

/// All cleaning steps in order: merge duplicates, drop degenerate faces, drop unreferenced
/// vertices. The mesh must have valid indices (as [`Mesh::try_new`] guarantees).
pub fn clean(mesh: &mut Mesh) -> CleanReport {
    let merged_vertices = merge_duplicate_vertices(mesh);
    let degenerate_faces = drop_degenerate_faces(mesh);
    let unreferenced_vertices = drop_unreferenced_vertices(mesh);
    CleanReport { merged_vertices, degenerate_faces, unreferenced_vertices }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cleaning_counts_and_keeps_geometry() {
        // Two triangles of a unit square given as a triangle soup (6 vertices, 2 shared pairs),
        // plus a repeated-index face, a collinear face and an unused vertex.
        let v = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-0.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(9.0, 9.0, 9.0),
        ];
        let faces = vec![[0, 1, 2], [3, 4, 5], [0, 0, 1], [0, 1, 6]];
        let mut m = Mesh::try_new(v, faces, "t").unwrap();
        let area = m.area();
        let r = clean(&mut m);
        assert_eq!(r, CleanReport { merged_vertices: 2, degenerate_faces: 2, unreferenced_vertices: 2 });
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
        assert!((m.area() - area).abs() < 1e-12 && (m.area() - 1.0).abs() < 1e-12);
        // A clean mesh is left untouched.
        let before = m.clone();
        assert_eq!(clean(&mut m), CleanReport::default());
        assert_eq!(m, before);
    }
}
