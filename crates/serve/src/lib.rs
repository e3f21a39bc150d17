//! The grasp service: one process keeps the models loaded and answers grasp requests over HTTP
//! (axum on tokio/hyper), so that a robot asks for grasps instead of starting a program that
//! reloads the weights for every image.
//!
//! Routes (the contract, with the error codes and limits, is docs/SERVE.md):
//! - `POST /v1/grasp`: depth image + camera (+ options) -> the project's grasp file (JSON, with
//!   the execution plan and per-stage `timings`);
//! - `POST /v1/complete`: depth image + camera -> the completed mesh as binary PLY, with counts
//!   and timings in headers;
//! - `GET /healthz`, `GET /v1/info` (hand, joints, models with sha256, version), `GET /metrics`.
//!
//! The pipeline runs on a [`pool::Pool`] of worker threads behind a bounded queue, never on the
//! async threads; a full queue answers 503 with `Retry-After`. [`ServeOptions`] holds the
//! address, the bearer token and the [`Limits`]; [`router`] builds the axum router over an
//! [`AppState`]; [`Server`] binds and serves until a shutdown signal, letting in-flight
//! requests finish; [`run`] does all of it blocking, stopping on SIGINT/SIGTERM.
//!
//! ```no_run
//! use shapegrasp::{GraspPipeline, PipelineOptions};
//! use shapegrasp_serve::{ServeOptions, run};
//!
//! let pipeline = GraspPipeline::new(PipelineOptions { n: 200, top: 10, ..PipelineOptions::default() })?;
//! run(ServeOptions::default(), pipeline)?; // http://127.0.0.1:8080 until Ctrl-C
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]

pub mod alloc;
pub mod error;
pub mod input;
pub mod metrics;
pub mod pool;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Body;
use axum::extract::{DefaultBodyLimit, MatchedPath, State};
use axum::http::{HeaderMap, HeaderValue, Request, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use sha2::{Digest, Sha256};
use shapegrasp::sensor::depth::DepthFormat;
use shapegrasp::sensor::{Camera, DepthImage};
use shapegrasp::{GraspPipeline, PipelineOptions, Timings};
use subtle::ConstantTimeEq;
use tracing::Instrument;

use crate::error::{ApiError, Code, fail};
use crate::input::{COMPLETE_OPTIONS, GRASP_OPTIONS, Input};
use crate::metrics::Metrics;
use crate::pool::{Pool, PoolError};

/// The header carrying the request id (taken from the request when it is a sane id, else made
/// here), on every response and in every log line of the request.
pub const REQUEST_ID: &str = "x-request-id";

/// Limits on what one request may ask for.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Largest request body, bytes (a 640x480 16-bit PNG is ~0.3 MB; base64 adds a third).
    pub max_body_bytes: usize,
    /// Largest depth image, pixels (checked from the PNG header before decompressing).
    pub max_pixels: u64,
    /// Largest `n` (hand poses sampled).
    pub max_n: usize,
    /// Largest `top` (grasps answered).
    pub max_top: usize,
    /// Largest `pool` (grasps screened on the mesh, ~20 ms each on 2 cores).
    pub max_pool: usize,
    /// Largest `sim_check` (grasps executed in the simulator on the completed mesh, ~0.15 s
    /// each on 2 cores).
    pub max_sim_check: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_body_bytes: 32 << 20,
            max_pixels: 1 << 22,
            max_n: 20_000,
            max_top: 1000,
            max_pool: 500,
            max_sim_check: 50,
        }
    }
}

/// How the service runs.
#[derive(Clone, Debug)]
pub struct ServeOptions {
    /// Address to listen on (default 127.0.0.1:8080; port 0 picks a free port).
    pub addr: SocketAddr,
    /// Bearer token required on every route but `/healthz` (`None`: no authentication, allowed
    /// on loopback addresses only).
    pub token: Option<String>,
    /// Request limits.
    pub limits: Limits,
    /// Jobs that may wait for a worker; more are answered 503.
    pub queue: usize,
    /// Worker threads running the pipeline (each uses the rayon pool inside).
    pub workers: usize,
    /// Longest a request may take (waiting plus running) before it is answered 504.
    pub timeout: Duration,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            token: None,
            limits: Limits::default(),
            queue: 16,
            workers: 1,
            timeout: Duration::from_secs(60),
        }
    }
}

