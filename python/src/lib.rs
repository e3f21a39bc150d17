//! The native module `shapegrasp._shapegrasp` of the Python package `shapegrasp` (PyO3).
//!
//! A thin layer over the facade crate: numpy arrays and Python values in, numpy arrays and the
//! project's grasp JSON out. The Python layer (`python/shapegrasp/`) turns the grasp JSON into
//! `Grasp` objects, so that the in-process API and an HTTP client (whose answers are the same
//! JSON) share one reader.
//!
//! Every call that computes releases the GIL ([`Python::detach`]) and runs under
//! [`std::panic::catch_unwind`]: a panic in the Rust code becomes a `RuntimeError` instead of
//! unwinding into the interpreter. Errors keep the facade's one-line messages; their Python
//! type follows what went wrong (see [`error_kind`]).

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use numpy::{
    AllowTypeChange, PyArray1, PyArrayLikeDyn, PyArrayMethods, PyReadonlyArray2, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use shapegrasp::completion::CompletionError;
use shapegrasp::geometry::math::{Mat4, Vec3};
use shapegrasp::geometry::{GeometryError, Mesh};
use shapegrasp::grasp_net::GraspNetError;
use shapegrasp::hand::HandError;
use shapegrasp::planner::PlannerError;
use shapegrasp::planner::plan::{PlanParams, RobustnessParams, plan_object};
use shapegrasp::sensor::{Camera, DepthImage, SensorError};
use shapegrasp::{Error, GraspPipeline, ModelPaths, PipelineOptions};

/// The Python exception class an error maps to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ErrorKind {
    /// Bad input or options, malformed files: `ValueError`.
    Value,
    /// A model, hand or file that does not exist: `FileNotFoundError`.
    NotFound,
    /// Any other I/O failure: `OSError`.
    Os,
    /// Everything else: `RuntimeError`.
    Runtime,
}

fn io_kind(e: &std::io::Error) -> ErrorKind {
    if e.kind() == std::io::ErrorKind::NotFound { ErrorKind::NotFound } else { ErrorKind::Os }
}

fn geometry_kind(e: &GeometryError) -> ErrorKind {
    match e {
        GeometryError::Io { error, .. } => io_kind(error),
        _ => ErrorKind::Value,
    }
}

fn completion_kind(e: &CompletionError) -> ErrorKind {
    match e {
        CompletionError::Io { error, .. } => io_kind(error),
        CompletionError::Missing { .. } => ErrorKind::NotFound,
        CompletionError::Geometry(g) => geometry_kind(g),
        CompletionError::Corrupt { .. } | CompletionError::Config(_) | CompletionError::Input(_) => {
            ErrorKind::Value
        }
    }
}

/// Which Python exception an error of the facade becomes: what the caller gave (an option, an
/// array, a file's contents) is a `ValueError`; a file found nowhere a `FileNotFoundError`;
/// other I/O an `OSError`; the rest (a failed convex hull, a simulation) a `RuntimeError`.
/// Context wrappers are looked through: the innermost error decides.
fn error_kind(e: &Error) -> ErrorKind {
    match e {
        Error::Invalid(_) => ErrorKind::Value,
        Error::NotFound { .. } => ErrorKind::NotFound,
        Error::Context { error, .. } => error_kind(error),
        Error::Sensor(s) => match s {
            SensorError::Io { error, .. } => io_kind(error),
            SensorError::Geometry(g) => geometry_kind(g),
            _ => ErrorKind::Value,
        },
        Error::Geometry(g) => geometry_kind(g),
        Error::Completion(c) => completion_kind(c),
        Error::GraspNet(g) => match g {
            GraspNetError::Io { error, .. } => io_kind(error),
            GraspNetError::Store(c) => completion_kind(c),
            GraspNetError::Geometry(g) => geometry_kind(g),
            GraspNetError::Corrupt { .. } | GraspNetError::Config(_) | GraspNetError::Input(_) => {
                ErrorKind::Value
            }
        },
        Error::Hand(h) => match h {
            HandError::Io { error, .. } => io_kind(error),
            HandError::Geometry(g) => geometry_kind(g),
            _ => ErrorKind::Value,
        },
        Error::Planner(p) => match p {
            PlannerError::InvalidInput { .. } | PlannerError::File { .. } => ErrorKind::Value,
            PlannerError::Geometry(g) => geometry_kind(g),
            _ => ErrorKind::Runtime,
        },
        _ => ErrorKind::Runtime,
    }
}

