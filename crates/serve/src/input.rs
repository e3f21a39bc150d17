//! Reading a request into a depth file, a camera and options (the contract in docs/SERVE.md):
//! `multipart/form-data` with parts `depth` (file bytes), `camera` (camera JSON text) and
//! optional `options` (JSON object), or `application/json` with `depth_base64`, `camera` (an
//! object) and optional `options`. Nothing in a request names a file on the server: the depth
//! part's file name, if any, is ignored.

use std::path::Path;

use axum::body::Body;
use axum::extract::{FromRequest, Multipart};
use axum::http::{Request, header};
use base64::Engine;
use serde_json::{Map, Value};
use shapegrasp::PipelineOptions;
use shapegrasp::sensor::Camera;

use crate::Limits;
use crate::error::{ApiError, Code, fail};

/// A request's inputs, not yet decoded (the depth bytes are decoded on a worker).
#[derive(Debug)]
pub struct Input {
    /// The depth file's bytes (PNG or .npy).
    pub depth: Vec<u8>,
    /// The camera.
    pub camera: Camera,
    /// The `options` object (empty when absent).
    pub options: Map<String, Value>,
}

const PARTS: [&str; 3] = ["depth", "camera", "options"];
const JSON_KEYS: [&str; 3] = ["depth_base64", "camera", "options"];

/// Reads the body of `req` (at most `max_body` bytes) by its content type.
pub async fn read(req: Request<Body>, max_body: usize) -> Result<Input, ApiError> {
    let ctype =
        req.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()).unwrap_or("").to_string();
    let mime = ctype.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
    match mime.as_str() {
        "multipart/form-data" => read_multipart(req).await,
        "application/json" => read_json(req, max_body).await,
        "" => fail!(
            Code::BadContentType,
            "no Content-Type: send multipart/form-data (parts depth, camera, options) or application/json"
        ),
        other => fail!(
            Code::BadContentType,
            "Content-Type {other} is not supported: send multipart/form-data (parts depth, camera, options) or \
             application/json (depth_base64, camera, options)"
        ),
    }
}

async fn read_multipart(req: Request<Body>) -> Result<Input, ApiError> {
    let mut mp = Multipart::from_request(req, &())
        .await
        .map_err(|e| ApiError::new(Code::BadRequest, format!("multipart/form-data: {}", e.body_text())))?;
    let (mut depth, mut camera, mut options) = (None, None, None);
    let mp_err = |e: axum::extract::multipart::MultipartError| {
        // The body limit shows as a 413 from the multipart reader.
        if e.status() == axum::http::StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                Code::TooLarge,
                format!("the request body is larger than the limit ({})", e.body_text()),
            )
        } else {
            ApiError::new(Code::BadRequest, format!("multipart/form-data: {}", e.body_text()))
        }
    };
    while let Some(field) = mp.next_field().await.map_err(mp_err)? {
        let name = field.name().unwrap_or("").to_string();
        let slot = match name.as_str() {
            "depth" => &mut depth,
            "camera" => &mut camera,
            "options" => &mut options,
            _ => fail!(
                Code::BadRequest,
                "unknown part {name:?}{} (parts: depth, camera, options)",
                suggest(&name, &PARTS)
            ),
        };
        if slot.is_some() {
            fail!(Code::BadRequest, "part {name:?} given twice");
        }
        *slot = Some(field.bytes().await.map_err(mp_err)?.to_vec());
    }
    let depth = depth.ok_or_else(|| {
        ApiError::new(Code::MissingPart, "part \"depth\" (the depth image file) is missing")
    })?;
    let camera = camera
        .ok_or_else(|| ApiError::new(Code::MissingPart, "part \"camera\" (the camera JSON) is missing"))?;
    let camera = String::from_utf8(camera)
        .map_err(|_| ApiError::new(Code::BadCamera, "part \"camera\" is not UTF-8 text"))?;
    let camera = parse_camera(&camera)?;
    let options = match options {
        None => Map::new(),
        Some(o) => {
            let text = String::from_utf8(o)
                .map_err(|_| ApiError::new(Code::BadOptions, "part \"options\" is not UTF-8 text"))?;
            match serde_json::from_str::<Value>(&text) {
                Ok(Value::Object(m)) => m,
                Ok(_) => fail!(Code::BadOptions, "part \"options\" must be a JSON object"),
                Err(e) => fail!(Code::BadOptions, "part \"options\" is not valid JSON: {e}"),
            }
        }
    };
    Ok(Input { depth, camera, options })
}

