//! Training speed of a configuration on synthetic GDATA (random grids and grasps, 12 joints):
//! times `steps` optimisation steps of each stage (one epoch, no early stop).
//!
//! `cargo run --release -p shapegrasp-grasp-net --example train_bench -- [cpu|tiny] [STEPS]`

use std::time::Instant;

use rand::RngExt;
use shapegrasp_geometry::math::{Quat, Vec3};
use shapegrasp_grasp_net::{
    GraspDataset, GraspExample, GraspKind, GraspMeta, GraspTrainConfig, OccupancyGrid, Stage, train,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map_or("cpu", String::as_str);
    let steps: usize = args.get(2).map_or(Ok(5), |s| s.parse())?;
    let base = GraspTrainConfig::preset(preset).ok_or("unknown preset")?;
    let cfg = GraspTrainConfig { max_epochs: 1, steps_per_epoch: Some(steps), ..base };
    let tmp = tempfile::tempdir()?;
    let (data, run) = (tmp.path().join("gdata"), tmp.path().join("run"));
    let dof = 12;
    let r = cfg.net.resolution;
    GraspDataset::create(
        &data,
        &GraspMeta {
            hand: "bench".into(),
            dof,
            joint_names: (0..dof).map(|j| format!("j{j}")).collect(),
            resolution: r,
            half_extent: cfg.net.half_extent,
            postures: None,
        },
    )?;
    let mut rng = shapegrasp_geometry::rng::seeded(0);
    let views = 2 * cfg.batch_size;
    for v in 0..views {
        let grid = OccupancyGrid::sample([0.0, 0.0, 0.1], cfg.net.half_extent, r, |p| {
            p.iter().map(|_| rng.random::<f32>()).collect()
        })?;
        let n = 100;
        let mut u = || rng.random_range(-1.0f32..1.0);
        let ex = GraspExample {
            grid,
            positions: (0..n).map(|_| Vec3::new(u(), u(), u()) * 0.2).collect(),
            orientations: (0..n).map(|_| Quat::from_scaled_axis(Vec3::new(u(), u(), u()) * 1.5)).collect(),
            joints: (0..n * dof).map(|_| u()).collect(),
            quality: (0..n).map(|_| u().abs() * 0.2).collect(),
            kind: (0..n).map(|i| if i % 4 == 0 { GraspKind::Sampled } else { GraspKind::Planner }).collect(),
        };
        ex.write(&data.join("examples").join(format!("v{v:03}.npz")), dof)?;
    }
    for stage in [Stage::One, Stage::Two] {
        let t = Instant::now();
        let out = train(&data, stage, &cfg, &run, false, &mut |_| {})?;
        let s = t.elapsed().as_secs_f64();
        println!(
            "preset {preset} stage {}: {} parameters, {steps} steps of {} views x {} grasps + validation of {} views: {:.2} s ({:.0} ms per step incl. validation share)",
            stage.number(),
            out.params,
            cfg.batch_size,
            cfg.grasps_per_view,
            out.views.1,
            s,
            s / steps as f64 * 1e3
        );
    }
    Ok(())
}