/// Why the service could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    /// A setting is unusable.
    #[error("{0}")]
    Invalid(String),
    /// Binding or serving failed.
    #[error("{context}: {error}")]
    Io {
        /// What was being done.
        context: String,
        /// The error.
        error: std::io::Error,
    },
    /// The facade failed (model checksums).
    #[error(transparent)]
    Pipeline(#[from] shapegrasp::Error),
}

impl ServeOptions {
    /// Checks the settings: a non-loopback address needs a token (anyone on the network could
    /// otherwise use the machine's CPU and see its models); counts are at least 1.
    pub fn validate(&self) -> Result<(), ServeError> {
        let invalid = |m: String| Err(ServeError::Invalid(m));
        if !self.addr.ip().is_loopback() && self.token.is_none() {
            return invalid(format!(
                "--addr {} is not a loopback address: a bearer token is required (--token-file)",
                self.addr
            ));
        }
        if self.token.as_deref().is_some_and(|t| t.trim().is_empty()) {
            return invalid("the token is empty".into());
        }
        if self.queue == 0 || self.workers == 0 {
            return invalid(format!("queue {} and workers {} must be at least 1", self.queue, self.workers));
        }
        if self.timeout.is_zero() {
            return invalid("the timeout must be above 0".into());
        }
        let l = &self.limits;
        if l.max_body_bytes == 0 || l.max_pixels == 0 || l.max_n == 0 || l.max_top == 0 {
            return invalid(format!("limits must be above 0: {l:?}"));
        }
        Ok(())
    }
}

/// Everything the handlers share: the pipeline, the pool, the metrics, the settings.
#[derive(Clone)]
pub struct AppState {
    inner: Arc<Inner>,
}

struct Inner {
    pipeline: Arc<GraspPipeline>,
    options: ServeOptions,
    pool: Pool,
    metrics: Metrics,
    info: serde_json::Value,
    /// sha256 of the token: comparing digests of equal length in constant time reveals neither
    /// the token's bytes nor its length through timing.
    token_digest: Option<[u8; 32]>,
}

impl AppState {
    /// Checks `options`, applies the service's allocator settings ([`alloc::tune_allocator`]:
    /// process-wide), starts the worker pool and computes the model checksums of `/v1/info`.
    pub fn new(options: ServeOptions, pipeline: GraspPipeline) -> Result<Self, ServeError> {
        options.validate()?;
        let tuned = alloc::tune_allocator();
        tracing::debug!(tuned, "glibc malloc: 2 arenas, mmap threshold 32 MiB, trim threshold 512 MiB");
        let po = pipeline.options();
        let models =
            shapegrasp::assets::model_files(po.models.completion.as_deref(), po.models.grasp.as_deref())?;
        let hand = pipeline.hand();
        let info = serde_json::json!({
            "service": "shapegrasp",
            "version": env!("CARGO_PKG_VERSION"),
            "hand": {
                "name": hand.name,
                "joints": hand.joint_map(&hand.pregrasp).keys().collect::<Vec<_>>(),
                "actuated_joints": hand.dofs.iter().map(|d| d.name.as_str()).collect::<Vec<_>>(),
            },
            "models": models,
            "defaults": {"n": po.n, "top": po.top, "verify": po.verify, "pool": po.pool, "sim_check": po.sim_check, "seed": po.seed, "resolution": po.resolution, "carve_margin": po.carve_margin},
            "limits": {
                "max_body_bytes": options.limits.max_body_bytes, "max_pixels": options.limits.max_pixels,
                "max_n": options.limits.max_n, "max_top": options.limits.max_top, "max_pool": options.limits.max_pool,
                "max_sim_check": options.limits.max_sim_check,
                "queue": options.queue, "workers": options.workers, "timeout_s": options.timeout.as_secs_f64(),
            },
        });
        let pool = Pool::new(options.workers, options.queue)
            .map_err(|error| ServeError::Io { context: "starting the worker threads".into(), error })?;
        let token_digest = options.token.as_deref().map(|t| Sha256::digest(t.trim().as_bytes()).into());
        let inner = Inner {
            pipeline: Arc::new(pipeline),
            options,
            pool,
            metrics: Metrics::new(),
            info,
            token_digest,
        };
        Ok(Self { inner: Arc::new(inner) })
    }

    /// The settings.
    pub fn options(&self) -> &ServeOptions {
        &self.inner.options
    }

    /// The `/v1/info` document.
    pub fn info(&self) -> &serde_json::Value {
        &self.inner.info
    }

