//! NumPy `.npy` and `.npz` files: the exchange format with Python tools and between subcommands.
//!
//! Writing goes through npyz (numpy-compatible headers, little-endian native dtypes) into
//! [`atomic_write`], so a failed run never leaves a half-written array. Reading is hand-written:
//! the header is a short Python dict literal, and parsing it here lets every malformed file end
//! in a typed error naming the file. (npyz computes the element count of a crafted header with
//! unchecked arithmetic, which panics in debug builds, and trusts the declared header length for
//! its allocation; here the declared sizes are checked against the file's length first.)
//!
//! Arrays are C order (row-major, last axis fastest) in memory; Fortran-order files are
//! transposed on reading. Points are `(N, 3)` arrays, one point per row, in whatever frame and
//! unit the caller uses (metres unless stated).

use std::collections::HashSet;
use std::io::{Cursor, Read, Write};
use std::path::Path;

use npyz::WriterBuilder;

use crate::error::{GeometryError, Result};
use crate::io::{atomic_write, read_bytes};
use crate::math::Vec3;

/// Element types this module reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DType {
    /// `float32` (`<f4`).
    F32,
    /// `float64` (`<f8`).
    F64,
    /// `uint8` (`|u1`); numpy's `bool` (`|b1`) also reads as this (0 or 1).
    U8,
    /// `uint16` (`<u2`): 16-bit depth images (millimetres and similar scaled units).
    U16,
    /// `int32` (`<i4`).
    I32,
    /// `uint32` (`<u4`).
    U32,
    /// `int64` (`<i8`).
    I64,
    /// `uint64` (`<u8`).
    U64,
}

impl DType {
    /// Bytes per element.
    pub fn size(self) -> usize {
        match self {
            DType::U8 => 1,
            DType::U16 => 2,
            DType::F32 | DType::I32 | DType::U32 => 4,
            DType::F64 | DType::I64 | DType::U64 => 8,
        }
    }

    /// numpy's name of the type (`float32`, ...).
    pub fn name(self) -> &'static str {
        match self {
            DType::F32 => "float32",
            DType::F64 => "float64",
            DType::U8 => "uint8",
            DType::U16 => "uint16",
            DType::I32 => "int32",
            DType::U32 => "uint32",
            DType::I64 => "int64",
            DType::U64 => "uint64",
        }
    }
}

/// The elements of an array, flat in C order.
#[derive(Clone, Debug, PartialEq)]
#[allow(missing_docs)] // one variant per element type, named like DType
pub enum NpyData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    U8(Vec<u8>),
    U16(Vec<u16>),
    I32(Vec<i32>),
    U32(Vec<u32>),
    I64(Vec<i64>),
    U64(Vec<u64>),
}

/// An n-dimensional array read from a `.npy` file (or an `.npz` member).
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray {
    /// The shape; the product of its entries is the number of elements (`[]` for a scalar).
    pub shape: Vec<usize>,
    /// The elements in C order.
    pub data: NpyData,
}

impl NpyArray {
    /// The element type.
    pub fn dtype(&self) -> DType {
        match &self.data {
            NpyData::F32(_) => DType::F32,
            NpyData::F64(_) => DType::F64,
            NpyData::U8(_) => DType::U8,
            NpyData::U16(_) => DType::U16,
            NpyData::I32(_) => DType::I32,
            NpyData::U32(_) => DType::U32,
            NpyData::I64(_) => DType::I64,
            NpyData::U64(_) => DType::U64,
        }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        match &self.data {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
            NpyData::U8(v) => v.len(),
            NpyData::U16(v) => v.len(),
            NpyData::I32(v) => v.len(),
            NpyData::U32(v) => v.len(),
            NpyData::I64(v) => v.len(),
            NpyData::U64(v) => v.len(),
        }
    }

