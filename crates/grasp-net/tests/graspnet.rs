//! Tests of the grasp network on synthetic data (tiny configurations; no files outside the
//! temporary directories).

use std::path::Path;

use rand::RngExt;
use shapegrasp_geometry::math::{Quat, Vec3};
use shapegrasp_geometry::rng;
use shapegrasp_grasp_net::data::META_FILE;
use shapegrasp_grasp_net::model::{
    JointLabels, JointModel, JointOutputs, PoseModel, multi_head_loss, param_values,
};
use shapegrasp_grasp_net::pose::RelPose;
use shapegrasp_grasp_net::predict::{HostOutputs, decode, max_logit_heads};
use shapegrasp_grasp_net::train::EpochMetrics;
use shapegrasp_grasp_net::{
    Device, GraspDataset, GraspExample, GraspKind, GraspMeta, GraspNetConfig, GraspPredictor,
    GraspTrainConfig, LocalGrid, OccupancyGrid, PoseSampler, Stage, train,
};

use burn::prelude::*;

const DOF: usize = 3;

fn meta(r: usize) -> GraspMeta {
    GraspMeta {
        hand: "toy".into(),
        dof: DOF,
        joint_names: (0..DOF).map(|j| format!("j{j}")).collect(),
        resolution: r,
        half_extent: 0.18,
        postures: None,
    }
}

/// Mode A: top grasp (palm z down) above the object, joints 0.2; mode B: side grasp (palm z along
/// -x) at +x, joints 0.8.
const MODE_A: Vec3 = Vec3::new(0.0, 0.0, 0.15);
const MODE_B: Vec3 = Vec3::new(0.15, 0.0, 0.0);

fn mode_rotation(b: bool) -> Quat {
    if b {
        Quat::from_rotation_y(-std::f32::consts::FRAC_PI_2)
    } else {
        Quat::from_rotation_x(std::f32::consts::PI)
    }
}

fn box_grid(r: usize, center: [f32; 3]) -> OccupancyGrid {
    OccupancyGrid::sample(center, 0.18, r, |p| {
        p.iter()
            .map(|q| {
                let d = *q - Vec3::from_array(center);
                (d.x.abs() < 0.06 && d.y.abs() < 0.04 && d.z.abs() < 0.08) as u8 as f32
            })
            .collect()
    })
    .unwrap()
}

/// A synthetic GDATA directory with `views` example files.
fn write_gdata(root: &Path, r: usize, views: usize, grasps: usize) {
    GraspDataset::create(root, &meta(r)).unwrap();
    let mut rng = rng::seeded(11);
    for v in 0..views {
        let center = [0.5 + 0.01 * v as f32, -0.2, 0.1];
        let c = Vec3::from_array(center);
        let mut ex = GraspExample {
            grid: box_grid(r, center),
            positions: Vec::new(),
            orientations: Vec::new(),
            joints: Vec::new(),
            quality: Vec::new(),
            kind: Vec::new(),
        };
        for g in 0..grasps {
            let b = g % 2 == 1;
            let mut n = || rng.random_range(-1.0f32..1.0);
            let jitter = Vec3::new(n(), n(), n()) * 0.005;
            ex.positions.push(c + if b { MODE_B } else { MODE_A } + jitter);
            let roll = Quat::from_rotation_z(0.05 * n());
            ex.orientations.push(mode_rotation(b) * roll);
            let q = if b { 0.8 } else { 0.2 };
            ex.joints.extend((0..DOF).map(|_| q + 0.01 * n()));
            ex.quality.push(if b { 0.1 } else { 0.05 });
            ex.kind.push(if g % 5 == 4 { GraspKind::Sampled } else { GraspKind::Planner });
        }
        ex.write(&root.join("examples").join(format!("obj{v:03}_view0.npz")), DOF).unwrap();
    }
}

fn tiny_config() -> GraspTrainConfig {
    GraspTrainConfig {
        learning_rate: 3e-3,
        max_epochs: 4,
        steps_per_epoch: Some(15),
        val_fraction: 0.2,
        ..GraspTrainConfig::tiny()
    }
}

