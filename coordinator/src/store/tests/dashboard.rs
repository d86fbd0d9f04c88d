//! The dashboard's reads (store/dashboard.rs), on both stores.

use super::*;
use crate::order::preview_order;
use crate::state::now;
use crate::store::dashboard::{JOB_STATES, JobFilter, TILE_MINUTES, WorkerCounts};

on_both_stores!(
    jobs_are_filtered_by_state_and_name_in_pages,
    a_job_keeps_when_it_started_and_ended,
    a_timeline_shows_each_frame_in_dispatch_order_with_its_times,
    the_farm_overview_counts_jobs_tasks_workers_tiles_and_recent_frames,
);

async fn ids(
    q: &dyn Store,
    (state, name): (Option<&str>, Option<&str>),
    before: Option<i64>,
    limit: usize,
) -> Vec<i64> {
    let filter = JobFilter {
        state: state.map(str::to_owned),
        name: name.map(str::to_owned),
    };
    q.jobs_where(&filter, before, limit)
        .await
        .unwrap()
        .iter()
        .map(|r| r.id)
        .collect()
}

async fn jobs_are_filtered_by_state_and_name_in_pages(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let named = |name: &str| NewJob {
        name: name.into(),
        ..job(1, TileSplit::Frame)
    };
    let a = create(q, &named("City at dusk")).await;
    let b = create(q, &named("forest")).await;
    let c = create(q, &named("night CITY")).await;
    let d = create(q, &named("ünïcity")).await;
    let e = create(q, &named("50% grey")).await;
    q.pause(b).await.unwrap();
    q.cancel(c).await.unwrap();

    assert_eq!(ids(q, (None, None), None, 10).await, [e, d, c, b, a]);
    assert_eq!(ids(q, (None, Some("city")), None, 10).await, [d, c, a]);
    assert_eq!(ids(q, (None, Some("cItY")), None, 10).await, [d, c, a]);
    assert_eq!(ids(q, (Some("paused"), None), None, 10).await, [b]);
    assert_eq!(ids(q, (Some("queued"), None), None, 10).await, [e, d, a]);
    assert_eq!(
        ids(q, (Some("queued"), Some("CITY")), None, 10).await,
        [d, a]
    );
    assert!(ids(q, (Some("done"), None), None, 10).await.is_empty());
    // Pages of a filtered list.
    assert_eq!(ids(q, (None, Some("city")), None, 2).await, [d, c]);
    assert_eq!(ids(q, (None, Some("city")), Some(c), 2).await, [a]);
    assert_eq!(ids(q, (Some("queued"), None), Some(d), 1).await, [a]);
    // The name is a plain substring: no pattern characters.
    assert_eq!(ids(q, (None, Some("%")), None, 10).await, [e]);
    assert!(ids(q, (None, Some("_")), None, 10).await.is_empty());
    // ASCII letters fold; other characters match exactly, on both stores.
    assert_eq!(ids(q, (None, Some("ïC")), None, 10).await, [d]);
    assert!(ids(q, (None, Some("Ï")), None, 10).await.is_empty());
    // The records are whole.
    let paused = q
        .jobs_where(
            &JobFilter {
                state: Some("paused".into()),
                name: None,
            },
            None,
            10,
        )
        .await
        .unwrap();
    assert_eq!(paused, [q.job(b).await.unwrap()]);
    assert_eq!(q.jobs(None, 10).await.unwrap().len(), 5);
}

async fn a_job_keeps_when_it_started_and_ended(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let times = |r: JobRecord| (r.started, r.ended);
    let j = create(q, &job(2, TileSplit::Frame)).await;
    assert_eq!(times(q.job(j).await.unwrap()), (None, None));
    let first = lease(q, "w", 100.0, 10.0).await.unwrap();
    let second = lease(q, "w", 105.0, 10.0).await.unwrap();
    assert_eq!(times(q.job(j).await.unwrap()), (Some(100.0), None));
    let before = now();
    for l in [first, second] {
        complete(q, l.task, l.epoch).await.unwrap();
        q.mark_written(j, l.frame, 0).await.unwrap();
    }
    let r = q.job(j).await.unwrap();
    assert_eq!(r.state, "done");
    let ended = r.ended.expect("a done job has ended");
    assert!(ended >= before && ended <= now(), "{ended}");
    // Requeued, it runs again (no end) and keeps its first start.
    q.requeue(j, &[0], 200.0).await.unwrap();
    assert_eq!(times(q.job(j).await.unwrap()), (Some(100.0), None));
    q.cancel(j).await.unwrap();
    let cancelled = q.job(j).await.unwrap().ended.expect("cancelled");
    assert!(cancelled >= ended && cancelled <= now());
    q.retry(j).await.unwrap();
    assert_eq!(times(q.job(j).await.unwrap()), (Some(100.0), None));
    // A job that fails ends when its last attempt failed.
    let f = create(
        q,
        &NewJob {
            max_attempts: 1,
            priority: 9,
            ..job(1, TileSplit::Frame)
        },
    )
    .await;
    let l = lease(q, "w", 300.0, 10.0).await.unwrap();
    assert_eq!(l.job, f);
    q.fail_with_log(l.task, l.epoch, "w", ("boom", None), 310.0)
        .await
        .unwrap();
    assert_eq!(times(q.job(f).await.unwrap()), (Some(300.0), Some(310.0)));
    // A job cancelled before any lease ended without starting.
    let never = create(q, &job(1, TileSplit::Frame)).await;
    q.cancel(never).await.unwrap();
    let r = q.job(never).await.unwrap();
    assert!(r.started.is_none() && r.ended.is_some(), "{r:?}");
    // The list shows the same.
    let listed = q.jobs(None, 10).await.unwrap();
    let listed_f = listed.iter().find(|r| r.id == f).unwrap();
    assert_eq!(
        (listed_f.started, listed_f.ended),
        (Some(300.0), Some(310.0))
    );
}