    /// Whether the array has no elements.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The elements as `f32` (`float64` rounded), rejecting other types.
    fn floats(&self, context: &str) -> Result<Vec<f32>> {
        match &self.data {
            NpyData::F32(v) => Ok(v.clone()),
            NpyData::F64(v) => Ok(v.iter().map(|&x| x as f32).collect()),
            _ => Err(GeometryError::invalid(
                context,
                format!("expected a float32 or float64 array, found {}", self.dtype().name()),
            )),
        }
    }

    /// The elements as `f32`, converting `float64` (rounding) and rejecting other types and
    /// non-finite values (also `float64` values beyond the `f32` range); `context` names the
    /// source in errors.
    pub fn to_f32(&self, context: &str) -> Result<Vec<f32>> {
        let out = self.floats(context)?;
        if let Some(i) = out.iter().position(|x| !x.is_finite()) {
            return Err(GeometryError::invalid(context, format!("element {i} is not a finite float32")));
        }
        Ok(out)
    }

    /// The array as points: shape `(N, 3)`, `float32` or `float64`, all finite.
    pub fn to_points(&self, context: &str) -> Result<Vec<Vec3>> {
        if self.shape.len() != 2 || self.shape[1] != 3 {
            return Err(GeometryError::invalid(
                context,
                format!("expected an (N, 3) array of points, found shape {:?}", self.shape),
            ));
        }
        let flat = self.floats(context)?;
        if let Some(i) = flat.iter().position(|x| !x.is_finite()) {
            return Err(GeometryError::invalid(
                context,
                format!("point {} has a non-finite coordinate (or one beyond float32)", i / 3),
            ));
        }
        Ok(flat.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
    }
}

/// Element types that can be written to `.npy` (sealed: `f32`, `f64`, `u8`, `i32`, `u32`,
/// `i64`, `u64`).
pub trait Element: npyz::AutoSerialize + Copy + sealed::Sealed {}

mod sealed {
    pub trait Sealed {}
}

macro_rules! element {
    ($($t:ty),*) => {$(
        impl sealed::Sealed for $t {}
        impl Element for $t {}
    )*};
}
element!(f32, f64, u8, u16, i32, u32, i64, u64);

fn check_shape(context: &str, shape: &[usize], len: usize) -> Result<Vec<u64>> {
    let n = shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s));
    if n != Some(len) {
        return Err(GeometryError::invalid(
            context,
            format!("shape {shape:?} does not match the {len} elements given"),
        ));
    }
    Ok(shape.iter().map(|&s| s as u64).collect())
}

/// Streams one array (header and data) to `w`.
fn write_array<T: Element>(w: &mut dyn Write, shape: &[u64], data: &[T]) -> std::io::Result<()> {
    let mut writer = npyz::WriteOptions::new().default_dtype().shape(shape).writer(w).begin_nd()?;
    writer.extend(data.iter().copied())?;
    writer.finish()
}

/// Writes `data` (C order) with `shape` to a `.npy` file, atomically. Fails when the shape does
/// not match the number of elements or the file cannot be written.
pub fn write_npy<T: Element>(path: &Path, shape: &[usize], data: &[T]) -> Result<()> {
    let shape = check_shape(&path.display().to_string(), shape, data.len())?;
    atomic_write(path, |w| write_array(w, &shape, data))
}

/// Writes points as a `float32` `(N, 3)` array.
pub fn write_points(path: &Path, points: &[Vec3]) -> Result<()> {
    let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    write_npy(path, &[points.len(), 3], &flat)
}

/// Reads a `.npy` file.
pub fn read_npy(path: &Path) -> Result<NpyArray> {
    let bytes = read_bytes(path)?;
    parse_npy(&bytes, &path.display().to_string())
}

/// Reads an `(N, 3)` `float32` or `float64` `.npy` file as points; NaN or infinite coordinates
/// are an error naming the file and the point.
pub fn read_points(path: &Path) -> Result<Vec<Vec3>> {
    read_npy(path)?.to_points(&path.display().to_string())
}