fn read_metrics(path: &Path) -> Vec<EpochMetrics> {
    std::fs::read_to_string(path).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn stage1_likelihood_decreases_and_samples_cover_both_modes() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = (tmp.path().join("gdata"), tmp.path().join("run"));
    write_gdata(&data, 8, 6, 40);
    let cfg = tiny_config();
    let mut steps = 0;
    let outcome = train(&data, Stage::One, &cfg, &run, false, &mut |_| steps += 1).unwrap();
    assert_eq!(steps, 4 * 15);
    assert_eq!(outcome.views, (5, 1));
    assert_eq!(outcome.out_of_range, 0);
    let m = read_metrics(&run.join("stage1/metrics.jsonl"));
    assert_eq!(m.len(), 4);
    let (first, last) = (m[0].val_loss, m[3].val_loss);
    // A uniform model has NLL 6 ln 16 = 16.6 nats; two sharp modes need about ln 2 + a few bins.
    eprintln!("stage 1 validation NLL per epoch: {:?}", m.iter().map(|e| e.val_loss).collect::<Vec<_>>());
    let uniform = 6.0 * 16f64.ln();
    assert!(
        last < first - 1.0 && last < 0.5 * uniform,
        "validation NLL {first} -> {last} (uniform {uniform})"
    );

    let sampler = PoseSampler::load(&run).unwrap();
    let grid = box_grid(8, [0.0, 0.0, 0.0]);
    let poses = sampler.sample(&grid, 1000, 5).unwrap();
    assert_eq!(poses.len(), 1000);
    let (mut a, mut b, mut a_down) = (0, 0, 0);
    for p in &poses {
        let (da, db) = (p.translation.distance(MODE_A), p.translation.distance(MODE_B));
        if da < 0.06 {
            a += 1;
            a_down += ((p.rotation * Vec3::Z).z < -0.7) as usize;
        } else if db < 0.06 {
            b += 1;
        }
    }
    eprintln!("samples near mode A {a} (palm z down {a_down}), near mode B {b}");
    assert!(a + b > 700, "only {} of 1000 samples near a mode (A {a}, B {b})", a + b);
    assert!(a > 250 && b > 250, "modes unbalanced: A {a}, B {b}");
    assert!(a_down as f64 > 0.6 * a as f64, "top grasps with palm z down: {a_down} of {a}");
    // Deterministic for a seed.
    let again = sampler.sample(&grid, 1000, 5).unwrap();
    assert!(
        poses.iter().zip(&again).all(|(p, q)| p.translation == q.translation && p.rotation == q.rotation)
    );
}

fn outputs(
    joints: Vec<f32>,
    corr: Vec<f32>,
    quality: Vec<f32>,
    logits: Vec<f32>,
    m: usize,
    k: usize,
    j: usize,
) -> JointOutputs {
    let d = Device::flex();
    JointOutputs {
        joints: Tensor::from_data(TensorData::new(joints, [m, k, j]), &d),
        correction: Tensor::from_data(TensorData::new(corr, [m, k, 6]), &d),
        quality: Tensor::from_data(TensorData::new(quality, [m, k]), &d),
        logits: Tensor::from_data(TensorData::new(logits, [m, k]), &d),
    }
}

