//! Mesh topology: edge manifoldness, watertightness, boundary edges and connected components.
//!
//! Edges are compared by vertex index, so a mesh must have its duplicate vertices merged (as
//! [`crate::io::load_mesh`] does) for a closed surface to be recognised.

use rayon::prelude::*;
use serde::Serialize;

use crate::mesh::Mesh;

/// How the faces meet at each undirected edge.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct EdgeReport {
    /// Distinct undirected edges.
    pub edges: usize,
    /// Edges used by exactly one face (the rim of a hole or an open sheet).
    pub boundary_edges: usize,
    /// Edges used by more than two faces.
    pub non_manifold_edges: usize,
    /// Edges used by two faces that traverse them in the same direction (inconsistent
    /// orientation across the edge).
    pub misoriented_edges: usize,
    /// Edges whose faces do not pair up in opposite directions (as many traversing it one way as
    /// the other): boundary and misoriented edges, and non-manifold edges that do not balance.
    pub unbalanced_edges: usize,
}

impl EdgeReport {
    /// Every edge has exactly two faces (closed, edge-manifold; orientation not considered).
    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0
    }

    /// Closed and consistently oriented: every edge has exactly two faces that traverse it in
    /// opposite directions. Such a mesh bounds a volume (outward if its signed volume is
    /// positive).
    pub fn is_watertight(&self) -> bool {
        self.is_closed() && self.misoriented_edges == 0
    }

    /// Every edge is traversed as often in one direction as in the other: the surface is a
    /// closed, consistently oriented cycle and encloses a volume (winding numbers are integers
    /// off the surface), though shells may touch along non-manifold edges. Watertight meshes
    /// are closed volumes; the converse fails where two shells share an edge.
    pub fn is_closed_volume(&self) -> bool {
        self.unbalanced_edges == 0
    }
}

/// Counts edges by how many faces use them and in which directions.
pub fn edge_report(mesh: &Mesh) -> EdgeReport {
    // One entry per directed half-edge: (undirected key, direction).
    let mut half: Vec<(u64, bool)> = mesh
        .faces
        .par_iter()
        .flat_map_iter(|f| {
            (0..3).map(move |k| {
                let (a, b) = (f[k] as u64, f[(k + 1) % 3] as u64);
                ((a.min(b) << 32) | a.max(b), a < b)
            })
        })
        .collect();
    half.par_sort_unstable();
    let mut r = EdgeReport::default();
    let mut i = 0;
    while i < half.len() {
        let key = half[i].0;
        let mut j = i;
        let mut forward = 0usize;
        while j < half.len() && half[j].0 == key {
            forward += half[j].1 as usize;
            j += 1;
        }
        let n = j - i;
        r.edges += 1;
        if 2 * forward != n {
            r.unbalanced_edges += 1;
        }
        match n {
            1 => r.boundary_edges += 1,
            2 if forward != 1 => r.misoriented_edges += 1,
            2 => {}
            _ => r.non_manifold_edges += 1,
        }
        i = j;
    }
    r
}

/// Whether the mesh is closed and consistently oriented (see [`EdgeReport::is_watertight`]).
pub fn is_watertight(mesh: &Mesh) -> bool {
    edge_report(mesh).is_watertight()
}

/// Number of edges used by exactly one face.
pub fn boundary_edge_count(mesh: &Mesh) -> usize {
    edge_report(mesh).boundary_edges
}

/// Union-find over vertex indices (path halving, union by size).
struct UnionFind {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self { parent: (0..n as u32).collect(), size: vec![1; n] }
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = p;
        }
        x
    }

    fn union(&mut self, a: u32, b: u32) {
        let (mut a, mut b) = (self.find(a), self.find(b));
        if a == b {
            return;
        }
        if self.size[a as usize] < self.size[b as usize] {
            std::mem::swap(&mut a, &mut b);
        }
        self.parent[b as usize] = a;
        self.size[a as usize] += self.size[b as usize];
    }
}

/// Connected components of the faces, faces being connected when they share a vertex.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Components {
    /// Number of components.
    pub count: usize,
    /// Component of each face, `0..count`, numbered in order of first face.
    pub face_labels: Vec<u32>,
}

impl Components {
    /// Faces per component.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s = vec![0; self.count];
        for &l in &self.face_labels {
            s[l as usize] += 1;
        }
        s
    }
}

