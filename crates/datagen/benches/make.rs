//! Dataset generation speed: one procedural object (the box of seed 0, as in docs/RESULTS.md)
//! with the paper's settings (100 views at 640x480, all query sets) on one rayon thread.
//!
//! Before the benchmark, one instrumented run prints the seconds per stage. Run only that with a
//! filter that matches no benchmark: `cargo bench -p shapegrasp-datagen --bench make -- stages`.

use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use shapegrasp_datagen::{Config, make_object_timed, procedural_jobs, wall_seconds};

/// CPU time of the calling thread (s) from Linux's `/proc/thread-self/schedstat` (first field:
/// nanoseconds on the CPU); wall time elsewhere. Stage times in CPU seconds are what one
/// unloaded core would take, even while other jobs share the machine.
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or_else(wall_seconds, |ns| ns * 1e-9)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg").map(|s| s.trim().to_string()).unwrap_or_default()
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let config = Config::full(0);
    let job = procedural_jobs(1, 0, &[]).remove(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let once = |clock: fn() -> f64| {
        let _ = std::fs::remove_dir_all(dir.path().join(&job.id));
        std::fs::create_dir_all(dir.path().join(shapegrasp_datagen::PARTIAL_DIR)).expect("partial dir");
        pool.install(|| make_object_timed(&job, dir.path(), &config, clock)).expect("object")
    };
    let before = load_average();
    let (views, wall) = once(wall_seconds);
    let (_, cpu) = once(thread_cpu_seconds);
    eprintln!(
        "stages of {} ({views} views, 1 thread; load average before: {before}, after: {}):",
        job.id,
        load_average()
    );
    eprintln!("  {:<22} {:>9} {:>9}", "stage", "wall s", "cpu s");
    for ((name, w), (_, c)) in wall.stages().into_iter().zip(cpu.stages()) {
        eprintln!("  {name:<22} {w:9.3} {c:9.3}");
    }
    eprintln!("  {:<22} {:9.3} {:9.3}", "total", wall.total(), cpu.total());
    let mut g = c.benchmark_group("make");
    g.sample_size(10).warm_up_time(Duration::from_millis(1)).measurement_time(Duration::from_secs(1));
    g.bench_function("object_100_views_1_thread", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let start = Instant::now();
                once(wall_seconds);
                total += start.elapsed();
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
