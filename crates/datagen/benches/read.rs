//! The training reader's cache: bytes per object of the cached query sets (16-bit fixed point)
//! against the f32 points they replace, the process's resident-set growth while the query sets
//! of every object are read, and the time to assemble one training sample (2,048 queries; every
//! view of those objects in turn).
//!
//! On a dataset made by `data make` (`SHAPEGRASP_BENCH_DATA=DIR`, its train split; at most
//! `SHAPEGRASP_BENCH_OBJECTS` objects, default 100), else on 6 small procedural objects made in a
//! temporary folder: `cargo bench -p shapegrasp-datagen --bench read`.

use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_datagen::read::{Dataset, InputDepth};
use shapegrasp_datagen::{Config, procedural_jobs, run};

/// Resident set size of this process (bytes), from Linux's `/proc/self/statm`; 0 elsewhere.
fn rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |pages| pages * 4096)
}

fn bench(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let root = match std::env::var_os("SHAPEGRASP_BENCH_DATA") {
        Some(d) => PathBuf::from(d),
        None => {
            let jobs = procedural_jobs(6, 0, &[]);
            let out = tmp.path().join("data");
            run(&jobs, &jobs, &out, &Config::small(0), &|_, _| {}).expect("small dataset");
            out
        }
    };
    let limit: usize =
        std::env::var("SHAPEGRASP_BENCH_OBJECTS").ok().and_then(|s| s.parse().ok()).unwrap_or(100);
    let mut data = Dataset::open(&root, "train", InputDepth::Kinect, None).expect("dataset");
    data.objects.truncate(limit);
    let before = rss_bytes();
    let (mut points, mut heap) = (0usize, 0usize);
    for i in 0..data.objects.len() {
        let sets = data.candidates(i).expect("query sets");
        points += sets.iter().map(|s| s.len()).sum::<usize>();
        heap += sets.iter().map(|s| s.heap_bytes()).sum::<usize>();
    }
    let grown = rss_bytes().saturating_sub(before);
    let n = data.objects.len().max(1) as f64;
    let mb = |b: f64| b / n / 1e6;
    eprintln!(
        "{}: {} objects, {:.0} query points each; cached {:.2} MB per object (as f32: {:.2} MB); \
         resident set grew {:.2} MB per object",
        root.display(),
        data.objects.len(),
        points as f64 / n,
        mb(heap as f64),
        mb(points as f64 * 13.0),
        mb(grown as f64),
    );
    let mut g = c.benchmark_group("read");
    g.sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    // Every usable view of the cached objects in turn (training replaces the others, e.g. a
    // cloud of a few points whose sample cube holds no query).
    let all = data.pairs();
    let pairs: Vec<(usize, usize)> =
        all.iter().copied().filter(|&(o, v)| data.sample(o, v, 2048, 0).is_ok()).collect();
    eprintln!("{} of {} views usable", pairs.len(), all.len());
    let mut seed = 0u64;
    g.bench_function("sample_2048_queries", |b| {
        b.iter(|| {
            seed += 1;
            let (o, v) = pairs[seed as usize % pairs.len()];
            data.sample(o, v, 2048, seed).expect("sample")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