async fn read_json(req: Request<Body>, max_body: usize) -> Result<Input, ApiError> {
    let bytes =
        axum::body::to_bytes(req.into_body(), max_body).await.map_err(|e| body_error(&e, max_body))?;
    let value: Value = serde_json::from_slice(&bytes)
        .map_err(|e| ApiError::new(Code::BadRequest, format!("the body is not valid JSON: {e}")))?;
    let Value::Object(mut map) = value else { fail!(Code::BadRequest, "the JSON body must be an object") };
    let unknown: Vec<&String> = map.keys().filter(|k| !JSON_KEYS.contains(&k.as_str())).collect();
    if !unknown.is_empty() {
        fail!(
            Code::BadRequest,
            "unknown key{} {} in the JSON body{} (keys: depth_base64, camera, options)",
            if unknown.len() > 1 { "s" } else { "" },
            quoted(&unknown),
            suggest_any(&unknown, &JSON_KEYS)
        );
    }
    let depth = match map.remove("depth_base64") {
        None => fail!(Code::MissingPart, "key \"depth_base64\" (the depth image file, base64) is missing"),
        Some(Value::String(s)) => base64::engine::general_purpose::STANDARD
            .decode(s.trim())
            .map_err(|e| ApiError::new(Code::BadDepth, format!("depth_base64 is not valid base64: {e}")))?,
        Some(_) => fail!(Code::BadDepth, "depth_base64 must be a string (the depth file, base64)"),
    };
    let camera = match map.remove("camera") {
        None => fail!(Code::MissingPart, "key \"camera\" (the camera JSON object) is missing"),
        Some(v @ Value::Object(_)) => parse_camera(&v.to_string())?,
        Some(_) => fail!(Code::BadCamera, "camera must be a JSON object (the camera file's contents)"),
    };
    let options = match map.remove("options") {
        None | Some(Value::Null) => Map::new(),
        Some(Value::Object(m)) => m,
        Some(_) => fail!(Code::BadOptions, "options must be a JSON object"),
    };
    Ok(Input { depth, camera, options })
}

/// A body read error: over the limit, or the connection failed.
pub fn body_error(e: &axum::Error, max_body: usize) -> ApiError {
    let too_large = std::error::Error::source(e).is_some_and(|s| s.is::<http_body_util::LengthLimitError>())
        || e.to_string().contains("length limit exceeded");
    if too_large {
        ApiError::new(
            Code::TooLarge,
            format!("the request body is larger than the limit of {max_body} bytes"),
        )
    } else {
        ApiError::new(Code::BadRequest, format!("reading the request body: {e}"))
    }
}

fn parse_camera(text: &str) -> Result<Camera, ApiError> {
    Camera::from_json_str(text, Path::new("camera"))
        .map_err(|e| ApiError::new(Code::BadCamera, e.to_string()))
}

/// `"a", "b"`.
fn quoted(keys: &[&String]) -> String {
    keys.iter().map(|k| format!("{k:?}")).collect::<Vec<_>>().join(", ")
}

/// [`suggest`] for the first of `names` that is close to a known one.
fn suggest_any(names: &[&String], known: &[&str]) -> String {
    names.iter().map(|n| suggest(n, known)).find(|s| !s.is_empty()).unwrap_or_default()
}