/// Builds an `.npz` archive (numpy's `np.savez` layout, uncompressed) in memory and writes it
/// atomically with [`NpzBuilder::write`].
pub struct NpzBuilder {
    zip: npyz::npz::NpzWriter<Cursor<Vec<u8>>>,
    names: HashSet<String>,
}

impl Default for NpzBuilder {
    fn default() -> Self {
        Self::new()
    }
}

impl NpzBuilder {
    /// An empty archive.
    pub fn new() -> Self {
        Self { zip: npyz::npz::NpzWriter::new(Cursor::new(Vec::new())), names: HashSet::new() }
    }

    /// Adds array `name` (numpy reads it as `npz[name]`). Fails for a duplicate name or a shape
    /// that does not match the data.
    pub fn add<T: Element>(&mut self, name: &str, shape: &[usize], data: &[T]) -> Result<&mut Self> {
        let context = format!("npz array '{name}'");
        if name.is_empty() || !self.names.insert(name.to_string()) {
            return Err(GeometryError::invalid(context, "empty or duplicate array name"));
        }
        let shape = check_shape(&context, shape, data.len())?;
        // A fixed entry time (the zip epoch, 1980-01-01): zip's default is the current time,
        // which made the bytes of a file depend on when it was written (same seed, different
        // file; the dataset's determinism test caught it when two runs straddled a second).
        let options = npyz::zip::write::FileOptions::default()
            .compression_method(npyz::zip::CompressionMethod::Stored)
            .last_modified_time(npyz::zip::DateTime::default())
            .large_file(true);
        let io = |e: std::io::Error| GeometryError::invalid(context.clone(), e.to_string());
        let builder = self.zip.array::<T>(name, options).map_err(io)?;
        let mut writer = builder.default_dtype().shape(&shape).begin_nd().map_err(io)?;
        writer.extend(data.iter().copied()).map_err(io)?;
        writer.finish().map_err(io)?;
        Ok(self)
    }

    /// Adds points as a `float32` `(N, 3)` array.
    pub fn add_points(&mut self, name: &str, points: &[Vec3]) -> Result<&mut Self> {
        let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
        self.add(name, &[points.len(), 3], &flat)
    }

    /// Finishes the archive and writes it to `path` atomically.
    pub fn write(mut self, path: &Path) -> Result<()> {
        let cursor = self
            .zip
            .zip_writer()
            .finish()
            .map_err(|e| GeometryError::io(path, std::io::Error::other(e.to_string())))?;
        let bytes = cursor.into_inner();
        atomic_write(path, |w| w.write_all(&bytes))
    }
}

fn open_npz(path: &Path) -> Result<npyz::npz::NpzArchive<Cursor<Vec<u8>>>> {
    let bytes = read_bytes(path)?;
    npyz::npz::NpzArchive::new(Cursor::new(bytes))
        .map_err(|e| GeometryError::parse(path, format!("not a valid .npz (zip) archive: {e}")))
}

/// Names of the arrays in an `.npz` file.
pub fn npz_names(path: &Path) -> Result<Vec<String>> {
    let z = open_npz(path)?;
    let mut names: Vec<String> = z.array_names().map(str::to_string).collect();
    names.sort();
    Ok(names)
}

/// Reads array `name` of an `.npz` file. A missing name is an error listing the names present.
pub fn read_npz_array(path: &Path, name: &str) -> Result<NpyArray> {
    let mut z = open_npz(path)?;
    let context = format!("{} (array '{name}')", path.display());
    let file_name = npyz::npz::file_name_from_array_name(name);
    let zip = z.zip_archive();
    if !zip.file_names().any(|n| n == file_name) {
        let mut names: Vec<String> =
            zip.file_names().filter_map(npyz::npz::array_name_from_file_name).map(String::from).collect();
        names.sort();
        return Err(GeometryError::invalid(
            path.display().to_string(),
            format!("no array '{name}' (arrays: {})", names.join(", ")),
        ));
    }
    let mut member =
        zip.by_name(&file_name).map_err(|e| GeometryError::parse(path, format!("array '{name}': {e}")))?;
    // The declared size bounds what is read, so a crafted archive cannot exhaust memory.
    let declared = member.size();
    let mut bytes = Vec::new();
    (&mut member)
        .take(declared.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| GeometryError::parse(path, format!("array '{name}': {e}")))?;
    parse_npy(&bytes, &context)
}

