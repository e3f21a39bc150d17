//! STL reading (ASCII and binary).
//!
//! Hand-written rather than stl_io 0.11, because stl_io decides ASCII vs binary by a `"solid "`
//! prefix (binary files whose 80-byte header starts with "solid" are common and would be misread;
//! a bare `solid` line is refused), allocates a `String` per token, and its indexed conversion
//! panics on NaN coordinates. Here a file is binary when its length is exactly
//! `84 + 50 * count`, else ASCII when it starts with `solid`. Every facet gets three vertices of
//! its own; cleaning merges the shared ones.

use std::path::Path;

use super::RawMesh;
use crate::error::{GeometryError, Result};
use crate::math::Vec3;

pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        if 84 + 50 * count == bytes.len() as u64 {
            return Ok(binary(bytes, count as usize));
        }
    }
    let head = &bytes[..bytes.len().min(5)];
    if head.eq_ignore_ascii_case(b"solid") {
        return ascii(bytes, path);
    }
    if bytes.len() >= 84 {
        let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        return Err(GeometryError::parse(
            path,
            format!(
                "binary STL declares {count} triangles ({} bytes) but the file has {} bytes (truncated?)",
                84 + 50 * count,
                bytes.len()
            ),
        ));
    }
    Err(GeometryError::parse(path, format!("not an STL file (only {} bytes, no 'solid')", bytes.len())))
}

fn binary(bytes: &[u8], count: usize) -> RawMesh {
    let mut vertices = Vec::with_capacity(3 * count);
    let f = |b: &[u8], o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    for rec in bytes[84..].chunks_exact(50) {
        for k in 0..3 {
            let o = 12 + 12 * k;
            vertices.push(Vec3::new(f(rec, o), f(rec, o + 4), f(rec, o + 8)));
        }
    }
    let faces = (0..count as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    RawMesh { vertices, faces }
}

fn ascii(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| GeometryError::parse(path, format!("ASCII STL is not valid text: {e}")))?;
    let mut vertices = Vec::new();
    let mut in_facet = 0usize; // vertices seen in the current facet
    let mut facets = 0usize;
    let mut ended = false;
    for (ln, line) in text.lines().enumerate() {
        let mut w = line.split_ascii_whitespace();
        let Some(kw) = w.next() else { continue };
        let err = |m: &str| GeometryError::parse(path, format!("line {}: {m}", ln + 1));
        match kw.to_ascii_lowercase().as_str() {
            "solid" | "outer" | "endloop" => {}
            "facet" => {
                if in_facet != 0 {
                    return Err(err("'facet' inside a facet"));
                }
            }
            "vertex" => {
                let mut c = [0f32; 3];
                for x in &mut c {
                    *x = w
                        .next()
                        .and_then(|t| t.parse().ok())
                        .ok_or_else(|| err("expected 'vertex x y z' with three numbers"))?;
                }
                vertices.push(Vec3::from_array(c));
                in_facet += 1;
                if in_facet > 3 {
                    return Err(err("facet with more than 3 vertices"));
                }
            }
            "endfacet" => {
                if in_facet != 3 {
                    return Err(err(&format!("facet has {in_facet} vertices, expected 3")));
                }
                in_facet = 0;
                facets += 1;
            }
            "endsolid" => {
                ended = true;
                // Files with several solids: keep reading.
            }
            other => return Err(err(&format!("unexpected keyword '{other}'"))),
        }
    }
    if in_facet != 0 {
        return Err(GeometryError::parse(path, "truncated ASCII STL (file ends inside a facet)"));
    }
    if !ended {
        return Err(GeometryError::parse(path, "truncated ASCII STL (no 'endsolid')"));
    }
    let faces = (0..facets as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    Ok(RawMesh { vertices, faces })
}
