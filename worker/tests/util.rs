//! A fake coordinator on loopback and a way to run the real worker binary
//! against it.
//!
//! The fake speaks just enough HTTP/1.1 for the worker's client (one
//! request per connection, `Connection: close`) and answers each request
//! with a closure the test writes, so every test states exactly the
//! coordinator behaviour it exercises. Every request is logged for the
//! test's assertions.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dusk_renderer::render::Rect;
use dusk_renderer::scene::Scene;
use dusk_renderer::{ErrorSums, PreparedScene};

pub const TOKEN: &str = "test-worker-token";

/// One request as the fake received it.
#[derive(Debug, Clone)]
pub struct Request {
    pub method: String,
    pub path: String,
    pub query: String,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Request {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).expect("a JSON body")
    }

    /// A query parameter's value.
    pub fn param(&self, name: &str) -> Option<&str> {
        self.query
            .split('&')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v)
    }

    pub fn is(&self, method: &str, path: &str) -> bool {
        self.method == method && self.path == path
    }
}

/// The fake's answer.
#[derive(Debug, Clone)]
pub struct Reply {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn json(status: u16, value: serde_json::Value) -> Self {
        Self {
            status,
            content_type: "application/json",
            body: value.to_string().into_bytes(),
        }
    }

    pub fn ok() -> Self {
        Self::json(200, serde_json::json!({}))
    }

    pub fn no_content() -> Self {
        Self {
            status: 204,
            content_type: "",
            body: Vec::new(),
        }
    }

    pub fn bytes(body: Vec<u8>) -> Self {
        Self {
            status: 200,
            content_type: "application/octet-stream",
            body,
        }
    }

    pub fn error(status: u16, code: &str, message: &str) -> Self {
        Self::json(
            status,
            serde_json::json!({ "error": { "code": code, "message": message } }),
        )
    }
}

type Handler = dyn Fn(&Request) -> Reply + Send + Sync;

/// A coordinator that answers with a test's closure.
pub struct Fake {
    addr: SocketAddr,
    log: Arc<Mutex<Vec<Request>>>,
}

impl Fake {
    /// Listens on a free loopback port. Requests without the worker token
    /// get `401`, as from the real coordinator.
    pub fn start(handler: impl Fn(&Request) -> Reply + Send + Sync + 'static) -> Self {
        Self::start_on(TcpListener::bind("127.0.0.1:0").unwrap(), handler)
    }

