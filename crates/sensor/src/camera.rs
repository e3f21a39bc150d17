//! The pinhole camera (OpenCV convention) and its JSON file format.
//!
//! Camera frame: x right, y down, z forward (the viewing direction), metres. Pixel `(u, v)` has
//! its centre at integer coordinates (OpenCV), so the ray through pixel column `u`, row `v` is
//! `((u - cx) / fx, (v - cy) / fy, 1)` in the camera frame.
//!
//! File format (JSON):
//! ```json
//! {"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5,
//!  "depth_scale": 0.001,
//!  "world_from_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}
//! ```
//! `world_from_camera` (4x4, row-major, rigid) is optional (identity when absent), `depth_scale`
//! (metres per 16-bit PNG unit) is optional (0.001 when absent), `min_depth` / `max_depth`
//! (metres: readings outside are no reading) are optional ([`DEFAULT_MIN_DEPTH`],
//! [`DEFAULT_MAX_DEPTH`] when absent). In place of `fx, fy, cx, cy` a ROS CameraInfo-style `K`
//! (or ROS 2 `k`: 9 numbers, row-major `[fx 0 cx; 0 fy cy; 0 0 1]`) is accepted. A missing or
//! bad field is an error that names the field; an unknown key is an error that suggests the
//! nearest known one (a misspelt `depth_scle` used to fall back to the default silently).
//! An image has at most [`MAX_PIXELS`] pixels.

use std::path::Path;

use serde_json::{Map, Value};
use shapegrasp_geometry::math::{Mat3, Mat4, Vec3, Vec4};

use crate::error::{Result, SensorError};

/// The default depth scale: millimetres per PNG unit.
pub const DEFAULT_DEPTH_SCALE: f32 = 0.001;

/// The default nearest valid depth (m): any positive reading. The Kinect v1 model of this
/// crate ([`crate::kinect`]) already drops readings before 0.5 m; a real Kinect reports none
/// nearer either, and clean renders of close objects stay usable.
pub const DEFAULT_MIN_DEPTH: f32 = 0.0;

/// The default farthest valid depth (m): 10 m, past anything a Kinect v1 reports (its
/// disparity range ends near 8 m; the simulation here stops at 4 m). Farther values are
/// corrupt or saturated pixels (an all-65535 PNG is 65.5 m), not objects.
pub const DEFAULT_MAX_DEPTH: f32 = 10.0;

/// Largest image a camera may have (pixels): 8192 x 8192. Depth, normals and the intermediate
/// buffers of a render take about 40 bytes a pixel, so this bounds a render at ~2.7 GB instead
/// of aborting on a failed allocation.
pub const MAX_PIXELS: u64 = 1 << 26;

/// The keys a camera file may hold.
pub const CAMERA_KEYS: [&str; 12] = [
    "width",
    "height",
    "fx",
    "fy",
    "cx",
    "cy",
    "K",
    "k",
    "depth_scale",
    "min_depth",
    "max_depth",
    "world_from_camera",
];

/// Keys of the per-view record that `datagen` writes into a dataset's `camera.json` beside the
/// camera (view number, z scale, normalised frame, table height), so that a dataset's view can
/// be passed as `--camera`. Accepted and ignored here.
pub const VIEW_RECORD_KEYS: [&str; 4] = ["view", "scale_z", "world_from_normalized", "table_z"];

/// A pinhole camera with its pose in the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length along x, pixels.
    pub fx: f32,
    /// Focal length along y, pixels.
    pub fy: f32,
    /// Principal point x (column), pixels.
    pub cx: f32,
    /// Principal point y (row), pixels.
    pub cy: f32,
    /// Metres per unit of a 16-bit depth PNG.
    pub depth_scale: f32,
    /// Pose of the camera frame in the world frame (rigid).
    pub world_from_camera: Mat4,
    /// Nearest valid depth (m); nearer readings are no reading.
    pub min_depth: f32,
    /// Farthest valid depth (m); farther readings are no reading.
    pub max_depth: f32,
}

impl Camera {
    /// A Kinect v1 depth camera (640x480, fx = fy = 525 px, principal point at the image centre,
    /// millimetre PNGs) at the given pose.
    pub fn kinect_v1(world_from_camera: Mat4) -> Self {
        Self {
            width: 640,
            height: 480,
            fx: 525.0,
            fy: 525.0,
            cx: 319.5,
            cy: 239.5,
            depth_scale: DEFAULT_DEPTH_SCALE,
            world_from_camera,
            min_depth: DEFAULT_MIN_DEPTH,
            max_depth: DEFAULT_MAX_DEPTH,
        }
    }