#[test]
fn multi_head_loss_trains_the_nearest_head() {
    let d = Device::flex();
    // Two poses, three heads, two joints. Pose 0's label (1, 1) is nearest head 2, pose 1's
    // label (0, 0) nearest head 0.
    let joints = vec![0.0, 0.0, 2.0, 2.0, 1.1, 0.9, /* pose 1 */ 0.1, 0.0, 1.0, 1.0, -1.0, 0.5];
    let mut corr = vec![0.0; 2 * 3 * 6];
    corr[2 * 6] = 1.0; // pose 0, head 2: dt_x = 1
    corr[6] = 5.0; // pose 1, head 1 (not chosen): ignored
    let quality = vec![9.0, 9.0, 0.5, /* pose 1 */ 0.2, 9.0, 9.0];
    let logits = vec![0.0, 0.0, 0.0, /* pose 1 */ 2.0, 0.0, 0.0];
    let out = outputs(joints, corr, quality, logits, 2, 3, 2);
    let labels = JointLabels {
        joints: Tensor::from_data(TensorData::new(vec![1.0f32, 1.0, 0.0, 0.0], [2, 2]), &d),
        correction: Tensor::from_data(TensorData::new(vec![0.0f32; 12], [2, 6]), &d),
        quality: Tensor::from_data(TensorData::new(vec![1.0f32, 0.0], [2]), &d),
    };
    let l = multi_head_loss(&out, &labels, 2.0, 3.0);
    let chosen: Vec<i64> = l.chosen.into_data().iter::<i64>().collect();
    assert_eq!(chosen, vec![2, 0]);
    let v = |t: Tensor<1>| t.into_data().iter::<f32>().next().unwrap() as f64;
    let joint = (0.01 + 0.01 + 0.01) / 2.0; // pose 0: 0.1^2 + 0.1^2; pose 1: 0.1^2
    let correction = (1.0 + 0.0) / 2.0;
    let quality = (0.25 + 0.04) / 2.0;
    let ce0 = 3f64.ln();
    let ce1 = -(2.0 - (2f64.exp() + 2.0).ln());
    let ce = (ce0 + ce1) / 2.0;
    assert!((v(l.joint.clone()) - joint).abs() < 1e-6);
    assert!((v(l.correction.clone()) - correction).abs() < 1e-6);
    assert!((v(l.quality.clone()) - quality).abs() < 1e-6);
    assert!((v(l.cross_entropy.clone()) - ce).abs() < 1e-5);
    let total = joint + 2.0 * correction + 3.0 * quality + ce;
    assert!((v(l.total) - total).abs() < 1e-5);
}

#[test]
fn inference_takes_the_max_logit_head_and_applies_its_correction() {
    assert_eq!(max_logit_heads(&[0.0, 3.0, 1.0, 5.0, -1.0, 5.0], 3), vec![1, 0]);
    let cfg = GraspNetConfig::tiny();
    // One pose, two heads, one joint.
    let out = HostOutputs {
        rows: 1,
        heads: 2,
        dof: 1,
        joints: vec![0.3, 0.7],
        correction: vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0],
        quality: vec![0.9, 0.4],
        logits: vec![-1.0, 1.0],
    };
    let pose = RelPose { position: Vec3::new(0.0, 0.0, 0.1), orientation: Quat::IDENTITY };
    let g = &decode(&cfg, Vec3::new(1.0, 2.0, 3.0), &[pose], &out)[0];
    assert_eq!(g.head, 1);
    assert_eq!(g.joints, vec![0.7]);
    assert!((g.quality - 0.4 * cfg.quality_scale).abs() < 1e-7);
    assert!((g.position - Vec3::new(1.0 + cfg.translation_scale, 2.0, 3.1)).length() < 1e-6);
    let want = Quat::from_rotation_z(2.0 * cfg.rotation_scale);
    assert!(g.orientation.dot(want).abs() > 1.0 - 1e-6);
}

fn random_predictor(heads: usize, seed: u64) -> GraspPredictor {
    let cfg = GraspNetConfig { heads, ..GraspNetConfig::tiny() };
    let d = Device::flex();
    let sampler = PoseSampler::new(cfg.clone(), PoseModel::new(&cfg, seed, &d), &d);
    GraspPredictor::new(sampler, meta(8), JointModel::new(&cfg, DOF, seed, &d)).unwrap()
}

