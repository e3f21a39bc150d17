//! `shapegrasp render | views | cloud` end to end, through the built binary.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_shapegrasp")).args(["-q"]).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn sphere() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tests/sphere.ply").display().to_string()
}

#[test]
fn views_render_and_cloud_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    let (ok, err) =
        run(&["views", "--mesh", &sphere(), "--table", "--n", "2", "--seed", "4", "--out", &d("v")]);
    assert!(ok, "{err}");
    for f in ["v/0000.json", "v/0000.png", "v/0001.json", "v/0001.png"] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    // Rendering the same view with the written camera gives the same depth PNG.
    let (ok, err) = run(&[
        "render",
        "--mesh",
        &sphere(),
        "--table",
        "--camera",
        &d("v/0000.json"),
        "--out",
        &d("r.png"),
        "--normals-out",
        &d("n.png"),
        "--preview-out",
        &d("p.png"),
    ]);
    assert!(ok, "{err}");
    assert_eq!(std::fs::read(d("r.png")).unwrap(), std::fs::read(d("v/0000.png")).unwrap());
    assert!(dir.path().join("n.png").exists() && dir.path().join("p.png").exists());
    // The segmented cloud of the 5 cm sphere lies within its ball (centre 5 cm above the table).
    let (ok, err) = run(&[
        "cloud",
        "--depth",
        &d("r.png"),
        "--camera",
        &d("v/0000.json"),
        "--segment-table",
        "--out",
        &d("c.npy"),
    ]);
    assert!(ok, "{err}");
    let pts = shapegrasp_geometry::io::npy::read_points(&dir.path().join("c.npy")).unwrap();
    assert!(pts.len() > 500, "{} points", pts.len());
    let c = shapegrasp_geometry::math::Vec3::new(0.0, 0.0, 0.05);
    assert!(pts.iter().all(|p| (p.distance(c) - 0.05).abs() < 0.003), "points off the sphere");
    // Issue 19, item 14: the --roi format that the help shows is accepted (the image is 640x480:
    // the whole image as the region gives the same sphere); a malformed one is one error line.
    let cloud = |roi: &str, out: &str| {
        run(&[
            "cloud",
            "--depth",
            &d("r.png"),
            "--camera",
            &d("v/0000.json"),
            "--segment-table",
            "--roi",
            roi,
            "--out",
            &d(out),
        ])
    };
    let (ok, err) = cloud("0,0,640,480", "c2.npy");
    assert!(ok, "{err}");
    assert_eq!(
        shapegrasp_geometry::io::npy::read_points(&dir.path().join("c2.npy")).unwrap().len(),
        pts.len()
    );
    for bad in ["1,2,3", "10,10,5,20"] {
        let (ok, err) = cloud(bad, "c3.npy");
        assert!(!ok && err.contains("--roi") && err.lines().count() == 1, "{bad}: {err}");
        assert!(!dir.path().join("c3.npy").exists());
    }
}

#[test]
fn bad_inputs_give_one_error_line_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).display().to_string();
    std::fs::write(d("cam.json"), r#"{"width": 64, "height": 48, "fx": 50, "fy": 50, "cx": 32}"#).unwrap();
    let (ok, err) = run(&["render", "--mesh", &sphere(), "--camera", &d("cam.json"), "--out", &d("o.png")]);
    assert!(!ok);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: ") && err.contains("cam.json") && err.contains("`cy`"), "{err}");
    assert!(!dir.path().join("o.png").exists());
    // All-zero depth: a clear error, no empty cloud file.
    std::fs::write(d("cam.json"), r#"{"width": 4, "height": 3, "K": [50, 0, 2, 0, 50, 1.5, 0, 0, 1]}"#)
        .unwrap();
    let zero = shapegrasp_sensor::DepthImage::empty(4, 3);
    zero.save(&dir.path().join("z.png"), 0.001).unwrap();
    let (ok, err) = run(&["cloud", "--depth", &d("z.png"), "--camera", &d("cam.json"), "--out", &d("c.ply")]);
    assert!(!ok && err.contains("no valid pixel") && err.contains("z.png"), "{err}");
    assert!(!dir.path().join("c.ply").exists());
}
