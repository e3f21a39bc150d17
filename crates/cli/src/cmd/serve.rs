//! `shapegrasp serve`: the grasp service (see `shapegrasp_serve` and docs/SERVE.md).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use shapegrasp::{GraspPipeline, ModelPaths, PipelineOptions};
use shapegrasp_serve::{Limits, ServeOptions};

use crate::args::{GraspCarveArgs, positive, positive_f64, resolution};

/// Arguments of `serve`.
#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Address to listen on. A non-loopback address (e.g. 0.0.0.0:8080) requires --token-file.
    /// Port 0 picks a free port (printed on start).
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// File holding the bearer token that every route but /healthz requires
    /// (`Authorization: Bearer <token>`); surrounding whitespace is ignored.
    #[arg(long, value_name = "FILE")]
    token_file: Option<PathBuf>,
    /// Largest request body, MiB (larger bodies are answered 413 too_large).
    #[arg(long, default_value_t = 32, value_parser = positive)]
    max_body_mb: usize,
    /// Largest depth image, pixels (checked from the PNG header before decoding).
    #[arg(long, default_value_t = 1 << 22, value_parser = positive)]
    max_pixels: usize,
    /// Requests that may wait for a worker; more are answered 503 busy with Retry-After.
    #[arg(long, default_value_t = 16, value_parser = positive)]
    queue: usize,
    /// Longest a request may wait and run, seconds (then 504 timeout).
    #[arg(long, default_value_t = 60.0, value_parser = positive_f64)]
    timeout_s: f64,
    /// Worker threads running the pipeline at once (each run already uses all cores through
    /// rayon).
    #[arg(long, default_value_t = 1, value_parser = positive)]
    workers: usize,
    #[command(flatten)]
    models: ModelPaths,
    /// Default hand poses sampled from stage 1 (a request's options.n overrides it).
    #[arg(long, default_value_t = 1000, value_parser = positive)]
    n: usize,
    /// Default grasps answered (options.top overrides it).
    #[arg(long, default_value_t = 10, value_parser = positive)]
    top: usize,
    /// Mesh extraction resolution (fixed for the server: it bounds the cost of a request).
    #[arg(long, default_value_t = 64, value_parser = resolution)]
    resolution: usize,
    #[command(flatten)]
    carve: GraspCarveArgs,
}

/// Runs `serve` until SIGINT/SIGTERM.
pub fn run(a: ServeArgs) -> Result<()> {
    let token = match &a.token_file {
        Some(p) => {
            let t = std::fs::read_to_string(p)
                .with_context(|| format!("reading --token-file {}", p.display()))?;
            if t.trim().is_empty() {
                bail!("--token-file {} is empty", p.display());
            }
            Some(t.trim().to_string())
        }
        None => None,
    };
    let options = ServeOptions {
        addr: a.addr,
        token,
        limits: Limits {
            max_body_bytes: a.max_body_mb.saturating_mul(1 << 20),
            max_pixels: a.max_pixels as u64,
            ..Limits::default()
        },
        queue: a.queue,
        workers: a.workers,
        timeout: Duration::from_secs_f64(a.timeout_s),
    };
    // Refused before the models load.
    options.validate()?;
    // Before the models load and the rayon pool starts, so that no thread gets an arena of its
    // own first (the service's allocator settings; AppState::new applies them again).
    shapegrasp_serve::alloc::tune_allocator();
    let pipeline = GraspPipeline::new(PipelineOptions {
        models: a.models,
        n: a.n,
        top: a.top,
        resolution: a.resolution,
        carve_margin: a.carve.carve_margin,
        ..PipelineOptions::default()
    })?;
    shapegrasp_serve::run(options, pipeline)?;
    Ok(())
}