/// The Python exception of a facade error, with the same message.
fn py_err(e: Error) -> PyErr {
    let message = e.to_string();
    match error_kind(&e) {
        ErrorKind::Value => PyValueError::new_err(message),
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        ErrorKind::Os => PyOSError::new_err(message),
        ErrorKind::Runtime => PyRuntimeError::new_err(message),
    }
}

fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// Runs `f` without the GIL, turning a panic into a `RuntimeError` (a panic must not unwind
/// through the interpreter's frames) and a facade error into its Python exception.
fn compute<T: Send>(py: Python<'_>, f: impl FnOnce() -> Result<T, Error> + Send) -> PyResult<T> {
    let result = py.detach(|| catch_unwind(AssertUnwindSafe(f)));
    match result {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(py_err(e)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            Err(PyRuntimeError::new_err(format!("internal error (a bug in shapegrasp): {what}")))
        }
    }
}

/// A non-negative integer argument (Python ints may be negative; a negative count or seed is a
/// `ValueError` naming the argument rather than an `OverflowError`).
fn non_negative(name: &str, v: i64) -> PyResult<u64> {
    u64::try_from(v).map_err(|_| value_error(format!("{name} must be >= 0, got {v}")))
}

fn count(name: &str, v: i64) -> PyResult<usize> {
    usize::try_from(non_negative(name, v)?).map_err(|_| value_error(format!("{name} = {v} is too large")))
}

/// A float array of any shape from an array-like (lists included), as row-major values and the
/// shape; `what` names it in errors.
fn float_array(value: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let a: PyArrayLikeDyn<'_, f64, AllowTypeChange> =
        value.extract().map_err(|e| value_error(format!("{what} must be an array of numbers: {e}")))?;
    Ok((a.as_array().iter().copied().collect(), a.shape().to_vec()))
}

/// A pinhole camera with its pose in the world (OpenCV frame: x right, y down, z forward).
///
/// Build one with `Camera.from_intrinsics(K, width, height, world_from_camera=None,
/// depth_scale=0.001)` or `Camera.from_json(path_or_text)` (the project's camera JSON).
#[pyclass(name = "Camera", module = "shapegrasp", frozen)]
#[derive(Clone)]
pub struct PyCamera {
    inner: Camera,
}

/// `world_from_camera` as the camera JSON writes it: 4 rows of 4.
fn rows(m: &Mat4) -> Vec<[f32; 4]> {
    (0..4).map(|r| m.row(r).to_array()).collect()
}

#[pymethods]
impl PyCamera {
    /// A camera from its intrinsic matrix.
    ///
    /// `K`: 3x3 `[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`, or the 9 row-major numbers of a ROS
    /// `sensor_msgs/CameraInfo` `K` (`k` in ROS 2). `width`, `height`: the image size in
    /// pixels. `world_from_camera`: the camera's pose in the world, a rigid 4x4 matrix
    /// (identity when None). `depth_scale`: metres per unit of a uint16 depth image.
    /// `min_depth`, `max_depth`: readings outside (metres) count as no reading.
    /// Raises ValueError naming the bad argument.
    #[staticmethod]
    #[pyo3(signature = (k, width, height, world_from_camera=None, depth_scale=0.001, min_depth=0.0, max_depth=10.0))]
    fn from_intrinsics(
        k: &Bound<'_, PyAny>,
        width: i64,
        height: i64,
        world_from_camera: Option<&Bound<'_, PyAny>>,
        depth_scale: f64,
        min_depth: f64,
        max_depth: f64,
    ) -> PyResult<Self> {
        let (kv, shape) = float_array(k, "K")?;
        if !(shape == [3, 3] || shape == [9]) {
            return Err(value_error(format!(
                "K must be 3x3 or the 9 row-major numbers of ROS CameraInfo's K, got shape {shape:?}"
            )));
        }
        let mut map = serde_json::Map::new();
        map.insert("width".into(), width.into());
        map.insert("height".into(), height.into());
        map.insert("K".into(), kv.into());
        map.insert("depth_scale".into(), depth_scale.into());
        map.insert("min_depth".into(), min_depth.into());
        map.insert("max_depth".into(), max_depth.into());
        if let Some(w) = world_from_camera {
            let (m, shape) = float_array(w, "world_from_camera")?;
            if shape != [4, 4] {
                return Err(value_error(format!("world_from_camera must be 4x4, got shape {shape:?}")));
            }
            let rows: Vec<Vec<f64>> = m.chunks(4).map(|r| r.to_vec()).collect();
            map.insert("world_from_camera".into(), rows.into());
        }
        // Non-finite numbers become JSON null, which the camera parser refuses by field name.
        let text = serde_json::Value::Object(map).to_string();
        let inner = Camera::from_json_str(&text, Path::new("Camera.from_intrinsics"))
            .map_err(|e| py_err(e.into()))?;
        Ok(Self { inner })
    }

