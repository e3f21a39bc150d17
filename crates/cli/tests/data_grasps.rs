//! `shapegrasp data grasps` on a tiny procedural dataset: one grasp file per object at real size
//! on the table, resumable, deterministic, sharded.

use std::path::Path;
use std::process::Command;

use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::plan::RobustnessParams;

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

/// A two-object `--small` dataset in `dir/data`, and where its labels go (`dir/grasps`).
fn two_object_dataset(dir: &std::path::Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let data = dir.join("data");
    ok(shapegrasp()
        .args(["-q", "data", "make", "--procedural", "2", "--small", "--views", "1", "--out"])
        .arg(&data));
    (data, dir.join("grasps"))
}

#[test]
fn labels_every_object_resumes_and_shards() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = two_object_dataset(dir.path());
    let (d, o) = (data.to_str().unwrap(), out.to_str().unwrap());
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

/// `data grasps --sim`: physics-checked labels. Every grasp carries the share of its seven
/// simulated trials (unshifted and the six +-2 cm shifts) that lifted the object, its quality is
/// the planner's (lift capacity x the robustness factor) times that share, the file is sorted by
/// it, and the option is part of the manifest (a resume without `--sim` is refused).
#[test]
fn sim_labels_carry_the_share_of_trials_that_lift() {
    let dir = tempfile::tempdir().unwrap();
    let (data, out) = two_object_dataset(dir.path());
    let (d, o) = (data.to_str().unwrap(), out.to_str().unwrap());
    let args =
        ["-q", "data", "grasps", "--data", d, "--out", o, "--grasps", "2", "--chains", "6", "--seed", "5"];
    let err = ok(shapegrasp().args([&args[..], &["--sim"]].concat()));
    assert!(err.contains("lift in simulation"), "{err}");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["options"]["sim"]["shift"].as_f64(), Some(0.02f32 as f64));
    let mut seen = 0;
    for e in std::fs::read_dir(&out).unwrap() {
        let f = e.unwrap().path();
        if f.file_name().unwrap() == "manifest.json" {
            continue;
        }
        let g = GraspFile::read(&f).unwrap();
        for w in g.grasps.windows(2) {
            assert!(w[0].quality >= w[1].quality, "{f:?}: sorted by the simulated quality");
        }
        for r in &g.grasps {
            let share = r.sim_success.expect("every grasp simulated");
            let trials = share * 7.0;
            assert!((trials - trials.round()).abs() < 1e-9 && (0.0..=1.0).contains(&share), "{f:?}: {share}");
            let lift = r.lift.expect("planner grasps carry their lift capacity");
            let factor = if r.robust == Some(true) { 1.0 } else { RobustnessParams::default().factor };
            assert!(
                (r.quality - lift * factor * share).abs() < 1e-12,
                "{f:?}: {} vs {lift} x {factor} x {share}",
                r.quality,
            );
            seen += 1;
        }
    }
    assert!(seen > 0, "some grasps were labelled");
    // Without --sim into the same folder: the options differ.
    let o = shapegrasp().args(args).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("manifest.json") && err.contains("`sim`"), "{err}");
}