    /// Stops the worker pool after the queued jobs.
    pub fn shutdown(&self) {
        self.inner.pool.shutdown();
    }
}

/// The router: every route with its middleware (request id and tracing span, metrics, body
/// limit, authentication, panic catching).
pub fn router(state: AppState) -> Router {
    let max_body = state.inner.options.limits.max_body_bytes;
    let routes = Router::new()
        .route("/healthz", get(healthz))
        .route("/v1/info", get(info))
        .route("/metrics", get(metrics_text))
        .route("/v1/grasp", post(grasp))
        .route("/v1/complete", post(complete))
        .fallback(|| async { ApiError::new(Code::NotFound, "no such route (routes: POST /v1/grasp, POST /v1/complete, GET /healthz, GET /v1/info, GET /metrics)") })
        .method_not_allowed_fallback(|| async { ApiError::new(Code::MethodNotAllowed, "this route does not take this method (POST /v1/grasp and /v1/complete; GET the others)") });
    routes
        // Innermost first: auth and the early size check run before any body is read.
        .layer(middleware::from_fn_with_state(state.clone(), authenticate))
        .layer(middleware::from_fn_with_state(state.clone(), refuse_large))
        .layer(DefaultBodyLimit::max(max_body))
        .layer(tower_http::catch_panic::CatchPanicLayer::custom(|p: Box<dyn std::any::Any + Send>| {
            let m = pool::panic_message(&*p);
            tracing::error!(panic = %m, "a request handler panicked");
            ApiError::new(Code::Internal, "internal error (a bug; logged on the server with the request id)")
                .into_response()
        }))
        .layer(middleware::from_fn_with_state(state.clone(), observe))
        .with_state(state)
}

/// Request id, tracing span, in-flight count, and the request counter and latency by route.
async fn observe(State(state): State<AppState>, mut req: Request<Body>, next: Next) -> Response {
    let id = req
        .headers()
        .get(REQUEST_ID)
        .and_then(|v| v.to_str().ok())
        .filter(|s| {
            !s.is_empty()
                && s.len() <= 64
                && s.bytes().all(|b| b.is_ascii_alphanumeric() || b"-_.".contains(&b))
        })
        .map(str::to_string)
        .unwrap_or_else(new_request_id);
    let route = req
        .extensions()
        .get::<MatchedPath>()
        .map(|m| m.as_str().to_string())
        .unwrap_or_else(|| "other".into());
    req.extensions_mut().insert(RequestId(id.clone()));
    let span = tracing::info_span!("request", id = %id, method = %req.method(), route = %route);
    let metrics = &state.inner.metrics;
    metrics.start();
    let t = Instant::now();
    let mut res = next.run(req).instrument(span.clone()).await;
    let seconds = t.elapsed().as_secs_f64();
    metrics.finish(&route, res.status().as_u16(), seconds);
    span.in_scope(|| tracing::info!(status = res.status().as_u16(), seconds, "answered"));
    if let Ok(v) = HeaderValue::from_str(&id) {
        res.headers_mut().insert(REQUEST_ID, v);
    }
    res
}

/// The request id, for handlers.
#[derive(Clone, Debug)]
struct RequestId(String);

/// A process-unique id: the start time's low bits and a counter (readable in logs, unique across
/// restarts in practice).
fn new_request_id() -> String {
    use std::sync::OnceLock;
    use std::sync::atomic::{AtomicU64, Ordering};
    static START: OnceLock<u64> = OnceLock::new();
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let start = *START.get_or_init(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_micros() as u64)
            .unwrap_or(0)
    });
    format!("{:08x}-{:06}", start & 0xffff_ffff, NEXT.fetch_add(1, Ordering::Relaxed))
}

/// A declared `Content-Length` over the limit is refused before the body is read (a 1 GB upload
/// is answered at once, not buffered). Bodies without a length are cut at the limit as they
/// stream (`DefaultBodyLimit` and the readers in [`input`]).
async fn refuse_large(State(state): State<AppState>, req: Request<Body>, next: Next) -> Response {
    let max = state.inner.options.limits.max_body_bytes;
    let declared =
        req.headers().get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if let Some(n) = declared.filter(|&n| n > max as u64) {
        return ApiError::new(
            Code::TooLarge,
            format!("the request body of {n} bytes is larger than the limit of {max} bytes"),
        )
        .into_response();
    }
    next.run(req).await
}

