//! 3-D scenes of shapegrasp results as binary glTF 2.0 (`.glb`): the segmented object cloud
//! (points), the completed mesh, the true mesh when it is known, and the hand at its best grasps,
//! coloured by predicted quality, in one file that opens in any glTF viewer, Blender or three.js.
//!
//! The JSON document is built with the `gltf` crate's typed schema (`gltf::json`) and framed by
//! its GLB writer, so the file is valid by construction; this crate only lays out the buffers.
//!
//! Layout of a scene (node names are stable; tests and tools may rely on them):
//!
//! ```text
//! shapegrasp                 root: turns the project's Z-up world into glTF's Y-up
//! ├── cloud                  points (mode POINTS), vertex colours
//! ├── completion             the completed mesh (translucent)
//! ├── truth                  the true mesh
//! └── grasps
//!     ├── grasp 1 q=0.83 ... palm pose of the best grasp
//!     │   ├── <link name>    one node per hand link with collision proxies, its pose in the palm frame
//!     │   └── ...
//!     └── grasp 2 ...
//! ```
//!
//! Coordinates stay in metres. The hand is drawn from its collision proxies (spheres, capsules,
//! boxes), the geometry the planner and the simulator use; each link's triangles are stored once
//! and shared by every grasp (only the material differs).
//!
//! # Example
//!
//! ```
//! use shapegrasp_export::{Rgba, SceneBuilder};
//! use shapegrasp_geometry::{math::Vec3, primitives};
//!
//! let mut scene = SceneBuilder::new();
//! scene.add_points("cloud", &[Vec3::ZERO, Vec3::X], Rgba::GREY)?;
//! scene.add_mesh("truth", &primitives::cuboid(Vec3::splat(0.1)), Rgba::GREY)?;
//! let glb = scene.to_glb()?;
//! let doc = gltf::Gltf::from_slice(&glb).expect("a valid glb");
//! assert_eq!(doc.meshes().count(), 2);
//! # Ok::<(), shapegrasp_export::ExportError>(())
//! ```

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use gltf::json;
use json::validation::Checked::Valid;
use json::validation::USize64;
use shapegrasp_geometry::io::atomic_write;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_geometry::mesh::Mesh;
use shapegrasp_hand::Hand;
use shapegrasp_hand::mesh::shape_mesh;
use shapegrasp_planner::format::GraspFile;

/// What can go wrong while building or writing a scene.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// An input cannot be drawn (names the part and the problem).
    #[error("{what}: {message}")]
    Invalid {
        /// The part of the scene (`cloud`, `completion`, `grasp 3`, ...).
        what: String,
        /// The problem.
        message: String,
    },
    /// The scene exceeds what one binary glTF can hold (4 GiB).
    #[error("the scene is {bytes} bytes, more than a binary glTF file can hold (4 GiB)")]
    TooLarge {
        /// Size the file would have.
        bytes: usize,
    },
    /// The hand rejected a configuration.
    #[error("{what}: {source}")]
    Hand {
        /// The grasp.
        what: String,
        /// The hand's error.
        source: shapegrasp_hand::HandError,
    },
    /// Writing the file failed (names the file).
    #[error(transparent)]
    Io(#[from] shapegrasp_geometry::GeometryError),
    /// The glTF library failed to serialise the document.
    #[error("serialising the glTF document: {0}")]
    Gltf(String),
}

/// Result of this crate.
pub type Result<T> = std::result::Result<T, ExportError>;

fn invalid(what: &str, message: impl Into<String>) -> ExportError {
    ExportError::Invalid { what: what.to_string(), message: message.into() }
}

/// A linear RGBA colour (components in [0, 1]; alpha below 1 draws translucent).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rgba(pub [f32; 4]);

impl Rgba {
    /// Neutral grey, opaque.
    pub const GREY: Rgba = Rgba([0.6, 0.6, 0.6, 1.0]);
    /// The object cloud's default: a saturated blue.
    pub const CLOUD: Rgba = Rgba([0.1, 0.35, 0.95, 1.0]);
    /// The completed mesh's default: translucent violet, so the true mesh shows through.
    pub const COMPLETION: Rgba = Rgba([0.55, 0.3, 0.9, 0.5]);
    /// The true mesh's default: opaque light grey.
    pub const TRUTH: Rgba = Rgba([0.8, 0.8, 0.78, 1.0]);

