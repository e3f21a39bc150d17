//! `shapegrasp objects ...`: the procedural object library and mesh collections.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use rayon::prelude::*;
use serde::Serialize;
use shapegrasp_objects::collection::{Collection, ScanOptions};
use shapegrasp_objects::{
    Category, IndexEntry, MeshOptions, generate, object_seed, parse_categories, preview,
};

/// Generate procedural objects (default), or scan a mesh collection.
#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ObjectsArgs {
    #[command(subcommand)]
    sub: Option<ObjectsSub>,
    #[command(flatten)]
    make: MakeArgs,
}

/// Subcommands of `objects` besides generation.
#[derive(Subcommand, Debug)]
enum ObjectsSub {
    /// List the meshes of a collection folder (ShapeNetCore, URDF objects, category folders) as
    /// JSON: category, id, path, scale. The YCB test set is refused unless --allow-test-set.
    Scan(ScanArgs),
}

/// Arguments of `objects scan`.
#[derive(Args, Debug)]
struct ScanArgs {
    /// The collection's root folder.
    #[arg(long)]
    meshes: PathBuf,
    /// Read the YCB test objects anyway: for evaluation only, never for training data.
    #[arg(long)]
    allow_test_set: bool,
    /// Write the JSON here instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Arguments of object generation.
#[derive(Args, Debug)]
struct MakeArgs {
    /// Number of objects; categories take turns (object i has category i mod #categories).
    #[arg(long, default_value_t = 26)]
    n: usize,
    /// Run seed; object i gets seed `object_seed(seed, i)` (listed in index.json).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: NNNN_<category>.ply and index.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Comma-separated categories (default: all): box, can, bottle, bowl, mug, cup, plate,
    /// ellipsoid, cone, torus, banana, tool, superquadric.
    #[arg(long, default_value = "")]
    categories: String,
    /// Target triangles per mesh after decimation (0: keep the marching-cubes mesh).
    #[arg(long, default_value_t = 4000)]
    triangles: usize,
    /// Also render a picture of the first objects (up to 4 x --preview-cols) to this PNG.
    #[arg(long)]
    preview: Option<PathBuf>,
    /// Columns of the preview grid.
    #[arg(long, default_value_t = 7)]
    preview_cols: usize,
    /// Edge of one preview tile in pixels.
    #[arg(long, default_value_t = 180)]
    preview_tile: u32,
}

#[derive(Serialize)]
struct Index<'a> {
    seed: u64,
    categories: Vec<&'static str>,
    objects: &'a [IndexEntry],
}

/// Runs `objects`.
pub fn run(args: ObjectsArgs) -> Result<()> {
    match args.sub {
        Some(ObjectsSub::Scan(a)) => scan(a),
        None => make(args.make),
    }
}

fn scan(a: ScanArgs) -> Result<()> {
    let c = Collection::scan_with(&a.meshes, ScanOptions { allow_test_set: a.allow_test_set })?;
    tracing::info!("{}: {} meshes", a.meshes.display(), c.entries.len());
    crate::util::write_json(&c, a.out.as_deref())
}

fn make(a: MakeArgs) -> Result<()> {
    let Some(out) = a.out.as_deref() else { bail!("--out DIR is required to generate objects") };
    if a.n == 0 {
        bail!("--n must be at least 1");
    }
    let cats = parse_categories(&a.categories)?;
    if a.preview.is_some() {
        // Before any object is written: a bad layout must leave nothing behind.
        preview::check_layout(a.preview_cols.max(1), a.preview_tile)
            .context("--preview-tile / --preview-cols")?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let opts = MeshOptions { target_triangles: a.triangles, ..MeshOptions::default() };
    let pb = crate::util::progress(a.n as u64, "objects");
    let failures = AtomicUsize::new(0);
    let results: Vec<_> = (0..a.n)
        .into_par_iter()
        .map(|i| {
            let category = cats[i % cats.len()];
            let seed = object_seed(a.seed, i as u64);
            let file = format!("{i:04}_{category}.ply");
            let r = generate(category, seed, &opts).map_err(anyhow::Error::from).and_then(|g| {
                shapegrasp_geometry::io::save_mesh(&out.join(&file), &g.mesh)?;
                Ok(g)
            });
            pb.inc(1);
            match r {
                Ok(g) => Some((IndexEntry::new(&g, file), g)),
                Err(e) => {
                    failures.fetch_add(1, Ordering::Relaxed);
                    pb.suspend(|| eprintln!("object {i} ({category}, seed {seed}) failed: {e:#}"));
                    None
                }
            }
        })
        .collect();
    pb.finish_and_clear();
    let entries: Vec<IndexEntry> = results.iter().flatten().map(|(e, _)| e.clone()).collect();
    let index =
        Index { seed: a.seed, categories: cats.iter().map(|c| c.name()).collect(), objects: &entries };
    crate::util::write_json(&index, Some(&out.join("index.json")))?;
    tracing::info!("wrote {} objects to {}", entries.len(), out.display());
    if let Some(png) = &a.preview {
        let cols = a.preview_cols.max(1);
        let items: Vec<_> = results
            .iter()
            .flatten()
            .take(4 * cols)
            .map(|(_, g)| {
                let k = Category::ALL.iter().position(|c| *c == g.spec.category).unwrap_or(0);
                (&g.mesh, preview::palette(k))
            })
            .collect();
        if let Some(dir) = png.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let img = preview::render_grid(&items, cols, a.preview_tile)?;
        preview::save_png(&img, png)?;
        tracing::info!("preview of {} objects: {}", items.len(), png.display());
    }
    let failed = failures.into_inner();
    if failed > 0 {
        bail!("{failed} of {} objects failed (see above); index.json lists the others", a.n);
    }
    Ok(())
}
