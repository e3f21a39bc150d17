//! Load benchmark of the grasp service (issue 17): a bounded client on loopback against a
//! server in this process, at fixed concurrencies for a fixed duration each, on the demo scene
//! (640x480 Kinect) and on a 1280x720 view of the same mug. Reports throughput, p50/p95/p99
//! latency, failed requests (anything but 200 and deliberate 503s), 503s, and the process's RSS
//! before and after each setting; first the in-process pipeline time of the same scene (as
//! `shapegrasp bench pipeline` measures it) for comparison.
//!
//! ```text
//! cargo bench -p shapegrasp-serve --bench load -- [--duration-s 30] [--concurrency 1,4,16]
//!     [--scenes demo,hd] [--n 1000] [--top 100] [--resolution 64] [--queue 32] [--workers 1]
//! ```
//! The server and the client share the process, so the RSS includes the client's few buffers.

#[path = "../tests/common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use common::*;
use shapegrasp::PipelineOptions;
use shapegrasp::sensor::Camera;
use shapegrasp_serve::ServeOptions;

struct Args {
    duration: Duration,
    concurrency: Vec<usize>,
    scenes: Vec<String>,
    n: usize,
    top: usize,
    resolution: usize,
    queue: usize,
    workers: usize,
    runs: usize,
}

fn args() -> Args {
    let mut a = Args {
        duration: Duration::from_secs(30),
        concurrency: vec![1, 4, 16],
        scenes: vec!["demo".into(), "hd".into()],
        n: 1000,
        top: 100,
        resolution: 64,
        queue: 32,
        workers: 1,
        runs: 5,
    };
    let argv: Vec<String> = std::env::args().skip(1).filter(|s| s != "--bench").collect();
    let mut it = argv.iter();
    while let Some(k) = it.next() {
        let mut v = || it.next().unwrap_or_else(|| panic!("{k} needs a value")).clone();
        let num = |s: String| s.parse::<usize>().unwrap_or_else(|_| panic!("{k}: {s} is not a number"));
        match k.as_str() {
            "--duration-s" => {
                a.duration = Duration::from_secs_f64(v().parse().expect("--duration-s: seconds"))
            }
            "--concurrency" => a.concurrency = v().split(',').map(|s| num(s.to_string())).collect(),
            "--scenes" => a.scenes = v().split(',').map(str::to_string).collect(),
            "--n" => a.n = num(v()),
            "--top" => a.top = num(v()),
            "--resolution" => a.resolution = num(v()),
            "--queue" => a.queue = num(v()),
            "--workers" => a.workers = num(v()),
            "--runs" => a.runs = num(v()),
            other => panic!("unknown argument {other}"),
        }
    }
    a
}

fn rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS:")).map(str::to_string))
        .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// The mug of the demo scene seen from the same pose by a 1280x720 camera (the same horizontal
/// field of view as the Kinect's 640 pixels).
fn hd_view() -> (shapegrasp::sensor::DepthImage, Camera) {
    use shapegrasp::objects::{Category, MeshOptions, generate};
    let k = SCENE.camera;
    let camera =
        Camera { width: 1280, height: 720, fx: 2.0 * k.fx, fy: 2.0 * k.fy, cx: 639.5, cy: 359.5, ..k };
    let mesh = generate(Category::Mug, 0, &MeshOptions::default()).unwrap().mesh;
    let (depth, _) = shapegrasp::complete::simulate_on_table(
        &mesh,
        &camera,
        shapegrasp::sensor::kinect::SensorMode::Kinect,
        0,
    )
    .unwrap();
    (depth, camera)
}