    /// A camera from the project's camera JSON: a path (str or os.PathLike), the JSON text
    /// itself (a str starting with `{`), or a dict of it. Fields: width, height, fx, fy, cx,
    /// cy (or K / k), optional depth_scale, min_depth, max_depth, world_from_camera.
    /// Raises FileNotFoundError for a missing file, ValueError for a malformed camera.
    #[staticmethod]
    fn from_json(py: Python<'_>, source: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = if source.is_instance_of::<PyDict>() {
            let text: String = py.import("json")?.call_method1("dumps", (source,))?.extract()?;
            Camera::from_json_str(&text, Path::new("camera dict"))
        } else if let Ok(s) = source.cast::<PyString>()
            && s.to_cow()?.trim_start().starts_with('{')
        {
            Camera::from_json_str(&s.to_cow()?, Path::new("camera JSON"))
        } else {
            let path: PathBuf = source.extract().map_err(|_| {
                value_error("Camera.from_json takes a path, the JSON text or a dict".to_string())
            })?;
            Camera::load(&path)
        };
        inner.map(|inner| Self { inner }).map_err(|e| py_err(e.into()))
    }

    /// The camera JSON (the format `from_json` reads), as text.
    fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.inner.to_json()).unwrap_or_default()
    }

    /// Image width, pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }

    /// Image height, pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height
    }

    /// Focal length along x, pixels.
    #[getter]
    fn fx(&self) -> f32 {
        self.inner.fx
    }

    /// Focal length along y, pixels.
    #[getter]
    fn fy(&self) -> f32 {
        self.inner.fy
    }

    /// Principal point x (column), pixels.
    #[getter]
    fn cx(&self) -> f32 {
        self.inner.cx
    }

    /// Principal point y (row), pixels.
    #[getter]
    fn cy(&self) -> f32 {
        self.inner.cy
    }

    /// Metres per unit of a uint16 depth image.
    #[getter]
    fn depth_scale(&self) -> f32 {
        self.inner.depth_scale
    }

    /// Nearest valid depth, metres.
    #[getter]
    fn min_depth(&self) -> f32 {
        self.inner.min_depth
    }

    /// Farthest valid depth, metres.
    #[getter]
    fn max_depth(&self) -> f32 {
        self.inner.max_depth
    }

    /// The intrinsic matrix, 3x3 float64.
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = &self.inner;
        let k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0].map(f64::from);
        Ok(PyArray1::from_vec(py, k.to_vec()).reshape([3, 3])?.into_any())
    }

    /// The camera's pose in the world (camera frame -> world), 4x4 float64.
    #[getter]
    fn world_from_camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let m: Vec<f64> = rows(&self.inner.world_from_camera).concat().into_iter().map(f64::from).collect();
        Ok(PyArray1::from_vec(py, m).reshape([4, 4])?.into_any())
    }

    fn __eq__(&self, other: PyRef<'_, Self>) -> bool {
        self.inner == other.inner
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        let p = c.position();
        format!(
            "Camera({}x{}, fx={}, fy={}, cx={}, cy={}, depth_scale={}, position=[{:.4}, {:.4}, {:.4}])",
            c.width, c.height, c.fx, c.fy, c.cx, c.cy, c.depth_scale, p.x, p.y, p.z
        )
    }
}