/// A value in the header dict.
enum Value {
    Str(String),
    Bool(bool),
    Tuple(Vec<u64>),
}

/// A tiny parser for the header's Python dict literal
/// (`{'descr': '<f4', 'fortran_order': False, 'shape': (3, 4), }`).
struct Lit<'a> {
    s: &'a [u8],
    i: usize,
}

impl Lit<'_> {
    fn ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }

    fn eat(&mut self, c: u8) -> bool {
        self.ws();
        if self.s.get(self.i) == Some(&c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn string(&mut self) -> Option<String> {
        self.ws();
        let q = *self.s.get(self.i)?;
        if q != b'\'' && q != b'"' {
            return None;
        }
        let start = self.i + 1;
        let len = self.s[start..].iter().position(|&c| c == q)?;
        self.i = start + len + 1;
        String::from_utf8(self.s[start..start + len].to_vec()).ok()
    }

    fn value(&mut self) -> Option<Value> {
        self.ws();
        let rest = &self.s[self.i..];
        if rest.starts_with(b"True") {
            self.i += 4;
            return Some(Value::Bool(true));
        }
        if rest.starts_with(b"False") {
            self.i += 5;
            return Some(Value::Bool(false));
        }
        if self.eat(b'(') {
            let mut dims = Vec::new();
            loop {
                if self.eat(b')') {
                    return Some(Value::Tuple(dims));
                }
                self.ws();
                let start = self.i;
                while self.i < self.s.len() && self.s[self.i].is_ascii_digit() {
                    self.i += 1;
                }
                let d: u64 = std::str::from_utf8(&self.s[start..self.i]).ok()?.parse().ok()?;
                // numpy writes `3L` in files made by Python 2.
                if self.s.get(self.i) == Some(&b'L') {
                    self.i += 1;
                }
                dims.push(d);
                if !self.eat(b',') && !matches!(self.peek(), Some(b')')) {
                    return None;
                }
            }
        }
        self.string().map(Value::Str)
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.s.get(self.i).copied()
    }

    fn dict(&mut self) -> Option<Vec<(String, Value)>> {
        if !self.eat(b'{') {
            return None;
        }
        let mut out = Vec::new();
        loop {
            if self.eat(b'}') {
                return Some(out);
            }
            let k = self.string()?;
            if !self.eat(b':') {
                return None;
            }
            out.push((k, self.value()?));
            if !self.eat(b',') && !matches!(self.peek(), Some(b'}')) {
                return None;
            }
        }
    }
}

/// Parses a whole `.npy` file held in memory; `context` names it in errors.
pub fn parse_npy(bytes: &[u8], context: &str) -> Result<NpyArray> {
    let bad = |m: String| GeometryError::parse(context, m);
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err(bad(if bytes.len() < 10 && b"\x93NUMPY".starts_with(&bytes[..bytes.len().min(6)]) {
            format!("truncated .npy file ({} bytes)", bytes.len())
        } else {
            "not a .npy file (bad magic bytes)".into()
        }));
    }
    let major = bytes[6];
    let (header_len, start) = match major {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad(format!("truncated .npy file ({} bytes)", bytes.len())));
            }
            (u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize, 12)
        }
        v => return Err(bad(format!("unsupported .npy format version {v}"))),
    };
    let data_start = start + header_len;
    if data_start > bytes.len() {
        return Err(bad(format!(
            "truncated .npy file: header declares {header_len} bytes, file has {}",
            bytes.len()
        )));
    }
    let dict = Lit { s: &bytes[start..data_start], i: 0 }.dict().ok_or_else(|| {
        bad("malformed .npy header (expected a dict with descr, fortran_order, shape)".into())
    })?;
    let (mut descr, mut fortran, mut shape) = (None, None, None);
    for (k, v) in dict {
        match (k.as_str(), v) {
            ("descr", Value::Str(s)) => descr = Some(s),
            ("fortran_order", Value::Bool(b)) => fortran = Some(b),
            ("shape", Value::Tuple(t)) => shape = Some(t),
            ("descr" | "fortran_order" | "shape", _) => {
                return Err(bad(format!("malformed .npy header: bad value for '{k}'")));
            }
            _ => {}
        }
    }
    let (Some(descr), Some(fortran), Some(shape)) = (descr, fortran, shape) else {
        return Err(bad("malformed .npy header: missing descr, fortran_order or shape".into()));
    };
    let (big, code) = match descr.as_bytes().first() {
        Some(b'>') => (true, &descr[1..]),
        Some(b'<' | b'|' | b'=') => (false, &descr[1..]),
        _ => (false, descr.as_str()),
    };
    let dtype = match code {
        "f4" => DType::F32,
        "f8" => DType::F64,
        "u1" | "b1" => DType::U8,
        "u2" => DType::U16,
        "i4" => DType::I32,
        "u4" => DType::U32,
        "i8" => DType::I64,
        "u8" => DType::U64,
        _ => {
            return Err(GeometryError::invalid(
                context,
                format!(
                    "unsupported dtype '{descr}' (supported: float32/64, uint8, bool, uint16, int32/64, uint32/64)"
                ),
            ));
        }
    };
    let shape: Vec<usize> = shape
        .iter()
        .map(|&d| usize::try_from(d).ok())
        .collect::<Option<_>>()
        .ok_or_else(|| bad("shape does not fit in memory".into()))?;
    let count = shape.iter().try_fold(1usize, |a, &s| a.checked_mul(s));
    let nbytes = count.and_then(|c| c.checked_mul(dtype.size()));
    let (Some(count), Some(nbytes)) = (count, nbytes) else {
        return Err(bad(format!("shape {shape:?} is too large")));
    };
    let body = &bytes[data_start..];
    if body.len() < nbytes {
        return Err(bad(format!(
            "truncated .npy file: shape {shape:?} of {} needs {nbytes} data bytes, file has {}",
            dtype.name(),
            body.len()
        )));
    }
    let body = &body[..nbytes];
    macro_rules! decode {
        ($t:ty, $n:literal) => {{
            let mut v: Vec<$t> = body
                .chunks_exact($n)
                .map(|c| {
                    let a: [u8; $n] = c.try_into().unwrap_or([0; $n]);
                    if big { <$t>::from_be_bytes(a) } else { <$t>::from_le_bytes(a) }
                })
                .collect();
            if fortran && shape.len() > 1 {
                v = fortran_to_c(&v, &shape);
            }
            v
        }};
    }
    let data = match dtype {
        DType::F32 => NpyData::F32(decode!(f32, 4)),
        DType::F64 => NpyData::F64(decode!(f64, 8)),
        DType::U8 => NpyData::U8(decode!(u8, 1)),
        DType::U16 => NpyData::U16(decode!(u16, 2)),
        DType::I32 => NpyData::I32(decode!(i32, 4)),
        DType::U32 => NpyData::U32(decode!(u32, 4)),
        DType::I64 => NpyData::I64(decode!(i64, 8)),
        DType::U64 => NpyData::U64(decode!(u64, 8)),
    };
    debug_assert_eq!(count, NpyArray { shape: shape.clone(), data: data.clone() }.len());
    Ok(NpyArray { shape, data })
}

