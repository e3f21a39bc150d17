//! Helpers shared by the subcommands: logging, progress bars, JSON output.

use std::path::Path;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

/// Sets up `tracing` on stderr; RUST_LOG overrides the level chosen by the flags.
pub fn init_logging(verbose: u8, quiet: bool) {
    let level = match (quiet, verbose) {
        (true, _) => "warn",
        (false, 0) => "info",
        (false, 1) => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).with_target(false).init();
}

/// A progress bar with rate and ETA, drawn on stderr (hidden when stderr is not a terminal).
pub fn progress(len: u64, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({per_sec}, ETA {eta})")
            .expect("static template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

/// A facade progress callback that advances `pb` (its length from the callback's total).
pub fn tick(pb: &ProgressBar) -> impl Fn(usize, usize) + Sync + '_ {
    move |_, total| {
        pb.set_length(total as u64);
        pb.inc(1)
    }
}

/// Writes `value` as pretty JSON to `path` atomically, or to stdout when `path` is `None`.
pub fn write_json<T: serde::Serialize>(value: &T, path: Option<&Path>) -> Result<()> {
    let text = serde_json::to_string_pretty(value)?;
    match path {
        Some(p) => shapegrasp_geometry::io::atomic_write(p, |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(b"\n")
        })
        .with_context(|| format!("writing {}", p.display())),
        None => {
            println!("{text}");
            Ok(())
        }
    }
}

/// Checks, before any work, that every output file can be created: its folder exists and the
/// path is not a folder. A command with several outputs then fails before writing the first
/// one, rather than leaving some outputs behind.
pub fn check_outputs<'a>(paths: impl IntoIterator<Item = &'a Path>) -> Result<()> {
    for p in paths {
        let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !dir.is_dir() {
            bail!("{}: folder {} does not exist", p.display(), dir.display());
        }
        if p.is_dir() {
            bail!("{}: is a folder, not a file", p.display());
        }
    }
    Ok(())
}
