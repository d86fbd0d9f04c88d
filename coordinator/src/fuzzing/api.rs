//! The API's path and query parsing, through the whole router.
//!
//! Paths and queries are parsed by axum's routing and extractors and by
//! each route (`body::id` for ids, `serde_urlencoded` for queries, the
//! pagination's cursors, a frame's `.png`/`.exr` suffix, an asset's hash),
//! so the request goes through [`router`] itself, over a small farm in
//! memory: one job of one frame in two tiles, one of them leased, so that
//! ids and leases that exist are found and their routes run to the end.
//!
//! Only requests that change nothing are sent (`GET`, `HEAD`, and `PUT`
//! with an empty body, which no upload accepts), so every input meets the
//! same farm.

use std::future::poll_fn;
use std::path::Path;
use std::sync::{Arc, OnceLock};

use axum::Router;
use axum::body::Body;
use axum::http::{Method, Request, header};
use tokio::runtime::Runtime;
use tower_service::Service;

use crate::auth::Tokens;
use crate::objects::{LocalObjects, Objects};
use crate::routes::router;
use crate::state::{AppState, Settings};
use crate::store::{NewJob, SqliteStore, Store, TileSplit, WorkerId};

/// The largest error body read back.
const ERROR_BODY: usize = 1 << 20;

/// A request line, `METHOD ROLE TARGET` (UTF-8): `ROLE` is `c` for the
/// client's token, `w` for the worker's, `-` for none; `TARGET` is the
/// path and query. The answer must not be a server error, and every error
/// is the API's JSON error body (coordinator/API.md, "Errors").
pub fn query_and_path(data: &[u8]) {
    let Some(request) = request(data) else {
        return;
    };
    let method = request.method().clone();
    let farm = farm();
    let mut service = farm.router.clone();
    farm.runtime.block_on(async {
        let _ = poll_fn(|cx| Service::<Request<Body>>::poll_ready(&mut service, cx)).await;
        let response = match service.call(request).await {
            Ok(response) => response,
            Err(never) => match never {},
        };
        let status = response.status();
        assert!(
            !status.is_server_error(),
            "{}: answered {status}",
            String::from_utf8_lossy(data)
        );
        if status.is_client_error() && method != Method::HEAD {
            let bytes = axum::body::to_bytes(response.into_body(), ERROR_BODY)
                .await
                .expect("an error body is small");
            let body: serde_json::Value = serde_json::from_slice(&bytes).unwrap_or_default();
            assert!(
                body["error"]["code"].is_string() && body["error"]["message"].is_string(),
                "{}: answered {status} without the API's error body: {:?}",
                String::from_utf8_lossy(data),
                String::from_utf8_lossy(&bytes)
            );
        }
    });
}

/// The request `data` names, if it is one the farm may be sent.
fn request(data: &[u8]) -> Option<Request<Body>> {
    let line = std::str::from_utf8(data).ok()?;
    let mut fields = line.splitn(3, ' ');
    let method = match fields.next()? {
        "GET" => Method::GET,
        "HEAD" => Method::HEAD,
        "PUT" => Method::PUT,
        _ => return None,
    };
    let token = match fields.next()? {
        "c" => Some(&farm().client),
        "w" => Some(&farm().worker),
        "-" => None,
        _ => return None,
    };
    let mut request = Request::builder().method(method).uri(fields.next()?);
    if let Some(token) = token {
        request = request.header(header::AUTHORIZATION, format!("Bearer {token}"));
    }
    request.body(Body::empty()).ok()
}

/// The farm every request is sent to, made once a process.
#[derive(Debug)]
struct Farm {
    runtime: Runtime,
    router: Router,
    client: String,
    worker: String,
}

fn farm() -> &'static Farm {
    static FARM: OnceLock<Farm> = OnceLock::new();
    FARM.get_or_init(Farm::open)
}

impl Farm {
    fn open() -> Self {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("a tokio runtime");
        remove_stale_farms();
        let dir = std::env::temp_dir().join(format!("{FARM_PREFIX}{}", std::process::id()));
        let tokens = Tokens::new("client-token".into(), "worker-token".into());
        let state = runtime.block_on(seeded(&dir, tokens.clone()));
        Self {
            runtime,
            router: router(state),
            client: tokens.client,
            worker: tokens.worker,
        }
    }
}

/// The temporary folder of a process's farm objects: this and its id.
const FARM_PREFIX: &str = "dusk-fuzz-api-";

/// Removes the farm folders of processes that have ended (where `/proc`
/// says which are running), so that test runs leave no litter behind.
fn remove_stale_farms() {
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.strip_prefix(FARM_PREFIX)) else {
            continue;
        };
        let running = Path::new("/proc").join(pid).exists();
        if !running && Path::new("/proc/self").exists() {
            let _ = std::fs::remove_dir_all(entry.path());
        }
    }
}

/// A coordinator over an in-memory store and objects in `dir`, holding job
/// 1: one frame of 32×16 in two tiles (tasks 1 and 2), one leased.
async fn seeded(dir: &Path, tokens: Tokens) -> AppState {
    let _ = std::fs::remove_dir_all(dir);
    let store: Arc<dyn Store> = Arc::new(SqliteStore::in_memory().expect("a store in memory"));
    let objects = Objects::Local(LocalObjects::open(dir).expect("an objects folder"));
    let state = AppState::new(
        store,
        objects,
        dir.to_path_buf(),
        tokens,
        Settings::default(),
        "fuzz".into(),
    );
    let job = NewJob {
        name: "fuzz".into(),
        priority: 0,
        frames: vec![(0, 12.0)],
        width: 32,
        height: 16,
        split: TileSplit::Tiles(16),
        max_attempts: 3,
        scene: SCENE.into(),
        client_token: None,
        created: 0.0,
        requires: Vec::new(),
        notify: None,
        submitted_by: None,
        overrides: None,
    };
    state.store.create_job(&job).await.expect("the job queued");
    let worker = WorkerId {
        name: "w",
        build: dusk_renderer::BUILD,
        tags: &[],
        host: None,
        drains: false,
    };
    // A lease that outlives any fuzzing run.
    state
        .store
        .lease(worker, 0.0, 1e12)
        .await
        .expect("a lease")
        .task()
        .expect("a task to lease");
    state
}

/// The seeded job's scene.
const SCENE: &str = r#"{"materials": {"m": {"kd": [0.5, 0.5, 0.5]}},
 "lights": [{"pos": [0, 10, 0], "color": [1, 1, 1]}],
 "camera": {"pos": [0, 0, 5], "dir": [0, 0, -1]},
 "root": {"type": "group", "children": [{"type": "sphere", "mat": "m"}]},
 "render": {"width": 32, "height": 16}}"#;