/// Reorders Fortran-order (first axis fastest) elements into C order (last axis fastest).
fn fortran_to_c<T: Copy>(src: &[T], shape: &[usize]) -> Vec<T> {
    let k = shape.len();
    // Fortran strides: stride[0] = 1, stride[j] = stride[j-1] * shape[j-1].
    let mut stride = vec![1usize; k];
    for j in 1..k {
        stride[j] = stride[j - 1] * shape[j - 1];
    }
    let mut idx = vec![0usize; k];
    let mut out = Vec::with_capacity(src.len());
    for _ in 0..src.len() {
        let off: usize = idx.iter().zip(&stride).map(|(i, s)| i * s).sum();
        out.push(src[off]);
        // Increment the C-order multi-index (last axis fastest).
        for j in (0..k).rev() {
            idx[j] += 1;
            if idx[j] < shape[j] {
                break;
            }
            idx[j] = 0;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn npy_bytes<T: Element>(shape: &[usize], data: &[T]) -> Vec<u8> {
        let mut v = Vec::new();
        let shape: Vec<u64> = shape.iter().map(|&s| s as u64).collect();
        write_array(&mut v, &shape, data).unwrap();
        v
    }

    #[test]
    fn npy_round_trip_every_type() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        write_npy(&p, &[2, 3], &[1.5f32, -2.0, 3.25, 4.0, 5.0, f32::MAX]).unwrap();
        let a = read_npy(&p).unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, NpyData::F32(vec![1.5, -2.0, 3.25, 4.0, 5.0, f32::MAX]));
        write_npy(&p, &[3], &[1u8, 0, 255]).unwrap();
        assert_eq!(read_npy(&p).unwrap().data, NpyData::U8(vec![1, 0, 255]));
        write_npy(&p, &[2, 1], &[-7i32, i32::MAX]).unwrap();
        assert_eq!(read_npy(&p).unwrap().data, NpyData::I32(vec![-7, i32::MAX]));
        write_npy(&p, &[2], &[7u32, u32::MAX]).unwrap();
        assert_eq!(read_npy(&p).unwrap().data, NpyData::U32(vec![7, u32::MAX]));
        write_npy(&p, &[2], &[900u16, u16::MAX]).unwrap();
        assert_eq!(read_npy(&p).unwrap().data, NpyData::U16(vec![900, u16::MAX]));
        write_npy(&p, &[1, 1, 2], &[0.1f64, 1e300]).unwrap();
        let a = read_npy(&p).unwrap();
        assert_eq!((a.shape.clone(), a.dtype()), (vec![1, 1, 2], DType::F64));
        assert_eq!(a.data, NpyData::F64(vec![0.1, 1e300]));
        write_npy(&p, &[2], &[-1i64, 1 << 40]).unwrap();
        assert_eq!(read_npy(&p).unwrap().data, NpyData::I64(vec![-1, 1 << 40]));
        write_npy::<f32>(&p, &[0, 3], &[]).unwrap();
        assert!(read_points(&p).unwrap().is_empty());
        // A shape that does not match leaves no file behind.
        let q = dir.path().join("bad.npy");
        assert!(write_npy(&q, &[2, 2], &[1.0f32; 3]).is_err());
        assert!(!q.exists());
    }

    #[test]
    fn points_from_f32_and_f64() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.npy");
        let pts = vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(-0.5, 0.25, 1e-3)];
        write_points(&p, &pts).unwrap();
        assert_eq!(read_points(&p).unwrap(), pts);
        write_npy(&p, &[2, 3], &[1.0f64, 2.0, 3.0, -0.5, 0.25, 1e-3]).unwrap();
        let back = read_points(&p).unwrap();
        assert_eq!(back[1], Vec3::new(-0.5, 0.25, 1e-3f64 as f32));
    }

    #[test]
    fn points_errors_name_file_and_problem() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("p.npy");
        write_npy(&p, &[2, 2], &[1.0f32; 4]).unwrap();
        let e = read_points(&p).unwrap_err().to_string();
        assert!(e.contains("p.npy") && e.contains("(N, 3)"), "{e}");
        write_npy(&p, &[2, 3], &[1u8; 6]).unwrap();
        let e = read_points(&p).unwrap_err().to_string();
        assert!(e.contains("p.npy") && e.contains("uint8"), "{e}");
        write_npy(&p, &[2, 3], &[0.0f32, 0.0, 0.0, 1.0, f32::NAN, 0.0]).unwrap();
        let e = read_points(&p).unwrap_err().to_string();
        assert!(e.contains("p.npy") && e.contains("point 1"), "{e}");
        write_npy(&p, &[1, 3], &[0.0f64, 1e300, 0.0]).unwrap();
        assert!(read_points(&p).unwrap_err().to_string().contains("point 0"));
    }

    #[test]
    fn truncated_and_garbage_files_are_errors() {
        let full = npy_bytes(&[4, 3], &[0.5f32; 12]);
        for cut in 0..full.len() {
            let e = parse_npy(&full[..cut], "cut.npy").unwrap_err().to_string();
            assert!(e.starts_with("cut.npy: "), "{cut}: {e}");
        }
        assert!(parse_npy(&full, "x").is_ok());
        let mut rng = crate::rng::seeded(3);
        for len in [0usize, 1, 9, 10, 64, 300] {
            for _ in 0..50 {
                let mut b: Vec<u8> = (0..len).map(|_| rand::RngExt::random::<u8>(&mut rng)).collect();
                assert!(parse_npy(&b, "r").is_err());
                // Valid magic and version with a random header.
                if len >= 10 {
                    b[..8].copy_from_slice(b"\x93NUMPY\x01\x00");
                    let _ = parse_npy(&b, "r");
                }
            }
        }
        // Byte-level corruption of a valid file never panics.
        for i in 0..full.len() {
            for x in [0u8, b'(', b')', b'9', b',', 0xff] {
                let mut b = full.clone();
                b[i] = x;
                let _ = parse_npy(&b, "c");
            }
        }
        // A crafted enormous shape is refused, not allocated.
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        let h = b"{'descr': '<f4', 'fortran_order': False, 'shape': (4294967296, 4294967296, 16), }\n";
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h);
        assert!(parse_npy(&b, "big").unwrap_err().to_string().contains("too large"));
    }

    #[test]
    fn fortran_order_and_big_endian() {
        // numpy: np.asfortranarray(np.arange(6, dtype='>f8').reshape(2, 3))
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        let h = b"{'descr': '>f8', 'fortran_order': True, 'shape': (2, 3), }    \n";
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h);
        for x in [0.0f64, 3.0, 1.0, 4.0, 2.0, 5.0] {
            b.extend_from_slice(&x.to_be_bytes());
        }
        let a = parse_npy(&b, "f").unwrap();
        assert_eq!(a.shape, vec![2, 3]);
        assert_eq!(a.data, NpyData::F64(vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
    }

    #[test]
    fn npz_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("q.npz");
        let pts = vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.0)];
        let mut z = NpzBuilder::new();
        z.add_points("points", &pts).unwrap();
        z.add("occupancies", &[2], &[1u8, 0]).unwrap();
        z.add("grid", &[2, 2, 2], &[0.5f32; 8]).unwrap();
        assert!(z.add("grid", &[1], &[0u8]).is_err());
        z.write(&p).unwrap();
        assert_eq!(npz_names(&p).unwrap(), vec!["grid", "occupancies", "points"]);
        assert_eq!(read_npz_array(&p, "points").unwrap().to_points("p").unwrap(), pts);
        assert_eq!(read_npz_array(&p, "occupancies").unwrap().data, NpyData::U8(vec![1, 0]));
        assert_eq!(read_npz_array(&p, "grid").unwrap().shape, vec![2, 2, 2]);
        let e = read_npz_array(&p, "normals").unwrap_err().to_string();
        assert!(e.contains("q.npz") && e.contains("no array 'normals'") && e.contains("points"), "{e}");
        // Truncated archives are errors naming the file.
        let full = std::fs::read(&p).unwrap();
        let t = dir.path().join("t.npz");
        for cut in (0..full.len()).step_by(7) {
            std::fs::write(&t, &full[..cut]).unwrap();
            let e = read_npz_array(&t, "points").unwrap_err().to_string();
            assert!(e.contains("t.npz"), "{cut}: {e}");
        }
    }

    /// The bytes depend on the arrays only, not on the time of writing: every entry carries the
    /// zip epoch (zip's default stamps the current time).
    #[test]
    fn npz_entries_carry_a_fixed_time() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npz");
        let mut z = NpzBuilder::new();
        z.add("x", &[3], &[1.0f32, 2.0, 3.0]).unwrap();
        z.add("y", &[1], &[7u8]).unwrap();
        z.write(&p).unwrap();
        let mut zip = npyz::zip::ZipArchive::new(std::fs::File::open(&p).unwrap()).unwrap();
        for i in 0..zip.len() {
            let e = zip.by_index(i).unwrap();
            let t = e.last_modified();
            assert_eq!(
                (t.year(), t.month(), t.day(), t.hour(), t.minute(), t.second()),
                (1980, 1, 1, 0, 0, 0)
            );
        }
    }

    /// numpy reads what we write, and we read what numpy writes (skipped without numpy).
    #[test]
    fn numpy_agrees() {
        let ok = std::process::Command::new("python3").args(["-c", "import numpy"]).output();
        if !ok.map(|o| o.status.success()).unwrap_or(false) {
            eprintln!("skipping numpy_agrees: python3 with numpy is not available");
            return;
        }
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        write_npy(&d.join("f.npy"), &[2, 3], &[1.5f32, -2.0, 3.25, 4.0, 5.0, 6.0]).unwrap();
        write_npy(&d.join("u.npy"), &[3], &[1u8, 0, 255]).unwrap();
        write_npy(&d.join("i.npy"), &[2], &[-7i32, 9]).unwrap();
        write_npy(&d.join("d.npy"), &[1, 2], &[0.1f64, -1e300]).unwrap();
        let mut z = NpzBuilder::new();
        z.add_points("points", &[Vec3::new(1.0, 2.0, 3.0)]).unwrap();
        z.add("occ", &[1], &[1u8]).unwrap();
        z.write(&d.join("z.npz")).unwrap();
        let script = r#"
import numpy as np, sys
d = sys.argv[1]
f = np.load(d + '/f.npy'); assert f.dtype == np.float32 and f.shape == (2, 3) and f[0, 2] == 3.25
u = np.load(d + '/u.npy'); assert u.dtype == np.uint8 and list(u) == [1, 0, 255]
i = np.load(d + '/i.npy'); assert i.dtype == np.int32 and list(i) == [-7, 9]
x = np.load(d + '/d.npy'); assert x.dtype == np.float64 and x[0, 1] == -1e300
z = np.load(d + '/z.npz'); assert sorted(z.files) == ['occ', 'points'] and z['points'][0, 2] == 3.0
np.save(d + '/np_pts.npy', np.array([[0.5, 1.5, 2.5], [3, 4, 5]], dtype=np.float64))
np.save(d + '/np_fortran.npy', np.asfortranarray(np.arange(6, dtype=np.float32).reshape(2, 3)))
np.save(d + '/np_bool.npy', np.array([True, False]))
np.savez_compressed(d + '/np_z.npz', points=np.ones((4, 3), np.float32), occupancies=np.packbits([1, 0, 1]))
"#;
        let out =
            std::process::Command::new("python3").args(["-c", script, d.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(read_points(&d.join("np_pts.npy")).unwrap()[1], Vec3::new(3.0, 4.0, 5.0));
        let f = read_npy(&d.join("np_fortran.npy")).unwrap();
        assert_eq!(f.data, NpyData::F32(vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0]));
        assert_eq!(read_npy(&d.join("np_bool.npy")).unwrap().data, NpyData::U8(vec![1, 0]));
        let p = read_npz_array(&d.join("np_z.npz"), "points").unwrap();
        assert_eq!(p.to_points("p").unwrap(), vec![Vec3::ONE; 4]);
        assert_eq!(
            read_npz_array(&d.join("np_z.npz"), "occupancies").unwrap().data,
            NpyData::U8(vec![0b1010_0000])
        );
    }
}