    /// Whether `z` (metres) is a reading within `min_depth..=max_depth` (and positive).
    #[inline]
    pub fn depth_in_range(&self, z: f32) -> bool {
        z > 0.0 && z >= self.min_depth && z <= self.max_depth
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The world-to-camera transform (inverse of the rigid pose).
    pub fn camera_from_world(&self) -> Mat4 {
        rigid_inverse(&self.world_from_camera)
    }

    /// Camera centre in the world frame, metres.
    pub fn position(&self) -> Vec3 {
        self.world_from_camera.w_axis.truncate()
    }

    /// Camera-frame ray through pixel `(u, v)`, scaled to z = 1 (so `t` along it is z-depth).
    #[inline]
    pub fn pixel_ray(&self, u: f32, v: f32) -> Vec3 {
        Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// The camera-frame point seen at pixel `(u, v)` with z-depth `z` (metres).
    #[inline]
    pub fn backproject(&self, u: f32, v: f32, z: f32) -> Vec3 {
        self.pixel_ray(u, v) * z
    }

    /// Pixel coordinates `(u, v)` of a camera-frame point; `None` behind the camera (z <= 0).
    #[inline]
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// A copy with another pose.
    pub fn with_pose(mut self, world_from_camera: Mat4) -> Self {
        self.world_from_camera = world_from_camera;
        self
    }

    /// Parses the JSON format described in the module docs; `source` names the file in errors.
    pub fn from_json_str(text: &str, source: &Path) -> Result<Self> {
        let value: Value = serde_json::from_str(text)
            .map_err(|e| SensorError::format(source, format!("not valid JSON: {e}")))?;
        let Value::Object(map) = value else {
            return Err(SensorError::format(source, "camera file must hold a JSON object"));
        };
        parse_camera(&map, source)
    }

    /// Loads a camera file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SensorError::io(path, e))?;
        Self::from_json_str(&text, path)
    }

    /// The JSON representation (fx/fy/cx/cy form, row-major `world_from_camera`).
    /// The depth range is written only when it differs from the defaults, so that existing
    /// datasets' camera files stay byte-identical.
    pub fn to_json(&self) -> Value {
        let rows: Vec<[f32; 4]> = (0..4).map(|r| self.world_from_camera.row(r).to_array()).collect();
        let mut v = serde_json::json!({
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
            "depth_scale": self.depth_scale,
            "world_from_camera": rows,
        });
        if self.min_depth != DEFAULT_MIN_DEPTH || self.max_depth != DEFAULT_MAX_DEPTH {
            v["min_depth"] = self.min_depth.into();
            v["max_depth"] = self.max_depth.into();
        }
        v
    }

    /// Writes the camera file atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(&self.to_json()).expect("a JSON value serialises");
        shapegrasp_geometry::io::atomic_write(path, |w| {
            w.write_all(text.as_bytes())?;
            w.write_all(b"\n")
        })?;
        Ok(())
    }
}

/// `world_from_camera` of a camera at `eye` looking at `target`, with `up` pointing up in the
/// image (OpenCV frame: z towards the target, y down). Fails if `eye == target` or the viewing
/// direction is parallel to `up`.
pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Result<Mat4> {
    let z = (target - eye).normalize_or_zero();
    let x = z.cross(up).normalize_or_zero();
    if z == Vec3::ZERO || x == Vec3::ZERO || !x.is_finite() {
        return Err(SensorError::invalid(
            "look_at",
            format!("eye {eye} and target {target} give no viewing direction independent of up {up}"),
        ));
    }
    let y = z.cross(x);
    Ok(Mat4::from_cols(x.extend(0.0), y.extend(0.0), z.extend(0.0), eye.extend(1.0)))
}

/// Inverse of a rigid transform (transposed rotation, rotated negated translation).
pub fn rigid_inverse(m: &Mat4) -> Mat4 {
    let r = Mat3::from_mat4(*m).transpose();
    let t = -(r * m.w_axis.truncate());
    Mat4::from_cols(r.x_axis.extend(0.0), r.y_axis.extend(0.0), r.z_axis.extend(0.0), t.extend(1.0))
}

