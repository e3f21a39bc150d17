//! The small test meshes in `assets/tests/` (made by code here), the YCB copies in `assets/ycb/`,
//! and every YCB mesh in `../shared` when that folder is present.
//!
//! Regenerate the fixtures with `SHAPEGRASP_WRITE_FIXTURES=1 cargo test --release -p
//! shapegrasp-geometry --test fixtures`; without it the test checks they are up to date.

use std::path::{Path, PathBuf};

use shapegrasp_geometry::io::{
    self, CleanReport, MeshFormat, load_mesh, load_mesh_with_report, mesh_from_bytes,
};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{GeometryError, Mesh, primitives, topology};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The box of the fixtures: unequal sides (0.1 x 0.06 x 0.04 m), centred at the origin.
fn test_box() -> Mesh {
    primitives::cuboid(Vec3::new(0.1, 0.06, 0.04))
}

const BOX_QUADS: [[u32; 4]; 6] =
    [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];

fn box_obj() -> Vec<u8> {
    let mut s = String::from("# shapegrasp test box, 0.1 x 0.06 x 0.04 m, quads\nmtllib box.mtl\no box\n");
    for v in &test_box().vertices {
        s += &format!("v {} {} {}\n", v.x, v.y, v.z);
    }
    for q in BOX_QUADS {
        s += &format!("f {} {} {} {}\n", q[0] + 1, q[1] + 1, q[2] + 1, q[3] + 1);
    }
    s.into_bytes()
}

fn box_off() -> Vec<u8> {
    let mut s = String::from("OFF\n# shapegrasp test box, 0.1 x 0.06 x 0.04 m\n8 6 12\n");
    for v in &test_box().vertices {
        s += &format!("{} {} {}\n", v.x, v.y, v.z);
    }
    for q in BOX_QUADS {
        s += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]);
    }
    s.into_bytes()
}