    /// The colour of a grasp whose quality sits at `t` in [0, 1] between the worst (red) and
    /// the best (green) of the grasps drawn, through yellow.
    pub fn quality_ramp(t: f32) -> Rgba {
        let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
        let (r, g) = if t < 0.5 { (1.0, 2.0 * t) } else { (2.0 * (1.0 - t), 1.0) };
        Rgba([r, g, 0.1, 1.0])
    }
}

/// The rotation that turns the project's world (Z up, the table's normal) into glTF's
/// convention (Y up): -90 degrees about X.
pub fn z_up_to_y_up() -> Quat {
    Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2)
}

/// The vertex-position and index accessors of one triangle mesh in the buffer.
type Triangles = (json::Index<json::Accessor>, json::Index<json::Accessor>);

/// Builds a binary glTF scene part by part; [`SceneBuilder::to_glb`] or
/// [`SceneBuilder::write`] finish it.
pub struct SceneBuilder {
    root: json::Root,
    bin: Vec<u8>,
    /// Children of the root node, in insertion order.
    top: Vec<json::Index<json::Node>>,
    /// Materials by colour bits, so equal colours share one material.
    materials: BTreeMap<[u32; 4], json::Index<json::Material>>,
    /// Per hand link, its proxies' vertex and index accessors (shared by every grasp).
    link_geometry: BTreeMap<usize, Option<Triangles>>,
    /// The node that holds the grasps, created with the first grasp.
    grasps_node: Option<json::Index<json::Node>>,
}

impl Default for SceneBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl SceneBuilder {
    /// An empty scene.
    pub fn new() -> Self {
        let mut root = json::Root::default();
        root.asset.generator = Some(format!("shapegrasp {}", env!("CARGO_PKG_VERSION")));
        Self {
            root,
            bin: Vec::new(),
            top: Vec::new(),
            materials: BTreeMap::new(),
            link_geometry: BTreeMap::new(),
            grasps_node: None,
        }
    }

