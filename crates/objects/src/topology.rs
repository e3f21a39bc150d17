//! Edge checks of triangle meshes: closed, consistently oriented, connected components.
//!
//! Private to this crate's validation (the geometry core gets a general `topology` module from
//! another branch; this one only answers the questions the object library must guarantee).

use shapegrasp_geometry::Mesh;

/// What the edge check found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EdgeReport {
    /// Directed edges without their reverse (holes or flipped neighbours).
    pub unmatched: usize,
    /// Directed edges used by more than one face (non-manifold or inconsistent orientation).
    pub duplicated: usize,
    /// Faces with a repeated vertex index (degenerate by index).
    pub degenerate: usize,
    /// Connected components (faces sharing a vertex are connected).
    pub components: usize,
}

impl EdgeReport {
    /// Closed, edge-manifold and consistently oriented: every directed edge appears exactly once
    /// and so does its reverse.
    pub fn is_closed_oriented(&self) -> bool {
        self.unmatched == 0 && self.duplicated == 0 && self.degenerate == 0
    }
}

/// Checks every edge of `mesh` (sorting packed edge keys: no hashing, O(n log n)).
pub fn check(mesh: &Mesh) -> EdgeReport {
    // Key: undirected edge (lo, hi) in the high bits, direction (lo -> hi or not) in bit 0.
    let mut keys: Vec<u64> = Vec::with_capacity(3 * mesh.faces.len());
    let mut degenerate = 0;
    for f in &mesh.faces {
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            degenerate += 1;
            continue;
        }
        for k in 0..3 {
            let (a, b) = (f[k] as u64, f[(k + 1) % 3] as u64);
            let (lo, hi, dir) = if a < b { (a, b, 0) } else { (b, a, 1) };
            keys.push((lo << 33) | (hi << 1) | dir);
        }
    }
    keys.sort_unstable();
    let (mut unmatched, mut duplicated) = (0, 0);
    let mut i = 0;
    while i < keys.len() {
        let edge = keys[i] >> 1;
        let mut j = i;
        let mut count = [0usize; 2];
        while j < keys.len() && keys[j] >> 1 == edge {
            count[(keys[j] & 1) as usize] += 1;
            j += 1;
        }
        // Directed edges used more than once, and directed edges whose reverse is missing.
        duplicated += count.iter().filter(|&&c| c > 1).count();
        if (count[0] > 0) != (count[1] > 0) {
            unmatched += count[0] + count[1];
        }
        i = j;
    }
    EdgeReport { unmatched, duplicated, degenerate, components: components(mesh) }
}

/// Number of connected components of the faces (through shared vertices).
pub fn components(mesh: &Mesh) -> usize {
    let n = mesh.vertices.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    for f in &mesh.faces {
        let r0 = find(&mut parent, f[0]);
        for &v in &f[1..] {
            let r = find(&mut parent, v);
            if r != r0 {
                parent[r as usize] = r0;
            }
        }
    }
    let mut roots = std::collections::HashSet::new();
    for f in &mesh.faces {
        roots.insert(find(&mut parent, f[0]));
    }
    roots.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapegrasp_geometry::math::Vec3;
    use shapegrasp_geometry::primitives;

    #[test]
    fn detects_holes_flips_and_components() {
        let cube = primitives::cuboid(Vec3::ONE);
        let r = check(&cube);
        assert!(r.is_closed_oriented() && r.components == 1, "{r:?}");
        let mut holed = cube.clone();
        holed.faces.pop();
        let r = check(&holed);
        assert_eq!(r.unmatched, 3);
        let mut flipped = cube.clone();
        flipped.faces[0].swap(1, 2);
        let r = check(&flipped);
        assert!(!r.is_closed_oriented());
        assert!(r.duplicated > 0);
        let mut two = cube.clone();
        two.append(&primitives::icosphere(0.3, 1));
        let r = check(&two);
        assert!(r.is_closed_oriented());
        assert_eq!(r.components, 2);
    }
}
