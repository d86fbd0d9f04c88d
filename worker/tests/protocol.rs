//! The worker against a fake coordinator: the calls it makes, in order,
//! and what it does with each kind of answer.

use std::net::TcpListener;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use serde_json::json;

use crate::util::*;

const EXIT: Duration = Duration::from_secs(60);

#[test]
fn a_tile_is_rendered_and_uploaded_byte_identical_to_a_local_render() {
    let scene = minimal_scene(32, 32);
    let rect = [16, 0, 16, 16];
    let fake = Fake::start(one_task(scene.clone(), rect, vec![]));
    let dir = temp_dir("upload");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");

    let lease = &fake.calls("POST", "/v1/lease")[0];
    let body = lease.json();
    assert_eq!(body["worker"], "test-worker");
    assert_eq!(body["build"], dusk_renderer::BUILD);
    assert!(
        body.get("tags").is_none(),
        "no tags, no field: older coordinators refuse unknown fields"
    );

    let uploads = fake.calls("PUT", "/v1/tasks/1/tile");
    assert_eq!(uploads.len(), 1, "{log}");
    let tile = &uploads[0];
    assert_eq!(tile.header("content-type"), Some("image/png"));
    let (expected, sums) = local_render(&scene, None, rect);
    assert_eq!(tile.param("epoch"), Some("3"));
    assert_eq!(tile.param("pixels"), Some("256"));
    assert_eq!(tile.param("passes"), Some(sums.passes.to_string().as_str()));
    assert_eq!(
        tile.param("variance"),
        Some(sums.variance.to_string().as_str())
    );
    for p in ["wall_seconds", "cpu_seconds"] {
        let s: f64 = tile.param(p).unwrap().parse().unwrap();
        assert!(s >= 0.0 && s.is_finite(), "{p}={s}");
    }
    let png = image::load_from_memory(&tile.body).unwrap();
    assert_eq!((png.width(), png.height()), (16, 16));
    assert_eq!(tile.body, expected);
    assert!(log.contains("tile uploaded"), "{log}");
    assert!(log.contains("rect=16,0,16,16"), "{log}");
}

