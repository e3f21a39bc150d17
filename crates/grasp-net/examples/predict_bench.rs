//! Benchmark of `GraspPredictor::predict` (stage 1 sampling + stage 2, N grasps) for a
//! configuration with freshly initialised weights (the speed does not depend on the values).
//!
//! `cargo run --release -p shapegrasp-grasp-net --example predict_bench -- [cpu|tiny] [N] [REPEATS]`
//! prints the parameter count and the median, min and max wall time of the repeats.

use std::time::Instant;

use shapegrasp_grasp_net::model::{JointModel, PoseModel};
use shapegrasp_grasp_net::{
    Device, GraspMeta, GraspNetConfig, GraspPredictor, GraspTrainConfig, OccupancyGrid, PoseSampler,
    num_params,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("cpu", String::as_str);
    let n: usize = args.get(2).map_or(Ok(1000), |s| s.parse())?;
    let repeats: usize = args.get(3).map_or(Ok(15), |s| s.parse())?;
    let cfg: GraspNetConfig = GraspTrainConfig::preset(preset).ok_or("unknown preset")?.net;
    let dof = 12;
    let d = Device::flex();
    let pose = PoseModel::new(&cfg, 0, &d);
    let joint = JointModel::new(&cfg, dof, 0, &d);
    let meta = GraspMeta {
        hand: "bench".into(),
        dof,
        joint_names: (0..dof).map(|j| format!("j{j}")).collect(),
        resolution: cfg.resolution,
        half_extent: cfg.half_extent,
        postures: None,
    };
    let (p1, p2) = (num_params(&pose), num_params(&joint));
    let params = p1 + p2;
    let predictor = GraspPredictor::new(PoseSampler::new(cfg.clone(), pose, &d), meta, joint)?;
    let r = cfg.resolution;
    let grid = OccupancyGrid::sample([0.0, 0.0, 0.1], cfg.half_extent, r, |p| {
        p.iter()
            .map(|q| ((q.x.abs() < 0.05 && q.y.abs() < 0.03 && (q.z - 0.1).abs() < 0.08) as u8) as f32)
            .collect()
    })?;
    let first = predictor.predict(&grid, n, 0)?; // warm-up
    // A checksum of the outputs, to compare runs (e.g. with different RAYON_NUM_THREADS).
    let sum: f64 = first
        .iter()
        .map(|g| g.position.x as f64 + g.quality as f64 + g.joints.iter().map(|&q| q as f64).sum::<f64>())
        .sum();
    println!("checksum of the seed-0 prediction: {sum:.9}");
    let mut times = Vec::new();
    for i in 0..repeats {
        let t = Instant::now();
        let g = predictor.predict(&grid, n, i as u64)?;
        times.push(t.elapsed().as_secs_f64());
        assert_eq!(g.len(), n);
    }
    times.sort_by(f64::total_cmp);
    let mut t1 = Vec::new();
    for i in 0..repeats {
        let t = Instant::now();
        predictor.sampler().sample_relative(&grid, n, i as u64)?;
        t1.push(t.elapsed().as_secs_f64());
    }
    t1.sort_by(f64::total_cmp);
    println!(
        "preset {preset}: {params} parameters (stage 1 {p1}, stage 2 {p2}); predict N={n}: median {:.1} ms, min {:.1} ms, max {:.1} ms over {repeats} runs",
        times[times.len() / 2] * 1e3,
        times[0] * 1e3,
        times[times.len() - 1] * 1e3
    );
    println!(
        "  of which stage 1 sampling: median {:.1} ms, min {:.1} ms",
        t1[t1.len() / 2] * 1e3,
        t1[0] * 1e3
    );
    Ok(())
}
