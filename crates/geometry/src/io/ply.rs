//! PLY reading (ply-rs-bw: ASCII, binary little and big endian) and binary writing.
//!
//! ply-rs-bw 4 caps its pre-allocations and reports truncation as errors, so it is used as is,
//! with element types of our own (no per-vertex hash maps). Vertices need `x`, `y`, `z` of any
//! scalar type; faces a list of any integer type named `vertex_indices` or `vertex_index`.
//! Other elements and properties are read and ignored.
//!
//! Writing is hand-written: the binary layout (`float` x y z, `uchar`-counted `int` lists) is
//! fixed and a few lines, where the crate's writer would go through per-element maps.

use std::io::{BufReader, Write};
use std::path::Path;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType};

use super::{RawMesh, push_polygon};
use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::Mesh;

#[derive(Default)]
struct PlyVertex {
    p: [f64; 3],
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

impl PropertyAccess for PlyVertex {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        match scalar(&property) {
            Some(v) => {
                self.p[k] = v;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

#[derive(Default)]
struct PlyFace {
    indices: Vec<i64>,
}

impl PropertyAccess for PlyFace {
    fn new() -> Self {
        Self::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        self.indices = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            _ => return PropertyAccessResult::UnsupportedType,
        };
        PropertyAccessResult::Set
    }
}

/// Any element we do not use.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn is_int(t: &ScalarType) -> bool {
    !matches!(t, ScalarType::Float | ScalarType::Double)
}

pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    parse_with(bytes, path, true)
}

/// [`parse`], where a file without a `face` element (a point cloud) is accepted when
/// `require_faces` is false.
pub(crate) fn parse_with(bytes: &[u8], path: &Path, require_faces: bool) -> Result<RawMesh> {
    // ply-rs-bw chains its causes over several lines; keep the message on one.
    let err = |e: ply_rs_bw::parser::ParseError| {
        let text = e.to_string();
        let one_line: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        GeometryError::parse(path, format!("malformed PLY: {}", one_line.join("; ")))
    };
    let mut reader = Reader::new(BufReader::new(bytes));
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(err)?;
    let vdef = header
        .elements
        .get("vertex")
        .ok_or_else(|| GeometryError::parse(path, "PLY has no 'vertex' element"))?;
    for c in ["x", "y", "z"] {
        match vdef.properties.get(c).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            _ => return Err(GeometryError::parse(path, format!("PLY vertex element has no scalar '{c}'"))),
        }
    }
    match header.elements.get("face") {
        None if require_faces => return Err(GeometryError::NoFaces { path: path.into() }),
        None => {}
        Some(fdef) => {
            let list = ["vertex_indices", "vertex_index"].iter().find_map(|n| fdef.properties.get(*n));
            match list.map(|p| &p.data_type) {
                Some(PropertyType::List(_, t)) if is_int(t) => {}
                _ => {
                    return Err(GeometryError::parse(
                        path,
                        "PLY face element has no integer list 'vertex_indices' (or 'vertex_index')",
                    ));
                }
            }
        }
    }
    let mut vertices = Vec::new();
    let mut polys: Vec<PlyFace> = Vec::new();
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                let v = Parser::<PlyVertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(err)?;
                vertices =
                    v.into_iter().map(|v| Vec3::new(v.p[0] as f32, v.p[1] as f32, v.p[2] as f32)).collect();
            }
            "face" => {
                polys = Parser::<PlyFace>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(err)?;
            }
            _ => {
                Parser::<Skip>::new().read_payload_for_element(&mut reader, def, &header).map_err(err)?;
            }
        }
    }
    let mut faces = Vec::with_capacity(polys.len());
    for (i, f) in polys.iter().enumerate() {
        push_polygon(&mut faces, &f.indices, i, vertices.len(), path)?;
    }
    Ok(RawMesh { vertices, faces })
}

/// Writes binary little-endian PLY: `float` x y z, faces as `uchar`-counted `int` lists.
pub(crate) fn write_binary(w: &mut dyn Write, mesh: &Mesh) -> std::io::Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment written by shapegrasp\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\nelement face {}\n\
         property list uchar int vertex_indices\nend_header\n",
        mesh.vertices.len(),
        mesh.faces.len()
    )?;
    let mut buf = Vec::with_capacity(12 * mesh.vertices.len().max(13 * mesh.faces.len()));
    for v in &mesh.vertices {
        for c in v.to_array() {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    w.write_all(&buf)?;
    buf.clear();
    for f in &mesh.faces {
        buf.push(3);
        for &i in f {
            buf.extend_from_slice(&(i as i32).to_le_bytes());
        }
    }
    w.write_all(&buf)
}
