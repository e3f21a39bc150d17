//! Issue 19 (hardening), run as the built binary: each bad input answers with a non-zero exit
//! and one line `error: <file or flag>: <problem>`, never a panic (exit 101) or an abort (134),
//! and leaves no output behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use shapegrasp_geometry::Mesh;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::primitives;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn run<S: AsRef<std::ffi::OsStr>>(dir: &Path, args: &[S]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp")).current_dir(dir).arg("-q").args(args).output().unwrap()
}

/// The one error line of a failed run (exit 1, no panic or abort, nothing else on stderr).
fn error_line(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "expected exit 1: {err}");
    assert!(!err.contains("panicked"), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one line expected: {err}");
    assert!(lines[0].starts_with("error: "), "{err}");
    lines[0].to_string()
}

/// A unit cube (side 2) scaled by `scale`, written without the loader's checks.
fn write_cube(path: &Path, scale: f32) {
    let c = primitives::cuboid(Vec3::splat(2.0));
    let m = Mesh { vertices: c.vertices.iter().map(|&p| p * scale).collect(), faces: c.faces };
    shapegrasp_geometry::io::save_mesh(path, &m).unwrap();
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Item 1: `plan` and `eval shape` on a cube scaled to 1e30 panicked.
#[test]
fn huge_meshes_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_cube(&d.join("huge.ply"), 1e30);
    write_cube(&d.join("cube.ply"), 0.05);
    let huge = d.join("huge.ply");
    let want = format!(
        "error: {}: vertex 0 has coordinate -1e30, outside the supported range +-1e6 (metres); rescale the mesh",
        huge.display()
    );
    let hand = repo("hands/dlr_hand2");
    let plan =
        ["plan", "--hand", s(&hand), "--mesh", s(&huge), "--out", "p.json", "--n", "2", "--chains", "4"];
    let o = run(d, &[&plan[..], &["--steps", "4"]].concat());
    assert_eq!(error_line(&o), want);
    assert!(!d.join("p.json").exists());
    let o = run(
        d,
        &[
            "eval",
            "shape",
            "--pred",
            s(&huge),
            "--gt",
            "cube.ply",
            "--n-points",
            "1000",
            "--n-volume",
            "10000",
        ],
    );
    assert_eq!(error_line(&o), want);
}

/// Item 3: from about 1e13 `mesh occupancy` labelled interior points outside and exited 0.
#[test]
fn occupancy_of_a_huge_mesh_is_refused_not_mislabelled() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_cube(&d.join("big.ply"), 1e13);
    let pts = [Vec3::ZERO, Vec3::splat(0.5e13), Vec3::splat(3e13)];
    shapegrasp_geometry::io::npy::write_points(&d.join("q.npy"), &pts).unwrap();
    let o = run(d, &["mesh", "occupancy", "--mesh", "big.ply", "--points", "q.npy", "--out", "occ.npy"]);
    let line = error_line(&o);
    assert!(
        line.starts_with("error: big.ply: vertex 0 has coordinate -1e13, outside the supported range"),
        "{line}"
    );
    assert!(!d.join("occ.npy").exists());
}

/// Item 2: `--preview-tile 0` panicked after the meshes were written.
#[test]
fn zero_preview_tile_is_refused_before_any_object_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(
        d,
        &[
            "objects",
            "--n",
            "1",
            "--categories",
            "box",
            "--out",
            "X",
            "--preview",
            "X.png",
            "--preview-tile",
            "0",
        ],
    );
    assert_eq!(
        error_line(&o),
        "error: --preview-tile / --preview-cols: preview tile of 0 px: must be 1 to 4096 px"
    );
    assert!(!d.join("X").exists() && !d.join("X.png").exists());
}

fn write_camera(path: &Path, extra: &str, size: (u32, u32)) {
    let text = format!(
        r#"{{"width": {}, "height": {}, "fx": 525, "fy": 525, "cx": 319.5, "cy": 239.5{extra}}}"#,
        size.0, size.1
    );
    std::fs::write(path, text).unwrap();
}

