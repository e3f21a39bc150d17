//! The learned pipeline end to end on a tiny dataset: `data make` -> `train completion` (with
//! resume) -> `complete` -> `data grasp-train` -> `train grasp` (both stages) -> `grasp`, and
//! `demo` with the shipped weights. Small settings throughout; the numbers checked are the file
//! contents (shapes, frames, counts), not learning quality (the crates' tests cover that).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use shapegrasp_geometry::io::npy::read_npy;
use shapegrasp_geometry::math::{Pose, Quat, Vec3};
use shapegrasp_planner::format::GraspFile;
use shapegrasp_planner::plan::{PlanParams, Planner};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn shapegrasp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_shapegrasp"));
    c.current_dir(repo());
    c
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "{err}");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn fails(c: &mut Command) -> String {
    let o = c.output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(err.trim().lines().count(), 1, "one error line expected: {err}");
    err
}

#[test]
fn completion_trains_on_two_datasets_as_one_and_resumes_with_both() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (a, b, run) = (p("a"), p("b"), p("run"));
    for (data, seed) in [(&a, "1"), (&b, "2")] {
        ok(shapegrasp().args([
            "-q",
            "data",
            "make",
            "--procedural",
            "2",
            "--small",
            "--views",
            "1",
            "--seed",
            seed,
            "--out",
            data,
        ]));
    }
    let train_into = |out: &str, extra: &[&str]| {
        let mut c = shapegrasp();
        c.args(["-q", "train", "completion", "--out", out, "--steps-per-epoch", "1", "--batch-size", "2"]);
        c.args(extra);
        c
    };
    let train = |extra: &[&str]| train_into(&run, extra);
    ok(&mut train(&["--data", &a, "--data", &b, "--config", "tiny", "--epochs", "1", "--queries", "128"]));
    let info: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("run/run.json")).unwrap()).unwrap();
    assert_eq!(info["data"], a.as_str());
    assert_eq!(info["more_data"], serde_json::json!([b]));
    // A resume elsewhere must name every root; one of two is refused in one line naming the run.
    let err = fails(&mut train(&["--resume", "--data", &a, "--epochs", "2"]));
    assert!(err.contains("run.json") && err.contains("2 dataset root"), "{err}");
    // The same root twice is refused before anything is written.
    let err = fails(&mut train_into(&p("run2"), &["--data", &a, "--data", &a, "--config", "tiny"]));
    assert!(err.contains("given twice"), "{err}");
    assert!(!dir.path().join("run2").exists());
    ok(&mut train(&["--resume", "--data", &a, "--data", &b, "--epochs", "2"]));
    let log = std::fs::read_to_string(dir.path().join("run/metrics.jsonl")).unwrap();
    assert_eq!(log.lines().count(), 2);
}