fn box_stl() -> Vec<u8> {
    let m = test_box();
    let mut b = vec![0u8; 80];
    let h = b"shapegrasp test box, 0.1 x 0.06 x 0.04 m, binary";
    b[..h.len()].copy_from_slice(h);
    b.extend_from_slice(&(m.faces.len() as u32).to_le_bytes());
    for f in 0..m.faces.len() {
        for v in std::iter::once(m.face_normal(f)).chain(m.triangle(f)) {
            for c in v.to_array() {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

fn saved(mesh: &Mesh, ext: &str) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(format!("m.{ext}"));
    io::save_mesh(&p, mesh).unwrap();
    std::fs::read(p).unwrap()
}

/// Every fixture: name and bytes.
fn fixtures() -> Vec<(&'static str, Vec<u8>)> {
    let sphere = saved(&primitives::icosphere(0.05, 3), "ply");
    let cut = sphere.len() * 2 / 3;
    vec![
        ("sphere.ply", sphere.clone()),
        ("box.obj", box_obj()),
        ("box.stl", box_stl()),
        ("box.off", box_off()),
        ("broken_truncated.ply", sphere[..cut].to_vec()),
        ("broken_nan.obj", b"v 0 0 0\nv 0.1 0 nan\nv 0 0.1 0\nf 1 2 3\n".to_vec()),
        ("broken_index.off", b"OFF\n3 1 0\n0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 7\n".to_vec()),
        ("broken_nofaces.obj", b"# only vertices\nv 0 0 0\nv 0.1 0 0\nv 0 0.1 0\n".to_vec()),
        ("broken_garbage.stl", (0..300u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect()),
    ]
}

#[test]
fn fixtures_are_up_to_date() {
    let dir = repo().join("assets/tests");
    let write = std::env::var_os("SHAPEGRASP_WRITE_FIXTURES").is_some();
    for (name, bytes) in fixtures() {
        let p = dir.join(name);
        if write {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&p, &bytes).unwrap();
        }
        let stored = std::fs::read(&p)
            .unwrap_or_else(|e| panic!("{}: {e} (regenerate, see top of file)", p.display()));
        assert!(stored == bytes, "{name} differs from what the code makes (regenerate, see top of file)");
    }
}

#[test]
fn valid_fixtures_load_with_known_measures() {
    let dir = repo().join("assets/tests");
    let (sphere, r) = load_mesh_with_report(&dir.join("sphere.ply")).unwrap();
    assert_eq!((sphere.vertices.len(), sphere.faces.len()), (642, 1280));
    assert_eq!(r.clean, CleanReport::default());
    assert!(topology::is_watertight(&sphere));
    // An icosphere of 1280 faces holds 98.8 % of the sphere's volume (4/3 pi r^3 = 5.236e-4).
    let v = sphere.signed_volume();
    assert!(v > 0.985 * 5.236e-4 && v < 5.236e-4, "{v}");
    for name in ["box.obj", "box.stl", "box.off"] {
        let m = load_mesh(&dir.join(name)).unwrap();
        assert_eq!((m.vertices.len(), m.faces.len()), (8, 12), "{name}");
        assert!((m.signed_volume() - 2.4e-4).abs() < 1e-10, "{name}");
        assert!((m.area() - 2.0 * (0.006 + 0.004 + 0.0024)).abs() < 1e-9, "{name}");
        assert!(topology::is_watertight(&m), "{name}");
    }
}

#[test]
fn broken_fixtures_give_typed_errors() {
    let dir = repo().join("assets/tests");
    let err = |n: &str| {
        let e = load_mesh(&dir.join(n)).expect_err(n);
        assert!(e.to_string().contains(n), "{e}");
        e
    };
    let e = err("broken_truncated.ply");
    assert!(matches!(e, GeometryError::Parse { .. }), "{e:?}");
    assert!(matches!(err("broken_nan.obj"), GeometryError::NonFiniteVertex { index: 1, .. }));
    // A non-finite or huge vertex that no face uses is rejected too, as in every other format
    // (tobj drops unreferenced positions, so the OBJ reader checks the text itself).
    let unused = |v: &str| {
        let text = format!("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv {v}\nf 1 2 3\n");
        mesh_from_bytes(text.as_bytes(), MeshFormat::Obj, Path::new("u.obj")).unwrap_err()
    };
    assert!(matches!(unused("0 nan 0"), GeometryError::NonFiniteVertex { index: 3, .. }));
    assert!(matches!(unused("0 0 -inf"), GeometryError::NonFiniteVertex { index: 3, .. }));
    assert!(matches!(unused("2e6 0 0"), GeometryError::CoordinateOutOfRange { index: 3, .. }));
    assert!(matches!(err("broken_index.off"), GeometryError::IndexOutOfRange { index: 7, .. }));
    assert!(matches!(err("broken_nofaces.obj"), GeometryError::NoFaces { .. }));
    assert!(matches!(err("broken_garbage.stl"), GeometryError::Parse { .. }));
}

/// Facts about one mesh for the YCB checks: edge report, components, largest extent.
fn facts(m: &Mesh) -> (topology::EdgeReport, usize, f32) {
    (topology::edge_report(m), topology::component_count(m), m.aabb().unwrap().extent().max_element())
}

/// The YCB objects SOURCES.md lists as made of several parts. After cleaning, each has one or
/// two edges where two shells touch (4 faces on the edge: the STL had facets with two
/// coincident corners, dropped as degenerate): closed volumes, but not edge-manifold.
const PINCHED: [&str; 16] = [
    "005", "007", "009", "016", "022", "026", "031", "042", "051", "053", "065-d", "065-g", "065-i", "065-j",
    "071", "073-e",
];

fn pinched(name: &str) -> bool {
    PINCHED.iter().any(|id| name.starts_with(&format!("{id}_")))
}

#[test]
fn ycb_copies_load() {
    let dir = repo().join("assets/ycb");
    for name in ["005_tomato_soup_can.ply", "014_lemon.ply"] {
        let (m, report) = load_mesh_with_report(&dir.join(name)).unwrap();
        let (edges, components, size) = facts(&m);
        assert_eq!(report.file_triangles, 16_384, "{name}");
        assert_eq!(m.faces.len(), 16_384 - report.clean.degenerate_faces, "{name}");
        assert_eq!(edges.is_watertight(), !pinched(name), "{name}: {edges:?}");
        assert!(edges.is_closed_volume() && edges.boundary_edges == 0, "{name}: {edges:?}");
        assert_eq!(components, 1, "{name}");
        assert!(m.signed_volume() > 0.0 && (0.018..=0.333).contains(&size), "{name}");
    }
}

/// Every YCB mesh of ../shared (skipped when absent): all 58 load and enclose a positive
/// volume with no open edge; the 42 that SOURCES.md calls single watertight shells are
/// watertight, the 16 it lists as several parts are closed volumes pinched along an edge; the
/// largest extents lie in SOURCES.md's 0.018-0.333 m.
#[test]
fn every_shared_ycb_mesh_loads() {
    // CI has shared/ beside the clone; SHAPEGRASP_SHARED points elsewhere (a worktree).
    let shared =
        std::env::var_os("SHAPEGRASP_SHARED").map(PathBuf::from).unwrap_or_else(|| repo().join("../shared"));
    let dir = shared.join("assets/ycb_16k_ply");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        eprintln!("skipping: {} is not present (set SHAPEGRASP_SHARED)", dir.display());
        return;
    };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.retain(|p| p.extension().is_some_and(|e| e == "ply"));
    paths.sort();
    let (mut lo, mut hi) = (f32::MAX, 0f32);
    let mut watertight = 0;
    for p in &paths {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let m = load_mesh(p).unwrap_or_else(|e| panic!("{e}"));
        let (edges, _, size) = facts(&m);
        assert!(edges.is_closed_volume() && edges.boundary_edges == 0, "{name}: {edges:?}");
        assert_eq!(edges.is_watertight(), !pinched(&name), "{name}: {edges:?}");
        assert!(m.signed_volume() > 0.0, "{name}");
        watertight += edges.is_watertight() as usize;
        lo = lo.min(size);
        hi = hi.max(size);
    }
    assert_eq!((paths.len(), watertight), (58, 42), "SOURCES.md: 58 objects, 16 of them in several parts");
    // SOURCES.md gives 0.018-0.333 m over the 78 files it converted; of these 58 the largest is
    // 0.310 m (073-g is 0.304, 059_chain 0.310).
    assert!((lo - 0.018).abs() < 0.0005 && hi > 0.3 && hi <= 0.333, "extents {lo}..{hi}");
}
