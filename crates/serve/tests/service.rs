//! The service end to end: servers on ephemeral loopback ports with the shipped models, every
//! route, every bad input of issue 17, a full queue, authentication, the body limits, a client
//! that hangs up mid-request and 1,000 malformed requests; after each, the server still answers.

mod common;

use std::io::Write;
use std::net::TcpStream;
use std::sync::LazyLock;
use std::time::{Duration, Instant};

use base64::Engine;
use common::*;
use shapegrasp::planner::format::GraspFile;
use shapegrasp::sensor::DepthImage;
use shapegrasp_serve::{Limits, ServeOptions};

/// The shared server: default limits, queue 16, one worker.
static MAIN: LazyLock<TestServer> = LazyLock::new(|| start(ServeOptions::default(), small_pipeline()));

/// One worker, a queue of 1, a 2 MB body limit, a token.
const TOKEN: &str = "s3cret-token";
static SMALL: LazyLock<TestServer> = LazyLock::new(|| {
    let o = ServeOptions {
        token: Some(TOKEN.into()),
        queue: 1,
        workers: 1,
        limits: Limits { max_body_bytes: 2 << 20, ..Limits::default() },
        ..ServeOptions::default()
    };
    start(o, small_pipeline())
});

fn post(server: &TestServer, path: &str, (ctype, body): (String, Vec<u8>)) -> RawResponse {
    post_with(server, path, (ctype, body), None)
}

fn post_with(
    server: &TestServer,
    path: &str,
    (ctype, body): (String, Vec<u8>),
    token: Option<&str>,
) -> RawResponse {
    let auth = token.map(|t| format!("Bearer {t}"));
    let mut h = Vec::new();
    if !ctype.is_empty() {
        h.push(("content-type", ctype.as_str()));
    }
    if let Some(a) = &auth {
        h.push(("authorization", a.as_str()));
    }
    send(server.addr, "POST", path, &h, &body)
}

fn get(server: &TestServer, path: &str, token: Option<&str>) -> RawResponse {
    let auth = token.map(|t| format!("Bearer {t}"));
    let h: Vec<(&str, &str)> = auth.iter().map(|a| ("authorization", a.as_str())).collect();
    send(server.addr, "GET", path, &h, b"")
}

/// The error code and message of an error answer, checking the body's shape.
fn error_of(r: RawResponse) -> (u16, String, String) {
    let status = r.status;
    assert!(r.header("x-request-id").is_some());
    let v = r.json();
    let e = &v["error"];
    (status, e["code"].as_str().unwrap().to_string(), e["message"].as_str().unwrap().to_string())
}

/// The answer is a grasp file for the demo scene: `top` grasps near the object, best first,
/// with the execution plan and the timings.
fn check_grasps(bytes: &[u8], top: usize) -> GraspFile {
    let g: GraspFile = serde_json::from_slice(bytes).expect("the answer is a grasp file");
    g.validate("answer").unwrap();
    assert_eq!(g.hand, "dlr_hand2");
    assert_eq!(g.grasps.len(), top);
    // The palm frame's origin sits behind the fingers (the DLR hand reaches ~0.1 m past it),
    // so a grasp's position is up to about 0.2 m from the object's centre, never far off.
    let c = SCENE.truth.aabb().unwrap().center();
    let mut sum = 0.0;
    for r in &g.grasps {
        let d = (shapegrasp::geometry::math::Vec3::from_array(r.position) - c).length();
        assert!(d < 0.25, "grasp {:?} is {d} m from the object centre", r.position);
        assert!(r.pregrasp.is_some() && r.approach.is_some(), "execution plan");
        sum += d;
    }
    assert!(sum / (top as f32) < 0.2, "mean distance {} m", sum / top as f32);
    assert!(g.grasps.windows(2).all(|w| w[0].quality >= w[1].quality));
    let t = g.timings.as_ref().expect("timings");
    for k in ["cloud_s", "encode_s", "mesh_s", "grid_s", "grasp_network_s", "depth_to_grasps_s"] {
        assert!(t[k] > 0.0, "{k}");
    }
    assert!(!t.contains_key("model_load_s"));
    g
}

