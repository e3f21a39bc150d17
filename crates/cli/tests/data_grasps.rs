//! `shapegrasp data grasps` on a tiny procedural dataset: one grasp file per object at real size
//! on the table, resumable, deterministic, sharded.

use std::path::Path;
use std::process::Command;

use shapegrasp_planner::format::GraspFile;

fn shapegrasp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shapegrasp"));
    c.current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."));
    c
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    err
}

#[test]
fn labels_every_object_resumes_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let d = data.to_str().unwrap();
    ok(shapegrasp().args(["-q", "data", "make", "--procedural", "2", "--small", "--views", "1", "--out", d]));
    let out = dir.path().join("grasps");
    let o = out.to_str().unwrap();
    let args =
        ["-q", "data", "grasps", "--data", d, "--out", o, "--grasps", "2", "--chains", "6", "--seed", "5"];
    ok(shapegrasp().args(args));
    // The grasp files, one per object, beside the run's manifest.json (its options).
    let grasp_files = |dir: &std::path::Path| {
        let mut f: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.file_name().is_some_and(|n| n != "manifest.json"))
            .collect();
        f.sort();
        f
    };
    assert!(out.join("manifest.json").is_file());
    let files = grasp_files(&out);
    assert_eq!(files.len(), 2, "{files:?}");
    for f in &files {
        let g = GraspFile::read(f).unwrap();
        assert_eq!(g.hand, "dlr_hand2");
        // Real size on the table: contacts lie above z = 0 and within a 30 cm object box.
        for grasp in &g.grasps {
            for c in &grasp.contacts {
                assert!(c.point[2] >= -1e-3 && c.point[2] < 0.3, "{f:?}: {:?}", c.point);
                assert!(c.point[0].abs() < 0.2 && c.point[1].abs() < 0.2, "{f:?}: {:?}", c.point);
            }
        }
    }
    let first = std::fs::read_to_string(&files[0]).unwrap();
    // Resumable: a second run skips both objects and leaves the files alone.
    let err = ok(shapegrasp().args(args));
    assert!(err.contains("0 objects labelled") && err.contains("2 already done"), "{err}");
    // Deterministic and shard-independent: shard 1 of 2 relabels the second object identically.
    let out2 = dir.path().join("grasps2");
    let o2 = out2.to_str().unwrap();
    let mut sharded = args.to_vec();
    sharded[6] = o2;
    sharded.extend(["--shard", "0", "--num-shards", "2"]);
    ok(shapegrasp().args(&sharded));
    let names = grasp_files(&out2);
    assert_eq!(names.len(), 1);
    assert_eq!(std::fs::read_to_string(&names[0]).unwrap(), first);
}

#[test]
fn bad_dataset_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let o = shapegrasp()
        .args([
            "data",
            "grasps",
            "--data",
            "/nonexistent/data",
            "--out",
            dir.path().join("g").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.trim().starts_with("error:") && err.contains("/nonexistent/data"), "{err}");
}
