//! Property tests (proptest) of the camera and depth readers and of depth -> cloud on random
//! and degenerate input (empty, NaN, huge, misspelt). No input may panic; errors name the
//! file; accepted input meets the documented checks. Fixed seed and small case counts keep the
//! run bounded (about a second each in release) and reproducible.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use serde_json::{Map, Value};
use shapegrasp_geometry::math::Mat4;
use shapegrasp_sensor::camera::{CAMERA_KEYS, MAX_PIXELS, VIEW_RECORD_KEYS};
use shapegrasp_sensor::cloud::backproject;
use shapegrasp_sensor::{Camera, DepthImage};

fn config(cases: u32) -> Config {
    // SHAPEGRASP_FUZZ_SCALE=K multiplies every case count (the long run outside CI in
    // docs/RESULTS.md); CI runs the counts as written.
    let scale =
        std::env::var("SHAPEGRASP_FUZZ_SCALE").ok().and_then(|v| v.parse::<u32>().ok()).unwrap_or(1).max(1);
    Config {
        cases: cases.saturating_mul(scale),
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(19),
        ..Config::default()
    }
}

/// A JSON value of the kinds a camera file could hold, degenerate ones included.
fn value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        (-5i64..100_000).prop_map(Value::from),
        prop_oneof![-1e3f64..1e3, Just(0.0), Just(1e300), Just(-1e-300)].prop_map(Value::from),
        "[a-z]{0,4}".prop_map(Value::String),
    ];
    leaf.prop_recursive(2, 20, 16, |inner| prop::collection::vec(inner, 0..17).prop_map(Value::Array))
}

/// A key: a known one, a misspelling of one, or random.
fn key() -> impl Strategy<Value = String> {
    let known: Vec<&'static str> = CAMERA_KEYS.iter().chain(&VIEW_RECORD_KEYS).copied().collect();
    prop_oneof![
        4 => prop::sample::select(known.clone()).prop_map(String::from),
        1 => (prop::sample::select(known), any::<prop::sample::Index>())
            .prop_map(|(k, i)| { let mut s = k.to_string(); s.remove(i.index(s.len())); s }),
        1 => "[a-zA-Z_]{1,12}",
    ]
}

proptest! {
    #![proptest_config(config(600))]

    /// Random camera objects: a camera meeting the checks (sizes, focal lengths, depth range,
    /// pixel limit) or an error naming the file; any unknown key is refused.
    #[test]
    fn camera_json_never_panics_and_refuses_unknown_keys(
        base in any::<bool>(),
        fields in prop::collection::vec((key(), value()), 0..10),
    ) {
        let mut map = Map::new();
        if base {
            for (k, v) in [("width", 64), ("height", 48), ("fx", 50), ("fy", 50), ("cx", 32), ("cy", 24)] {
                map.insert(k.into(), v.into());
            }
        }
        for (k, v) in &fields {
            map.insert(k.clone(), v.clone());
        }
        let unknown = map.keys().any(|k| !CAMERA_KEYS.contains(&k.as_str()) && !VIEW_RECORD_KEYS.contains(&k.as_str()));
        let text = Value::Object(map).to_string();
        match Camera::from_json_str(&text, Path::new("c.json")) {
            Ok(c) => {
                prop_assert!(!unknown, "{text}");
                prop_assert!(c.width >= 1 && c.height >= 1);
                prop_assert!(c.width as u64 * c.height as u64 <= MAX_PIXELS);
                let numbers = [c.fx, c.fy, c.cx, c.cy, c.depth_scale, c.min_depth, c.max_depth];
                prop_assert!(numbers.iter().all(|x| x.is_finite()), "{text}");
                prop_assert!(c.fx > 0.0 && c.fy > 0.0 && c.depth_scale > 0.0);
                prop_assert!(c.min_depth >= 0.0 && c.max_depth > c.min_depth);
                prop_assert!(c.world_from_camera.is_finite());
                // What it writes, it reads back the same.
                let back = Camera::from_json_str(&c.to_json().to_string(), Path::new("c.json")).unwrap();
                prop_assert_eq!(back, c);
            }
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with("c.json: "), "{msg}");
                if unknown {
                    prop_assert!(msg.contains("unknown camera key `"), "{text}: {msg}");
                }
            }
        }
    }

}

proptest! {
    // Fewer cases: each writes and decodes a PNG file (about 6 ms a case).
    #![proptest_config(config(200))]

    /// A written 16-bit depth PNG with random edits and cuts: an image whose size matches its
    /// data, or an error naming the file.
    #[test]
    fn depth_png_reader_survives_edited_files(
        w in 1u32..12,
        h in 1u32..12,
        edits in prop::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        keep in prop_oneof![Just(usize::MAX), 0usize..600],
    ) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("d.png");
        let values: Vec<f32> = (0..w * h).map(|i| 0.5 + i as f32 * 1e-3).collect();
        DepthImage::from_values(w, h, values, "t").unwrap().save_png(&path, 0.001).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        for (i, b) in &edits {
            let n = bytes.len();
            bytes[i % n] = *b;
        }
        bytes.truncate(keep);
        std::fs::write(&path, &bytes).unwrap();
        match DepthImage::load(&path, 0.001) {
            Ok(d) => {
                prop_assert_eq!(d.data.len(), d.width as usize * d.height as usize);
                prop_assert!(d.data.iter().all(|z| z.is_finite() && *z >= 0.0));
            }
            Err(e) => prop_assert!(e.to_string().starts_with(&path.display().to_string()), "{e}"),
        }
    }
}

/// A depth value: plain, zero, NaN, infinite, negative or huge.
fn depth() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => 0.1f32..12.0,
        1 => Just(0.0),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(-1.0),
        1 => Just(1e30),
        1 => Just(65.535),
    ]
}

proptest! {
    #![proptest_config(config(300))]

    /// Depth -> cloud on images of degenerate values and a random depth range: exactly the
    /// readings within the range become points, at their depth; none in range is an error.
    #[test]
    fn backprojection_keeps_exactly_the_readings_in_range(
        values in prop::collection::vec(depth(), 12),
        range in prop_oneof![Just((0.0f32, 10.0f32)), (0.0f32..2.0, 2.0f32..8.0)],
    ) {
        let base = Camera::kinect_v1(Mat4::IDENTITY);
        let cam = Camera { width: 4, height: 3, cx: 1.5, cy: 1.0, min_depth: range.0, max_depth: range.1, ..base };
        let img = DepthImage::from_values(4, 3, values.clone(), "t").unwrap();
        let kept: Vec<f32> = img.data.iter().copied().filter(|&z| z > 0.0 && z >= range.0 && z <= range.1).collect();
        match backproject(&img, &cam, "d.png") {
            Ok(c) => {
                prop_assert_eq!(c.len(), kept.len());
                for (p, z) in c.points.iter().zip(&kept) {
                    prop_assert!(p.is_finite());
                    prop_assert_eq!(p.z, *z);
                }
            }
            Err(e) => {
                prop_assert!(kept.is_empty());
                prop_assert!(e.to_string().starts_with("d.png: depth image has no"), "{e}");
            }
        }
    }
}
