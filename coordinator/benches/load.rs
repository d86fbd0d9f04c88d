//! The coordinator alone under a synthetic load: many simulated workers on
//! loopback leasing tiny tasks and uploading 16×16 tiles as fast as they
//! can, against a real server with its real database (fsync and all).
//! Reports tasks completed per second and lease latency percentiles.
//!
//! `cargo bench -p dusk-coordinator --bench load -- [--workers 32] [--tasks 4000]`

use std::path::Path;
use std::time::{Duration, Instant};

use dusk_coordinator::routes::router;
use dusk_coordinator::server::{Config, open};
use dusk_coordinator::state::Settings;
use serde_json::{Value, json};

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn percentile(sorted: &[Duration], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i].as_secs_f64() * 1e3
}

fn main() {
    let workers = arg("--workers", 32);
    let tasks = arg("--tasks", 4000);
    let dir = std::env::temp_dir().join(format!("dusk-load-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async move {
        let config = Config::local(dir.clone(), "127.0.0.1:0".parse().unwrap(), Settings::default());
        let state = open(&config).await.unwrap();
        let listener = tokio::net::TcpListener::bind(config.listen).await.unwrap();
        let url = format!("http://{}", listener.local_addr().unwrap());
        tokio::spawn(async move { axum::serve(listener, router(state)).await.unwrap() });
        let read = |f: &str| std::fs::read_to_string(dir.join(f)).unwrap().trim().to_string();
        let (client_token, worker_token) = (read("client.token"), read("worker.token"));

        let scene_file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/minimal.json");
        let scene: Value =
            serde_json::from_str(&std::fs::read_to_string(scene_file).unwrap()).unwrap();
        let http = reqwest::Client::new();
        let submitted: Value = http
            .post(format!("{url}/v1/jobs"))
            .bearer_auth(&client_token)
            .json(&json!({
                "scene": scene,
                "overrides": {"width": 16, "height": 16, "numFrames": tasks, "timeIncrement": 0.001},
                "name": "load",
            }))
            .send()
            .await
            .unwrap()
            .json()
            .await
            .unwrap();
        assert!(submitted["id"].is_i64(), "{submitted}");
        let tile = dusk_renderer::film::encode_png(16, 16, &[40; 16 * 16 * 3]).unwrap();

        let started = Instant::now();
        let mut handles = Vec::new();
        for w in 0..workers {
            let (http, url, token, tile) =
                (http.clone(), url.clone(), worker_token.clone(), tile.clone());
            handles.push(tokio::spawn(async move {
                let mut latencies = Vec::new();
                loop {
                    let t = Instant::now();
                    let r = http
                        .post(format!("{url}/v1/lease"))
                        .bearer_auth(&token)
                        .json(&json!({"worker": format!("sim-{w}"), "build": dusk_renderer::BUILD}))
                        .send()
                        .await
                        .unwrap();
                    latencies.push(t.elapsed());
                    if r.status() == reqwest::StatusCode::NO_CONTENT {
                        return latencies;
                    }
                    let lease: Value = r.json().await.unwrap();
                    let put = http
                        .put(format!(
                            "{url}/v1/tasks/{}/tile?epoch={}&wall_seconds=0&cpu_seconds=0&variance=0&pixels=0&passes=1",
                            lease["task"], lease["epoch"]
                        ))
                        .bearer_auth(&token)
                        .body(tile.clone())
                        .send()
                        .await
                        .unwrap();
                    assert!(put.status().is_success(), "{}", put.text().await.unwrap());
                }
            }));
        }
        let mut latencies = Vec::new();
        for h in handles {
            latencies.extend(h.await.unwrap());
        }
        let wall = started.elapsed().as_secs_f64();
        latencies.sort_unstable();
        println!(
            "{workers} simulated workers, {tasks} tasks (16×16 frames): {:.0} tasks leased+completed/s; lease latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} leases)",
            tasks as f64 / wall,
            percentile(&latencies, 0.5),
            percentile(&latencies, 0.99),
            percentile(&latencies, 1.0),
            latencies.len()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    });
}