    pub fn start_on(
        listener: TcpListener,
        handler: impl Fn(&Request) -> Reply + Send + Sync + 'static,
    ) -> Self {
        let addr = listener.local_addr().unwrap();
        let log = Arc::new(Mutex::new(Vec::new()));
        let handler: Arc<Handler> = Arc::new(handler);
        let shared = Arc::clone(&log);
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(stream) = stream else { continue };
                let handler = Arc::clone(&handler);
                let log = Arc::clone(&shared);
                std::thread::spawn(move || serve(stream, &*handler, &log));
            }
        });
        Self { addr, log }
    }

    pub fn url(&self) -> String {
        format!("http://{}", self.addr)
    }

    pub fn requests(&self) -> Vec<Request> {
        self.log.lock().unwrap().clone()
    }

    /// The requests with this method and path.
    pub fn calls(&self, method: &str, path: &str) -> Vec<Request> {
        self.requests()
            .into_iter()
            .filter(|r| r.is(method, path))
            .collect()
    }

    /// Waits until a request with this method and path has arrived.
    pub fn wait_for(&self, method: &str, path: &str, timeout: Duration) {
        let started = Instant::now();
        while self.calls(method, path).is_empty() {
            assert!(
                started.elapsed() < timeout,
                "no {method} {path} within {timeout:?}; got {:?}",
                self.requests()
                    .iter()
                    .map(|r| format!("{} {}", r.method, r.path))
                    .collect::<Vec<_>>()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

fn serve(stream: TcpStream, handler: &Handler, log: &Mutex<Vec<Request>>) {
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let mut line = String::new();
    if reader.read_line(&mut line).unwrap_or(0) == 0 {
        return;
    }
    let mut parts = line.split_whitespace();
    let method = parts.next().unwrap_or("").to_string();
    let target = parts.next().unwrap_or("").to_string();
    let (path, query) = match target.split_once('?') {
        Some((p, q)) => (p.to_string(), q.to_string()),
        None => (target, String::new()),
    };
    let mut headers = Vec::new();
    loop {
        line.clear();
        reader.read_line(&mut line).unwrap();
        let l = line.trim_end();
        if l.is_empty() {
            break;
        }
        if let Some((n, v)) = l.split_once(':') {
            headers.push((n.trim().to_string(), v.trim().to_string()));
        }
    }
    let length = headers
        .iter()
        .find(|(n, _)| n.eq_ignore_ascii_case("content-length"))
        .map_or(0, |(_, v)| v.parse::<usize>().unwrap());
    let mut body = vec![0; length];
    reader.read_exact(&mut body).unwrap();
    let request = Request {
        method,
        path,
        query,
        headers,
        body,
    };
    log.lock().unwrap().push(request.clone());
    let reply = if request.header("authorization") == Some(&format!("Bearer {TOKEN}")) {
        handler(&request)
    } else {
        Reply::error(401, "unauthorized", "no or unknown token")
    };
    let mut out = format!("HTTP/1.1 {} X\r\nConnection: close\r\n", reply.status);
    if reply.status != 204 {
        out += &format!(
            "Content-Type: {}\r\nContent-Length: {}\r\n",
            reply.content_type,
            reply.body.len()
        );
    }
    out += "\r\n";
    let mut stream = stream;
    // The worker may have given up on the answer (a signal, a timeout).
    let _ = stream
        .write_all(out.as_bytes())
        .and_then(|()| stream.write_all(&reply.body));
}

/// The worker binary, started against `url` with a cache in `dir`.
pub fn worker(url: &str, dir: &Path, extra: &[&str]) -> Running {
    worker_with_token(url, dir, TOKEN, extra)
}

/// The worker binary with `token` in its token file.
pub fn worker_with_token(url: &str, dir: &Path, token: &str, extra: &[&str]) -> Running {
    std::fs::create_dir_all(dir).unwrap();
    let token_file = dir.join("worker.token");
    std::fs::write(&token_file, format!("{token}\n")).unwrap();
    let mut command = Command::new(env!("CARGO_BIN_EXE_dusk-worker"));
    command
        .args([
            "--coordinator",
            url,
            "--threads",
            "1",
            "--name",
            "test-worker",
        ])
        .arg("--token-file")
        .arg(&token_file)
        .arg("--cache")
        .arg(dir.join("cache"))
        .args(extra)
        .env("RUST_LOG", "dusk_worker=debug")
        .env_remove("DUSK_COORDINATOR")
        .env_remove("DUSK_WORKER_TOKEN")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    // Loopback must not go through a proxy the environment names.
    for var in [
        "http_proxy",
        "HTTP_PROXY",
        "https_proxy",
        "HTTPS_PROXY",
        "all_proxy",
        "ALL_PROXY",
    ] {
        command.env_remove(var);
    }
    let mut child = command.spawn().unwrap();
    let mut stderr = child.stderr.take().unwrap();
    let log = Arc::new(Mutex::new(String::new()));
    let sink = Arc::clone(&log);
    std::thread::spawn(move || {
        let mut text = String::new();
        let _ = stderr.read_to_string(&mut text);
        sink.lock().unwrap().push_str(&text);
    });
    Running { child, log }
}

/// A running worker process.
pub struct Running {
    pub child: Child,
    log: Arc<Mutex<String>>,
}

impl Running {
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends SIGTERM (through `kill`: the workspace forbids `unsafe`).
    pub fn terminate(&self) {
        let status = Command::new("kill")
            .args(["-TERM", &self.pid().to_string()])
            .status()
            .unwrap();
        assert!(status.success());
    }

    /// Waits for the worker to exit: its status and its log.
    pub fn wait(mut self, timeout: Duration) -> (ExitStatus, String) {
        let started = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                // Let the reader thread take the rest of the log.
                std::thread::sleep(Duration::from_millis(50));
                let log = self.log.lock().unwrap().clone();
                return (status, log);
            }
            if started.elapsed() > timeout {
                let _ = self.child.kill();
                let _ = self.child.wait();
                std::thread::sleep(Duration::from_millis(50));
                panic!(
                    "the worker did not exit within {timeout:?}; its log:\n{}",
                    self.log.lock().unwrap()
                );
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A fresh folder for one test, removed when dropped.
pub struct TempDir(PathBuf);

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn temp_dir(name: &str) -> TempDir {
    let dir = std::env::temp_dir().join(format!("dusk-worker-it-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    TempDir(dir)
}

/// The repository's `scenes/` folder.
pub fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes")
}

/// `scenes/minimal.json` at `width`×`height`, as JSON.
pub fn minimal_scene(width: u32, height: u32) -> serde_json::Value {
    let text = std::fs::read_to_string(scenes().join("minimal.json")).unwrap();
    let mut scene: serde_json::Value = serde_json::from_str(&text).unwrap();
    scene["render"]["width"] = width.into();
    scene["render"]["height"] = height.into();
    scene
}

/// What `dusk-render` would write for `rect` of the scene at frame 0, and
/// the tile's error sums.
pub fn local_render(
    scene: &serde_json::Value,
    asset_dir: Option<&Path>,
    rect: [u32; 4],
) -> (Vec<u8>, ErrorSums) {
    let mut scene = Scene::from_json(&scene.to_string()).unwrap();
    scene.asset_dir = asset_dir.map(Path::to_path_buf);
    let prepared = PreparedScene::new(&scene).unwrap();
    let [x, y, w, h] = rect;
    let tile = prepared
        .render_tile(scene.frame_time(0), Rect::new(x, y, w, h), &|_| {})
        .unwrap();
    let png = dusk_renderer::film::encode_png(w, h, &tile.to_rgb8(&prepared)).unwrap();
    (png, tile.error)
}

/// A lease answer.
pub fn lease(task: u64, job: u64, rect: [u32; 4], epoch: u64, lease_seconds: f64) -> Reply {
    Reply::json(
        200,
        serde_json::json!({
            "task": task, "job": job, "frame": 0, "time": 12.0,
            "rect": rect, "epoch": epoch, "lease_seconds": lease_seconds
        }),
    )
}

/// A coordinator with one task of `scene` (job 7, task 1) for the first
/// lease and none after; the scene, the given assets, and every other
/// worker call answered as the API says for a live lease.
pub fn one_task(
    scene: serde_json::Value,
    rect: [u32; 4],
    assets: Vec<(String, Vec<u8>)>,
) -> impl Fn(&Request) -> Reply + Send + Sync + 'static {
    let leased = Mutex::new(false);
    move |r: &Request| match (r.method.as_str(), r.path.as_str()) {
        ("POST", "/v1/lease") => {
            let mut leased = leased.lock().unwrap();
            if *leased {
                Reply::no_content()
            } else {
                *leased = true;
                lease(1, 7, rect, 3, 30.0)
            }
        }
        ("GET", "/v1/jobs/7/scene") => Reply::json(200, scene.clone()),
        ("GET", path) if path.starts_with("/v1/assets/") => {
            let name = &path["/v1/assets/".len()..];
            match assets.iter().find(|(n, _)| n == name) {
                Some((_, bytes)) => Reply::bytes(bytes.clone()),
                None => Reply::error(404, "not_found", "no such asset"),
            }
        }
        ("PUT", "/v1/tasks/1/tile") => Reply::json(200, serde_json::json!({"frame_done": false})),
        ("POST", "/v1/tasks/1/heartbeat") => {
            Reply::json(200, serde_json::json!({"lease_seconds": 30.0}))
        }
        ("POST", "/v1/tasks/1/fail" | "/v1/tasks/1/release") => Reply::ok(),
        _ => Reply::error(404, "not_found", "no such route"),
    }
}

/// The SHA-256 of `bytes` as lowercase hex.
pub fn sha256(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}
