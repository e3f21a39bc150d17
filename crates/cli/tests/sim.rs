//! `shapegrasp plan` writes the execution plan; `shapegrasp sim` executes it (and files without
//! it) and reports per grasp; bad input gets a one-line error.

use std::path::Path;
use std::process::Command;

use shapegrasp_planner::format::GraspFile;

fn shapegrasp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shapegrasp"));
    c.current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."));
    c
}

fn run(c: &mut Command) -> (bool, String) {
    let o = c.output().unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout),
    )
}

#[test]
fn plan_writes_execution_plans_that_sim_executes() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (ok, err) = run(shapegrasp().args([
        "-q",
        "objects",
        "--n",
        "1",
        "--categories",
        "can",
        "--seed",
        "3",
        "--out",
        &d("obj"),
    ]));
    assert!(ok, "{err}");
    let mesh = std::fs::read_dir(dir.path().join("obj"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "ply"))
        .unwrap();
    let m = mesh.to_str().unwrap();
    let (ok, err) =
        run(shapegrasp().args(["-q", "plan", "--mesh", m, "--n", "3", "--seed", "1", "--out", &d("g.json")]));
    assert!(ok, "{err}");
    let file = GraspFile::read(&dir.path().join("g.json")).unwrap();
    assert!(!file.grasps.is_empty());
    for g in &file.grasps {
        let pre = g.pregrasp.as_ref().expect("plan writes pregrasp");
        assert_eq!(pre.len(), g.joints.len());
        let a = g.approach.expect("plan writes approach");
        assert!(((a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt() - 1.0).abs() < 1e-4);
        // Waypoints, where written, name the same joints as `joints`.
        for w in g.waypoints.iter().flatten() {
            assert!(w.keys().eq(g.joints.keys()), "waypoint {w:?}");
        }
    }
    // A closing along a can is no straight joint line (a finger's base joint stops at the can
    // and its outer joints go on): the planner writes the corner.
    assert!(file.grasps.iter().any(|g| g.waypoints.as_ref().is_some_and(|w| !w.is_empty())));
    let (ok, out) =
        run(shapegrasp().args(["sim", "--mesh", m, "--grasps", &d("g.json"), "--out", &d("r.json")]));
    assert!(ok, "{out}");
    assert!(out.contains("grasps lift the object"), "{out}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("r.json")).unwrap()).unwrap();
    assert_eq!(r["summary"]["trials"].as_u64().unwrap() as usize, file.grasps.len());
    assert_eq!(r["grasps"].as_array().unwrap().len(), file.grasps.len());
    let outcomes = ["success", "dropped", "invalid_start", "sim_error"];
    for g in r["grasps"].as_array().unwrap() {
        assert!(outcomes.contains(&g["outcome"].as_str().unwrap()), "{g}");
        assert!(g["lift"].as_f64().unwrap().is_finite());
    }
    // A file written before the execution plan existed still executes.
    let mut old = file.clone();
    for g in &mut old.grasps {
        g.pregrasp = None;
        g.approach = None;
        g.waypoints = None;
    }
    old.write(&dir.path().join("old.json")).unwrap();
    let (ok, out) = run(shapegrasp().args([
        "-q",
        "sim",
        "--mesh",
        m,
        "--grasps",
        &d("old.json"),
        "--top",
        "1",
        "--out",
        &d("r1.json"),
    ]));
    assert!(ok, "{out}");
    // Grasps of another hand: one line naming the problem, no report written.
    let mut other = file.clone();
    other.hand = "allegro_hand_right".into();
    other.write(&dir.path().join("other.json")).unwrap();
    let (ok, err) = run(shapegrasp().args([
        "-q",
        "sim",
        "--mesh",
        m,
        "--grasps",
        &d("other.json"),
        "--out",
        &d("r2.json"),
    ]));
    assert!(!ok && err.contains("other.json") && err.contains("allegro_hand_right"), "{err}");
    assert!(!dir.path().join("r2.json").exists());
    let (ok, err) = run(shapegrasp().args([
        "-q",
        "sim",
        "--mesh",
        m,
        "--grasps",
        &d("g.json"),
        "--sim-friction",
        "nan",
        "--out",
        &d("r3.json"),
    ]));
    assert!(!ok && err.contains("friction"), "{err}");
    // A waypoint naming a joint the hand lacks: one line naming the grasp and the waypoint.
    let mut bad = file.clone();
    let mut w = bad.grasps[0].joints.clone();
    w.insert("elbow".into(), 0.1);
    bad.grasps[0].waypoints = Some(vec![w]);
    bad.write(&dir.path().join("bad.json")).unwrap();
    let (ok, err) = run(shapegrasp().args([
        "-q",
        "sim",
        "--mesh",
        m,
        "--grasps",
        &d("bad.json"),
        "--out",
        &d("r4.json"),
    ]));
    assert!(!ok && err.contains("waypoints[0]") && err.contains("elbow"), "{err}");
    assert!(!dir.path().join("r4.json").exists());
}

/// `eval grasp --sim` on one bundled YCB mesh, one turn, two systems: a table per object and
/// overall, and a JSON report whose rates are consistent with its rows.
#[test]
fn eval_grasp_sim_reports_top1_and_topk_per_system() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("e.json");
    let (ok, text) = run(shapegrasp().args([
        "-q",
        "eval",
        "grasp",
        "--sim",
        "--meshes",
        "assets/ycb",
        "--limit",
        "1",
        "--rotations",
        "1",
        "--top",
        "3",
        "--systems",
        "plan,network",
        "--seed",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(ok, "{text}");
    assert!(text.contains("all (1 scenes)"), "{text}");
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2, "one row per system");
    for row in rows {
        let outcomes = row["outcomes"].as_array().unwrap();
        assert!(outcomes.len() <= 3);
        let lifted = outcomes.iter().filter(|o| o.as_str() == Some("success")).count();
        let topk = row["topk"].as_f64().unwrap();
        assert!((topk - lifted as f64 / outcomes.len().max(1) as f64).abs() < 1e-9, "{row}");
        assert_eq!(
            row["top1"].as_bool().unwrap(),
            outcomes.first().and_then(|o| o.as_str()) == Some("success")
        );
    }
    for system in ["network", "plan (true mesh)"] {
        let s = &r["summary"][system];
        assert_eq!(s["scenes"].as_u64(), Some(1), "{system}: {s}");
    }
}