#[test]
fn train_complete_and_grasp_on_a_tiny_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (data, run, gdata, grun) = (p("data"), p("run"), p("gdata"), p("grun"));
    ok(shapegrasp().args([
        "-q",
        "data",
        "make",
        "--procedural",
        "3",
        "--small",
        "--views",
        "2",
        "--out",
        &data,
    ]));

    // Completion: two epochs, then resume for a third; the log holds exactly three epochs.
    let train = |extra: &[&str]| {
        let mut c = shapegrasp();
        c.args(["-q", "train", "completion", "--out", &run, "--steps-per-epoch", "2", "--batch-size", "2"]);
        c.args(extra);
        ok(&mut c);
    };
    train(&["--data", &data, "--config", "tiny", "--epochs", "2", "--queries", "256"]);
    train(&["--resume", "--epochs", "3"]);
    let log = std::fs::read_to_string(dir.path().join("run/metrics.jsonl")).unwrap();
    let epochs: Vec<u64> = log
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["epoch"].as_u64().unwrap())
        .collect();
    assert_eq!(epochs, [1, 2, 3]);

    // complete: files, grid shape, probabilities, bounds around the cloud.
    let view =
        dir.path().join("data").read_dir().unwrap().map(|e| e.unwrap().path()).find(|p| p.is_dir()).unwrap();
    let depth = view.join("views/0000/kinect.png");
    let camera = view.join("views/0000/camera.json");
    let (d, c) = (depth.to_str().unwrap(), camera.to_str().unwrap());
    let out = p("complete");
    let stdout = ok(shapegrasp().args([
        "-q",
        "complete",
        "--depth",
        d,
        "--camera",
        c,
        "--model",
        &run,
        "--resolution",
        "16",
        "--grid-resolution",
        "8",
        "--out",
        &out,
    ]));
    assert!(stdout.contains("depth -> mesh"), "{stdout}");
    let occ = read_npy(&dir.path().join("complete/occupancy.npy")).unwrap();
    assert_eq!(occ.shape, vec![8, 8, 8]);
    assert!(occ.to_f32("occ").unwrap().iter().all(|v| (0.0..=1.0).contains(v)));
    let grid: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("complete/grid.json")).unwrap())
            .unwrap();
    assert_eq!(grid["frame"], "world");
    assert!(dir.path().join("complete/cloud.ply").is_file());

    // Planner labels, grasp data from them and both stages (tiny network: 8^3 grids).
    let labels = p("labels");
    ok(shapegrasp()
        .args(["-q", "data", "grasps", "--data", &data, "--out", &labels, "--grasps", "3", "--chains", "6"]));
    ok(shapegrasp().args([
        "-q",
        "data",
        "grasp-train",
        "--data",
        &data,
        "--completion",
        &run,
        "--out",
        &gdata,
        "--labels",
        &labels,
        "--views",
        "1",
        "--resolution",
        "8",
    ]));
    let examples = std::fs::read_dir(dir.path().join("gdata/examples")).unwrap().count();
    assert!(examples >= 1, "no grasp example written");
    for stage in ["1", "2"] {
        ok(shapegrasp().args([
            "-q",
            "train",
            "grasp",
            "--data",
            &gdata,
            "--stage",
            stage,
            "--config",
            "tiny",
            "--out",
            &grun,
            "--epochs",
            "1",
            "--steps-per-epoch",
            "2",
        ]));
    }
    // Stage 2 at the labelled poses: the same model twice scores identically, and the
    // planner's own labels never penetrate the true mesh.
    let heads = p("heads.json");
    ok(shapegrasp().args([
        "-q",
        "eval",
        "heads",
        "--model",
        &grun,
        "--model",
        &grun,
        "--completion",
        &run,
        "--data",
        &data,
        "--labels",
        &labels,
        "--split",
        "train",
        "--views",
        "1",
        "--out",
        &heads,
    ]));
    let h: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&heads).unwrap()).unwrap();
    assert!(h["objects"].as_u64().unwrap() >= 1, "{h}");
    assert_eq!(h["labels"]["colliding"].as_f64().unwrap(), 0.0, "{h}");
    let m = h["models"].as_array().unwrap();
    assert_eq!(m.len(), 2);
    assert_eq!(m[0]["all"], m[1]["all"]);
    assert!(m[0]["all"]["poses"].as_u64().unwrap() >= 1);
    assert!(m[0]["all"]["joint_rmse_rad"].as_f64().unwrap().is_finite());
    // The model-free sets are computed once per label and scored alike for equal models.
    assert_eq!(m[0]["planner_ambiguous"], m[1]["planner_ambiguous"]);
    assert_eq!(m[0]["jump"], m[1]["jump"]);
    let hit = m[0]["logit_picks_nearest_head"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&hit), "{h}");
    let (all, amb) =
        (m[0]["all"]["poses"].as_u64().unwrap(), m[0]["planner_ambiguous"]["poses"].as_u64().unwrap());
    assert!(amb <= all && h["jump_mean_configuration"]["poses"].as_u64().unwrap() <= all, "{h}");

    let gout = p("grasps.json");
    ok(shapegrasp().args([
        "-q",
        "grasp",
        "--depth",
        d,
        "--camera",
        c,
        "--completion",
        &run,
        "--model",
        &grun,
        "--n",
        "40",
        "--top",
        "5",
        "--resolution",
        "16",
        "--verify",
        "--pool",
        "12",
        "--out",
        &gout,
    ]));
    let g = GraspFile::read(Path::new(&gout)).unwrap();
    assert_eq!(g.grasps.len(), 5);
    assert_eq!(g.hand, "dlr_hand2");
    let t = g.timings.as_ref().unwrap();
    for k in ["cloud_s", "encode_s", "mesh_s", "grasp_network_s", "depth_to_grasps_s"] {
        assert!(t[k] >= 0.0, "{k} missing");
    }
    // Screening and verification ran when the tiny model's completion is not empty.
    if t.contains_key("verify_s") {
        assert!(t["screen_s"] >= 0.0 && t["verify_setup_s"] >= 0.0, "{t:?}");
    }
    for r in &g.grasps {
        assert_eq!(r.joints.len(), 16, "12 actuated + 4 coupled joints");
        let n: f32 = r.orientation.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-4);
    }

    // Bad inputs: one error line, no output.
    let bad = p("bad.json");
    let e = fails(shapegrasp().args([
        "grasp",
        "--depth",
        d,
        "--camera",
        c,
        "--completion",
        &run,
        "--model",
        &p("nothing"),
        "--out",
        &bad,
    ]));
    assert!(e.contains("nothing"), "{e}");
    std::fs::write(dir.path().join("cam.json"), "{not json").unwrap();
    let e = fails(shapegrasp().args([
        "complete",
        "--depth",
        d,
        "--camera",
        &p("cam.json"),
        "--model",
        &run,
        "--out",
        &out,
    ]));
    assert!(e.contains("cam.json"), "{e}");
    assert!(!Path::new(&bad).exists());
}