    /// Adds `points` (world, metres) as one point primitive named `name`.
    pub fn add_points(&mut self, name: &str, points: &[Vec3], color: Rgba) -> Result<()> {
        if points.is_empty() {
            return Err(invalid(name, "no points to draw"));
        }
        check_finite(name, points)?;
        let positions = self.push_vec3(points)?;
        let colors = self.push_colors(points.len(), color)?;
        let material = self.material(color);
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Colors(0)), colors);
        let mesh = self.push_mesh(name, attributes, None, material, json::mesh::Mode::Points);
        let node =
            self.root.push(json::Node { mesh: Some(mesh), name: Some(name.into()), ..Default::default() });
        self.top.push(node);
        Ok(())
    }

    /// Adds a triangle mesh (world, metres) named `name`.
    pub fn add_mesh(&mut self, name: &str, mesh: &Mesh, color: Rgba) -> Result<()> {
        if mesh.faces.is_empty() {
            return Err(invalid(name, "the mesh has no triangles"));
        }
        let (positions, indices) = self.push_triangles(name, mesh)?;
        let material = self.material(color);
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        let m = self.push_mesh(name, attributes, Some(indices), material, json::mesh::Mode::Triangles);
        let node =
            self.root.push(json::Node { mesh: Some(m), name: Some(name.into()), ..Default::default() });
        self.top.push(node);
        Ok(())
    }

    /// Adds the hand at configuration `q` (one value per dof) and palm pose `palm` (world) as a
    /// node named `name` that carries the palm pose, with one child per link that has collision
    /// proxies, posed in the palm frame.
    pub fn add_hand(&mut self, name: &str, hand: &Hand, q: &[f32], palm: &Pose, color: Rgba) -> Result<()> {
        if !(palm.translation.is_finite() && palm.rotation.is_finite()) {
            return Err(invalid(name, "the palm pose is not finite"));
        }
        // Link poses relative to the palm frame: forward kinematics at the identity palm pose.
        let poses = hand
            .forward(q, &Pose::IDENTITY)
            .map_err(|source| ExportError::Hand { what: name.into(), source })?;
        let material = self.material(color);
        let mut children = Vec::new();
        for (l, link) in hand.links.iter().enumerate() {
            let Some((positions, indices)) = self.link_accessors(hand, l)? else { continue };
            let mut attributes = BTreeMap::new();
            attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
            let mesh =
                self.push_mesh(&link.name, attributes, Some(indices), material, json::mesh::Mode::Triangles);
            let p = poses[l];
            children.push(self.root.push(json::Node {
                mesh: Some(mesh),
                name: Some(link.name.clone()),
                translation: Some(p.translation.to_array()),
                rotation: Some(json::scene::UnitQuaternion(p.rotation.normalize().to_array())),
                ..Default::default()
            }));
        }
        if children.is_empty() {
            return Err(invalid(
                name,
                format!("hand '{}' has no link with collision proxies to draw", hand.name),
            ));
        }
        let node = self.root.push(json::Node {
            name: Some(name.into()),
            translation: Some(palm.translation.to_array()),
            rotation: Some(json::scene::UnitQuaternion(palm.rotation.normalize().to_array())),
            children: Some(children),
            ..Default::default()
        });
        let parent = match self.grasps_node {
            Some(g) => g,
            None => {
                let g = self.root.push(json::Node {
                    name: Some("grasps".into()),
                    children: Some(Vec::new()),
                    ..Default::default()
                });
                self.top.push(g);
                self.grasps_node = Some(g);
                g
            }
        };
        self.root.nodes[parent.value()].children.get_or_insert_with(Vec::new).push(node);
        Ok(())
    }

    /// Adds the first `top` grasps of `grasps` (best first, as the file holds them) as hands,
    /// coloured by quality from red (worst drawn) to green (best drawn). Returns how many were
    /// drawn. Joints are matched by URDF name, as when a robot executes the file.
    pub fn add_grasps(&mut self, hand: &Hand, grasps: &GraspFile, top: usize) -> Result<usize> {
        let drawn = &grasps.grasps[..top.min(grasps.grasps.len())];
        let qualities: Vec<f64> = drawn.iter().map(|g| g.quality).collect();
        let lo = qualities.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = qualities.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        for (i, g) in drawn.iter().enumerate() {
            let what = format!("grasp {}", i + 1);
            let q = hand
                .config_from_map(&g.joints)
                .map_err(|source| ExportError::Hand { what: what.clone(), source })?;
            let rotation = Quat::from_array(g.orientation);
            if !(rotation.is_finite() && (rotation.length() - 1.0).abs() < 1e-3) {
                return Err(invalid(&what, "orientation is not a unit quaternion"));
            }
            let pose = Pose::from_parts(Vec3::from_array(g.position), rotation.normalize());
            // Equal qualities (or one grasp) are all "best".
            let t = if hi > lo { ((g.quality - lo) / (hi - lo)) as f32 } else { 1.0 };
            let mut name = format!("{what} q={:.3} eps={:.4}", g.quality, g.epsilon);
            if let Some(s) = g.sim_success {
                name.push_str(&format!(" sim={s:.2}"));
            }
            self.add_hand(&name, hand, &q, &pose, Rgba::quality_ramp(t))?;
        }
        Ok(drawn.len())
    }

    /// Finishes the scene as the bytes of a `.glb` file.
    pub fn to_glb(mut self) -> Result<Vec<u8>> {
        if self.top.is_empty() {
            return Err(invalid("scene", "nothing to draw"));
        }
        let root_node = self.root.push(json::Node {
            name: Some("shapegrasp".into()),
            rotation: Some(json::scene::UnitQuaternion(z_up_to_y_up().to_array())),
            children: Some(std::mem::take(&mut self.top)),
            ..Default::default()
        });
        let scene = self.root.push(json::Scene {
            extensions: Default::default(),
            extras: Default::default(),
            name: Some("shapegrasp".into()),
            nodes: vec![root_node],
        });
        self.root.scene = Some(scene);
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.push(json::Buffer {
            byte_length: USize64::from(self.bin.len()),
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            uri: None,
        });
        let text = json::serialize::to_string(&self.root).map_err(|e| ExportError::Gltf(e.to_string()))?;
        // The GLB header stores the file length as u32 and the writer casts without checking:
        // the exact length (12-byte header, two 8-byte chunk headers, the JSON padded to 4).
        let bytes = 12 + 8 + text.len().next_multiple_of(4) + 8 + self.bin.len();
        if u32::try_from(bytes).is_err() {
            return Err(ExportError::TooLarge { bytes });
        }
        let glb = gltf::binary::Glb {
            // `to_writer` computes the real length from the chunks.
            header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
            json: Cow::Owned(text.into_bytes()),
            bin: Some(Cow::Owned(self.bin)),
        };
        let mut out = Vec::new();
        glb.to_writer(&mut out).map_err(|e| ExportError::Gltf(e.to_string()))?;
        Ok(out)
    }

    /// Finishes the scene and writes it to `path` atomically (nothing is left on error).
    pub fn write(self, path: &Path) -> Result<()> {
        let bytes = self.to_glb()?;
        atomic_write(path, |w| w.write_all(&bytes))?;
        Ok(())
    }

    fn material(&mut self, color: Rgba) -> json::Index<json::Material> {
        let key = color.0.map(f32::to_bits);
        if let Some(m) = self.materials.get(&key) {
            return *m;
        }
        let c = color.0.map(|v| if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 });
        let m = self.root.push(json::Material {
            alpha_mode: Valid(if c[3] < 1.0 {
                json::material::AlphaMode::Blend
            } else {
                json::material::AlphaMode::Opaque
            }),
            double_sided: true,
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(c),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(0.8),
                ..Default::default()
            },
            ..Default::default()
        });
        self.materials.insert(key, m);
        m
    }

    fn link_accessors(&mut self, hand: &Hand, link: usize) -> Result<Option<Triangles>> {
        if let Some(a) = self.link_geometry.get(&link) {
            return Ok(*a);
        }
        let mut mesh = Mesh::default();
        for s in &hand.links[link].shapes {
            mesh.append(&shape_mesh(s));
        }
        let a = if mesh.faces.is_empty() {
            None
        } else {
            Some(self.push_triangles(&hand.links[link].name, &mesh)?)
        };
        self.link_geometry.insert(link, a);
        Ok(a)
    }

    fn push_triangles(&mut self, name: &str, mesh: &Mesh) -> Result<Triangles> {
        check_finite(name, &mesh.vertices)?;
        let n = mesh.vertices.len();
        if let Some((f, bad)) = mesh
            .faces
            .iter()
            .enumerate()
            .find_map(|(f, t)| t.iter().find(|&&i| i as usize >= n).map(|i| (f, *i)))
        {
            return Err(invalid(
                name,
                format!("face {f} refers to vertex {bad}, but there are only {n} vertices"),
            ));
        }
        let positions = self.push_vec3(&mesh.vertices)?;
        let offset = self.bin.len();
        for t in &mesh.faces {
            for i in t {
                self.bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        let view = self.push_view(offset, json::buffer::Target::ElementArrayBuffer);
        let indices = self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(3 * mesh.faces.len()),
            component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::U32)),
            extensions: Default::default(),
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Scalar),
            min: None,
            max: None,
            name: None,
            normalized: false,
            sparse: None,
        });
        Ok((positions, indices))
    }

    /// Appends `points` as a VEC3 float accessor with the min/max bounds glTF requires.
    fn push_vec3(&mut self, points: &[Vec3]) -> Result<json::Index<json::Accessor>> {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let offset = self.bin.len();
        for p in points {
            lo = lo.min(*p);
            hi = hi.max(*p);
            for c in p.to_array() {
                self.bin.extend_from_slice(&c.to_le_bytes());
            }
        }
        let view = self.push_view(offset, json::buffer::Target::ArrayBuffer);
        Ok(self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(points.len()),
            component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::F32)),
            extensions: Default::default(),
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Vec3),
            min: Some(json::Value::from(lo.to_array().to_vec())),
            max: Some(json::Value::from(hi.to_array().to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        }))
    }

    /// Appends one RGBA colour per vertex (unsigned bytes, normalised: a quarter of floats).
    fn push_colors(&mut self, n: usize, color: Rgba) -> Result<json::Index<json::Accessor>> {
        let bytes =
            color.0.map(|v| (if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 } * 255.0).round() as u8);
        let offset = self.bin.len();
        for _ in 0..n {
            self.bin.extend_from_slice(&bytes);
        }
        let view = self.push_view(offset, json::buffer::Target::ArrayBuffer);
        Ok(self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(n),
            component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::U8)),
            extensions: Default::default(),
            extras: Default::default(),
            type_: Valid(json::accessor::Type::Vec4),
            min: None,
            max: None,
            name: None,
            normalized: true,
            sparse: None,
        }))
    }

    /// A buffer view over the bytes appended since `offset` (all data is 4-byte aligned:
    /// floats, u32 indices and RGBA8 colours are each a multiple of 4 bytes).
    fn push_view(&mut self, offset: usize, target: json::buffer::Target) -> json::Index<json::buffer::View> {
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(self.bin.len() - offset),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            extensions: Default::default(),
            extras: Default::default(),
            name: None,
            target: Some(Valid(target)),
        })
    }

    fn push_mesh(
        &mut self,
        name: &str,
        attributes: BTreeMap<json::validation::Checked<json::mesh::Semantic>, json::Index<json::Accessor>>,
        indices: Option<json::Index<json::Accessor>>,
        material: json::Index<json::Material>,
        mode: json::mesh::Mode,
    ) -> json::Index<json::Mesh> {
        self.root.push(json::Mesh {
            extensions: Default::default(),
            extras: Default::default(),
            name: Some(name.into()),
            primitives: vec![json::mesh::Primitive {
                attributes,
                extensions: Default::default(),
                extras: Default::default(),
                indices,
                material: Some(material),
                mode: Valid(mode),
                targets: None,
            }],
            weights: None,
        })
    }
}