#[test]
fn predict_uses_the_max_logit_head_and_save_load_is_identical() {
    let p = random_predictor(5, 3);
    let grid = box_grid(8, [0.3, 0.1, 0.2]);
    let grasps = p.predict(&grid, 200, 9).unwrap();
    assert_eq!(grasps.len(), 200);
    assert!(grasps.windows(2).all(|w| w[0].quality >= w[1].quality), "sorted by quality");
    // The same poses through stage 2 by hand: every grasp's head is its row's max-logit head.
    let poses = p.sampler().sample_relative(&grid, 200, 9).unwrap();
    let host = HostOutputs::from_tensors(p.joint_outputs(&grid, &poses).unwrap());
    let heads = max_logit_heads(&host.logits, 5);
    let mut by_hand = decode(p.config(), grid.center_vec(), &poses, &host);
    for (g, &h) in by_hand.iter().zip(&heads) {
        assert_eq!(g.head, h);
    }
    by_hand.sort_by(|a, b| b.quality.total_cmp(&a.quality));
    for (a, b) in grasps.iter().zip(&by_hand) {
        assert_eq!(
            (a.position, a.orientation, &a.joints, a.head),
            (b.position, b.orientation, &b.joints, b.head)
        );
        assert_eq!(a.quality, b.quality.max(0.0));
    }
    assert!(
        heads.iter().collect::<std::collections::HashSet<_>>().len() > 1,
        "random net uses several heads"
    );

    let tmp = tempfile::tempdir().unwrap();
    p.save(tmp.path()).unwrap();
    let q = GraspPredictor::load(tmp.path()).unwrap();
    assert_eq!(q.predict(&grid, 200, 9).unwrap(), grasps);
    assert_eq!(q.meta().joint_names, vec!["j0", "j1", "j2"]);

    // Wrong grid for the model, and broken model files, are errors.
    assert!(p.predict(&box_grid(16, [0.0; 3]), 10, 0).is_err());
    std::fs::write(tmp.path().join("stage2.bpk"), b"garbage").unwrap();
    let e = GraspPredictor::load(tmp.path()).unwrap_err().to_string();
    assert!(e.contains("stage2.bpk"), "{e}");
}

fn weights(path: &Path) -> Vec<Vec<f32>> {
    let net = JointModel::new(&GraspNetConfig::tiny(), DOF, 99, &Device::flex());
    param_values(&shapegrasp_completion::store::load_module(net, path).unwrap())
}

#[test]
fn stage2_resume_reproduces_the_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("gdata");
    write_gdata(&data, 8, 5, 20);
    let cfg = GraspTrainConfig { max_epochs: 2, steps_per_epoch: Some(4), ..tiny_config() };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let out_a = train(&data, Stage::Two, &cfg, &a, false, &mut |_| {}).unwrap();
    let one = GraspTrainConfig { max_epochs: 1, ..cfg.clone() };
    train(&data, Stage::Two, &one, &b, false, &mut |_| {}).unwrap();
    // A second fresh start in the same directory is refused.
    assert!(train(&data, Stage::Two, &one, &b, false, &mut |_| {}).is_err());
    let out_b = train(&data, Stage::Two, &cfg, &b, true, &mut |_| {}).unwrap();
    assert_eq!(out_b.state.epoch, 2);
    assert_eq!(out_b.state.step, out_a.state.step);
    let strip = |m: &[EpochMetrics]| {
        m.iter().map(|e| (e.train_loss, e.val_loss, e.val_joint, e.lr)).collect::<Vec<_>>()
    };
    // Logged losses of the resumed run's first epoch come back from state.json: serde_json's
    // default float parsing may be off by one ulp, so they compare within 1e-12 (the weights,
    // below, compare exactly).
    let (ha, hb) = (strip(&out_a.state.history), strip(&out_b.state.history));
    assert_eq!(ha.len(), hb.len());
    for (x, y) in ha.iter().zip(&hb) {
        assert!(
            (x.0 - y.0).abs() <= 1e-12 * x.0.abs() && (x.1 - y.1).abs() <= 1e-12 * x.1.abs(),
            "{x:?} vs {y:?}"
        );
        assert_eq!((x.2, x.3), (y.2, y.3));
    }
    assert_eq!(
        weights(&a.join("stage2/checkpoint/epoch-0002/model.bpk")),
        weights(&b.join("stage2/checkpoint/epoch-0002/model.bpk"))
    );
    assert_eq!(read_metrics(&b.join("stage2/metrics.jsonl")).len(), 2);
    assert!(out_a.state.history[0].val_joint.is_some());
}

