//! Property tests (proptest) of the readers and of the grid and occupancy code on random and
//! degenerate input: empty, NaN, huge, duplicated. No input may panic; an accepted mesh holds
//! the loader's guarantees; errors name the file. Case counts are fixed and small and the seed
//! is fixed, so the run is bounded (about a second each in release) and reproducible.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use shapegrasp_geometry::io::npy::parse_npy;
use shapegrasp_geometry::io::{MeshFormat, mesh_from_bytes};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::mesh::MAX_COORDINATE;
use shapegrasp_geometry::nn::PointGrid;
use shapegrasp_geometry::{Mesh, Occupancy, primitives};

fn config(cases: u32) -> Config {
    // SHAPEGRASP_FUZZ_SCALE=K multiplies every case count (the long run outside CI in
    // docs/RESULTS.md); CI runs the counts as written.
    let scale =
        std::env::var("SHAPEGRASP_FUZZ_SCALE").ok().and_then(|v| v.parse::<u32>().ok()).unwrap_or(1).max(1);
    Config {
        cases: cases.saturating_mul(scale),
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(19),
        ..Config::default()
    }
}

fn fixture(name: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tests").join(name)).unwrap()
}

/// One edit of a byte string: overwrite, insert or delete at a position (modulo the length).
#[derive(Clone, Debug)]
enum Edit {
    Set(usize, u8),
    Insert(usize, u8),
    Delete(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Set(i, b)),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Insert(i, b)),
        any::<usize>().prop_map(Edit::Delete),
    ]
}

fn apply(mut bytes: Vec<u8>, edits: &[Edit], keep: usize) -> Vec<u8> {
    for e in edits {
        let n = bytes.len().max(1);
        match *e {
            Edit::Set(i, b) if !bytes.is_empty() => bytes[i % n] = b,
            Edit::Insert(i, b) => bytes.insert(i % (bytes.len() + 1), b),
            Edit::Delete(i) if !bytes.is_empty() => {
                bytes.remove(i % n);
            }
            _ => {}
        }
    }
    bytes.truncate(keep);
    bytes
}

/// The loader's guarantees on an accepted mesh.
fn check_mesh(m: &Mesh) -> Result<(), TestCaseError> {
    prop_assert!(!m.faces.is_empty());
    let n = m.vertices.len();
    prop_assert!(m.faces.iter().all(|f| f.iter().all(|&i| (i as usize) < n)));
    prop_assert!(m.vertices.iter().all(|v| v.is_finite() && v.abs().max_element() <= MAX_COORDINATE));
    prop_assert!(m.faces.iter().all(|f| f[0] != f[1] && f[1] != f[2] && f[0] != f[2]));
    Ok(())
}

/// A value from a small set that covers the degenerate cases and plain numbers.
fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -2.0f64..2.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e30),
        1 => Just(-1e13),
        1 => Just(0.0),
        1 => Just(1e6),
    ]
}

proptest! {
    #![proptest_config(config(400))]

    /// Each fixture (PLY, OBJ, STL, OFF) with random edits and a random cut: a mesh meeting the
    /// guarantees or an error naming the file, never a panic.
    #[test]
    fn mesh_readers_survive_edited_files(
        which in 0usize..4,
        edits in prop::collection::vec(edit(), 0..6),
        keep in prop_oneof![Just(usize::MAX), 0usize..4096],
    ) {
        let (name, format) = [
            ("sphere.ply", MeshFormat::Ply),
            ("box.obj", MeshFormat::Obj),
            ("box.stl", MeshFormat::Stl),
            ("box.off", MeshFormat::Off),
        ][which];
        let bytes = apply(fixture(name), &edits, keep);
        match mesh_from_bytes(&bytes, format, Path::new(name)) {
            Ok((m, _)) => check_mesh(&m)?,
            Err(e) => prop_assert!(e.to_string().starts_with(&format!("{name}: ")), "{e}"),
        }
    }

    /// Random bytes in every format.
    #[test]
    fn mesh_readers_survive_random_bytes(which in 0usize..4, bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let format = [MeshFormat::Ply, MeshFormat::Obj, MeshFormat::Stl, MeshFormat::Off][which];
        match mesh_from_bytes(&bytes, format, Path::new("r.bin")) {
            Ok((m, _)) => check_mesh(&m)?,
            Err(e) => prop_assert!(e.to_string().starts_with("r.bin: "), "{e}"),
        }
    }

    /// OBJ text of random vertices (NaN, infinite, huge, duplicated) and faces (out of range,
    /// repeated): accepted exactly when every vertex is finite and within range and a face
    /// indexes real vertices.
    #[test]
    fn obj_of_degenerate_vertices_is_accepted_only_when_valid(
        verts in prop::collection::vec([coordinate(), coordinate(), coordinate()], 0..8),
        faces in prop::collection::vec([1usize..10, 1usize..10, 1usize..10], 0..8),
    ) {
        let mut text = String::new();
        for v in &verts {
            text.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
        }
        for f in &faces {
            text.push_str(&format!("f {} {} {}\n", f[0], f[1], f[2]));
        }
        let r = mesh_from_bytes(text.as_bytes(), MeshFormat::Obj, Path::new("g.obj"));
        let bad_vertex = verts.iter().flatten().any(|x| !(x.is_finite() && (*x as f32).abs() <= MAX_COORDINATE));
        match r {
            Ok((m, _)) => {
                prop_assert!(!bad_vertex, "accepted a bad vertex: {text}");
                check_mesh(&m)?;
            }
            Err(e) => prop_assert!(e.to_string().starts_with("g.obj: "), "{e}"),
        }
    }

    /// A written .npy with random edits: an array whose data length matches its shape, or an
    /// error naming the file.
    #[test]
    fn npy_reader_survives_edited_files(
        n in 0usize..20,
        edits in prop::collection::vec(edit(), 0..6),
        keep in prop_oneof![Just(usize::MAX), 0usize..400],
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.npy");
        let pts: Vec<Vec3> = (0..n).map(|i| Vec3::splat(i as f32)).collect();
        shapegrasp_geometry::io::npy::write_points(&path, &pts).unwrap();
        let bytes = apply(std::fs::read(&path).unwrap(), &edits, keep);
        match parse_npy(&bytes, "p.npy") {
            Ok(a) => prop_assert_eq!(a.len(), a.shape.iter().product::<usize>()),
            Err(e) => prop_assert!(e.to_string().starts_with("p.npy: "), "{e}"),
        }
    }

    /// The nearest-neighbour grid on random sets with duplicates and a wide spread of scales:
    /// the answer is the brute-force minimum; non-finite or overflowing points are errors.
    #[test]
    fn point_grid_matches_brute_force(
        points in prop::collection::vec([coordinate(), coordinate(), coordinate()], 0..40),
        dup in 0usize..3,
        scale in prop_oneof![Just(1.0f32), Just(1e-6), Just(1e4)],
        q in [-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0],
    ) {
        let mut pts: Vec<Vec3> =
            points.iter().map(|p| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) * scale).collect();
        for k in 0..dup.min(pts.len()) {
            pts.push(pts[k]);
        }
        let ok_input = !pts.is_empty() && pts.iter().all(|p| p.is_finite() && p.abs().max_element() <= 1e18);
        match PointGrid::new(&pts) {
            Ok(g) => {
                prop_assert!(ok_input);
                let q = Vec3::from_array(q) * scale;
                let (i, d) = g.nearest(q);
                let brute = pts.iter().map(|p| (*p - q).length_squared()).fold(f32::INFINITY, f32::min);
                prop_assert_eq!(d, brute);
                prop_assert_eq!((pts[i as usize] - q).length_squared(), d);
            }
            Err(_) => prop_assert!(!ok_input),
        }
    }
}