fn check_finite(what: &str, points: &[Vec3]) -> Result<()> {
    match points.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(invalid(what, format!("vertex {i} has a non-finite coordinate"))),
        None => Ok(()),
    }
}

/// What a result scene holds; every part but the grasps is optional.
#[derive(Clone, Copy, Debug)]
pub struct ResultScene<'a> {
    /// The segmented object cloud (world).
    pub cloud: Option<&'a [Vec3]>,
    /// The completed mesh (world).
    pub completion: Option<&'a Mesh>,
    /// The true mesh, when known (world).
    pub truth: Option<&'a Mesh>,
    /// The grasps, best first, and the hand that executes them.
    pub grasps: Option<(&'a Hand, &'a GraspFile)>,
    /// How many of the grasps to draw.
    pub top: usize,
}

impl ResultScene<'_> {
    /// Builds the scene with the default colours (see [`Rgba`]); parts that are `None` are left
    /// out, and an empty cloud or mesh is an error (it would draw nothing where something is
    /// expected).
    pub fn build(&self) -> Result<SceneBuilder> {
        let mut s = SceneBuilder::new();
        if let Some(c) = self.cloud {
            s.add_points("cloud", c, Rgba::CLOUD)?;
        }
        if let Some(m) = self.completion {
            s.add_mesh("completion", m, Rgba::COMPLETION)?;
        }
        if let Some(m) = self.truth {
            s.add_mesh("truth", m, Rgba::TRUTH)?;
        }
        if let Some((hand, grasps)) = self.grasps {
            s.add_grasps(hand, grasps, self.top)?;
        }
        Ok(s)
    }

    /// Builds the scene and writes it to `path` as binary glTF, atomically.
    pub fn write(&self, path: &Path) -> Result<()> {
        self.build()?.write(path)
    }
}
