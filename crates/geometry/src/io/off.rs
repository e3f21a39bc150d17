//! OFF (Object File Format, ASCII) reading.
//!
//! Hand-written: no maintained crate reads OFF, and the format is a few lines. Accepted:
//! an `OFF` header (also `COFF`/`NOFF`-style prefixes, whose extra per-vertex values are
//! skipped), optionally with the counts on the same line; `#` comments; faces as
//! `n i0 .. i(n-1)` with optional trailing colour values.

use std::path::Path;

use super::{RawMesh, push_polygon};
use crate::error::{GeometryError, Result};
use crate::math::Vec3;

pub(crate) fn parse(bytes: &[u8], path: &Path) -> Result<RawMesh> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        GeometryError::parse(path, format!("OFF is not valid text (binary OFF is not supported): {e}"))
    })?;
    // Non-empty, comment-stripped lines with their 1-based numbers.
    let mut lines = text.lines().enumerate().filter_map(|(i, l)| {
        let l = l.split('#').next().unwrap_or("").trim();
        (!l.is_empty()).then_some((i + 1, l))
    });
    let truncated = || GeometryError::parse(path, "truncated OFF file");
    let (hl, header) =
        lines.next().ok_or_else(|| GeometryError::parse(path, "empty file (no OFF header)"))?;
    let mut words = header.split_ascii_whitespace();
    let kw = words.next().unwrap_or("");
    if !kw.ends_with("OFF") || kw.contains('4') || kw.contains('n') {
        return Err(GeometryError::parse(path, format!("line {hl}: expected an 'OFF' header, found '{kw}'")));
    }
    let mut counts: Vec<&str> = words.collect();
    let mut cl = hl;
    if counts.is_empty() {
        let (l, c) = lines.next().ok_or_else(truncated)?;
        counts = c.split_ascii_whitespace().collect();
        cl = l;
    }
    let bad_counts =
        || GeometryError::parse(path, format!("line {cl}: expected 'vertices faces edges' counts"));
    if counts.len() < 2 {
        return Err(bad_counts());
    }
    let nv: usize = counts[0].parse().map_err(|_| bad_counts())?;
    let nf: usize = counts[1].parse().map_err(|_| bad_counts())?;
    // Each vertex and face needs at least one line: bound allocations by the file size.
    let cap = |n: usize| n.min(bytes.len() / 2);
    let mut vertices = Vec::with_capacity(cap(nv));
    for _ in 0..nv {
        let (l, line) = lines.next().ok_or_else(truncated)?;
        let mut c = [0f32; 3];
        let mut w = line.split_ascii_whitespace();
        for x in &mut c {
            *x = w
                .next()
                .and_then(|t| t.parse().ok())
                .ok_or_else(|| GeometryError::parse(path, format!("line {l}: expected a vertex 'x y z'")))?;
        }
        vertices.push(Vec3::from_array(c));
    }
    let mut faces = Vec::with_capacity(cap(nf));
    let mut poly: Vec<i64> = Vec::new();
    for fi in 0..nf {
        let (l, line) = lines.next().ok_or_else(truncated)?;
        let bad = || GeometryError::parse(path, format!("line {l}: expected a face 'n i0 i1 ...'"));
        let mut w = line.split_ascii_whitespace();
        let n: usize = w.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
        poly.clear();
        for _ in 0..n {
            poly.push(w.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?);
        }
        push_polygon(&mut faces, &poly, fi, nv, path)?;
    }
    Ok(RawMesh { vertices, faces })
}