/// ` (did you mean "x"?)` for a name close to one of `known`, else nothing.
fn suggest(name: &str, known: &[&str]) -> String {
    known
        .iter()
        .map(|k| (strsim::levenshtein(name, k), *k))
        .filter(|(d, _)| *d <= 2)
        .min()
        .map(|(_, k)| format!(" (did you mean {k:?}?)"))
        .unwrap_or_default()
}

/// The options a route accepts.
pub const GRASP_OPTIONS: [&str; 9] =
    ["n", "top", "verify", "close", "pool", "seed", "sim_check", "mass", "carve_margin"];
/// The options of `/v1/complete`.
pub const COMPLETE_OPTIONS: [&str; 2] = ["seed", "carve_margin"];

/// The server's pipeline options with the request's `options` applied: only the keys in
/// `allowed`, whole numbers within the limits, then [`PipelineOptions::validate`]. Unknown keys
/// are all named in the error.
pub fn apply_options(
    base: &PipelineOptions,
    options: &Map<String, Value>,
    allowed: &[&str],
    limits: &Limits,
) -> Result<PipelineOptions, ApiError> {
    let unknown: Vec<&String> = options.keys().filter(|k| !allowed.contains(&k.as_str())).collect();
    if !unknown.is_empty() {
        fail!(
            Code::BadOptions,
            "unknown option{} {}{} (options here: {})",
            if unknown.len() > 1 { "s" } else { "" },
            quoted(&unknown),
            suggest_any(&unknown, allowed),
            allowed.join(", ")
        );
    }
    let mut o = base.clone();
    let whole = |key: &str, lo: u64, hi: u64| -> Result<Option<u64>, ApiError> {
        match options.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => match v.as_u64() {
                Some(x) if (lo..=hi).contains(&x) => Ok(Some(x)),
                _ => Err(ApiError::new(
                    Code::BadOptions,
                    format!("option {key} = {v} is not a whole number from {lo} to {hi}"),
                )),
            },
        }
    };
    if let Some(n) = whole("n", 1, limits.max_n as u64)? {
        o.n = n as usize;
    }
    if let Some(t) = whole("top", 1, limits.max_top as u64)? {
        o.top = t as usize;
    }
    if let Some(p) = whole("pool", 0, limits.max_pool as u64)? {
        o.pool = p as usize;
    }
    if let Some(s) = whole("seed", 0, u64::MAX)? {
        o.seed = s;
    }
    if let Some(k) = whole("close", 0, limits.max_top as u64)? {
        o.close = k as usize;
    }
    if let Some(k) = whole("sim_check", 0, limits.max_sim_check as u64)? {
        o.sim_check = k as usize;
    }
    match options.get("mass") {
        None | Some(Value::Null) => {}
        Some(v) => match v.as_f64() {
            Some(m) if m.is_finite() && m > 0.0 => o.mass = Some(m),
            _ => fail!(Code::BadOptions, "option mass = {v} is not a positive number of kilograms"),
        },
    }
    // The seen free space carved out of the completion: a margin in metres, or false for none
    // (the server's `--carve-margin` is the default).
    match options.get("carve_margin") {
        None | Some(Value::Null) => {}
        Some(Value::Bool(false)) => o.carve_margin = None,
        Some(v) => match v.as_f64() {
            Some(m) if m.is_finite() && (0.0..=0.5).contains(&m) => o.carve_margin = Some(m as f32),
            _ => fail!(
                Code::BadOptions,
                "option carve_margin = {v} is not a margin from 0 to 0.5 m (or false: no carving)"
            ),
        },
    }
    match options.get("verify") {
        None | Some(Value::Null) => {}
        Some(Value::Bool(b)) => o.verify = *b,
        Some(v) => fail!(Code::BadOptions, "option verify = {v} is not true or false"),
    }
    o.validate().map_err(|e| ApiError::new(Code::BadOptions, e.to_string()))?;
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(v: Value) -> Map<String, Value> {
        v.as_object().unwrap().clone()
    }

    #[test]
    fn options_are_checked_and_every_unknown_key_is_named() {
        let base = PipelineOptions::default();
        let l = Limits::default();
        let o = apply_options(
            &base,
            &map(serde_json::json!({"n": 50, "top": 3, "verify": true, "pool": 9, "seed": 4})),
            &GRASP_OPTIONS,
            &l,
        )
        .unwrap();
        assert_eq!((o.n, o.top, o.verify, o.pool, o.seed, o.mass), (50, 3, true, 9, 4, None));
        assert_eq!(o.close, 10, "the 10 best closed onto the completion unless asked otherwise");
        let raw = apply_options(&base, &map(serde_json::json!({"close": 0})), &GRASP_OPTIONS, &l).unwrap();
        assert_eq!(raw.close, 0);
        let bad = apply_options(&base, &map(serde_json::json!({"close": true})), &GRASP_OPTIONS, &l);
        let e = bad.unwrap_err();
        assert!(e.code == Code::BadOptions && e.message.contains("option close = true"), "{}", e.message);
        let o = apply_options(&base, &map(serde_json::json!({"mass": 0.25})), &GRASP_OPTIONS, &l).unwrap();
        assert_eq!(o.mass, Some(0.25));
        // Carving per request: on with a margin, off with false, the server's default otherwise.
        assert_eq!(base.carve_margin, None);
        for route in [&GRASP_OPTIONS[..], &COMPLETE_OPTIONS[..]] {
            let on =
                apply_options(&base, &map(serde_json::json!({"carve_margin": 0.004})), route, &l).unwrap();
            assert_eq!(on.carve_margin, Some(0.004));
            let off =
                apply_options(&on, &map(serde_json::json!({"carve_margin": false})), route, &l).unwrap();
            assert_eq!(off.carve_margin, None);
            let kept =
                apply_options(&on, &map(serde_json::json!({"carve_margin": null})), route, &l).unwrap();
            assert_eq!(kept.carve_margin, Some(0.004));
        }
        let e = apply_options(&base, &map(serde_json::json!({"tops": 3, "colour": 1})), &GRASP_OPTIONS, &l)
            .unwrap_err();
        assert_eq!(e.code, Code::BadOptions);
        assert!(
            e.message.contains("\"colour\"")
                && e.message.contains("\"tops\"")
                && e.message.contains("did you mean \"top\""),
            "{}",
            e.message
        );
        for bad in [
            serde_json::json!({"n": 0}),
            serde_json::json!({"n": -3}),
            serde_json::json!({"n": 1.5}),
            serde_json::json!({"top": "3"}),
            serde_json::json!({"verify": 1}),
            serde_json::json!({"n": 10_000_000}),
            serde_json::json!({"mass": 0}),
            serde_json::json!({"mass": -1.0}),
            serde_json::json!({"mass": "heavy"}),
            serde_json::json!({"carve_margin": -0.001}),
            serde_json::json!({"carve_margin": 2.0}),
            serde_json::json!({"carve_margin": true}),
            serde_json::json!({"carve_margin": "2mm"}),
        ] {
            let e = apply_options(&base, &map(bad.clone()), &GRASP_OPTIONS, &l).unwrap_err();
            assert_eq!(e.code, Code::BadOptions, "{bad}");
        }
        let e = apply_options(&base, &map(serde_json::json!({"n": 5})), &COMPLETE_OPTIONS, &l).unwrap_err();
        assert!(e.message.contains("options here: seed, carve_margin"), "{}", e.message);
    }

    #[test]
    fn suggestions_only_for_near_names() {
        assert_eq!(suggest("cemera", &PARTS), " (did you mean \"camera\"?)");
        assert_eq!(suggest("image", &PARTS), "");
    }
}
