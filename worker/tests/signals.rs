//! SIGTERM: the first finishes the task in hand, the second gives it back.

use std::time::Duration;

use crate::util::*;

const EXIT: Duration = Duration::from_secs(60);

#[test]
fn a_signal_while_idle_stops_at_once() {
    let fake = Fake::start(|_: &Request| Reply::no_content());
    let dir = temp_dir("idle-signal");
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("POST", "/v1/lease", EXIT);
    running.terminate();
    let (status, log) = running.wait(Duration::from_secs(5));
    assert!(status.success(), "{log}");
}

#[test]
fn a_signal_during_the_long_poll_stops_at_once() {
    // A coordinator that holds the lease request far longer than the test.
    let fake = Fake::start(|r: &Request| {
        if r.is("POST", "/v1/lease") {
            std::thread::sleep(Duration::from_secs(30));
        }
        Reply::no_content()
    });
    let dir = temp_dir("poll-signal");
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("POST", "/v1/lease", EXIT);
    running.terminate();
    let (status, log) = running.wait(Duration::from_secs(5));
    assert!(status.success(), "{log}");
}

/// A coordinator whose scene takes `delay` to arrive, so that a signal
/// comes while the task is in hand.
fn slow_scene(delay: Duration) -> impl Fn(&Request) -> Reply + Send + Sync + 'static {
    let inner = one_task(minimal_scene(16, 16), [0, 0, 16, 16], vec![]);
    move |r: &Request| {
        if r.is("GET", "/v1/jobs/7/scene") {
            std::thread::sleep(delay);
        }
        inner(r)
    }
}

#[test]
fn a_signal_while_working_finishes_and_uploads_the_task() {
    let fake = Fake::start(slow_scene(Duration::from_millis(800)));
    let dir = temp_dir("finish-signal");
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("GET", "/v1/jobs/7/scene", EXIT);
    running.terminate();
    let (status, log) = running.wait(EXIT);
    assert!(status.success(), "{log}");
    assert_eq!(fake.calls("PUT", "/v1/tasks/1/tile").len(), 1, "{log}");
    assert!(fake.calls("POST", "/v1/tasks/1/release").is_empty());
    assert_eq!(
        fake.calls("POST", "/v1/lease").len(),
        1,
        "no lease after the signal"
    );
}

#[test]
fn a_second_signal_releases_the_task_and_exits_now() {
    let fake = Fake::start(slow_scene(Duration::from_secs(20)));
    let dir = temp_dir("abandon-signal");
    let running = worker(&fake.url(), &dir, &[]);
    fake.wait_for("GET", "/v1/jobs/7/scene", EXIT);
    running.terminate();
    std::thread::sleep(Duration::from_millis(200));
    running.terminate();
    let (status, log) = running.wait(Duration::from_secs(10));
    assert_eq!(status.code(), Some(130), "{log}");
    let releases = fake.calls("POST", "/v1/tasks/1/release");
    assert_eq!(releases.len(), 1, "{log}");
    assert_eq!(releases[0].json(), serde_json::json!({"epoch": 3}));
    assert!(fake.calls("PUT", "/v1/tasks/1/tile").is_empty());
}