#[test]
fn a_worker_asks_for_work_with_its_tags() {
    let fake = Fake::start(|_| Reply::no_content());
    let dir = temp_dir("tags");
    let (status, log) =
        worker(&fake.url(), &dir, &["--once", "--tags", "fast,big-memory"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let body = fake.calls("POST", "/v1/lease")[0].json();
    assert_eq!(body["tags"], json!(["big-memory", "fast"]));
    let (status, log) = worker(&fake.url(), &dir, &["--once", "--tags", "Big Memory"]).wait(EXIT);
    assert!(!status.success() && log.contains("Big Memory"), "{log}");
}

#[test]
fn mesh_assets_are_downloaded_verified_and_shared_through_the_cache() {
    let obj = std::fs::read(scenes().join("assets/torus_lowpoly.obj")).unwrap();
    let name = sha256(&obj);
    let mut scene = minimal_scene(16, 16);
    scene["root"]["children"] = json!([{ "type": "mesh", "mesh": name, "mat": "red" }]);
    let rect = [0, 0, 16, 16];
    let dir = temp_dir("assets");

    let fake = Fake::start(one_task(
        scene.clone(),
        rect,
        vec![(name.clone(), obj.clone())],
    ));
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("GET", &format!("/v1/assets/{name}")).len(), 1);
    assert_eq!(std::fs::read(dir.join("cache").join(&name)).unwrap(), obj);
    let upload = &fake.calls("PUT", "/v1/tasks/1/tile")[0];
    assert_eq!(
        upload.body,
        local_render(&scene, Some(&dir.join("cache")), rect).0
    );

    // A second worker on the machine finds the mesh in the cache.
    let again = Fake::start(one_task(scene, rect, vec![]));
    let (status, log) = worker(&again.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert!(again.calls("GET", &format!("/v1/assets/{name}")).is_empty());
    assert_eq!(again.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
}

#[test]
fn a_cached_mesh_that_cannot_be_read_gives_the_task_back() {
    // Job 7 puts the mesh in the cache, verified by this process; before
    // job 8 (the same mesh) is leased its file turns into something that
    // cannot be read, as if another worker had replaced it after the
    // lookup. That is this machine's trouble, not the job's: the task goes
    // back to the queue, unfailed.
    let obj = std::fs::read(scenes().join("assets/torus_lowpoly.obj")).unwrap();
    let name = sha256(&obj);
    let mut scene = minimal_scene(16, 16);
    scene["root"]["children"] = json!([{ "type": "mesh", "mesh": name, "mat": "red" }]);
    let dir = temp_dir("unreadable");
    let cached = dir.join("cache").join(&name);
    let leases = AtomicU32::new(0);
    let fake = Fake::start(
        move |r: &Request| match (r.method.as_str(), r.path.as_str()) {
            ("POST", "/v1/lease") => match leases.fetch_add(1, Ordering::SeqCst) {
                0 => lease(1, 7, [0, 0, 16, 16], 3, 30.0),
                1 => {
                    std::fs::remove_file(&cached).unwrap();
                    std::fs::create_dir(&cached).unwrap();
                    lease(2, 8, [0, 0, 16, 16], 3, 30.0)
                }
                _ => Reply::no_content(),
            },
            ("GET", "/v1/jobs/7/scene" | "/v1/jobs/8/scene") => Reply::json(200, scene.clone()),
            ("GET", path) if path.ends_with(name.as_str()) => Reply::bytes(obj.clone()),
            ("PUT", "/v1/tasks/1/tile") => Reply::json(200, json!({"frame_done": false})),
            ("POST", path) if path.ends_with("/heartbeat") => {
                Reply::json(200, json!({"lease_seconds": 30.0}))
            }
            ("POST", path) if path.ends_with("/fail") || path.ends_with("/release") => Reply::ok(),
            _ => Reply::error(404, "not_found", "no such route"),
        },
    );
    // Not `--once`: that would stop after the first task.
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("POST", "/v1/tasks/2/release", EXIT);
    running.terminate();
    let (status, log) = running.wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert_eq!(fake.calls("POST", "/v1/tasks/2/release").len(), 1, "{log}");
    assert!(fake.calls("POST", "/v1/tasks/2/fail").is_empty(), "{log}");
    assert!(log.contains("cannot read the cached asset"), "{log}");
}

/// The one failure report, after checking nothing was uploaded.
fn failure(fake: &Fake) -> serde_json::Value {
    assert!(fake.calls("PUT", "/v1/tasks/1/tile").is_empty());
    let fails = fake.calls("POST", "/v1/tasks/1/fail");
    assert_eq!(fails.len(), 1);
    let body = fails[0].json();
    assert_eq!(body["epoch"], 3);
    assert_eq!(body["worker"], "test-worker");
    body
}

#[test]
fn a_malformed_mesh_fails_the_task_with_the_renderers_message() {
    let obj = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n".to_vec();
    let name = sha256(&obj);
    let mut scene = minimal_scene(16, 16);
    scene["root"]["children"] = json!([{ "children": [{ "type": "mesh", "mesh": name }] }]);
    let fake = Fake::start(one_task(scene, [0, 0, 16, 16], vec![(name.clone(), obj)]));
    let dir = temp_dir("badmesh");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let message = failure(&fake)["message"].as_str().unwrap().to_string();
    assert!(
        message.starts_with("root.children[0].children[0].mesh: mesh ")
            && message.contains(&name)
            && message.contains("malformed OBJ"),
        "{message}"
    );
}

#[test]
fn an_invalid_scene_fails_the_task_naming_the_json_path() {
    let mut scene = minimal_scene(16, 16);
    scene["root"]["children"][0]["mat"] = json!("glas");
    let fake = Fake::start(one_task(scene, [0, 0, 16, 16], vec![]));
    let dir = temp_dir("badscene");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let message = failure(&fake)["message"].as_str().unwrap().to_string();
    assert!(message.starts_with("root.children[0].mat"), "{message}");
}

#[test]
fn an_asset_that_does_not_match_its_hash_is_refused() {
    let name = sha256(b"the uploaded mesh");
    let mut scene = minimal_scene(16, 16);
    scene["root"]["children"] = json!([{ "type": "mesh", "mesh": name }]);
    let served = vec![(name.clone(), b"something else".to_vec())];
    let fake = Fake::start(one_task(scene, [0, 0, 16, 16], served));
    let dir = temp_dir("mismatch");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let message = failure(&fake)["message"].as_str().unwrap().to_string();
    assert!(message.contains("hash to"), "{message}");
    assert!(!dir.join("cache").join(&name).exists());
}

#[test]
fn a_mesh_path_that_is_not_a_hash_is_never_opened() {
    let mut scene = minimal_scene(16, 16);
    // As a scene would read if the coordinator had not rewritten it.
    scene["root"]["children"] = json!([{ "type": "mesh", "mesh": "assets/torus.obj" }]);
    let fake = Fake::start(one_task(scene, [0, 0, 16, 16], vec![]));
    let dir = temp_dir("traversal");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let message = failure(&fake)["message"].as_str().unwrap().to_string();
    assert!(
        message
            .starts_with("root.children[0].mesh: mesh \"assets/torus.obj\" is not an asset name"),
        "{message}"
    );
    assert!(
        fake.requests()
            .iter()
            .all(|r| !r.path.starts_with("/v1/assets"))
    );
}

#[test]
fn an_empty_queue_ends_a_once_worker() {
    let fake = Fake::start(|_: &Request| Reply::no_content());
    let dir = temp_dir("empty");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.requests().len(), 1);
}

#[test]
fn an_idle_worker_backs_off_between_leases() {
    let fake = Fake::start(|_: &Request| Reply::no_content());
    let dir = temp_dir("backoff");
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("POST", "/v1/lease", EXIT);
    std::thread::sleep(Duration::from_millis(1500));
    running.terminate();
    let (status, log) = running.wait(EXIT);
    assert!(status.success(), "{log}");
    // Leases at 0, 0.2, 0.6 and 1.4 s; the next would be at 3 s.
    let leases = fake.calls("POST", "/v1/lease").len();
    assert!((3..=5).contains(&leases), "{leases} leases:\n{log}");
}

#[test]
fn a_stale_lease_drops_the_result() {
    let fake = Fake::start(|r: &Request| match (r.method.as_str(), r.path.as_str()) {
        ("POST", "/v1/lease") => lease(1, 7, [0, 0, 16, 16], 3, 0.15),
        ("GET", "/v1/jobs/7/scene") => {
            // Long enough for a few 50 ms heartbeats.
            std::thread::sleep(Duration::from_millis(500));
            Reply::json(200, minimal_scene(16, 16))
        }
        ("POST", "/v1/tasks/1/heartbeat") => {
            Reply::error(409, "stale_lease", "task 1 epoch 3 is not live")
        }
        _ => Reply::ok(),
    });
    let dir = temp_dir("stale");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert!(!fake.calls("POST", "/v1/tasks/1/heartbeat").is_empty());
    assert!(fake.calls("PUT", "/v1/tasks/1/tile").is_empty(), "{log}");
    assert!(fake.calls("POST", "/v1/tasks/1/fail").is_empty(), "{log}");
    assert!(log.contains("no longer ours"), "{log}");
}

#[test]
fn heartbeats_come_while_the_task_is_worked_on() {
    let fake = Fake::start(|r: &Request| match (r.method.as_str(), r.path.as_str()) {
        ("POST", "/v1/lease") => lease(1, 7, [0, 0, 16, 16], 3, 0.3),
        ("GET", "/v1/jobs/7/scene") => {
            std::thread::sleep(Duration::from_millis(500));
            Reply::json(200, minimal_scene(16, 16))
        }
        ("POST", "/v1/tasks/1/heartbeat") => Reply::json(200, json!({"lease_seconds": 0.3})),
        ("PUT", "/v1/tasks/1/tile") => Reply::json(200, json!({"frame_done": true})),
        _ => Reply::error(404, "not_found", "no such route"),
    });
    let dir = temp_dir("heartbeat");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let beats = fake.calls("POST", "/v1/tasks/1/heartbeat");
    assert!(beats.len() >= 2, "{} heartbeats:\n{log}", beats.len());
    assert_eq!(beats[0].json(), json!({"epoch": 3}));
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 1);
}

#[test]
fn an_upload_that_gets_no_good_answer_is_retried() {
    let puts = AtomicU32::new(0);
    let inner = one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]);
    let fake = Fake::start(move |r: &Request| {
        if r.is("PUT", "/v1/tasks/1/tile") && puts.fetch_add(1, Ordering::SeqCst) == 0 {
            return Reply::error(503, "internal", "database is locked");
        }
        inner(r)
    });
    let dir = temp_dir("retry");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let uploads = fake.calls("PUT", "/v1/tasks/1/tile");
    assert_eq!(uploads.len(), 2, "{log}");
    assert_eq!(uploads[0].body, uploads[1].body);
    assert!(log.contains("database is locked"), "{log}");
}

