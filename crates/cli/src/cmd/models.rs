//! `shapegrasp models`: the weight files of model directories with their sha256, checked
//! against the checksums recorded in each directory's `meta.json` (see
//! `shapegrasp_completion::store`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use shapegrasp_completion::store::check_weights;

/// Arguments of `models`.
#[derive(Args, Debug)]
pub struct ModelsArgs {
    /// Model directories, or a folder of them (default: the shipped `models/`).
    #[arg(default_value = "models")]
    dirs: Vec<PathBuf>,
}

/// Runs `models`: one line per weight file (`dir/file  sha256  verified | NOT RECORDED |
/// MISMATCH (recorded ...)`); exits non-zero when a file does not match its record.
pub fn run(a: ModelsArgs) -> Result<()> {
    let mut dirs = Vec::new();
    for d in &a.dirs {
        let holds_weights = |p: &std::path::Path| {
            std::fs::read_dir(p)
                .is_ok_and(|r| r.flatten().any(|e| e.path().extension().is_some_and(|x| x == "bpk")))
        };
        if holds_weights(d) {
            dirs.push(d.clone());
        } else {
            let mut subs: Vec<PathBuf> = std::fs::read_dir(d)
                .with_context(|| format!("{}: cannot list", d.display()))?
                .flatten()
                .map(|e| e.path())
                .filter(|p| holds_weights(p))
                .collect();
            subs.sort();
            if subs.is_empty() {
                bail!("{}: no model directory (no *.bpk weight file) found", d.display());
            }
            dirs.extend(subs);
        }
    }
    let mut bad = Vec::new();
    for d in &dirs {
        for c in check_weights(d)? {
            let state = match &c.recorded {
                Some(_) if c.verified() => "verified".to_string(),
                Some(r) => {
                    bad.push(d.join(&c.file));
                    format!("MISMATCH (recorded {r})")
                }
                None => "NOT RECORDED (no sha256 in meta.json)".to_string(),
            };
            println!("{}  {}  {state}", d.join(&c.file).display(), c.sha256);
        }
    }
    if let Some(first) = bad.first() {
        bail!(
            "{}: sha256 differs from the one recorded in meta.json ({} files differ)",
            first.display(),
            bad.len()
        );
    }
    Ok(())
}