/// Item 6: a 100000x100000 camera and `--grid-resolution 5000` aborted on allocation.
#[test]
fn huge_images_and_grids_are_refused_before_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_camera(&d.join("huge.json"), "", (100_000, 100_000));
    write_cube(&d.join("cube.ply"), 0.05);
    let o = run(d, &["render", "--mesh", "cube.ply", "--camera", "huge.json", "--out", "d.png"]);
    assert_eq!(
        error_line(&o),
        "error: huge.json: camera field `height`: 100000x100000 is 10000000000 pixels, more than the 67108864 supported"
    );
    assert!(!d.join("d.png").exists());
    let o = run(
        d,
        &["complete", "--depth", "d.png", "--camera", "c.json", "--grid-resolution", "5000", "--out", "out"],
    );
    assert_eq!(error_line(&o), "error: --grid-resolution 5000: must be 1 to 256");
    assert!(!d.join("out").exists());
}

/// Items 7 and 8: misspelt camera keys fell back to defaults; an all-65535 depth image gave
/// 307,200 object points at 65.5 m.
#[test]
fn camera_keys_and_depth_range_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_camera(&d.join("scle.json"), r#", "depth_scle": 0.0001"#, (640, 480));
    write_camera(
        &d.join("form.json"),
        r#", "world_form_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"#,
        (640, 480),
    );
    write_camera(&d.join("cam.json"), "", (640, 480));
    let depth = shapegrasp_sensor::DepthImage::from_values(640, 480, vec![65.535; 640 * 480], "t").unwrap();
    depth.save_png(&d.join("sat.png"), 0.001).unwrap();
    let o = run(d, &["cloud", "--depth", "sat.png", "--camera", "scle.json", "--out", "c.ply"]);
    let line = error_line(&o);
    assert!(
        line.starts_with("error: scle.json: unknown camera key `depth_scle` (did you mean `depth_scale`?)"),
        "{line}"
    );
    let o = run(d, &["cloud", "--depth", "sat.png", "--camera", "form.json", "--out", "c.ply"]);
    let line = error_line(&o);
    assert!(
        line.contains("unknown camera key `world_form_camera` (did you mean `world_from_camera`?)"),
        "{line}"
    );
    let o = run(d, &["cloud", "--depth", "sat.png", "--camera", "cam.json", "--out", "c.ply"]);
    assert_eq!(
        error_line(&o),
        "error: sat.png: depth image has no reading within the camera's range 0..10 m (307200 readings outside it; \
         set min_depth/max_depth in the camera file if they are real)"
    );
    assert!(!d.join("c.ply").exists());
}

/// Copies a shipped model folder into `to`.
fn copy_model(name: &str, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(repo("models").join(name)).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

/// Writes `ff ff ff 7f` (a NaN) at the middle of `path`, 4-byte aligned from the end.
fn poison_middle(path: &Path) {
    let mut b = std::fs::read(path).unwrap();
    let at = (b.len() / 2) & !3;
    b[at..at + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]);
    std::fs::write(path, b).unwrap();
}

/// `grasp` with the model `gm` of the working folder, the shipped completion model and hand, and a view that
/// is never read (the models are loaded and checked first).
fn grasp_args(out: &str) -> Vec<String> {
    let (c, h) = (repo("models/completion-cpu"), repo("hands/dlr_hand2"));
    let args = ["grasp", "--model", "gm", "--completion", s(&c), "--hand", s(&h), "--depth", "d.png"];
    [&args[..], &["--camera", "c.json", "--out", out]].concat().into_iter().map(String::from).collect()
}

/// Item 4: corrupt weights gave a constant occupancy (`complete`) or grasps 0.3 m away
/// (`grasp`) with exit 0.
#[test]
fn corrupt_shipped_weights_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_model("completion-cpu", &d.join("cm"));
    poison_middle(&d.join("cm/model.bpk"));
    let o = run(d, &["complete", "--model", "cm", "--depth", "d.png", "--camera", "c.json", "--out", "out"]);
    let line = error_line(&o);
    assert!(line.starts_with("error: loading model cm: cm/model.bpk: sha256 "), "{line}");
    assert!(line.ends_with("recorded in cm/meta.json: the file is corrupt or was replaced"), "{line}");
    assert!(!d.join("out").exists());
    copy_model("grasp-cpu", &d.join("gm"));
    poison_middle(&d.join("gm/stage1.bpk"));
    let o = run(d, &grasp_args("g.json"));
    let line = error_line(&o);
    assert!(line.contains("gm/stage1.bpk: sha256 ") && line.contains("recorded in gm/meta.json"), "{line}");
    assert!(!d.join("g.json").exists());
}