/// The coordinator recorded the first upload but its answer was lost (it
/// died): its heartbeats then refuse the finished lease, and only the
/// retried upload can say the tile went in.
#[test]
fn an_upload_whose_answer_was_lost_is_retried_and_acknowledged() {
    let puts = AtomicU32::new(0);
    let fake = Fake::start(
        move |r: &Request| match (r.method.as_str(), r.path.as_str()) {
            ("POST", "/v1/lease") => lease(1, 7, [0, 0, 16, 16], 3, 0.15),
            ("GET", "/v1/jobs/7/scene") => Reply::json(200, minimal_scene(16, 16)),
            ("PUT", "/v1/tasks/1/tile") => {
                if puts.fetch_add(1, Ordering::SeqCst) == 0 {
                    // Long enough for a refused 50 ms heartbeat.
                    std::thread::sleep(Duration::from_millis(300));
                    Reply::error(503, "internal", "shutting down")
                } else {
                    Reply::json(200, json!({"frame_done": false, "already_accepted": true}))
                }
            }
            ("POST", "/v1/tasks/1/heartbeat") if puts.load(Ordering::SeqCst) > 0 => {
                Reply::error(409, "stale_lease", "task 1 epoch 3 is not live")
            }
            ("POST", "/v1/tasks/1/heartbeat") => Reply::json(200, json!({"lease_seconds": 0.15})),
            _ => Reply::no_content(),
        },
    );
    let dir = temp_dir("lost-answer");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 2, "{log}");
    assert!(log.contains("already_accepted=true"), "{log}");
    assert!(log.contains("tile uploaded"), "{log}");
    assert!(!log.contains("no longer ours"), "{log}");
    assert!(fake.calls("POST", "/v1/tasks/1/fail").is_empty(), "{log}");
}