/// With a token configured, every route but `/healthz` needs `Authorization: Bearer <token>`.
async fn authenticate(State(state): State<AppState>, req: Request<Body>, next: Next) -> Response {
    if let Some(expected) = &state.inner.token_digest
        && req.uri().path() != "/healthz"
        && !bearer_matches(req.headers(), expected)
    {
        return ApiError::new(
            Code::Unauthorized,
            "missing or wrong bearer token (Authorization: Bearer <token>)",
        )
        .into_response();
    }
    next.run(req).await
}

fn bearer_matches(headers: &HeaderMap, expected: &[u8; 32]) -> bool {
    let Some(given) = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()) else { return false };
    let Some(token) = given.strip_prefix("Bearer ").or_else(|| given.strip_prefix("bearer ")) else {
        return false;
    };
    let digest: [u8; 32] = Sha256::digest(token.trim().as_bytes()).into();
    digest.ct_eq(expected).into()
}

async fn healthz() -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], r#"{"status":"ok"}"#)
}

async fn info(State(state): State<AppState>) -> impl IntoResponse {
    ([(header::CONTENT_TYPE, "application/json")], state.inner.info.to_string())
}

async fn metrics_text(State(state): State<AppState>) -> impl IntoResponse {
    let text = state.inner.metrics.render(state.inner.pool.stats());
    ([(header::CONTENT_TYPE, "application/openmetrics-text; version=1.0.0; charset=utf-8")], text)
}