#[test]
fn tiny_two_stage_run_gives_well_formed_grasps() {
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = (tmp.path().join("gdata"), tmp.path().join("run"));
    write_gdata(&data, 8, 5, 30);
    let cfg = tiny_config();
    train(&data, Stage::One, &cfg, &run, false, &mut |_| {}).unwrap();
    let o2 = train(&data, Stage::Two, &cfg, &run, false, &mut |_| {}).unwrap();
    let h = &o2.state.history;
    let (j0, j1) = (h[0].val_joint.unwrap(), h.last().unwrap().val_joint.unwrap());
    assert!(j1 < j0, "joint error {j0} -> {j1}");
    // Another configuration in the same run directory is refused.
    let other = GraspTrainConfig { net: GraspNetConfig { bins: 8, ..cfg.net.clone() }, ..cfg.clone() };
    assert!(train(&data, Stage::Two, &other, &tmp.path().join("run"), true, &mut |_| {}).is_err());

    let p = GraspPredictor::load(&run).unwrap();
    let grid = box_grid(8, [0.2, 0.0, 0.1]);
    let grasps = p.predict(&grid, 300, 1).unwrap();
    assert_eq!(grasps.len(), 300);
    for g in &grasps {
        assert!(g.position.is_finite() && (g.orientation.length() - 1.0).abs() < 1e-4);
        assert_eq!(g.joints.len(), DOF);
        assert!(g.joints.iter().all(|q| q.is_finite()) && g.quality >= 0.0 && g.head < 5);
    }
    assert!(grasps.windows(2).all(|w| w[0].quality >= w[1].quality));
}

fn expect_corrupt(root: &Path, name: &str, edit: impl FnOnce(&mut GraspExample), want: &str) {
    std::fs::create_dir_all(root.join("bad")).unwrap();
    let path = root.join("bad").join(name);
    let ds = GraspDataset::open(root).unwrap();
    let mut ex = ds.example(0).unwrap();
    edit(&mut ex);
    // Written without the writer's checks: raw arrays, as a broken generator might.
    let r = ex.grid.resolution;
    let mut z = shapegrasp_geometry::io::npy::NpzBuilder::new();
    z.add("grid", &[r, r, r], &ex.grid.values).unwrap();
    z.add("center", &[3], &ex.grid.center).unwrap();
    z.add_points("positions", &ex.positions).unwrap();
    let q: Vec<f32> = ex.orientations.iter().flat_map(|q| q.to_array()).collect();
    z.add("orientations", &[ex.orientations.len(), 4], &q).unwrap();
    let n = ex.positions.len();
    z.add("joints", &[n, ex.joints.len() / n], &ex.joints).unwrap();
    z.add("quality", &[ex.quality.len()], &ex.quality).unwrap();
    let k: Vec<u8> = ex.kind.iter().map(|&k| k as u8).collect();
    z.add("kind", &[k.len()], &k).unwrap();
    z.write(&path).unwrap();
    let e = GraspExample::read(&path, &ds.meta).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains(want), "expected '{want}' in: {e}");
}

#[test]
fn gdata_reader_rejects_malformed_files() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path();
    write_gdata(root, 4, 1, 4);
    let ds = GraspDataset::open(root).unwrap();
    let ex = ds.example(0).unwrap();
    assert_eq!((ex.len(), ex.joints.len()), (4, 4 * DOF));
    assert_eq!(ex.kind, vec![GraspKind::Planner; 4]);

    // An example without grasps round-trips (and is skipped by training).
    let empty = GraspExample {
        positions: vec![],
        orientations: vec![],
        joints: vec![],
        quality: vec![],
        kind: vec![],
        ..ex.clone()
    };
    std::fs::create_dir_all(root.join("bad")).unwrap();
    empty.write(&root.join("bad/empty.npz"), DOF).unwrap();
    assert_eq!(GraspExample::read(&root.join("bad/empty.npz"), &ds.meta).unwrap(), empty);

    expect_corrupt(root, "nan.npz", |e| e.positions[1].y = f32::NAN, "positions");
    expect_corrupt(
        root,
        "quat.npz",
        |e| e.orientations[0] = Quat::from_xyzw(0.0, 0.0, 0.0, 2.0),
        "unit quaternion",
    );
    expect_corrupt(root, "rows.npz", |e| e.quality.pop().map(|_| ()).unwrap(), "quality");
    expect_corrupt(root, "neg.npz", |e| e.quality[0] = -0.1, "negative quality");
    expect_corrupt(root, "prob.npz", |e| e.grid.values[3] = 1.5, "probability");
    expect_corrupt(root, "dof.npz", |e| e.joints.truncate(4 * (DOF - 1)), "joints");
    std::fs::write(root.join("bad/zz_broken.npz"), b"not a zip").unwrap();
    let e = GraspExample::read(&root.join("bad/zz_broken.npz"), &ds.meta).unwrap_err().to_string();
    assert!(e.contains("zz_broken.npz"), "{e}");
    // A grid of another resolution than meta.json says.
    let other = GraspMeta { resolution: 8, ..ds.meta.clone() };
    let e = GraspExample::read(&ds.files[0], &other).unwrap_err().to_string();
    assert!(e.contains("grid") && e.contains("shape"), "{e}");
    // Broken metadata.
    std::fs::write(
        root.join(META_FILE),
        br#"{"hand": "x", "dof": 2, "joint_names": ["a"], "resolution": 4, "half_extent": 0.18}"#,
    )
    .unwrap();
    let e = GraspDataset::open(root).unwrap_err().to_string();
    assert!(e.contains("meta.json") && e.contains("dof"), "{e}");
    std::fs::write(root.join(META_FILE), b"{").unwrap();
    assert!(GraspDataset::open(root).unwrap_err().to_string().contains("meta.json"));
}

