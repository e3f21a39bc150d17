//! End-to-end: `mesh iso` on an analytic sphere grid, then `eval shape` on the result.

use std::path::Path;
use std::process::Command;

use shapegrasp_geometry::io::{load_mesh, npy};
use shapegrasp_geometry::math::Vec3;

fn shapegrasp(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp")).args(args).output().expect("run shapegrasp")
}

/// Signed-distance-like sphere field (positive inside), radius `r`, on n^3 samples in [-1, 1]^3.
fn write_sphere_grid(path: &Path, n: usize, r: f32, centre: Vec3) {
    let c = |i: usize| -1.0 + 2.0 * i as f32 / (n - 1) as f32;
    let mut v = Vec::with_capacity(n * n * n);
    for x in 0..n {
        for y in 0..n {
            for z in 0..n {
                v.push(r - (Vec3::new(c(x), c(y), c(z)) - centre).length());
            }
        }
    }
    npy::write_npy(path, &[n, n, n], &v).unwrap();
}

#[test]
fn iso_then_eval() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.npy");
    write_sphere_grid(&grid, 48, 0.6, Vec3::ZERO);
    let out = dir.path().join("s.ply");
    let o = shapegrasp(&[
        "mesh",
        "iso",
        "--grid",
        grid.to_str().unwrap(),
        "--level",
        "0",
        "--bounds",
        "-1,-1,-1,1,1,1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m = load_mesh(&out).unwrap();
    let vol = 4.0 / 3.0 * std::f64::consts::PI * 0.6f64.powi(3);
    assert!((m.signed_volume() / vol - 1.0).abs() < 0.02, "volume {}", m.signed_volume());

    // A second sphere shifted by 0.05 along x (normalised: 0.05 / 1.2).
    let grid2 = dir.path().join("g2.npy");
    write_sphere_grid(&grid2, 48, 0.6, Vec3::new(0.05, 0.0, 0.0));
    let out2 = dir.path().join("s2.obj");
    let o = shapegrasp(&[
        "mesh",
        "iso",
        "--grid",
        grid2.to_str().unwrap(),
        "--level",
        "0",
        "--bounds",
        "-1,-1,-1,1,1,1",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let eval = |pred: &Path| -> serde_json::Value {
        let o = shapegrasp(&[
            "eval",
            "shape",
            "--pred",
            pred.to_str().unwrap(),
            "--gt",
            out.to_str().unwrap(),
            "--n-points",
            "20000",
            "--n-volume",
            "100000",
            "--seed",
            "3",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let same = eval(&out);
    for k in ["iou", "precision", "recall", "f1", "surface_f1"] {
        assert_eq!(same[k].as_f64(), Some(1.0), "{k}: {same}");
    }
    assert!((same["normal_consistency"].as_f64().unwrap() - 1.0).abs() < 1e-6, "{same}");
    assert_eq!(same["chamfer_l1"].as_f64(), Some(0.0));
    let shifted = eval(&out2);
    let iou = shifted["iou"].as_f64().unwrap();
    // Two unit-diameter spheres 0.05/1.2 apart: lens volume ratio, IoU = (1 - 3d/4 + d^3/16) / (1 + 3d/4 - d^3/16), d = shift / radius.
    let d = (0.05 / 1.2) / 0.5;
    let lens = 1.0 - 0.75 * d + d * d * d / 16.0;
    let expect = lens / (2.0 - lens);
    assert!((iou - expect).abs() < 0.01, "iou {iou} vs {expect}");
    let cd = shifted["chamfer_l1"].as_f64().unwrap();
    assert!(cd > 0.01 && cd < 0.04, "{shifted}");

    // An empty prediction (a PLY without faces) scores the worst case, as in ONet.
    let empty = dir.path().join("empty.ply");
    std::fs::write(
        &empty,
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\n\
         element face 0\nproperty list uchar int vertex_indices\nend_header\n",
    )
    .unwrap();
    let e = eval(&empty);
    for (k, v) in [("iou", 0.0), ("f1", 0.0), ("surface_f1", 0.0), ("normal_consistency", -1.0)] {
        assert_eq!(e[k].as_f64(), Some(v), "{k}: {e}");
    }
    for k in ["chamfer_l1", "accuracy", "completeness"] {
        assert!((e[k].as_f64().unwrap() - 3f64.sqrt()).abs() < 1e-12, "{k}: {e}");
    }
}

#[test]
fn iso_errors_leave_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.npy");
    write_sphere_grid(&grid, 8, 0.5, Vec3::ZERO);
    let out = dir.path().join("s.ply");
    for (bounds, level, what) in
        [("0,0,0,1,1", "0", "bounds"), ("0,0,0,1,1,1", "5", "level"), ("0,0,0,0,1,1", "0", "bounds")]
    {
        let o = shapegrasp(&[
            "mesh",
            "iso",
            "--grid",
            grid.to_str().unwrap(),
            "--level",
            level,
            "--bounds",
            bounds,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.trim().lines().count() == 1 && err.starts_with("error:") && err.contains(what), "{err}");
        assert!(!out.exists());
    }
    // A 2-D array is rejected naming the file.
    let flat = dir.path().join("flat.npy");
    npy::write_npy(&flat, &[4, 4], &[0.0f32; 16]).unwrap();
    let o = shapegrasp(&[
        "mesh",
        "iso",
        "--grid",
        flat.to_str().unwrap(),
        "--level",
        "0",
        "--bounds",
        "0,0,0,1,1,1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("flat.npy"));
    assert!(!out.exists());
}