#[test]
fn demo_runs_with_the_shipped_weights() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let stdout = ok(shapegrasp().args(["-q", "demo", "--small", "--out", out.to_str().unwrap()]));
    assert!(stdout.contains("completion vs truth"), "{stdout}");
    for f in ["depth.png", "depth_preview.png", "camera.json", "cloud.ply", "gt_mesh.ply", "scene.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let g = GraspFile::read(&out.join("grasps.json")).unwrap();
    assert_eq!(g.grasps.len(), 10);
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let iou = r["completion"]["iou"].as_f64().unwrap();
    // The shipped model completes the demo mug (10.7 % at the small settings' 32^3 extraction,
    // 20.9 % at the full ones); the session-2 model, which predicted an almost empty blob (1 %),
    // would fail here.
    assert!((0.05..=1.0).contains(&iou), "demo completion IoU {iou}");
    let fc = r["grasps"]["force_closure_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&fc));

    // The written grasps are the verified ones: fingers closed onto the completed mesh, so
    // they are in force closure there with their own contacts and do not reach into it (the
    // regressed joints usually do, by centimetres).
    let hand = shapegrasp_hand::Hand::load(&repo().join("hands/dlr_hand2")).unwrap();
    let completed = shapegrasp_geometry::io::load_mesh(&out.join("mesh.ply")).unwrap();
    let planner = Planner::new(&hand, &completed, Some(0.0), PlanParams::default()).unwrap();
    let closed: Vec<_> = g.grasps.iter().filter(|r| r.epsilon > 0.0).collect();
    assert!(closed.len() >= 5, "{} of 10 written grasps in force closure on the completion", closed.len());
    for r in closed {
        assert!(r.contacts.len() >= 2, "force closure needs contacts");
        let q = hand.config_from_map(&r.joints).unwrap();
        let rot = Quat::from_array(r.orientation).normalize();
        let pen = planner.penetration_at(&q, &Pose::from_parts(Vec3::from_array(r.position), rot)).unwrap();
        assert!(pen.object <= 2e-3 && pen.table <= 2e-3, "written grasp penetrates the completion: {pen:?}");
    }

    // The 3-D scene: cloud, completion, truth and one hand per written grasp.
    let glb = |path: &Path| {
        let doc = gltf::Gltf::from_slice(&std::fs::read(path).unwrap()).unwrap();
        let root = doc.default_scene().unwrap().nodes().next().unwrap();
        let parts: BTreeMap<String, gltf::Node> =
            root.children().map(|c| (c.name().unwrap().to_string(), c)).collect();
        let count = |name: &str| {
            let p = parts[name].mesh().unwrap().primitives().next().unwrap();
            p.get(&gltf::Semantic::Positions).unwrap().count()
        };
        let counts =
            (count("cloud"), count("completion"), count("truth"), parts["grasps"].children().count());
        let names: Vec<String> = parts["grasps"].children().map(|g| g.name().unwrap().to_string()).collect();
        (counts, names)
    };
    let cloud = shapegrasp_geometry::io::point_cloud::load_point_cloud(&out.join("cloud.ply")).unwrap();
    let gt = shapegrasp_geometry::io::load_mesh(&out.join("gt_mesh.ply")).unwrap();
    let ((c, m, t, n), names) = glb(&out.join("scene.glb"));
    assert_eq!((c, m, t, n), (cloud.len(), completed.vertices.len(), gt.vertices.len(), 10));
    assert!(names[0].starts_with(&format!("grasp 1 q={:.3}", g.grasps[0].quality)), "{names:?}");
    // `export` makes the same scene from the written files, with fewer hands.
    let f = |n: &str| out.join(n).to_str().unwrap().to_string();
    let stdout = ok(shapegrasp().args([
        "-q",
        "export",
        "--grasps",
        &f("grasps.json"),
        "--mesh",
        &f("mesh.ply"),
        "--truth",
        &f("gt_mesh.ply"),
        "--cloud",
        &f("cloud.ply"),
        "--top",
        "3",
        "--out",
        &f("three.glb"),
    ]));
    assert!(stdout.contains("3 of 10 grasps"), "{stdout}");
    assert_eq!(glb(&out.join("three.glb")).0, (cloud.len(), completed.vertices.len(), gt.vertices.len(), 3));
    // A cloud that is not a cloud: an error naming it, no scene written.
    std::fs::write(out.join("cloud.txt"), "0 0 0\n").unwrap();
    let e = fails(shapegrasp().args([
        "export",
        "--grasps",
        &f("grasps.json"),
        "--cloud",
        &f("cloud.txt"),
        "--out",
        &f("bad.glb"),
    ]));
    assert!(e.contains("cloud.txt") && e.contains("unsupported"), "{e}");
    assert!(!out.join("bad.glb").exists());
}

/// `grasp --verify --sim-check K` on the demo's depth image: the K best verified grasps are
/// executed in the simulator on the completed mesh; those that lift come first (sim_success 1,
/// quality unchanged), those that drop last (sim_success 0, quality 0); the file stays sorted.
/// Without --verify the flag is refused.
#[test]
fn grasp_sim_check_ranks_the_grasps_that_lift_first() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(shapegrasp().args(["-q", "demo", "--small", "--out", out.to_str().unwrap()]));
    let f = |n: &str| out.join(n).to_str().unwrap().to_string();
    let args = |extra: &[&str], to: &str| -> Vec<String> {
        let mut a: Vec<String> = ["-q", "grasp", "--depth", &f("depth.png"), "--camera", &f("camera.json")]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(
            ["--n", "100", "--top", "6", "--resolution", "32", "--seed", "3", "--out"].map(String::from),
        );
        a.push(f(to));
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    ok(shapegrasp().args(args(&["--verify"], "plain.json")));
    ok(shapegrasp().args(args(&["--verify", "--sim-check", "4"], "sim.json")));
    let plain = GraspFile::read(&out.join("plain.json")).unwrap();
    let sim = GraspFile::read(&out.join("sim.json")).unwrap();
    assert_eq!(plain.grasps.len(), sim.grasps.len());
    assert!(sim.timings.as_ref().unwrap().contains_key("sim_check_s"));
    // The 4 best verified grasps with a positive quality were simulated, the others not.
    let simulated: Vec<_> = plain.grasps.iter().take(4).filter(|g| g.quality > 0.0).collect();
    let judged: Vec<_> = sim.grasps.iter().filter(|g| g.sim_success.is_some()).collect();
    assert_eq!(
        judged.len(),
        simulated.len(),
        "{:?}",
        sim.grasps.iter().map(|g| g.sim_success).collect::<Vec<_>>()
    );
    for g in &judged {
        let s = g.sim_success.unwrap();
        assert!(s == 0.0 || s == 1.0);
        // The same grasp in the plain file (same pose), with the quality times the outcome.
        let twin =
            plain.grasps.iter().find(|p| p.position == g.position && p.orientation == g.orientation).unwrap();
        assert!((g.quality - twin.quality * s).abs() < 1e-12, "{} vs {} x {s}", g.quality, twin.quality);
    }
    // Lifted first, in their verified order; sorted best first throughout.
    let lifted: Vec<_> = sim.grasps.iter().take_while(|g| g.sim_success == Some(1.0)).collect();
    let lifted_in_plain: Vec<_> = simulated
        .iter()
        .filter(|p| judged.iter().any(|g| g.position == p.position && g.sim_success == Some(1.0)))
        .collect();
    assert_eq!(lifted.len(), lifted_in_plain.len());
    assert!(sim.grasps.windows(2).all(|w| w[0].quality >= w[1].quality));
    // --sim-check needs --verify.
    let o = shapegrasp().args(args(&["--sim-check", "4"], "bad.json")).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--verify"));
    assert!(!out.join("bad.json").exists());
}

/// `grasp` without --verify closes each written grasp's fingers onto the completed mesh from
/// its pre-grasp posture (issue 15: joints that do not reach into the object): the closed
/// grasps come first, keep the network's predicted quality and order, carry contacts and an
/// open hand that starts free, and their joints penetrate the completed mesh by at most the
/// planner's 1 mm; `--close 0` writes the regressed joints as before (no contacts).
#[test]
fn grasp_closes_the_networks_fingers_onto_the_completion() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    ok(shapegrasp().args(["-q", "demo", "--small", "--out", out.to_str().unwrap()]));
    let f = |n: &str| out.join(n).to_str().unwrap().to_string();
    let run = |extra: &[&str], to: &str| {
        let mut a: Vec<String> = ["-q", "grasp", "--depth", &f("depth.png"), "--camera", &f("camera.json")]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.extend(["--n", "100", "--top", "8", "--resolution", "32", "--seed", "3"].map(String::from));
        a.extend(["--out".to_string(), f(to), "--mesh-out".to_string(), f(&format!("{to}.ply"))]);
        a.extend(extra.iter().map(|s| s.to_string()));
        ok(shapegrasp().args(a));
        GraspFile::read(&out.join(to)).unwrap()
    };
    let raw = run(&["--close", "0"], "raw.json");
    let closed = run(&["--close", "8"], "closed.json");
    assert_eq!(raw.grasps.len(), closed.grasps.len());
    assert!(raw.grasps.iter().all(|g| g.contacts.is_empty() && g.waypoints.is_none()));
    assert!(!raw.timings.as_ref().unwrap().contains_key("close_s"));
    assert!(closed.timings.as_ref().unwrap()["close_s"] >= 0.0);
    // The same predictions: the closed ones first with the network's qualities, in its order;
    // the failed closings after them with quality 0 and their regressed joints.
    let n_closed = closed.grasps.iter().take_while(|g| !g.contacts.is_empty()).count();
    assert!(n_closed >= 1, "some of the network's grasps close onto the completed mug");
    for g in &closed.grasps[..n_closed] {
        assert!(raw.grasps.iter().any(|r| r.quality == g.quality), "{} is a predicted quality", g.quality);
    }
    for g in &closed.grasps[n_closed..] {
        assert!(g.contacts.is_empty() && g.quality == 0.0);
        assert!(raw.grasps.iter().any(|r| r.position == g.position && r.joints == g.joints));
    }
    assert!(closed.grasps.windows(2).all(|w| w[0].quality >= w[1].quality));
    let mesh = shapegrasp_geometry::io::load_mesh(&out.join("closed.json.ply")).unwrap();
    let hand = shapegrasp_hand::Hand::load(&repo().join("hands/dlr_hand2")).unwrap();
    // The demo's table is the plane z = 0.
    let planner = Planner::new(&hand, &mesh, Some(0.0), PlanParams::default()).unwrap();
    for g in &closed.grasps[..n_closed] {
        let pose = shapegrasp_planner::verify::record_pose(g);
        let q = hand.config_from_map(&g.joints).unwrap();
        let pen = planner.penetration_at(&q, &pose).unwrap();
        assert!(pen.object <= 1e-3 + 1e-5, "closed joints {} m inside the completed mesh", pen.object);
        let open = hand.config_from_map(g.pregrasp.as_ref().unwrap()).unwrap();
        let pen = planner.penetration_at(&open, &pose).unwrap();
        assert!(pen.object <= 2e-3, "the open hand starts {} m inside the completed mesh", pen.object);
    }
}