#[test]
fn presets_match_the_config_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/grasp");
    for name in ["cpu", "tiny"] {
        let cfg = GraspTrainConfig::load(&dir.join(format!("{name}.json"))).unwrap();
        assert_eq!(cfg, GraspTrainConfig::preset(name).unwrap(), "{name}.json differs from the preset");
    }
}

/// Ambiguous labels (the paper's butter-box case in miniature): the same top grasp is labelled
/// half the time with one finger posture (joints 0.2) and half with another (0.8).
fn write_ambiguous_gdata(root: &Path, views: usize, grasps: usize) {
    GraspDataset::create(root, &meta(8)).unwrap();
    let mut rng = rng::seeded(5);
    for v in 0..views {
        let center = [0.0, 0.01 * v as f32, 0.1];
        let c = Vec3::from_array(center);
        let mut ex = GraspExample {
            grid: box_grid(8, center),
            positions: Vec::new(),
            orientations: Vec::new(),
            joints: Vec::new(),
            quality: Vec::new(),
            kind: Vec::new(),
        };
        for _ in 0..grasps {
            let mut n = || rng.random_range(-1.0f32..1.0);
            ex.positions.push(c + MODE_A + Vec3::new(n(), n(), n()) * 0.005);
            ex.orientations.push(mode_rotation(false));
            let q = if rng.random::<bool>() { 0.8 } else { 0.2 };
            ex.joints.extend([q; DOF]);
            ex.quality.push(0.05);
            ex.kind.push(GraspKind::Planner);
        }
        ex.write(&root.join("examples").join(format!("amb{v:03}.npz")), DOF).unwrap();
    }
}

#[test]
fn multi_head_keeps_ambiguous_postures_apart_where_one_head_averages() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("gdata");
    write_ambiguous_gdata(&data, 5, 40);
    let grid = box_grid(8, [0.0, 0.0, 0.1]);
    let poses = vec![RelPose { position: MODE_A, orientation: mode_rotation(false) }; 50];
    let mut near_mode = Vec::new();
    for heads in [5, 1] {
        let net = GraspNetConfig { heads, ..GraspNetConfig::tiny() };
        let cfg = GraspTrainConfig { net, max_epochs: 5, ..tiny_config() };
        let run = tmp.path().join(format!("run{heads}"));
        // Stage 2 alone; the predictor needs some stage-1 weights, which play no part here.
        train(&data, Stage::Two, &cfg, &run, false, &mut |_| {}).unwrap();
        store_stage1(&cfg.net, &run);
        let p = GraspPredictor::load(&run).unwrap();
        let host = HostOutputs::from_tensors(p.joint_outputs(&grid, &poses).unwrap());
        let g = decode(&cfg.net, grid.center_vec(), &poses, &host);
        let near = g
            .iter()
            .filter(|g| g.joints.iter().all(|&q| (q - 0.2).abs() < 0.12 || (q - 0.8).abs() < 0.12))
            .count();
        eprintln!("{heads} head(s): {near}/50 near a posture, first joints {:?}", &g[0].joints);
        near_mode.push(near);
    }
    let (multi, single) = (near_mode[0], near_mode[1]);
    assert!(
        multi >= 40 && single <= 10,
        "predictions near a labelled posture: 5 heads {multi}/50, 1 head {single}/50"
    );
}