fn assert_healthy(server: &TestServer) {
    let r = raw_get(server.addr, "/healthz");
    assert_eq!(r.status, 200);
    let r = post(server, "/v1/grasp", scene_request(Some(r#"{"top": 2}"#)));
    assert_eq!(r.status, 200);
    check_grasps(&r.body, 2);
}

#[test]
fn grasp_from_a_multipart_png() {
    let r = post(&MAIN, "/v1/grasp", scene_request(None));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/json"));
    assert!(!r.header("x-request-id").unwrap().is_empty());
    check_grasps(&r.body, 5);
}

#[test]
fn grasp_from_json_base64_png_npy_and_uint16_npy_agree() {
    let b64 = |b: &[u8]| base64::engine::general_purpose::STANDARD.encode(b);
    let cam = SCENE.camera.to_json();
    let scale = SCENE.camera.depth_scale;
    let u16s: Vec<u16> = SCENE.depth.data.iter().map(|&d| (d / scale).round() as u16).collect();
    let u16_npy = npy_of(&[SCENE.depth.height as usize, SCENE.depth.width as usize], &u16s);
    let mut answers = Vec::new();
    for depth in [SCENE_PNG.clone(), u16_npy, npy_bytes(&SCENE.depth)] {
        let body = serde_json::json!({"depth_base64": b64(&depth), "camera": cam, "options": {"n": 100, "top": 3, "seed": 1}});
        let r = post(&MAIN, "/v1/grasp", ("application/json".into(), body.to_string().into_bytes()));
        assert_eq!(r.status, 200);
        answers.push(check_grasps(&r.body, 3));
    }
    // PNG and uint16 .npy hold the same integers: the same grasps.
    assert_eq!(answers[0].grasps, answers[1].grasps);
}

#[test]
fn complete_answers_a_ply_mesh() {
    let r = post(&MAIN, "/v1/complete", scene_request(Some(r#"{"seed": 0}"#)));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("application/x-ply"));
    let faces: usize = r.header("x-mesh-faces").unwrap().parse().unwrap();
    let timings: serde_json::Value = serde_json::from_str(r.header("x-timings").unwrap()).unwrap();
    assert!(timings["mesh_s"].as_f64().unwrap() > 0.0);
    let bytes = r.body.clone();
    let (mesh, _) = shapegrasp::geometry::io::mesh_from_bytes(
        &bytes,
        shapegrasp::geometry::io::MeshFormat::Ply,
        std::path::Path::new("answer.ply"),
    )
    .unwrap();
    assert!(!mesh.faces.is_empty());
    assert!(mesh.faces.len() <= faces, "cleaning on load only removes faces");
    // The completed mug is about where the mug is.
    let (got, truth) = (mesh.aabb().unwrap().center(), SCENE.truth.aabb().unwrap().center());
    assert!((got - truth).length() < 0.05, "{got} vs {truth}");
    // Carving per request (the server does not carve by default): the seen free space goes,
    // so the carved mesh is a different, no larger one; `false` is the server's default.
    let carved = post(&MAIN, "/v1/complete", scene_request(Some(r#"{"seed": 0, "carve_margin": 0.002}"#)));
    assert_eq!(carved.status, 200);
    let carved_faces: usize = carved.header("x-mesh-faces").unwrap().parse().unwrap();
    assert_ne!(carved.body, r.body);
    assert!(carved_faces <= faces + faces / 20, "{carved_faces} vs {faces}");
    let off = post(&MAIN, "/v1/complete", scene_request(Some(r#"{"seed": 0, "carve_margin": false}"#)));
    assert_eq!(off.body, r.body);
    let (s, code, msg) =
        error_of(post(&MAIN, "/v1/complete", scene_request(Some(r#"{"carve_margin": -1}"#))));
    assert_eq!((s, code.as_str()), (400, "bad_options"), "{msg}");
    assert!(msg.contains("carve_margin"), "{msg}");
    // Options of /v1/grasp are not options of /v1/complete.
    let (s, code, msg) = error_of(post(&MAIN, "/v1/complete", scene_request(Some(r#"{"n": 5}"#))));
    assert_eq!((s, code.as_str()), (400, "bad_options"), "{msg}");

    // The same completion as a glTF scene: the cloud and the mesh, as many points and vertices
    // as the headers say.
    let r = post(&MAIN, "/v1/complete", scene_request(Some(r#"{"seed": 0, "format": "glb"}"#)));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("model/gltf-binary"));
    let doc = gltf::Gltf::from_slice(&r.body).unwrap();
    let count = |name: &str| {
        let node = doc.nodes().find(|n| n.name() == Some(name)).unwrap();
        node.mesh().unwrap().primitives().next().unwrap().get(&gltf::Semantic::Positions).unwrap().count()
    };
    let header = |k: &str| r.header(k).unwrap().parse::<usize>().unwrap();
    assert_eq!(count("cloud"), header("x-cloud-points"));
    assert_eq!(count("completion"), header("x-mesh-vertices"));
    let (s, code, msg) = error_of(post(&MAIN, "/v1/complete", scene_request(Some(r#"{"format": "obj"}"#))));
    assert_eq!((s, code.as_str()), (400, "bad_options"), "{msg}");
    assert!(msg.contains("format"), "{msg}");
}

#[test]
fn info_lists_the_hand_joints_and_model_checksums() {
    let r = raw_get(MAIN.addr, "/v1/info");
    assert_eq!(r.status, 200);
    let v: serde_json::Value = serde_json::from_slice(&r.body).unwrap();
    assert_eq!(v["hand"]["name"], "dlr_hand2");
    let hand = shapegrasp::assets::load_hand(None).unwrap();
    let joints: Vec<String> = hand.joint_map(&hand.pregrasp).into_keys().collect();
    assert_eq!(v["hand"]["joints"], serde_json::json!(joints));
    assert_eq!(v["hand"]["actuated_joints"].as_array().unwrap().len(), hand.dofs.len());
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
    let models = v["models"].as_array().unwrap();
    assert_eq!(models.len(), 2);
    for m in models {
        let name = m["name"].as_str().unwrap();
        let meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(root.join(name).join("meta.json")).unwrap()).unwrap();
        for (f, sha) in meta["sha256"].as_object().unwrap() {
            assert_eq!(&m["sha256"][f], sha, "{name}/{f}");
        }
    }
    assert_eq!(v["version"], env!("CARGO_PKG_VERSION"));
}

/// The value of the sample `line_start` (a metric with its labels) in a text exposition.
fn sample(text: &str, line_start: &str) -> f64 {
    text.lines()
        .find(|l| l.starts_with(line_start))
        .and_then(|l| l.rsplit(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0)
}

#[test]
fn metrics_count_requests_and_stages() {
    let before = String::from_utf8(raw_get(MAIN.addr, "/metrics").body).unwrap();
    let r = post(&MAIN, "/v1/grasp", scene_request(Some(r#"{"top": 1}"#)));
    assert_eq!(r.status, 200);
    let _ = raw_get(MAIN.addr, "/healthz");
    let after = String::from_utf8(raw_get(MAIN.addr, "/metrics").body).unwrap();
    let ok = r#"shapegrasp_requests_total{route="/v1/grasp",status="200"}"#;
    assert!(sample(&after, ok) >= sample(&before, ok) + 1.0, "{after}");
    let health = r#"shapegrasp_requests_total{route="/healthz",status="200"}"#;
    assert!(sample(&after, health) >= sample(&before, health) + 1.0);
    let stage = r#"shapegrasp_stage_duration_seconds_count{stage="grasp_network_s"}"#;
    assert!(sample(&after, stage) >= sample(&before, stage) + 1.0, "{after}");
    for name in [
        "shapegrasp_queue_depth",
        "shapegrasp_in_flight",
        "shapegrasp_jobs_running",
        "shapegrasp_request_duration_seconds_bucket",
    ] {
        assert!(after.contains(name), "{name}");
    }
}

#[test]
fn every_bad_input_is_a_4xx_naming_the_problem() {
    let cam = camera_json(&SCENE.camera);
    let (w, h) = (SCENE.depth.width as usize, SCENE.depth.height as usize);
    let mut corrupt = SCENE_PNG.clone();
    corrupt.truncate(corrupt.len() / 2);
    let nan = npy_of(&[h, w], &vec![f32::NAN; w * h]);
    let zero = png_bytes(&DepthImage::empty(w as u32, h as u32), &SCENE.camera);
    let small = png_bytes(&DepthImage::empty(64, 48), &SCENE.camera);
    let rgb_npy = npy_of(&[h, w, 3], &vec![1.0f32; w * h * 3]);
    // The table alone, no object on it.
    let table = {
        use shapegrasp::sensor::render::{RenderOptions, Scene, render};
        render(&Scene::new().with_table(0.0), &SCENE.camera, &RenderOptions::default()).depth
    };
    let table = png_bytes(&table, &SCENE.camera);
    let mp = |parts: &[(&str, &[u8])]| multipart_body(parts);
    // (what, (content type, body), status, error code, a word the message names)
    type Case<'a> = (&'a str, (String, Vec<u8>), u16, &'a str, &'a str);
    let cases: Vec<Case> = vec![
        ("text/plain body", ("text/plain".into(), b"hello".to_vec()), 415, "bad_content_type", "text/plain"),
        ("no content type", (String::new(), b"hello".to_vec()), 415, "bad_content_type", "Content-Type"),
        ("missing depth", mp(&[("camera", cam.as_bytes())]), 400, "missing_part", "depth"),
        ("missing camera", mp(&[("depth", &SCENE_PNG)]), 400, "missing_part", "camera"),
        (
            "unknown part",
            mp(&[("depth", &SCENE_PNG), ("camera", cam.as_bytes()), ("cemera", b"{}")]),
            400,
            "bad_request",
            "did you mean \"camera\"",
        ),
        ("corrupt PNG", mp(&[("depth", &corrupt), ("camera", cam.as_bytes())]), 400, "bad_depth", "PNG"),
        (
            "not an image",
            mp(&[("depth", b"GIF89a...."), ("camera", cam.as_bytes())]),
            400,
            "bad_depth",
            "magic bytes",
        ),
        ("NaN depth in npy", mp(&[("depth", &nan), ("camera", cam.as_bytes())]), 400, "bad_depth", "NaN"),
        ("3-D npy", mp(&[("depth", &rgb_npy), ("camera", cam.as_bytes())]), 400, "bad_depth", "shape"),
        (
            "depth size differs from the camera",
            mp(&[("depth", &small), ("camera", cam.as_bytes())]),
            400,
            "bad_depth",
            "64x48",
        ),
        (
            "malformed camera JSON",
            mp(&[("depth", &SCENE_PNG), ("camera", b"{\"width\": 640,")]),
            400,
            "bad_camera",
            "JSON",
        ),
        (
            "camera with a bad field",
            mp(&[
                ("depth", &SCENE_PNG),
                (
                    "camera",
                    br#"{"width": 640, "height": 480, "fx": -1, "fy": 525, "cx": 319.5, "cy": 239.5}"#,
                ),
            ]),
            400,
            "bad_camera",
            "fx",
        ),
        (
            "unknown option key",
            mp(&[
                ("depth", &SCENE_PNG),
                ("camera", cam.as_bytes()),
                ("options", br#"{"n": 10, "colour": "red", "tops": 1}"#),
            ]),
            400,
            "bad_options",
            "\"colour\", \"tops\"",
        ),
        (
            "option out of range",
            mp(&[("depth", &SCENE_PNG), ("camera", cam.as_bytes()), ("options", br#"{"n": 0}"#)]),
            400,
            "bad_options",
            "option n",
        ),
        (
            "option of the wrong type",
            mp(&[("depth", &SCENE_PNG), ("camera", cam.as_bytes()), ("options", br#"{"verify": "yes"}"#)]),
            400,
            "bad_options",
            "verify",
        ),
        (
            "options not JSON",
            mp(&[("depth", &SCENE_PNG), ("camera", cam.as_bytes()), ("options", b"n=3")]),
            400,
            "bad_options",
            "JSON",
        ),
        (
            "all-zero depth image",
            mp(&[("depth", &zero), ("camera", cam.as_bytes())]),
            422,
            "no_object",
            "nothing is in view",
        ),
        (
            "only the table in view",
            mp(&[("depth", &table), ("camera", cam.as_bytes())]),
            422,
            "no_object",
            "depth",
        ),
        (
            "JSON body not JSON",
            ("application/json".into(), b"{\"depth_base64\":".to_vec()),
            400,
            "bad_request",
            "JSON",
        ),
        (
            "JSON body without camera",
            ("application/json".into(), br#"{"depth_base64": "AAAA"}"#.to_vec()),
            400,
            "missing_part",
            "camera",
        ),
        (
            "JSON body with bad base64",
            (
                "application/json".into(),
                format!(r#"{{"depth_base64": "%%%", "camera": {cam}}}"#).into_bytes(),
            ),
            400,
            "bad_depth",
            "base64",
        ),
        (
            "JSON body with an unknown key",
            ("application/json".into(), format!(r#"{{"depth": "AAAA", "camera": {cam}}}"#).into_bytes()),
            400,
            "bad_request",
            "\"depth\"",
        ),
        (
            "broken multipart",
            ("multipart/form-data; boundary=zzz".into(), b"--zzz\r\nnonsense".to_vec()),
            400,
            "bad_request",
            "multipart",
        ),
    ];
    for (what, body, status, code, needle) in cases {
        let (s, c, m) = error_of(post(&MAIN, "/v1/grasp", body));
        assert_eq!((s, c.as_str()), (status, code), "{what}: {m}");
        assert!(m.contains(needle), "{what}: {m:?} should name {needle:?}");
    }
    let (s, c, _) = error_of(get(&MAIN, "/v1/grasp", None));
    assert_eq!((s, c.as_str()), (405, "method_not_allowed"));
    let (s, c, _) = error_of(get(&MAIN, "/v2/nothing", None));
    assert_eq!((s, c.as_str()), (404, "not_found"));
    assert_healthy(&MAIN);
}

#[test]
fn a_full_queue_answers_503_with_retry_after() {
    let results: Vec<(u16, Option<String>, String)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..6)
            .map(|_| {
                s.spawn(|| {
                    let r = post_with(&SMALL, "/v1/grasp", scene_request(None), Some(TOKEN));
                    let retry = r.header("retry-after").map(str::to_string);
                    (r.status, retry, String::from_utf8_lossy(&r.body).to_string())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let ok = results.iter().filter(|r| r.0 == 200).count();
    let busy: Vec<_> = results.iter().filter(|r| r.0 == 503).collect();
    assert!(ok >= 1 && !busy.is_empty(), "{results:?}");
    assert_eq!(ok + busy.len(), results.len(), "{results:?}");
    for (_, retry, body) in busy {
        assert_eq!(retry.as_deref(), Some("1"));
        assert!(body.contains("\"code\":\"busy\""), "{body}");
    }
}

#[test]
fn a_token_is_required_everywhere_but_healthz() {
    assert_eq!(raw_get(SMALL.addr, "/healthz").status, 200);
    for path in ["/v1/info", "/metrics"] {
        let (s, c, _) = error_of(get(&SMALL, path, None));
        assert_eq!((s, c.as_str()), (401, "unauthorized"), "{path}");
        let r = get(&SMALL, path, Some("s3cret-tokeN"));
        assert_eq!(r.status, 401);
        assert_eq!(r.header("www-authenticate"), Some("Bearer"));
        let r = get(&SMALL, path, Some(TOKEN));
        assert_eq!(r.status, 200, "{path}");
    }
    assert_eq!(error_of(post(&SMALL, "/v1/grasp", scene_request(None))).1, "unauthorized");
}

#[test]
fn bodies_over_the_limit_are_refused_early() {
    // A declared length over the limit: answered before the body is read.
    let big = vec![b'x'; 3 << 20];
    let (s, c, m) = error_of(post_with(&SMALL, "/v1/grasp", ("application/json".into(), big), Some(TOKEN)));
    assert_eq!((s, c.as_str()), (413, "too_large"), "{m}");
    // 1 GB declared: refused from the header, after a few MB at most.
    let mut sock = TcpStream::connect(SMALL.addr).unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    write!(
        sock,
        "POST /v1/grasp HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        1u64 << 30
    )
    .unwrap();
    let _ = sock.write_all(&vec![b' '; 1 << 20]);
    let r = read_response(&mut sock).unwrap();
    assert_eq!(r.status, 413);
    assert!(String::from_utf8_lossy(&r.body).contains("too_large"));
    // 1 GB streamed without a length (chunked): cut at the limit while streaming.
    for ctype in ["application/json", "multipart/form-data; boundary=XbOuNdArYx"] {
        let mut sock = TcpStream::connect(SMALL.addr).unwrap();
        sock.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        write!(
            sock,
            "POST /v1/grasp HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: {ctype}\r\nTransfer-Encoding: chunked\r\n\r\n"
        )
        .unwrap();
        let mut writer = sock.try_clone().unwrap();
        let sent = std::thread::spawn(move || {
            let chunk = vec![b'a'; 1 << 16];
            let mut sent = 0u64;
            let framed = [format!("{:x}\r\n", chunk.len()).into_bytes(), chunk, b"\r\n".to_vec()].concat();
            if ctype.starts_with("multipart") {
                let head = b"--XbOuNdArYx\r\nContent-Disposition: form-data; name=\"depth\"\r\n\r\n";
                let _ = writer.write_all(
                    &[format!("{:x}\r\n", head.len()).into_bytes(), head.to_vec(), b"\r\n".to_vec()].concat(),
                );
            }
            while sent < 1 << 30 {
                if writer.write_all(&framed).is_err() {
                    break;
                }
                sent += 1 << 16;
            }
            sent
        });
        let r = read_response(&mut sock).unwrap();
        assert_eq!(r.status, 413, "{ctype}: {}", String::from_utf8_lossy(&r.body));
        assert!(String::from_utf8_lossy(&r.body).contains("too_large"));
        drop(sock);
        let sent = sent.join().unwrap();
        assert!(sent < 256 << 20, "{ctype}: the client could send {sent} bytes");
    }
    assert_eq!(get(&SMALL, "/healthz", None).status, 200);
}

#[test]
fn a_client_hanging_up_mid_request_leaves_the_server_healthy() {
    let (ctype, body) = scene_request(None);
    for cut in [body.len() / 2, body.len()] {
        let mut sock = TcpStream::connect(MAIN.addr).unwrap();
        write!(
            sock,
            "POST /v1/grasp HTTP/1.1\r\nHost: x\r\nContent-Type: {ctype}\r\nContent-Length: {}\r\n\r\n",
            body.len()
        )
        .unwrap();
        sock.write_all(&body[..cut]).unwrap();
        // Gone before the answer (half-way through the body, or while the pipeline runs).
        drop(sock);
    }
    assert_healthy(&MAIN);
}

#[test]
fn a_thousand_malformed_requests_leave_the_server_healthy() {
    let cam = camera_json(&SCENE.camera);
    let mut corrupt = SCENE_PNG.clone();
    corrupt[40] ^= 0xff;
    corrupt.truncate(2000);
    let bodies: Vec<(String, Vec<u8>)> = vec![
        ("text/plain".into(), b"x".to_vec()),
        ("application/json".into(), b"[1,2".to_vec()),
        multipart_body(&[("depth", &corrupt), ("camera", cam.as_bytes())]),
        multipart_body(&[("depth", &SCENE_PNG[..64]), ("camera", b"{}")]),
        multipart_body(&[("depth", b"\x93NUMPY\x01\x00\xff\xff"), ("camera", cam.as_bytes())]),
        ("multipart/form-data; boundary=q".into(), b"--q\r\n\r\n\r\n--q--".to_vec()),
    ];
    let t = Instant::now();
    let mut statuses = std::collections::BTreeMap::<u16, usize>::new();
    for i in 0..1000 {
        let (ctype, body) = &bodies[i % bodies.len()];
        let r = post(&MAIN, "/v1/grasp", (ctype.clone(), body.clone()));
        *statuses.entry(r.status).or_default() += 1;
    }
    assert!(statuses.keys().all(|s| (400..500).contains(s)), "{statuses:?}");
    assert_eq!(statuses.values().sum::<usize>(), 1000);
    eprintln!("1000 malformed requests in {:.2} s: {statuses:?}", t.elapsed().as_secs_f64());
    assert_healthy(&MAIN);
}