async fn a_timeline_shows_each_frame_in_dispatch_order_with_its_times(db: Db) {
    let q = db.open().await;
    let q = &*q;
    // 5 frames of 2×2 tiles.
    let j = create(q, &job(5, TileSplit::Tiles(50))).await;
    let order = preview_order(&[0, 1, 2, 3, 4]);
    let before = now();
    for k in 0..4 {
        let l = lease(q, "w", 10.0 + f64::from(k), 30.0).await.unwrap();
        assert_eq!(l.frame, order[0]);
        complete(q, l.task, l.epoch).await.unwrap();
    }
    q.mark_written(j, order[0], 0).await.unwrap();
    let l = lease(q, "w", 20.0, 30.0).await.unwrap();
    assert_eq!(l.frame, order[1]);

    let t = q.timeline(j).await.unwrap();
    let frames: Vec<u32> = t.iter().map(|f| f.record.frame).collect();
    assert_eq!(frames, [0, 1, 2, 3, 4]);
    for f in &t {
        let position = order.iter().position(|&n| n == f.record.frame).unwrap();
        assert_eq!(f.dispatch, position, "frame {}", f.record.frame);
    }
    let done = &t[order[0] as usize];
    assert_eq!(done.first_leased, Some(10.0));
    let finished = done.finished.expect("the written frame has finished");
    assert!(finished >= before && finished <= now());
    assert!(done.record.written);
    assert_eq!(done.record.tiles_done, 4);
    let started = &t[order[1] as usize];
    assert_eq!((started.first_leased, started.finished), (Some(20.0), None));
    for &n in &order[2..] {
        let f = &t[n as usize];
        assert_eq!((f.first_leased, f.finished), (None, None), "frame {n}");
    }
    assert_eq!(
        q.frames(j, None, usize::MAX).await.unwrap(),
        t.iter().map(|f| f.record.clone()).collect::<Vec<_>>()
    );
    // A requeued frame is unfinished again; its first lease stays.
    q.requeue(j, &[order[0]], 40.0).await.unwrap();
    let again = &q.timeline(j).await.unwrap()[order[0] as usize];
    assert_eq!((again.first_leased, again.finished), (Some(10.0), None));
    assert!(matches!(
        q.timeline(j + 100).await,
        Err(StoreError::NoSuchJob(_))
    ));
}