/// Item 9: a grasp model naming a joint the hand lacks was accepted.
#[test]
fn grasp_model_with_an_unknown_joint_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_model("grasp-cpu", &d.join("gm"));
    let meta = std::fs::read_to_string(d.join("gm/meta.json")).unwrap();
    std::fs::write(d.join("gm/meta.json"), meta.replace("\"thumb_j2\"", "\"thumb_j9\"")).unwrap();
    let o = run(d, &grasp_args("g.json"));
    let line = error_line(&o);
    assert!(
        line.ends_with("gm/meta.json: joint `thumb_j9` is not a joint of hand \"dlr_hand2\" (its joints: index_j0, index_j1, index_j2, middle_j0, middle_j1, middle_j2, ring_j0, ring_j1, ring_j2, thumb_j0, thumb_j1, thumb_j2)"),
        "{line}"
    );
    assert!(!d.join("g.json").exists());
}

/// Weights you can trust: `models` lists every weight file with its sha256 and whether it
/// matches its record; a changed file makes it exit 1 naming the file.
#[test]
fn models_lists_and_checks_the_weight_checksums() {
    let o = Command::new(env!("CARGO_BIN_EXE_shapegrasp"))
        .args(["-q", "models", s(&repo("models"))])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(lines[0].ends_with("completion-cpu/model.bpk  2063e3f252e68e2ac08d3a8e1fbb8a920b63ed02fabcd70acb825feae8c63831  verified"), "{out}");
    assert!(
        lines[1].ends_with(
            "grasp-cpu/stage1.bpk  b94196317d539d88701d381dc366ff3e8df9553818464cb7435427690b034d1b  verified"
        ),
        "{out}"
    );
    assert!(
        lines[2].ends_with(
            "grasp-cpu/stage2.bpk  aa29b61869474e164955665be37ed3f42793c2ff9fe8d9be7f7b8e3e0d44d907  verified"
        ),
        "{out}"
    );
    let dir = tempfile::tempdir().unwrap();
    copy_model("grasp-cpu", &dir.path().join("gm"));
    poison_middle(&dir.path().join("gm/stage2.bpk"));
    let o = run(dir.path(), &["models", "gm"]);
    assert_eq!(
        error_line(&o),
        "error: gm/stage2.bpk: sha256 differs from the one recorded in meta.json (1 files differ)"
    );
    assert!(String::from_utf8_lossy(&o.stdout).contains("gm/stage2.bpk  "));
}

