//! The coordinator's HTTP API against a real server on a loopback port,
//! with tiles rendered by the real renderer: assembled frames equal whole
//! local renders byte for byte, and every refusal has its status and code.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;

use dusk_coordinator::routes::router;
use dusk_coordinator::server::{Config, open};
use dusk_coordinator::state::Settings;
use dusk_renderer::scene::Scene;
use dusk_renderer::{PreparedScene, Rect};
use reqwest::StatusCode;
use reqwest::blocking::{Client, Response};
use serde_json::{Value, json};

struct Server {
    url: String,
    client: String,
    worker: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Server {
    fn start(dir: &Path, settings: Settings) -> Self {
        let config = Config::local(dir.to_path_buf(), "127.0.0.1:0".parse().unwrap(), settings);
        Self::start_with(dir, config)
    }

    fn start_with(dir: &Path, config: Config) -> Self {
        let (client_token, worker_token) = (
            config.client_token_file.clone(),
            config.worker_token_file.clone(),
        );
        let (addr_tx, addr_rx) = mpsc::channel();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Runtime::new().unwrap();
            rt.block_on(async move {
                let state = open(&config).await.unwrap();
                let listener = tokio::net::TcpListener::bind(config.listen).await.unwrap();
                addr_tx.send(listener.local_addr().unwrap()).unwrap();
                axum::serve(listener, router(state))
                    .with_graceful_shutdown(async move {
                        let _ = stopped.await;
                    })
                    .await
                    .unwrap();
            });
        });
        let addr = addr_rx
            .recv()
            .expect("the coordinator started (see the thread's panic)");
        let read = |f: PathBuf| std::fs::read_to_string(f).unwrap().trim().to_string();
        Self {
            url: format!("http://{addr}"),
            client: read(client_token.unwrap_or_else(|| dir.join("client.token"))),
            worker: read(worker_token.unwrap_or_else(|| dir.join("worker.token"))),
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    fn http(&self) -> Client {
        Client::new()
    }

    fn get(&self, path: &str, token: &str) -> Response {
        self.http()
            .get(format!("{}{path}", self.url))
            .bearer_auth(token)
            .send()
            .unwrap()
    }

    fn post(&self, path: &str, token: &str, body: &Value) -> Response {
        self.http()
            .post(format!("{}{path}", self.url))
            .bearer_auth(token)
            .json(body)
            .send()
            .unwrap()
    }

    fn lease(&self, worker: &str) -> Option<Value> {
        let r = self.post(
            "/v1/lease",
            &self.worker,
            &json!({"worker": worker, "build": dusk_renderer::BUILD}),
        );
        match r.status() {
            StatusCode::NO_CONTENT => None,
            StatusCode::OK => Some(r.json().unwrap()),
            s => panic!("lease: {s} {}", r.text().unwrap()),
        }
    }

    fn upload(&self, lease: &Value, png: Vec<u8>, sums: (u128, u64, u32)) -> Response {
        let url = format!(
            "{}/v1/tasks/{}/tile?epoch={}&wall_seconds=0.5&cpu_seconds=1&variance={}&pixels={}&passes={}",
            self.url, lease["task"], lease["epoch"], sums.0, sums.1, sums.2
        );
        self.http()
            .put(url)
            .bearer_auth(&self.worker)
            .header("content-type", "image/png")
            .body(png)
            .send()
            .unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dusk-api-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn scene_json() -> Value {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/keyframes.json");
    serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap()
}

/// Waits for a job's frames to be written (assembly follows the last
/// tile's answer).
fn wait_done(server: &Server, id: i64) -> Value {
    for _ in 0..500 {
        let status: Value = server
            .get(&format!("/v1/jobs/{id}"), &server.client)
            .json()
            .unwrap();
        if status["state"] == "done" {
            return status;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    panic!("job {id} did not finish");
}

fn error_code(r: Response) -> (StatusCode, String) {
    let status = r.status();
    let body: Value = r.json().unwrap();
    (status, body["error"]["code"].as_str().unwrap().to_string())
}

/// Renders a leased task as the worker does.
fn render(scene: &PreparedScene, time: f64, rect: &Value) -> (Vec<u8>, (u128, u64, u32)) {
    let r: Vec<u32> = rect
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    let tile = scene
        .render_tile(time, Rect::new(r[0], r[1], r[2], r[3]), &|_| {})
        .unwrap();
    let png = dusk_renderer::film::encode_png(r[2], r[3], &tile.to_rgb8(scene)).unwrap();
    (
        png,
        (tile.error.variance, tile.error.pixels, tile.error.passes),
    )
}

#[test]
fn tiled_frames_are_byte_identical_to_whole_local_renders() {
    let dir = temp_dir("tiles");
    let server = Server::start(&dir, Settings::default());
    tiled_frames_match(&server, &server);
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

/// Two replicas on a fresh PostgreSQL database and S3 prefix (the servers
/// `make unit` starts), or `None` (skipped) without them.
fn replicas(name: &str) -> Option<(Server, Server, PathBuf)> {
    let Ok(base) = std::env::var("DUSK_TEST_POSTGRES") else {
        assert!(
            std::env::var("DUSK_REQUIRE_SERVICES").as_deref() != Ok("1"),
            "DUSK_TEST_POSTGRES is not set but DUSK_REQUIRE_SERVICES=1"
        );
        eprintln!("skipped: DUSK_TEST_POSTGRES is not set (make unit sets it)");
        return None;
    };
    let endpoint = std::env::var("DUSK_TEST_S3_ENDPOINT").expect("DUSK_TEST_S3_ENDPOINT");
    let bucket = std::env::var("DUSK_TEST_S3_BUCKET").expect("DUSK_TEST_S3_BUCKET");
    let database = format!("dusk_api_{name}_{}", std::process::id());
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (client, connection) = tokio_postgres::connect(&base, tokio_postgres::NoTls)
            .await
            .unwrap();
        tokio::spawn(connection);
        client
            .batch_execute(&format!("CREATE DATABASE {database}"))
            .await
            .unwrap();
    });
    let (prefix, _) = base.rsplit_once('/').unwrap();
    let root = temp_dir(&format!("replicas-{name}"));
    let replica = |i: usize| {
        let mut config = Config::local(
            root.join(format!("r{i}")),
            "127.0.0.1:0".parse().unwrap(),
            Settings::default(),
        );
        config.database = Some(format!("{prefix}/{database}"));
        config.objects = Some(format!("s3://{bucket}/api-{name}-{}", std::process::id()));
        config.s3.endpoint = Some(endpoint.clone());
        config.replica = Some(format!("r{i}"));
        config.client_token_file = Some(root.join("client.token"));
        config.worker_token_file = Some(root.join("worker.token"));
        Server::start_with(&root.join(format!("r{i}")), config)
    };
    let first = replica(1);
    Some((first, replica(2), root))
}

#[test]
fn tiled_frames_through_two_replicas_on_postgres_and_s3_are_byte_identical() {
    let Some((a, b, root)) = replicas("tiles") else {
        return;
    };
    tiled_frames_match(&a, &b);
    let ready: Value = a
        .http()
        .get(format!("{}/v1/ready", b.url))
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(
        (ready["store"].as_str(), ready["replica"].as_str()),
        (Some("postgres"), Some("r2"))
    );
    drop((a, b));
    std::fs::remove_dir_all(root).unwrap();
}

/// An asset larger than one part goes to S3 as a multipart upload from
/// the spool file, and comes back whole from the other replica.
#[test]
fn a_large_asset_goes_to_s3_in_parts_and_comes_back_whole() {
    let Some((a, b, root)) = replicas("asset") else {
        return;
    };
    let mut obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n".to_vec();
    let line = format!("# {}\n", "x".repeat(1021));
    while obj.len() < (20 << 20) {
        obj.extend_from_slice(line.as_bytes());
    }
    let name = dusk_coordinator::objects::sha256_hex(&obj);
    let put = a
        .http()
        .put(format!("{}/v1/assets/{name}", a.url))
        .bearer_auth(&a.client)
        .body(obj.clone())
        .send()
        .unwrap();
    assert_eq!(put.status(), 201, "{}", put.text().unwrap_or_default());
    let back = b.get(&format!("/v1/assets/{name}"), &b.worker);
    assert_eq!(back.status(), 200);
    assert!(back.bytes().unwrap() == obj, "the asset came back whole");
    drop((a, b));
    std::fs::remove_dir_all(root).unwrap();
}

#[test]
fn ready_names_the_dependency_that_is_down() {
    let dir = temp_dir("ready");
    let server = Server::start(&dir, Settings::default());
    let ready = server
        .http()
        .get(format!("{}/v1/ready", server.url))
        .send()
        .unwrap();
    assert_eq!(ready.status(), StatusCode::OK, "no token needed");
    drop(server);
    // Objects on an S3 endpoint nobody listens on.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = closed.local_addr().unwrap().port();
    drop(closed);
    let mut config = Config::local(
        dir.clone(),
        "127.0.0.1:0".parse().unwrap(),
        Settings::default(),
    );
    config.objects = Some("s3://nowhere/farm".into());
    config.s3.endpoint = Some(format!("http://127.0.0.1:{port}"));
    let server = Server::start_with(&dir, config);
    let r = server
        .http()
        .get(format!("{}/v1/ready", server.url))
        .send()
        .unwrap();
    assert_eq!(r.status(), StatusCode::SERVICE_UNAVAILABLE);
    let body: Value = r.json().unwrap();
    assert_eq!(body["error"]["code"], "not_ready");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(message.starts_with("not ready: objects:"), "{message}");
    let health = server
        .http()
        .get(format!("{}/v1/health", server.url))
        .send()
        .unwrap();
    assert_eq!(
        health.status(),
        StatusCode::OK,
        "liveness does not look at dependencies"
    );
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

/// Submits through `a`, leases from `a` and `b` in turn, uploads each tile
/// to the other, and checks the frames (fetched from `b`) against whole
/// local renders, byte for byte, with exact error estimates.
fn tiled_frames_match(a: &Server, b: &Server) {
    let server = a;
    let submitted = server.post(
        "/v1/jobs",
        &server.client,
        &json!({
            "scene": scene_json(),
            "frames": "0-6x3",
            "overrides": {"width": 40, "height": 28, "aa": 2},
            "split": {"tile": 16},
            "name": "keyframes",
        }),
    );
    assert_eq!(submitted.status(), StatusCode::CREATED);
    let job: Value = submitted.json().unwrap();
    let id = job["id"].as_i64().unwrap();
    assert_eq!(job["frames_total"], 3);
    assert_eq!(job["tasks"]["queued"], 3 * 3 * 2);

    let scene_text = server
        .get(&format!("/v1/jobs/{id}/scene"), &server.worker)
        .text()
        .unwrap();
    let scene = Scene::from_json(&scene_text).unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let mut order = Vec::new();
    let mut turn = 0;
    while let Some(lease) = [a, b][turn % 2].lease("w1") {
        turn += 1;
        let server = [a, b][turn % 2];
        let frame = lease["frame"].as_u64().unwrap() as u32;
        order.push(frame);
        let (png, sums) = render(&prepared, scene.frame_time(frame), &lease["rect"]);
        let r = server.upload(&lease, png.clone(), sums);
        assert_eq!(r.status(), StatusCode::OK);
        let first: Value = r.json().unwrap();
        assert_eq!(first["already_accepted"], false);
        // The same upload again (its answer lost, say) is acknowledged and
        // changes nothing: the exact RMSE below shows it was not counted.
        let again = server.upload(&lease, png, sums);
        assert_eq!(again.status(), StatusCode::OK);
        let again: Value = again.json().unwrap();
        assert_eq!(again["already_accepted"], true);
        assert_eq!(again["frame_done"], false);
    }
    assert_eq!(order[0], 0, "preview-first");
    assert_eq!(order[6], 6, "then the last frame");

    let server = b;
    let status = wait_done(server, id);
    assert_eq!(status["build"], dusk_renderer::BUILD);
    for (i, frame) in [0u32, 3, 6].iter().enumerate() {
        let bytes = server
            .get(&format!("/v1/jobs/{id}/frames/{frame}"), &server.client)
            .bytes()
            .unwrap();
        let time = scene.frame_time(*frame);
        let whole = prepared
            .render_tile(time, prepared.frame_rect(), &|_| {})
            .unwrap();
        let local = dusk_renderer::film::encode_png(40, 28, &whole.to_rgb8(&prepared)).unwrap();
        assert!(
            bytes[..] == local[..],
            "frame {frame} differs from the local render"
        );
        let entry = &status["frames"][i];
        assert_eq!(entry["frame"], *frame);
        assert_eq!(entry["done"], true);
        assert_eq!(
            entry["rmse"].as_f64(),
            whole.error.rmse(),
            "the estimate is exact"
        );
    }
}

#[test]
fn tokens_and_roles_are_enforced() {
    let dir = temp_dir("auth");
    let server = Server::start(&dir, Settings::default());
    let health = server
        .http()
        .get(format!("{}/v1/health", server.url))
        .send()
        .unwrap();
    assert_eq!(health.status(), StatusCode::OK);
    let none = server
        .http()
        .get(format!("{}/v1/jobs", server.url))
        .send()
        .unwrap();
    assert_eq!(
        error_code(none),
        (StatusCode::UNAUTHORIZED, "unauthorized".into())
    );
    assert_eq!(
        error_code(server.get("/v1/jobs", "not-the-token")),
        (StatusCode::UNAUTHORIZED, "unauthorized".into())
    );
    assert_eq!(
        error_code(server.get("/v1/jobs", &server.worker)),
        (StatusCode::FORBIDDEN, "forbidden".into())
    );
    assert_eq!(
        error_code(server.post("/v1/jobs", &server.worker, &json!({"scene": scene_json()}))),
        (StatusCode::FORBIDDEN, "forbidden".into())
    );
    assert_eq!(
        error_code(server.post(
            "/v1/lease",
            &server.client,
            &json!({"worker": "w", "build": "b"})
        )),
        (StatusCode::FORBIDDEN, "forbidden".into())
    );
    assert_eq!(
        server.get("/metrics", &server.worker).status(),
        StatusCode::OK
    );
    let metrics = server.get("/metrics", &server.client).text().unwrap();
    assert!(metrics.contains("dusk_queue_depth 0"), "{metrics}");
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn bad_requests_are_refused_with_their_code() {
    let dir = temp_dir("bad");
    let settings = Settings {
        bodies: dusk_coordinator::state::BodyLimits {
            job: 64 << 10,
            ..Default::default()
        },
        ..Settings::default()
    };
    let server = Server::start(&dir, settings);
    let c = &server.client;
    let mut bad = scene_json();
    bad["camera"]["fov"] = json!(500);
    let r = server.post("/v1/jobs", c, &json!({"scene": bad}));
    let (status, body) = (r.status(), r.json::<Value>().unwrap());
    assert_eq!(status, StatusCode::BAD_REQUEST);
    assert_eq!(body["error"]["code"], "bad_scene");
    assert!(
        body["error"]["message"]
            .as_str()
            .unwrap()
            .contains("camera.fov"),
        "{body}"
    );
    assert_eq!(
        error_code(server.post(
            "/v1/jobs",
            c,
            &json!({"scene": scene_json(), "frames": "0-99"})
        )),
        (StatusCode::BAD_REQUEST, "bad_frames".into())
    );
    assert_eq!(
        error_code(server.post("/v1/jobs", c, &json!({"scene": scene_json(), "colour": 1}))),
        (StatusCode::BAD_REQUEST, "bad_request".into())
    );
    let mut huge = scene_json();
    huge["padding"] = json!("x".repeat(100_000));
    assert_eq!(
        error_code(server.post("/v1/jobs", c, &json!({"scene": huge}))),
        (StatusCode::PAYLOAD_TOO_LARGE, "too_large".into())
    );
    assert_eq!(
        server.get("/v1/jobs", c).json::<Value>().unwrap()["jobs"],
        json!([])
    );

    // A tile of the wrong size, and one that is not a PNG.
    let r = server.post(
        "/v1/jobs",
        c,
        &json!({"scene": scene_json(), "frames": "0", "overrides": {"width": 32, "height": 32}}),
    );
    assert_eq!(r.status(), StatusCode::CREATED);
    let lease = server.lease("w").unwrap();
    let small = dusk_renderer::film::encode_png(16, 16, &[0; 16 * 16 * 3]).unwrap();
    assert_eq!(
        error_code(server.upload(&lease, small, (0, 0, 1))),
        (StatusCode::BAD_REQUEST, "bad_tile".into())
    );
    assert_eq!(
        error_code(server.upload(&lease, b"GIF89a".to_vec(), (0, 0, 1))),
        (StatusCode::BAD_REQUEST, "bad_tile".into())
    );
    // An asset whose bytes do not match its name.
    let name = "0".repeat(64);
    let r = server
        .http()
        .put(format!("{}/v1/assets/{name}", server.url))
        .bearer_auth(c)
        .body("v 0 0 0")
        .send()
        .unwrap();
    assert_eq!(error_code(r), (StatusCode::BAD_REQUEST, "bad_asset".into()));
    // A mesh the renderer cannot load is refused before it is stored.
    let broken = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n";
    let name = dusk_coordinator::objects::sha256_hex(broken.as_bytes());
    let put = |body: &'static str, name: &str| {
        server
            .http()
            .put(format!("{}/v1/assets/{name}", server.url))
            .bearer_auth(c)
            .body(body)
            .send()
            .unwrap()
    };
    let r = put(broken, &name);
    assert_eq!(r.status(), StatusCode::BAD_REQUEST);
    let body: Value = r.json().unwrap();
    assert_eq!(body["error"]["code"], "bad_asset");
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("not a mesh the renderer can load"),
        "{message}"
    );
    let head = server
        .http()
        .head(format!("{}/v1/assets/{name}", server.url))
        .bearer_auth(c)
        .send()
        .unwrap();
    assert_eq!(head.status(), StatusCode::NOT_FOUND, "nothing was stored");
    let fine = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let fine_name = dusk_coordinator::objects::sha256_hex(fine.as_bytes());
    assert_eq!(put(fine, &fine_name).status(), StatusCode::CREATED);
    assert_eq!(
        error_code(server.get("/v1/jobs/99", c)),
        (StatusCode::NOT_FOUND, "not_found".into())
    );
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_restart_keeps_accepted_tiles_and_open_leases() {
    let dir = temp_dir("restart");
    let (id, leased) = {
        let server = Server::start(&dir, Settings::default());
        let job: Value = server
            .post(
                "/v1/jobs",
                &server.client,
                &json!({"scene": scene_json(), "frames": "0", "split": {"tile": 16},
                        "overrides": {"width": 32, "height": 16}, "client_token": "once"}),
            )
            .json()
            .unwrap();
        let scene = Scene::from_json(
            &server
                .get(&format!("/v1/jobs/{}/scene", job["id"]), &server.worker)
                .text()
                .unwrap(),
        )
        .unwrap();
        let prepared = PreparedScene::new(&scene).unwrap();
        let first = server.lease("w").unwrap();
        let (png, sums) = render(&prepared, scene.frame_time(0), &first["rect"]);
        assert_eq!(server.upload(&first, png, sums).status(), StatusCode::OK);
        (job["id"].as_i64().unwrap(), server.lease("w").unwrap())
    };
    let server = Server::start(&dir, Settings::default());
    // The retried submission finds the job; the open lease is still good.
    let again = server.post(
        "/v1/jobs",
        &server.client,
        &json!({"scene": scene_json(), "frames": "0", "split": {"tile": 16},
                "overrides": {"width": 32, "height": 16}, "client_token": "once"}),
    );
    assert_eq!(again.status(), StatusCode::OK);
    assert_eq!(again.json::<Value>().unwrap()["id"], id);
    let scene = Scene::from_json(
        &server
            .get(&format!("/v1/jobs/{id}/scene"), &server.worker)
            .text()
            .unwrap(),
    )
    .unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let (png, sums) = render(&prepared, scene.frame_time(0), &leased["rect"]);
    let r: Value = server.upload(&leased, png, sums).json().unwrap();
    assert_eq!(r["frame_done"], true);
    wait_done(&server, id);
    let bytes = server
        .get(&format!("/v1/jobs/{id}/frames/0"), &server.client)
        .bytes()
        .unwrap();
    let whole = prepared
        .render_tile(scene.frame_time(0), prepared.frame_rect(), &|_| {})
        .unwrap();
    let local = dusk_renderer::film::encode_png(32, 16, &whole.to_rgb8(&prepared)).unwrap();
    assert!(bytes[..] == local[..]);
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_waiting_lease_is_answered_as_soon_as_work_arrives() {
    let dir = temp_dir("longpoll");
    let server = Server::start(&dir, Settings::default());
    let (url, token) = (server.url.clone(), server.worker.clone());
    let waiting = std::thread::spawn(move || {
        let started = std::time::Instant::now();
        let r = Client::new()
            .post(format!("{url}/v1/lease"))
            .bearer_auth(token)
            .json(&json!({"worker": "w", "build": dusk_renderer::BUILD, "wait_seconds": 20}))
            .send()
            .unwrap();
        (r.status(), started.elapsed())
    });
    std::thread::sleep(std::time::Duration::from_millis(300));
    let r = server.post(
        "/v1/jobs",
        &server.client,
        &json!({"scene": scene_json(), "frames": "0", "overrides": {"width": 16, "height": 16}}),
    );
    assert_eq!(r.status(), StatusCode::CREATED);
    let (status, elapsed) = waiting.join().unwrap();
    assert_eq!(status, StatusCode::OK);
    assert!(elapsed.as_secs_f64() < 10.0, "answered after {elapsed:?}");
    // With nothing queued, a short wait ends in 204.
    let started = std::time::Instant::now();
    let r = server.post(
        "/v1/lease",
        &server.worker,
        &json!({"worker": "w", "build": dusk_renderer::BUILD, "wait_seconds": 0.3}),
    );
    assert_eq!(r.status(), StatusCode::NO_CONTENT);
    assert!(started.elapsed().as_secs_f64() >= 0.3);
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn a_job_whose_build_no_worker_has_says_so() {
    let dir = temp_dir("builds");
    let server = Server::start(&dir, Settings::default());
    let r = server.post(
        "/v1/jobs",
        &server.client,
        &json!({"scene": scene_json(), "frames": "0-1", "overrides": {"width": 16, "height": 16}}),
    );
    let id = r.json::<Value>().unwrap()["id"].as_i64().unwrap();
    // An old build starts the job; then the farm is upgraded.
    let lease = |build: &str| {
        server.post(
            "/v1/lease",
            &server.worker,
            &json!({"worker": "w", "build": build}),
        )
    };
    assert_eq!(lease("dusk-renderer 0.0.9+old").status(), StatusCode::OK);
    let job: Value = server
        .get(&format!("/v1/jobs/{id}"), &server.client)
        .json()
        .unwrap();
    assert_eq!(job["warning"], Value::Null);
    assert_eq!(job["workers"]["compatible"], 1);
    assert_eq!(lease(dusk_renderer::BUILD).status(), StatusCode::NO_CONTENT);
    let job: Value = server
        .get(&format!("/v1/jobs/{id}"), &server.client)
        .json()
        .unwrap();
    assert_eq!(job["workers"]["other_build"], 1);
    let warning = job["warning"].as_str().unwrap();
    assert!(
        warning.contains("0.0.9+old") && warning.contains("another build"),
        "{warning}"
    );
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn workers_are_listed_in_pages_and_a_drain_reaches_the_worker() {
    let dir = temp_dir("workers");
    let server = Server::start(&dir, Settings::default());
    let r = server.post(
        "/v1/jobs",
        &server.client,
        &json!({"scene": scene_json(), "frames": "0-2", "overrides": {"width": 16, "height": 16}}),
    );
    assert_eq!(r.status(), StatusCode::CREATED);
    let lease_as = |worker: &str| {
        let body = json!({"worker": worker, "build": dusk_renderer::BUILD,
                          "host": "render-7", "features": ["drain", "from-the-future"]});
        server.post("/v1/lease", &server.worker, &body)
    };
    // A current worker takes a task; one of the previous protocol (no
    // host, no features) takes another.
    let current: Value = lease_as("new").json().unwrap();
    let old = server.lease("old").expect("the old protocol still leases");

    // The list: client token only, pages of `limit`, the task each holds.
    let r = server.get("/v1/workers", &server.worker);
    assert_eq!(r.status(), StatusCode::FORBIDDEN);
    let page: Value = server
        .get("/v1/workers?limit=1", &server.client)
        .json()
        .unwrap();
    assert_eq!(page["workers"].as_array().unwrap().len(), 1);
    let new = &page["workers"][0];
    assert_eq!(new["name"], "new");
    assert_eq!(new["host"], "render-7");
    assert_eq!(new["build"], dusk_renderer::BUILD);
    assert_eq!(new["state"], "rendering");
    assert_eq!(new["task"]["task"], current["task"]);
    assert_eq!(new["task"]["tile"], 0);
    assert!(new["task"]["since"].as_f64().is_some());
    let next = page["next"].as_str().expect("a second page");
    let page: Value = server
        .get(&format!("/v1/workers?limit=1&after={next}"), &server.client)
        .json()
        .unwrap();
    assert_eq!(page["workers"][0]["name"], "old");
    assert_eq!(page["workers"][0]["host"], Value::Null);
    assert_eq!(page["next"], Value::Null);
    for bad in ["limit=0", "after=zz", "page=2"] {
        let r = server.get(&format!("/v1/workers?{bad}"), &server.client);
        assert_eq!(
            error_code(r),
            (StatusCode::BAD_REQUEST, "bad_request".into()),
            "{bad}"
        );
    }

    // Drain: unknown and old workers are refused; a current one is told
    // in its heartbeat's answer, then by its next lease request.
    let drain = |name: &str| {
        server.post(
            &format!("/v1/workers/{name}/drain"),
            &server.client,
            &json!({}),
        )
    };
    assert_eq!(
        error_code(drain("nobody")),
        (StatusCode::NOT_FOUND, "not_found".into())
    );
    assert_eq!(
        error_code(drain("old")),
        (StatusCode::CONFLICT, "conflict".into())
    );
    let r = drain("new");
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(r.json::<Value>().unwrap()["state"], "draining");
    let beat: Value = server
        .post(
            &format!("/v1/tasks/{}/heartbeat", current["task"]),
            &server.worker,
            &json!({"epoch": current["epoch"]}),
        )
        .json()
        .unwrap();
    assert_eq!(beat["drain"], true);
    let old_beat: Value = server
        .post(
            &format!("/v1/tasks/{}/heartbeat", old["task"]),
            &server.worker,
            &json!({"epoch": old["epoch"]}),
        )
        .json()
        .unwrap();
    assert_eq!(old_beat["drain"], false);
    let told = lease_as("new");
    assert_eq!(told.status(), StatusCode::OK);
    assert_eq!(told.json::<Value>().unwrap(), json!({"drain": true}));
    let list: Value = server.get("/v1/workers", &server.client).json().unwrap();
    let new = &list["workers"][0];
    assert_eq!(new["name"], "new");
    assert_eq!(new["drain_requested"], Value::Null);
    assert!(new["drained"].as_f64().is_some());
    // It still holds its lease (its task in hand), so it shows rendering
    // until that ends; the old worker goes on leasing.
    assert_eq!(new["state"], "rendering");
    assert!(server.lease("old").is_some());
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn an_exr_job_goes_only_to_workers_that_write_it_and_its_tiles_are_checked() {
    use dusk_renderer::film::Format;
    let dir = temp_dir("exr");
    let server = Server::start(&dir, Settings::default());
    let submitted = server.post(
        "/v1/jobs",
        &server.client,
        &json!({
            "scene": scene_json(),
            "frames": "2",
            "overrides": {"width": 40, "height": 28, "aa": 2},
            "split": {"tile": 16},
            "format": "exr",
        }),
    );
    assert_eq!(submitted.status(), StatusCode::CREATED);
    let job: Value = submitted.json().unwrap();
    let id = job["id"].as_i64().unwrap();
    assert_eq!(
        (job["format"].clone(), job["requires"].clone()),
        (json!("exr"), json!([]))
    );
    // A worker without the formats feature (older than formats) gets none.
    assert!(server.lease("old").is_none());
    let lease = |worker: &str| {
        let r = server.post(
            "/v1/lease",
            &server.worker,
            &json!({"worker": worker, "build": dusk_renderer::BUILD, "features": ["formats"]}),
        );
        (r.status() == StatusCode::OK).then(|| r.json::<Value>().unwrap())
    };
    let scene_text = server
        .get(&format!("/v1/jobs/{id}/scene"), &server.worker)
        .text()
        .unwrap();
    let scene = Scene::from_json(&scene_text).unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let time = scene.frame_time(2);
    let mut first = true;
    while let Some(l) = lease("new") {
        assert_eq!(l["format"], "exr");
        let r: Vec<u32> = serde_json::from_value(l["rect"].clone()).unwrap();
        let tile = prepared
            .render_tile(time, Rect::new(r[0], r[1], r[2], r[3]), &|_| {})
            .unwrap();
        let sums = (tile.error.variance, tile.error.pixels, tile.error.passes);
        if first {
            // A PNG for an EXR job, and an EXR with a NaN, are refused.
            first = false;
            let png = tile.encode(Format::Png, &prepared).unwrap();
            let r = server.upload(&l, png, sums);
            let body: Value = r.json().unwrap();
            assert_eq!(body["error"]["code"], "bad_tile");
            let message = body["error"]["message"].as_str().unwrap();
            assert!(message.contains("is a PNG"), "{message}");
            let mut nan = tile.clone();
            nan.pixels[0].x = f32::NAN;
            let bad = nan.encode(Format::Exr, &prepared).unwrap();
            assert_eq!(
                error_code(server.upload(&l, bad, sums)),
                (StatusCode::BAD_REQUEST, "bad_tile".into())
            );
        }
        let exr = tile.encode(Format::Exr, &prepared).unwrap();
        assert_eq!(server.upload(&l, exr, sums).status(), StatusCode::OK);
    }
    let status = wait_done(&server, id);
    let frame = server.get(&format!("/v1/jobs/{id}/frames/2"), &server.client);
    assert_eq!(frame.headers()["content-type"], "image/x-exr");
    let whole = prepared
        .render_tile(time, prepared.frame_rect(), &|_| {})
        .unwrap();
    let local = whole.encode(Format::Exr, &prepared).unwrap();
    assert!(frame.bytes().unwrap()[..] == local[..], "the frame differs");
    assert_eq!(status["frames"][0]["rmse"].as_f64(), whole.error.rmse());
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn the_dashboard_reads_a_job_s_plan_timeline_and_the_farm() {
    let dir = temp_dir("dashboard");
    let server = Server::start(&dir, Settings::default());
    let c = &server.client;
    let submitted = server.post(
        "/v1/jobs",
        c,
        &json!({
            "scene": scene_json(),
            "frames": "0-4",
            "overrides": {"width": 24, "height": 16, "aa": 1},
            "split": {"tile": 16},
            "name": "Keyframes at dusk",
        }),
    );
    assert_eq!(submitted.status(), StatusCode::CREATED);
    let job: Value = submitted.json().unwrap();
    let id = job["id"].as_i64().unwrap();
    assert_eq!(
        (&job["started"], &job["ended"], &job["duration_seconds"]),
        (&Value::Null, &Value::Null, &Value::Null)
    );
    let other: Value = server
        .post(
            "/v1/jobs",
            c,
            &json!({"scene": scene_json(), "frames": "0", "name": "other"}),
        )
        .json()
        .unwrap();
    server.post(&format!("/v1/jobs/{}/pause", other["id"]), c, &json!({}));

    // The plan is what `dusk-render explain` prints for the effective scene.
    let scene_text = server
        .get(&format!("/v1/jobs/{id}/scene"), &server.worker)
        .text()
        .unwrap();
    let scene = Scene::from_json(&scene_text).unwrap();
    let prepared = PreparedScene::new(&scene).unwrap();
    let plan: Value = server
        .get(&format!("/v1/jobs/{id}/plan"), c)
        .json()
        .unwrap();
    assert_eq!(plan["job"], id);
    assert_eq!(
        plan["plan"],
        dusk_renderer::RenderPlan::of(&prepared).to_string()
    );
    assert_eq!(
        plan["overrides"],
        json!({"width": 24, "height": 16, "aa": 1})
    );

    let mut order = Vec::new();
    while let Some(lease) = server.lease("w1") {
        let frame = lease["frame"].as_u64().unwrap() as u32;
        if order.last() != Some(&frame) {
            order.push(frame);
        }
        let (png, sums) = render(&prepared, scene.frame_time(frame), &lease["rect"]);
        assert_eq!(server.upload(&lease, png, sums).status(), StatusCode::OK);
    }
    let status = wait_done(&server, id);
    let (started, ended) = (
        status["started"].as_f64().unwrap(),
        status["ended"].as_f64().unwrap(),
    );
    assert!(ended >= started);
    assert_eq!(status["duration_seconds"].as_f64(), Some(ended - started));

    let timeline: Value = server
        .get(&format!("/v1/jobs/{id}/timeline"), c)
        .json()
        .unwrap();
    assert_eq!(timeline["job"], id);
    let frames = timeline["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 5);
    for (f, entry) in frames.iter().enumerate() {
        assert_eq!(entry["frame"], f);
        let dispatch = entry["dispatch"].as_u64().unwrap() as usize;
        assert_eq!(order[dispatch], f as u32, "dispatch {dispatch}");
        assert_eq!(entry["state"], "done");
        assert_eq!(entry["time"].as_f64(), Some(scene.frame_time(f as u32)));
        let (leased, finished) = (
            entry["first_leased"].as_f64().unwrap(),
            entry["finished"].as_f64().unwrap(),
        );
        assert!(started <= leased && leased <= finished && finished <= ended + 1e-6);
        assert!(entry["wall_seconds"].as_f64().unwrap() > 0.0);
        assert!(entry["cpu_seconds"].as_f64().unwrap() > 0.0);
        assert!(entry["rmse"].is_number(), "{entry}");
    }

    // Filters, with paging.
    let names = |query: &str| -> Vec<Value> {
        let page: Value = server.get(&format!("/v1/jobs?{query}"), c).json().unwrap();
        page["jobs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|j| j["name"].clone())
            .collect()
    };
    assert_eq!(names("state=done"), ["Keyframes at dusk"]);
    assert_eq!(names("state=paused"), ["other"]);
    assert_eq!(names("name=AT%20DUSK"), ["Keyframes at dusk"]);
    assert_eq!(names("name=e"), ["other", "Keyframes at dusk"]);
    let first: Value = server.get("/v1/jobs?name=e&limit=1", c).json().unwrap();
    let next = first["next"].as_str().unwrap();
    assert_eq!(
        names(&format!("name=e&limit=1&after={next}")),
        ["Keyframes at dusk"]
    );
    let r = server.get("/v1/jobs?state=finished", c);
    assert_eq!(r.status(), StatusCode::BAD_REQUEST);
    let body: Value = r.json().unwrap();
    let message = body["error"]["message"].as_str().unwrap();
    assert!(
        message.contains("\"finished\"") && message.contains("queued, running, paused"),
        "{message}"
    );
    assert_eq!(
        error_code(server.get("/v1/jobs?state=done&state=failed", c)),
        (StatusCode::BAD_REQUEST, "bad_request".into())
    );

    // The farm at a glance.
    let farm: Value = server.get("/v1/farm", c).json().unwrap();
    assert_eq!(farm["jobs"]["done"], 1);
    assert_eq!(farm["jobs"]["paused"], 1);
    assert_eq!(farm["jobs"]["failed"], 0);
    assert_eq!(farm["tasks"]["queued"], 1);
    assert_eq!(farm["tasks"]["runnable"], 0);
    assert_eq!(farm["tasks"]["leased"], 0);
    assert_eq!(
        farm["workers"]["idle"].as_i64().unwrap() + farm["workers"]["offline"].as_i64().unwrap(),
        1
    );
    let minutes = farm["tiles_per_minute"].as_array().unwrap();
    assert_eq!(minutes.len(), 60);
    let tiles: i64 = minutes.iter().map(|m| m[1].as_i64().unwrap()).sum();
    assert_eq!(tiles, 5 * 2);
    let recent = farm["recent_frames"].as_array().unwrap();
    assert_eq!(recent.len(), 5);
    assert_eq!(recent[0]["frame"], order[4]);
    assert_eq!(recent[0]["name"], "Keyframes at dusk");
    assert_eq!(
        recent[0]["thumbnail_url"],
        format!("/v1/jobs/{id}/frames/{}/thumbnail?generation=0", order[4])
    );
    // Client routes: a worker token is refused; an unknown job is 404.
    assert_eq!(
        server.get("/v1/farm", &server.worker).status(),
        StatusCode::FORBIDDEN
    );
    assert_eq!(
        error_code(server.get("/v1/jobs/999/plan", c)),
        (StatusCode::NOT_FOUND, "not_found".into())
    );
    assert_eq!(
        error_code(server.get("/v1/jobs/999/timeline", c)),
        (StatusCode::NOT_FOUND, "not_found".into())
    );
    drop(server);
    std::fs::remove_dir_all(dir).unwrap();
}
