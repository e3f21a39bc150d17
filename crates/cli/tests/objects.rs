//! `shapegrasp objects`: files, index and errors from the command line.

use std::process::Command;

fn shapegrasp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp"))
}

#[test]
fn objects_writes_meshes_index_and_preview() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("objs");
    let png = tmp.path().join("p.png");
    let st = shapegrasp()
        .args(["-q", "objects", "--n", "3", "--seed", "9", "--categories", "box,torus", "--out"])
        .arg(&out)
        .arg("--preview")
        .arg(&png)
        .status()
        .unwrap();
    assert!(st.success());
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("index.json")).unwrap()).unwrap();
    let objs = index["objects"].as_array().unwrap();
    let cats: Vec<&str> = objs.iter().map(|o| o["category"].as_str().unwrap()).collect();
    assert_eq!(cats, ["box", "torus", "box"]);
    for o in objs {
        let mesh = shapegrasp_geometry::io::load_mesh(&out.join(o["file"].as_str().unwrap())).unwrap();
        assert!(shapegrasp_geometry::topology::is_watertight(&mesh));
        assert!((mesh.signed_volume() - o["volume"].as_f64().unwrap()).abs() < 1e-3 * mesh.signed_volume());
    }
    assert_eq!(objs[0]["file"], "0000_box.ply");
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
}

#[test]
fn objects_errors_are_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let o = shapegrasp()
        .args(["objects", "--n", "1", "--categories", "teapot", "--out"])
        .arg(tmp.path())
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(err.starts_with("error: unknown object category 'teapot'") && err.lines().count() == 1, "{err}");
    let ycb = tmp.path().join("ycb_16k_ply");
    std::fs::create_dir(&ycb).unwrap();
    std::fs::write(ycb.join("a.ply"), b"x").unwrap();
    let o = shapegrasp().args(["objects", "scan", "--meshes"]).arg(&ycb).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8(o.stderr).unwrap();
    assert!(err.contains("evaluation only"), "{err}");
}