/// What a job sends back: the response body and headers, and the stage timings for the metrics.
struct Done {
    /// The body's content type when it is not the route's usual one.
    content_type: Option<&'static str>,
    body: Vec<u8>,
    headers: Vec<(&'static str, String)>,
    timings: Vec<(String, f64)>,
}

/// Decodes the depth file and checks it against the camera (on a worker).
fn decode_depth(bytes: &[u8], camera: &Camera, max_pixels: u64) -> Result<DepthImage, ApiError> {
    let bad = |e: shapegrasp::sensor::SensorError| ApiError::new(Code::BadDepth, e.to_string());
    let depth = match DepthFormat::sniff(bytes) {
        Some(DepthFormat::Png) => {
            DepthImage::from_png_bytes(bytes, camera.depth_scale, "depth", max_pixels).map_err(bad)?
        }
        Some(DepthFormat::Npy) => {
            let (w, h, values) =
                DepthImage::npy_values(bytes, camera.depth_scale, "depth", max_pixels).map_err(bad)?;
            // NaN is "no reading" in the project's .npy format, so some are fine; an image of
            // nothing but NaN or infinities is a broken array, not an empty view.
            let non_finite = values.iter().filter(|v| !v.is_finite()).count();
            if non_finite > 0 && !values.iter().any(|v| v.is_finite() && *v > 0.0) {
                fail!(
                    Code::BadDepth,
                    "depth: {non_finite} of {} values are NaN or infinite and none is a valid depth",
                    values.len()
                );
            }
            DepthImage::from_values(w, h, values, "depth").map_err(bad)?
        }
        None => fail!(Code::BadDepth, "depth: {}", DepthFormat::UNKNOWN),
    };
    depth.check_fits(camera, "depth").map_err(bad)?;
    if !depth.data.iter().any(|&z| camera.depth_in_range(z)) {
        fail!(
            Code::NoObject,
            "depth: no pixel holds a reading within the camera's {}..{} m: nothing is in view",
            camera.min_depth,
            camera.max_depth
        );
    }
    Ok(depth)
}

/// The object cloud of a view, its failures as "no object".
fn object_cloud(
    depth: &DepthImage,
    camera: &Camera,
    seed: u64,
) -> Result<(Vec<shapegrasp::geometry::math::Vec3>, Option<f32>), ApiError> {
    shapegrasp::complete::object_cloud(depth, camera, "depth", seed)
        .map_err(|e| ApiError::new(Code::NoObject, e.to_string()))
}

/// A pipeline failure after the cloud: unusable input (422) or a failure of ours (500).
fn pipeline_error(e: shapegrasp::Error) -> ApiError {
    match e {
        shapegrasp::Error::Invalid(m) => ApiError::new(Code::Unprocessable, m),
        other => {
            tracing::error!(error = %other, "pipeline failed");
            ApiError::new(Code::Internal, format!("the pipeline failed: {other}"))
        }
    }
}

/// Runs `job` on the pool with the request's deadline and span; pool failures become answers.
async fn on_worker<F>(state: &AppState, id: &str, job: F) -> Result<Done, ApiError>
where
    F: FnOnce() -> Result<Done, ApiError> + Send + 'static,
{
    let inner = &state.inner;
    let deadline = Instant::now() + inner.options.timeout;
    let span = tracing::Span::current();
    let queued_at = Instant::now();
    let result = inner
        .pool
        .run(deadline, move || {
            let _entered = span.enter();
            let wait = queued_at.elapsed().as_secs_f64();
            job().map(|mut d| {
                d.timings.push(("queue_wait_s".into(), wait));
                d
            })
        })
        .await;
    match result {
        Ok(r) => r,
        Err(PoolError::Busy) => Err(ApiError {
            retry_after_s: Some(1),
            ..ApiError::new(
                Code::Busy,
                format!(
                    "all {} workers are busy and {} requests are waiting; retry later",
                    inner.options.workers, inner.options.queue
                ),
            )
        }),
        Err(PoolError::Timeout) => Err(ApiError::new(
            Code::Timeout,
            format!(
                "request {id} did not finish within the timeout of {} s",
                inner.options.timeout.as_secs_f64()
            ),
        )),
        Err(PoolError::Panicked(m)) => {
            tracing::error!(panic = %m, "the pipeline panicked");
            Err(ApiError::new(
                Code::Internal,
                format!("internal error in request {id} (a bug; logged on the server)"),
            ))
        }
        Err(PoolError::Closed) => Err(ApiError::new(Code::ShuttingDown, "the server is shutting down")),
    }
}

fn request_id(req: &Request<Body>) -> String {
    req.extensions().get::<RequestId>().map(|r| r.0.clone()).unwrap_or_default()
}

fn respond(state: &AppState, done: Result<Done, ApiError>, content_type: &'static str) -> Response {
    match done {
        Ok(d) => {
            for (stage, s) in &d.timings {
                state.inner.metrics.stage(stage, *s);
            }
            let mut r =
                ([(header::CONTENT_TYPE, d.content_type.unwrap_or(content_type))], d.body).into_response();
            for (k, v) in d.headers {
                if let Ok(v) = HeaderValue::from_str(&v) {
                    r.headers_mut().insert(k, v);
                }
            }
            r
        }
        Err(e) => {
            if e.code == Code::Internal {
                tracing::error!(message = %e.message, "internal error");
            } else {
                tracing::info!(code = e.code.as_str(), message = %e.message, "refused");
            }
            e.into_response()
        }
    }
}

/// `POST /v1/grasp`.
async fn grasp(State(state): State<AppState>, req: Request<Body>) -> Response {
    let id = request_id(&req);
    let done = grasp_inner(&state, &id, req).await;
    respond(&state, done, "application/json")
}

async fn grasp_inner(state: &AppState, id: &str, req: Request<Body>) -> Result<Done, ApiError> {
    let limits = state.inner.options.limits.clone();
    let Input { depth, camera, options } = input::read(req, limits.max_body_bytes).await?;
    let opts = input::apply_options(state.inner.pipeline.options(), &options, &GRASP_OPTIONS, &limits)?;
    let pipeline = Arc::clone(&state.inner.pipeline);
    on_worker(state, id, move || grasp_job(&pipeline, &depth, &camera, &opts, limits.max_pixels)).await
}

fn grasp_job(
    pipeline: &GraspPipeline,
    depth: &[u8],
    camera: &Camera,
    opts: &PipelineOptions,
    max_pixels: u64,
) -> Result<Done, ApiError> {
    let t = Instant::now();
    let depth = decode_depth(depth, camera, max_pixels)?;
    let decode_s = t.elapsed().as_secs_f64();
    // As GraspPipeline::grasp_view, split so that a failure to find the object is told apart
    // from a failure later in the pipeline.
    let t = Instant::now();
    let (cloud, table_z) = object_cloud(&depth, camera, opts.seed)?;
    let free = carving(&depth, camera, table_z, opts)?;
    let cloud_s = t.elapsed().as_secs_f64();
    let mut run = pipeline.grasp_cloud_in(cloud, table_z, free, opts).map_err(pipeline_error)?;
    run.timings.cloud_s = cloud_s;
    run.timings.model_load_s = None; // loaded once at start, not per request
    run.grasps.timings = Some(run.timings.to_map());
    run.grasps.validate("the grasp answer").map_err(|e| pipeline_error(e.into()))?;
    let body = serde_json::to_vec_pretty(&run.grasps)
        .map_err(|e| ApiError::new(Code::Internal, format!("serialising the grasps: {e}")))?;
    let mut timings = stage_timings(&run.timings);
    timings.push(("decode_s".into(), decode_s));
    Ok(Done { content_type: None, body, headers: Vec::new(), timings })
}

/// The free space of the request's depth image that the server's options carve out of the
/// completion (`None` when carving is off).
fn carving(
    depth: &DepthImage,
    camera: &Camera,
    table_z: Option<f32>,
    opts: &PipelineOptions,
) -> Result<Option<shapegrasp::sensor::FreeSpace>, ApiError> {
    shapegrasp::complete::free_space(opts.carve_margin, depth, camera, table_z, "depth")
        .map_err(pipeline_error)
}

fn stage_timings(t: &Timings) -> Vec<(String, f64)> {
    t.to_map().into_iter().filter(|(k, _)| k != "model_load_s").collect()
}

/// `POST /v1/complete`.
async fn complete(State(state): State<AppState>, req: Request<Body>) -> Response {
    let id = request_id(&req);
    let done = complete_inner(&state, &id, req).await;
    respond(&state, done, "application/x-ply")
}

async fn complete_inner(state: &AppState, id: &str, req: Request<Body>) -> Result<Done, ApiError> {
    let limits = state.inner.options.limits.clone();
    let Input { depth, camera, mut options } = input::read(req, limits.max_body_bytes).await?;
    // `format` is the only option that is not a pipeline option: the answer's file format.
    let glb = match options.remove("format") {
        None | Some(serde_json::Value::Null) => false,
        Some(serde_json::Value::String(f)) if f == "ply" => false,
        Some(serde_json::Value::String(f)) if f == "glb" => true,
        Some(v) => fail!(Code::BadOptions, "option format = {v} is not \"ply\" or \"glb\""),
    };
    let opts = input::apply_options(state.inner.pipeline.options(), &options, &COMPLETE_OPTIONS, &limits)?;
    let pipeline = Arc::clone(&state.inner.pipeline);
    on_worker(state, id, move || {
        let t = Instant::now();
        let depth = decode_depth(&depth, &camera, limits.max_pixels)?;
        let decode_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (cloud, table_z) = object_cloud(&depth, &camera, opts.seed)?;
        let free = carving(&depth, &camera, table_z, &opts)?;
        let cloud_s = t.elapsed().as_secs_f64();
        let points = cloud.len();
        let co = shapegrasp::CompleteOptions {
            resolution: opts.resolution,
            carve_margin: opts.carve_margin,
            ..Default::default()
        };
        let c = shapegrasp::complete::complete_cloud_in(pipeline.completion_model(), cloud, free, &co)
            .map_err(pipeline_error)?;
        if c.is_empty() {
            fail!(Code::Unprocessable, "the completed mesh is empty (no occupancy probability above 0.5)");
        }
        let timings =
            Timings { cloud_s, encode_s: c.encoded.encode_s, mesh_s: c.mesh_s, ..Timings::default() };
        let map = timings.to_map();
        let headers = vec![
            ("x-mesh-vertices", c.mesh.vertices.len().to_string()),
            ("x-mesh-faces", c.mesh.faces.len().to_string()),
            ("x-cloud-points", points.to_string()),
            ("x-timings", serde_json::to_string(&map).unwrap_or_default()),
        ];
        let mut timings: Vec<(String, f64)> = map.into_iter().collect();
        timings.push(("decode_s".into(), decode_s));
        if glb {
            // The 3-D scene of `grasp --glb` without hands: the object cloud and the mesh.
            let scene = shapegrasp::export::ResultScene {
                cloud: Some(c.cloud()),
                completion: Some(&c.mesh),
                truth: None,
                grasps: None,
                top: 0,
            };
            let body = scene
                .build()
                .and_then(|s| s.to_glb())
                .map_err(|e| ApiError::new(Code::Internal, format!("exporting the scene: {e}")))?;
            return Ok(Done { content_type: Some("model/gltf-binary"), body, headers, timings });
        }
        Ok(Done { content_type: None, body: shapegrasp::geometry::io::ply_bytes(&c.mesh), headers, timings })
    })
    .await
}

/// A bound server: [`Server::local_addr`] is known before serving (bind port 0 for a free one).
pub struct Server {
    listener: tokio::net::TcpListener,
    state: AppState,
}

impl Server {
    /// Checks the options, starts the workers and binds the address.
    pub async fn bind(options: ServeOptions, pipeline: GraspPipeline) -> Result<Self, ServeError> {
        let addr = options.addr;
        let state = AppState::new(options, pipeline)?;
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|error| ServeError::Io { context: format!("binding {addr}"), error })?;
        Ok(Self { listener, state })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> Result<SocketAddr, ServeError> {
        self.listener
            .local_addr()
            .map_err(|error| ServeError::Io { context: "reading the bound address".into(), error })
    }

