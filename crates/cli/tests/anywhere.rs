//! The built binary works from any directory (issue 16): run from an empty temporary folder,
//! without SHAPEGRASP_HOME, it finds the shipped weights and hand built into it; a model found
//! nowhere names every place looked; SHAPEGRASP_HOME comes before the built-in copies. Also the
//! flag checks and the no-partial-output rule of `grasp`.

use shapegrasp_geometry::io::npy::read_npy;
use std::path::Path;
use std::process::{Command, Output};

fn shapegrasp(dir: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shapegrasp"));
    c.current_dir(dir).env_remove("SHAPEGRASP_HOME").arg("-q");
    c
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The command fails with one line on stderr; returns it.
fn fails(o: Output) -> String {
    assert!(!o.status.success(), "succeeded: {}", String::from_utf8_lossy(&o.stdout));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(err.trim().lines().count(), 1, "one error line expected: {err}");
    err
}

#[test]
fn demo_complete_grasp_and_plan_run_from_an_empty_folder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let stdout = ok(shapegrasp(d).args(["demo", "--small", "--out", "demo"]));
    assert!(stdout.contains("completion vs truth"), "{stdout}");
    for f in ["depth.png", "camera.json", "cloud.ply", "mesh.ply", "gt_mesh.ply", "grasps.json", "scene.png"]
    {
        assert!(d.join("demo").join(f).is_file(), "{f} missing");
    }
    let view = ["--depth", "demo/depth.png", "--camera", "demo/camera.json"];
    let stdout = ok(shapegrasp(d).arg("complete").args(view).args(["--resolution", "32", "--out", "c"]));
    assert!(stdout.contains("depth -> mesh"), "{stdout}");
    assert!(d.join("c/mesh.ply").is_file() && d.join("c/occupancy.npy").is_file());
    // Carving (the default) only removes occupancy from the network's completion (--no-carve).
    let flags = ["--resolution", "32", "--grid-resolution", "24"];
    ok(shapegrasp(d).arg("complete").args(view).args(flags).args(["--out", "carved"]));
    ok(shapegrasp(d).arg("complete").args(view).args(flags).args(["--no-carve", "--out", "plain"]));
    let grid = |f: &str| read_npy(&d.join(f)).unwrap().to_f32(f).unwrap();
    let (carved, plain) = (grid("carved/occupancy.npy"), grid("plain/occupancy.npy"));
    assert!(carved.iter().zip(&plain).all(|(c, p)| c <= &(p + 1e-6)));
    let occupied = |g: &[f32]| g.iter().filter(|&&p| p > 0.5).count();
    assert!(occupied(&carved) < occupied(&plain), "{} vs {}", occupied(&carved), occupied(&plain));
    let grasp = ["--n", "60", "--top", "3", "--resolution", "32", "--verify", "--out", "g.json"];
    ok(shapegrasp(d).arg("grasp").args(view).args(grasp).args(["--mesh-out", "m.ply"]));
    let g: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("g.json")).unwrap()).unwrap();
    assert_eq!(g["grasps"].as_array().unwrap().len(), 3);
    assert_eq!(g["hand"], "dlr_hand2");
    assert!(d.join("m.ply").is_file());
    let plan = [
        "plan",
        "--mesh",
        "demo/gt_mesh.ply",
        "--n",
        "1",
        "--chains",
        "4",
        "--steps",
        "4",
        "--out",
        "p.json",
    ];
    ok(shapegrasp(d).args(plan));
    assert!(d.join("p.json").is_file());
}

#[test]
fn a_missing_model_names_every_place_looked() {
    let dir = tempfile::tempdir().unwrap();
    let view = ["--depth", "d.png", "--camera", "c.json", "--out", "g.json"];
    let e = fails(
        shapegrasp(dir.path()).arg("grasp").args(view).args(["--model", "models/nothing"]).output().unwrap(),
    );
    assert!(e.contains("grasp model \"nothing\" not found; looked in: models/nothing"), "{e}");
    assert!(e.contains("$SHAPEGRASP_HOME (not set)") && e.contains("built-in models (completion-cpu"), "{e}");
    // The home is searched before the built-in copy: a broken grasp-cpu there is loaded, and
    // the error names its file.
    let home = tempfile::tempdir().unwrap();
    let model = home.path().join("models/grasp-cpu");
    std::fs::create_dir_all(&model).unwrap();
    std::fs::write(model.join("config.json"), "{broken").unwrap();
    let o =
        shapegrasp(dir.path()).env("SHAPEGRASP_HOME", home.path()).arg("grasp").args(view).output().unwrap();
    let e = fails(o);
    assert!(e.contains(&model.join("config.json").display().to_string()), "{e}");
    assert!(!dir.path().join("g.json").exists());
}

#[test]
fn unusable_flags_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let view = ["--depth", "d.png", "--camera", "c.json", "--out", "o"];
    for (args, flag) in [
        (vec!["plan", "--mesh", "m.ply", "--out", "p.json", "--shift", "nan"], "--shift"),
        (vec!["plan", "--mesh", "m.ply", "--out", "p.json", "--mu=-1"], "--mu"),
        ([&["complete"][..], &view, &["--threshold", "2"]].concat(), "--threshold"),
        ([&["complete"][..], &view, &["--resolution", "1"]].concat(), "--resolution"),
        ([&["complete"][..], &view, &["--carve-margin=-0.01"]].concat(), "--carve-margin"),
        ([&["grasp"][..], &view, &["--carve-margin", "nan"]].concat(), "--carve-margin"),
        ([&["grasp"][..], &view, &["--n", "0"]].concat(), "--n"),
    ] {
        let o = shapegrasp(d).args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.starts_with("error: invalid value") && err.contains(flag), "{args:?}: {err}");
        assert!(!err.contains("Options {"), "{err}");
    }
}

/// `data make --families` only chooses procedural families: with `--meshes`, or with a name
/// the library lacks, it is refused in one line before anything is written.
#[test]
fn data_make_families_are_checked_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("meshes")).unwrap();
    for (args, says) in [
        (
            vec!["data", "make", "--meshes", "meshes", "--families", "v1", "--out", "out"],
            "needs --procedural N",
        ),
        (
            vec!["data", "make", "--procedural", "2", "--families", "mug,mugg", "--out", "out"],
            "--families mug,mugg",
        ),
    ] {
        let o = shapegrasp(d).args(&args).output().unwrap();
        assert!(!o.status.success(), "{args:?} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says) && err.trim().lines().count() == 1, "{args:?}: {err}");
        assert!(!d.join("out").exists(), "{args:?} wrote its output folder");
    }
}

#[test]
fn grasp_writes_nothing_when_an_output_cannot_be_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    ok(shapegrasp(d).args(["demo", "--small", "--out", "demo", "--pool", "0", "--top", "1"]));
    let o = shapegrasp(d)
        .args([
            "grasp",
            "--depth",
            "demo/depth.png",
            "--camera",
            "demo/camera.json",
            "--n",
            "20",
            "--top",
            "2",
        ])
        .args(["--resolution", "32", "--out", "ok.json", "--mesh-out", "/nonexistent/m.ply"])
        .output()
        .unwrap();
    let e = fails(o);
    assert!(e.contains("/nonexistent"), "{e}");
    assert!(!d.join("ok.json").exists(), "a partial output was written");
}