/// Parses a row-major 4x4 matrix from JSON (`[[..4],[..4],[..4],[..4]]` or 16 numbers).
pub fn parse_mat4(value: &Value) -> std::result::Result<Mat4, String> {
    let nums: Vec<f64> = match value {
        Value::Array(rows) if rows.len() == 4 && rows.iter().all(Value::is_array) => {
            let mut out = Vec::with_capacity(16);
            for (r, row) in rows.iter().enumerate() {
                let row = row.as_array().expect("checked");
                if row.len() != 4 {
                    return Err(format!("row {r} has {} entries, expected 4", row.len()));
                }
                for x in row {
                    out.push(x.as_f64().ok_or_else(|| format!("row {r}: {x} is not a number"))?);
                }
            }
            out
        }
        Value::Array(flat) if flat.len() == 16 => flat
            .iter()
            .map(|x| x.as_f64().ok_or_else(|| format!("{x} is not a number")))
            .collect::<Result<_, _>>()?,
        _ => return Err("expected a 4x4 array of rows (or 16 numbers, row-major)".into()),
    };
    if nums.iter().any(|x| !(x.is_finite() && (*x as f32).is_finite())) {
        return Err("holds a number that is not finite (in single precision)".into());
    }
    let f: Vec<f32> = nums.iter().map(|&x| x as f32).collect();
    let rows = [
        Vec4::new(f[0], f[1], f[2], f[3]),
        Vec4::new(f[4], f[5], f[6], f[7]),
        Vec4::new(f[8], f[9], f[10], f[11]),
        Vec4::new(f[12], f[13], f[14], f[15]),
    ];
    Ok(Mat4::from_cols(rows[0], rows[1], rows[2], rows[3]).transpose())
}

/// Checks that `m` is rigid: last row `[0 0 0 1]`, orthonormal rotation with determinant +1
/// (tolerance 1e-3).
pub fn check_rigid(m: &Mat4) -> std::result::Result<(), String> {
    if (m.row(3) - Vec4::W).abs().max_element() > 1e-6 {
        return Err(format!("last row is {:?}, expected [0, 0, 0, 1]", m.row(3).to_array()));
    }
    let r = Mat3::from_mat4(*m);
    let e = (r.transpose() * r - Mat3::IDENTITY).to_cols_array().iter().fold(0f32, |a, x| a.max(x.abs()));
    if e > 1e-3 || r.determinant() < 0.0 {
        return Err("rotation part is not orthonormal with determinant +1".into());
    }
    Ok(())
}