    /// Serves until `shutdown` completes; then stops accepting connections, lets the requests
    /// in flight finish, and stops the workers.
    pub async fn run_until(
        self,
        shutdown: impl Future<Output = ()> + Send + 'static,
    ) -> Result<(), ServeError> {
        let app = router(self.state.clone());
        let result = axum::serve(self.listener, app)
            .with_graceful_shutdown(shutdown)
            .await
            .map_err(|error| ServeError::Io { context: "serving".into(), error });
        let state = self.state.clone();
        // Joining the workers blocks; not on an async thread.
        let _ = tokio::task::spawn_blocking(move || state.shutdown()).await;
        result
    }
}

/// Binds `options.addr` and serves `pipeline` until `shutdown` completes.
pub async fn serve(
    options: ServeOptions,
    pipeline: GraspPipeline,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> Result<(), ServeError> {
    let server = Server::bind(options, pipeline).await?;
    tracing::info!(addr = %server.local_addr()?, "listening");
    server.run_until(shutdown).await
}

/// Serves until SIGINT or SIGTERM (blocking; its own tokio runtime). Prints the address it
/// listens on to stdout once bound.
pub fn run(options: ServeOptions, pipeline: GraspPipeline) -> Result<(), ServeError> {
    let rt = tokio::runtime::Builder::new_multi_thread()
        // The async side only parses and routes; the pipeline has its own threads.
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|error| ServeError::Io { context: "starting the async runtime".into(), error })?;
    rt.block_on(async move {
        let server = Server::bind(options, pipeline).await?;
        let addr = server.local_addr()?;
        println!("shapegrasp serve: listening on http://{addr}");
        tracing::info!(%addr, "listening");
        server.run_until(shutdown_signal()).await?;
        tracing::info!("stopped");
        Ok(())
    })
}

/// SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {}
        _ = term => {}
    }
    tracing::info!("shutdown signal: finishing the requests in flight");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_loopback_addresses_need_a_token() {
        let mut o = ServeOptions { addr: "0.0.0.0:8080".parse().unwrap(), ..ServeOptions::default() };
        let e = o.validate().unwrap_err().to_string();
        assert!(e.contains("not a loopback address") && e.contains("--token-file"), "{e}");
        o.token = Some("s3cret".into());
        assert!(o.validate().is_ok());
        o.token = Some("  ".into());
        assert!(o.validate().is_err());
        assert!(ServeOptions::default().validate().is_ok());
        assert!(
            ServeOptions { addr: "[::1]:0".parse().unwrap(), ..ServeOptions::default() }.validate().is_ok()
        );
    }

    #[test]
    fn bearer_tokens_compare_whole() {
        let expected: [u8; 32] = Sha256::digest(b"s3cret").into();
        let with = |v: &str| {
            let mut h = HeaderMap::new();
            h.insert(header::AUTHORIZATION, HeaderValue::from_str(v).unwrap());
            bearer_matches(&h, &expected)
        };
        assert!(with("Bearer s3cret"));
        assert!(!with("Bearer s3cre") && !with("Bearer s3cret2") && !with("s3cret") && !with("Basic s3cret"));
        assert!(!bearer_matches(&HeaderMap::new(), &expected));
    }

    #[test]
    fn every_code_has_a_distinct_name_and_an_error_status() {
        let names: std::collections::BTreeSet<&str> = Code::ALL.iter().map(|c| c.as_str()).collect();
        assert_eq!(names.len(), Code::ALL.len());
        assert!(Code::ALL.iter().all(|c| c.status().is_client_error() || c.status().is_server_error()));
        let r = ApiError { retry_after_s: Some(1), ..ApiError::new(Code::Busy, "x") }.into_response();
        assert_eq!(r.status(), 503);
        assert_eq!(r.headers()[header::RETRY_AFTER], "1");
    }
}