proptest! {
    #![proptest_config(config(48))]

    /// Occupancy of a box anywhere within the supported range, at any size down to a
    /// millimetre and up to the range: the labels of random points are the box's own.
    #[test]
    fn occupancy_of_a_box_is_exact_at_any_scale_and_place(
        exponent in -3.0f32..5.3,
        aspect in prop::array::uniform3(-1.0f32..1.0),
        offset in prop::array::uniform3(-1.0f32..1.0),
        points in prop::collection::vec(prop::array::uniform3(-1.5f32..1.5), 1..200),
    ) {
        // Longest side 1 mm to 200 km, sides within a factor 100 of each other.
        let size = Vec3::from_array(aspect.map(|a| 10f32.powf(exponent + a)));
        // Up to 1000 box sizes from the origin (f32 keeps the box's shape there) and within
        // the supported range.
        let s = size.max_element();
        let centre = Vec3::from_array(offset) * (1000.0 * s).min(0.5 * MAX_COORDINATE - 0.5 * s).max(0.0);
        let mut cube = primitives::cuboid(size);
        for v in &mut cube.vertices {
            *v += centre;
        }
        let occ = Occupancy::new(&cube).unwrap();
        let pts: Vec<Vec3> = points.iter().map(|p| centre + Vec3::from_array(*p) * size).collect();
        let labels = occ.contains(&pts);
        // Points within f32 rounding of a face may go either way: within a thousandth of the
        // box's side, or within a few f32 spacings at the box's distance from the origin (the
        // long run found a point 0.1 mm inside a 0.1 m box 1,509 m away, where one f32 step is
        // 0.12 mm, labelled outside; the winding-number sums there carry several such steps).
        let far = 32.0 * f32::EPSILON * (centre.abs().max_element() + s);
        for ((p, raw), inside) in pts.iter().zip(&points).zip(labels) {
            let raw = Vec3::from_array(*raw);
            let rel = raw.abs().max_element();
            let near_face = (0..3).any(|k| (raw[k].abs() - 0.5).abs() * size[k] <= 1e-3 * size[k] + far);
            if !near_face {
                prop_assert_eq!(inside, rel < 0.5, "{} in box {} at {}", p, size, centre);
            }
        }
    }

    /// Occupancy of random triangle soups (degenerate, duplicated, NaN and huge corners):
    /// an error, or a label for every point with no panic.
    #[test]
    fn occupancy_of_random_soups_never_panics(
        verts in prop::collection::vec([coordinate(), coordinate(), coordinate()], 3..12),
        faces in prop::collection::vec([0u32..12, 0u32..12, 0u32..12], 0..12),
        queries in prop::collection::vec([coordinate(), coordinate(), coordinate()], 0..30),
    ) {
        let m = Mesh {
            vertices: verts.iter().map(|v| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)).collect(),
            faces: faces.clone(),
        };
        if let Ok(occ) = Occupancy::new(&m) {
            let q: Vec<Vec3> = queries.iter().map(|v| Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32)).collect();
            let labels = occ.contains(&q);
            prop_assert_eq!(labels.len(), q.len());
            for (p, l) in q.iter().zip(&labels) {
                if !p.is_finite() {
                    prop_assert!(!l, "non-finite points are outside");
                }
            }
        }
    }
}
