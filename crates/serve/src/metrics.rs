//! `GET /metrics`: the Prometheus metrics of the service, through the Prometheus project's Rust
//! client (`prometheus-client`, which writes the OpenMetrics text format that Prometheus
//! scrapes; counters carry the `_total` suffix).
//!
//! - `shapegrasp_requests_total{route, status}`: answered requests;
//! - `shapegrasp_request_duration_seconds{route}`: wall time from request to response;
//! - `shapegrasp_stage_duration_seconds{stage}`: the pipeline's stages (the keys of the grasp
//!   file's `timings`: `cloud_s`, `encode_s`, `mesh_s`, `grid_s`, `grasp_network_s`, ...,
//!   `depth_to_grasps_s`, plus `decode_s` for reading the depth image and `queue_wait_s` for
//!   the time a job waited for a worker);
//! - `shapegrasp_queue_depth`: jobs waiting for a worker; `shapegrasp_jobs_running`: jobs on
//!   a worker; `shapegrasp_in_flight`: requests being answered.

use std::sync::atomic::{AtomicI64, Ordering};

use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::encoding::text::encode;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{Histogram, exponential_buckets};
use prometheus_client::registry::Registry;

use crate::pool::PoolStats;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RequestLabels {
    route: String,
    status: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct RouteLabels {
    route: String,
}

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StageLabels {
    stage: String,
}

/// 1 ms to ~65 s, doubling: covers a health check and a slow verified grasp request.
fn latency_histogram() -> Histogram {
    Histogram::new(exponential_buckets(0.001, 2.0, 17))
}

/// The service's metrics.
pub struct Metrics {
    registry: Registry,
    requests: Family<RequestLabels, Counter>,
    latency: Family<RouteLabels, Histogram, fn() -> Histogram>,
    stages: Family<StageLabels, Histogram, fn() -> Histogram>,
    queue_depth: Gauge,
    jobs_running: Gauge,
    in_flight: Gauge,
    in_flight_count: AtomicI64,
}

impl Default for Metrics {
    fn default() -> Self {
        Self::new()
    }
}

impl Metrics {
    /// Registers every metric.
    pub fn new() -> Self {
        let mut registry = Registry::default();
        let requests = Family::<RequestLabels, Counter>::default();
        registry.register(
            "shapegrasp_requests",
            "Answered HTTP requests by route and status",
            requests.clone(),
        );
        let latency = Family::new_with_constructor(latency_histogram as fn() -> Histogram);
        registry.register(
            "shapegrasp_request_duration_seconds",
            "Wall time from request to response by route, seconds",
            latency.clone(),
        );
        let stages = Family::new_with_constructor(latency_histogram as fn() -> Histogram);
        registry.register(
            "shapegrasp_stage_duration_seconds",
            "Wall time of each pipeline stage, seconds",
            stages.clone(),
        );
        let queue_depth = Gauge::default();
        registry.register("shapegrasp_queue_depth", "Jobs waiting for a worker", queue_depth.clone());
        let jobs_running = Gauge::default();
        registry.register("shapegrasp_jobs_running", "Jobs running on a worker", jobs_running.clone());
        let in_flight = Gauge::default();
        registry.register("shapegrasp_in_flight", "Requests being answered", in_flight.clone());
        Self {
            registry,
            requests,
            latency,
            stages,
            queue_depth,
            jobs_running,
            in_flight,
            in_flight_count: AtomicI64::new(0),
        }
    }

    /// A request started.
    pub fn start(&self) {
        self.in_flight.set(self.in_flight_count.fetch_add(1, Ordering::Relaxed) + 1);
    }

    /// A request was answered with `status` after `seconds`.
    pub fn finish(&self, route: &str, status: u16, seconds: f64) {
        self.in_flight.set(self.in_flight_count.fetch_sub(1, Ordering::Relaxed) - 1);
        self.requests.get_or_create(&RequestLabels { route: route.into(), status: status.to_string() }).inc();
        self.latency.get_or_create(&RouteLabels { route: route.into() }).observe(seconds);
    }

    /// A pipeline stage took `seconds`.
    pub fn stage(&self, stage: &str, seconds: f64) {
        self.stages.get_or_create(&StageLabels { stage: stage.into() }).observe(seconds);
    }

    /// The text exposition, with the queue gauges read from `pool` now.
    pub fn render(&self, pool: &PoolStats) -> String {
        self.queue_depth.set(pool.queued.load(Ordering::Relaxed));
        self.jobs_running.set(pool.running.load(Ordering::Relaxed));
        let mut out = String::new();
        // Writing into a String cannot fail.
        let _ = encode(&mut out, &self.registry);
        out
    }
}
