//! `shapegrasp objects ...`: the procedural object library and mesh collections.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use shapegrasp::tools::{ObjectsOptions, make_objects};
use shapegrasp_objects::collection::{Collection, ScanOptions};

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
    #[arg(long, default_value_t = 26, value_parser = crate::args::positive)]
    n: usize,
    /// Run seed; object i gets seed `object_seed(seed, i)` (listed in index.json).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: NNNN_<category>.ply and index.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Comma-separated categories (default: all): box, can, bottle, bowl, mug, cup, plate,
    /// ellipsoid, cone, torus, banana, tool, superquadric, vessel, fruit, slab, lid; `v1` stands
    /// for the first 13 in this order, the whole library before 2026-12-24 (object sets made
    /// before then, e.g. `--n 130 --seed 601`, are made again with `--categories v1`).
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
    /// Exit successfully even when some objects failed (index.json lists the others).
    #[arg(long)]
    keep_going: bool,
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
    let Some(out) = a.out else { bail!("--out DIR is required to generate objects") };
    let o = ObjectsOptions {
        n: a.n,
        seed: a.seed,
        out,
        categories: a.categories,
        triangles: a.triangles,
        preview: a.preview,
        preview_cols: a.preview_cols,
        preview_tile: a.preview_tile,
    };
    let pb = crate::util::progress(a.n as u64, "objects");
    let (written, failures) = make_objects(&o, &|_, _| pb.inc(1))?;
    pb.finish_and_clear();
    tracing::info!("wrote {written} objects to {}", o.out.display());
    for f in &failures {
        eprintln!("{f}");
    }
    if !failures.is_empty() && !a.keep_going {
        bail!(
            "{} of {} objects failed (see above); index.json lists the others; --keep-going accepts them",
            failures.len(),
            a.n
        );
    }
    Ok(())
}
