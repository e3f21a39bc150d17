//! `shapegrasp data grasps`: grasp labels for every object of a dataset made by `data make`.
//!
//! Each object's `mesh.ply` (normalised frame) is brought to its real size and placed on the
//! table as the dataset's views place it without `--scale-aug` stretch (bounding box centred on
//! the z axis, base on `z = 0`, the table plane): `world_from_normalized = resting_pose *
//! source_from_normalized`. One grasp JSON per object, `GRASPS/<id>.json` (docs/GRASPS.md), in
//! that world frame, written atomically; objects with a file are skipped (resumable); object `i`
//! (in id order) belongs to shard `i % num_shards`; each object's seed is derived from the run
//! seed and its id, so results do not depend on sharding or thread count.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use shapegrasp_geometry::io::load_mesh;
use shapegrasp_hand::Hand;
use shapegrasp_planner::plan::{PlanParams, plan_object};

/// Arguments of `data grasps`.
#[derive(Args, Debug)]
pub struct GraspsArgs {
    /// Dataset root (made by `data make`).
    #[arg(long, value_name = "DATA")]
    data: PathBuf,
    /// Output folder: one `<id>.json` per object.
    #[arg(long, value_name = "GRASPS")]
    out: PathBuf,
    /// The hand: a directory with hand.json (or one URDF), a sidecar .json or a .urdf.
    #[arg(long, default_value = "hands/dlr_hand2")]
    hand: PathBuf,
    /// Grasps per object.
    #[arg(long, alias = "per-object", default_value_t = 10)]
    grasps: usize,
    /// Annealing chains per object (default: 2.4 per requested grasp, at least 8).
    #[arg(long)]
    chains: Option<usize>,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// This process's shard (0-based).
    #[arg(long, default_value_t = 0)]
    shard: usize,
    /// Number of shards.
    #[arg(long, default_value_t = 1)]
    num_shards: usize,
}

/// The complete objects of a dataset (folders with a `meta.json`), sorted by id.
fn dataset_objects(data: &Path) -> Result<Vec<String>> {
    let mut ids = Vec::new();
    for e in std::fs::read_dir(data).with_context(|| format!("reading dataset {}", data.display()))? {
        let e = e.with_context(|| format!("reading dataset {}", data.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') && e.path().join("meta.json").is_file() {
            ids.push(name);
        }
    }
    ids.sort();
    Ok(ids)
}

/// The object's seed: the run seed mixed with a hash of its id (FNV-1a), independent of the
/// object's position in the dataset.
fn object_seed(seed: u64, id: &str) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    for b in id.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The object's mesh in the dataset's world frame (metres, standing on `z = 0`).
fn world_mesh(object_dir: &Path) -> Result<shapegrasp_geometry::Mesh> {
    let meta = shapegrasp_datagen::read_meta(object_dir)?;
    let mut mesh = load_mesh(&object_dir.join("mesh.ply"))?;
    let source_from_normalized = meta.normalization.matrix().inverse();
    mesh.transform(&source_from_normalized);
    let rest = shapegrasp_sensor::views::resting_pose(&mesh, 0.0)?;
    mesh.transform(&rest);
    Ok(mesh)
}

fn label_object(
    a: &GraspsArgs,
    hand: &Hand,
    params: &PlanParams,
    id: &str,
    out: &Path,
) -> Result<(usize, usize)> {
    let dir = a.data.join(id);
    let mesh = world_mesh(&dir).with_context(|| format!("object {id}"))?;
    let plan = plan_object(&mesh, Some(0.0), hand, params, object_seed(a.seed, id))
        .with_context(|| format!("object {id}: {}", dir.join("mesh.ply").display()))?;
    plan.file.write(out)?;
    let robust = plan.grasps.iter().filter(|g| g.robust == Some(true)).count();
    Ok((plan.grasps.len(), robust))
}

/// Runs `data grasps`.
pub fn run(a: GraspsArgs) -> Result<()> {
    if a.num_shards == 0 || a.shard >= a.num_shards {
        bail!("--shard {} must be below --num-shards {}", a.shard, a.num_shards);
    }
    if a.grasps == 0 {
        bail!("--grasps must be positive");
    }
    let hand = Hand::load(&a.hand).with_context(|| format!("loading hand {}", a.hand.display()))?;
    let params = PlanParams {
        num_grasps: a.grasps,
        chains: a.chains.unwrap_or((a.grasps * 12).div_ceil(5).max(8)),
        ..PlanParams::default()
    };
    let all = dataset_objects(&a.data)?;
    let mine: Vec<&String> =
        all.iter().enumerate().filter(|(i, _)| i % a.num_shards == a.shard).map(|(_, id)| id).collect();
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let pb = crate::util::progress(mine.len() as u64, "objects");
    let start = Instant::now();
    let (mut done, mut skipped, mut grasps, mut robust) = (0usize, 0usize, 0usize, 0usize);
    let mut failures = Vec::new();
    for id in mine.iter().copied() {
        let out = a.out.join(format!("{id}.json"));
        if out.is_file() {
            skipped += 1;
        } else {
            match label_object(&a, &hand, &params, id, &out) {
                Ok((g, r)) => {
                    done += 1;
                    grasps += g;
                    robust += r;
                }
                Err(e) => {
                    pb.println(format!("failed: {id}: {e:#}"));
                    failures.push((id.clone(), format!("{e:#}")));
                }
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    let secs = start.elapsed().as_secs_f64();
    eprintln!(
        "shard {}/{}: {done} objects labelled ({grasps} grasps, {robust} robust), {skipped} already done, {} \
         failed; {secs:.1} s ({:.2} s/object)",
        a.shard,
        a.num_shards,
        failures.len(),
        secs / done.max(1) as f64
    );
    if !failures.is_empty() {
        bail!("{} objects failed, first {}: {}", failures.len(), failures[0].0, failures[0].1);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_seeds_differ_by_id_and_run_seed() {
        assert_eq!(object_seed(3, "box_0001"), object_seed(3, "box_0001"));
        assert_ne!(object_seed(3, "box_0001"), object_seed(3, "box_0002"));
        assert_ne!(object_seed(3, "box_0001"), object_seed(4, "box_0001"));
    }
}