fn store_stage1(cfg: &GraspNetConfig, run: &Path) {
    let net = PoseModel::new(cfg, 0, &Device::flex());
    shapegrasp_completion::store::save_module(&net, &run.join("stage1.bpk")).unwrap();
}

/// A grid holding a box of half extents `e` (m) at its centre.
fn shaped_grid(center: [f32; 3], e: Vec3) -> OccupancyGrid {
    OccupancyGrid::sample(center, 0.18, 8, |p| {
        p.iter()
            .map(|q| {
                let d = (*q - Vec3::from_array(center)).abs();
                (d.x < e.x && d.y < e.y && d.z < e.z) as u8 as f32
            })
            .collect()
    })
    .unwrap()
}

#[test]
fn stage1_conditions_on_the_grid() {
    // Tall objects are grasped from the top (mode A), flat wide ones from the side (mode B).
    let tmp = tempfile::tempdir().unwrap();
    let (data, run) = (tmp.path().join("gdata"), tmp.path().join("run"));
    GraspDataset::create(&data, &meta(8)).unwrap();
    let (tall, flat) = (Vec3::new(0.04, 0.04, 0.15), Vec3::new(0.15, 0.15, 0.03));
    let mut rng = rng::seeded(2);
    for v in 0..8 {
        let b = v % 2 == 1;
        let center = [0.0, 0.0, 0.02 * v as f32];
        let c = Vec3::from_array(center);
        let mut ex = GraspExample {
            grid: shaped_grid(center, if b { flat } else { tall }),
            positions: Vec::new(),
            orientations: Vec::new(),
            joints: Vec::new(),
            quality: Vec::new(),
            kind: Vec::new(),
        };
        for _ in 0..30 {
            let mut n = || rng.random_range(-1.0f32..1.0);
            ex.positions.push(c + if b { MODE_B } else { MODE_A } + Vec3::new(n(), n(), n()) * 0.005);
            ex.orientations.push(mode_rotation(b));
            ex.joints.extend([0.5; DOF]);
            ex.quality.push(0.05);
            ex.kind.push(GraspKind::Planner);
        }
        ex.write(&data.join("examples").join(format!("s{v:03}.npz")), DOF).unwrap();
    }
    let cfg = GraspTrainConfig { max_epochs: 12, val_fraction: 0.0, ..tiny_config() };
    train(&data, Stage::One, &cfg, &run, false, &mut |_| {}).unwrap();
    let sampler = PoseSampler::load(&run).unwrap();
    for (shape, mode, name) in [(tall, MODE_A, "tall"), (flat, MODE_B, "flat")] {
        let poses = sampler.sample(&shaped_grid([0.0, 0.0, 0.0], shape), 500, 1).unwrap();
        let right = poses.iter().filter(|p| p.translation.distance(mode) < 0.06).count();
        eprintln!("{name}: {right}/500 samples in its mode");
        assert!(right > 400, "{name} object: only {right} of 500 samples in its grasp mode");
    }
}