/// A depth image from a numpy array: uint16 (times the camera's depth_scale) or float32
/// (metres; NaN, 0 and negative values are no reading), of shape (height, width) of `camera`.
fn depth_image(depth: &Bound<'_, PyAny>, camera: &Camera) -> PyResult<DepthImage> {
    let (shape, data): (Vec<usize>, Vec<f32>) = if let Ok(a) = depth.extract::<PyReadonlyArray2<'_, u16>>() {
        // As a 16-bit depth PNG is read (`DepthImage::load_png`), so that an array and the PNG
        // of the same image give the same metres, bit for bit.
        (a.shape().to_vec(), a.as_array().iter().map(|&v| v as f32 * camera.depth_scale).collect())
    } else if let Ok(a) = depth.extract::<PyReadonlyArray2<'_, f32>>() {
        (a.shape().to_vec(), a.as_array().iter().copied().collect())
    } else if let Ok(a) = depth.cast::<PyUntypedArray>() {
        return Err(value_error(format!(
            "depth must be a 2-D numpy array of uint16 (units of the camera's depth_scale) or float32 \
             (metres), got {} with shape {:?}",
            a.dtype().getattr("str")?,
            a.shape()
        )));
    } else {
        return Err(value_error(format!(
            "depth must be a numpy array of uint16 or float32, got {}",
            depth.get_type().name()?
        )));
    };
    let (h, w) = (shape[0], shape[1]);
    if (h, w) != (camera.height as usize, camera.width as usize) {
        return Err(value_error(format!(
            "depth has shape ({h}, {w}) but the camera is {}x{}: expected shape (height, width) = ({}, {})",
            camera.width, camera.height, camera.height, camera.width
        )));
    }
    DepthImage::from_values(camera.width, camera.height, data, "depth").map_err(|e| py_err(e.into()))
}

/// A numpy array handed to Python.
type Array<'py> = Bound<'py, PyAny>;

/// What `NativePipeline::complete` returns: vertices, faces, cloud, occupancy, bounds min,
/// bounds max, timings.
type CompleteResult<'py> =
    (Array<'py>, Array<'py>, Array<'py>, Array<'py>, [f32; 3], [f32; 3], BTreeMap<String, f64>);

/// What `NativePipeline::grasp` returns: grasp JSON, mesh vertices, mesh faces, cloud.
type GraspResult<'py> = (String, Array<'py>, Array<'py>, Array<'py>);

/// Rows of 3 as a float32 (N, 3) array.
fn points_array<'py>(py: Python<'py>, points: &[Vec3]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f32> = points.iter().flat_map(|p| p.to_array()).collect();
    Ok(PyArray1::from_vec(py, flat).reshape([points.len(), 3])?.into_any())
}

/// Faces as a uint32 (M, 3) array.
fn faces_array<'py>(py: Python<'py>, faces: &[[u32; 3]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<u32> = faces.iter().flatten().copied().collect();
    Ok(PyArray1::from_vec(py, flat).reshape([faces.len(), 3])?.into_any())
}

fn optional_path(v: Option<PathBuf>) -> Option<PathBuf> {
    v.filter(|p| !p.as_os_str().is_empty())
}

/// The grasp pipeline with its models loaded once (wrapped by `shapegrasp.Pipeline`).
///
/// The pipeline sits behind a mutex: the per-call options are set on it before each run, and
/// two Python threads calling at once run one after the other (each run already uses every
/// core through rayon).
#[pyclass(name = "_Pipeline", module = "shapegrasp._shapegrasp", frozen)]
pub struct NativePipeline {
    inner: Mutex<GraspPipeline>,
}

/// Everything `NativePipeline::complete` hands back, before conversion to Python objects.
struct CompleteOut {
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
    cloud: Vec<Vec3>,
    occupancy: Vec<f32>,
    bounds: ([f32; 3], [f32; 3]),
    timings: BTreeMap<String, f64>,
}

