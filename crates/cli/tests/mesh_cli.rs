//! `shapegrasp mesh info` and `mesh sample`, run as the built binary in a temporary folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use shapegrasp_geometry::io::npy;
use shapegrasp_geometry::math::Vec3;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tests").join(name)
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp")).current_dir(dir).args(args).output().unwrap()
}

fn stderr_lines(o: &Output) -> Vec<String> {
    String::from_utf8_lossy(&o.stderr).lines().map(String::from).collect()
}

#[test]
fn info_reports_the_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(dir.path(), &["mesh", "info", "--mesh", fixture("sphere.ply").to_str().unwrap()]);
    assert!(o.status.success(), "{:?}", stderr_lines(&o));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(j["vertices"], 642);
    assert_eq!(j["faces"], 1280);
    assert_eq!(j["watertight"], true);
    assert_eq!(j["components"], 1);
    let max = j["bounds"][1].as_array().unwrap();
    assert!(max.iter().all(|x| (x.as_f64().unwrap() - 0.05).abs() < 1e-3), "{max:?}");
    // Icosphere of 1280 faces: area and volume a little under the sphere's.
    let (area, volume) = (j["area"].as_f64().unwrap(), j["volume"].as_f64().unwrap());
    let (a0, v0) = (4.0 * std::f64::consts::PI * 0.0025, 4.0 / 3.0 * std::f64::consts::PI * 1.25e-4);
    assert!(area < a0 && area > 0.98 * a0, "{area}");
    assert!(volume < v0 && volume > 0.98 * v0, "{volume}");
    let o = run(dir.path(), &["mesh", "info", "--mesh", fixture("box.obj").to_str().unwrap()]);
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((j["vertices"].as_u64(), j["faces"].as_u64()), (Some(8), Some(12)));
    assert!((j["volume"].as_f64().unwrap() - 2.4e-4).abs() < 1e-9);
}

#[test]
fn sample_writes_points_and_normals_on_the_box() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = fixture("box.stl");
    let args = ["mesh", "sample", "--mesh", mesh.to_str().unwrap(), "--n", "5000", "--seed", "3"];
    let o = run(dir.path(), &[&args[..], &["--out", "p.npy", "--normals-out", "n.npy"]].concat());
    assert!(o.status.success(), "{:?}", stderr_lines(&o));
    let p = npy::read_points(&dir.path().join("p.npy")).unwrap();
    let n = npy::read_points(&dir.path().join("n.npy")).unwrap();
    assert_eq!((p.len(), n.len()), (5000, 5000));
    let h = Vec3::new(0.05, 0.03, 0.02);
    for (x, nx) in p.iter().zip(&n) {
        // On the box surface, with the outward axis normal of the face it lies on.
        let k = nx.abs().max_position();
        assert!((nx.abs().max_element() - 1.0).abs() < 1e-6);
        assert!((x[k] - h[k] * nx[k].signum()).abs() < 1e-6, "{x} {nx}");
        assert!(x.abs().cmple(h + 1e-6).all());
    }
    // Same seed, same file.
    let o = run(dir.path(), &[&args[..], &["--out", "q.npy"]].concat());
    assert!(o.status.success());
    assert_eq!(
        std::fs::read(dir.path().join("p.npy")).unwrap(),
        std::fs::read(dir.path().join("q.npy")).unwrap()
    );
}

#[test]
fn broken_mesh_fails_with_one_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    for (name, cmd) in [
        ("broken_truncated.ply", "sample"),
        ("broken_nan.obj", "sample"),
        ("broken_index.off", "info"),
        ("broken_garbage.stl", "info"),
    ] {
        let path = fixture(name);
        let mut args = vec!["mesh", cmd, "--mesh", path.to_str().unwrap()];
        if cmd == "sample" {
            args.extend(["--n", "10", "--out", "p.npy", "--normals-out", "n.npy"]);
        }
        let o = run(dir.path(), &args);
        assert!(!o.status.success(), "{name}");
        let lines = stderr_lines(&o);
        assert_eq!(lines.len(), 1, "{name}: {lines:?}");
        assert!(lines[0].starts_with("error: ") && lines[0].contains(name), "{lines:?}");
        assert!(o.stdout.is_empty(), "{name}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "{name}: output left behind");
    }
}