#[test]
fn local_lattice_samples_the_grid_in_the_palm_frame() {
    let local = LocalGrid { points: 2, min: [0.02, -0.01, -0.03], max: [0.06, 0.01, 0.03] };
    let cfg = GraspNetConfig { local: Some(local.clone()), ..GraspNetConfig::tiny() };
    cfg.validate().unwrap();
    assert!(
        GraspNetConfig { local: Some(LocalGrid { points: 1, ..local.clone() }), ..cfg.clone() }
            .validate()
            .is_err()
    );
    // A linear occupancy field 0.5 + 2 x (x relative to the centre): trilinear sampling is exact,
    // so each lattice feature (value - 0.5) is twice the x of its world point.
    let c = [0.3, -0.1, 0.2];
    let cv = Vec3::from_array(c);
    let grid =
        OccupancyGrid::sample(c, 0.18, 8, |p| p.iter().map(|q| 0.5 + 2.0 * (q.x - cv.x)).collect()).unwrap();
    let at = Vec3::new(0.05, 0.01, 0.0);
    let poses = [
        RelPose { position: at, orientation: Quat::IDENTITY },
        // Turned half about z: the lattice's +x points to world -x.
        RelPose { position: at, orientation: Quat::from_rotation_z(std::f32::consts::PI) },
    ];
    let f: Vec<f32> = JointModel::pose_features(&cfg, &poses, &[&grid], &[0, 0], &Device::flex())
        .into_data()
        .iter::<f32>()
        .collect();
    let width = f.len() / 2;
    let pose_part = shapegrasp_grasp_net::pose::stage2_features(cfg.fourier);
    assert_eq!(width, pose_part + 8);
    for (row, sign) in [(0usize, 1.0f32), (1, -1.0)] {
        for (k, l) in local.lattice().iter().enumerate() {
            let want = 2.0 * (at.x + sign * l.x);
            let got = f[row * width + pose_part + k];
            assert!((got - want).abs() < 1e-5, "row {row} point {k} ({l:?}): {got} vs {want}");
        }
    }
    // The stage-2 network takes the wider input, and a model with it saves and loads exactly.
    let d = Device::flex();
    let sampler = PoseSampler::new(cfg.clone(), PoseModel::new(&cfg, 4, &d), &d);
    let p = GraspPredictor::new(sampler, meta(8), JointModel::new(&cfg, DOF, 4, &d)).unwrap();
    let grasps = p.predict(&grid, 50, 2).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    p.save(tmp.path()).unwrap();
    assert_eq!(GraspPredictor::load(tmp.path()).unwrap().predict(&grid, 50, 2).unwrap(), grasps);
}

/// Issue 19, item 4: `ff ff ff 7f` (a NaN) written into `stage1.bpk` made `grasp` return grasps
/// 0.3 m from the object with exit 0. The model's `meta.json` records the sha256 of both weight
/// files and loading refuses a mismatch; without a record, the finite check refuses the NaN.
#[test]
fn corrupt_stage_weights_are_refused_by_checksum_and_by_value() {
    let p = random_predictor(2, 4);
    let tmp = tempfile::tempdir().unwrap();
    p.save(tmp.path()).unwrap();
    let (stage1, meta_path) = (tmp.path().join("stage1.bpk"), tmp.path().join(META_FILE));
    let recorded = shapegrasp_completion::store::recorded_sha256(&meta_path).unwrap();
    assert_eq!(recorded.keys().collect::<Vec<_>>(), ["stage1.bpk", "stage2.bpk"]);
    assert!(GraspPredictor::load(tmp.path()).is_ok());
    let value = *param_values(p.sampler().net()).iter().flatten().find(|x| **x != 0.0).unwrap();
    let mut bytes = std::fs::read(&stage1).unwrap();
    let at = bytes.windows(4).position(|w| w == value.to_le_bytes()).unwrap();
    bytes[at..at + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]);
    std::fs::write(&stage1, bytes).unwrap();
    let e = GraspPredictor::load(tmp.path()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: sha256 ", stage1.display())), "{e}");
    assert!(e.contains(&format!("recorded in {}", meta_path.display())), "{e}");
    shapegrasp_completion::store::write_json(&meta_path, p.meta()).unwrap();
    let e = PoseSampler::load(tmp.path()).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: parameter `", stage1.display())), "{e}");
    assert!(e.contains("holds 1 non-finite values"), "{e}");
}

/// The shipped grasp model's weights match the sha256 in its meta.json.
#[test]
fn shipped_grasp_weights_match_their_recorded_sha256() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/grasp-cpu");
    let recorded = shapegrasp_completion::store::recorded_sha256(&dir.join(META_FILE)).unwrap();
    for f in ["stage1.bpk", "stage2.bpk"] {
        let actual = shapegrasp_completion::store::file_sha256(&dir.join(f)).unwrap();
        assert_eq!(recorded.get(f), Some(&actual), "{f}");
    }
    assert!(GraspPredictor::load(&dir).is_ok());
}
