//! Several coordinators in `--coordinator`: a request that gets no answer
//! or a 5xx from one goes to the next, later requests start from the one
//! that answered, and a 4xx is final.

use std::net::TcpListener;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use serde_json::json;

use crate::util::*;

const EXIT: Duration = Duration::from_secs(60);

/// A loopback URL nothing listens on: connections to it are refused.
fn closed_port() -> String {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    drop(listener);
    format!("http://{addr}")
}

/// The method and path of every request, for messages.
fn seen(fake: &Fake) -> Vec<String> {
    fake.requests()
        .iter()
        .map(|r| format!("{} {}", r.method, r.path))
        .collect()
}

/// Whether the log has an info line saying a request went from `from` to
/// `to`.
fn failed_over(log: &str, from: &str, to: &str) -> bool {
    log.lines().any(|l| {
        l.contains(" INFO ") && l.contains(&format!("coordinator {from} failed")) && l.contains(to)
    })
}

#[test]
fn a_first_coordinator_that_refuses_connections_is_failed_over() {
    let closed = closed_port();
    let scene = minimal_scene(16, 16);
    let rect = [0, 0, 16, 16];
    let second = Fake::start(one_task(scene.clone(), rect, vec![]));
    let dir = temp_dir("failover-refused");
    let list = format!("{closed},{}", second.url());
    let (status, log) = worker(&list, &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");

    let leases = second.calls("POST", "/v1/lease");
    assert_eq!(leases.len(), 1, "{log}");
    assert_eq!(leases[0].json()["wait_seconds"], 5.0, "the long poll");
    let uploads = second.calls("PUT", "/v1/tasks/1/tile");
    assert_eq!(uploads.len(), 1, "{log}");
    assert_eq!(uploads[0].body, local_render(&scene, None, rect).0);
    assert!(failed_over(&log, &closed, &second.url()), "{log}");
}

#[test]
fn a_first_coordinator_that_answers_503_is_failed_over() {
    let first = Fake::start(|_: &Request| Reply::error(503, "internal", "database is locked"));
    let second = Fake::start(one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]));
    let dir = temp_dir("failover-503");
    let list = format!("{},{}", first.url(), second.url());
    let (status, log) = worker(&list, &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");

    assert_eq!(seen(&first), ["POST /v1/lease"], "{log}");
    assert_eq!(second.calls("POST", "/v1/lease").len(), 1, "{log}");
    assert_eq!(second.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert!(failed_over(&log, &first.url(), &second.url()), "{log}");
    assert!(log.contains("database is locked"), "{log}");
}

/// A `409 stale_lease` is the farm's answer, not one replica's fault: the
/// result is dropped and the upload never goes to the second coordinator.
/// The next lease, answered 503 by the first, does go there, so failover
/// is at work in this very run.
#[test]
fn a_4xx_is_not_failed_over() {
    let leases = AtomicU32::new(0);
    let first = Fake::start(
        move |r: &Request| match (r.method.as_str(), r.path.as_str()) {
            ("POST", "/v1/lease") => {
                if leases.fetch_add(1, Ordering::SeqCst) == 0 {
                    lease(1, 7, [0, 0, 16, 16], 3, 30.0)
                } else {
                    Reply::error(503, "internal", "shutting down")
                }
            }
            ("GET", "/v1/jobs/7/scene") => Reply::json(200, minimal_scene(16, 16)),
            ("PUT", "/v1/tasks/1/tile") => {
                Reply::error(409, "stale_lease", "task 1 epoch 3 is not live")
            }
            _ => Reply::error(404, "not_found", "no such route"),
        },
    );
    let second = Fake::start(|r: &Request| {
        if r.is("POST", "/v1/lease") {
            Reply::no_content()
        } else {
            Reply::ok()
        }
    });
    let dir = temp_dir("failover-409");
    let list = format!("{},{}", first.url(), second.url());
    // Not `--once`: the lease after the dropped result is the proof.
    let running = worker(&list, &dir, &[]);
    second.wait_for("POST", "/v1/lease", EXIT);
    running.terminate();
    let (status, log) = running.wait(EXIT);
    assert!(status.success(), "{log}");

    assert_eq!(first.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert!(log.contains("no longer ours"), "{log}");
    assert!(
        second.requests().iter().all(|r| r.is("POST", "/v1/lease")),
        "the second coordinator saw {:?}\n{log}",
        seen(&second)
    );
    assert!(
        !failed_over(&log, &first.url(), "/v1/tasks/1/tile"),
        "{log}"
    );
}

/// After one failed lease on the first coordinator, every later request,
/// the heartbeat thread's too, goes straight to the second, although the
/// first would now answer them.
#[test]
fn requests_stick_to_the_coordinator_that_answered() {
    let asked = AtomicU32::new(0);
    let working = one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]);
    let first = Fake::start(move |r: &Request| {
        if asked.fetch_add(1, Ordering::SeqCst) == 0 {
            Reply::error(503, "internal", "starting up")
        } else {
            working(r)
        }
    });
    let inner = one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]);
    let second = Fake::start(
        move |r: &Request| match (r.method.as_str(), r.path.as_str()) {
            // A short lease and a slow scene: heartbeats meanwhile.
            ("POST", "/v1/lease") => lease(1, 7, [0, 0, 16, 16], 3, 0.15),
            ("GET", "/v1/jobs/7/scene") => {
                std::thread::sleep(Duration::from_millis(400));
                inner(r)
            }
            _ => inner(r),
        },
    );
    let dir = temp_dir("failover-sticky");
    let list = format!("{},{}", first.url(), second.url());
    let (status, log) = worker(&list, &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");

    assert_eq!(seen(&first), ["POST /v1/lease"], "{log}");
    assert_eq!(second.calls("POST", "/v1/lease").len(), 1, "{log}");
    assert_eq!(second.calls("GET", "/v1/jobs/7/scene").len(), 1, "{log}");
    assert!(
        !second.calls("POST", "/v1/tasks/1/heartbeat").is_empty(),
        "{:?}\n{log}",
        seen(&second)
    );
    assert_eq!(second.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    let switches = log.lines().filter(|l| l.contains("failing over")).count();
    assert_eq!(switches, 1, "one switch, logged once:\n{log}");
}

/// A tile upload that the first coordinator fails goes to the second with
/// the same bytes.
#[test]
fn an_upload_is_failed_over_with_its_bytes() {
    let scene = minimal_scene(32, 32);
    let rect = [16, 16, 16, 16];
    let working = one_task(scene.clone(), rect, vec![]);
    let first = Fake::start(move |r: &Request| {
        if r.is("PUT", "/v1/tasks/1/tile") {
            Reply::error(500, "internal", "disk full")
        } else {
            working(r)
        }
    });
    let second = Fake::start(|r: &Request| {
        if r.is("PUT", "/v1/tasks/1/tile") {
            Reply::json(200, json!({"frame_done": true}))
        } else {
            Reply::error(404, "not_found", "no such route")
        }
    });
    let dir = temp_dir("failover-upload");
    let list = format!("{},{}", first.url(), second.url());
    let (status, log) = worker(&list, &dir, &["--once"]).wait(EXIT);
    assert!(status.success(), "{log}");

    let expected = local_render(&scene, None, rect).0;
    let tried = first.calls("PUT", "/v1/tasks/1/tile");
    let uploaded = second.calls("PUT", "/v1/tasks/1/tile");
    assert_eq!((tried.len(), uploaded.len()), (1, 1), "{log}");
    assert_eq!(tried[0].body, expected);
    assert_eq!(uploaded[0].body, expected);
    assert_eq!(uploaded[0].query, tried[0].query);
    assert!(log.contains("frame_done=true"), "{log}");
    assert_eq!(seen(&second), ["PUT /v1/tasks/1/tile"], "{log}");
}
