//! Wavefront OBJ reading (tobj) and writing.
//!
//! tobj does the parsing and triangulation (polygons as fans). Its index arithmetic is
//! unchecked for texture-coordinate and normal indices (`f 1/0/0` overflows, which panics in
//! debug builds), so a validation pass over the `f`/`l` lines runs first and rejects any index
//! that does not resolve to an existing entry, naming the file and the line. Materials are never
//! loaded (`mtllib` may name a missing file).

use std::io::Write;
use std::path::Path;

use super::RawMesh;
use crate::error::{GeometryError, Result};
use crate::math::Vec3;
use crate::mesh::{MAX_COORDINATE, Mesh};

/// Checks every face/line index of the text against the numbers of `v`, `vt` and `vn` entries
/// (positive indices against the totals, negative ones relative to the entries read so far,
/// as tobj resolves them), and that every `v` entry is finite: tobj keeps only the positions
/// faces refer to, so a NaN vertex that no face uses would otherwise pass unseen, where the PLY,
/// STL and OFF readers reject it (one rule for every format: a file with a non-finite vertex is
/// corrupt).
fn validate(text: &str, path: &Path) -> Result<()> {
    let mut total = [0usize; 3];
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                // Unparsable numbers are tobj's to report; only parsed non-finite or out-of-range
                // ones are ours (as `Mesh::try_new` judges the referenced ones).
                for x in words.take(3).filter_map(|w| w.parse::<f32>().ok()) {
                    if !x.is_finite() {
                        return Err(GeometryError::NonFiniteVertex { path: path.into(), index: total[0] });
                    }
                    if x.abs() > MAX_COORDINATE {
                        return Err(GeometryError::CoordinateOutOfRange {
                            path: path.into(),
                            index: total[0],
                            value: x,
                            max: MAX_COORDINATE,
                        });
                    }
                }
                total[0] += 1
            }
            Some("vt") => total[1] += 1,
            Some("vn") => total[2] += 1,
            _ => {}
        }
    }
    let mut seen = [0usize; 3];
    let mut face = 0usize;
    for (ln, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => seen[0] += 1,
            Some("vt") => seen[1] += 1,
            Some("vn") => seen[2] += 1,
            Some(kw @ ("f" | "l")) => {
                for tok in words {
                    let parts: Vec<&str> = tok.split('/').collect();
                    if parts.len() > 3 {
                        return Err(GeometryError::parse(
                            path,
                            format!("line {}: malformed face vertex '{tok}'", ln + 1),
                        ));
                    }
                    for (k, p) in parts.iter().enumerate() {
                        if p.is_empty() {
                            continue;
                        }
                        let i: i64 = p.parse().map_err(|_| {
                            GeometryError::parse(
                                path,
                                format!("line {}: malformed face vertex '{tok}'", ln + 1),
                            )
                        })?;
                        if k > 0 && total[k] == 0 {
                            continue; // tobj ignores indices into an empty list
                        }
                        let ok = if i > 0 {
                            (i as u64) <= total[k] as u64
                        } else {
                            i < 0 && i.unsigned_abs() <= seen[k] as u64
                        };
                        if !ok {
                            if k == 0 {
                                return Err(GeometryError::IndexOutOfRange {
                                    path: path.into(),
                                    face,
                                    index: i,
                                    vertex_count: total[0],
                                });
                            }
                            let what = if k == 1 { "texture coordinate" } else { "normal" };
                            return Err(GeometryError::parse(
                                path,
                                format!(
                                    "line {}: {what} index {i} out of range ({} present)",
                                    ln + 1,
                                    total[k]
                                ),
                            ));
                        }
                    }
                }
                if kw == "f" {
                    face += 1;
                }
            }
            _ => {}
        }
    }
    Ok(())
}

pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let text = std::str::from_utf8(bytes)
        .map_err(|e| GeometryError::parse(path, format!("OBJ is not valid UTF-8 text: {e}")))?;
    validate(text, path)?;
    // `..Default::default()` keeps this compiling when another crate enables tobj's optional
    // fields (features `merging`, `reordering`).
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        single_index: false,
        triangulate: true,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let (models, _materials) =
        tobj::load_obj_buf(&mut text.as_bytes(), &options, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| GeometryError::parse(path, format!("malformed OBJ: {e}")))?;
    let mut vertices = Vec::new();
    let mut faces = Vec::new();
    for m in &models {
        let off = vertices.len() as u32;
        let mesh = &m.mesh;
        vertices.extend(mesh.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        let n = mesh.positions.len() / 3;
        for t in mesh.indices.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= n) {
                return Err(GeometryError::parse(path, "malformed OBJ: face index outside its object"));
            }
            faces.push([t[0] + off, t[1] + off, t[2] + off]);
        }
    }
    Ok(RawMesh { vertices, faces })
}

/// Writes `v x y z` and `f a b c` lines (1-based); coordinates in Rust's shortest round-trip
/// notation, so reading gives back the same bits.
pub(crate) fn write(w: &mut dyn Write, mesh: &Mesh) -> std::io::Result<()> {
    writeln!(w, "# shapegrasp: {} vertices, {} faces", mesh.vertices.len(), mesh.faces.len())?;
    for v in &mesh.vertices {
        writeln!(w, "v {} {} {}", v.x, v.y, v.z)?;
    }
    for f in &mesh.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
    }
    Ok(())
}
