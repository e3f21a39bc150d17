//! `shapegrasp mesh watertight IN OUT`: an open box comes out closed; a broken input leaves no file.

use std::process::Command;

use shapegrasp_geometry::io::{load_mesh, save_mesh};
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::{primitives, topology};

fn shapegrasp(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp")).args(args).output().expect("run shapegrasp")
}

#[test]
fn open_box_comes_out_closed() {
    let dir = tempfile::tempdir().unwrap();
    let mut open = primitives::cuboid(Vec3::new(0.1, 0.08, 0.06));
    open.faces.truncate(10);
    let input = dir.path().join("open.obj");
    save_mesh(&input, &open).unwrap();
    assert!(!topology::is_watertight(&load_mesh(&input).unwrap()));
    let out = dir.path().join("closed.ply");
    let args = [input.to_str().unwrap(), out.to_str().unwrap(), "--resolution", "64", "--views", "12"];
    let o = shapegrasp(&[&["mesh", "watertight"][..], &args].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["watertight"], true, "{j}");
    let m = load_mesh(&out).unwrap();
    assert!(topology::is_watertight(&m));
    // Same place and size as the input (to the thickening of the walls: ~1 cell of 1/56 of 0.1 m).
    let (a, b) = (m.aabb().unwrap(), open.aabb().unwrap());
    assert!(
        (a.min - b.min).abs().max_element() < 0.004 && (a.max - b.max).abs().max_element() < 0.004,
        "{a:?}"
    );

    // A broken input: one error line naming the file, no output.
    std::fs::write(&input, b"v 0 0 0\nf 1 2 3\n").unwrap();
    let bad = dir.path().join("bad.ply");
    let o = shapegrasp(&["mesh", "watertight", input.to_str().unwrap(), bad.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("open.obj") && err.lines().count() == 1, "{err}");
    assert!(!bad.exists());
}
