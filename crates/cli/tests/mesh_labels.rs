//! End-to-end checks of `shapegrasp mesh occupancy` and `shapegrasp mesh queries`.

use std::process::Command;

use shapegrasp_geometry::io::npy::{NpyArray, NpyData, read_npy, read_npz_array, write_points};
use shapegrasp_geometry::io::save_mesh;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;

fn bytes(a: NpyArray) -> Vec<u8> {
    match a.data {
        NpyData::U8(v) => v,
        other => panic!("expected uint8, got {other:?}"),
    }
}

fn shapegrasp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp"))
}

#[test]
fn occupancy_labels_a_box() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("box.ply");
    save_mesh(&mesh, &primitives::cuboid(Vec3::new(2.0, 1.0, 0.5))).unwrap();
    let pts = [Vec3::ZERO, Vec3::new(0.9, 0.4, 0.2), Vec3::new(1.1, 0.0, 0.0), Vec3::new(0.0, 0.0, 0.3)];
    let points = dir.path().join("p.npy");
    write_points(&points, &pts).unwrap();
    let out = dir.path().join("o.npy");
    let st = shapegrasp()
        .args(["mesh", "occupancy", "--mesh"])
        .arg(&mesh)
        .arg("--points")
        .arg(&points)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let o = read_npy(&out).unwrap();
    assert_eq!(o.shape, vec![4]);
    assert_eq!(bytes(o), vec![1, 1, 0, 0]);
    // Broken points file: one-line error naming it, no output.
    std::fs::write(&points, b"not npy").unwrap();
    let bad = dir.path().join("bad.npy");
    let r = shapegrasp()
        .args(["mesh", "occupancy", "--mesh"])
        .arg(&mesh)
        .arg("--points")
        .arg(&points)
        .arg("--out")
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!r.status.success() && !bad.exists());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.lines().any(|l| l.starts_with("error:") && l.contains("p.npy")), "{err}");
}

#[test]
fn queries_write_every_set() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = dir.path().join("ball.ply");
    // Radius 1 around (3, 0, 0): normalised to radius 0.5 at the origin.
    let mut m = primitives::icosphere(1.0, 3);
    m.transform(&shapegrasp_geometry::math::Mat4::from_translation(Vec3::X * 3.0));
    save_mesh(&mesh, &m).unwrap();
    let out = dir.path().join("q.npz");
    let st = shapegrasp()
        .args(["mesh", "queries", "--seed", "5", "--n-uniform", "1001", "--n-per-sigma", "10"])
        .args(["--n-per-ball", "100", "--n-surface", "50", "--radii", "0.5,0.9", "--mesh"])
        .arg(&mesh)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let arr = |n: &str| read_npz_array(&out, n).unwrap();
    assert_eq!(arr("uniform_points").shape, vec![1001, 3]);
    assert_eq!(arr("uniform_occupancies").shape, vec![126]);
    assert_eq!(arr("noisy_points").shape, vec![100, 3]);
    assert_eq!(arr("ball_points").shape, vec![200, 3]);
    assert_eq!(arr("ball_radii").to_f32("r").unwrap(), vec![0.5, 0.9]);
    assert_eq!(arr("surface_normals").shape, vec![50, 3]);
    let c = arr("normalization_center").to_f32("c").unwrap();
    assert!((c[0] - 3.0).abs() < 1e-5 && c[1].abs() < 1e-5);
    // Packed labels agree with |p| < 0.5 away from the surface.
    let p = arr("uniform_points").to_points("p").unwrap();
    let packed = bytes(arr("uniform_occupancies"));
    let mut checked = 0;
    for (i, q) in p.iter().enumerate() {
        let bit = packed[i / 8] & (0x80 >> (i % 8)) != 0;
        if (q.length() - 0.5).abs() > 0.01 {
            assert_eq!(bit, q.length() < 0.5);
            checked += 1;
        }
    }
    assert!(checked > 900);
}
