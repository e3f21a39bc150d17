//! Agreement of `Occupancy` with trimesh (embree rays) and libigl (fast winding number) on the
//! YCB test meshes: >= 99.9 % of 100k uniform points per object. Reference labels:
//! assets/reference/ycb_occupancy.npz, made by tools/reference/ycb_occupancy.py.
//!
//! Objects come from ../shared/assets/ycb_16k_ply (or $SHAPEGRASP_SHARED; skipped when absent)
//! and assets/ycb/ in the repository (always, once present).

mod common;

use std::path::PathBuf;

use rayon::prelude::*;
use shapegrasp_geometry::Occupancy;

const MIN_AGREEMENT: f64 = 0.999;

fn unpack(packed: &[u8], n: usize) -> Vec<bool> {
    (0..n).map(|i| packed[i / 8] & (0x80 >> (i % 8)) != 0).collect()
}

#[test]
fn ycb_agreement_with_trimesh_and_libigl() {
    let npz = common::repo_root().join("assets/reference/ycb_occupancy.npz");
    let mut archive = npyz::npz::NpzArchive::open(&npz).expect("reference labels are in the repository");
    let scalar_i64 = |a: &mut npyz::npz::NpzArchive<_>, name: &str| -> i64 {
        a.by_name(name).unwrap().unwrap().into_vec::<i64>().unwrap()[0]
    };
    let n = scalar_i64(&mut archive, "n_points") as usize;
    let seed = scalar_i64(&mut archive, "seed") as u64;
    let padding = archive.by_name("padding").unwrap().unwrap().into_vec::<f64>().unwrap()[0];

    let mut files: Vec<PathBuf> = Vec::new();
    let local = common::repo_root().join("assets/ycb");
    if let Ok(rd) = std::fs::read_dir(&local) {
        files.extend(rd.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "ply")));
    }
    match common::shared_dir() {
        Some(s) => {
            let dir = s.join("assets/ycb_16k_ply");
            files.extend(std::fs::read_dir(&dir).unwrap().flatten().map(|e| e.path()));
        }
        None => eprintln!("skipping the ../shared YCB objects: ../shared not found (set SHAPEGRASP_SHARED)"),
    }
    files.sort();
    files.dedup_by(|a, b| a.file_name() == b.file_name());
    if files.is_empty() {
        eprintln!("no YCB objects found (assets/ycb/ or ../shared): nothing to compare");
        return;
    }
    // Read the (small) reference arrays first, then compare objects in parallel.
    let mut jobs = Vec::new();
    for path in &files {
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let Some(ig) = archive.by_name(&format!("{stem}_igl")).unwrap() else {
            eprintln!("{stem}: no reference labels, skipped");
            continue;
        };
        let ig = unpack(&ig.into_vec::<u8>().unwrap(), n);
        let xor = archive.by_name(&format!("{stem}_trimesh_xor")).unwrap().unwrap();
        let tm: Vec<bool> =
            unpack(&xor.into_vec::<u8>().unwrap(), n).iter().zip(&ig).map(|(x, i)| x ^ i).collect();
        jobs.push((stem, path.clone(), tm, ig));
    }
    let results: Vec<(String, f64, f64)> = jobs
        .par_iter()
        .map(|(stem, path, tm, ig)| {
            let mesh = common::read_ply(path).unwrap();
            let points = common::reference_points(&mesh, n, seed, padding);
            let ours = Occupancy::new(&mesh).unwrap().contains(&points);
            let agree = |r: &[bool]| ours.iter().zip(r).filter(|(a, b)| a == b).count() as f64 / n as f64;
            (stem.clone(), agree(tm), agree(ig))
        })
        .collect();
    let compared = results.len();
    let mut worst = (1.0f64, String::new());
    let mut failures = Vec::new();
    for (stem, a_tm, a_ig) in results {
        println!("{stem}: agreement trimesh {a_tm:.5}, libigl {a_ig:.5}");
        if a_tm.min(a_ig) < worst.0 {
            worst = (a_tm.min(a_ig), stem.clone());
        }
        if a_tm < MIN_AGREEMENT || a_ig < MIN_AGREEMENT {
            failures.push(format!("{stem}: trimesh {a_tm:.5}, libigl {a_ig:.5}"));
        }
    }
    println!("{compared} objects, minimum agreement {:.5} ({})", worst.0, worst.1);
    assert_eq!(compared, files.len(), "every YCB object found must have reference labels");
    assert!(failures.is_empty(), "below {MIN_AGREEMENT}: {failures:?}");
}
