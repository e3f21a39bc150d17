//! Shared by the service tests and the load benchmark: a server on an ephemeral loopback port
//! (in this process, with the shipped models), the demo scene as request bodies, and a raw HTTP
//! exchange for what a well-behaved client library will not send.
#![allow(dead_code)] // each test binary uses part of it

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::LazyLock;
use std::time::Duration;

use shapegrasp::demo::Scene;
use shapegrasp::sensor::{Camera, DepthImage};
use shapegrasp::{GraspPipeline, PipelineOptions};
use shapegrasp_serve::{ServeOptions, Server};

/// A running server; stopped (gracefully) when dropped.
pub struct TestServer {
    /// Where it listens.
    pub addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl TestServer {
    /// `http://addr{path}`.
    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }
}

impl Drop for TestServer {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The pipeline settings of the tests: small, so that a request takes a fraction of a second.
pub fn small_pipeline() -> PipelineOptions {
    PipelineOptions { n: 100, top: 5, resolution: 32, ..PipelineOptions::default() }
}

/// Starts a server with `options` (its address replaced by 127.0.0.1:0) over `pipeline`.
pub fn start(options: ServeOptions, pipeline: PipelineOptions) -> TestServer {
    let pipeline = GraspPipeline::new(pipeline).expect("the shipped models load");
    let options = ServeOptions { addr: SocketAddr::from(([127, 0, 0, 1], 0)), ..options };
    let (addr_tx, addr_rx) = std::sync::mpsc::channel();
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
        rt.block_on(async move {
            let server = Server::bind(options, pipeline).await.expect("binds");
            addr_tx.send(server.local_addr().unwrap()).unwrap();
            server
                .run_until(async {
                    let _ = stop_rx.await;
                })
                .await
                .unwrap();
        });
    });
    let addr = addr_rx.recv_timeout(Duration::from_secs(120)).expect("the server starts");
    TestServer { addr, stop: Some(stop_tx), thread: Some(thread) }
}

/// The demo scene (a mug on a table, simulated Kinect view).
pub static SCENE: LazyLock<Scene> = LazyLock::new(|| shapegrasp::demo::scene("mug", 0).unwrap());

/// A depth image as a 16-bit PNG at the camera's depth scale, through the project's writer.
pub fn png_bytes(depth: &DepthImage, camera: &Camera) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("depth.png");
    depth.save_png(&p, camera.depth_scale).unwrap();
    std::fs::read(&p).unwrap()
}

/// A depth image as a float32 .npy (metres), through the project's writer.
pub fn npy_bytes(depth: &DepthImage) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("depth.npy");
    depth.save_npy(&p).unwrap();
    std::fs::read(&p).unwrap()
}

/// Any array as .npy bytes.
pub fn npy_of<T: shapegrasp::geometry::io::npy::Element>(shape: &[usize], data: &[T]) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("a.npy");
    shapegrasp::geometry::io::npy::write_npy(&p, shape, data).unwrap();
    std::fs::read(&p).unwrap()
}

/// The demo scene's camera JSON text.
pub fn camera_json(camera: &Camera) -> String {
    camera.to_json().to_string()
}

/// The demo scene's depth PNG.
pub static SCENE_PNG: LazyLock<Vec<u8>> = LazyLock::new(|| png_bytes(&SCENE.depth, &SCENE.camera));

/// A multipart/form-data body by hand (boundary `XbOuNdArYx`): `(name, bytes)` parts.
pub fn multipart_body(parts: &[(&str, &[u8])]) -> (String, Vec<u8>) {
    let b = "XbOuNdArYx";
    let mut body = Vec::new();
    for (name, bytes) in parts {
        body.extend_from_slice(
            format!("--{b}\r\nContent-Disposition: form-data; name=\"{name}\"\r\n\r\n").as_bytes(),
        );
        body.extend_from_slice(bytes);
        body.extend_from_slice(b"\r\n");
    }
    body.extend_from_slice(format!("--{b}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={b}"), body)
}

/// The grasp request of the demo scene as a multipart body.
pub fn scene_request(options: Option<&str>) -> (String, Vec<u8>) {
    let cam = camera_json(&SCENE.camera);
    let mut parts: Vec<(&str, &[u8])> = vec![("depth", &SCENE_PNG), ("camera", cam.as_bytes())];
    if let Some(o) = options {
        parts.push(("options", o.as_bytes()));
    }
    multipart_body(&parts)
}

/// An HTTP/1.1 response read off a socket.
#[derive(Debug)]
pub struct RawResponse {
    /// Status code.
    pub status: u16,
    /// Header lines, lower-case names.
    pub headers: Vec<(String, String)>,
    /// Body (Content-Length bodies only).
    pub body: Vec<u8>,
}

impl RawResponse {
    /// A header's value.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
}

/// Reads one response (status line, headers, Content-Length body) from `s`.
pub fn read_response(s: &mut TcpStream) -> std::io::Result<RawResponse> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    let head_end = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i;
        }
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "closed before the headers"));
        }
        buf.extend_from_slice(&chunk[..n]);
    };
    let head = String::from_utf8_lossy(&buf[..head_end]).to_string();
    let mut lines = head.split("\r\n");
    let status = lines.next().and_then(|l| l.split(' ').nth(1)).and_then(|c| c.parse().ok()).unwrap_or(0);
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':').map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string())))
        .collect();
    let len: usize =
        headers.iter().find(|(k, _)| k == "content-length").and_then(|(_, v)| v.parse().ok()).unwrap_or(0);
    let mut body = buf[head_end + 4..].to_vec();
    while body.len() < len {
        let n = s.read(&mut chunk)?;
        if n == 0 {
            break;
        }
        body.extend_from_slice(&chunk[..n]);
    }
    Ok(RawResponse { status, headers, body })
}

impl RawResponse {
    /// The body as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&self.body)))
    }
}

/// One request on a fresh connection (`Connection: close`, `Content-Length` body): a plain
/// HTTP/1.1 exchange, as curl or any client library makes it. A server that answers before
/// reading the whole body (a body over the limit) may reset the connection while we write:
/// write errors are ignored and the answer is read.
pub fn send(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> RawResponse {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(300))).unwrap();
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Length: {}\r\n",
        body.len()
    );
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    let _ = s.write_all(head.as_bytes()).and_then(|_| s.write_all(body));
    read_response(&mut s).unwrap_or_else(|e| panic!("{method} {path}: {e}"))
}

/// Status and body of `GET path` on a fresh connection.
pub fn raw_get(addr: SocketAddr, path: &str) -> RawResponse {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n").unwrap();
    read_response(&mut s).unwrap()
}