async fn the_farm_overview_counts_jobs_tasks_workers_tiles_and_recent_frames(db: Db) {
    let q = db.open().await;
    let q = &*q;
    let t = now();
    let a = create(q, &job(4, TileSplit::Frame)).await;
    let b = create(q, &job(2, TileSplit::Frame)).await;
    q.pause(b).await.unwrap();
    // Two of a's frames are done: one accepted two minutes ago, one over
    // an hour ago (out of the tile counts' window).
    let accept = |l: Lease, at: f64| async move {
        q.accept_tile(
            l.task,
            l.epoch,
            &report(),
            Acceptor {
                replica: "r1",
                now: at,
            },
        )
        .await
        .unwrap();
        q.mark_written(a, l.frame, 0).await.unwrap();
    };
    q.worker_seen(current("r"), t).await.unwrap();
    let recent = lease(q, "r", t - 130.0, 300.0).await.unwrap();
    accept(recent.clone(), t - 125.0).await;
    std::thread::sleep(Duration::from_millis(5));
    let old = lease(q, "r", t - 4000.0, 300.0).await.unwrap();
    accept(old.clone(), t - 4000.0).await;
    // r holds a live lease; i is idle; g is asked to drain; d drained and
    // left; o has not been heard from for longer than a lease.
    lease(q, "r", t, 30.0).await.unwrap();
    q.worker_seen(current("i"), t).await.unwrap();
    q.worker_seen(current("g"), t).await.unwrap();
    q.request_drain("g", t).await.unwrap();
    q.worker_seen(current("d"), t - 5.0).await.unwrap();
    q.request_drain("d", t - 5.0).await.unwrap();
    assert_eq!(
        q.lease(current("d"), t - 4.0, 30.0).await.unwrap(),
        Leased::Drain
    );
    q.worker_seen(current("o"), t - 100.0).await.unwrap();

    let farm = q.farm(t, 30.0).await.unwrap();
    let jobs: Vec<&str> = farm.jobs.iter().map(|(s, _)| s.as_str()).collect();
    assert_eq!(jobs, JOB_STATES);
    let count = |state: &str| farm.jobs.iter().find(|(s, _)| s == state).unwrap().1;
    assert_eq!(
        (count("running"), count("paused"), count("done")),
        (1, 1, 0)
    );
    // a: one queued, one leased; b (paused): two queued.
    assert_eq!((farm.queued, farm.runnable, farm.leased), (3, 1, 1));
    assert_eq!(
        farm.workers,
        WorkerCounts {
            idle: 1,
            rendering: 1,
            draining: 1,
            drained: 1,
            offline: 1,
            quarantined: 0,
        }
    );
    let minutes = &farm.tiles_per_minute;
    assert_eq!(minutes.len(), TILE_MINUTES);
    assert_eq!(minutes[59].0, (t / 60.0).floor() as i64 * 60);
    assert!(minutes.windows(2).all(|w| w[1].0 - w[0].0 == 60));
    let two_ago = ((t - 125.0) / 60.0).floor() as i64 * 60;
    let counted: Vec<(i64, i64)> = minutes.iter().copied().filter(|m| m.1 > 0).collect();
    assert_eq!(counted, [(two_ago, 1)]);
    // The frames written last, newest first.
    let recent_frames: Vec<(i64, u32, &str)> = farm
        .recent_frames
        .iter()
        .map(|f| (f.job, f.frame, f.name.as_str()))
        .collect();
    assert_eq!(
        recent_frames,
        [(a, old.frame, "shot"), (a, recent.frame, "shot")]
    );
    assert!(farm.recent_frames[0].finished >= farm.recent_frames[1].finished);
}

/// What a filtered page costs on a farm of 10,000 jobs with 20 KB scenes,
/// and the farm overview and a timeline beside a job of 200,000 tasks
/// (`cargo test -p dusk-coordinator --lib measure_job_filters -- --ignored
/// --nocapture`; PostgreSQL when `DUSK_TEST_POSTGRES` is set).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "a measurement, not a test"]
async fn measure_job_filters() {
    let mut dbs = vec![sqlite_db()];
    if let Some(pg) = postgres_db().await {
        dbs.push(pg);
    }
    for db in dbs {
        let q = db.open().await;
        let q = &*q;
        let scene = format!("{{\"pad\": \"{}\"}}", "x".repeat(20_000));
        for i in 0..10_000 {
            let name = if i == 17 {
                "the rare one".to_string()
            } else {
                format!("shot {i}")
            };
            let id = create(
                q,
                &NewJob {
                    name,
                    scene: scene.clone(),
                    ..job(1, TileSplit::Frame)
                },
            )
            .await;
            if i % 1000 == 3 {
                q.pause(id).await.unwrap();
            }
        }
        for (label, state, name) in [
            ("no filter", None, None),
            ("state=paused (10 of 10,000)", Some("paused"), None),
            ("name=rare (1 of 10,000)", None, Some("RARE")),
            ("name=shot (all)", None, Some("shot")),
        ] {
            let started = std::time::Instant::now();
            let n = ids(q, (state, name), None, 101).await.len();
            println!(
                "{} {label}: {n} jobs in {:.1} ms",
                q.kind(),
                started.elapsed().as_secs_f64() * 1e3
            );
        }
        // A queued job of 2,000 frames of 100 tiles (200,000 tasks).
        let big = create(
            q,
            &NewJob {
                width: 1000,
                height: 1000,
                ..job(2000, TileSplit::Tiles(100))
            },
        )
        .await;
        let started = std::time::Instant::now();
        let farm = q.farm(now(), 30.0).await.unwrap();
        println!(
            "{} farm overview ({} tasks queued): {:.1} ms",
            q.kind(),
            farm.queued,
            started.elapsed().as_secs_f64() * 1e3
        );
        let started = std::time::Instant::now();
        let frames = q.timeline(big).await.unwrap().len();
        println!(
            "{} timeline of {frames} frames of 100 tiles: {:.1} ms",
            q.kind(),
            started.elapsed().as_secs_f64() * 1e3
        );
    }
}