impl NativePipeline {
    fn lock(&self) -> std::sync::MutexGuard<'_, GraspPipeline> {
        // A panic during a run is reported as a RuntimeError; the models are read-only and the
        // options are set anew on every call, so a poisoned lock still holds a usable pipeline.
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl NativePipeline {
    /// Loads the models and the hand (paths or names; None: the shipped defaults).
    #[new]
    #[pyo3(signature = (hand=None, completion=None, model=None, resolution=64, carve_margin=None))]
    fn new(
        py: Python<'_>,
        hand: Option<PathBuf>,
        completion: Option<PathBuf>,
        model: Option<PathBuf>,
        resolution: i64,
        carve_margin: Option<f32>,
    ) -> PyResult<Self> {
        let options = PipelineOptions {
            models: ModelPaths {
                completion: optional_path(completion),
                grasp: optional_path(model),
                hand: optional_path(hand),
            },
            resolution: count("resolution", resolution)?,
            carve_margin,
            ..PipelineOptions::default()
        };
        let pipeline = compute(py, move || GraspPipeline::new(options))?;
        Ok(Self { inner: Mutex::new(pipeline) })
    }

    /// Depth -> completed mesh and the dense occupancy grid. Returns (vertices (N, 3) float32,
    /// faces (M, 3) uint32, cloud (K, 3) float32, occupancy (R, R, R) float32, bounds min,
    /// bounds max, timings dict).
    #[pyo3(signature = (depth, camera, grid_resolution=32, seed=0))]
    fn complete<'py>(
        &self,
        py: Python<'py>,
        depth: &Bound<'py, PyAny>,
        camera: PyRef<'py, PyCamera>,
        grid_resolution: i64,
        seed: i64,
    ) -> PyResult<CompleteResult<'py>> {
        let camera = camera.inner;
        let depth = depth_image(depth, &camera)?;
        let r = count("grid_resolution", grid_resolution)?;
        if !(1..=256).contains(&r) {
            return Err(value_error(format!("grid_resolution must be in 1..=256, got {r}")));
        }
        let seed = non_negative("seed", seed)?;
        let out = compute(py, || {
            let mut p = self.lock();
            let saved = p.options().seed;
            p.options_mut().seed = seed;
            let result = p.complete(&depth, &camera);
            p.options_mut().seed = saved;
            let (c, t) = result?;
            let start = Instant::now();
            let (occupancy, bounds) = shapegrasp::complete::dense_grid(p.completion_model(), &c.encoded, r)?;
            let mut timings = t.to_map();
            timings.insert("depth_to_mesh_s".into(), t.depth_to_mesh_s());
            timings.insert("occupancy_s".into(), start.elapsed().as_secs_f64());
            Ok(CompleteOut {
                cloud: c.cloud().to_vec(),
                vertices: c.mesh.vertices,
                faces: c.mesh.faces,
                occupancy,
                bounds: (bounds.min.to_array(), bounds.max.to_array()),
                timings,
            })
        })?;
        let occupancy = PyArray1::from_vec(py, out.occupancy).reshape([r, r, r])?.into_any();
        Ok((
            points_array(py, &out.vertices)?,
            faces_array(py, &out.faces)?,
            points_array(py, &out.cloud)?,
            occupancy,
            out.bounds.0,
            out.bounds.1,
            out.timings,
        ))
    }

    /// Depth -> ranked grasps. Returns (the grasp file JSON text with its timings, mesh
    /// vertices (N, 3) float32, mesh faces (M, 3) uint32, object cloud (K, 3) float32).
    #[pyo3(signature = (depth, camera, n=1000, top=10, verify=true, pool=50, seed=0, sim_check=0, mass=None, close=10))]
    #[allow(clippy::too_many_arguments)]
    fn grasp<'py>(
        &self,
        py: Python<'py>,
        depth: &Bound<'py, PyAny>,
        camera: PyRef<'py, PyCamera>,
        n: i64,
        top: i64,
        verify: bool,
        pool: i64,
        seed: i64,
        sim_check: i64,
        mass: Option<f64>,
        close: i64,
    ) -> PyResult<GraspResult<'py>> {
        let camera = camera.inner;
        let depth = depth_image(depth, &camera)?;
        let (n, top, pool, seed) =
            (count("n", n)?, count("top", top)?, count("pool", pool)?, non_negative("seed", seed)?);
        let sim_check = count("sim_check", sim_check)?;
        let close = count("close", close)?;
        let (json, mesh, cloud) = compute(py, || {
            let mut p = self.lock();
            // This call's options, and the pipeline's own back afterwards whatever the outcome:
            // a call refused for a bad option must not leave it behind for the next `complete`.
            let saved = p.options().clone();
            let o = p.options_mut();
            (o.n, o.top, o.verify, o.pool, o.seed, o.sim_check, o.mass, o.close) =
                (n, top, verify, pool, seed, sim_check, mass, close);
            let result = p.grasp(&depth, &camera);
            *p.options_mut() = saved;
            let run = result?;
            let json = serde_json::to_string(&run.grasps)
                .map_err(|e| Error::invalid(format!("writing the grasp JSON: {e}")))?;
            let cloud = run.cloud().to_vec();
            Ok((json, run.completion.mesh, cloud))
        })?;
        Ok((
            json,
            points_array(py, &mesh.vertices)?,
            faces_array(py, &mesh.faces)?,
            points_array(py, &cloud)?,
        ))
    }

    /// The hand's name.
    #[getter]
    fn hand_name(&self) -> String {
        self.lock().hand().name.clone()
    }

    /// The hand's joint names (URDF names of its degrees of freedom), in order.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.lock().hand().dofs.iter().map(|d| d.name.clone()).collect()
    }

    /// Mesh-extraction resolution.
    #[getter]
    fn resolution(&self) -> usize {
        self.lock().options().resolution
    }

    /// Seconds spent loading the models.
    #[getter]
    fn model_load_s(&self) -> Option<f64> {
        self.lock().model_load_s()
    }
}

