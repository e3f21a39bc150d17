//! `shapegrasp serve` as a process: a public address without a token is refused before the
//! models load; the server started on a free port answers, and SIGTERM lets the request in
//! flight finish and exits 0.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Command, Stdio};
use std::time::Duration;

fn shapegrasp() -> Command {
    Command::new(env!("CARGO_BIN_EXE_shapegrasp"))
}

#[test]
fn a_public_address_needs_a_token_file() {
    let o = shapegrasp().args(["serve", "--addr", "0.0.0.0:0"]).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a loopback address") && err.contains("--token-file"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("token");
    std::fs::write(&empty, "\n").unwrap();
    let o = shapegrasp().args(["serve", "--addr", "0.0.0.0:0", "--token-file"]).arg(&empty).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("is empty"));
}

fn request(addr: &str, head: &str) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    s.write_all(head.as_bytes()).unwrap();
    s
}

fn status_of(s: &mut TcpStream) -> String {
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    text.lines().next().unwrap_or("").to_string()
}

#[test]
fn sigterm_finishes_the_request_in_flight_and_exits_cleanly() {
    let mut child = shapegrasp()
        .args(["-q", "serve", "--addr", "127.0.0.1:0", "--n", "100", "--top", "3", "--resolution", "32"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr = line.trim().rsplit("http://").next().unwrap().to_string();
    assert!(line.contains("listening on http://127.0.0.1:"), "{line}");
    let mut h = request(&addr, "GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
    assert_eq!(status_of(&mut h), "HTTP/1.1 200 OK");
    // A grasp request in flight when SIGTERM arrives is answered.
    let scene = shapegrasp::demo::scene("mug", 0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    scene.depth.save_png(&dir.path().join("d.png"), scene.camera.depth_scale).unwrap();
    let png = std::fs::read(dir.path().join("d.png")).unwrap();
    let cam = scene.camera.to_json().to_string();
    let mut body = Vec::new();
    body.extend_from_slice(b"--b0\r\nContent-Disposition: form-data; name=\"depth\"\r\n\r\n");
    body.extend_from_slice(&png);
    body.extend_from_slice(b"\r\n--b0\r\nContent-Disposition: form-data; name=\"camera\"\r\n\r\n");
    body.extend_from_slice(cam.as_bytes());
    body.extend_from_slice(b"\r\n--b0--\r\n");
    let mut g = request(
        &addr,
        &format!(
            "POST /v1/grasp HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: multipart/form-data; boundary=b0\r\nContent-Length: {}\r\n\r\n",
            body.len()
        ),
    );
    g.write_all(&body).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let term = Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap();
    assert!(term.success());
    assert_eq!(status_of(&mut g), "HTTP/1.1 200 OK");
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    // New connections are refused once it has stopped.
    assert!(TcpStream::connect(&addr).is_err());
}