fn main() {
    let a = args();
    let pipeline =
        PipelineOptions { n: a.n, top: a.top, resolution: a.resolution, ..PipelineOptions::default() };
    let mut scenes: BTreeMap<String, (String, Vec<u8>)> = BTreeMap::new();
    let mut views = Vec::new();
    for s in &a.scenes {
        let (depth, camera) = match s.as_str() {
            "demo" => (SCENE.depth.clone(), SCENE.camera),
            "hd" => hd_view(),
            other => panic!("unknown scene {other} (demo, hd)"),
        };
        let png = png_bytes(&depth, &camera);
        let cam = camera_json(&camera);
        scenes.insert(s.clone(), multipart_body(&[("depth", &png), ("camera", cam.as_bytes())]));
        views.push((s.clone(), depth, camera));
    }
    println!(
        "load bench: n {}, top {}, resolution {}, queue {}, workers {}, {} s per setting, {} rayon threads, {} cores",
        a.n,
        a.top,
        a.resolution,
        a.queue,
        a.workers,
        a.duration.as_secs_f64(),
        rayon::current_num_threads(),
        std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0)
    );
    // The in-process pipeline on the same views (as `bench pipeline`: one warm-up, then runs).
    {
        let p = shapegrasp::GraspPipeline::new(pipeline.clone()).unwrap();
        for (name, depth, camera) in &views {
            let mut wall = Vec::new();
            let mut d2g = Vec::new();
            for i in 0..=a.runs {
                let t = Instant::now();
                let run = p.grasp(depth, camera).unwrap();
                if i > 0 {
                    wall.push(t.elapsed().as_secs_f64());
                    d2g.push(run.timings.depth_to_grasps_s());
                }
            }
            wall.sort_by(f64::total_cmp);
            d2g.sort_by(f64::total_cmp);
            println!(
                "in-process {name}: grasp() wall median {:.3} s (min {:.3}, max {:.3}), depth_to_grasps_s median {:.3} s, {} runs",
                wall[wall.len() / 2],
                wall[0],
                wall[wall.len() - 1],
                d2g[d2g.len() / 2],
                a.runs
            );
        }
    }
    let rss_start = rss_mb();
    let server =
        start(ServeOptions { queue: a.queue, workers: a.workers, ..ServeOptions::default() }, pipeline);
    println!("server RSS after start: {:.1} MB (process before the server: {rss_start:.1} MB)", rss_mb());
    println!();
    println!(
        "| scene | concurrency | duration s | requests ok | throughput req/s | p50 s | p95 s | p99 s | failed | 503 | RSS before MB | RSS after MB |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (name, (ctype, body)) in &scenes {
        // Warm-up (first-touch allocations, caches).
        let h = [("content-type", ctype.as_str())];
        for _ in 0..2 {
            let r = send(server.addr, "POST", "/v1/grasp", &h, body);
            assert_eq!(r.status, 200, "{}", String::from_utf8_lossy(&r.body));
        }
        for &conc in &a.concurrency {
            let before = rss_mb();
            let t0 = Instant::now();
            let end = t0 + a.duration;
            let results: Vec<(u16, f64)> = std::thread::scope(|s| {
                let hs: Vec<_> = (0..conc)
                    .map(|_| {
                        s.spawn(|| {
                            let mut out = Vec::new();
                            while Instant::now() < end {
                                let t = Instant::now();
                                let status = send(server.addr, "POST", "/v1/grasp", &h, body).status;
                                out.push((status, t.elapsed().as_secs_f64()));
                                if status == 503 {
                                    std::thread::sleep(Duration::from_millis(200));
                                }
                            }
                            out
                        })
                    })
                    .collect();
                hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
            });
            let wall = t0.elapsed().as_secs_f64();
            let after = rss_mb();
            let mut ok: Vec<f64> = results.iter().filter(|r| r.0 == 200).map(|r| r.1).collect();
            ok.sort_by(f64::total_cmp);
            let busy = results.iter().filter(|r| r.0 == 503).count();
            let failed = results.len() - ok.len() - busy;
            println!(
                "| {name} | {conc} | {wall:.1} | {} | {:.2} | {:.3} | {:.3} | {:.3} | {failed} | {busy} | {before:.1} | {after:.1} |",
                ok.len(),
                ok.len() as f64 / wall,
                percentile(&ok, 50.0),
                percentile(&ok, 95.0),
                percentile(&ok, 99.0),
            );
        }
    }
    let r = raw_get(server.addr, "/healthz");
    assert_eq!(r.status, 200);
}