fn parse_camera(map: &Map<String, Value>, source: &Path) -> Result<Camera> {
    let err = |field: &'static str, message: String| SensorError::CameraField {
        path: source.into(),
        field,
        message,
    };
    let size = |field: &'static str| -> Result<u32> {
        let v = map.get(field).ok_or_else(|| err(field, "missing".into()))?;
        match v.as_u64() {
            Some(n) if (1..=100_000).contains(&n) => Ok(n as u32),
            _ => Err(err(field, format!("expected a positive integer number of pixels, got {v}"))),
        }
    };
    let number = |field: &'static str, v: &Value| -> Result<f32> {
        // Finite as f32 too: 1e300 is a finite f64 but an infinite focal length.
        match v.as_f64() {
            Some(x) if x.is_finite() && (x as f32).is_finite() => Ok(x as f32),
            _ => Err(err(field, format!("expected a finite number, got {v}"))),
        }
    };
    let known = |k: &str| CAMERA_KEYS.contains(&k) || VIEW_RECORD_KEYS.contains(&k);
    if let Some(key) = map.keys().find(|k| !known(k)) {
        let nearest = CAMERA_KEYS
            .iter()
            .chain(&VIEW_RECORD_KEYS)
            .map(|k| (strsim::levenshtein(key, k), *k))
            .min()
            .filter(|(d, _)| *d <= 3)
            .map(|(_, k)| format!(" (did you mean `{k}`?)"))
            .unwrap_or_default();
        return Err(SensorError::format(
            source,
            format!("unknown camera key `{key}`{nearest}; known keys: {}", CAMERA_KEYS.join(", ")),
        ));
    }
    let width = size("width")?;
    let height = size("height")?;
    if width as u64 * height as u64 > MAX_PIXELS {
        return Err(err(
            "height",
            format!(
                "{width}x{height} is {} pixels, more than the {MAX_PIXELS} supported",
                width as u64 * height as u64
            ),
        ));
    }
    let k_field = if map.contains_key("K") {
        Some("K")
    } else if map.contains_key("k") {
        Some("k")
    } else {
        None
    };
    let named = ["fx", "fy", "cx", "cy"];
    let (fx, fy, cx, cy) = match k_field {
        Some(kf) => {
            if let Some(n) = named.iter().find(|n| map.contains_key(**n)) {
                return Err(err(kf, format!("given together with `{n}`: use either K or fx/fy/cx/cy")));
            }
            let k = map[kf].as_array().filter(|a| a.len() == 9).ok_or_else(|| {
                err(
                    if kf == "K" { "K" } else { "k" },
                    format!("expected 9 numbers (row-major 3x3), got {}", map[kf]),
                )
            })?;
            let kf: &'static str = if kf == "K" { "K" } else { "k" };
            let k: Vec<f32> = k.iter().map(|x| number(kf, x)).collect::<Result<_>>()?;
            let zeros = [k[1], k[3], k[6], k[7]];
            if zeros.iter().any(|x| x.abs() > 1e-9) || (k[8] - 1.0).abs() > 1e-6 {
                return Err(err(kf, "expected [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew)".into()));
            }
            (k[0], k[4], k[2], k[5])
        }
        None => {
            let mut vals = [0f32; 4];
            for (i, n) in named.iter().enumerate() {
                let v = map.get(*n).ok_or_else(|| err(n, "missing (give fx, fy, cx, cy or K)".into()))?;
                vals[i] = number(n, v)?;
            }
            (vals[0], vals[1], vals[2], vals[3])
        }
    };
    let fl = if k_field == Some("k") {
        "k"
    } else if k_field.is_some() {
        "K"
    } else {
        "fx"
    };
    if fx <= 0.0 {
        return Err(err(fl, format!("focal length fx must be positive, got {fx}")));
    }
    if fy <= 0.0 {
        return Err(err(
            if k_field.is_some() { fl } else { "fy" },
            format!("focal length fy must be positive, got {fy}"),
        ));
    }
    let depth_scale = match map.get("depth_scale") {
        None => DEFAULT_DEPTH_SCALE,
        Some(v) => match number("depth_scale", v)? {
            s if s > 0.0 => s,
            s => return Err(err("depth_scale", format!("must be positive (metres per PNG unit), got {s}"))),
        },
    };
    let world_from_camera = match map.get("world_from_camera") {
        None | Some(Value::Null) => Mat4::IDENTITY,
        Some(v) => {
            let m = parse_mat4(v).map_err(|m| err("world_from_camera", m))?;
            check_rigid(&m).map_err(|m| err("world_from_camera", m))?;
            m
        }
    };
    let range = |field: &'static str, default: f32| -> Result<f32> {
        match map.get(field) {
            None => Ok(default),
            Some(v) => match number(field, v)? {
                d if d >= 0.0 => Ok(d),
                d => Err(err(field, format!("must be a depth in metres >= 0, got {d}"))),
            },
        }
    };
    let min_depth = range("min_depth", DEFAULT_MIN_DEPTH)?;
    let max_depth = range("max_depth", DEFAULT_MAX_DEPTH)?;
    if max_depth <= min_depth {
        return Err(err("max_depth", format!("{max_depth} m must exceed min_depth {min_depth} m")));
    }
    Ok(Camera { width, height, fx, fy, cx, cy, depth_scale, world_from_camera, min_depth, max_depth })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Camera> {
        Camera::from_json_str(text, Path::new("cam.json"))
    }

    #[test]
    fn json_round_trip_and_k_form() {
        let pose = look_at(Vec3::new(1.0, -0.5, 0.8), Vec3::ZERO, Vec3::Z).unwrap();
        let cam = Camera::kinect_v1(pose);
        let back = parse(&cam.to_json().to_string()).unwrap();
        assert_eq!(back.width, 640);
        assert!((back.world_from_camera - pose).abs_diff_eq(Mat4::ZERO, 1e-6));
        let k = parse(r#"{"width":4,"height":3,"K":[500,0,2,0,510,1.5,0,0,1]}"#).unwrap();
        assert_eq!((k.fx, k.fy, k.cx, k.cy, k.depth_scale), (500.0, 510.0, 2.0, 1.5, 0.001));
        assert_eq!(k.world_from_camera, Mat4::IDENTITY);
        // Row-major: the translation is the last column of the rows.
        let t = parse(
            r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,
            "world_from_camera":[[1,0,0,0.5],[0,1,0,-2],[0,0,1,3],[0,0,0,1]]}"#,
        )
        .unwrap();
        assert_eq!(t.position(), Vec3::new(0.5, -2.0, 3.0));
    }

    #[test]
    fn bad_fields_are_named() {
        let cases = [
            (r#"{"height":3,"fx":1,"fy":1,"cx":0,"cy":0}"#, "`width`: missing"),
            (r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0}"#, "`cy`: missing"),
            (r#"{"width":4,"height":3,"fx":"a","fy":1,"cx":0,"cy":0}"#, "`fx`"),
            (r#"{"width":4,"height":3,"fx":-1,"fy":1,"cx":0,"cy":0}"#, "`fx`: focal"),
            (r#"{"width":4,"height":3,"K":[1,0,0]}"#, "`K`: expected 9"),
            (r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,"depth_scale":0}"#, "`depth_scale`"),
            (
                r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,"world_from_camera":[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}"#,
                "`world_from_camera`: rotation",
            ),
            (
                r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,"world_from_camera":[1,2]}"#,
                "`world_from_camera`",
            ),
        ];
        for (text, want) in cases {
            let msg = parse(text).unwrap_err().to_string();
            assert!(msg.starts_with("cam.json: ") && msg.contains(want), "{text}: {msg}");
        }
        assert!(parse("{").unwrap_err().to_string().contains("not valid JSON"));
    }

    /// Issue 19, item 7: misspelt keys fell back to the defaults silently; now refused with the
    /// nearest known key. Item 6: a 100000x100000 camera is refused before any allocation.
    #[test]
    fn unknown_keys_and_huge_images_are_refused() {
        let base = r#""width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0"#;
        let cases = [
            (
                format!(r#"{{{base},"depth_scle":0.0001}}"#),
                "unknown camera key `depth_scle` (did you mean `depth_scale`?)",
            ),
            (
                format!(r#"{{{base},"world_form_camera":[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}}"#),
                "unknown camera key `world_form_camera` (did you mean `world_from_camera`?)",
            ),
            (
                format!(r#"{{{base},"zzzzzzzzzzzz":1}}"#),
                "unknown camera key `zzzzzzzzzzzz`; known keys: width, height",
            ),
        ];
        for (text, want) in &cases {
            let msg = parse(text).unwrap_err().to_string();
            assert!(msg.starts_with(&format!("cam.json: {want}")), "{text}: {msg}");
        }
        let huge = r#"{"width":100000,"height":100000,"fx":1,"fy":1,"cx":0,"cy":0}"#;
        assert_eq!(
            parse(huge).unwrap_err().to_string(),
            "cam.json: camera field `height`: 100000x100000 is 10000000000 pixels, more than the 67108864 supported"
        );
        assert!(parse(r#"{"width":8192,"height":8192,"fx":1,"fy":1,"cx":0,"cy":0}"#).is_ok());
    }

    /// Issue 19, item 8: the depth range is read, checked and written back only when set.
    #[test]
    fn depth_range_round_trip() {
        let c = parse(r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0}"#).unwrap();
        assert_eq!((c.min_depth, c.max_depth), (DEFAULT_MIN_DEPTH, DEFAULT_MAX_DEPTH));
        assert!(c.to_json().get("max_depth").is_none());
        assert!(c.depth_in_range(9.99) && !c.depth_in_range(65.535) && !c.depth_in_range(0.0));
        let r = parse(r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,"min_depth":0.5,"max_depth":4}"#)
            .unwrap();
        assert_eq!((r.min_depth, r.max_depth), (0.5, 4.0));
        assert!(!r.depth_in_range(0.45) && r.depth_in_range(0.5) && !r.depth_in_range(4.01));
        assert_eq!(parse(&r.to_json().to_string()).unwrap(), r);
        let e = parse(r#"{"width":4,"height":3,"fx":1,"fy":1,"cx":0,"cy":0,"min_depth":2,"max_depth":1}"#)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "cam.json: camera field `max_depth`: 1 m must exceed min_depth 2 m");
    }

    #[test]
    fn projection_inverts_backprojection_and_look_at_is_opencv() {
        let cam = Camera::kinect_v1(Mat4::IDENTITY);
        let p = cam.backproject(100.0, 400.0, 1.7);
        let (u, v) = cam.project(p).unwrap();
        assert!((u - 100.0).abs() < 1e-3 && (v - 400.0).abs() < 1e-3 && (p.z - 1.7).abs() < 1e-6);
        // Camera on +x looking at the origin, z up: image right is world +y, image down is -z.
        let m = look_at(Vec3::new(2.0, 0.0, 0.0), Vec3::ZERO, Vec3::Z).unwrap();
        assert!((m.x_axis.truncate() - Vec3::Y).length() < 1e-6);
        assert!((m.y_axis.truncate() - Vec3::NEG_Z).length() < 1e-6);
        assert!((m.z_axis.truncate() - Vec3::NEG_X).length() < 1e-6);
        let inv = rigid_inverse(&m);
        assert!((inv * m).abs_diff_eq(Mat4::IDENTITY, 1e-6));
        assert!(look_at(Vec3::Z, Vec3::ZERO, Vec3::Z).is_err());
    }
}
