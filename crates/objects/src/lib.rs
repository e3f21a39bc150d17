//! Procedural household objects and mesh collections: the training-object sources of shapegrasp.
//!
//! - [`library`]: 13 parametric families (box, can, bottle, bowl, mug, cup, plate, ellipsoid,
//!   cone/funnel, torus, banana, tool, superquadric), sampled at real sizes (longest side
//!   2..30 cm) from a seed.
//! - [`sdf`]: the signed distance functions they are built from.
//! - [`mesh`]: grid sampling, marching cubes and decimation into closed meshes.
//! - [`collection`]: enumerating mesh folders (ShapeNetCore v1, plain category folders, the
//!   pybullet random objects), refusing the YCB test set.
//! - [`preview`]: a tiny ray-cast renderer for a picture of a grid of samples.
//!
//! ## Why signed distance functions and marching cubes
//! Every family is a signed distance function, composites (mug handle, tools) by smooth unions,
//! meshed by marching cubes. The alternative, parametric surfaces stitched by hand, is exact but
//! each family needs its own seam and cap code, and unions (a handle on a mug) need mesh booleans,
//! which is where watertightness usually breaks. With SDFs, closedness comes from one place (the
//! mesher: the level set of a field that is outside on the grid border is a closed, consistently
//! oriented manifold), a union is a `min`, and the same code serves every family. The price is
//! that the mesh is an approximation at about 1 mm, which the decimation then simplifies to a few
//! thousand triangles: far finer than what a depth camera or the completion network resolves.
//!
//! Units are metres; objects stand z up, base on z = 0, centred in x-y.
#![warn(missing_docs)]

pub mod collection;
pub mod error;
pub mod library;
pub mod mesh;
pub mod preview;
pub mod sdf;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;

pub use error::{ObjectsError, Result};
pub use library::{Category, ObjectSpec, object_seed, sample};
pub use mesh::MeshOptions;

/// A generated object: its spec, its mesh and facts about it.
#[derive(Clone, Debug)]
pub struct Generated {
    /// What was sampled.
    pub spec: ObjectSpec,
    /// The closed mesh (m), base on z = 0, centred in x-y.
    pub mesh: Mesh,
    /// The meshing grid's voxel (m).
    pub voxel: f32,
    /// Triangles before decimation.
    pub raw_triangles: usize,
    /// Translation from the shape's frame (`spec.sdf`) to the mesh's: mesh = shape + offset (m).
    pub offset: Vec3,
}

/// Samples and meshes one object of `category` from `seed`.
pub fn generate(category: Category, seed: u64, opts: &MeshOptions) -> Result<Generated> {
    let spec = sample(category, seed);
    let m = mesh::mesh_sdf(&spec.sdf, spec.min_feature, opts)
        .map_err(|e| ObjectsError::Invalid(format!("{category} (seed {seed}, {}): {e}", spec.variant)))?;
    Ok(Generated { spec, mesh: m.mesh, voxel: m.voxel, raw_triangles: m.raw_triangles, offset: m.offset })
}

/// One line of a generated set's `index.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IndexEntry {
    /// The mesh file, relative to the index.
    pub file: String,
    /// The family name.
    pub category: Category,
    /// The variant within the family.
    pub variant: String,
    /// The object's seed (`generate(category, seed, ..)` makes it again).
    pub seed: u64,
    /// Bounding-box side lengths (m).
    pub size: [f32; 3],
    /// Enclosed volume of the mesh (m^3).
    pub volume: f64,
    /// Triangles in the file.
    pub triangles: usize,
    /// The sampled parameters (m, rad, or unitless).
    pub params: BTreeMap<String, f64>,
}

impl IndexEntry {
    /// The entry of a generated object written as `file`.
    pub fn new(g: &Generated, file: String) -> Self {
        let size = g.mesh.aabb().map(|b| b.extent().to_array()).unwrap_or([0.0; 3]);
        Self {
            file,
            category: g.spec.category,
            variant: g.spec.variant.to_string(),
            seed: g.spec.seed,
            size,
            volume: g.mesh.signed_volume(),
            triangles: g.mesh.faces.len(),
            params: g.spec.params.clone(),
        }
    }
}

/// Parses a comma-separated list of category names (`"mug,bowl"`); `v1` stands for the 13
/// families of [`Category::V1`] (in their order), `all` for every family; empty means all.
pub fn parse_categories(list: &str) -> Result<Vec<Category>> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let group: Vec<Category> = match name {
            "v1" => Category::V1.to_vec(),
            "all" => Category::ALL.to_vec(),
            _ => vec![Category::from_name(name).ok_or_else(|| ObjectsError::UnknownCategory {
                name: name.to_string(),
                known: format!("{}, or v1, all", Category::ALL.map(|c| c.name()).join(", ")),
            })?],
        };
        for c in group {
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    if out.is_empty() {
        out = Category::ALL.to_vec();
    }
    Ok(out)
}