/// Connected components by shared vertices (union-find).
pub fn connected_components(mesh: &Mesh) -> Components {
    let mut uf = UnionFind::new(mesh.vertices.len());
    for &[a, b, c] in &mesh.faces {
        uf.union(a, b);
        uf.union(a, c);
    }
    let mut label = vec![u32::MAX; mesh.vertices.len()];
    let mut count = 0u32;
    let face_labels = mesh
        .faces
        .iter()
        .map(|f| {
            let root = uf.find(f[0]) as usize;
            if label[root] == u32::MAX {
                label[root] = count;
                count += 1;
            }
            label[root]
        })
        .collect();
    Components { count: count as usize, face_labels }
}

/// Number of connected components (see [`connected_components`]).
pub fn component_count(mesh: &Mesh) -> usize {
    connected_components(mesh).count
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Mat4, Vec3};
    use crate::primitives;

    #[test]
    fn closed_primitives_are_watertight() {
        for m in
            [primitives::cuboid(Vec3::ONE), primitives::icosphere(1.0, 3), primitives::cylinder(1.0, 2.0, 32)]
        {
            let r = edge_report(&m);
            // Euler: a closed triangle mesh has 3F/2 edges.
            assert_eq!(r.edges * 2, m.faces.len() * 3);
            assert!(r.is_watertight(), "{r:?}");
            assert_eq!(component_count(&m), 1);
        }
    }

    #[test]
    fn holes_flips_and_fins_are_counted() {
        let mut m = primitives::cuboid(Vec3::ONE);
        // Remove one triangle: its 3 edges become boundary edges.
        m.faces.pop();
        let r = edge_report(&m);
        assert_eq!((r.boundary_edges, r.non_manifold_edges, r.misoriented_edges), (3, 0, 0));
        assert_eq!(r.unbalanced_edges, 3);
        assert!(!r.is_closed() && !is_watertight(&m) && !r.is_closed_volume());
        assert_eq!(boundary_edge_count(&m), 3);
        // Flip one triangle of a closed box: its 3 edges are misoriented, still closed.
        let mut m = primitives::cuboid(Vec3::ONE);
        m.faces[0].swap(1, 2);
        let r = edge_report(&m);
        assert_eq!((r.boundary_edges, r.misoriented_edges, r.unbalanced_edges), (0, 3, 3));
        assert!(r.is_closed() && !r.is_watertight() && !r.is_closed_volume());
        // A fin: a third face on an existing edge.
        let mut m = primitives::cuboid(Vec3::ONE);
        let [a, b, _] = m.faces[0];
        m.vertices.push(Vec3::new(5.0, 5.0, 5.0));
        m.faces.push([a, b, 8]);
        let r = edge_report(&m);
        assert_eq!((r.non_manifold_edges, r.boundary_edges, r.unbalanced_edges), (1, 2, 3));
        // Two boxes sharing one edge (like the pinched YCB scans): not watertight (4 faces on
        // the edge), yet a closed volume (two faces each way).
        let a = primitives::cuboid(Vec3::ONE);
        let mut m = a.clone();
        m.append(&a.transformed(&Mat4::from_translation(Vec3::new(1.0, 1.0, 0.0))));
        crate::io::clean::merge_duplicate_vertices(&mut m);
        let r = edge_report(&m);
        assert_eq!((r.non_manifold_edges, r.boundary_edges, r.unbalanced_edges), (1, 0, 0));
        assert!(!r.is_watertight() && r.is_closed_volume());
        assert_eq!(component_count(&m), 1);
    }

    #[test]
    fn components_by_shared_vertices() {
        let mut m = primitives::cuboid(Vec3::ONE);
        m.append(&primitives::icosphere(0.2, 1).transformed(&Mat4::from_translation(Vec3::splat(3.0))));
        m.append(&primitives::cuboid(Vec3::ONE).transformed(&Mat4::from_translation(Vec3::X * 9.0)));
        let c = connected_components(&m);
        assert_eq!(c.count, 3);
        assert_eq!(c.sizes(), vec![12, 80, 12]);
        assert_eq!(c.face_labels[0], 0);
        assert_eq!(c.face_labels[12], 1);
        assert_eq!(*c.face_labels.last().unwrap(), 2);
        assert!(is_watertight(&m));
        // Two triangles touching at one vertex are one component.
        let v = vec![Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::X, -Vec3::Y];
        let m = Mesh::try_new(v, vec![[0, 1, 2], [0, 3, 4]], "t").unwrap();
        assert_eq!(component_count(&m), 1);
    }
}