/// Item 13: `grasp --out ok.json --mesh-out /nonexistent/m.ply` exited 1 but left ok.json.
/// A missing folder is refused before any work; a mesh that cannot be written (here: the path
/// is a folder) takes the grasp file with it.
#[test]
fn grasp_leaves_no_output_when_the_mesh_cannot_be_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(
        d,
        &[
            "grasp",
            "--depth",
            "d.png",
            "--camera",
            "c.json",
            "--out",
            "ok.json",
            "--mesh-out",
            "/nonexistent/m.ply",
        ],
    );
    assert_eq!(error_line(&o), "error: /nonexistent/m.ply: folder /nonexistent does not exist");
    assert!(!d.join("ok.json").exists());
    // A real view (the demo's), run from the repository so the shipped models are found.
    let demo = d.join("demo");
    let o = run(&repo(""), &["demo", "--out", s(&demo)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::create_dir(d.join("m.ply")).unwrap();
    let (depth, camera, out) = (demo.join("depth.png"), demo.join("camera.json"), d.join("ok.json"));
    let args =
        ["grasp", "--depth", s(&depth), "--camera", s(&camera), "--n", "50", "--top", "5", "--out", s(&out)];
    let o = run(&repo(""), &[&args[..], &["--mesh-out", s(&d.join("m.ply"))]].concat());
    let line = error_line(&o);
    assert!(line.starts_with(&format!("error: {}: ", d.join("m.ply").display())), "{line}");
    assert!(!out.exists(), "no grasp file without its mesh");
    // The same run with a writable mesh path writes both.
    let o = run(&repo(""), &[&args[..], &["--mesh-out", s(&d.join("mesh.ply"))]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.is_file() && d.join("mesh.ply").is_file());
}

/// Replaces the completion decoder's output layer (`implicit.fc_out`) by a constant logit:
/// weight 0, bias `logit` (occupancy sigmoid(logit) everywhere).
struct ConstantOutput {
    path: Vec<String>,
    logit: f32,
}

impl burn::module::ModuleMapper for ConstantOutput {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn map_float<const D: usize>(
        &mut self,
        param: burn::module::Param<burn::tensor::Tensor<D>>,
    ) -> burn::module::Param<burn::tensor::Tensor<D>> {
        match self.path.join(".").as_str() {
            "implicit.fc_out.weight" => param.map(|t| t.zeros_like()),
            "implicit.fc_out.bias" => param.map(|t| t.zeros_like().add_scalar(self.logit)),
            _ => param,
        }
    }
}

/// Writes a Kinect view of the YCB can on a table into `dir` (`kinect.png`, `0000.json`).
fn can_view(dir: &Path) -> (PathBuf, PathBuf) {
    let can = repo("assets/ycb/005_tomato_soup_can.ply");
    let o = run(dir, &["views", "--mesh", s(&can), "--table", "--n", "1", "--seed", "3", "--out", "v"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (camera, depth) = (dir.join("v/0000.json"), dir.join("v/kinect.png"));
    let args = ["render", "--mesh", s(&can), "--table", "--camera", s(&camera), "--sensor", "kinect"];
    let o = run(dir, &[&args[..], &["--seed", "1", "--out", s(&depth)]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    (depth, camera)
}

/// Item 5: `grasp --verify` on an empty completion skipped the verification silently and wrote
/// unverified grasps with exit 0. The completion model here predicts nothing (the shipped one
/// with a constant output logit of -10), on a real view of the can.
#[test]
fn grasp_verify_on_an_empty_completion_is_refused() {
    use burn::module::Module;
    use shapegrasp_completion::{CompletionModel, Device};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let shipped = CompletionModel::load(&repo("models/completion-cpu")).unwrap();
    let net = shipped.net().clone().map(&mut ConstantOutput { path: Vec::new(), logit: -10.0 });
    CompletionModel::new(shipped.config().clone(), net, &Device::flex()).save(&d.join("empty")).unwrap();
    let (depth, camera) = can_view(d);
    let (g, h) = (repo("models/grasp-cpu"), repo("hands/dlr_hand2"));
    let view = ["grasp", "--depth", s(&depth), "--camera", s(&camera), "--model", s(&g), "--hand", s(&h)];
    let args = [&view[..], &["--n", "20", "--top", "5", "--out", "g.json", "--completion", "empty"]].concat();
    let o = run(d, &[&args[..], &["--verify"]].concat());
    assert_eq!(
        error_line(&o),
        "error: the completed mesh is empty (no occupancy probability above 0.5): there is no surface to verify \
         the grasps on (run without verification, or with another completion model)"
    );
    assert!(!d.join("g.json").exists(), "no unverified grasps written as verified");
    // The same view without --verify: the network's grasps, written (nothing to verify them on).
    let o = run(d, &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(d.join("g.json").is_file());
    // The shipped completion model completes the view: it is the completion that is empty.
    let o = run(d, &[&view[..], &["--n", "20", "--top", "5", "--out", "ok.json", "--verify"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The ids of the complete objects of a dataset, sorted (the order of `data grasps`' shards).
fn dataset_ids(data: &Path) -> Vec<String> {
    let mut ids: Vec<String> = std::fs::read_dir(data)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("meta.json").is_file())
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    ids.sort();
    ids
}

/// A temporary file of [`shapegrasp_geometry::io::atomic_write`] left by a killed process
/// (process ids stop below 2^22 on Linux) in `dir`.
fn stale_temp_file(dir: &Path) -> PathBuf {
    let path = dir.join(format!("{}4000000000-killed", shapegrasp_geometry::io::TEMP_PREFIX));
    std::fs::write(&path, b"half a file").unwrap();
    path
}

/// Jobs that cannot mix, for `data grasps` (issue 19; `data make` has its own test in
/// crates/datagen): resuming with other options mixed old and new grasp files silently; now
/// `manifest.json` refuses it naming the option, the shard's lock refuses a second concurrent
/// writer, and a resume removes the temporary files of killed runs even when it has nothing
/// left to write.
#[test]
fn data_grasps_refuses_other_options_and_a_second_writer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(d, &["data", "make", "--procedural", "2", "--small", "--views", "1", "--out", "data"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let hand = repo("hands/dlr_hand2");
    let args =
        ["data", "grasps", "--data", "data", "--out", "g", "--hand", s(&hand), "--grasps", "2", "--chains"];
    let labels = |extra: &[&str]| run(d, &[&args[..], &["6", "--seed", "5"], extra].concat());
    let o = labels(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("g/manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["job"], "data grasps");
    assert_eq!(
        (manifest["options"]["seed"].as_u64(), manifest["options"]["grasps"].as_u64()),
        (Some(5), Some(2))
    );
    let files = || {
        let mut f: Vec<String> = std::fs::read_dir(d.join("g"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into())
            .collect();
        f.sort();
        f
    };
    let before = files();
    assert_eq!(before.len(), 3, "two grasp files and the manifest: {before:?}");

    // Other options: refused, naming the option, nothing written.
    let o = run(d, &[&args[..], &["6", "--seed", "6"]].concat());
    assert_eq!(
        error_line(&o),
        "error: g/manifest.json: the dataset was made with option `seed` = 5, this run has 6: resume with the same \
         options or choose another --out"
    );
    let o = run(d, &[&args[..], &["7", "--seed", "5"]].concat());
    assert!(error_line(&o).contains("option `chains` = 6, this run has 7"));
    // Another job's output folder is refused too.
    let o = run(d, &["data", "grasps", "--data", "data", "--out", "data"]);
    assert_eq!(
        error_line(&o),
        "error: data/manifest.json: this folder was made by `data make`, not `data grasps`: choose another --out"
    );
    assert_eq!(files(), before);

    // A second writer of the shard (here this test, a live process, holds its lock): refused.
    let ids = dataset_ids(&d.join("data"));
    let lock =
        shapegrasp_datagen::ShardLock::acquire_ids(&d.join("g"), ids.iter().map(String::as_str)).unwrap();
    let o = labels(&[]);
    assert_eq!(
        error_line(&o),
        format!(
            "error: {}: another run (process {}) is writing these objects; wait for it to end (delete the lock only if \
             that process is gone)",
            lock.path().strip_prefix(d).unwrap().display(),
            std::process::id()
        )
    );
    drop(lock);

    // The resume with the same options removes a killed run's temporary file though every object
    // is done.
    let stale = stale_temp_file(&d.join("g"));
    let o = labels(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("0 objects labelled") && err.contains("2 already done"), "{err}");
    assert!(err.contains("1 temporary files of killed runs removed"), "{err}");
    assert!(!stale.exists());
    assert_eq!(files(), before, "no lock or .partial/ left behind");
}

/// The same for `data grasp-train` (GDATA): a resume with another `--resolution` used to
/// rewrite meta.json over examples of the old resolution.
#[test]
fn data_grasp_train_refuses_other_options_and_a_second_writer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(d, &["data", "make", "--procedural", "3", "--small", "--views", "1", "--out", "data"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (c, h) = (repo("models/completion-cpu"), repo("hands/dlr_hand2"));
    let args =
        ["data", "grasp-train", "--data", "data", "--completion", s(&c), "--hand", s(&h), "--out", "gd"];
    let gdata = |extra: &[&str]| {
        let small = ["--views", "1", "--grasps", "2", "--chains", "6", "--limit", "1"];
        run(d, &[&args[..], &small, extra].concat())
    };
    let o = gdata(&["--resolution", "8"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta = std::fs::read_to_string(d.join("gd/meta.json")).unwrap();
    let examples = std::fs::read_dir(d.join("gd/examples")).unwrap().count();
    assert!(examples >= 1);

    let o = gdata(&["--resolution", "16"]);
    assert_eq!(
        error_line(&o),
        "error: gd/manifest.json: the dataset was made with option `resolution` = 8, this run has 16: resume with the \
         same options or choose another --out"
    );
    assert_eq!(std::fs::read_to_string(d.join("gd/meta.json")).unwrap(), meta, "meta.json untouched");

    // The shard of `--limit 1`: the first training object.
    let ds = shapegrasp_datagen::read::Dataset::open(
        &d.join("data"),
        "train",
        shapegrasp_datagen::read::InputDepth::Kinect,
        Some(1),
    )
    .unwrap();
    let lock =
        shapegrasp_datagen::ShardLock::acquire_ids(&d.join("gd"), [ds.objects[0].id.as_str()]).unwrap();
    let line = error_line(&gdata(&["--resolution", "8"]));
    let rel = lock.path().strip_prefix(d).unwrap().display().to_string();
    assert!(
        line.starts_with(&format!("error: {rel}: another run (process {})", std::process::id())),
        "{line}"
    );
    drop(lock);

    let stale = stale_temp_file(&d.join("gd/examples"));
    let o = gdata(&["--resolution", "8"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        out.contains("1 already done") && out.contains("1 temporary files of killed runs removed"),
        "{out}"
    );
    assert!(!stale.exists());
    assert_eq!(std::fs::read_dir(d.join("gd/examples")).unwrap().count(), examples);
    assert!(!d.join("gd/.partial").exists());
}

/// Item 10: one failure policy for the long jobs. `data make` used to exit 0 when an object
/// failed; now every job lists the failures, keeps the others, and exits 1 unless
/// `--keep-going`.
#[test]
fn data_make_fails_when_an_object_failed_unless_keep_going() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("meshes/boxes")).unwrap();
    write_cube(&d.join("meshes/boxes/good.ply"), 0.04);
    // A mesh with faces but no volume (every vertex on one line): the watertight conversion and
    // the mass properties of the object have nothing to work with.
    std::fs::write(d.join("meshes/boxes/flat.obj"), "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").unwrap();
    let args = ["data", "make", "--meshes", "meshes", "--small", "--views", "1", "--out"];
    let o = run(d, &[&args[..], &["data"]].concat());
    // The job's summary lists the failure on stderr before the error line (and a warning).
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("failed boxes_flat: meshes/boxes/flat.obj: mesh has no faces"), "{err}");
    let line = err.lines().last().unwrap_or_default();
    assert!(line.starts_with("error: 1 of 2 objects failed (first boxes_flat"), "{line}");
    assert!(line.ends_with("--keep-going accepts the others"), "{line}");
    // The good object was made all the same.
    let made = |root: &str| {
        std::fs::read_dir(d.join(root))
            .unwrap()
            .filter_map(|e| e.ok())
            .any(|e| e.file_name().to_string_lossy().contains("good") && e.path().join("mesh.ply").is_file())
    };
    assert!(made("data"), "the object that did not fail is kept");
    let o = run(d, &[&args[..], &["data2", "--keep-going"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(made("data2"));
}

/// `--device wgpu` in a build without the GPU backend (the default build): one line saying how
/// to get it, before any file is read or written; an unknown device is refused by clap.
#[test]
fn a_gpu_device_without_the_backend_is_refused_before_any_work() {
    if cfg!(feature = "wgpu") {
        eprintln!("skipped: this build has the wgpu backend");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = run(d, &["train", "completion", "--data", "nodata", "--out", "run", "--device", "wgpu"]);
    assert_eq!(
        error_line(&o),
        "error: invalid configuration: device wgpu: this build has no GPU backend; build with `--features wgpu` \
         (cargo build --release --features wgpu)"
    );
    assert!(!d.join("run").exists(), "nothing written");
    let o =
        run(d, &["train", "grasp", "--data", "nodata", "--stage", "1", "--out", "run", "--device", "wgpu"]);
    assert_eq!(
        error_line(&o),
        "error: invalid configuration: device wgpu: this build has no GPU backend; build with `--features wgpu` \
         (cargo build --release --features wgpu)"
    );
    assert!(!d.join("run").exists(), "nothing written");
    let o = run(d, &["train", "completion", "--data", "nodata", "--out", "run", "--device", "cuda"]);
    assert_eq!(o.status.code(), Some(2), "clap refuses an unknown device");
    assert!(String::from_utf8_lossy(&o.stderr).contains("possible values: cpu, wgpu"));
}