#[test]
fn a_coordinator_that_starts_late_is_waited_for() {
    let port = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = port.local_addr().unwrap();
    drop(port);
    let dir = temp_dir("late");
    let running = worker(&format!("http://{addr}"), &dir, &["--once"]);
    std::thread::sleep(Duration::from_millis(800));
    let fake = Fake::start_on(
        TcpListener::bind(addr).unwrap(),
        one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]),
    );
    let (status, log) = running.wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert!(log.contains("asking again"), "{log}");
}

#[test]
fn a_wrong_token_stops_the_worker() {
    let fake = Fake::start(|_: &Request| Reply::no_content());
    let dir = temp_dir("token");
    let running = worker_with_token(&fake.url(), &dir, "not-the-token", &[]);
    let (status, log) = running.wait(EXIT);
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("does not accept this worker's token"), "{log}");
}

#[test]
fn a_drain_answer_makes_the_worker_exit_after_its_task() {
    // The first lease is a task whose heartbeats ask for a drain; the
    // next lease request is answered with the drain itself.
    let scene = minimal_scene(32, 32);
    let tasks = one_task(scene, [0, 0, 16, 16], vec![]);
    let leases = AtomicU32::new(0);
    let fake = Fake::start(move |r| match (r.method.as_str(), r.path.as_str()) {
        ("POST", "/v1/lease") if leases.fetch_add(1, Ordering::SeqCst) > 0 => {
            Reply::json(200, json!({"drain": true}))
        }
        ("POST", "/v1/tasks/1/heartbeat") => {
            Reply::json(200, json!({"lease_seconds": 30.0, "drain": true}))
        }
        _ => tasks(r),
    });
    let dir = temp_dir("drain");
    let (status, log) = worker(&fake.url(), &dir, &[]).wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert!(log.contains("drained"), "{log}");
    let leases = fake.calls("POST", "/v1/lease");
    assert_eq!(leases.len(), 2, "{log}");
    let body = leases[0].json();
    assert_eq!(body["features"], json!(["drain", "formats"]));
    assert!(
        body["host"].as_str().is_some_and(|h| !h.is_empty()),
        "{body}"
    );
}

#[test]
fn a_coordinator_older_than_host_and_features_is_asked_without_them() {
    let fake = Fake::start(|r| {
        if r.json().get("host").is_some() || r.json().get("features").is_some() {
            Reply::error(
                400,
                "bad_request",
                "body: unknown field `host`, expected one of `worker`, `build`, `tags`, `wait_seconds`",
            )
        } else {
            Reply::no_content()
        }
    });
    let dir = temp_dir("legacy");
    let (status, log) = worker(&fake.url(), &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");
    let leases = fake.calls("POST", "/v1/lease");
    assert_eq!(leases.len(), 2, "{log}");
    let second = leases[1].json();
    assert!(second.get("host").is_none() && second.get("features").is_none());
    assert!(log.contains("older than the lease request's host"), "{log}");
}