/// The analytical planner on a mesh (world frame, metres). Returns the grasp file JSON text.
/// `table_z`: the table height (None: no table).
#[pyfunction]
#[pyo3(signature = (vertices, faces, hand=None, n=10, seed=0, table_z=None))]
fn plan(
    py: Python<'_>,
    vertices: PyReadonlyArray2<'_, f32>,
    faces: PyReadonlyArray2<'_, u32>,
    hand: Option<PathBuf>,
    n: i64,
    seed: i64,
    table_z: Option<f32>,
) -> PyResult<String> {
    if vertices.shape()[1] != 3 {
        return Err(value_error(format!("vertices must have shape (N, 3), got {:?}", vertices.shape())));
    }
    if faces.shape()[1] != 3 {
        return Err(value_error(format!("faces must have shape (M, 3), got {:?}", faces.shape())));
    }
    let verts: Vec<f32> = vertices.as_array().iter().copied().collect();
    let verts: Vec<Vec3> = verts.chunks(3).map(Vec3::from_slice).collect();
    let tris: Vec<u32> = faces.as_array().iter().copied().collect();
    let tris: Vec<[u32; 3]> = tris.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
    let n = count("n", n)?;
    if n == 0 {
        return Err(value_error("n = 0: at least one grasp must be asked for"));
    }
    let seed = non_negative("seed", seed)?;
    let hand = optional_path(hand);
    compute(py, move || {
        let mesh = Mesh::try_new(verts, tris, "plan: mesh")?;
        let hand = shapegrasp::assets::load_hand(hand.as_deref())?;
        // The defaults of `shapegrasp plan`: 2.4 annealing chains per grasp (at least 8), the
        // +-2 cm robustness check.
        let params = PlanParams {
            num_grasps: n,
            chains: (n * 12).div_ceil(5).max(8),
            robustness: Some(RobustnessParams::default()),
            ..PlanParams::default()
        };
        let planned = plan_object(&mesh, table_z, &hand, &params, seed)?;
        serde_json::to_string(&planned.file)
            .map_err(|e| Error::invalid(format!("writing the grasp JSON: {e}")))
    })
}

/// The built-in demo scene (a procedural object on a table, seen by a simulated Kinect): the
/// depth image as uint16 (H, W) in the camera's depth_scale, the camera, the true mesh's
/// vertices (N, 3) float32 and faces (M, 3) uint32 (world frame).
#[pyfunction]
#[pyo3(signature = (category="mug", seed=0))]
fn demo_scene<'py>(
    py: Python<'py>,
    category: &str,
    seed: i64,
) -> PyResult<(Array<'py>, PyCamera, Array<'py>, Array<'py>)> {
    let seed = non_negative("seed", seed)?;
    let category = category.to_string();
    let scene = compute(py, move || shapegrasp::demo::scene(&category, seed))?;
    let c = &scene.camera;
    // As `DepthImage::save_png` writes depth.png: depth / depth_scale, rounded.
    let max = u16::MAX as f32 * c.depth_scale;
    if let Some(d) = scene.depth.data.iter().find(|&&d| d > max) {
        return Err(value_error(format!(
            "depth {d} m exceeds the uint16 range at depth_scale {}",
            c.depth_scale
        )));
    }
    let raw: Vec<u16> = scene.depth.data.iter().map(|&d| (d / c.depth_scale).round() as u16).collect();
    let depth = PyArray1::from_vec(py, raw).reshape([c.height as usize, c.width as usize])?.into_any();
    Ok((
        depth,
        PyCamera { inner: scene.camera },
        points_array(py, &scene.truth.vertices)?,
        faces_array(py, &scene.truth.faces)?,
    ))
}

/// The native part of the `shapegrasp` package.
#[pymodule]
fn _shapegrasp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyCamera>()?;
    m.add_class::<NativePipeline>()?;
    m.add_function(wrap_pyfunction!(plan, m)?)?;
    m.add_function(wrap_pyfunction!(demo_scene, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("BUNDLED_MODELS", shapegrasp::assets::BUNDLED_MODELS.to_vec())?;
    Ok(())
}
